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
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use franka_fci::client::ClientError;
use franka_fci::FciClient;
use franka_fci::{ControllerMode, MotionGeneratorMode, RobotCommand, Status, Version};
use thiserror::Error;
use twin_bus::zenoh::Session;
use twin_bus::BusError;
use twin_model::{MotionState, Vector7};
use twin_protocol::{FrankaError, Prefix, Stepping};
use twin_world::{Percentiles, Scenario};

use crate::{Gate, GateCounts, StopReason, TorqueGate, Verdict};

mod bridge;
mod shell;
use shell::{Answer, Shell};

/// Whether the bridge takes real-time scheduling, as libfranka's `RealtimeConfig` (default
/// `Enforce` for a real arm).
pub use twin_bus::realtime::Realtime;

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

/// A dry run of the controller from the arm's measured pose, before the arm may move: what it
/// ran, or why the arm must not move (`twin run --robot` runs the project's controller on the
/// scenario in the ideal runner, the robot's own stream check on every command).
#[derive(Clone)]
pub struct Preflight(pub std::sync::Arc<PreflightFn>);

/// What a [`Preflight`] runs: the arm's joints in, the verdict out.
pub type PreflightFn = dyn Fn(&Vector7) -> Result<PreflightPass, PreflightRefusal> + Send + Sync;

/// A pre-flight that broke no bound: the cycles it ran of which scenario.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PreflightPass {
    pub scenario: String,
    pub cycles: usize,
}

impl std::fmt::Display for PreflightPass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the controller's {} cycles of {} from the arm's pose, dry, broke no bound",
            self.cycles, self.scenario
        )
    }
}

/// Why a pre-flight keeps the arm still.
#[derive(Debug, thiserror::Error)]
pub enum PreflightRefusal {
    /// Commands of the dry run broke the robot's bounds: how many, and by libfranka's error.
    #[error(
        "{broken} of the controller's {cycles} cycles of {scenario} from the arm's pose break a \
         bound ({})",
        by.iter().map(|(e, k)| format!("{} {k}", e.name())).collect::<Vec<_>>().join(", ")
    )]
    BreaksBounds {
        scenario: String,
        cycles: usize,
        broken: usize,
        by: Vec<(FrankaError, usize)>,
    },
    /// The dry run could not run: the scenario from the arm's pose, or its people, refused.
    #[error(transparent)]
    CannotRun(Box<dyn std::error::Error + Send + Sync>),
}

