//! `twin run`: the twin, the controller and a human tracker per person for one scenario, in one
//! process on one shared zenoh session (default), on isolated sessions over loopback TCP
//! (`--isolated`), or as separate processes (`--split`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use controller::node::{NodeConfig, NodeStats};
use human_tracker::node::{Clock, ReplayConfig};
use human_tracker::SuitRecording;
use twin_bus::zenoh::Session;
use twin_bus::{config_with, open};
use twin_lab::resolve;
pub use twin_lab::{PersonFile, PersonRun, Placement, Selection};
pub use twin_node::Setting;
use twin_node::{RunReport, SimNodeConfig};
use twin_protocol::{Prefix, Stepping};
use twin_world::Scenario;

mod split;
mod summary;
use split::split;
pub use summary::{label, summary};

/// A run's options.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The scenario and what replaces parts of it (method, people, payload, admittance).
    pub selection: Selection,
    pub stepping: Stepping,
    pub setting: Setting,
    /// Extra endpoints the run listens on, so outside tools can join.
    pub listen: Vec<String>,
    /// How isolated sessions and split processes join on this host.
    pub link: twin_bus::LocalLink,
    /// `--split` with the lab's zenoh configurations: a router from `DIR/router.json5`, each
    /// node a client with its own `DIR/NODE.json5`.
    pub zenoh_config_dir: Option<PathBuf>,
    pub prefix: Prefix,
    /// Cycles to run (default: the scenario's duration).
    pub cycles: Option<usize>,
    /// The `twin` executable for `--split` (default: this one).
    pub exe: Option<PathBuf>,
    /// Record every message of the run into this MCAP file.
    pub record: Option<PathBuf>,
    /// Serve the run live to the Foxglove app at this `HOST:PORT`.
    pub foxglove: Option<String>,
    /// Publish `/joint_states` and `/wrench` for ROS 2 (rmw_zenoh) on this domain.
    pub ros2: Option<u32>,
    /// A libfranka program drives the arm through the twin's FCI server at this address, in
    /// place of the project's controller.
    pub fci: Option<std::net::SocketAddr>,
    /// A real arm in the twin's place, through the bridge (`twin franka`), with this scenario's
    /// world, people and operator around it.
    pub robot: Option<RobotBridge>,
    /// Live people from a suit's stream, tracked by a live node in the run's process.
    pub live: Option<human_tracker::cli::LiveArgs>,
    /// Lockstep: a run whose messages and recording repeat byte for byte (the controller's
    /// solve times on the twin's clock, its id fixed; the recording by the messages' stamps).
    pub repeatable: bool,
}

/// `twin run --robot`: the arm the bridge connects to, and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotBridge {
    pub address: std::net::SocketAddr,
    pub version: Option<franka_fci::Version>,
    pub realtime: twin_franka::node::Realtime,
}

impl Default for RunOptions {
    /// The default run: the embedded scenario in real time on one shared session, nothing
    /// replaced, recorded or served.
    fn default() -> Self {
        RunOptions {
            selection: Selection::default(),
            stepping: Stepping::RealTime,
            setting: Setting::Shared,
            listen: vec![],
            link: twin_bus::LocalLink::default(),
            zenoh_config_dir: None,
            prefix: Prefix::default(),
            cycles: None,
            exe: None,
            record: None,
            foxglove: None,
            ros2: None,
            fci: None,
            robot: None,
            live: None,
            repeatable: false,
        }
    }
}

/// The human trackers' configuration for a run.
fn tracker_cfg(p: &PersonRun, opts: &RunOptions) -> ReplayConfig {
    ReplayConfig {
        prefix: opts.prefix.clone(),
        person: p.id.clone(),
        placement: p.placement,
        clock: match opts.stepping {
            Stepping::Lockstep => Clock::Twin,
            Stepping::RealTime => Clock::Wall,
        },
        // a person stays for the whole run unless they leave
        looped: true,
        max_frames: None,
        leave_at_s: p.leave_s,
        pause: None,
    }
}

