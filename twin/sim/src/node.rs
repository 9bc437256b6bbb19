//! The simulated Panda node: a thin zenoh shell around [`Twin`].
//!
//! Every cycle it publishes the world (obstacles, the wrench on the sensor) and then the robot
//! state; the controller answers that state with a command carrying its sequence number. In
//! real time the command must arrive before the next 1 ms tick or the cycle counts as missed;
//! in lockstep the twin waits for it (up to a timeout; not at all while in reflex, when no
//! controller commands), so runs are deterministic wherever the nodes are. It serves its
//! scenario (`scenario`) and recovery (`robot/recover`) as queryables.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use thiserror::Error;
use twin_bus::zenoh::pubsub::Subscriber;
use twin_bus::zenoh::query::Queryable;
use twin_bus::zenoh::Session;
use twin_bus::{on_message, serve, BusError, Pub};
use twin_model::Vector7;
use twin_protocol::{
    topics, Diagnostics, FrankaError, JointVelocityCommand, Obstacles, OperatorWrench, Prefix,
    RecoveryReply, RobotMode, RobotState, ScenarioReply, Stamp, Stepping, Wrench,
};
use twin_world::{push_window, Percentiles, Report, Scenario, ScenarioError};

use crate::fci::{FciServer, FciStats};
use crate::robot::TickEvent;
use crate::twin::{RobotErrorEvent, Twin};

/// Why the twin could not run.
#[derive(Debug, Error)]
pub enum SimError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("no controller took control within {0:?} (is one running and connected to this twin's endpoint and prefix?)")]
    NoController(Duration),
    #[error("the FCI server could not listen on {address}: {source} (libfranka's port 1337 on that address must be free; any 127.x.y.z is a loopback address)")]
    Fci {
        address: std::net::SocketAddr,
        source: std::io::Error,
    },
}

/// What the twin node needs besides its session.
#[derive(Debug, Clone)]
pub struct SimNodeConfig {
    pub scenario: Scenario,
    pub prefix: Prefix,
    pub stepping: Stepping,
    /// Cycles to run once a controller has taken control (default: the scenario's duration);
    /// 0 runs until stopped, keeping the report's metrics but no time series.
    pub cycles: usize,
    /// Lockstep: how long a cycle waits for its command before it counts as missed (default
    /// 2 s; after a missed cycle at most [`LOCKSTEP_AFTER_MISS`]).
    pub lockstep_timeout: Duration,
    /// How long to wait for a controller to take control (not with an FCI server, which
    /// waits for its clients as a robot does).
    pub start_timeout: Duration,
    /// Serve libfranka's FCI on this address (port 1337 for libfranka clients).
    pub fci: Option<std::net::SocketAddr>,
    /// Faults injected on the FCI link (real time).
    pub fci_faults: crate::fci::LinkFaults,
}

impl SimNodeConfig {
    pub fn new(scenario: Scenario, prefix: Prefix, stepping: Stepping) -> Self {
        let cycles = (scenario.duration_s / twin_model::CYCLE_S).round() as usize;
        SimNodeConfig {
            scenario,
            prefix,
            stepping,
            cycles,
            lockstep_timeout: Duration::from_secs(2),
            start_timeout: Duration::from_secs(30),
            fci: None,
            fci_faults: crate::fci::LinkFaults::default(),
        }
    }
}

/// How the nodes of a run were connected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Setting {
    /// One zenoh session for every node (local delivery, no sockets).
    Shared,
    /// One session per node, joined over loopback TCP.
    Isolated,
    /// One process per node, joined over loopback TCP.
    Split,
    /// The twin alone (`twin sim`), its peers elsewhere.
    External,
}

