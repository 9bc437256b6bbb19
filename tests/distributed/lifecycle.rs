//! Lifecycles: the default run, an endless twin through recovery and a new controller, Ctrl-C while connecting.

use super::*;

/// The README's first command, shortened: the default scenario in real time, one process.
#[test]
fn twin_run_with_no_flags_runs_the_default_scenario_in_real_time() {
    let _turn = real_time_turn();
    let report = tmp("default.json");
    // written out, not from RunArgs: the point is the command a user types (no options but
    // these three), which RunArgs::to_args would spell with every default made explicit
    let out = Command::new(TWIN)
        .args(["run", "--quiet", "--cycles", "1500", "--report"])
        .arg(&report)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    // the shipped person beside the arm following its circle, NSBM, the tracker a third node
    assert!(
        text.starts_with("human-path-nsbm (nsbm, shared real_time): 1500 cycles"),
        "{text}"
    );
    let r = read_report(&report);
    let h = r
        .report
        .human
        .clone()
        .expect("the embedded person reached the controller");
    assert_eq!(h.people, 1);
    assert!(h.frames >= 30, "{h:?}");
    // the summary names the closest pair and its distance
    let pair = h.closest_pair().expect("a closest pair measured");
    let line = format!("closest {:.4} m ({pair})", h.min_distance_m);
    assert!(text.contains(&line), "{line} not in {text}");
    assert!(
        h.min_distance_m.is_finite() && h.closest_link.is_some(),
        "{h:?}"
    );
    assert_eq!(r.stepping, twin_protocol::Stepping::RealTime);
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
    assert_eq!(r.report.limit_violations, 0);
    assert!(r.report.null_space_active_fraction > 0.5);
    assert!(r.loop_latency_us.p50 > 0.0 && r.loop_latency_us.p50 < 1000.0);
}

/// An endless `twin sim`: its controller dies, the robot stops, `twin recover` clears the
/// reflex, a new controller takes over, and Ctrl-C ends the run with its report.
#[test]
fn an_endless_twin_recovers_and_takes_a_new_controller() {
    let _turn = real_time_turn();
    let ep = free_loopback_endpoint().unwrap();
    let scenario = slow_scenario();
    let report = tmp("endless.json");
    let sim = SimArgs {
        scenario: Some(scenario.clone()),
        cycles: Some(0),
        ..real_time_sim(&ep, &report)
    };
    let mut sim = spawn(sim.argv());
    let (_s, mut states) = observer(&ep);
    let until_mode = |states: &mut Sub<RobotState>, mode: RobotMode, still: bool| loop {
        let s = next_state(states, Duration::from_secs(30));
        if s.mode == mode && (!still || s.dq.iter().all(|v| v.abs() < 1e-12)) {
            return s;
        }
    };
    let recover = || {
        Command::new(TWIN)
            .args(recover_line(&connect_to(&ep)))
            .output()
            .unwrap()
    };
    let out = recover();
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "no error to clear"
    );

    let ctl = ControllerArgs {
        scenario: Some(scenario),
        ..controller(connect_to(&ep))
    };
    let mut first = spawn(ctl.argv());
    until_mode(&mut states, RobotMode::Move, false);
    // 300 cycles of it (counted in states, not in time: a loaded machine runs slower)
    for _ in 0..300 {
        next_state(&mut states, Duration::from_secs(30));
    }
    first.0.kill().unwrap();
    let stopped = until_mode(&mut states, RobotMode::Reflex, true);
    assert_eq!(
        stopped.error,
        FrankaError::CommunicationConstraintsViolation
    );

    let out = recover();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "recovered from communication_constraints_violation"
    );
    until_mode(&mut states, RobotMode::Idle, true);
    let _second = spawn(ctl.argv());
    let moving = until_mode(&mut states, RobotMode::Move, false);
    assert_eq!(moving.error, FrankaError::None);
    for _ in 0..300 {
        next_state(&mut states, Duration::from_secs(30));
    }

    // Ctrl-C: the run ends and writes its report
    // SAFETY: kill(2) on our own child's pid, which has not been reaped yet.
    assert_eq!(unsafe { libc::kill(sim.0.id() as i32, libc::SIGINT) }, 0);
    assert!(wait(&mut sim, Duration::from_secs(30)).success());
    let r = read_report(&report);
    assert_eq!(
        r.robot_errors
            .iter()
            .map(|e| e.error.name())
            .collect::<Vec<_>>(),
        ["communication_constraints_violation"]
    );
    assert!(r.report.cycles > 500);
    assert!(
        r.report.time_series.is_empty(),
        "endless runs keep metrics only"
    );
    assert_eq!(r.final_mode, RobotMode::Move);
}

/// Ctrl-C ends a node even while its session is still connecting (the handler is installed
/// before zenoh opens), and the node reports what it did.
#[test]
fn ctrl_c_ends_a_node_that_is_still_connecting() {
    let ep = free_loopback_endpoint().unwrap(); // nobody listens there
    let mut ctl = Proc(
        Command::new(TWIN)
            .args(controller(connect_to(&ep)).argv())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill(2) on our own child's pid, which has not been reaped yet.
    assert_eq!(unsafe { libc::kill(ctl.0.id() as i32, libc::SIGINT) }, 0);
    assert!(wait(&mut ctl, Duration::from_secs(20)).success());
    let mut err = String::new();
    std::io::Read::read_to_string(ctl.0.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(err.contains("controller: 0 commands"), "{err}");
}