/// Runs a scenario on the twin with the controller node; `progress(cycle, total)`.
/// `stop` ends the run early (its report covers the cycles run).
pub fn run(
    opts: &RunOptions,
    progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunReport> {
    let (scenario, people, recordings) = resolve(&opts.selection)?;
    if people.len() > controller::MAX_PEOPLE {
        eprintln!(
            "{} people: the controller holds {} at most; while more are tracked the arm stays \
             in a protective stop",
            people.len(),
            controller::MAX_PEOPLE
        );
    }
    if let Some(m) = controller::ScenarioController::new(&scenario)?.uncompensated_tool() {
        eprintln!(
            "{m} kg hang beyond the wrist sensor and no compensation is loaded ([compensation] \
             or --payload FILE from `twin identify-payload`): the admittance will move the arm \
             under their weight"
        );
    }
    let mut sim_cfg = SimNodeConfig::new(scenario.clone(), opts.prefix.clone(), opts.stepping);
    sim_cfg.repeatable = opts.repeatable;
    if let Some(a) = opts.fci {
        // the program drives: the twin runs until stopped, as a robot does
        sim_cfg.fci = Some(a);
        sim_cfg.cycles = 0;
        eprintln!(
            "twin fci: a robot for libfranka at {} (robot server versions 5 and 10) in `{}`; \
             Ctrl-C to stop",
            a.ip(),
            scenario.name
        );
    }
    if let Some(c) = opts.cycles {
        sim_cfg.cycles = c;
    }
    let (twin, ctl, sessions) = match opts.setting {
        Setting::Shared => {
            let session =
                open(config_with(&opts.listen, &[])?).context("opening the shared session")?;
            let sessions = vec![session.clone(); people.len() + 1];
            (session.clone(), session, sessions)
        }
        Setting::Isolated => isolated_sessions(opts, &people, scenario.operator.is_some())?,
        Setting::Split if opts.ros2.is_some() => bail!(
            "--ros2 bridges the run's own session: with --split, run `twin ros2 \
             --connect ENDPOINT` beside the run (it joins the run's --listen endpoint)"
        ),
        Setting::Split if opts.foxglove.is_some() => bail!(
            "--foxglove serves the run's own session: with --split, run `twin viz \
             --connect ENDPOINT` beside the run (it joins the run's --listen endpoint)"
        ),
        Setting::Split if opts.record.is_some() => bail!(
            "--record records on the run's own session: with --split, run `twin record \
             --connect ENDPOINT` beside the run (it joins the run's --listen endpoint)"
        ),
        Setting::Split => return split(opts, &scenario, &people, &sim_cfg),
        Setting::External => bail!("a run starts its own nodes: use `twin sim` for a twin alone"),
    };
    // in one process: the bridges join the twin's session, every node runs on a thread
    let recording = start_recording(&twin, opts, &scenario)?;
    let viz = start_viz(&twin, opts)?;
    let ros2 = start_ros2(&twin, opts)?;
    let trackers = Trackers::new(&people, recordings, sessions);
    let r = in_process(
        &twin, &ctl, scenario, &sim_cfg, opts, trackers, progress, stop,
    );
    finish_recording(recording)?;
    say_drops(viz.as_ref(), ros2.as_ref());
    r
}

/// `--isolated`: the twin's session listening on a free loopback endpoint, and the
/// controller's, each person's and the operator's (if any) sessions connected to it.
fn isolated_sessions(
    opts: &RunOptions,
    people: &[PersonRun],
    operator: bool,
) -> Result<(Session, Session, Vec<Session>)> {
    let ep = twin_bus::free_local_endpoint(opts.link)?;
    let mut listen = vec![ep.clone()];
    listen.extend(opts.listen.iter().cloned());
    let twin = open(config_with(&listen, &[])?).context("opening the twin's session")?;
    let connect = || open(config_with(&[], std::slice::from_ref(&ep))?);
    let ctl = connect().context("opening the controller's session")?;
    let mut sessions = Vec::new();
    for p in people {
        sessions
            .push(connect().with_context(|| format!("opening the session of person `{}`", p.id))?);
    }
    if operator {
        sessions.push(connect().context("opening the operator's session")?);
    }
    Ok((twin, ctl, sessions))
}

/// Starts recording the run on `session` when asked: the scenario attached, nothing dropped
/// in lockstep (the run waits for the disk), drops counted in real time.
fn start_recording(
    session: &twin_bus::zenoh::Session,
    opts: &RunOptions,
    scenario: &Scenario,
) -> Result<Option<bridges::Recording>> {
    let Some(out) = &opts.record else {
        return Ok(None);
    };
    let mut cfg = bridges::RecordConfig::new(out, opts.prefix.clone());
    cfg.overflow = match opts.stepping {
        Stepping::Lockstep => bridges::Overflow::Block,
        Stepping::RealTime => bridges::Overflow::Drop,
    };
    cfg.repeatable = opts.repeatable;
    cfg.scenario = Some(twin_protocol::ScenarioReply {
        stamp: twin_protocol::Stamp::now(),
        name: scenario.name.clone(),
        toml: scenario.to_toml(),
    });
    let r = bridges::Recording::start(session, cfg)
        .with_context(|| format!("recording into {}", out.display()))?;
    Ok(Some(r))
}

/// Starts the live Foxglove view on `session` when asked, and says where it listens.
fn start_viz(
    session: &twin_bus::zenoh::Session,
    opts: &RunOptions,
) -> Result<Option<bridges::viz::Viz>> {
    let Some(addr) = &opts.foxglove else {
        return Ok(None);
    };
    let mut cfg = bridges::viz::VizConfig::new(opts.prefix.clone());
    cfg.addr = addr.clone();
    let viz = bridges::viz::Viz::start(session, &cfg)?;
    let host = addr.rsplit_once(':').map_or("127.0.0.1", |(h, _)| h);
    eprintln!(
        "Foxglove: open ws://{host}:{} in the Foxglove app",
        viz.port()
    );
    Ok(Some(viz))
}

/// Says what the live view and the ROS 2 bridge dropped (their queues full), if anything.
fn say_drops(viz: Option<&bridges::viz::Viz>, ros2: Option<&bridges::ros2::Ros2Bridge>) {
    let viz = viz.map_or(0, |v| v.dropped());
    if viz > 0 {
        eprintln!("the Foxglove view dropped {viz} samples (its queue was full)");
    }
    let ros2 = ros2.map_or(0, |b| b.dropped());
    if ros2 > 0 {
        eprintln!("the ROS 2 bridge dropped {ros2} samples (its queue was full)");
    }
}

/// Starts the ROS 2 bridge on `session` when asked.
fn start_ros2(
    session: &twin_bus::zenoh::Session,
    opts: &RunOptions,
) -> Result<Option<bridges::ros2::Ros2Bridge>> {
    let Some(domain) = opts.ros2 else {
        return Ok(None);
    };
    let mut cfg = bridges::ros2::Ros2Config::new(opts.prefix.clone());
    cfg.domain_id = domain;
    let b = bridges::ros2::Ros2Bridge::start(session, &cfg)?;
    eprintln!("ROS 2 (rmw_zenoh, domain {domain}): /joint_states, /wrench");
    Ok(Some(b))
}

/// Ends a run's recording and says what it holds.
fn finish_recording(recording: Option<bridges::Recording>) -> Result<()> {
    let Some(r) = recording else { return Ok(()) };
    let path = r.path().to_path_buf();
    let stats = r
        .stop()
        .with_context(|| format!("finishing {}", path.display()))?;
    eprintln!("{}", bridges::node::summary_line(&stats, &path));
    Ok(())
}

/// The in-process human trackers to start: each person's recording and session (and the
/// operator's session, the last, when the scenario has one).
struct Trackers<'a> {
    people: &'a [PersonRun],
    recordings: Vec<SuitRecording>,
    sessions: Vec<twin_bus::zenoh::Session>,
}