/// The report of a run on the twin: the metrics plus what the robot saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    #[serde(flatten)]
    pub report: Report,
    pub stepping: Stepping,
    pub setting: Setting,
    /// Reflexes raised, in order.
    pub robot_errors: Vec<RobotErrorEvent>,
    /// Cycles in which no command for the current state arrived in time.
    pub missed_cycles: u64,
    /// Robot state published to its command received by the twin (us).
    pub loop_latency_us: Percentiles,
    /// The same minus the controller's own computation of each cycle: what the messaging
    /// costs (us).
    pub loop_transport_us: Percentiles,
    /// Samples that did not decode (refused, counted).
    pub invalid_samples: u64,
    /// Commands from a second controller while the robot followed another, refused.
    pub foreign_commands: u64,
    /// Times the twin's own 1 kHz clock stalled over 5 cycles and was re-based (real time).
    pub clock_overruns: u64,
    /// Wall-clock time from the first command to the end (s): scenario time over this is the
    /// run's speed against real time (about 1 in real time; lockstep runs as fast as it can).
    #[serde(default)]
    pub wall_time_s: f64,
    /// Joint positions and velocities at the end.
    pub final_q: [f64; 7],
    pub final_dq: [f64; 7],
    pub final_mode: RobotMode,
    /// What the FCI server saw, when the twin served one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fci: Option<FciStats>,
}

/// Lockstep: the wait for a command after a cycle that got none (the controller is likely
/// gone: 20 such cycles to its reflex take 2 s, not 20 full waits).
pub const LOCKSTEP_AFTER_MISS: Duration = Duration::from_millis(100);

/// Publication times and diagnostics are kept for this many recent cycles.
const RING: usize = 64;

/// Commands and diagnostics as they arrive, with the latency of each command against its
/// state's publication. Fixed-size: nothing allocates per cycle (the latency window is
/// reserved up front).
struct Inbox {
    latest: Option<JointVelocityCommand>,
    /// Latency of `latest` (us), if its state's publication time was known.
    latest_latency: Option<f64>,
    published: [(u64, Instant); RING],
    diagnostics: [Option<Diagnostics>; RING],
    latencies: Vec<f64>,
    invalid: u64,
    /// The controller the robot follows (set by its first applied command, cleared when idle).
    owner: Option<u64>,
    /// Commands of other controllers, refused.
    foreign: u64,
    /// The operator's newest message, and (lockstep) whether the operator lags: past one
    /// wait for it, not waited for again until it answers a state.
    operator: Option<OperatorWrench>,
    operator_late: bool,
}

impl Inbox {
    fn published_at(&self, seq: u64) -> Option<Instant> {
        let (s, t) = self.published[(seq as usize) % RING];
        (s == seq).then_some(t)
    }

    fn diagnostics_of(&self, seq: u64) -> Option<Diagnostics> {
        self.diagnostics[(seq as usize) % RING].filter(|d| d.seq == seq)
    }

    /// The command for `seq` if it arrived, its diagnostics, and its latency.
    fn arrival(&self, seq: u64) -> Arrival {
        let command = self.latest.filter(|c| c.seq == seq);
        Arrival {
            command,
            diagnostics: command.and_then(|c| {
                self.diagnostics_of(seq)
                    .filter(|d| d.controller_id == c.controller_id)
            }),
            latency: command.and(self.latest_latency),
            operator: self.operator,
        }
    }

    /// Lockstep: whether the operator's answer to `seq` is still to come.
    fn operator_due(&self, expected: bool, seq: u64) -> bool {
        expected && !self.operator_late && self.operator.is_none_or(|o| o.seq != seq)
    }
}

/// What arrived for one cycle.
struct Arrival {
    command: Option<JointVelocityCommand>,
    diagnostics: Option<Diagnostics>,
    latency: Option<f64>,
    /// The operator's newest message (in lockstep, the one answering this state if it came).
    operator: Option<OperatorWrench>,
}

/// Lockstep: how long a cycle whose command is in waits on for the operator's answer before
/// the operator counts as lagging (the hands then hold as they were).
const OPERATOR_WAIT: Duration = Duration::from_secs(1);

