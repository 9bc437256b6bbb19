//! The simulated Panda node: a thin zenoh shell around [`Twin`].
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
use twin_protocol::{topics, Prefix, RecoveryReply, RobotMode, Stepping};
use twin_world::{Histogram, Percentiles, Report, Scenario, ScenarioError};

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
    /// Every this many driven cycles, a line on stderr with the window's missed cycles and
    /// loop-latency percentiles (a soak's figures over time; `None`: no lines).
    pub stats_every: Option<usize>,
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
            stats_every: None,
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

/// Cycles without a word from the operator's node after which its hands leave the handle
/// (0.1 s): a silent operator is not pushing the arm on with their last push.
pub const OPERATOR_SILENT_CYCLES: u64 = 100;

/// Lockstep: the wait for a command after a cycle that got none (the controller is likely
/// gone: 20 such cycles to its reflex take 2 s, not 20 full waits).
pub const LOCKSTEP_AFTER_MISS: Duration = Duration::from_millis(100);

mod shell;
use shell::{Arrival, Clock, Shell};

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
    let mut transport = Histogram::new();
    let waiting_since = Instant::now();
    let mut started_at: Option<Instant> = None;
    let (mut seq, mut last_command_seq) = (0u64, 0u64);
    let mut missed_last = false;
    let mut window = Window::new(cfg.stats_every);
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
                if state.dq.iter().all(|v| *v == 0.0) {
                    // standing until someone recovers it: at the cycle rate, not a flood
                    std::thread::sleep(clock.period);
                }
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
            transport.record((l - d.solve_time_us).max(0.0));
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
        let (started, cycles, raised) = {
            let mut t = lock(&shell.twin);
            let dq = match (&fci, &fci_command) {
                (Some(f), Some(c)) => f.joint_command(c, &t),
                _ => arrival.command.map(|c| Vector7::from(c.dq)),
            };
            t.set_operator(operator.as_ref());
            if arrival
                .operator
                .is_some_and(|o| seq > o.seq + OPERATOR_SILENT_CYCLES)
            {
                t.release_hands();
            }
            let event: TickEvent = t.step(dq.as_ref(), arrival.diagnostics.as_ref(), cycle_us);
            if let Some(f) = &mut fci {
                f.after_cycle(&mut t, event, fci_command.as_ref());
            }
            (
                t.started(),
                t.cycles(),
                matches!(event, TickEvent::Raised(_)),
            )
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
        if started {
            // a robot standing in reflex or idle misses nothing: only a moving one's count
            let missed = missed_last && state.mode == RobotMode::Move;
            window.record(cycles, arrival.latency, missed, raised);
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
