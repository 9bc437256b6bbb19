//! Torque-controlled libfranka programs on the twin's dynamic arm, through the official builds
//! from PyPI (pylibfranka 0.21.3: robot server version 10, its active-control loop; panda-python
//! 1.1.1's libfranka 0.9.2: version 5, the callback loop), unchanged but for
//! `RealtimeConfig::kIgnore`: a zero-torque loop holds the arm with every command arriving, a
//! joint impedance loop holds its pose, a torque step beyond the rate raises
//! `controller_torque_discontinuity`, a torque beyond joint 6's range `tau_J_range_violation`,
//! each recovered; and libfranka 0.21's own model (pinocchio on the URDF the twin serves, the
//! client's load included) equals the twin's dynamics to 1e-9. The client is
//! `tests/python/fci_torque.py`, written as a user writes one.

use super::fci::{floats, free_fci_host, libfranka_python, spawn_fci_sim};
use super::*;
use twin_model::{Dynamics, Load, Vector7};

fn run_torque_client(python: &str, host: &str, lib: &str) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/fci_torque.py");
    let out = Command::new(python)
        .arg(script)
        .args([host, lib])
        .output()
        .unwrap();
    let stdout = succeeded(&out);
    serde_json::from_str(stdout.lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn torque_programs_run(lib: &str) {
    let Some(python) = libfranka_python() else {
        return;
    };
    let host = free_fci_host();
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp(&format!("fci-torque-{lib}.json"));
    let mut sim = spawn_fci_sim(&host, &ep, &report);
    let r = run_torque_client(&python, &host, lib);
    interrupt(&mut sim);
    // version 10 sends the state in single precision
    let tol = if lib == "pylibfranka" { 1e-6 } else { 1e-9 };

    // zero torque: the robot's gravity compensation holds the arm where it stood
    let start = floats(&r["start"]["q"]);
    let zero = &r["zero"];
    assert!(zero["cycles"].as_u64().unwrap() >= 1000);
    let last = &zero["last"];
    assert!(max_diff(&floats(&last["q"]), &start) < tol, "{last}");
    assert_eq!(last["success_rate"], 1.0, "lockstep loses no command");
    assert_eq!(r["after_zero"]["robot_mode"], "Idle");
    // the sensors read the arm's weight, and nothing external
    let q = Vector7::from_iterator(floats(&last["q"]));
    let g = Dynamics::panda().gravity(&q, &twin_model::FRANKA_GRAVITY);
    assert!(
        max_diff(&floats(&last["tau_J"]), g.as_slice()) < 1e-4,
        "{last}"
    );
    assert!(max_diff(&floats(&last["tau_ext_hat_filtered"]), &[0.0; 7]) < 1e-6);

    // joint impedance around the pose it started from
    let imp = &r["impedance"];
    assert!(
        max_diff(&floats(&imp["last"]["q"]), &floats(&imp["q0"])) < tol,
        "{imp}"
    );

    for (case, name) in [
        ("step", "controller_torque_discontinuity"),
        ("beyond", "tau_J_range_violation"),
    ] {
        let message = r[case]["message"].as_str().unwrap();
        assert!(
            message.contains(&format!("motion aborted by reflex! [\"{name}\"]")),
            "{case}: {message}; the twin: {}",
            std::fs::read_to_string(&report).unwrap_or_default()
        );
        assert_eq!(r[format!("recovered_{case}")]["robot_mode"], "Idle");
    }

    if lib == "pylibfranka" {
        // libfranka's own model at the same state, with the load the program set, gravity the
        // state's O_ddP_O: the values as the client received them
        let m = &r["model"];
        let (q, dq) = (
            Vector7::from_iterator(floats(&m["q"])),
            Vector7::from_iterator(floats(&m["dq"])),
        );
        assert!(dq.amax() > 0.05, "a moving state: {dq}");
        let f_x: [f64; 3] = floats(&m["F_x_Ctotal"]).try_into().unwrap();
        let i: [f64; 9] = floats(&m["I_total"]).try_into().unwrap();
        let load = Load::from_franka(m["m_total"].as_f64().unwrap(), f_x, i);
        assert!(load.m_total > 0.7);
        let ours = Dynamics::panda().with_load(load).unwrap();
        let gravity = nalgebra::Vector3::from_iterator(floats(&m["O_ddP_O"]));
        let mass = ours.mass_matrix(&q); // column-major, as libfranka's
        assert!(
            max_diff(&floats(&m["mass"]), mass.as_slice()) < 1e-9,
            "mass matrix"
        );
        let c = ours.coriolis(&q, &dq);
        assert!(
            max_diff(&floats(&m["coriolis"]), c.as_slice()) < 1e-9,
            "coriolis"
        );
        let g = ours.gravity(&q, &gravity);
        assert!(
            max_diff(&floats(&m["gravity"]), g.as_slice()) < 1e-9,
            "gravity"
        );
    }

    let rep = read_report(&report);
    let names: Vec<_> = rep.robot_errors.iter().map(|e| e.error.name()).collect();
    assert_eq!(
        names,
        ["controller_torque_discontinuity", "tau_j_range_violation"]
    );
}

#[test]
fn pylibfranka_0_21_torque_programs_run_on_the_twin() {
    torque_programs_run("pylibfranka");
}

#[test]
fn libfranka_0_9_torque_programs_run_on_the_twin() {
    torque_programs_run("panda_py");
}

/// Runs `fci_torque.py HOST LIB MODE` against a lockstep twin serving FCI on `sc` (written to
/// `name.toml`); the script's JSON line and the twin's report.
fn on_scenario(
    python: &str,
    sc: &twin_world::Scenario,
    name: &str,
    lib: &str,
    mode: &str,
) -> (serde_json::Value, RunReport) {
    let file = tmp(&format!("{name}.toml"));
    std::fs::write(&file, sc.to_toml()).unwrap();
    let host = free_fci_host();
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp(&format!("fci-{name}.json"));
    let sim = SimArgs {
        scenario: Some(file),
        fci: super::fci::fci_at(&host),
        lockstep: true,
        ..real_time_sim(&ep, &report)
    };
    let mut sim = spawn(sim.argv());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/fci_torque.py");
    let out = Command::new(python)
        .arg(script)
        .args([host.as_str(), lib, mode])
        .output()
        .unwrap();
    let stdout = succeeded(&out);
    interrupt(&mut sim);
    let r: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("{e}: {stdout}"));
    (r, read_report(&report))
}