type SharedInbox = Arc<(Mutex<Inbox>, Condvar)>;

/// A lock that survives a panicked holder (the data is plain numbers, always consistent).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The twin's 1 kHz clock (real time).
struct Clock {
    base: Instant,
    tick: u64,
    overruns: u64,
    period: Duration,
}

impl Clock {
    fn new() -> Self {
        Clock {
            base: Instant::now(),
            tick: 0,
            overruns: 0,
            period: Duration::from_secs_f64(twin_model::CYCLE_S),
        }
    }

    /// Sleeps to the next tick. When this thread itself woke late, the controller still gets
    /// 0.9 of a cycle after the state's publication (the twin's jitter is not the
    /// controller's miss), and a stall over 5 cycles re-bases the clock instead of bursting.
    fn wait(&mut self, published: Instant) {
        self.tick += 1;
        let scheduled = self.base + self.period * self.tick as u32;
        let next = scheduled.max(published + self.period.mul_f64(0.9));
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        if next > scheduled + self.period * 5 {
            self.base = next;
            self.tick = 0;
            self.overruns += 1;
        }
    }
}

/// The node's subscriptions, services and publishers.
struct Shell {
    inbox: SharedInbox,
    /// The scenario has a simulated operator: lockstep waits for their answers too.
    expects_operator: bool,
    twin: Arc<Mutex<Twin>>,
    state: Pub<RobotState>,
    obstacles: Pub<Obstacles>,
    wrench: Pub<Wrench>,
    _subscribers: [Subscriber<()>; 3],
    _services: [Queryable<()>; 2],
}

impl Shell {
    fn open(session: &Session, cfg: &SimNodeConfig, twin: Twin) -> Result<Self, SimError> {
        let p = &cfg.prefix;
        let inbox: SharedInbox = Arc::new((
            Mutex::new(Inbox {
                latest: None,
                latest_latency: None,
                published: [(u64::MAX, Instant::now()); RING],
                diagnostics: [None; RING],
                latencies: Vec::with_capacity(cfg.cycles.clamp(1, 1 << 20)),
                invalid: 0,
                owner: None,
                foreign: 0,
                operator: None,
                operator_late: false,
            }),
            Condvar::new(),
        ));
        let twin = Arc::new(Mutex::new(twin));
        let ib = inbox.clone();
        let commands = on_message(session, p, &topics::ROBOT_COMMAND, move |m, now| {
            let (mutex, cv) = &*ib;
            let mut g = lock(mutex);
            match m {
                Ok(c) if g.owner.is_some_and(|o| o != c.controller_id) => g.foreign += 1,
                Ok(c) => {
                    let latency = g
                        .published_at(c.seq)
                        .map(|t| now.duration_since(t).as_secs_f64() * 1e6);
                    if let Some(us) = latency {
                        push_window(&mut g.latencies, us);
                    }
                    g.latest = Some(c);
                    g.latest_latency = latency;
                    cv.notify_all();
                }
                Err(_) => g.invalid += 1,
            }
        })?;
        let ib = inbox.clone();
        let operator = on_message(session, p, &topics::OPERATOR_WRENCH, move |m, _| {
            let (mutex, cv) = &*ib;
            let mut g = lock(mutex);
            match m {
                Ok(o) => {
                    g.operator = Some(o);
                    g.operator_late = false;
                    cv.notify_all();
                }
                Err(_) => g.invalid += 1,
            }
        })?;
        let ib = inbox.clone();
        let diagnostics = on_message(session, p, &topics::CONTROLLER_DIAGNOSTICS, move |m, _| {
            let (mutex, cv) = &*ib;
            let mut g = lock(mutex);
            match m {
                // another controller's diagnostics must not stand for the owner's cycle
                Ok(d) if g.owner.is_some_and(|o| o != d.controller_id) => {}
                Ok(d) => {
                    g.diagnostics[(d.seq as usize) % RING] = Some(d);
                    cv.notify_all();
                }
                Err(_) => g.invalid += 1,
            }
        })?;
        let tw = twin.clone();
        let recover = serve(session, p, &topics::ROBOT_RECOVER, move || {
            let (recovered, cleared, message) = match lock(&tw).recover() {
                Ok(cleared) => (true, cleared, String::new()),
                Err(e) => (false, FrankaError::None, e.to_string()),
            };
            RecoveryReply {
                stamp: Stamp::now(),
                cleared,
                recovered,
                message,
            }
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
            expects_operator: cfg.scenario.operator.is_some(),
            state: Pub::new(session, p, &topics::ROBOT_STATE)?,
            obstacles: Pub::new(session, p, &topics::WORLD_OBSTACLES)?,
            wrench: Pub::new(session, p, &topics::ROBOT_WRENCH)?,
            inbox,
            twin,
            _subscribers: [commands, diagnostics, operator],
            _services: [recover, scenario],
        })
    }

