//! The bridge to a real arm (`twin franka`, `twin run --robot`) against the twin's own FCI
//! server in lockstep, as it would drive a Panda or an FR3: the project's controller, the
//! default scenario's person and the bridge in one process; the simulated arm in another,
//! behind libfranka's protocol only.

use super::fci::{fci_at, free_fci_host};
use super::*;
use twin::cli::{FciVersionArg, FrankaArgs, RealtimeArg, WrenchArg};

/// The simulated arm: `twin sim --fci HOST --lockstep --cycles N --report FILE` on a prefix of
/// its own (so that nothing of the bridge's run hears it over zenoh).
pub(super) fn arm(host: &str, scenario: &str, cycles: usize, report: &Path) -> Proc {
    let ep = free_loopback_endpoint().unwrap();
    let sim = SimArgs {
        fci: fci_at(host),
        scenario: Some(scenario.into()),
        zenoh: ZenohArgs {
            prefix: "simulated-arm".into(),
            ..listen_on(&ep)
        },
        ..lockstep_sim(&ep, cycles, report)
    };
    spawn(sim.argv())
}

/// Waits until the simulated arm at `host` takes connections.
pub(super) fn arm_up(host: &str) -> std::net::SocketAddr {
    let to = fci_at(host).unwrap();
    let until = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect(to).is_err() {
        assert!(
            Instant::now() < until,
            "the twin's FCI server did not come up"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    to
}

/// `twin ARGS` in the background, its standard error into `tmp(name)` (read when it ends).
pub(super) fn spawn_logged(
    args: impl IntoIterator<Item = impl AsRef<OsStr>>,
    name: &str,
) -> (Proc, PathBuf) {
    let log = tmp(name);
    let p = Proc(
        Command::new(TWIN)
            .args(args)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap(),
    );
    (p, log)
}

/// `twin franka --robot HOST --scenario SCENARIO --lockstep --realtime ignore` with these zenoh
/// options (auto version, the sensor's wrench from a node, the 500 us deadline), for a test to
/// add to.
pub(super) fn bridge_args(zenoh: ZenohArgs, host: &str, scenario: &str) -> FrankaArgs {
    FrankaArgs {
        zenoh,
        robot: fci_at(host).unwrap(),
        version: FciVersionArg::Auto,
        scenario: Some(scenario.into()),
        lockstep: true,
        cycles: None,
        wrench: WrenchArg::Node,
        realtime: RealtimeArg::Ignore,
        deadline_us: 500,
    }
}

/// The controller's commands stop reaching the bridge once the arm moves (`cut` kills the
/// process given it: the router when `router`, else the controller): the bridge extrapolates for its 10 cycles, then brings the arm to
/// rest on the jerk-limited stop, before the arm's own communication reflex, and says so; the
/// arm raised nothing and no command broke a bound. `router`: the bridge and the controller
/// meet through a router on the endpoint instead of the bridge listening there.
fn commands_stop_mid_motion(name: &str, router: bool, cut: impl FnOnce(&mut Proc)) {
    let host = free_fci_host();
    let report = tmp(&format!("{name}.json"));
    let plane = shipped("plane-nsbm");
    let mut sim = arm(&host, &plane, 3000, &report);
    let ep = free_loopback_endpoint().unwrap();
    let mut routed = router.then(|| spawn(router_line(&listen_on(&ep))));
    let (bridge_zenoh, ctl_zenoh) = match router {
        true => (client_of(&ep), client_of(&ep)),
        false => (listen_on(&ep), connect_to(&ep)),
    };
    let bridge = FrankaArgs {
        cycles: Some(2000),
        ..bridge_args(bridge_zenoh, &host, &plane)
    };
    let (mut b, bridge_out) = spawn_logged(bridge.argv(), &format!("{name}.stderr"));
    let mut ctl = spawn(controller(ctl_zenoh).argv());
    {
        let (_s, mut states) = observer(&ep);
        while next_state(&mut states, Duration::from_secs(60)).time_s <= 0.5 {}
    }
    cut(routed.as_mut().unwrap_or(&mut ctl));
    assert!(wait(&mut b, Duration::from_secs(60)).success());
    assert!(wait(&mut sim, Duration::from_secs(60)).success());
    let stderr = std::fs::read_to_string(&bridge_out).unwrap();
    assert!(
        stderr.contains("stopped: no command from the controller for 10 cycles"),
        "{stderr}"
    );
    assert!(stderr.contains("10 extrapolated"), "{stderr}");
    let r = read_report(&report);
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
    assert_eq!(r.report.limit_violations, 0);
    let last = r.report.time_series.last().unwrap();
    assert!(last.dq.iter().all(|v| *v == 0.0), "{:?}", last.dq);
}

/// `twin run SCENARIO --robot HOST --lockstep --cycles N --realtime ignore`.
fn run_on_arm(
    host: &str,
    scenario: &str,
    version: FciVersionArg,
    cycles: usize,
    report: Option<&Path>,
) -> std::process::Output {
    let run = RunArgs {
        file: Some(scenario.into()),
        lockstep: true,
        cycles: Some(cycles),
        quiet: true,
        robot: fci_at(host),
        robot_version: version,
        realtime: Some(RealtimeArg::Ignore),
        report: report.map(Path::to_path_buf),
        ..defaults()
    };
    Command::new(TWIN).args(run.argv()).output().unwrap()
}

/// The arm's time series from the simulated arm's report, and the twin's own over zenoh, for
/// the default scenario (its person included).
fn through_the_bridge(version: FciVersionArg, cycles: usize) -> (RunReport, RunReport, String) {
    bridged_and_zenoh("human-path-nsbm", version, cycles)
}

/// [`through_the_bridge`] for any shipped scenario.
fn bridged_and_zenoh(
    name: &str,
    version: FciVersionArg,
    cycles: usize,
) -> (RunReport, RunReport, String) {
    let (bridged, zenoh, stderr, _) = bridged_measured_and_zenoh(name, version, cycles, false);
    (bridged, zenoh, stderr)
}

/// [`bridged_and_zenoh`], and with `measure` the report `twin run --robot --report` wrote of
/// the arm's run from its states.
fn bridged_measured_and_zenoh(
    name: &str,
    version: FciVersionArg,
    cycles: usize,
    measure: bool,
) -> (RunReport, RunReport, String, Option<serde_json::Value>) {
    let host = free_fci_host();
    let report = tmp(&format!("franka-arm-{name}-{version:?}.json"));
    let measured = tmp(&format!("franka-measured-{name}-{version:?}.json"));
    let default = shipped(name);
    let mut sim = arm(&host, &default, cycles + 500, &report);
    let out = run_on_arm(
        &host,
        &default,
        version,
        cycles,
        measure.then_some(measured.as_path()),
    );
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{stderr}");
    assert!(wait(&mut sim, Duration::from_secs(60)).success());
    let bridged = read_report(&report);
    // the same scenario (the default run's, its person included) on the twin over zenoh
    let zenoh = twin_report(
        &format!("franka-zenoh-{name}-{version:?}.json"),
        RunArgs {
            cycles: Some(cycles),
            ..lockstep_run(&default)
        },
    );
    let measured = measure
        .then(|| serde_json::from_str(&std::fs::read_to_string(&measured).unwrap()).unwrap());
    (bridged, zenoh, stderr, measured)
}

/// Version 5 sends the state in double precision: the project's controller, fed the arm's
/// states through the bridge, moves it exactly as it moves the twin over zenoh.
#[test]
fn the_controller_moves_the_arm_through_the_bridge_as_it_moves_the_twin_v5() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    let cycles = 1500;
    let (bridged, zenoh, stderr, measured) =
        bridged_measured_and_zenoh("human-path-nsbm", FciVersionArg::V5, cycles, true);
    assert!(stderr.contains("robot server version 5"), "{stderr}");
    assert!(stderr.contains("0 refused"), "{stderr}");
    assert!(
        bridged.robot_errors.is_empty(),
        "{:?}",
        bridged.robot_errors
    );
    assert_eq!(bridged.report.limit_violations, 0);
    let (a, b) = (&bridged.report.time_series, &zenoh.report.time_series);
    assert!(a.len() >= cycles && b.len() == cycles);
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.t, y.t);
        assert_eq!(x.q, y.q, "q at t = {}", x.t);
        assert_eq!(x.dq, y.dq, "dq at t = {}", x.t);
    }
    // the person was there: the human-distance cost saw them through the bridge too
    assert!(zenoh.report.human.is_some());
    // and the run ended with the arm at rest, the bridge's motion finished
    let last = a.last().unwrap();
    assert!(last.dq.iter().all(|v| *v == 0.0), "{:?}", last.dq);
    // `twin run --robot` wrote no report; now it measures the arm's run from its states as the
    // twin measures its own: the same motion, the same closest approach to the person
    let m = measured.unwrap();
    let series = m["time_series"].as_array().unwrap();
    assert!(series.len() >= cycles, "{}", series.len());
    for (x, y) in series.iter().zip(b) {
        let q: Vec<f64> = serde_json::from_value(x["q"].clone()).unwrap();
        assert_eq!(q, y.q, "q at t = {}", y.t);
    }
    assert_eq!(m["limit_violations"], 0);
    assert_eq!(m["robot_errors"], serde_json::json!([]));
    let closest = m["human"]["min_distance_m"].as_f64().unwrap();
    let twin_closest = zenoh.report.human.as_ref().unwrap().min_distance_m;
    assert!(
        (closest - twin_closest).abs() < 1e-12,
        "{closest} against the twin's {twin_closest}"
    );
}

