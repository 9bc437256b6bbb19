//! The nodes as separate processes over zenoh: the real `twin` binary (built by cargo for this
//! test) running `twin sim` and `twin controller`, joined over TCP on loopback, against the
//! same scenario in one process; a controller killed mid-run; a robot driven past each bound;
//! two network namespaces joined by a veth pair where the machine lets us create them.
//!
//! Compiled as an integration test of the `twin` package (see twin/Cargo.toml) so that cargo
//! builds the binary and hands its path over in `CARGO_BIN_EXE_twin`.

mod dynamic;
mod examples;
mod faults;
mod fci;
mod fci_cartesian;
mod fci_check;
mod fci_model;
mod fci_torque;
mod foxglove;
mod foxglove_ws;
mod franka;
mod franka_bytes;
mod human;
mod lifecycle;
mod live;
mod lockstep;
mod network;
mod outages;
mod outages_link;
mod plot;
mod record;
mod ros2;
mod security;

pub(crate) use std::ffi::{OsStr, OsString};
pub(crate) use std::io::Write;
pub(crate) use std::path::{Path, PathBuf};
pub(crate) use std::process::{Child, Command, Stdio};
pub(crate) use std::time::{Duration, Instant};

pub(crate) use controller::node::ControllerArgs;
pub(crate) use human_tracker::cli::ReplayArgs;
pub(crate) use human_tracker::operator::OperatorArgs;
pub(crate) use twin::check::CheckArgs;
pub(crate) use twin::cli::{
    CompareArgs, CompareGuidingArgs, EchoArgs, ExpectedMotionArgs, FrameArg, PlotArgs, RecordArgs,
    RunArgs, ScenarioRunArgs, SimArgs,
};
pub(crate) use twin_bus::zenoh::{Session, Wait};
pub(crate) use twin_bus::{
    config_with, free_loopback_endpoint, open, Mode, Pub, Received, Sub, ZenohArgs,
};
pub(crate) use twin_model::{JointLimits, MotionCheck, MotionState, Vector7};
pub(crate) use twin_node::{RunReport, Setting};
pub(crate) use twin_protocol::{
    topics, FrankaError, JointVelocityCommand, Prefix, RobotMode, RobotState, Stamp,
};

pub(crate) const TWIN: &str = env!("CARGO_BIN_EXE_twin");

/// Tests that run the twin on its real-time clock take turns: the machine has two cores, and
/// a stall of 20 ms is a `communication_constraints_violation` by design.
pub(crate) static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

pub(crate) fn real_time_turn() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Kills the process when the test ends, passed or not.
pub(crate) struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The options clap gives `argv` (none: the defaults), for a test to start a struct literal
/// from: `SimArgs { lockstep: true, ..parsed(&[]) }` (not `..Default::default()`, which for
/// `ZenohArgs` is an empty prefix, not the command line's `twin`).
pub(crate) fn parsed<T: clap::Args>(argv: &[&str]) -> T {
    let matches = T::augment_args(clap::Command::new("twin"))
        .try_get_matches_from(std::iter::once("twin").chain(argv.iter().copied()))
        .unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    <T as clap::FromArgMatches>::from_arg_matches(&matches).unwrap()
}

/// The options a subcommand has when none is given.
pub(crate) fn defaults<T: clap::Args>() -> T {
    parsed(&[])
}

/// A `twin` subcommand's typed options. Its command line is the subcommand (the struct's `NAME`
/// where it has one, the name the binary gives it) and the options' own `to_args` (each parsed
/// back into equal options by a unit test beside its struct, and through the binary's whole
/// command line by one in its main.rs), so an option renamed or removed fails to compile here
/// instead of failing at run time.
pub(crate) trait Twin {
    fn argv(&self) -> Vec<OsString>;
}

/// `twin SUBCOMMAND... ARGS`.
pub(crate) fn line(subcommand: &[&str], args: Vec<OsString>) -> Vec<OsString> {
    subcommand.iter().map(OsString::from).chain(args).collect()
}

impl Twin for RunArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for CompareArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for SimArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for EchoArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for RecordArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

/// `twin replay` (of a recording over zenoh; `ReplayArgs` here is the human tracker's).
impl Twin for twin::cli::ReplayArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for PlotArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for ScenarioRunArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&["scenario", Self::NAME], self.to_args())
    }
}

