//! The simulated Panda's zenoh node: a thin shell around the pure [`Twin`] that carries out
//! the per-cycle decisions of [`twin_sim::policy`] and, when asked, serves libfranka's FCI
//! (`twin-fci-server`).
//!
//! Every cycle it publishes the world (obstacles, the wrench on the sensor) and then the robot
//! state; the controller answers that state with a command carrying its sequence number. In
//! real time the command must arrive before the next 1 ms tick or the cycle counts as missed;
//! in lockstep the twin waits for it (up to a timeout; not at all while in reflex, when no
//! controller commands), so runs are deterministic wherever the nodes are. It serves its
//! scenario (`scenario`) and recovery (`robot/recover`) as queryables.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use thiserror::Error;
use twin_bus::zenoh::Session;
use twin_bus::{lock, BusError};
use twin_model::Vector7;
use twin_protocol::{topics, Prefix, RecoveryReply, RobotMode, RobotState, Stepping};
use twin_world::{Histogram, Percentiles, Report, Scenario, ScenarioError};

use franka_fci::RobotCommand;
use twin_fci_server::{FciServer, FciStats, LinkFaults};
use twin_sim::policy::{self, CycleView, Driver, Plan, Policy, Wait, ZenohCommand};
use twin_sim::robot::{error_of, FinishError};
use twin_sim::torque::CollisionThresholds;
use twin_sim::{RobotErrorEvent, TickEvent, Twin};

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
    pub fci_faults: LinkFaults,
    /// Every this many driven cycles, a line on stderr with the window's missed cycles and
    /// loop-latency percentiles (a soak's figures over time; `None`: no lines).
    pub stats_every: Option<usize>,
    /// Lockstep, repeatable (`twin run --repeatable`): until a controller takes the idle robot,
    /// its one state goes out again unchanged (the same seq, nothing stepped) instead of a new
    /// idle cycle every [`policy::LOCKSTEP_BEFORE_START`], so that how long the nodes took to
    /// come up changes nothing in the run.
    pub repeatable: bool,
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
            fci_faults: LinkFaults::default(),
            stats_every: None,
            repeatable: false,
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

fn is_zero(n: &u64) -> bool {
    *n == 0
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
    /// Robot state published to its command received by the twin (us), over the whole run
    /// (from a fixed-memory histogram: within 0.4 %, the maximum exact).
    pub loop_latency_us: Percentiles,
    /// The same minus the controller's own computation of each cycle: what the messaging
    /// costs (us).
    pub loop_transport_us: Percentiles,
    /// Samples that did not decode (refused, counted).
    pub invalid_samples: u64,
    /// Commands from a second controller while the robot followed another, refused.
    pub foreign_commands: u64,
    /// Commands that came after their cycle had ended: counted, never acted on (the robot had
    /// extrapolated without them).
    #[serde(default)]
    pub late_commands: u64,
    /// Commands of the other interface than the running motion's (a velocity command in a
    /// torque motion or the reverse), or torques that could not start a motion: refused.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub refused_commands: u64,
    /// Times the twin's own 1 kHz clock stalled over 5 cycles and was re-based (real time).
    pub clock_overruns: u64,
    /// Wall-clock time from the first command to the end (s): scenario time over this is the
    /// run's speed against real time (about 1 in real time; lockstep runs as fast as it can).
    #[serde(default)]
    pub wall_time_s: f64,
    /// Where the run's wall time went (us, summed over the run): the twin's own steps, and
    /// the controller's computation of each cycle as its diagnostics report it (timings only:
    /// no result depends on them).
    #[serde(default)]
    pub twin_step_total_us: f64,
    #[serde(default)]
    pub controller_total_us: f64,
    /// Joint positions and velocities at the end.
    pub final_q: [f64; 7],
    pub final_dq: [f64; 7],
    pub final_mode: RobotMode,
    /// What the FCI server saw, when the twin served one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fci: Option<FciStats>,
}

pub use twin_sim::policy::{LOCKSTEP_AFTER_MISS, OPERATOR_SILENT_CYCLES};

mod shell;
use shell::{Arrival, Clock, Command, Shell};

