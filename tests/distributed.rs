//! The nodes as separate processes over zenoh: the real `twin` binary (built by cargo for this
//! test) running `twin sim` and `twin controller`, joined over TCP on loopback, against the
//! same scenario in one process; a controller killed mid-run; a robot driven past each bound;
//! two network namespaces joined by a veth pair where the machine lets us create them.
//!
//! Compiled as an integration test of the `twin` package (see twin/Cargo.toml) so that cargo
//! builds the binary and hands its path over in `CARGO_BIN_EXE_twin`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use twin_bus::zenoh::{Session, Wait};
use twin_bus::{config_with, free_loopback_endpoint, open, Pub, Received, Sub};
use twin_model::{JointLimits, MotionCheck, MotionState, Vector7};
use twin_protocol::{
    topics, FrankaError, JointVelocityCommand, Prefix, RobotMode, RobotState, Stamp,
};
use twin_sim::{RunReport, Setting};

const TWIN: &str = env!("CARGO_BIN_EXE_twin");

/// Tests that run the twin on its real-time clock take turns: the machine has two cores, and
/// a stall of 20 ms is a `communication_constraints_violation` by design.
static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn real_time_turn() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Kills the process when the test ends, passed or not.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(args: &[&str]) -> Proc {
    Proc(
        Command::new(TWIN)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("twin binary"),
    )
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("twin-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn wait(p: &mut Proc, limit: Duration) -> std::process::ExitStatus {
    let until = Instant::now() + limit;
    loop {
        if let Some(s) = p.0.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < until, "process did not end in {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn read_report(path: &Path) -> RunReport {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Runs `twin ARGS --quiet --report FILE` to its end and reads the report.
fn twin_report(name: &str, args: &[&str]) -> RunReport {
    let path = tmp(name);
    let mut p = spawn(&[args, &["--quiet", "--report", path.to_str().unwrap()]].concat());
    assert!(
        wait(&mut p, Duration::from_secs(120)).success(),
        "twin {args:?}"
    );
    read_report(&path)
}

/// Everything that depends on the motion, not on timing.
fn assert_same_motion(a: &RunReport, b: &RunReport) {
    let (ra, rb) = (&a.report, &b.report);
    assert_eq!(ra.cycles, rb.cycles);
    assert_eq!(ra.status_counts, rb.status_counts);
    assert_eq!(ra.solver_counts, rb.solver_counts);
    assert_eq!(ra.min_distance_m, rb.min_distance_m);
    assert_eq!(ra.min_capsule_distance_m, rb.min_capsule_distance_m);
    assert_eq!(ra.ee_drift_position_m, rb.ee_drift_position_m);
    assert_eq!(a.robot_errors, b.robot_errors);
    assert_eq!(a.missed_cycles, b.missed_cycles);
    for (sa, sb) in ra.time_series.iter().zip(&rb.time_series) {
        assert_eq!(sa.t, sb.t);
        assert_eq!(sa.q, sb.q, "q at t = {}", sa.t);
        assert_eq!(sa.dq, sb.dq, "dq at t = {}", sa.t);
        assert_eq!(sa.status, sb.status);
    }
    assert_eq!(a.final_q, b.final_q);
}

#[test]
fn lockstep_gives_the_same_motion_in_one_process_and_as_separate_processes() {
    let cycles = "1500";
    // one process, one shared session
    let shared = twin_report("shared.json", &["run", "--lockstep", "--cycles", cycles]);
    assert_eq!(shared.report.cycles, 1500);
    assert_eq!(shared.setting, Setting::Shared);
    assert!(shared.robot_errors.is_empty(), "{:?}", shared.robot_errors);
    assert!(
        shared.report.null_space_active_fraction > 0.5,
        "the plane reached the arm"
    );

    // the twin and the controller as two processes over loopback TCP
    let ep = free_loopback_endpoint().unwrap();
    let split = tmp("split.json");
    let mut sim = spawn(&[
        "sim",
        "--lockstep",
        "--quiet",
        "--listen",
        &ep,
        "--cycles",
        cycles,
        "--report",
        split.to_str().unwrap(),
    ]);
    let _ctl = spawn(&["controller", "--connect", &ep]);
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    let split = read_report(&split);
    assert_same_motion(&shared, &split);
    assert!(split.loop_latency_us.p50 > 0.0);

    // and isolated sessions in one process
    let isolated = twin_report(
        "isolated.json",
        &["run", "--lockstep", "--isolated", "--cycles", cycles],
    );
    assert_same_motion(&shared, &isolated);
}

/// A test session on the twin's endpoint that records robot states.
fn observer(ep: &str) -> (Session, Sub<RobotState>) {
    let s = open(config_with(&[], &[ep.to_string()]).unwrap()).unwrap();
    let sub = Sub::<RobotState>::new(&s, &Prefix::default(), &topics::ROBOT_STATE).unwrap();
    (s, sub)
}

fn next_state(sub: &mut Sub<RobotState>, limit: Duration) -> RobotState {
    let until = Instant::now() + limit;
    loop {
        match sub.recv_timeout(Duration::from_millis(100)) {
            Received::Message(m) => return m,
            Received::Invalid(e) => panic!("invalid robot state: {e}"),
            Received::Timeout => assert!(Instant::now() < until, "no robot state in {limit:?}"),
        }
    }
}

/// A slow, steady end-effector motion: the arm moves, far from every bound.
fn slow_scenario() -> PathBuf {
    let path = tmp("slow.toml");
    let mut f = std::fs::File::create(&path).unwrap();
    writeln!(
        f,
        r#"name = "slow-line"
duration_s = 20.0
start = [0.0, -0.7854, 0.0, -2.3562, 0.0, 2.0071, 0.0]
method = {{ kind = "none" }}
ee_command = {{ kind = "twist", twist = [0.0, 0.02, 0.0, 0.0, 0.0, 0.0] }}
"#
    )
    .unwrap();
    path
}

#[test]
fn a_killed_controller_stops_the_robot_with_communication_constraints_violation() {
    let _turn = real_time_turn();
    let ep = free_loopback_endpoint().unwrap();
    let scenario = slow_scenario();
    let report = tmp("killed.json");
    let mut sim = spawn(&[
        "sim",
        "--quiet",
        "--listen",
        &ep,
        "--scenario",
        scenario.to_str().unwrap(),
        "--cycles",
        "4000",
        "--report",
        report.to_str().unwrap(),
    ]);
    let (_s, mut states) = observer(&ep);
    let mut ctl = spawn(&[
        "controller",
        "--connect",
        &ep,
        "--scenario",
        scenario.to_str().unwrap(),
    ]);
    // let it move for a while, then kill it
    loop {
        let s = next_state(&mut states, Duration::from_secs(30));
        assert_ne!(
            s.mode,
            RobotMode::Reflex,
            "reflex before the kill: {:?}",
            s.error
        );
        if s.mode == RobotMode::Move && s.time_s > 0.5 {
            assert!(s.dq.iter().any(|v| v.abs() > 1e-3), "the arm moves");
            break;
        }
    }
    ctl.0.kill().unwrap();
    ctl.0.wait().unwrap();

    // every state from here on: the robot extrapolates, raises the error, brakes within bounds
    let check = MotionCheck::new(JointLimits::panda());
    let mut prev: Option<RobotState> = None;
    let mut raised_at = None;
    loop {
        let s = next_state(&mut states, Duration::from_secs(10));
        if let Some(p) = &prev {
            if s.seq == p.seq + 1 {
                let before = MotionState {
                    q: Vector7::from(p.q),
                    dq: Vector7::from(p.dq),
                    ddq: Vector7::from(p.ddq_c),
                };
                if let Err(v) = check.check(&before, &Vector7::from(s.dq)) {
                    panic!("the stop broke a bound at seq {}: {v}", s.seq);
                }
            }
        }
        if s.mode == RobotMode::Reflex && raised_at.is_none() {
            assert_eq!(s.error, FrankaError::CommunicationConstraintsViolation);
            raised_at = Some(s.seq);
        }
        if raised_at.is_some() && s.dq.iter().all(|v| v.abs() < 1e-9) {
            break;
        }
        prev = Some(s);
    }
    assert!(wait(&mut sim, Duration::from_secs(30)).success());
    let r = read_report(&report);
    assert_eq!(
        r.robot_errors.first().map(|e| e.error.name()),
        Some("communication_constraints_violation")
    );
    assert!(r.missed_cycles > 20);
    assert_eq!(r.final_mode, RobotMode::Reflex);
}

/// The test plays the controller in lockstep: each command answers one state.
struct Driver {
    _session: Session,
    states: Sub<RobotState>,
    commands: Pub<JointVelocityCommand>,
    last: RobotState,
}

impl Driver {
    fn new(ep: &str) -> Self {
        let (session, mut states) = observer(ep);
        let commands =
            Pub::<JointVelocityCommand>::new(&session, &Prefix::default(), &topics::ROBOT_COMMAND)
                .unwrap();
        let last = next_state(&mut states, Duration::from_secs(30));
        Driver {
            _session: session,
            states,
            commands,
            last,
        }
    }

    /// Sends `dq` for the latest state and returns the state that follows the cycle that
    /// took it (an idle twin moves on to a new state if a command comes late: send again).
    fn send(&mut self, dq: [f64; 7]) -> RobotState {
        loop {
            let seq = self.last.seq;
            self.commands
                .put(&JointVelocityCommand {
                    seq,
                    controller_id: 77,
                    stamp: Stamp::now(),
                    dq,
                    finished: false,
                })
                .unwrap();
            let s = loop {
                let s = next_state(&mut self.states, Duration::from_secs(10));
                if s.seq > seq {
                    break s;
                }
            };
            self.last = s;
            if s.last_command_seq == seq {
                return s;
            }
        }
    }

    /// Waits for the robot to stand, then asks for recovery over the queryable.
    fn recover(&mut self, session_ep: &str) {
        while self.last.dq.iter().any(|v| v.abs() > 1e-12) || self.last.mode != RobotMode::Reflex {
            self.last = next_state(&mut self.states, Duration::from_secs(10));
        }
        let s = open(config_with(&[], &[session_ep.to_string()]).unwrap()).unwrap();
        let reply = twin_sim::request_recovery(&s, &Prefix::default(), Duration::from_secs(5))
            .unwrap()
            .expect("the twin answers recovery requests");
        assert!(reply.recovered, "{}", reply.message);
        loop {
            self.last = next_state(&mut self.states, Duration::from_secs(10));
            if self.last.mode == RobotMode::Idle {
                break;
            }
        }
        let _ = s.close().wait();
    }
}

#[test]
fn commands_breaking_each_bound_raise_its_libfranka_error_over_zenoh() {
    let ep = free_loopback_endpoint().unwrap();
    // start one millimetre-scale step short of joint 4's upper limit (-0.0698 rad)
    let path = tmp("near-limit.toml");
    std::fs::write(
        &path,
        "name = \"near-limit\"\nduration_s = 100.0\nstart = [0.0, -0.7854, 0.0, -0.0718, 0.0, 2.0071, 0.0]\nmethod = { kind = \"none\" }\n",
    )
    .unwrap();
    let _sim = spawn(&[
        "sim",
        "--lockstep",
        "--quiet",
        "--listen",
        &ep,
        "--scenario",
        path.to_str().unwrap(),
    ]);
    let mut d = Driver::new(&ep);

    let mut dq = [0.0; 7];
    dq[1] = 3.0; // over joint 2's 2.175 rad/s
    let s = d.send(dq);
    assert_eq!(
        s.error,
        FrankaError::JointMotionGeneratorVelocityLimitsViolation
    );
    assert_eq!(s.mode, RobotMode::Reflex);
    d.recover(&ep);

    let mut dq = [0.0; 7];
    dq[1] = 0.1; // 100 rad/s^2 in one cycle, over 7.5
    assert_eq!(
        d.send(dq).error,
        FrankaError::JointMotionGeneratorVelocityDiscontinuity
    );
    d.recover(&ep);

    let mut dq = [0.0; 7];
    dq[1] = 0.005; // 5 rad/s^2 from rest: jerk 5000 rad/s^3, over 3750
    assert_eq!(
        d.send(dq).error,
        FrankaError::JointMotionGeneratorAccelerationDiscontinuity
    );
    d.recover(&ep);

    // creep joint 4 into its limit within every rate bound
    let mut dq = [0.0f64; 7];
    let mut error = FrankaError::None;
    for _ in 0..2000 {
        dq[3] = (dq[3] + 0.0005).min(0.05);
        let s = d.send(dq);
        if s.mode == RobotMode::Reflex {
            error = s.error;
            break;
        }
    }
    assert_eq!(
        error,
        FrankaError::JointMotionGeneratorPositionLimitsViolation
    );
}

#[test]
fn twin_echo_prints_live_decoded_states_of_a_run() {
    let _turn = real_time_turn();
    let ep = free_loopback_endpoint().unwrap();
    let _run = spawn(&["run", "--quiet", "--listen", &ep, "--cycles", "20000"]);
    let out = Command::new(TWIN)
        .args([
            "echo",
            "twin/robot/state",
            "--connect",
            &ep,
            "--count",
            "3",
            "--timeout-s",
            "60",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3, "{text}");
    for l in &lines {
        assert_eq!(l["key"], "twin/robot/state");
        assert_eq!(l["message"]["type"], "RobotState");
        assert_eq!(l["message"]["q"].as_array().unwrap().len(), 7);
    }
}

/// Network namespaces joined by a veth pair: the twin in one, the controller in the other.
struct Netns(Vec<String>);

impl Drop for Netns {
    fn drop(&mut self) {
        for n in &self.0 {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
    }
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("cannot run ip: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

fn make_namespaces(a: &str, b: &str) -> Result<Netns, String> {
    let guard = Netns(vec![a.into(), b.into()]);
    ip(&["netns", "add", a])?;
    ip(&["netns", "add", b])?;
    let (va, vb) = (format!("{a}v"), format!("{b}v"));
    ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
    ip(&["link", "set", &va, "netns", a])?;
    ip(&["link", "set", &vb, "netns", b])?;
    ip(&["-n", a, "addr", "add", "10.77.0.1/24", "dev", &va])?;
    ip(&["-n", b, "addr", "add", "10.77.0.2/24", "dev", &vb])?;
    for (ns, dev) in [(a, &va), (b, &vb)] {
        ip(&["-n", ns, "link", "set", dev, "up"])?;
        ip(&["-n", ns, "link", "set", "lo", "up"])?;
    }
    Ok(guard)
}

#[test]
fn twin_and_controller_in_two_network_namespaces() {
    let id = std::process::id() % 100_000;
    let (a, b) = (format!("twa{id}"), format!("twb{id}"));
    let _ns = match make_namespaces(&a, &b) {
        Ok(ns) => ns,
        Err(reason) => {
            println!("SKIPPED: network namespaces unavailable here ({reason})");
            return;
        }
    };
    let report = tmp("netns.json");
    let mut sim = Proc(
        Command::new("ip")
            .args(["netns", "exec", &a, TWIN, "sim", "--lockstep", "--quiet"])
            .args([
                "--listen",
                "tcp/10.77.0.1:7447",
                "--cycles",
                "800",
                "--report",
            ])
            .arg(&report)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let _ctl = Proc(
        Command::new("ip")
            .args([
                "netns",
                "exec",
                &b,
                TWIN,
                "controller",
                "--connect",
                "tcp/10.77.0.1:7447",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    let r = read_report(&report);
    assert_eq!(r.report.cycles, 800);
    assert_eq!(r.missed_cycles, 0);
    assert!(r.robot_errors.is_empty());

    // the same 800 cycles in one process move the arm identically
    let local = twin_report(
        "netns-local.json",
        &["run", "--lockstep", "--cycles", "800"],
    );
    assert_same_motion(&local, &r);
}

#[test]
fn garbage_commands_are_refused_and_counted_and_the_run_goes_on() {
    let _turn = real_time_turn();
    // garbage on the command key: counted as invalid, the run completes without a reflex
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp("garbage.json");
    let scenario = slow_scenario();
    let mut run = spawn(&[
        "run",
        "--quiet",
        "--listen",
        &ep,
        "--cycles",
        "3000",
        "--report",
        report.to_str().unwrap(),
        scenario.to_str().unwrap(),
    ]);
    let (s, mut states) = observer(&ep);
    next_state(&mut states, Duration::from_secs(30)); // routes are up both ways
    let publisher = s
        .declare_publisher("twin/robot/command")
        .encoding("application/cdr;twin.JointVelocityCommand/1")
        .wait()
        .unwrap();
    for _ in 0..50 {
        publisher.put(vec![0xffu8; 40]).wait().unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(wait(&mut run, Duration::from_secs(120)).success());
    let r = read_report(&report);
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
    assert_eq!(r.report.cycles, 3000);
    assert!(r.invalid_samples > 0, "the garbage was seen and refused");
}

#[test]
fn nodes_meet_through_a_twin_router() {
    let ep = free_loopback_endpoint().unwrap();
    let _router = spawn(&["router", "--listen", &ep]);
    let report = tmp("router.json");
    // both nodes are clients of the router: neither listens, the router joins them
    let mut sim = spawn(&[
        "sim",
        "--lockstep",
        "--quiet",
        "--mode",
        "client",
        "--connect",
        &ep,
        "--cycles",
        "500",
        "--report",
        report.to_str().unwrap(),
    ]);
    let _ctl = spawn(&["controller", "--mode", "client", "--connect", &ep]);
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    let r = read_report(&report);
    assert_eq!(r.report.cycles, 500);
    assert_eq!(r.missed_cycles, 0);
    assert!(r.loop_latency_us.p50 > 0.0);
}

/// The README's first command, shortened: the default scenario in real time, one process.
#[test]
fn twin_run_with_no_flags_runs_the_default_scenario_in_real_time() {
    let _turn = real_time_turn();
    let report = tmp("default.json");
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
    assert!(
        text.starts_with("plane-nsbm (nsbm, shared real_time): 1500 cycles"),
        "{text}"
    );
    let r = read_report(&report);
    assert_eq!(r.stepping, twin_protocol::Stepping::RealTime);
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
    assert_eq!(r.report.limit_violations, 0);
    assert!(r.report.null_space_active_fraction > 0.5);
    assert!(r.loop_latency_us.p50 > 0.0 && r.loop_latency_us.p50 < 1000.0);
}

/// FCI takes one control connection: a second controller's commands are refused, counted, and
/// change nothing.
#[test]
fn a_second_controller_is_refused_and_changes_nothing() {
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp("two-controllers.json");
    let mut sim = spawn(&[
        "sim",
        "--lockstep",
        "--quiet",
        "--listen",
        &ep,
        "--cycles",
        "8000",
        "--report",
        report.to_str().unwrap(),
    ]);
    let (_s, mut states) = observer(&ep);
    let _first = spawn(&["controller", "--connect", &ep]);
    // the second joins once the first has taken the robot
    while next_state(&mut states, Duration::from_secs(30)).mode != RobotMode::Move {}
    let _second = spawn(&["controller", "--connect", &ep]);
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    let two = read_report(&report);
    assert!(two.foreign_commands > 0, "the second controller was heard");
    let one = twin_report(
        "one-controller.json",
        &["run", "--lockstep", "--cycles", "8000"],
    );
    assert_eq!(one.foreign_commands, 0);
    assert_same_motion(&one, &two);
}

/// An endless `twin sim`: its controller dies, the robot stops, `twin recover` clears the
/// reflex, a new controller takes over, and Ctrl-C ends the run with its report.
#[test]
fn an_endless_twin_recovers_and_takes_a_new_controller() {
    let _turn = real_time_turn();
    let ep = free_loopback_endpoint().unwrap();
    let scenario = slow_scenario();
    let sc = scenario.to_str().unwrap();
    let report = tmp("endless.json");
    let mut sim = spawn(&[
        "sim",
        "--quiet",
        "--listen",
        &ep,
        "--scenario",
        sc,
        "--cycles",
        "0",
        "--report",
        report.to_str().unwrap(),
    ]);
    let (_s, mut states) = observer(&ep);
    let until_mode = |states: &mut Sub<RobotState>, mode: RobotMode, still: bool| loop {
        let s = next_state(states, Duration::from_secs(30));
        if s.mode == mode && (!still || s.dq.iter().all(|v| v.abs() < 1e-12)) {
            return s;
        }
    };
    let recover = || {
        Command::new(TWIN)
            .args(["recover", "--connect", &ep])
            .output()
            .unwrap()
    };
    let out = recover();
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "no error to clear"
    );

    let mut first = spawn(&["controller", "--connect", &ep, "--scenario", sc]);
    until_mode(&mut states, RobotMode::Move, false);
    std::thread::sleep(Duration::from_millis(300));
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
    let _second = spawn(&["controller", "--connect", &ep, "--scenario", sc]);
    let moving = until_mode(&mut states, RobotMode::Move, false);
    assert_eq!(moving.error, FrankaError::None);
    std::thread::sleep(Duration::from_millis(300));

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
            .args(["controller", "--connect", &ep])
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