impl Twin for CompareGuidingArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for ExpectedMotionArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for twin::cli::FrankaArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for CheckArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&[Self::NAME], self.to_args())
    }
}

impl Twin for ControllerArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&["controller"], self.to_args())
    }
}

impl Twin for OperatorArgs {
    fn argv(&self) -> Vec<OsString> {
        line(&["operator"], self.to_args())
    }
}

impl Twin for human_tracker::cli::Command {
    fn argv(&self) -> Vec<OsString> {
        line(&["human-tracker"], self.to_args())
    }
}

impl Twin for ReplayArgs {
    fn argv(&self) -> Vec<OsString> {
        human_tracker::cli::Command::Replay { args: self.clone() }.argv()
    }
}

/// `twin router`: its options are the zenoh ones.
pub(crate) fn router_line(zenoh: &ZenohArgs) -> Vec<OsString> {
    line(&["router"], zenoh.to_args())
}

/// `twin recover`: the zenoh options (its `--timeout-s` left at its default).
pub(crate) fn recover_line(zenoh: &ZenohArgs) -> Vec<OsString> {
    line(&["recover"], zenoh.to_args())
}

/// The zenoh options of a node that connects to `ep`.
pub(crate) fn connect_to(ep: &str) -> ZenohArgs {
    ZenohArgs {
        connect: vec![ep.into()],
        ..defaults()
    }
}

/// The zenoh options of a node that listens on `ep`.
pub(crate) fn listen_on(ep: &str) -> ZenohArgs {
    ZenohArgs {
        listen: vec![ep.into()],
        ..defaults()
    }
}

/// The zenoh options of a client of the router on `ep`.
pub(crate) fn client_of(ep: &str) -> ZenohArgs {
    ZenohArgs {
        mode: Some(Mode::Client),
        ..connect_to(ep)
    }
}

/// `twin controller` with these zenoh options, the rest its defaults.
pub(crate) fn controller(zenoh: ZenohArgs) -> ControllerArgs {
    ControllerArgs {
        zenoh,
        ..defaults()
    }
}

/// `twin operator` with these zenoh options, the rest its defaults.
pub(crate) fn operator(zenoh: ZenohArgs) -> OperatorArgs {
    OperatorArgs {
        zenoh,
        ..defaults()
    }
}

/// `twin human-tracker replay FILE`, the rest its defaults.
pub(crate) fn tracker(file: &str) -> ReplayArgs {
    parsed(&[file])
}

/// `twin record --out FILE` of everything on `ep`, the rest its defaults, for a test to add to.
pub(crate) fn record_from(ep: &str, out: &Path) -> RecordArgs {
    RecordArgs {
        zenoh: connect_to(ep),
        ..parsed(&["--out", out.to_str().unwrap()])
    }
}

/// `twin record --repair CUT --out FILE`.
pub(crate) fn repair_of(cut: &Path, out: &Path) -> RecordArgs {
    RecordArgs {
        repair: Some(cut.into()),
        ..parsed(&["--out", out.to_str().unwrap()])
    }
}

/// `twin scenario run FILE --quiet --report REPORT`: the ideal arm, without zenoh.
pub(crate) fn ideal_run(file: &str, report: &Path) -> ScenarioRunArgs {
    ScenarioRunArgs {
        file: Some(file.into()),
        report: Some(report.into()),
        quiet: true,
    }
}

/// `twin run FILE --lockstep`.
pub(crate) fn lockstep_run(file: &str) -> RunArgs {
    RunArgs {
        file: Some(file.into()),
        lockstep: true,
        ..defaults()
    }
}

/// `twin ARGS` in the background, its output discarded (a run other processes join).
pub(crate) fn spawn_silent(args: impl IntoIterator<Item = impl AsRef<OsStr>>) -> Proc {
    Proc(
        Command::new(TWIN)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("twin binary"),
    )
}

pub(crate) use twin_tests::{python_or_skip, reference_missing};

