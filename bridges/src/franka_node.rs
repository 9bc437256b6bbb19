//! `twin franka`: the bridge to a real arm as a zenoh node. It is an FCI client of the arm
//! (libfranka's protocol, robot server version 5 or 10) and puts it on the twin's contract:
//! every robot state becomes `robot/state` (and the scenario's world, and the arm's own wrench
//! estimate when asked), the controller's `robot/command` answering it becomes the arm's
//! joint-velocity command through the [`Gate`], `robot/recover` becomes libfranka's
//! `AutomaticErrorRecovery`, and the scenario is served on `scenario`, so every node that drives
//! the twin drives the arm unchanged.
//!
//! A motion starts when the controller's first command passes the pre-flight (the robot's own
//! stream check from the arm at rest, [`Gate::admits`]); the state that answered it is the
//! motion's time zero, as the twin's first commanded state is. In lockstep (against the twin's
//! own FCI server) each state waits for its command, so the arm moves as the twin moves over
//! zenoh; in real time the command has until [`FrankaConfig::deadline`] after the state
//! arrived.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use franka_fci::{
    Command, MotionGeneratorMode, MoveControllerMode, MoveMotionGenerator, MoveRequest, Request,
    RobotCommand, Status, Version,
};
use thiserror::Error;
use twin_bus::zenoh::pubsub::Subscriber;
use twin_bus::zenoh::query::Queryable;
use twin_bus::zenoh::Session;
use twin_bus::{lock, on_message, serve, BusError, Pub};
use twin_fci_server::client::ClientError;
use twin_fci_server::FciClient;
use twin_model::{JointLimits, Panda, Vector7, CYCLE_S};
use twin_protocol::{
    topics, FrankaError, JointVelocityCommand, Obstacles, Prefix, RecoveryReply, RobotState,
    ScenarioReply, Stamp, Stepping, Wrench,
};
use twin_world::{Histogram, Percentiles, Scenario};

use crate::franka::{state_message, CycleInfo, Gate, GateCounts, StopReason, Verdict};

/// Whether the bridge takes real-time scheduling, as libfranka's `RealtimeConfig`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Realtime {
    /// SCHED_FIFO and locked memory, or the bridge does not start.
    #[default]
    Enforce,
    /// Neither asked for (a twin on this machine, a desktop without a real-time kernel).
    Ignore,
}

/// Where the scenario's sensor wrench comes from with a real arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WrenchSource {
    /// From a sensor node of its own on `robot/wrench` (the thesis's handle sensor): the bridge
    /// publishes none.
    #[default]
    Node,
    /// The arm's own estimate at the stiffness frame (`K_F_ext_hat_K`).
    Arm,
}

/// The bridge's options.
#[derive(Debug, Clone)]
pub struct FrankaConfig {
    /// The arm's FCI address (port 1337).
    pub robot: SocketAddr,
    /// The robot server version to speak (`None`: ask the arm).
    pub version: Option<Version>,
    pub prefix: Prefix,
    pub stepping: Stepping,
    /// The scenario served to the other nodes, its world published beside each state.
    pub scenario: Scenario,
    /// Cycles to run from the controller's first command, then stop the arm and end the
    /// motion (0: until stopped).
    pub cycles: usize,
    /// Real time: how long after a state arrives its command may come.
    pub deadline: Duration,
    /// Lockstep: how long a state waits for its command once the controller has the arm
    /// (default 1 s: within the twin's own 2 s wait for the bridge's answer, so that the arm
    /// never misses the bridge's extrapolation or stop).
    pub lockstep_timeout: Duration,
    pub wrench: WrenchSource,
    pub realtime: Realtime,
    /// The wait for the arm on connecting, and (in real time) for each of its states.
    pub timeout: Duration,
}

impl FrankaConfig {
    pub fn new(robot: SocketAddr, scenario: Scenario) -> Self {
        FrankaConfig {
            robot,
            version: None,
            prefix: Prefix::default(),
            stepping: Stepping::RealTime,
            scenario,
            cycles: 0,
            deadline: Duration::from_micros(500),
            lockstep_timeout: Duration::from_secs(1),
            wrench: WrenchSource::Node,
            realtime: Realtime::Enforce,
            timeout: Duration::from_secs(2),
        }
    }
}