/// Runs the twin on `session` for `cfg.cycles` cycles after a controller takes control (or
/// until `stop` is set); `progress(cycle, total)` every 100 cycles.
pub fn run(
    session: &Session,
    cfg: &SimNodeConfig,
    setting: Setting,
    mut progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunReport, SimError> {
    let mut node = Node::open(session, cfg)?;
    while node.cycle(stop.load(Ordering::Relaxed), &mut progress)? {}
    let wall_time_s = node.started_at.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let clock = (node.clock.overruns, wall_time_s);
    let fci = node.fci.map(|f| f.stats());
    let refused = node.refused;
    let (twin_step_total_us, controller_total_us) =
        (node.twin_step_total_us, node.controller_total_us);
    let mut report = finish(
        node.shell,
        cfg.stepping,
        setting,
        clock,
        node.transport,
        progress,
    )?;
    report.fci = fci;
    report.refused_commands = refused;
    report.twin_step_total_us = twin_step_total_us;
    report.controller_total_us = controller_total_us;
    Ok(report)
}

/// The node's running state: the shell, the FCI server if it serves one, and what carries
/// from one cycle to the next. It carries out [`Policy`]'s decisions, it makes none.
struct Node<'a> {
    cfg: &'a SimNodeConfig,
    policy: Policy,
    shell: Shell,
    fci: Option<FciServer>,
    clock: Clock,
    transport: Histogram,
    waiting_since: Instant,
    started_at: Option<Instant>,
    seq: u64,
    last_command_seq: u64,
    missed_last: bool,
    /// Zenoh commands of the wrong interface, refused.
    refused: u64,
    window: Window,
    /// The run's time split (us, summed): the twin's steps, the controller's computation.
    twin_step_total_us: f64,
    controller_total_us: f64,
}

impl<'a> Node<'a> {
    fn open(session: &Session, cfg: &'a SimNodeConfig) -> Result<Self, SimError> {
        // cycles = 0: no end (until `stop`); the report then keeps its metrics only
        let endless = cfg.cycles == 0;
        let twin = Twin::new(&cfg.scenario, true, (!endless).then_some(cfg.cycles))?;
        let shell = Shell::open(session, cfg, twin)?;
        let fci = match cfg.fci {
            Some(address) => {
                let server = FciServer::bind_to(address)
                    .map_err(|source| SimError::Fci { address, source })?;
                Some(server.with_faults(cfg.fci_faults))
            }
            None => None,
        };
        Ok(Node {
            cfg,
            policy: Policy {
                stepping: cfg.stepping,
                lockstep_timeout: cfg.lockstep_timeout,
                cycles: cfg.cycles,
            },
            shell,
            fci,
            clock: Clock::new(),
            transport: Histogram::new(),
            waiting_since: Instant::now(),
            started_at: None,
            seq: 0,
            last_command_seq: 0,
            missed_last: false,
            refused: 0,
            window: Window::new(cfg.stats_every),
            twin_step_total_us: 0.0,
            controller_total_us: 0.0,
        })
    }

    /// One cycle: publish, wait as planned, step. `false` once the run is over.
    fn cycle(
        &mut self,
        stop: bool,
        progress: &mut impl FnMut(usize, usize),
    ) -> Result<bool, SimError> {
        if let Some(f) = &mut self.fci {
            let owner = lock(&self.shell.inbox.0).owner.is_some();
            let mut t = lock(&self.shell.twin);
            let zenoh = policy::zenoh_drives(owner, t.robot().mode(), f.motion_active());
            f.begin_cycle(&mut t, zenoh);
        }
        let (state, published) =
            self.shell
                .publish(self.seq, self.cfg.stepping, self.last_command_seq)?;
        // libfranka's message ids start at 1 and increase by one a cycle
        let message_id = self.seq + 1;
        if let Some(f) = &mut self.fci {
            f.send_state(&lock(&self.shell.twin), message_id);
        }
        let (view, cycles) = self.view(&state);
        if self.policy.finished(stop, view.started, cycles) {
            return Ok(false);
        }
        let plan = self.policy.plan(&view);
        let (arrival, fci_command) = self.await_arrival(plan, message_id, published);
        if policy::holds(&plan, fci_command.is_some()) {
            self.missed_last = false;
            self.seq += 1;
            return Ok(true);
        }
        if self.cfg.repeatable
            && !view.started
            && arrival.command.is_none()
            && fci_command.is_none()
        {
            // the same state again, for a node that subscribed after it went out
            if self.fci.is_none() && self.waiting_since.elapsed() > self.cfg.start_timeout {
                return Err(SimError::NoController(self.cfg.start_timeout));
            }
            return Ok(true);
        }
        if let (Some(l), Some(d)) = (arrival.latency, arrival.diagnostics) {
            self.transport.record((l - d.solve_time_us).max(0.0));
        }
        if let Some(c) = &arrival.command {
            self.last_command_seq = c.seq;
        }
        if let Some(c) = &fci_command {
            self.last_command_seq = c.message_id;
        }
        self.missed_last = policy::missed(
            view.started,
            plan.driver,
            fci_command.is_some(),
            arrival.command.is_some(),
        );
        if policy::takes_ownership(state.mode, plan.driver) {
            lock(&self.shell.inbox.0).owner = arrival.command.map(|c| c.controller_id);
        }
        let (started, cycles, raised) = self.step(&arrival, fci_command.as_ref());
        if !started && self.fci.is_none() && self.waiting_since.elapsed() > self.cfg.start_timeout {
            return Err(SimError::NoController(self.cfg.start_timeout));
        }
        if started && self.started_at.is_none() {
            self.started_at = Some(Instant::now());
        }
        if started && cycles % 100 == 0 {
            progress(cycles, self.cfg.cycles);
        }
        if started {
            let missed = policy::counts_as_missed(self.missed_last, state.mode);
            self.window.record(cycles, arrival.latency, missed, raised);
        }
        self.seq += 1;
        Ok(true)
    }

