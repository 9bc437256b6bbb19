//! The twin as the robot of unchanged libfranka programs: the official builds from PyPI
//! (pylibfranka 0.21.3, robot server version 10; panda-python 1.1.1, which bundles libfranka
//! 0.9.2, version 5) connect to `twin sim --fci`, read its state, run joint velocity and joint
//! position motions, meet its reflexes by name, recover and read the client-side model, while
//! the same motion is seen over zenoh (Cartesian motions: `fci_cartesian.rs`; torque programs:
//! `fci_torque.rs`; `twin check`: `fci_check.rs`). No mock on either side: the client is
//! `tests/python/fci_client.py`, written as a user writes one.

use super::*;
use std::sync::{Arc, Mutex};
use twin_model::{Link, Panda};

/// CI's venv interpreter when it has the official libfranka builds, or `None` after saying
/// SKIPPED and why.
pub(super) fn libfranka_python() -> Option<String> {
    let python = python_or_skip("pylibfranka and panda-python")?;
    let ok = Command::new(&python)
        .args(["-c", "import pylibfranka, panda_py"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        reference_missing(&format!(
            "{python} has no pylibfranka / panda-python (.ci/run installs them)"
        ));
        return None;
    }
    Some(python)
}

/// A loopback address whose port 1337 is free, as the host libfranka is given.
pub(super) fn free_fci_host() -> String {
    twin_fci_server::free_loopback_address()
        .unwrap()
        .ip()
        .to_string()
}

/// `--fci HOST`'s value, read as the command line reads it.
pub(super) fn fci_at(host: &str) -> Option<std::net::SocketAddr> {
    Some(twin::cli::parse_fci_address(host).unwrap())
}

fn client_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/fci_client.py")
}

/// Runs the client program against `host`; its JSON line, or a failure with its output.
pub(super) fn run_client(python: &str, host: &str, lib: &str, case: &str) -> serde_json::Value {
    let out = Command::new(python)
        .arg(client_script())
        .args([host, lib, case])
        .output()
        .unwrap();
    let stdout = succeeded(&out);
    serde_json::from_str(stdout.lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

pub(super) fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

pub(super) fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol,
            "{what}[{i}]: {x} vs {y} (tolerance {tol})"
        );
    }
}

/// What zenoh showed of the arm meanwhile: states in motion and the last joint positions.
#[derive(Default)]
struct Seen {
    moving: u64,
    last_q: Option<[f64; 7]>,
}