/// Lockstep: how long an idle arm's state waits for a controller to take it (the twin's own
/// wait for a controller before the cycle goes on).
const LOCKSTEP_BEFORE_START: Duration = Duration::from_millis(20);

/// Lockstep: the wait for the arm's next state (a lockstep twin's cycle may wait seconds for a
/// command that a stalled link lost).
const LOCKSTEP_STATE_WAIT: Duration = Duration::from_secs(30);

/// Lockstep: the wait of an idle arm's state once a controller has had it.
const LOCKSTEP_GLANCE: Duration = Duration::from_millis(1);

/// Lockstep: the wait for a command after a state that got none (half the twin's own wait
/// for the bridge after a miss).
const LOCKSTEP_AFTER_MISS: Duration = Duration::from_millis(50);

/// Why the bridge stopped or could not start.
#[derive(Debug, Error)]
pub enum FrankaNodeError {
    #[error("connecting to the arm at {robot}: {source}")]
    Connect {
        robot: SocketAddr,
        #[source]
        source: ClientError,
    },
    #[error("the link to the arm: {0}")]
    Link(#[from] ClientError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("the arm refused the motion: {0:?}")]
    MoveRefused(Status),
    #[error("real time was enforced and not granted: {0} (run with the capability, or --realtime ignore)")]
    Realtime(String),
}

/// What the bridge did.
#[derive(Debug, Clone, Default)]
pub struct FrankaStats {
    /// The robot server version spoken.
    pub version: u16,
    /// What real time was granted.
    pub realtime: String,
    pub states: u64,
    /// Motions started and what their gates did, summed.
    pub motions: u64,
    pub gate: GateCounts,
    /// Why a motion was stopped by the bridge, and the arm's reflexes by libfranka's name.
    pub stops: Vec<String>,
    pub reflexes: Vec<String>,
    /// A state's arrival to its command leaving (us).
    pub latency_us: Percentiles,
}

impl std::fmt::Display for FrankaStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "twin franka: robot server version {}, {}; {} states, {} motions, {} commands sent, \
             {} clamped into the bounds, {} extrapolated, {} stopping, {} refused; state to \
             command p50 {:.1} us, p99 {:.1} us",
            self.version,
            self.realtime,
            self.states,
            self.motions,
            self.gate.sent,
            self.gate.clamped,
            self.gate.extrapolated,
            self.gate.stopping,
            self.gate.refused,
            self.latency_us.p50,
            self.latency_us.p99
        )?;
        for s in &self.stops {
            write!(f, "; stopped: {s}")?;
        }
        for r in &self.reflexes {
            write!(f, "; the arm's reflex: {r}")?;
        }
        Ok(())
    }
}

/// The newest command of the controller, for the state it answers.
#[derive(Default)]
struct Inbox {
    latest: Option<JointVelocityCommand>,
    owner: Option<u64>,
    foreign: u64,
}

type SharedInbox = Arc<(Mutex<Inbox>, Condvar)>;

/// A recovery request from `robot/recover`, answered by the loop.
type Recovery = mpsc::Sender<RecoveryReply>;

struct Shell {
    inbox: SharedInbox,
    recover: mpsc::Receiver<Recovery>,
    state: Pub<RobotState>,
    obstacles: Pub<Obstacles>,
    wrench: Pub<Wrench>,
    _subscriber: Subscriber<()>,
    _services: [Queryable<()>; 2],
}