/// A torque controller through the bridge (the project's, on `twist-z-gravity`: the twist on
/// joint 7 under gravity compensation, the dynamic arm's plant behind the FCI server): its
/// torques on `robot/command/torque` become the arm's torque motion, and the arm moves exactly
/// as the twin moves over zenoh (version 5).
#[test]
fn a_torque_controller_moves_the_arm_through_the_bridge_as_it_moves_the_twin() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    let cycles = 1500;
    let (bridged, zenoh, stderr) = bridged_and_zenoh("twist-z-gravity", FciVersionArg::V5, cycles);
    assert!(stderr.contains("1 motions, 1500 commands sent"), "{stderr}");
    assert!(stderr.contains("0 refused"), "{stderr}");
    assert!(
        bridged.robot_errors.is_empty(),
        "{:?}",
        bridged.robot_errors
    );
    let (a, b) = (&bridged.report.time_series, &zenoh.report.time_series);
    assert_eq!(b.len(), cycles);
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.q, y.q, "q at t = {}", x.t);
    }
    // the twist turned joint 7, as gravity compensation alone lets it
    assert!(b[cycles - 1].dq[6] > 0.05, "{:?}", b[cycles - 1].dq);
}

/// Version 10 sends the state in single precision: the controller answers states rounded to
/// some 1e-7, so the arm follows the twin's motion over zenoh to that order, never to a
/// refusal or a reflex; at the same commands it moves as the twin to the bit.
#[test]
fn the_controller_moves_the_arm_through_the_bridge_as_it_moves_the_twin_v10() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    let cycles = 1500;
    let (bridged, zenoh, stderr) = through_the_bridge(FciVersionArg::V10, cycles);
    assert!(stderr.contains("robot server version 10"), "{stderr}");
    assert!(stderr.contains("0 refused"), "{stderr}");
    assert!(
        bridged.robot_errors.is_empty(),
        "{:?}",
        bridged.robot_errors
    );
    assert_eq!(bridged.report.limit_violations, 0);
    let worst = bridged
        .report
        .time_series
        .iter()
        .zip(&zenoh.report.time_series)
        .flat_map(|(x, y)| x.q.iter().zip(y.q).map(|(a, b)| (a - b).abs()))
        .fold(0.0, f64::max);
    println!("version 10: q within {worst:.2e} rad of the twin's over zenoh");
    // docs/real-arm.md's bound (1.13e-7 measured): states rounded to single precision, and the
    // controller's answers to them
    assert!(worst <= 1.2e-7, "{worst}");
    // at the same commands, the same motion to the bit: the twin, given the commands the
    // bridge sent (the arm's report has them), moves as the arm behind FCI moved
    let scenario = twin_world::Scenario::from_file(shipped("human-path-nsbm")).unwrap();
    let a = &bridged.report.time_series;
    let mut twin = twin_sim::Twin::new(&scenario, true, Some(a.len())).unwrap();
    for x in &a[..cycles - 1] {
        assert_eq!(twin.measured().q, Vector7::from(x.q), "q at t = {}", x.t);
        twin.step(Some(&Vector7::from(x.dq)), None, 0.0);
    }
}