/// The physics through libfranka's own model (pylibfranka 0.21), on a twin whose plant is the
/// rigid-body model alone (friction off, no motor inertia, a torque loop without lag): a
/// program commanding M(q) a + c(q, dq) sees the acceleration a, and after a push the arm
/// coasts with its kinetic energy 1/2 dq' M dq kept to the integrator's order. Nothing here is
/// tuned: with the transmission modelled these hold only as far as it allows.
#[test]
fn computed_torque_and_a_free_coast_through_libfrankas_model() {
    let Some(python) = libfranka_python() else {
        return;
    };
    let mut sc = twin_world::load_or_default(None).unwrap();
    sc.tool = None;
    sc.robot.dynamics.friction = twin_model::FrictionModel::None;
    sc.robot.dynamics.motor_inertia_kg_m2 = [0.0; 7];
    sc.robot.dynamics.motor_friction_nm = [0.0; 7];
    sc.robot.dynamics.torque_bandwidth_hz = 1e5;
    let (r, twin) = on_scenario(&python, &sc, "rigid", "pylibfranka", "physics");
    println!("{r}\n{:?}", twin.fci);
    let c = &r["computed"];
    assert!(c["cycles"].as_u64().unwrap() >= 499);
    let (error, peak) = (
        c["max_error"].as_f64().unwrap(),
        c["max_acceleration"].as_f64().unwrap(),
    );
    assert!(peak >= 0.99, "{c}");
    // the command is M and c of the cycle's first state, the plant integrates through the
    // cycle: the difference is of order dt (and version 10's single-precision state)
    assert!(
        error < 0.01 * peak,
        "asked for a, the arm showed a within {error}"
    );
    let e = &r["coast"];
    let (min, max) = (e["min"].as_f64().unwrap(), e["max"].as_f64().unwrap());
    assert!(min > 1e-3, "the push set the arm moving: {e}");
    // the robot's compensation of gravity is that of the cycle's first state, held through
    // the cycle while the arm moves on: a first-order drift of about dq' G dq dt / 2 of power
    // (G the gravity torque's gradient), here some 0.3 % over 0.3 s; friction left on, or a
    // term missing between the model and the plant, would show as far more
    assert!((max - min) / max < 1e-2, "the coast keeps its energy: {e}");
    assert!(twin.robot_errors.is_empty());
}

