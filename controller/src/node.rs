//! The controller node: a thin zenoh shell around [`ScenarioController`](crate::scenario::ScenarioController). It answers every
//! robot state with a joint-velocity command (and its diagnostics), and refuses to act on a
//! state older than its deadline: it then sends nothing, so the robot extrapolates and, past 20
//! cycles, stops itself with `communication_constraints_violation`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use thiserror::Error;
use twin_bus::zenoh::Session;
use twin_bus::{on_message, BusError, Latest, Pub, Role, ZenohArgs};
use twin_model::{MotionState, Vector6, Vector7};
use twin_protocol::{
    topics, Diagnostics, JointVelocityCommand, Obstacles, Prefix, RobotMode, RobotState, Stamp,
    StatusCode, Stepping, Wrench,
};

use crate::controller::Method;
use crate::scenario::{self, CostSpec, Scenario, ScenarioController, ScenarioError};
use crate::wire;

/// Why the node could not run.
#[derive(Debug, Error)]
pub enum NodeError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(
        "scenario {0}: GPM without enforce_bounds ignores the robot's bounds; \
         pass --allow-unbounded-gpm to send it anyway (the twin will stop with a reflex)"
    )]
    UnboundedGpm(String),
}

/// What the node needs besides its session.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    pub scenario: Scenario,
    pub prefix: Prefix,
    /// Robot states older than this (by their source stamp) are not acted on (real time only:
    /// in lockstep the twin waits for the command, so age means nothing).
    pub deadline: Duration,
    /// Obstacle messages more than this many cycles behind the robot state are stale: the
    /// controller then commands a jerk-limited stop.
    pub obstacle_lag_cycles: u64,
    pub allow_unbounded_gpm: bool,
}

impl NodeConfig {
    pub fn new(scenario: Scenario, prefix: Prefix) -> Self {
        NodeConfig {
            scenario,
            prefix,
            deadline: Duration::from_millis(5),
            obstacle_lag_cycles: 20,
            allow_unbounded_gpm: false,
        }
    }
}

/// What the node did, when it ends.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// Commands sent.
    pub commands: u64,
    /// Robot states refused as older than the deadline.
    pub stale_states: u64,
    /// Cycles stopped because the obstacle was stale.
    pub stale_obstacles: u64,
    /// Samples that did not decode.
    pub invalid_samples: u64,
    /// Times the controller (re)took control of an idle robot.
    pub engagements: u64,
    /// Cycles where the robot had extrapolated and the controller continued from its motion.
    pub resyncs: u64,
}

impl std::fmt::Display for NodeStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "controller: {} commands, {} stale states refused, {} invalid samples",
            self.commands, self.stale_states, self.invalid_samples
        )
    }
}

/// Runs the node on `session` until `stop` is set.
pub fn run(session: &Session, cfg: &NodeConfig, stop: &AtomicBool) -> Result<NodeStats, NodeError> {
    if let Method::Gpm {
        enforce_bounds: false,
        ..
    } = cfg.scenario.method
    {
        if !cfg.allow_unbounded_gpm {
            return Err(NodeError::UnboundedGpm(cfg.scenario.name.clone()));
        }
    }
    let p = &cfg.prefix;
    let obstacles = Latest::<Obstacles>::new(session, p, &topics::WORLD_OBSTACLES)?;
    let wrench = Latest::<Wrench>::new(session, p, &topics::ROBOT_WRENCH)?;
    let shell = Arc::new(Mutex::new(Shell {
        id: controller_id(),
        core: ScenarioController::new(&cfg.scenario)?,
        commands: Pub::new(session, p, &topics::ROBOT_COMMAND)?,
        diagnostics: Pub::new(session, p, &topics::CONTROLLER_DIAGNOSTICS)?,
        obstacles,
        wrench,
        needs_plane: matches!(cfg.scenario.cost, CostSpec::PlaneDistance { .. }),
        method: cfg.scenario.method,
        deadline: cfg.deadline,
        lag: cfg.obstacle_lag_cycles,
        stats: NodeStats::default(),
        engaged: false,
        failure: None,
    }));
    // Each state is answered in the subscriber's callback: no thread hand-over between the
    // state arriving and the command leaving (on a shared session this runs on the twin's
    // thread; a cycle is a few microseconds).
    let sh = shell.clone();
    let _states = on_message(session, p, &topics::ROBOT_STATE, move |m, _| {
        let Ok(mut g) = sh.lock() else { return };
        match m {
            Ok(s) => {
                if let Err(e) = g.on_state(&s) {
                    g.failure = Some(e);
                }
            }
            Err(e) => {
                g.stats.invalid_samples += 1;
                eprintln!("controller: ignoring a robot state: {e}");
            }
        }
    })?;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(10));
        if let Ok(mut g) = shell.lock() {
            if let Some(e) = g.failure.take() {
                return Err(e.into());
            }
        }
    }
    drop(_states);
    let g = shell
        .lock()
        .map_err(|_| BusError::Open("controller state poisoned".into()))?;
    let mut stats = g.stats.clone();
    stats.invalid_samples += g.obstacles.invalid().0 + g.wrench.invalid().0;
    Ok(stats)
}