/// The controller killed mid-motion ends in the bridge's stop.
#[test]
fn a_controller_killed_mid_motion_ends_in_the_bridge_s_stop() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    commands_stop_mid_motion("franka-killed", false, |ctl| {
        ctl.0.kill().unwrap();
        let _ = ctl.0.wait();
    });
}

/// The arm's link stalled 50 ms mid-motion (`twin check`'s fault, by message id, in lockstep):
/// no packet either way, so the bridge can do nothing, and the arm's own reflex stops it;
/// `twin check` names it, so does the bridge, and its run goes on to its end.
#[test]
fn a_stalled_robot_link_ends_in_the_arm_s_own_stop() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    let dir = tmp("franka-stall");
    let plane = shipped("plane-nsbm");
    let run = RunArgs {
        file: Some(plane.clone().into()),
        lockstep: true,
        cycles: Some(2500),
        quiet: true,
        robot: fci_at("127.0.0.1"),
        realtime: Some(RealtimeArg::Ignore),
        ..defaults()
    };
    // the program's arm is `{host}`: the check's twin
    let mut program: Vec<String> = vec![TWIN.into()];
    for a in run.argv() {
        let a = a.into_string().unwrap();
        program.push(if a == "127.0.0.1:1337" {
            "{host}".into()
        } else {
            a
        });
    }
    let check = CheckArgs {
        scenario: Some(plane.into()),
        out: dir.clone(),
        lockstep: true,
        delay_ms: 50.0,
        delay_every_s: 1.0,
        program,
        ..parsed(&["--out", "x", "--", "p"])
    };
    let out = Command::new(TWIN).args(check.argv()).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "a reflex: exit 1; {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("check.json")).unwrap()).unwrap();
    let reflexes = c["reflexes"].as_array().unwrap();
    assert_eq!(reflexes.len(), 1, "{reflexes:?}");
    // the arm extrapolates the lost commands at constant acceleration: 21 of them are its
    // communication reflex, unless the extrapolation meets a bound first (the stall may come
    // while the arm speeds up: where it comes depends on when the motion started)
    let error = reflexes[0]["error"].as_str().unwrap();
    assert!(
        error == "communication_constraints_violation"
            || error.starts_with("joint_motion_generator_"),
        "{error}"
    );
    // every command the bridge sent kept the bounds
    for bound in ["velocity", "acceleration", "jerk"] {
        let m = super::fci::floats(&c["margins"][bound]);
        assert!(m.iter().all(|x| *x < 1.0), "{bound}: {m:?}");
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("the arm's reflex: {error}")),
        "{stderr}"
    );
}