impl<'a> Trackers<'a> {
    fn new(
        people: &'a [PersonRun],
        recordings: Vec<SuitRecording>,
        sessions: Vec<twin_bus::zenoh::Session>,
    ) -> Self {
        Trackers {
            people,
            recordings,
            sessions,
        }
    }
}

#[allow(clippy::too_many_arguments)] // the run's parts, each once
fn in_process(
    twin: &twin_bus::zenoh::Session,
    ctl: &twin_bus::zenoh::Session,
    scenario: Scenario,
    sim_cfg: &SimNodeConfig,
    opts: &RunOptions,
    trackers: Trackers<'_>,
    progress: impl FnMut(usize, usize),
    stop_run: &AtomicBool,
) -> Result<RunReport> {
    let robot = |stop: &AtomicBool| -> Result<RunReport> {
        Ok(twin_node::run(twin, sim_cfg, opts.setting, progress, stop)?)
    };
    let (mut report, stats) = around_robot(ctl, scenario, opts, trackers, stop_run, robot)?;
    report.invalid_samples += stats.invalid_samples;
    Ok(report)
}

/// The nodes around the robot in one process (the operator, the trackers, the controller
/// unless a libfranka program drives), each on a thread, while `robot` runs on this one; the
/// robot's result and the controller's figures.
fn around_robot<R>(
    ctl: &twin_bus::zenoh::Session,
    scenario: Scenario,
    opts: &RunOptions,
    trackers: Trackers<'_>,
    stop_run: &AtomicBool,
    robot: impl FnOnce(&AtomicBool) -> Result<R>,
) -> Result<(R, NodeStats)> {
    let stop = Arc::new(AtomicBool::new(false));
    let mut threads = Vec::new();
    let mut sessions = trackers.sessions;
    let operator = match &scenario.operator {
        Some(_) => {
            let session = sessions.pop().context("the operator's session")?;
            let (sc, prefix, s2) = (scenario.clone(), opts.prefix.clone(), stop.clone());
            Some(
                std::thread::Builder::new()
                    .name("operator".into())
                    .spawn(move || human_tracker::operator::run(&session, &sc, &prefix, &s2))?,
            )
        }
        None => None,
    };
    for ((p, rec), session) in trackers
        .people
        .iter()
        .zip(trackers.recordings)
        .zip(sessions)
    {
        let (cfg, s2) = (tracker_cfg(p, opts), stop.clone());
        threads.push(
            std::thread::Builder::new()
                .name(format!("human-tracker {}", p.id))
                .spawn(move || human_tracker::node::run(&session, rec, &cfg, &s2))?,
        );
    }
    let live = match &opts.live {
        Some(args) => {
            let mut cfg = args.config()?;
            cfg.prefix = opts.prefix.clone();
            let (session, s2) = (ctl.clone(), stop.clone());
            Some(
                std::thread::Builder::new()
                    .name("human-tracker live".into())
                    .spawn(move || human_tracker::live::run(&session, &cfg, &s2))?,
            )
        }
        None => None,
    };
    let mut node_cfg = NodeConfig::new(scenario, opts.prefix.clone());
    node_cfg.allow_unbounded_gpm = true; // the twin is where raw GPM may be tried
    node_cfg.repeatable = opts.repeatable;
    let (session, s2) = (ctl.clone(), stop.clone());
    // with FCI, the libfranka program is the controller
    let controller = match opts.fci {
        Some(_) => None,
        None => Some(
            std::thread::Builder::new()
                .name("controller".into())
                .spawn(move || controller::node::run(&session, &node_cfg, &s2))?,
        ),
    };
    let result = robot(stop_run);
    stop.store(true, Ordering::Relaxed);
    // each node's thread waits parked between its checks: woken, it sees the stop now
    let parked = threads.iter().map(|t| t.thread());
    let parked = parked.chain(controller.iter().map(|t| t.thread()));
    for t in parked.chain(operator.iter().map(|t| t.thread())) {
        t.unpark();
    }
    let stats = match controller.map(|c| c.join()) {
        Some(Ok(r)) => r?,
        Some(Err(_)) => bail!("the controller thread panicked"),
        None => NodeStats::default(),
    };
    if let Some(t) = operator {
        match t.join() {
            Ok(r) => {
                r.context("the operator")?;
            }
            Err(_) => bail!("the operator thread panicked"),
        }
    }
    if let Some(t) = live {
        match t.join() {
            Ok(r) => eprintln!("{}", r.context("the live tracker")?),
            Err(_) => bail!("the live tracker panicked"),
        }
    }
    for (t, p) in threads.into_iter().zip(trackers.people) {
        match t.join() {
            Ok(r) => {
                r.with_context(|| format!("the human tracker of `{}`", p.id))?;
            }
            Err(_) => bail!("the human tracker of `{}` panicked", p.id),
        }
    }
    Ok((result?, stats))
}