/// libfranka's joint impedance loop (its example's gains, through libfranka 0.9.2 and
/// panda-python's callback loop) on the dynamic arm while the world pushes the flange with
/// 15 N from 0.3 s to 0.6 s: the arm gives way under the push, the robot's estimate of the
/// external torque sees it, and once the push ends the arm springs back to its pose.
#[test]
fn a_joint_impedance_loop_gives_way_to_a_push_and_springs_back() {
    let Some(python) = libfranka_python() else {
        return;
    };
    let mut sc = twin_world::load_or_default(None).unwrap();
    sc.ee_command = twin_world::EeCommand::Admittance {
        mode: twin_world::AdmittanceMode::Full,
        scheme: twin_world::GuidingScheme::Admittance,
        helping_gain: None,
        thesis_terms_only: false,
        wrench: [15.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        mass_kg: None,
        inertia_kg_m2: None,
        damping_n_s_m: None,
        damping_nm_s: None,
        from_s: 0.3,
        to_s: 0.6,
    };
    let (r, twin) = on_scenario(&python, &sc, "pushed", "panda_py", "spring");
    println!("{r}");
    let f = |k: &str| r[k].as_f64().unwrap();
    // 15 N at some 0.5 m from the shoulder against 600 N m/rad: of order 0.01 rad
    assert!(f("peak_deflection") > 2e-3, "the push moved the arm: {r}");
    assert!((0.3..0.8).contains(&f("peak_t")), "during the push: {r}");
    assert!(f("tau_ext_peak") > 1.0, "the robot felt it: {r}");
    assert!(
        f("final_deflection") < 0.05 * f("peak_deflection"),
        "it springs back: {r}"
    );
    assert!(twin.robot_errors.is_empty());
}

/// A motion that ends while the arm still moves, and the program's next one started at once
/// (libfranka's generate_consecutive_motions does so): the twin answered the finished `Move`
/// at once while it braked the arm, so the next `Move` met a moving robot and was refused
/// ("command not possible in the current mode"). It answers once the arm is idle, keeping the
/// motion in the state until then, as libfranka's finishMotion waits for. Torque, joint
/// velocity and joint position motions back to back on the dynamic arm, in both versions.
fn consecutive_motions_run(lib: &str) {
    let Some(python) = libfranka_python() else {
        return;
    };
    let mut sc = twin_world::load_or_default(None).unwrap();
    sc.tool = None;
    sc.robot.model = twin_world::robot::RobotModel::Dynamic;
    sc.robot.dynamics.friction = twin_model::FrictionModel::None;
    let (r, twin) = on_scenario(
        &python,
        &sc,
        &format!("consecutive-{lib}"),
        lib,
        "consecutive",
    );
    println!("{r}");
    let motions = r["motions"].as_array().unwrap();
    for m in motions {
        assert!(m["error"].is_null(), "a motion failed: {m}; all: {r}");
    }
    assert_eq!(motions.len(), 7, "{r}");
    let speed = |m: &serde_json::Value| m["end_speed"].as_f64().unwrap();
    for m in motions.iter().filter(|m| m["kind"] == "torque") {
        assert!(speed(m) > 0.1, "the torque motion ended at speed: {m}");
    }
    for m in motions.iter().filter(|m| m["kind"] != "torque") {
        // the joint controller's plant still follows the commanded stop
        assert!(
            speed(m) > 1e-4,
            "the arm still moved as the motion ended: {m}"
        );
    }
    assert_eq!(r["after"]["robot_mode"], "Idle");
    assert!(twin.robot_errors.is_empty(), "{:?}", twin.robot_errors);
}

#[test]
fn pylibfranka_0_21_a_motion_ending_at_speed_does_not_refuse_the_next() {
    consecutive_motions_run("pylibfranka");
}

#[test]
fn libfranka_0_9_a_motion_ending_at_speed_does_not_refuse_the_next() {
    consecutive_motions_run("panda_py");
}