/// A finished process's stdout, once it is known to have succeeded (else both streams shown).
pub(crate) fn succeeded(o: &std::process::Output) -> String {
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

pub(crate) fn spawn(args: impl IntoIterator<Item = impl AsRef<OsStr>>) -> Proc {
    Proc(
        Command::new(TWIN)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("twin binary"),
    )
}

/// `twin sim --lockstep --quiet --listen EP --cycles N --report FILE`, for a test to add to.
pub(crate) fn lockstep_sim(ep: &str, cycles: usize, report: &Path) -> SimArgs {
    SimArgs {
        lockstep: true,
        cycles: Some(cycles),
        ..real_time_sim(ep, report)
    }
}

/// `twin sim --quiet --listen EP --report FILE` in real time, for a test to add to
/// (`--cycles`, a scenario, `--fci HOST`).
pub(crate) fn real_time_sim(ep: &str, report: &Path) -> SimArgs {
    SimArgs {
        zenoh: listen_on(ep),
        quiet: true,
        report: Some(report.into()),
        ..defaults()
    }
}

pub(crate) fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("twin-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

pub(crate) fn wait(p: &mut Proc, limit: Duration) -> std::process::ExitStatus {
    let until = Instant::now() + limit;
    loop {
        if let Some(s) = p.0.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < until, "process did not end in {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Ctrl-C to a run (`--cycles 0` runs until then), which must end well.
pub(crate) fn interrupt(p: &mut Proc) {
    // SAFETY: kill(2) on our own child's pid, which has not been reaped yet.
    assert_eq!(unsafe { libc::kill(p.0.id() as i32, libc::SIGINT) }, 0);
    assert!(wait(p, Duration::from_secs(30)).success());
}

pub(crate) fn read_report(path: &Path) -> RunReport {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Runs `twin run ARGS --quiet --report FILE` to its end and reads the report.
pub(crate) fn twin_report(name: &str, args: RunArgs) -> RunReport {
    let path = tmp(name);
    let args = RunArgs {
        quiet: true,
        report: Some(path.clone()),
        ..args
    };
    let mut p = spawn(args.argv());
    assert!(
        wait(&mut p, Duration::from_secs(120)).success(),
        "twin {:?}",
        args.argv()
    );
    read_report(&path)
}

/// Everything that depends on the motion, not on timing.
pub(crate) fn assert_same_motion(a: &RunReport, b: &RunReport) {
    assert_same_report_motion(&a.report, &b.report);
    assert_eq!(a.robot_errors, b.robot_errors);
    assert_eq!(a.missed_cycles, b.missed_cycles);
    assert_eq!(a.final_q, b.final_q);
}

/// The motion and the metrics that follow from it, cycle by cycle, bit for bit.
pub(crate) fn assert_same_report_motion(ra: &twin_world::Report, rb: &twin_world::Report) {
    assert_eq!(ra.scenario, rb.scenario);
    assert_eq!(ra.cycles, rb.cycles);
    assert_eq!(ra.status_counts, rb.status_counts);
    assert_eq!(ra.solver_counts, rb.solver_counts);
    assert_eq!(ra.min_distance_m, rb.min_distance_m);
    assert_eq!(ra.min_capsule_distance_m, rb.min_capsule_distance_m);
    assert_eq!(ra.ee_drift_position_m, rb.ee_drift_position_m);
    assert_eq!(ra.ee_drift_orientation_rad, rb.ee_drift_orientation_rad);
    assert_eq!(ra.mean_distance_increase_m, rb.mean_distance_increase_m);
    assert_eq!(ra.time_series.len(), rb.time_series.len());
    for (sa, sb) in ra.time_series.iter().zip(&rb.time_series) {
        assert_eq!(sa.t, sb.t);
        assert_eq!(sa.q, sb.q, "q at t = {}", sa.t);
        assert_eq!(sa.dq, sb.dq, "dq at t = {}", sa.t);
        assert_eq!(sa.distance, sb.distance, "distance at t = {}", sa.t);
        assert_eq!(
            sa.coefficients, sb.coefficients,
            "coefficients at t = {}",
            sa.t
        );
        assert_eq!(sa.status, sb.status);
    }
}

pub(crate) fn shipped(name: &str) -> String {
    format!(
        "{}/../../data/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// A test session on the twin's endpoint that records robot states.
pub(crate) fn observer(ep: &str) -> (Session, Sub<RobotState>) {
    let s = open(config_with(&[], &[ep.to_string()]).unwrap()).unwrap();
    let sub = Sub::<RobotState>::new(&s, &Prefix::default(), &topics::ROBOT_STATE).unwrap();
    (s, sub)
}

pub(crate) fn next_state(sub: &mut Sub<RobotState>, limit: Duration) -> RobotState {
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
pub(crate) fn slow_scenario() -> PathBuf {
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