impl Shell {
    fn open(session: &Session, cfg: &FrankaConfig) -> Result<Self, BusError> {
        let p = &cfg.prefix;
        let inbox: SharedInbox = Arc::default();
        let ib = inbox.clone();
        let sub = on_message(session, p, &topics::ROBOT_COMMAND, move |m, _| {
            let Ok(c): Result<JointVelocityCommand, _> = m else {
                return;
            };
            let (mutex, cv) = &*ib;
            let mut g = lock(mutex);
            if g.owner.is_some_and(|o| o != c.controller_id) {
                g.foreign += 1;
                return;
            }
            g.latest = Some(c);
            cv.notify_all();
        })?;
        let (tx, recover) = mpsc::channel::<Recovery>();
        let tx = Mutex::new(tx);
        let recover_service = serve(session, p, &topics::ROBOT_RECOVER, move || {
            let (reply_tx, reply_rx) = mpsc::channel();
            let sent = lock(&tx).send(reply_tx).is_ok();
            let fail = |message: &str| RecoveryReply {
                stamp: Stamp::now(),
                cleared: FrankaError::None,
                recovered: false,
                message: message.into(),
            };
            if !sent {
                return fail("the bridge has stopped");
            }
            reply_rx
                .recv_timeout(Duration::from_secs(5))
                .unwrap_or_else(|_| fail("the arm did not answer the recovery in 5 s"))
        })?;
        let reply = ScenarioReply {
            stamp: Stamp::now(),
            name: cfg.scenario.name.clone(),
            toml: cfg.scenario.to_toml(),
        };
        let scenario = serve(session, p, &topics::SCENARIO, move || ScenarioReply {
            stamp: Stamp::now(),
            ..reply.clone()
        })?;
        Ok(Shell {
            inbox,
            recover,
            state: Pub::new(session, p, &topics::ROBOT_STATE)?,
            obstacles: Pub::new(session, p, &topics::WORLD_OBSTACLES)?,
            wrench: Pub::new(session, p, &topics::ROBOT_WRENCH)?,
            _subscriber: sub,
            _services: [recover_service, scenario],
        })
    }

    /// The controller's command answering state `seq`, waiting up to `timeout` for it.
    fn await_command(&self, seq: u64, timeout: Duration) -> Option<JointVelocityCommand> {
        let (mutex, cv) = &*self.inbox;
        let end = Instant::now() + timeout;
        let mut g = lock(mutex);
        loop {
            if let Some(c) = g.latest.filter(|c| c.seq == seq) {
                g.owner.get_or_insert(c.controller_id);
                return Some(c);
            }
            let now = Instant::now();
            if now >= end {
                return None;
            }
            g = cv
                .wait_timeout(g, end - now)
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
    }

    /// The arm is idle again: the next controller to command may take it.
    fn release(&self) {
        lock(&self.inbox.0).owner = None;
    }
}

/// One motion of the arm under the controller.
struct Motion {
    gate: Gate,
    /// The controller's first command, sent with the motion's first state.
    first: Option<(Vector7, bool)>,
    /// The message id of the state the first command answered: the motion's time zero.
    origin: Option<u64>,
    /// The motion's end was sent; waiting for the arm to answer the `Move`.
    finishing: bool,
}

/// How long the bridge tries again while the arm refuses the connection (it may be starting).
const CONNECT_WAIT: Duration = Duration::from_secs(20);

/// Connects as `cfg.version`, or asks the arm which it speaks; while the arm refuses the
/// connection, tries again every 100 ms for [`CONNECT_WAIT`].
fn connect(cfg: &FrankaConfig) -> Result<FciClient, FrankaNodeError> {
    let until = Instant::now() + CONNECT_WAIT;
    loop {
        match connect_once(cfg) {
            Err(FrankaNodeError::Connect {
                source: ClientError::Io(e),
                ..
            }) if e.kind() == std::io::ErrorKind::ConnectionRefused && Instant::now() < until => {
                std::thread::sleep(Duration::from_millis(100));
            }
            r => return r,
        }
    }
}

fn connect_once(cfg: &FrankaConfig) -> Result<FciClient, FrankaNodeError> {
    let err = |source| FrankaNodeError::Connect {
        robot: cfg.robot,
        source,
    };
    let first = cfg.version.unwrap_or(Version::V10);
    match FciClient::connect(cfg.robot, first, cfg.timeout) {
        Ok(c) => Ok(c),
        Err(ClientError::Incompatible { server, .. }) if cfg.version.is_none() => {
            let v = Version::from_number(server).ok_or_else(|| {
                err(ClientError::Incompatible {
                    server,
                    asked: first.number(),
                })
            })?;
            FciClient::connect(cfg.robot, v, cfg.timeout).map_err(err)
        }
        Err(e) => Err(err(e)),
    }
}

/// Takes SCHED_FIFO and locks the memory when asked; says what was granted.
fn take_realtime(r: Realtime) -> Result<String, FrankaNodeError> {
    if r == Realtime::Ignore {
        return Ok("real time not asked for (--realtime ignore)".into());
    }
    // SAFETY: plain system calls on this thread and process, arguments valid by construction
    let (fifo, locked) = unsafe {
        let param = libc::sched_param { sched_priority: 80 };
        let fifo = libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0;
        let locked = libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) == 0;
        (fifo, locked)
    };
    match (fifo, locked) {
        (true, true) => Ok("SCHED_FIFO priority 80, memory locked".into()),
        (f, l) => Err(FrankaNodeError::Realtime(format!(
            "SCHED_FIFO {}, memory locking {}",
            if f { "granted" } else { "refused" },
            if l { "granted" } else { "refused" }
        ))),
    }
}

