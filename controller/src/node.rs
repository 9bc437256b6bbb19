//! The controller node: a thin zenoh shell around [`ScenarioController`]. It answers every
//! robot state with a joint-velocity command (and its diagnostics), and refuses to act on a
//! state older than its deadline: it then sends nothing, so the robot extrapolates and, past 20
//! cycles, stops itself with `communication_constraints_violation`.
//!
//! It runs the scenario the twin serves (`scenario` queryable): started without one it fetches
//! it, started with one that differs from the twin's it refuses to run.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use thiserror::Error;
use twin_bus::zenoh::Session;
use twin_bus::{lock, on_key, on_message, BusError, Latest, Pub};
use twin_model::{MotionState, Vector6, Vector7};
use twin_protocol::{
    topics, BodyCapsules, CycleStatus, DecodeError, Diagnostics, JointTorqueCommand,
    JointVelocityCommand, Obstacles, Prefix, RobotMode, RobotState, Stepping, Wrench,
};
use twin_world::{Method, Scenario, ScenarioError, WorldFrame};

use crate::people::{PeopleFrame, PeopleStatus, Readiness, TrackedPeople};
use crate::scenario::{CycleInput, ScenarioController};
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
    #[error(
        "this controller's scenario `{mine}` ({path}) is not the one the twin at `{prefix}` \
         simulates (`{twins}`); start the controller without --scenario to run the twin's"
    )]
    ScenarioMismatch {
        mine: String,
        path: String,
        twins: String,
        prefix: String,
    },
    #[error("no twin served its scenario on `{key}` within {waited:?} (is one running, on this endpoint and prefix?)")]
    NoTwin { key: String, waited: Duration },
    #[error("stopped before a twin answered")]
    Stopped,
    #[error(transparent)]
    Realtime(#[from] twin_bus::realtime::Refused),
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
    /// A person whose newest capsules are older than this is stale: the controller then acts
    /// as if they stood where last seen, activation full on, the task slowed.
    pub people_max_age: Duration,
    /// Lockstep: how long a state waits for a person's frame due at its time before that
    /// person is taken as lagging (kept where last seen, aging into stale). Below the twin's
    /// own wait for a command, so a lagging tracker never costs the robot a cycle.
    pub people_wait: Duration,
    /// Lockstep: how long an idle robot waits for the scenario's people to publish before the
    /// controller takes it over without them (trackers that start late cost nothing while the
    /// robot stands; one never started is then stale).
    pub people_start_wait: Duration,
    /// A repeatable lockstep run: the id fixed ([`REPEATABLE_ID`]) and every solve time read
    /// on the twin's clock, which stands during a cycle (0), so that the run's messages repeat
    /// byte for byte (`twin run --repeatable`); the wall-clock solve times are then not sent.
    pub repeatable: bool,
}

/// The controller id of a repeatable run (one controller: nothing to tell apart).
pub const REPEATABLE_ID: u64 = 1;