/// `twin run --robot`: the scenario's people, operator, controller and bridges around a real
/// arm (the bridge in the twin's place), in one process on one shared session; with `report`,
/// the arm's run measured from its states as the twin measures its own (`None` if the
/// controller answered no state).
pub fn run_on_arm(
    opts: &RunOptions,
    arm: &RobotBridge,
    stop: &AtomicBool,
    halt: &AtomicBool,
    report: bool,
) -> Result<(
    twin_franka::node::FrankaStats,
    Option<twin_franka::report::ArmRun>,
)> {
    if opts.setting != Setting::Shared || opts.fci.is_some() {
        bail!(
            "--robot runs every node in one process on one session: without --isolated, \
             --split or --fci (for nodes of its own, start `twin franka` and join it)"
        );
    }
    let (scenario, people, recordings) = resolve(&opts.selection)?;
    let session = open(config_with(&opts.listen, &[])?).context("opening the shared session")?;
    let sessions = vec![session.clone(); people.len() + 1];
    let recording = start_recording(&session, opts, &scenario)?;
    let viz = start_viz(&session, opts)?;
    let ros2 = start_ros2(&session, opts)?;
    let mut cfg = twin_franka::node::FrankaConfig::new(arm.address, scenario.clone());
    cfg.version = arm.version;
    cfg.realtime = arm.realtime;
    cfg.prefix = opts.prefix.clone();
    cfg.stepping = opts.stepping;
    cfg.cycles = opts.cycles.unwrap_or(0);
    cfg.preflight = Some(dry_run(&scenario, &people, &recordings, opts.cycles));
    let expected = opts
        .cycles
        .unwrap_or((scenario.duration_s / twin_model::CYCLE_S).round() as usize);
    let measuring = report
        .then(|| ArmMeasure::start(&session, &opts.prefix, &scenario, expected))
        .transpose()?;
    let trackers = Trackers::new(&people, recordings, sessions);
    let robot = |stop: &AtomicBool| -> Result<_> {
        let stops = twin_franka::node::Stops { stop, halt };
        Ok(twin_franka::node::run(&session, &cfg, stops)?)
    };
    let r = around_robot(&session, scenario, opts, trackers, stop, robot);
    finish_recording(recording)?;
    say_drops(viz.as_ref(), ros2.as_ref());
    let stats = r?.0;
    Ok((stats, measuring.and_then(ArmMeasure::finish)))
}