/// Runs the bridge until `stop` (or its cycles of motion are done).
pub fn run(
    session: &Session,
    cfg: &FrankaConfig,
    stop: &AtomicBool,
) -> Result<FrankaStats, FrankaNodeError> {
    let mut stats = FrankaStats {
        realtime: take_realtime(cfg.realtime)?,
        ..FrankaStats::default()
    };
    let mut client = connect(cfg)?;
    if cfg.stepping == Stepping::Lockstep {
        // a lockstep arm keeps no clock: its states come when its cycles do
        client.set_state_timeout(LOCKSTEP_STATE_WAIT)?;
    }
    stats.version = client.version().number();
    let shell = Shell::open(session, cfg)?;
    let mut shell = shell;
    let panda = Panda::default();
    let limits = JointLimits::panda();
    let mut latency = Histogram::new();
    let mut seq = 0u64;
    let mut missed = 0u32;
    let mut last_command_seq = 0u64;
    let mut done_cycles = 0usize;
    let mut motion: Option<Motion> = None;
    let mut ended = false;
    loop {
        let s = client.read_newest_state()?;
        let arrived = Instant::now();
        stats.states += 1;
        // the arm's answers: a motion's end, with its reason
        while let Some((h, bytes)) = client.poll_response()? {
            if Command::from_code(client.version(), h.command).ok() == Some(Command::Move) {
                let status =
                    franka_fci::service::Response::decode(client.version(), Command::Move, &bytes)
                        .map_err(ClientError::from)?
                        .status;
                if status == Status::ReflexAborted {
                    let names: Vec<&str> = s.reflex_reason.names().collect();
                    stats.reflexes.push(names.join(", "));
                }
                if let Some(m) = motion.take() {
                    stats.gate.add(&m.gate.counts());
                }
                shell.release();
                if ended {
                    break;
                }
            }
        }
        if ended && motion.is_none() {
            break;
        }
        if motion.is_none() {
            while let Ok(reply) = shell.recover.try_recv() {
                let r = match client.request(&Request::AutomaticErrorRecovery) {
                    Ok((Status::Success, _)) => RecoveryReply {
                        stamp: Stamp::now(),
                        cleared: crate::franka::error_of(&s),
                        recovered: true,
                        message: String::new(),
                    },
                    Ok((status, _)) => RecoveryReply {
                        stamp: Stamp::now(),
                        cleared: FrankaError::None,
                        recovered: false,
                        message: format!("the arm answered {status:?}"),
                    },
                    Err(e) => return Err(e.into()),
                };
                let _ = reply.send(r);
            }
        }
        if let Some(m) = &mut motion {
            if m.finishing {
                continue;
            }
            if s.motion_generator_mode != MotionGeneratorMode::JointVelocity {
                // the motion is not in the arm's state yet
                continue;
            }
            if let Some((dq, finished)) = m.first.take() {
                // the first command answers this state: the motion's time zero
                m.origin = Some(s.message_id);
                let (dq, verdict) = m.gate.next(Some(&dq));
                send(
                    &mut client,
                    &s,
                    &dq,
                    finished || matches!(verdict, Verdict::Stopped(_)),
                )?;
                m.finishing = finished;
                latency.record(arrived.elapsed().as_secs_f64() * 1e6);
                continue;
            }
        }
        let time_s = motion
            .as_ref()
            .and_then(|m| m.origin)
            .map_or(0.0, |o| s.message_id.saturating_sub(o) as f64 * CYCLE_S);
        let info = CycleInfo {
            seq,
            time_s,
            stepping: cfg.stepping,
            missed_cycles: missed,
            last_command_seq,
        };
        let commanded = motion.as_ref().map(|m| *m.gate.commanded());
        publish(&mut shell, cfg, &s, commanded.as_ref(), &panda, &info)?;
        let wait = match (cfg.stepping, &motion) {
            (Stepping::RealTime, _) => cfg.deadline.saturating_sub(arrived.elapsed()),
            // a controller that missed the last state is likely gone: the gate's stop comes
            // within a second, not after its cycles of full waits
            (Stepping::Lockstep, Some(_)) if missed > 0 => {
                cfg.lockstep_timeout.min(LOCKSTEP_AFTER_MISS)
            }
            (Stepping::Lockstep, Some(_)) => cfg.lockstep_timeout,
            (Stepping::Lockstep, None) if stats.motions == 0 => LOCKSTEP_BEFORE_START,
            // an arm a controller has left idles at the cycle rate
            (Stepping::Lockstep, None) => LOCKSTEP_GLANCE,
        };
        let answer = if ended {
            None
        } else {
            shell.await_command(seq, wait)
        };
        seq += 1;
        if stats.motions > 0 {
            // the run's cycles count from the controller's first command, as the twin's do
            done_cycles += 1;
        }
        if let Some(c) = &answer {
            last_command_seq = c.seq;
            missed = 0;
        } else if motion.is_some() {
            missed += 1;
        }
        let stopping =
            stop.load(Ordering::Relaxed) || (cfg.cycles > 0 && done_cycles >= cfg.cycles);
        match &mut motion {
            None if stopping => break,
            None => {
                let Some(c) = answer.filter(|c| !c.finished) else {
                    continue;
                };
                if s.robot_mode != franka_fci::RobotMode::Idle {
                    continue;
                }
                let gate = Gate::at_rest(Vector7::from(s.q), limits);
                let dq = Vector7::from(c.dq);
                if let Err(reason) = gate.admits(&dq) {
                    stats
                        .stops
                        .push(format!("the motion was not started: {reason}"));
                    continue;
                }
                let (status, _) = client.request(&Request::Move(MoveRequest::new(
                    MoveControllerMode::JointImpedance,
                    MoveMotionGenerator::JointVelocity,
                )))?;
                if status != Status::MotionStarted {
                    return Err(FrankaNodeError::MoveRefused(status));
                }
                stats.motions += 1;
                motion = Some(Motion {
                    gate,
                    first: Some((dq, c.finished)),
                    origin: None,
                    finishing: false,
                });
            }
            Some(m) => {
                if stopping {
                    m.gate.stop(StopReason::Asked);
                    ended = true;
                }
                let dq = answer.map(|c| Vector7::from(c.dq));
                let (dq, verdict) = m.gate.next(dq.as_ref());
                let finished = match verdict {
                    Verdict::Stopped(reason) => {
                        if reason != StopReason::Asked {
                            stats.stops.push(reason.to_string());
                        }
                        true
                    }
                    Verdict::Sent => answer.is_some_and(|c| c.finished),
                    _ => false,
                };
                send(&mut client, &s, &dq, finished)?;
                latency.record(arrived.elapsed().as_secs_f64() * 1e6);
                m.finishing = finished;
            }
        }
    }
    if let Some(m) = motion {
        stats.gate.add(&m.gate.counts());
    }
    stats.latency_us = latency.percentiles();
    Ok(stats)
}