/// The node's state between callbacks.
struct Shell {
    /// This node's id on its commands.
    id: u64,
    core: ScenarioController,
    commands: Pub<JointVelocityCommand>,
    diagnostics: Pub<Diagnostics>,
    obstacles: Latest<Obstacles>,
    wrench: Latest<Wrench>,
    needs_plane: bool,
    method: Method,
    deadline: Duration,
    lag: u64,
    stats: NodeStats,
    engaged: bool,
    failure: Option<BusError>,
}

impl Shell {
    /// Answers one robot state (or refuses it).
    fn on_state(&mut self, state: &RobotState) -> Result<(), BusError> {
        if state.mode == RobotMode::Reflex {
            self.engaged = false;
            return Ok(());
        }
        let q = Vector7::from(state.q);
        if state.stepping == Stepping::RealTime && state.stamp.age() > self.deadline {
            // too old to act on: send nothing (the robot extrapolates, then stops itself)
            self.stats.stale_states += 1;
            let mut d = wire::to_wire(state.seq, &self.method, &self.core.idle_cycle(), 0.0);
            d.status = StatusCode::StaleInput;
            return self.diagnostics.put(&d);
        }
        let commanded = MotionState {
            q,
            dq: Vector7::from(state.dq_c),
            ddq: Vector7::from(state.ddq_c),
        };
        if !self.engaged || state.mode == RobotMode::Idle {
            self.core.reset(commanded);
            if !self.engaged {
                self.stats.engagements += 1;
            }
            self.engaged = true;
        } else {
            let last = self.core.controller().last_command();
            if (last.dq - commanded.dq).amax() > 1e-12 || (last.ddq - commanded.ddq).amax() > 1e-9 {
                // the robot extrapolated: continue from what it executed
                self.core.resync(commanded);
                self.stats.resyncs += 1;
            }
        }
        let lag = self.lag;
        let plane = self.obstacles.get().and_then(|(o, _)| {
            let fresh = o.seq + lag >= state.seq;
            let p = o.planes.first()?;
            fresh.then(|| (Vector3::from(p.normal), p.offset))
        });
        let w = self
            .wrench
            .get()
            .filter(|(w, _)| w.seq + lag >= state.seq)
            .map(|(w, _)| {
                Vector6::new(
                    w.force[0],
                    w.force[1],
                    w.force[2],
                    w.torque[0],
                    w.torque[1],
                    w.torque[2],
                )
            });
        let started = Instant::now();
        let (cycle, status) = if self.needs_plane && plane.is_none() {
            // the obstacle is stale or missing: slow to a stop within the jerk bounds
            self.stats.stale_obstacles += 1;
            (self.core.stop_cycle(&q), Some(StatusCode::SafeStop))
        } else {
            (self.core.step(state.time_s, &q, plane, w.as_ref()), None)
        };
        let us = started.elapsed().as_secs_f64() * 1e6;
        // the command first (it is what the robot waits for), then what it was made of
        self.commands.put(&JointVelocityCommand {
            seq: state.seq,
            controller_id: self.id,
            stamp: Stamp::now(),
            dq: cycle.out.dq.into(),
            finished: false,
        })?;
        self.stats.commands += 1;
        let mut d = wire::to_wire(state.seq, &self.method, &cycle, us);
        if let Some(s) = status {
            d.status = s;
        }
        self.diagnostics.put(&d)
    }
}

/// A controller id unlikely to collide: the process, the clock and std's random hash keys.
fn controller_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default()
            .as_nanos(),
    );
    h.finish()
}

/// `controller`'s command line.
#[derive(Debug, Clone, clap::Args)]
pub struct ControllerArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Scenario (TOML) whose method, task, cost and end-effector command to run; default the
    /// embedded plane-nsbm.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Refuse robot states older than this (ms, by their source stamp; real-time runs only).
    #[arg(long, default_value_t = 5.0)]
    pub deadline_ms: f64,
    /// Send raw GPM (which ignores the bounds) instead of refusing such a scenario.
    #[arg(long)]
    pub allow_unbounded_gpm: bool,
}

/// Runs the node from its command line until `stop` is set (the binaries set it on Ctrl-C or
/// SIGTERM, with the handler installed before the session opens so no signal is lost).
pub fn main_with(args: &ControllerArgs, stop: &AtomicBool) -> Result<NodeStats, NodeError> {
    let scenario = scenario::load_or_default(args.scenario.as_deref())?;
    let mut cfg = NodeConfig::new(scenario, args.zenoh.prefix()?);
    cfg.deadline = Duration::from_secs_f64((args.deadline_ms / 1e3).clamp(1e-4, 60.0));
    cfg.allow_unbounded_gpm = args.allow_unbounded_gpm;
    let session = args.zenoh.open(Role::Connector)?;
    // the robot stops itself within 20 cycles once this node is gone
    run(&session, &cfg, stop)
}