impl NodeConfig {
    pub fn new(scenario: Scenario, prefix: Prefix) -> Self {
        NodeConfig {
            scenario,
            prefix,
            deadline: Duration::from_millis(5),
            obstacle_lag_cycles: 20,
            allow_unbounded_gpm: false,
            people_max_age: Duration::from_secs_f64(crate::people::MAX_AGE_S),
            people_wait: Duration::from_secs(1),
            people_start_wait: Duration::from_secs(10),
            repeatable: false,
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
    /// Idle-robot states left unanswered because the obstacle had not arrived yet.
    pub waiting_for_world: u64,
    /// Samples that did not decode.
    pub invalid_samples: u64,
    /// Times the controller (re)took control of an idle robot.
    pub engagements: u64,
    /// Cycles where the robot had extrapolated and the controller continued from its motion.
    pub resyncs: u64,
    /// Body-capsule messages received from the human trackers.
    pub human_frames: u64,
    /// Lockstep: states answered after waiting for a person's frame, and people given up on
    /// (their frame due did not come within the wait).
    pub waited_for_people: u64,
    pub people_given_up: u64,
}

impl std::fmt::Display for NodeStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "controller: {} commands, {} stale states refused, {} invalid samples, {} body frames",
            self.commands, self.stale_states, self.invalid_samples, self.human_frames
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
    let core = ScenarioController::new(&cfg.scenario)?;
    let shell = Arc::new(Mutex::new(Shell {
        id: if cfg.repeatable {
            REPEATABLE_ID
        } else {
            controller_id()
        },
        repeatable: cfg.repeatable,
        answered: None,
        needs_plane: core.needs_plane(),
        needs_wrench: core.needs_wrench(),
        core,
        commands: Pub::new(session, p, &topics::ROBOT_COMMAND)?,
        torques: Pub::new(session, p, &topics::ROBOT_TORQUE_COMMAND)?,
        diagnostics: Pub::new(session, p, &topics::CONTROLLER_DIAGNOSTICS)?,
        obstacles: Latest::new(session, p, &topics::WORLD_OBSTACLES)?,
        wrench: Latest::new(session, p, &topics::ROBOT_WRENCH)?,
        people: TrackedPeople::of_scenario(&cfg.scenario),
        frame: PeopleFrame::of_scenario(&cfg.scenario),
        people_invalid: 0,
        last_people_error: None,
        people_max_age: cfg.people_max_age.as_secs_f64(),
        method: cfg.scenario.method,
        deadline: cfg.deadline,
        lag: cfg.obstacle_lag_cycles,
        stats: NodeStats::default(),
        engaged: false,
        pending: None,
        failure: None,
    }));
    // The people's messages: each updates its person and may complete a state that waits for
    // it (lockstep), answered here at once.
    let sh = shell.clone();
    let bodies = on_key::<BodyCapsules>(session, p.people_key_expr(), move |m, _| {
        let mut g = lock(&sh);
        match m {
            Ok(body) => {
                g.people.update(&body);
                if let Err(e) = g.answer_pending(None) {
                    g.failure = Some(e);
                }
            }
            Err(e) => {
                g.people_invalid += 1;
                g.last_people_error = Some(e);
            }
        }
    })?;
    // Each state is answered in the subscriber's callback: no thread hand-over between the
    // state arriving and the command leaving (on a shared session this runs on the twin's
    // thread; a cycle is a few microseconds).
    let sh = shell.clone();
    let states = on_message(session, p, &topics::ROBOT_STATE, move |m, _| {
        let mut g = lock(&sh);
        match m {
            Ok(s) => {
                if let Err(e) = g.on_state(s) {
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
        // parked, so that whoever stops the node can wake it at once (a run's end)
        std::thread::park_timeout(Duration::from_millis(10));
        let mut g = lock(&shell);
        // a state past its wait for a person: answered with that person as last seen
        if let Err(e) = g.answer_pending(Some((cfg.people_wait, cfg.people_start_wait))) {
            g.failure = Some(e);
        }
        if let Some(e) = g.failure.take() {
            return Err(e.into());
        }
    }
    drop((states, bodies));
    let g = lock(&shell);
    let mut stats = g.stats.clone();
    stats.invalid_samples += g.obstacles.invalid().0 + g.wrench.invalid().0 + g.people_invalid;
    stats.human_frames = g.people.frames();
    Ok(stats)
}

/// The node's state between callbacks.
struct Shell {
    /// This node's id on its commands.
    id: u64,
    /// Solve times on the twin's clock (0): see [`NodeConfig::repeatable`].
    repeatable: bool,
    /// The seq of the last state answered with a command.
    answered: Option<u64>,
    core: ScenarioController,
    commands: Pub<JointVelocityCommand>,
    /// The torque schemes' commands (impedance, helping).
    torques: Pub<JointTorqueCommand>,
    diagnostics: Pub<Diagnostics>,
    obstacles: Latest<Obstacles>,
    wrench: Latest<Wrench>,
    people: TrackedPeople,
    /// The people as the next cycle takes them, refilled from `people` each cycle.
    frame: PeopleFrame,
    people_invalid: u64,
    last_people_error: Option<DecodeError>,
    people_max_age: f64,
    needs_plane: bool,
    /// The scenario guides by the wrist sensor (an idle robot waits for its first reading).
    needs_wrench: bool,
    method: Method,
    deadline: Duration,
    lag: u64,
    stats: NodeStats,
    engaged: bool,
    /// Lockstep: the state waiting for a person's frame due at its time, since when.
    pending: Option<(RobotState, Instant)>,
    failure: Option<BusError>,
}

impl Shell {
    /// A cycle's solve time (us) from `started`: the wall clock's, or 0 in a repeatable run.
    fn solve_time_us(&self, started: Instant) -> f64 {
        if self.repeatable {
            0.0
        } else {
            started.elapsed().as_secs_f64() * 1e6
        }
    }

    /// Takes one robot state: answers it, refuses it, or (lockstep, a person's frame due at
    /// its time not here yet) keeps it until that frame arrives.
    fn on_state(&mut self, state: RobotState) -> Result<(), BusError> {
        if self.repeatable && self.answered == Some(state.seq) {
            // a repeatable run's idle twin sending its state again: answered once
            return Ok(());
        }
        if state.stepping == Stepping::Lockstep
            && state.mode != RobotMode::Reflex
            && self.people.readiness(state.time_s) == Readiness::Waiting
        {
            // a newer state replaces one still waiting (an idle twin moves on unanswered); the
            // wait counts from the first
            let since = self.pending.as_ref().map_or_else(Instant::now, |(_, t)| *t);
            self.pending = Some((state, since));
            return Ok(());
        }
        self.pending = None;
        self.answer(&state)
    }

    /// Answers the waiting state once its people are here, or, past `wait` (a moving robot's,
    /// an idle one's), with the people that lag given up (kept where last seen).
    fn answer_pending(&mut self, wait: Option<(Duration, Duration)>) -> Result<(), BusError> {
        let Some((state, since)) = &self.pending else {
            return Ok(());
        };
        let t = state.time_s;
        if self.people.readiness(t) == Readiness::Waiting {
            let limit = wait.map(|(moving, idle)| match state.mode {
                RobotMode::Idle => idle,
                _ => moving,
            });
            if limit.is_none_or(|w| since.elapsed() < w) {
                return Ok(());
            }
            let n = self.people.give_up(t) as u64;
            self.stats.people_given_up += n;
            eprintln!(
                "controller: {n} person(s) did not publish the frame due at t = {t:.3} s within \
                 the wait; going on with them as last seen"
            );
        }
        let Some((state, _)) = self.pending.take() else {
            return Ok(());
        };
        self.stats.waited_for_people += 1;
        self.answer(&state)
    }

    /// Answers one robot state (or refuses it).
    fn answer(&mut self, state: &RobotState) -> Result<(), BusError> {
        if state.mode == RobotMode::Reflex {
            self.engaged = false;
            return Ok(());
        }
        if state.stepping == Stepping::RealTime && state.stamp.age() > self.deadline {
            // too old to act on: send nothing (the robot extrapolates, then stops itself)
            self.stats.stale_states += 1;
            return self.idle_diagnostics(state);
        }
        let world = self.world(state);
        let unseen = (self.needs_plane && world.planes.is_empty())
            || (self.needs_wrench && world.wrench.is_none());
        if unseen && self.would_take_over(state) {
            // an idle robot is not taken over before the world its cost needs (or the sensor
            // reading its guiding needs) has arrived: a state can reach this node before the
            // message it follows did (a subscriber declared between the two), and taking over
            // then would put a cycle into the run that the world did not cause
            self.stats.waiting_for_world += 1;
            if self.repeatable {
                // the state comes again unchanged: nothing to say that depends on the race
                return Ok(());
            }
            return self.idle_diagnostics(state);
        }
        if self.core.torque().is_some() {
            return self.answer_with_torques(state, &world);
        }
        self.follow(state);
        let q = Vector7::from(state.q);
        let started = Instant::now();
        let people = self
            .people
            .fill(&mut self.frame, self.people_max_age, age_at(state));
        let (cycle, status) = if self.needs_plane && world.planes.is_empty() {
            // the obstacle is stale or missing: slow to a stop within the jerk bounds
            self.stats.stale_obstacles += 1;
            (self.core.stop_cycle(&q), Some(CycleStatus::SafeStop))
        } else {
            let dq = Vector7::from(state.dq);
            let kin = self.core.controller().panda().forward_kinematics(&q);
            let input = CycleInput {
                kin: &kin,
                q: &q,
                dq: &dq,
                world: &world,
                people: &self.frame,
            };
            (self.core.step(&input), None)
        };
        let us = self.solve_time_us(started);
        let stamp = twin_bus::stamp_for(state.stepping, state.time_s);
        // the command first (it is what the robot waits for), then what it was made of
        self.commands.put(&JointVelocityCommand {
            seq: state.seq,
            controller_id: self.id,
            stamp,
            dq: cycle.out.dq.into(),
            finished: false,
        })?;
        self.stats.commands += 1;
        self.answered = Some(state.seq);
        let mut d = wire::to_wire(state.seq, stamp, &self.method, &cycle, us);
        if let Some(s) = status {
            d.status = s;
        }
        self.people.diagnose(&people, &mut d);
        d.controller_id = self.id;
        self.diagnostics.put(&d)
    }

    /// Answers a state with the torque scheme's joint torques (the robot adds gravity); the
    /// diagnostics say what cycle it was, with no velocity-level figures.
    fn answer_with_torques(
        &mut self,
        state: &RobotState,
        world: &WorldFrame,
    ) -> Result<(), BusError> {
        let (q, dq) = (Vector7::from(state.q), Vector7::from(state.dq));
        let started = Instant::now();
        let kin = self.core.controller().panda().forward_kinematics(&q);
        let people = self
            .people
            .fill(&mut self.frame, self.people_max_age, age_at(state));
        let input = CycleInput {
            kin: &kin,
            q: &q,
            dq: &dq,
            world,
            people: &self.frame,
        };
        let Some(cycle) = self.core.torque_step(&input) else {
            return Ok(());
        };
        let us = self.solve_time_us(started);
        let stamp = twin_bus::stamp_for(state.stepping, state.time_s);
        self.torques.put(&JointTorqueCommand {
            seq: state.seq,
            controller_id: self.id,
            stamp,
            tau: cycle.tau.into(),
            finished: false,
        })?;
        self.stats.commands += 1;
        self.answered = Some(state.seq);
        let idle = self.core.idle_cycle();
        let mut d = wire::torque_to_wire(state.seq, stamp, &self.method, &idle, &cycle, &dq, us);
        self.people.diagnose(&people, &mut d);
        d.controller_id = self.id;
        self.diagnostics.put(&d)
    }

    /// The diagnostics of a state left unanswered (`StaleInput`), with the people as they are.
    fn idle_diagnostics(&mut self, state: &RobotState) -> Result<(), BusError> {
        let stamp = twin_bus::stamp_for(state.stepping, state.time_s);
        let mut d = wire::to_wire(state.seq, stamp, &self.method, &self.core.idle_cycle(), 0.0);
        d.status = CycleStatus::StaleInput;
        let people: PeopleStatus = self.people.status(self.people_max_age, age_at(state));
        self.people.diagnose(&people, &mut d);
        d.controller_id = self.id;
        self.diagnostics.put(&d)
    }

    /// Whether answering `state` would take the robot over (it is idle, or this node has not
    /// commanded it yet).
    fn would_take_over(&self, state: &RobotState) -> bool {
        !self.engaged || state.mode == RobotMode::Idle
    }

    /// Takes over an idle robot, or continues from what it executed when it extrapolated.
    fn follow(&mut self, state: &RobotState) {
        let commanded = MotionState {
            q: Vector7::from(state.q),
            dq: Vector7::from(state.dq_c),
            ddq: Vector7::from(state.ddq_c),
        };
        if self.would_take_over(state) {
            self.core.reset(commanded);
            if !self.engaged {
                self.stats.engagements += 1;
            }
            self.engaged = true;
            return;
        }
        let last = self.core.controller().last_command();
        if (last.dq - commanded.dq).amax() > 1e-12 || (last.ddq - commanded.ddq).amax() > 1e-9 {
            self.core.resync(commanded);
            self.stats.resyncs += 1;
        }
    }

    /// The world of this state as the wire delivered it; messages more than `lag` cycles
    /// behind the state are left out (stale).
    fn world(&self, state: &RobotState) -> WorldFrame {
        let mut world = WorldFrame::empty(state.time_s);
        let fresh = |seq: u64| seq + self.lag >= state.seq;
        self.obstacles.with(|o| {
            if let Some((o, _)) = o.filter(|(o, _)| fresh(o.seq)) {
                world.planes = o.planes.clone();
            }
        });
        self.wrench.with(|w| {
            if let Some((w, _)) = w.filter(|(w, _)| fresh(w.seq)) {
                world.wrench = Some(Vector6::new(
                    w.force[0],
                    w.force[1],
                    w.force[2],
                    w.torque[0],
                    w.torque[1],
                    w.torque[2],
                ));
            }
        });
        world
    }
}

/// A body's age at `state` (s): on the twin's clock in lockstep (the tracker stamps the twin
/// time it answered), by the wall-clock stamp in real time.
fn age_at(state: &RobotState) -> impl Fn(&BodyCapsules) -> f64 + '_ {
    move |body| match state.stepping {
        Stepping::Lockstep => (state.time_s - body.time_s).max(0.0),
        Stepping::RealTime => body.stamp.age().as_secs_f64(),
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

/// The scenario to run: the twin's (fetched from its `scenario` queryable, retried until
/// `wait`), checked against `local` when one was given.
pub fn twin_scenario(
    session: &Session,
    prefix: &Prefix,
    local: Option<(&Path, Scenario)>,
    wait: Duration,
    stop: &AtomicBool,
) -> Result<Scenario, NodeError> {
    let key = prefix.service_key(&topics::SCENARIO);
    let since = Instant::now();
    let reply = loop {
        if stop.load(Ordering::Relaxed) {
            return Err(NodeError::Stopped);
        }
        if let Some(r) = twin_bus::query(
            session,
            prefix,
            &topics::SCENARIO,
            Duration::from_millis(250),
        )? {
            break r;
        }
        if since.elapsed() > wait {
            return Err(NodeError::NoTwin { key, waited: wait });
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let served = Scenario::from_toml_str(&reply.toml, &format!("served by the twin ({key})"))?;
    match local {
        None => Ok(served),
        Some((_, mine)) if mine == served => Ok(mine),
        Some((path, mine)) => Err(NodeError::ScenarioMismatch {
            mine: mine.name,
            path: path.display().to_string(),
            twins: served.name,
            prefix: prefix.as_str().into(),
        }),
    }
}

mod cli;
pub use cli::{main_with, ControllerArgs};