/// What the bus carried of the arm's run, into an [`twin_franka::report::ArmReport`] on a
/// thread of its own (the bridge's cycle only hands each sample over).
struct ArmMeasure {
    _subscribers: Vec<twin_bus::zenoh::pubsub::Subscriber<()>>,
    thread: std::thread::JoinHandle<Option<twin_franka::report::ArmRun>>,
    tx: std::sync::mpsc::SyncSender<ArmSample>,
}

enum ArmSample {
    State(twin_protocol::RobotState),
    Diagnostics(twin_protocol::Diagnostics),
    End,
}

impl ArmMeasure {
    fn start(
        session: &Session,
        prefix: &twin_protocol::Prefix,
        scenario: &Scenario,
        expected: usize,
    ) -> Result<Self> {
        // eight seconds of the run's samples: the builder keeps up with 1 kHz by far
        let (tx, rx) = std::sync::mpsc::sync_channel::<ArmSample>(1 << 14);
        let (t1, t2) = (tx.clone(), tx.clone());
        let states = twin_bus::on_message(
            session,
            prefix,
            &twin_protocol::topics::ROBOT_STATE,
            move |m, _| {
                if let Ok(s) = m {
                    let _ = t1.try_send(ArmSample::State(s));
                }
            },
        )?;
        let diagnostics = twin_bus::on_message(
            session,
            prefix,
            &twin_protocol::topics::CONTROLLER_DIAGNOSTICS,
            move |m, _| {
                if let Ok(d) = m {
                    let _ = t2.try_send(ArmSample::Diagnostics(d));
                }
            },
        )?;
        let mut report = twin_franka::report::ArmReport::new(scenario, expected);
        let thread = std::thread::Builder::new()
            .name("twin-arm-report".into())
            .spawn(move || {
                while let Ok(s) = rx.recv() {
                    match s {
                        ArmSample::State(s) => report.state(&s),
                        ArmSample::Diagnostics(d) => report.diagnostics(&d),
                        ArmSample::End => break,
                    }
                }
                report.finish()
            })?;
        Ok(ArmMeasure {
            _subscribers: vec![states, diagnostics],
            thread,
            tx,
        })
    }

    fn finish(self) -> Option<twin_franka::report::ArmRun> {
        let _ = self.tx.send(ArmSample::End);
        drop(self._subscribers);
        self.thread.join().ok().flatten()
    }
}

/// The pre-flight of `twin run --robot`: the project's controller on the scenario, its people
/// in the loop, from the arm's measured pose, in the ideal runner (the robot's own stream
/// check on every command) for the run's cycles (the scenario's duration by default).
fn dry_run(
    scenario: &Scenario,
    people: &[PersonRun],
    recordings: &[SuitRecording],
    cycles: Option<usize>,
) -> twin_franka::node::Preflight {
    let (sc, people, recordings) = (scenario.clone(), people.to_vec(), recordings.to_vec());
    use twin_franka::node::{Preflight, PreflightPass, PreflightRefusal};
    let cannot = |e: Box<dyn std::error::Error + Send + Sync>| PreflightRefusal::CannotRun(e);
    Preflight(Arc::new(move |q| {
        let s = sc
            .with_change(|s| s.start = (*q).into())
            .map_err(|e| cannot(e.into()))?;
        let mut in_loop =
            twin_lab::ideal::in_loop_people(&people, &recordings).map_err(|e| cannot(e.into()))?;
        let r = twin_lab::ideal::run_with_people(&s, cycles, &mut in_loop, |_, _| {})
            .map_err(|e| cannot(e.into()))?;
        match r.limit_violations {
            0 => Ok(PreflightPass {
                scenario: s.name.clone(),
                cycles: r.cycles,
            }),
            broken => Err(PreflightRefusal::BreaksBounds {
                scenario: s.name.clone(),
                cycles: r.cycles,
                broken,
                by: r.violations_by_error.iter().collect(),
            }),
        }
    }))
}