fn drives_the_twin(lib: &str) {
    let Some(python) = libfranka_python() else {
        return;
    };
    let host = free_fci_host();
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp(&format!("fci-{lib}.json"));
    let mut sim = spawn_fci_sim(&host, &ep, &report);
    let session = open(config_with(&[], std::slice::from_ref(&ep)).unwrap()).unwrap();
    let seen = Arc::new(Mutex::new(Seen::default()));
    let s2 = seen.clone();
    let _sub = twin_bus::on_message(
        &session,
        &Prefix::default(),
        &topics::ROBOT_STATE,
        move |m, _| {
            if let Ok(s) = m {
                let mut g = s2.lock().unwrap();
                if s.mode == RobotMode::Move {
                    g.moving += 1;
                }
                g.last_q = Some(s.q);
            }
        },
    )
    .unwrap();
    // the twin listens once it streams over zenoh
    let until = Instant::now() + Duration::from_secs(60);
    while seen.lock().unwrap().last_q.is_none() {
        assert!(Instant::now() < until, "the twin did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    let start = seen.lock().unwrap().last_q.unwrap();
    let r = run_client(&python, &host, lib, "all");
    // version 10 sends the state in single precision
    let tol = if lib == "pylibfranka" { 1e-6 } else { 1e-9 };

    assert_eq!(r["state"]["robot_mode"], "Idle");
    assert_close("start", &floats(&r["state"]["q"]), &start, tol);

    let v = &r["velocity"];
    assert!(v["commands"].as_u64().unwrap() >= 1000);
    assert_close(
        "joint velocity motion",
        &floats(&v["end"]["q"]),
        &floats(&v["integrated"]),
        tol,
    );
    assert!(
        (floats(&v["end"]["q"])[3] - start[3] - 0.15).abs() < 1e-5,
        "it moved"
    );
    assert_eq!(v["end"]["robot_mode"], "Idle");
    assert_eq!(v["end"]["success_rate"], 1.0, "lockstep loses no command");

    let p = &r["position"];
    assert_close(
        "joint position motion",
        &floats(&p["end"]["q"]),
        &floats(&p["last_command"]),
        tol,
    );

    let name = "joint_motion_generator_velocity_discontinuity";
    let step = r["step"]["message"].as_str().unwrap();
    assert!(
        step.contains(&format!("motion aborted by reflex! [\"{name}\"]")),
        "{step}"
    );
    if lib == "pylibfranka" {
        assert_eq!(r["step"]["type"], "ControlException");
    }
    assert_eq!(r["after_step"]["robot_mode"], "Reflex");
    assert_eq!(r["after_step"]["current_errors"], serde_json::json!([name]));
    assert_eq!(
        r["after_step"]["last_motion_errors"],
        serde_json::json!([name])
    );
    assert_eq!(r["recovered"]["robot_mode"], "Idle");
    assert_eq!(r["recovered"]["current_errors"], serde_json::json!([]));

    let after = &r["after_recovery"];
    assert_close(
        "a motion after the recovery",
        &floats(&after["end"]["q"]),
        &floats(&after["integrated"]),
        tol,
    );

    if lib == "pylibfranka" {
        // libfranka's own model, built from the URDF the twin serves, against the twin's
        let m = &r["model"];
        let q = Vector7::from_iterator(floats(&m["q"]));
        let kin = Panda::default().forward_kinematics(&q);
        let j = kin.jacobian();
        let theirs = floats(&m["zero_jacobian"]); // column-major 6 x 7
        let ours: Vec<f64> = (0..7)
            .flat_map(|c| (0..6).map(move |r| (r, c)))
            .map(|(r, c)| j[(r, c)])
            .collect();
        assert_close("zero Jacobian", &theirs, &ours, 1e-9);
        let f = kin.frame(Link::Flange);
        let pose = floats(&m["O_T_EE"]);
        let t = f.translation.vector;
        assert_close("O_T_EE position", &pose[12..15], t.as_slice(), 1e-6);
        let rm = f.rotation.matrix();
        let rot: Vec<f64> = (0..3)
            .flat_map(|c| (0..3).map(move |r| (r, c)))
            .map(|(r, c)| rm[(r, c)])
            .collect();
        let theirs_rot: Vec<f64> = [0, 1, 2, 4, 5, 6, 8, 9, 10]
            .iter()
            .map(|i| pose[*i])
            .collect();
        assert_close("O_T_EE rotation", &theirs_rot, &rot, 1e-6);
    }

    // zenoh saw the same arm, moving, and where it ended
    let (moving, last_q) = {
        let g = seen.lock().unwrap();
        (g.moving, g.last_q.unwrap())
    };
    assert!(moving > 2000, "{moving} moving states over zenoh");
    assert_close(
        "zenoh's last state",
        &last_q,
        &floats(&after["end"]["q"]),
        tol,
    );

    interrupt(&mut sim);
    let rep = read_report(&report);
    assert_eq!(
        rep.robot_errors
            .iter()
            .map(|e| e.error.name())
            .collect::<Vec<_>>(),
        [name]
    );
    let fci = rep.fci.expect("FCI statistics in the report");
    assert_eq!(fci.connections, 1);
    assert_eq!(
        fci.motions, 4,
        "velocity, position, the step and one after the recovery"
    );
    assert_eq!(fci.reflexes, 1);
    assert_eq!(fci.lost_cycles, 0);
}

#[test]
fn pylibfranka_0_21_drives_the_twin() {
    drives_the_twin("pylibfranka");
}

#[test]
fn libfranka_0_9_drives_the_twin() {
    drives_the_twin("panda_py");
}

/// A program that stops answering for 60 ms mid-motion: the real-time twin raises
/// `communication_constraints_violation` (more than 20 cycles without a command), libfranka
/// names it, and `automatic_error_recovery()` clears it.
#[test]
fn a_stalled_libfranka_program_is_stopped_and_recovers() {
    let Some(python) = libfranka_python() else {
        return;
    };
    let _turn = real_time_turn();
    for lib in ["pylibfranka", "panda_py"] {
        let host = free_fci_host();
        let report = tmp(&format!("fci-stall-{lib}.json"));
        let ep = free_loopback_endpoint().unwrap();
        let sim = SimArgs {
            fci: fci_at(&host),
            ..real_time_sim(&ep, &report)
        };
        let mut sim = spawn(sim.argv());
        let (_s, mut states) = observer(&ep);
        next_state(&mut states, Duration::from_secs(60));
        let r = run_client(&python, &host, lib, "stall");
        let name = "communication_constraints_violation";
        let stall = r["stall"]["message"].as_str().unwrap_or_default();
        assert!(stall.contains(&format!("[\"{name}\"]")), "{lib}: {stall}");
        assert_eq!(
            r["after_stall"]["current_errors"],
            serde_json::json!([name])
        );
        assert_eq!(r["recovered"]["robot_mode"], "Idle");
        assert_eq!(r["recovered"]["current_errors"], serde_json::json!([]));
        interrupt(&mut sim);
        let rep = read_report(&report);
        assert_eq!(
            rep.robot_errors
                .iter()
                .map(|e| e.error.name())
                .collect::<Vec<_>>(),
            [name],
            "{lib}"
        );
        assert!(rep.fci.unwrap().lost_cycles > 20);
    }
}

/// A libfranka program killed mid-motion (SIGKILL: no stop sent, its socket closed by the
/// kernel): the twin gets no command, raises `communication_constraints_violation` on the 21st
/// cycle and brakes at the jerk-limited optimum's pace; the next program finds the error and
/// clears it with `automatic_error_recovery()`.
#[test]
fn a_killed_libfranka_program_stops_the_robot_and_the_next_one_recovers() {
    let Some(python) = libfranka_python() else {
        return;
    };
    let _turn = real_time_turn();
    let host = free_fci_host();
    let report = tmp("fci-killed.json");
    let ep = free_loopback_endpoint().unwrap();
    let sim = SimArgs {
        fci: fci_at(&host),
        ..real_time_sim(&ep, &report)
    };
    let mut sim = spawn(sim.argv());
    let (_s, mut states) = observer(&ep);
    next_state(&mut states, Duration::from_secs(60));
    let mut client = Proc(
        Command::new(&python)
            .arg(client_script())
            .args([&host, "pylibfranka", "long"])
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let s = next_state(&mut states, Duration::from_secs(10));
        if s.mode == RobotMode::Move && s.dq.iter().any(|v| v.abs() > 0.05) {
            break;
        }
        assert!(Instant::now() < until, "the program never moved the arm");
    }
    client.0.kill().unwrap();
    client.0.wait().unwrap();
    let r = run_client(&python, &host, "pylibfranka", "recover");
    let name = "communication_constraints_violation";
    assert_eq!(r["found"]["current_errors"], serde_json::json!([name]));
    assert_eq!(r["recovered"]["robot_mode"], "Idle");
    assert_eq!(r["recovered"]["current_errors"], serde_json::json!([]));
    interrupt(&mut sim);
    let rep = read_report(&report);
    super::outages::the_reflex(
        "libfranka program killed",
        &rep,
        FrankaError::CommunicationConstraintsViolation,
    );
}

/// `twin sim --fci HOST --lockstep --quiet --listen EP --report FILE`.
pub(super) fn spawn_fci_sim(host: &str, ep: &str, report: &Path) -> Proc {
    let sim = SimArgs {
        fci: fci_at(host),
        lockstep: true,
        ..real_time_sim(ep, report)
    };
    spawn(sim.argv())
}

/// One robot, one master: a zenoh controller started during an FCI motion is refused (the
/// motion runs to its end undisturbed), takes the idle robot after it, and an FCI `Move`
/// while it drives is rejected.
#[test]
fn one_robot_one_master() {
    let Some(python) = libfranka_python() else {
        return;
    };
    let host = free_fci_host();
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp("fci-master.json");
    let mut sim = spawn_fci_sim(&host, &ep, &report);
    let (_s, mut states) = observer(&ep);
    next_state(&mut states, Duration::from_secs(60));
    let client = Command::new(&python)
        .arg(client_script())
        .args([&host, "pylibfranka", "long"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // once the FCI motion runs, a zenoh controller joins
    while next_state(&mut states, Duration::from_secs(60)).mode != RobotMode::Move {}
    let _controller = spawn(controller(connect_to(&ep)).argv());
    let out = client.wait_with_output().unwrap();
    let r: serde_json::Value =
        serde_json::from_str(succeeded(&out).lines().last().unwrap()).unwrap();
    // (its last state: the zenoh controller takes the robot the cycle it is idle)
    assert_close(
        "the FCI motion, undisturbed",
        &floats(&r["long"]["last_q"]),
        &floats(&r["long"]["integrated_to_last"]),
        1e-6,
    );
    // the zenoh controller has the idle robot now
    let until = Instant::now() + Duration::from_secs(60);
    while next_state(&mut states, Duration::from_secs(60)).last_command_seq == 0
        || next_state(&mut states, Duration::from_secs(60)).mode != RobotMode::Move
    {
        assert!(
            Instant::now() < until,
            "the zenoh controller did not take over"
        );
    }
    let r = run_client(&python, &host, "pylibfranka", "try_move");
    let refused = r["try_move"]["message"].as_str().unwrap();
    assert!(refused.contains("command not possible"), "{refused}");
    interrupt(&mut sim);
    let fci = read_report(&report).fci.unwrap();
    assert!(fci.zenoh_commands_refused > 0, "{fci:?}");
    assert_eq!(fci.motions, 1, "the second Move was refused");
}