    /// What the policy needs of this cycle, and the cycles driven so far.
    fn view(&self, state: &RobotState) -> (CycleView, usize) {
        let t = lock(&self.shell.twin);
        let view = CycleView {
            mode: state.mode,
            stopping: t.robot().stopping(),
            standing: state.dq.iter().all(|v| *v == 0.0),
            started: t.started(),
            missed_last: self.missed_last,
            fci: self.fci.is_some(),
            fci_motion: self.fci.as_ref().is_some_and(|f| f.motion_active()),
            fci_commanded: self.fci.as_ref().is_some_and(|f| f.motion_commanded()),
        };
        (view, t.cycles())
    }

    /// Waits for the cycle's command as planned: the zenoh arrival (with the operator's
    /// answer) and, when a libfranka motion drives, its UDP command.
    fn await_arrival(
        &mut self,
        plan: Plan,
        message_id: u64,
        published: Instant,
    ) -> (Arrival, Option<RobotCommand>) {
        let seq = self.seq;
        match (plan.driver, self.fci.as_mut()) {
            (Driver::Fci, Some(f)) => {
                let command = match plan.wait {
                    Wait::Command { timeout, first } => f.await_command(message_id, timeout, first),
                    Wait::Clock | Wait::Reflex { .. } => {
                        self.clock.wait(published);
                        f.take_command(message_id)
                    }
                };
                let zenoh = lock(&self.shell.inbox.0).arrival(seq);
                if zenoh.command.is_some() {
                    f.refused_zenoh_command();
                }
                let arrival = Arrival {
                    command: None,
                    diagnostics: None,
                    latency: None,
                    operator: zenoh.operator,
                };
                (arrival, command)
            }
            _ => {
                let arrival = match plan.wait {
                    Wait::Reflex { sleep } => {
                        if sleep {
                            // standing until someone recovers it: at the cycle rate
                            std::thread::sleep(self.clock.period);
                        }
                        lock(&self.shell.inbox.0).arrival(seq)
                    }
                    Wait::Command { timeout, .. } => self.shell.await_command(seq, timeout),
                    Wait::Clock => {
                        self.clock.wait(published);
                        lock(&self.shell.inbox.0).arrival(seq)
                    }
                };
                (arrival, None)
            }
        }
    }