fn send(
    client: &mut FciClient,
    s: &franka_fci::RobotState,
    dq: &Vector7,
    finished: bool,
) -> Result<(), ClientError> {
    client.send_command(&RobotCommand {
        message_id: s.message_id,
        dq_c: (*dq).into(),
        motion_generation_finished: finished,
        ..RobotCommand::default()
    })
}

/// The world of the cycle, then its state (the order the twin publishes them in).
fn publish(
    shell: &mut Shell,
    cfg: &FrankaConfig,
    s: &franka_fci::RobotState,
    commanded: Option<&twin_model::MotionState>,
    panda: &Panda,
    info: &CycleInfo,
) -> Result<(), BusError> {
    let world = cfg.scenario.world_at(info.time_s);
    shell.obstacles.put(&Obstacles {
        seq: info.seq,
        stamp: Stamp::now(),
        time_s: info.time_s,
        planes: world.planes.clone(),
    })?;
    if cfg.wrench == WrenchSource::Arm {
        let w = s.K_F_ext_hat_K;
        shell.wrench.put(&Wrench {
            seq: info.seq,
            stamp: Stamp::now(),
            force: [w[0], w[1], w[2]],
            torque: [w[3], w[4], w[5]],
        })?;
    }
    shell.state.put(&state_message(s, commanded, panda, info))
}