impl std::fmt::Debug for Preflight {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Preflight")
    }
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
    /// A dry run from the arm's pose that must pass before the bridge serves the arm.
    pub preflight: Option<Preflight>,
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
            preflight: None,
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
    #[error("the arm refused {0:?}: {1:?}")]
    SetupRefused(franka_fci::Command, Status),
    #[error("the pre-flight from the arm's pose failed, the arm was not moved: {0}")]
    Preflight(#[source] PreflightRefusal),
    #[error(transparent)]
    Realtime(#[from] twin_bus::realtime::Refused),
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

/// The gate of a motion's interface.
#[allow(clippy::large_enum_variant)] // one per motion, never moved in the cycle
enum Gates {
    Velocity(Gate),
    Torque(TorqueGate),
}

impl Gates {
    fn counts(&self) -> GateCounts {
        match self {
            Gates::Velocity(g) => g.counts(),
            Gates::Torque(g) => g.counts(),
        }
    }

    fn stop(&mut self, reason: StopReason) {
        match self {
            Gates::Velocity(g) => g.stop(reason),
            Gates::Torque(g) => g.stop(reason),
        }
    }

    /// The command stream of a velocity motion as sent.
    fn commanded(&self) -> Option<&MotionState> {
        match self {
            Gates::Velocity(g) => Some(g.commanded()),
            Gates::Torque(_) => None,
        }
    }

    /// This cycle's command for `answer` (one of the other interface is none), the verdict,
    /// and whether the controller asked to finish.
    fn next(&mut self, answer: Option<&Answer>, message_id: u64) -> (RobotCommand, Verdict, bool) {
        match self {
            Gates::Velocity(g) => {
                let (dq, finished) = match answer {
                    Some(Answer::Velocity(c)) => (Some(Vector7::from(c.dq)), c.finished),
                    _ => (None, false),
                };
                let (dq, verdict) = g.next(dq.as_ref());
                let c = RobotCommand {
                    message_id,
                    dq_c: dq.into(),
                    ..RobotCommand::default()
                };
                (c, verdict, finished)
            }
            Gates::Torque(g) => {
                let (tau, finished) = match answer {
                    Some(Answer::Torque(c)) => (Some(Vector7::from(c.tau)), c.finished),
                    _ => (None, false),
                };
                let (tau, verdict) = g.next(tau.as_ref());
                let c = RobotCommand {
                    message_id,
                    tau_J_d: tau.into(),
                    ..RobotCommand::default()
                };
                (c, verdict, finished)
            }
        }
    }
}

/// One motion of the arm under the controller.
struct Motion {
    gates: Gates,
    /// The controller's first command, sent with the motion's first state.
    first: Option<Answer>,
    /// The message id of the state the first command answered: the motion's time zero.
    origin: Option<u64>,
    /// The motion's end was sent; waiting for the arm to answer the `Move`.
    finishing: bool,
    /// States seen since the first command went, until one shows it applied.
    unapplied: u32,
}

/// States the bridge waits for the arm to show its first command applied before it answers
/// states again (a server that does not echo the command in `dq_d` or `tau_J_d` is answered
/// after these).
const APPLIED_WAIT: u32 = 3;

impl Motion {
    /// Whether `s` shows the stream the gate has sent (`dq_d`, or `tau_J_d` of a torque motion),
    /// to what single precision keeps: a state the arm sent before the first command arrived
    /// is not answered (its time and pose would be the motion's start twice).
    fn applied(&self, s: &franka_fci::RobotState) -> bool {
        let close =
            |a: &[f64; 7], b: &Vector7| a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() < 1e-6);
        match &self.gates {
            Gates::Velocity(g) => close(&s.dq_d, &g.commanded().dq),
            Gates::Torque(g) => close(&s.tau_J_d, g.last()),
        }
    }

    /// Whether the arm's state shows the motion running.
    fn visible(&self, s: &franka_fci::RobotState) -> bool {
        match self.gates {
            Gates::Velocity(_) => s.motion_generator_mode == MotionGeneratorMode::JointVelocity,
            Gates::Torque(_) => s.controller_mode == ControllerMode::ExternalController,
        }
    }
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
    Ok(twin_bus::realtime::take(r)?.to_string())
}

/// How the bridge is asked to end.
#[derive(Clone, Copy)]
pub struct Stops<'a> {
    /// Bring the arm to rest on the jerk-limited stop and end (the first Ctrl-C).
    pub stop: &'a AtomicBool,
    /// End the motion now with libfranka's `StopMove`, the arm braking by its own means (a
    /// second Ctrl-C).
    pub halt: &'a AtomicBool,
}

/// Runs the bridge until stopped (or its cycles are done).
pub fn run(
    session: &Session,
    cfg: &FrankaConfig,
    stops: Stops<'_>,
) -> Result<FrankaStats, FrankaNodeError> {
    let realtime = take_realtime(cfg.realtime)?;
    let mut client = connect(cfg)?;
    if cfg.stepping == Stepping::Lockstep {
        // a lockstep arm keeps no clock: its states come when its cycles do
        client.set_state_timeout(LOCKSTEP_STATE_WAIT)?;
    }
    // the scenario's tool and guiding thresholds, before any motion
    for r in crate::arm_setup(&cfg.scenario) {
        let (status, _) = client.request(&r)?;
        if status != Status::Success {
            return Err(FrankaNodeError::SetupRefused(r.command(), status));
        }
        eprintln!("twin franka: told the arm {}", describe(&r));
    }
    if let Some(p) = &cfg.preflight {
        let q = Vector7::from(client.read_newest_state()?.q);
        let said = (p.0)(&q).map_err(FrankaNodeError::Preflight)?;
        eprintln!("twin franka: pre-flight: {said}");
    }
    let mut b = bridge::Bridge::new(cfg, client, Shell::open(session, cfg)?);
    b.stats.realtime = realtime;
    while b.cycle(stops)? {}
    Ok(b.finish())
}

/// A setup request in a line.
fn describe(r: &franka_fci::Request) -> String {
    match r {
        franka_fci::Request::SetLoad {
            m_load, f_x_cload, ..
        } => format!(
            "of the scenario's tool: {m_load:.3} kg at ({:.4}, {:.4}, {:.4}) m in the flange frame",
            f_x_cload[0], f_x_cload[1], f_x_cload[2]
        ),
        franka_fci::Request::SetCollisionBehavior {
            upper_torque_thresholds_nominal,
            ..
        } => format!(
            "the guiding collision thresholds ({} N m, a person guides the arm)",
            upper_torque_thresholds_nominal[0]
        ),
        other => format!("{:?}", other.command()),
    }
}