    /// Steps the twin with the cycle's command and operator; (started, cycles, reflex raised).
    fn step(
        &mut self,
        arrival: &Arrival,
        fci_command: Option<&RobotCommand>,
    ) -> (bool, usize, bool) {
        let seq = self.seq;
        let cycle_us = arrival.diagnostics.map_or(0.0, |d| d.solve_time_us);
        let operator = arrival
            .operator
            .filter(|o| self.policy.operator_counts(o.seq, seq));
        let mut t = lock(&self.shell.twin);
        let zenoh = arrival.command.filter(|_| fci_command.is_none());
        let dq = match (&self.fci, fci_command) {
            (Some(f), Some(c)) => f.joint_command(c, &t),
            _ => zenoh.and_then(|c| {
                zenoh_command(&mut t, &c).unwrap_or_else(|Refused| {
                    self.refused += 1;
                    None
                })
            }),
        };
        t.set_operator(operator.as_ref());
        if arrival
            .operator
            .is_some_and(|o| policy::operator_silent(o.seq, seq))
        {
            t.release_hands();
        }
        let stepped = Instant::now();
        let event: TickEvent = t.step(dq.as_ref(), arrival.diagnostics.as_ref(), cycle_us);
        self.twin_step_total_us += stepped.elapsed().as_secs_f64() * 1e6;
        self.controller_total_us += cycle_us;
        if zenoh.is_some_and(|c| c.finished) && dq.is_some() && event == TickEvent::Applied {
            // the controller hands the robot back: idle if it stands, a reflex if it moves
            if let Err(FinishError::StillMoving(bound)) = t.finish_motion() {
                t.abort(error_of(bound));
            }
        }
        if let Some(f) = &mut self.fci {
            f.after_cycle(&mut t, event, fci_command);
        }
        (
            t.started(),
            t.cycles(),
            matches!(event, TickEvent::Raised(_)),
        )
    }
}

/// What the twin acts on for a zenoh command: a torque command on an idle robot starts a torque
/// motion (the robot modelling the scenario's tool; libfranka's default collision behaviour, or
/// its guiding thresholds when the scenario has an operator);
/// a command of the other interface than the running motion's is refused (counted); a torque
/// command while the robot stands in reflex is ignored, as a velocity command is.
fn zenoh_command(t: &mut Twin, c: &Command) -> Result<Option<Vector7>, Refused> {
    let values = Vector7::from(c.values);
    match policy::zenoh_command(c.torque, t.robot().mode(), t.torque_controlled()) {
        ZenohCommand::Act => Ok(Some(values)),
        ZenohCommand::Ignore => Ok(None),
        ZenohCommand::Refuse => Err(Refused),
        ZenohCommand::StartTorque => {
            let load = t.tool_load();
            // a guided scenario's arm takes a person's push without a reflex
            let thresholds = CollisionThresholds::for_guided(t.scenario().operator.is_some());
            t.start_torque(load, thresholds).map_err(|_| Refused)?;
            Ok(Some(values))
        }
    }
}

/// A zenoh command the robot would not act on.
struct Refused;

/// The soak's figures of one window of driven cycles, printed when it fills.
struct Window {
    every: usize,
    latencies: Histogram,
    missed: u64,
    reflexes: u64,
    last_cycle: usize,
}

impl Window {
    fn new(every: Option<usize>) -> Self {
        let every = every.unwrap_or(0);
        Window {
            every,
            // allocated once: the window is cleared, not regrown
            latencies: Histogram::new(),
            missed: 0,
            reflexes: 0,
            last_cycle: 0,
        }
    }

    fn record(&mut self, cycle: usize, latency_us: Option<f64>, missed: bool, raised: bool) {
        if self.every == 0 || cycle == self.last_cycle {
            return;
        }
        self.last_cycle = cycle;
        if let Some(l) = latency_us {
            self.latencies.record(l);
        }
        self.missed += u64::from(missed);
        self.reflexes += u64::from(raised);
        if cycle.is_multiple_of(self.every) {
            let p = self.latencies.percentiles();
            eprintln!(
                "stats: t {:.0} s, cycles {}, missed {}, reflexes {}, loop latency p50 {:.0} p99 {:.0} max {:.0} us",
                cycle as f64 * twin_model::CYCLE_S,
                self.every,
                self.missed,
                self.reflexes,
                p.p50,
                p.p99,
                p.max
            );
            self.latencies.clear();
            self.missed = 0;
            self.reflexes = 0;
        }
    }
}

fn finish(
    shell: Shell,
    stepping: Stepping,
    setting: Setting,
    (clock_overruns, wall_time_s): (u64, f64),
    transport: Histogram,
    mut progress: impl FnMut(usize, usize),
) -> Result<RunReport, SimError> {
    let (latencies, invalid, foreign, late) = {
        let g = lock(&shell.inbox.0);
        (g.latencies.percentiles(), g.invalid, g.foreign, g.late)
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
        loop_latency_us: latencies,
        loop_transport_us: transport.percentiles(),
        invalid_samples: invalid,
        clock_overruns,
        wall_time_s,
        foreign_commands: foreign,
        late_commands: late,
        refused_commands: 0,
        twin_step_total_us: 0.0,
        controller_total_us: 0.0,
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