/// The zenoh link cut mid-motion (the router the bridge and the controller meet through,
/// killed) ends in the bridge's stop as well.
#[test]
fn a_cut_zenoh_link_ends_in_the_bridge_s_stop() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    commands_stop_mid_motion("franka-cut", true, |router| {
        router.0.kill().unwrap();
        router.0.wait().unwrap();
    });
}

/// franky-sim (`franky-sim==1.0.4` from PyPI: a MuJoCo FR3 behind libfranka's protocol,
/// robot server version 10, written by others): the bridge reads its states, answers a
/// recovery, and drives a joint-velocity motion with the project's controller in real time to
/// its end, no command refused and no stop but for a late controller. franky-sim raises no
/// reflex at all (it checks no bound and no lost packet), so the arm's reflex cannot be shown
/// against it. Skipped, saying so, where CI could not install it.
#[test]
fn the_bridge_drives_franky_sim() {
    let Some(python) = python_or_skip("franky-sim") else {
        return;
    };
    let exe = Path::new(&python).with_file_name("franky-sim");
    if !exe.exists() {
        reference_missing(&format!(
            "franky-sim is not installed beside {python} (.ci/run installs it)"
        ));
        return;
    }
    let _turn = real_time_turn();
    let host = free_fci_host();
    let server_out = tmp("franky-sim.out");
    let _server = Proc(
        Command::new(&exe)
            .args(["--simulator", "mujoco", "--hostname", &host])
            .stdout(std::fs::File::create(&server_out).unwrap())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let until = Instant::now() + Duration::from_secs(120);
    while !std::fs::read_to_string(&server_out)
        .unwrap_or_default()
        .contains("Connect to the server")
    {
        assert!(Instant::now() < until, "franky-sim did not start");
        std::thread::sleep(Duration::from_millis(100));
    }
    // the end effector on the default run's circle from wherever franky-sim's arm stands
    let circle = tmp("franky-sim-circle.toml");
    let toml = std::fs::read_to_string(shipped("plane-nsbm"))
        .unwrap()
        .replace(
            r#"ee_command = { kind = "hold" }"#,
            r#"ee_command = { kind = "circle", radius = 0.1, speed = 0.1, normal = [1.0, 0.0, 0.0] }"#,
        );
    assert!(toml.contains("circle"));
    std::fs::write(&circle, toml).unwrap();
    let ep = free_loopback_endpoint().unwrap();
    let bridge = FrankaArgs {
        lockstep: false,
        cycles: Some(2000),
        deadline_us: 900,
        ..bridge_args(listen_on(&ep), &host, circle.to_str().unwrap())
    };
    let (mut b, bridge_out) = spawn_logged(bridge.argv(), "franky-sim-bridge.stderr");
    let (_s, mut states) = observer(&ep);
    let first = next_state(&mut states, Duration::from_secs(60));
    assert_eq!(first.mode, RobotMode::Idle);
    let rec = Command::new(TWIN)
        .args(recover_line(&connect_to(&ep)))
        .output()
        .unwrap();
    assert!(
        rec.status.success(),
        "{}",
        String::from_utf8_lossy(&rec.stderr)
    );
    let _ctl = spawn(controller(connect_to(&ep)).argv());
    // the arm moves under the controller's commands
    let moved = loop {
        let s = next_state(&mut states, Duration::from_secs(60));
        if s.mode == RobotMode::Move && s.time_s > 0.5 {
            break s;
        }
    };
    let turned = moved
        .q
        .iter()
        .zip(first.q)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(turned > 1e-3, "{turned}");
    assert!(wait(&mut b, Duration::from_secs(60)).success());
    let stderr = std::fs::read_to_string(&bridge_out).unwrap();
    println!("{stderr}");
    assert!(stderr.contains("robot server version 10"), "{stderr}");
    assert!(stderr.contains("0 refused"), "{stderr}");
    assert!(!stderr.contains("the arm's reflex"), "{stderr}");
    // in real time on a shared machine the controller may fall behind ten cycles in a row: the
    // bridge then stops the arm and the controller takes it again, which is all it may do
    for stop in stderr.split("; stopped: ").skip(1) {
        assert!(
            stop.starts_with("no command from the controller"),
            "{stderr}"
        );
    }
}

/// The pre-flight of `twin run --robot`: the project's controller on the scenario runs dry
/// from the arm's measured pose first; raw GPM at k = 50 breaks the velocity bound there, so the
/// arm is never moved and the run says why.
#[test]
fn a_controller_that_would_break_a_bound_never_moves_the_arm() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    let host = free_fci_host();
    let gpm = shipped("plane-gpm-k50");
    let report = tmp("franka-preflight.json");
    let mut sim = arm(&host, &gpm, 0, &report);
    let out = Command::new(TWIN)
        .args(
            RunArgs {
                file: Some(gpm.into()),
                lockstep: true,
                quiet: true,
                robot: fci_at(&host),
                realtime: Some(RealtimeArg::Ignore),
                ..defaults()
            }
            .argv(),
        )
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("the pre-flight from the arm's pose failed, the arm was not moved")
            && stderr.contains("joint_motion_generator_velocity_limits_violation"),
        "{stderr}"
    );
    interrupt(&mut sim);
    let r = read_report(&report);
    assert_eq!(r.report.cycles, 0, "the arm never moved");
}