    /// Publishes the world and then the state of cycle `seq`; returns the state and when it
    /// left.
    fn publish(
        &mut self,
        seq: u64,
        stepping: Stepping,
        last_command_seq: u64,
    ) -> Result<(RobotState, Instant), SimError> {
        let (state, world) = {
            let twin = lock(&self.twin);
            let w = twin.world();
            (
                twin.state_message(seq, stepping, last_command_seq),
                (w.planes.clone(), w.wrench),
            )
        };
        let (planes, wrench) = world;
        if !planes.is_empty() {
            self.obstacles.put(&Obstacles {
                seq,
                stamp: state.stamp,
                time_s: state.time_s,
                planes,
            })?;
        }
        if let Some(w) = wrench {
            self.wrench.put(&Wrench {
                seq,
                stamp: state.stamp,
                force: [w[0], w[1], w[2]],
                torque: [w[3], w[4], w[5]],
            })?;
        }
        let published = Instant::now();
        lock(&self.inbox.0).published[(seq as usize) % RING] = (seq, published);
        self.state.put(&state)?;
        Ok((state, published))
    }

    /// Lockstep: waits for the command answering `seq`, then briefly for its diagnostics (a
    /// controller that publishes none costs a short wait, not a cycle).
    fn await_command(&self, seq: u64, timeout: Duration) -> Arrival {
        let (mutex, cv) = &*self.inbox;
        let g = lock(mutex);
        let (g, _) = cv
            .wait_timeout_while(g, timeout, |g| g.latest.is_none_or(|c| c.seq != seq))
            .unwrap_or_else(PoisonError::into_inner);
        // the operator's hands answer the same state (their push is in the next reading)
        let op = self.expects_operator;
        let (mut g, _) = cv
            .wait_timeout_while(g, timeout.min(OPERATOR_WAIT), |g| {
                g.latest.is_some_and(|c| c.seq == seq) && g.operator_due(op, seq)
            })
            .unwrap_or_else(PoisonError::into_inner);
        if g.latest.is_some_and(|c| c.seq == seq) && g.operator_due(op, seq) {
            g.operator_late = true;
        }
        let (g, _) = cv
            .wait_timeout_while(g, Duration::from_millis(20), |g| {
                g.latest.is_some_and(|c| c.seq == seq) && g.arrival(seq).diagnostics.is_none()
            })
            .unwrap_or_else(PoisonError::into_inner);
        g.arrival(seq)
    }
}

/// Runs the twin on `session` for `cfg.cycles` cycles after a controller takes control (or
/// until `stop` is set); `progress(cycle, total)` every 100 cycles.
pub fn run(
    session: &Session,
    cfg: &SimNodeConfig,
    setting: Setting,
    mut progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunReport, SimError> {
    // cycles = 0: no end (until `stop`); the report then keeps its metrics only
    let endless = cfg.cycles == 0;
    let twin = Twin::new(&cfg.scenario, true, (!endless).then_some(cfg.cycles))?;
    let mut shell = Shell::open(session, cfg, twin)?;
    let mut fci = match cfg.fci {
        Some(address) => {
            let server =
                FciServer::bind_to(address).map_err(|source| SimError::Fci { address, source })?;
            Some(server.with_faults(cfg.fci_faults))
        }
        None => None,
    };
    let mut clock = Clock::new();
    let mut transport = Vec::with_capacity(cfg.cycles.clamp(1, 1 << 20));
    let waiting_since = Instant::now();
    let mut started_at: Option<Instant> = None;
    let (mut seq, mut last_command_seq) = (0u64, 0u64);
    let mut missed_last = false;
    loop {
        if let Some(f) = &mut fci {
            // a zenoh controller that has the moving robot keeps it
            let owner = lock(&shell.inbox.0).owner.is_some();
            let mut t = lock(&shell.twin);
            let zenoh_driven = owner && t.robot().mode() == RobotMode::Move && !f.motion_active();
            f.begin_cycle(&mut t, zenoh_driven);
        }
        let (state, published) = shell.publish(seq, cfg.stepping, last_command_seq)?;
        // libfranka's message ids start at 1 and increase by one a cycle
        let message_id = seq + 1;
        if let Some(f) = &mut fci {
            f.send_state(&lock(&shell.twin), message_id);
        }
        let (started, cycles) = {
            let t = lock(&shell.twin);
            (t.started(), t.cycles())
        };
        if stop.load(Ordering::Relaxed) || (started && !endless && cycles >= cfg.cycles) {
            break;
        }
        let fci_motion = fci.as_ref().is_some_and(|f| f.motion_active());
        // with an FCI server, a robot nobody drives idles at the cycle rate in lockstep too
        let fci_idle = fci.is_some() && !fci_motion && {
            let t = lock(&shell.twin);
            t.robot().mode() != RobotMode::Move || t.robot().stopping()
        };
        let mut fci_command = None;
        let arrival = match (cfg.stepping, fci.as_mut()) {
            (stepping, Some(f)) if fci_motion => {
                fci_command = match stepping {
                    Stepping::Lockstep => {
                        // until the motion's first command the client may still be reading
                        // older states: the cycle goes on at the clock's pace and takes the
                        // first command that comes; from then on each state waits for its own
                        let first = !f.motion_commanded();
                        let timeout = if first {
                            Duration::from_millis(1)
                        } else if missed_last {
                            cfg.lockstep_timeout.min(LOCKSTEP_AFTER_MISS)
                        } else {
                            cfg.lockstep_timeout
                        };
                        f.await_command(message_id, timeout, first)
                    }
                    Stepping::RealTime => {
                        clock.wait(published);
                        f.take_command(message_id)
                    }
                };
                let zenoh = lock(&shell.inbox.0).arrival(seq);
                if zenoh.command.is_some() {
                    f.refused_zenoh_command();
                }
                Arrival {
                    command: None,
                    diagnostics: None,
                    latency: None,
                    operator: zenoh.operator,
                }
            }
            // in reflex no controller commands: nothing to wait for
            (Stepping::Lockstep, _) if state.mode == RobotMode::Reflex => {
                lock(&shell.inbox.0).arrival(seq)
            }
            (Stepping::Lockstep, _) => {
                // a controller that answered the last state gets the whole wait (it may be
                // waiting for a person's frame, or descheduled); one that missed it is likely
                // gone, and the robot extrapolates to its reflex without a long wait a cycle
                let timeout = match (started, missed_last) {
                    _ if fci_idle => Duration::from_millis(1),
                    (false, _) => Duration::from_millis(20),
                    (true, false) => cfg.lockstep_timeout,
                    (true, true) => cfg.lockstep_timeout.min(LOCKSTEP_AFTER_MISS),
                };
                shell.await_command(seq, timeout)
            }
            (Stepping::RealTime, _) => {
                clock.wait(published);
                lock(&shell.inbox.0).arrival(seq)
            }
        };
        if let (Some(l), Some(d)) = (arrival.latency, arrival.diagnostics) {
            push_window(&mut transport, (l - d.solve_time_us).max(0.0));
        }
        if let Some(c) = &arrival.command {
            last_command_seq = c.seq;
        }
        if let Some(c) = &fci_command {
            last_command_seq = c.message_id;
        }
        missed_last = started
            && if fci_motion {
                fci_command.is_none()
            } else {
                arrival.command.is_none()
            };
        if state.mode == RobotMode::Idle && !fci_motion {
            // whoever commands an idle robot takes it over
            lock(&shell.inbox.0).owner = arrival.command.map(|c| c.controller_id);
        }
        let cycle_us = arrival.diagnostics.map_or(0.0, |d| d.solve_time_us);
        // lockstep: the operator's answer to this state; real time: their newest
        let operator = arrival
            .operator
            .filter(|o| cfg.stepping == Stepping::RealTime || o.seq == seq);
        let (started, cycles) = {
            let mut t = lock(&shell.twin);
            let dq = match (&fci, &fci_command) {
                (Some(f), Some(c)) => f.joint_command(c, &t),
                _ => arrival.command.map(|c| Vector7::from(c.dq)),
            };
            t.set_operator(operator.as_ref());
            let event: TickEvent = t.step(dq.as_ref(), arrival.diagnostics.as_ref(), cycle_us);
            if let Some(f) = &mut fci {
                f.after_cycle(&mut t, event, fci_command.as_ref());
            }
            (t.started(), t.cycles())
        };
        if !started && fci.is_none() && waiting_since.elapsed() > cfg.start_timeout {
            return Err(SimError::NoController(cfg.start_timeout));
        }
        if started && started_at.is_none() {
            started_at = Some(Instant::now());
        }
        if started && cycles % 100 == 0 {
            progress(cycles, cfg.cycles);
        }
        seq += 1;
    }
    let wall_time_s = started_at.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let clock = (clock.overruns, wall_time_s);
    let fci = fci.map(|f| f.stats());
    let mut report = finish(shell, cfg.stepping, setting, clock, transport, progress)?;
    report.fci = fci;
    Ok(report)
}

fn finish(
    shell: Shell,
    stepping: Stepping,
    setting: Setting,
    (clock_overruns, wall_time_s): (u64, f64),
    mut transport: Vec<f64>,
    mut progress: impl FnMut(usize, usize),
) -> Result<RunReport, SimError> {
    let (mut latencies, invalid, foreign) = {
        let g = lock(&shell.inbox.0);
        (g.latencies.clone(), g.invalid, g.foreign)
    };
    let outcome = {
        let mut twin = lock(&shell.twin);
        let cycles = twin.cycles();
        progress(cycles, cycles);
        twin.finish()
    };
    Ok(RunReport {
        report: outcome.report,
        stepping,
        setting,
        robot_errors: outcome.robot_errors,
        missed_cycles: outcome.missed_cycles,
        loop_latency_us: Percentiles::of(&mut latencies),
        loop_transport_us: Percentiles::of(&mut transport),
        invalid_samples: invalid,
        clock_overruns,
        wall_time_s,
        foreign_commands: foreign,
        final_q: outcome.final_state.q.into(),
        final_dq: outcome.final_state.dq.into(),
        final_mode: outcome.final_mode,
        fci: None,
    })
}

/// Asks the twin at `prefix` to clear its reflex; the reply says whether it did.
pub fn request_recovery(
    session: &Session,
    prefix: &Prefix,
    timeout: Duration,
) -> Result<Option<RecoveryReply>, BusError> {
    twin_bus::query(session, prefix, &topics::ROBOT_RECOVER, timeout)
}
