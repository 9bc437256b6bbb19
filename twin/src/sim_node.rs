//! The simulated Panda node: a thin zenoh shell around [`SimRobot`] and the scenario's world.
//!
//! Every cycle it publishes the world (obstacles, the wrench on the sensor) and then the robot
//! state; the controller answers that state with a command carrying its sequence number. In
//! real time the command must arrive before the next 1 ms tick or the cycle counts as missed;
//! in lockstep the twin waits for it (up to a timeout), so runs are deterministic wherever the
//! nodes are.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use controller::scenario::{
    push_window, CycleRecord, Percentiles, Report, ReportBuilder, Scenario,
};
use controller::wire;
use serde::{Deserialize, Serialize};
use thiserror::Error;
use twin_bus::zenoh::{Session, Wait};
use twin_bus::{decode_sample, on_message, BusError, Pub};
use twin_model::{Link, Panda, Vector7};
use twin_protocol::{
    encode, encoding, topics, Diagnostics, FrankaError, JointVelocityCommand, Obstacles, Plane,
    Prefix, RecoveryReply, RobotMode, RobotState, Stamp, Stepping, Wrench,
};

use crate::sim::{SimConfig, SimRobot, TickEvent};

/// Why the twin could not run.
#[derive(Debug, Error)]
pub enum SimError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Scenario(#[from] controller::ScenarioError),
    #[error("no controller took control within {0:?} (is one running and connected to this twin's endpoint and prefix?)")]
    NoController(Duration),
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
    /// Lockstep: how long a cycle waits for its command before it counts as missed.
    pub lockstep_timeout: Duration,
    /// How long to wait for a controller to take control.
    pub start_timeout: Duration,
}

impl SimNodeConfig {
    pub fn new(scenario: Scenario, prefix: Prefix, stepping: Stepping) -> Self {
        let cycles = (scenario.duration_s / twin_model::CYCLE_S).round() as usize;
        SimNodeConfig {
            scenario,
            prefix,
            stepping,
            cycles,
            lockstep_timeout: Duration::from_millis(500),
            start_timeout: Duration::from_secs(30),
        }
    }
}

/// A reflex the robot raised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotErrorEvent {
    /// Scenario time (s).
    pub t: f64,
    /// libfranka's name.
    pub error: String,
}

/// The report of a run on the twin: the controller's report plus what the robot saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    #[serde(flatten)]
    pub report: Report,
    /// `real_time` or `lockstep`.
    pub stepping: String,
    /// How the nodes were connected: `shared`, `isolated`, `split`, or `external`.
    pub setting: String,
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
    /// Joint positions and velocities at the end.
    pub final_q: [f64; 7],
    pub final_dq: [f64; 7],
    pub final_mode: RobotMode,
}

/// Commands as they arrive, with the latency of each against its state's publication.
struct Inbox {
    latest: Option<JointVelocityCommand>,
    /// Latency of `latest` (us), if its state's publication time was known.
    latest_latency: Option<f64>,
    published: Vec<(u64, Instant)>,
    latencies: Vec<f64>,
    diagnostics: BTreeMap<u64, Diagnostics>,
    invalid: u64,
    /// The controller the robot follows (set by its first applied command, cleared when idle).
    owner: Option<u64>,
    /// Commands of other controllers, refused.
    foreign: u64,
}

const PUBLISHED_RING: usize = 64;

impl Inbox {
    fn published_at(&self, seq: u64) -> Option<Instant> {
        let (s, t) = self.published[(seq as usize) % PUBLISHED_RING];
        (s == seq).then_some(t)
    }
}

/// Runs the twin on `session` for `cfg.cycles` cycles after a controller takes control (or
/// until `stop` is set); `progress(cycle, total)` every 100 cycles.
pub fn run(
    session: &Session,
    cfg: &SimNodeConfig,
    setting: &str,
    mut progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunReport, SimError> {
    let p = &cfg.prefix;
    let scenario = &cfg.scenario;
    let limits = scenario
        .limits()
        .map_err(|message| controller::ScenarioError::Invalid {
            source_name: scenario.name.clone(),
            message,
        })?;
    let sim_cfg = SimConfig {
        limits,
        ..SimConfig::default()
    };
    let period = sim_cfg.bounds.period;
    let sim = Arc::new(Mutex::new(SimRobot::new(
        Vector7::from(scenario.start),
        sim_cfg,
    )));
    let panda = Panda::default();

    let inbox = Arc::new((
        Mutex::new(Inbox {
            latest: None,
            latest_latency: None,
            published: vec![(u64::MAX, Instant::now()); PUBLISHED_RING],
            latencies: Vec::with_capacity(cfg.cycles.min(1 << 20)),
            diagnostics: BTreeMap::new(),
            invalid: 0,
            owner: None,
            foreign: 0,
        }),
        Condvar::new(),
    ));
    let ib = inbox.clone();
    let _commands = on_message(session, p, &topics::ROBOT_COMMAND, move |m, now| {
        let (lock, cv) = &*ib;
        let Ok(mut g) = lock.lock() else { return };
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
    let _diagnostics = on_message(session, p, &topics::CONTROLLER_DIAGNOSTICS, move |m, _| {
        let (lock, cv) = &*ib;
        let Ok(mut g) = lock.lock() else { return };
        match m {
            Ok(d) => {
                g.diagnostics.insert(d.seq, d);
                while g.diagnostics.len() > 256 {
                    g.diagnostics.pop_first();
                }
                cv.notify_all();
            }
            Err(_) => g.invalid += 1,
        }
    })?;
    let recover_key = p.service_key(&topics::ROBOT_RECOVER);
    let sim_q = sim.clone();
    let _recover = session
        .declare_queryable(recover_key.clone())
        .callback(move |query| {
            let result = sim_q.lock().map(|mut s| s.recover());
            let reply = match result {
                Ok(Ok(cleared)) => RecoveryReply {
                    stamp: Stamp::now(),
                    cleared,
                    recovered: true,
                    message: String::new(),
                },
                Ok(Err(e)) => RecoveryReply {
                    stamp: Stamp::now(),
                    cleared: FrankaError::None,
                    recovered: false,
                    message: e.to_string(),
                },
                Err(_) => RecoveryReply {
                    stamp: Stamp::now(),
                    cleared: FrankaError::None,
                    recovered: false,
                    message: "the twin's loop has failed".into(),
                },
            };
            let mut buf = Vec::new();
            encode(&reply, &mut buf);
            let _ = query
                .reply(query.key_expr().clone(), buf)
                .encoding(encoding::<RecoveryReply>())
                .wait();
        })
        .wait()
        .map_err(|e| BusError::Declare {
            what: "queryable",
            key: recover_key,
            message: e.to_string(),
        })?;

    let mut state_pub = Pub::<RobotState>::new(session, p, &topics::ROBOT_STATE)?;
    let mut obstacle_pub = Pub::<Obstacles>::new(session, p, &topics::WORLD_OBSTACLES)?;
    let mut wrench_pub = Pub::<Wrench>::new(session, p, &topics::ROBOT_WRENCH)?;

    // cycles = 0: no end (until `stop`); the report then keeps its metrics only
    let endless = cfg.cycles == 0;
    let mut builder = ReportBuilder::new(scenario, cfg.cycles)?;
    if endless {
        builder = builder.without_time_series();
    }
    let mut robot_errors = Vec::new();
    let mut missed_cycles = 0u64;
    let mut seq = 0u64;
    let mut time_s = 0.0;
    let mut started = false;
    let mut last_command_seq = 0u64;
    let waiting_since = Instant::now();
    let mut clock_base = Instant::now();
    let mut tick = 0u64;
    let mut overruns = 0u64;
    let mut transport = Vec::with_capacity(cfg.cycles.min(1 << 20));

    loop {
        // the world and the robot at cycle `seq`
        let (state, mode, error, missed) = {
            let s = sim.lock().expect("sim lock");
            (*s.state(), s.mode(), s.error(), s.missed())
        };
        let stamp = Stamp::now();
        if let Some((n, offset)) = scenario.obstacle.plane_at(time_s) {
            obstacle_pub.put(&Obstacles {
                seq,
                stamp,
                time_s,
                planes: vec![Plane {
                    normal: n.into(),
                    offset,
                }],
            })?;
        }
        if let Some(w) = scenario.wrench_at(time_s) {
            wrench_pub.put(&Wrench {
                seq,
                stamp,
                force: [w[0], w[1], w[2]],
                torque: [w[3], w[4], w[5]],
            })?;
        }
        let kin = panda.forward_kinematics(&state.q);
        let flange = kin.frame(Link::Flange);
        let quat = nalgebra::UnitQuaternion::from_rotation_matrix(&flange.rotation);
        let published = Instant::now();
        {
            let mut g = inbox.0.lock().expect("inbox lock");
            g.published[(seq as usize) % PUBLISHED_RING] = (seq, published);
        }
        state_pub.put(&RobotState {
            seq,
            stamp,
            time_s,
            q: state.q.into(),
            dq: state.dq.into(),
            dq_c: state.dq.into(),
            ddq_c: state.ddq.into(),
            flange_position: flange.translation.vector.into(),
            flange_orientation: [quat.i, quat.j, quat.k, quat.w],
            mode,
            error,
            stepping: cfg.stepping,
            missed_cycles: missed,
            last_command_seq,
        })?;

        if stop.load(Ordering::Relaxed) || (started && !endless && builder.cycles() >= cfg.cycles) {
            break;
        }

        // the command answering it, and the diagnostics sent right after it
        let (command, diag, latency) = match cfg.stepping {
            Stepping::Lockstep => {
                let timeout = if started {
                    cfg.lockstep_timeout
                } else {
                    Duration::from_millis(20)
                };
                let (lock, cv) = &*inbox;
                let g = lock.lock().expect("inbox lock");
                let (g, _) = cv
                    .wait_timeout_while(g, timeout, |g| g.latest.is_none_or(|c| c.seq != seq))
                    .expect("inbox lock");
                // a controller that publishes no diagnostics costs a short wait, not a cycle
                let (g, _) = cv
                    .wait_timeout_while(g, Duration::from_millis(20), |g| {
                        g.latest.is_some_and(|c| c.seq == seq) && !g.diagnostics.contains_key(&seq)
                    })
                    .expect("inbox lock");
                let command = g.latest.filter(|c| c.seq == seq);
                (
                    command,
                    command.and_then(|_| g.diagnostics.get(&seq).copied()),
                    command.and(g.latest_latency),
                )
            }
            Stepping::RealTime => {
                // the 1 kHz clock; when this thread itself woke late, the controller still
                // gets most of a cycle (the twin's jitter is not the controller's miss), and
                // a long stall re-bases the clock instead of bursting to catch up
                tick += 1;
                let scheduled = clock_base + Duration::from_secs_f64(tick as f64 * period);
                let next = scheduled.max(published + Duration::from_secs_f64(0.9 * period));
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                }
                if next > scheduled + Duration::from_secs_f64(5.0 * period) {
                    clock_base = next;
                    tick = 0;
                    overruns += 1;
                }
                let g = inbox.0.lock().expect("inbox lock");
                let command = g.latest.filter(|c| c.seq == seq);
                (
                    command,
                    command.and_then(|_| g.diagnostics.get(&seq).copied()),
                    command.and(g.latest_latency),
                )
            }
        };
        if let (Some(l), Some(d)) = (latency, diag) {
            push_window(&mut transport, (l - d.solve_time_us).max(0.0));
        }
        if let Some(c) = &command {
            last_command_seq = c.seq;
        }
        if mode == RobotMode::Idle {
            // whoever commands an idle robot takes it over
            let mut g = inbox.0.lock().expect("inbox lock");
            g.owner = command.map(|c| c.controller_id);
        }

        let dq = command.map(|c| Vector7::from(c.dq));
        let (event, q_next) = {
            let mut s = sim.lock().expect("sim lock");
            let e = s.tick(dq.as_ref());
            (e, s.state().q)
        };
        if !started && event != TickEvent::Idle {
            started = true;
        }
        if !started && waiting_since.elapsed() > cfg.start_timeout {
            return Err(SimError::NoController(cfg.start_timeout));
        }
        if started {
            if dq.is_none() && mode == RobotMode::Move {
                missed_cycles += 1;
            }
            let violation = match event {
                TickEvent::Raised(e) => {
                    robot_errors.push(RobotErrorEvent {
                        t: time_s,
                        error: e.name().into(),
                    });
                    (e != FrankaError::CommunicationConstraintsViolation).then(|| e.name())
                }
                _ => None,
            };
            let control = match (event, diag) {
                (TickEvent::Applied | TickEvent::Raised(_), Some(d)) if dq.is_some() => {
                    Some(wire::from_wire(&d))
                }
                _ => None,
            };
            builder.record(&CycleRecord {
                t: time_s,
                q: &state.q,
                q_next: &q_next,
                control: control.as_ref(),
                violation,
                cycle_us: diag.map_or(0.0, |d| d.solve_time_us),
            });
            time_s = builder.cycles() as f64 * period;
            if builder.cycles() % 100 == 0 {
                progress(builder.cycles(), cfg.cycles);
            }
        }
        seq += 1;
    }
    progress(builder.cycles(), cfg.cycles);

    let (final_state, final_mode) = {
        let s = sim.lock().expect("sim lock");
        (*s.state(), s.mode())
    };
    let (mut latencies, invalid, foreign) = {
        let g = inbox.0.lock().expect("inbox lock");
        (g.latencies.clone(), g.invalid, g.foreign)
    };
    Ok(RunReport {
        report: builder.finish(),
        stepping: match cfg.stepping {
            Stepping::Lockstep => "lockstep",
            Stepping::RealTime => "real_time",
        }
        .into(),
        setting: setting.into(),
        robot_errors,
        missed_cycles,
        loop_latency_us: Percentiles::of(&mut latencies),
        loop_transport_us: Percentiles::of(&mut transport),
        invalid_samples: invalid,
        clock_overruns: overruns,
        foreign_commands: foreign,
        final_q: final_state.q.into(),
        final_dq: final_state.dq.into(),
        final_mode,
    })
}

/// Asks the twin at `prefix` to clear its reflex; the reply says whether it did.
pub fn request_recovery(
    session: &Session,
    prefix: &Prefix,
    timeout: Duration,
) -> Result<Option<RecoveryReply>, BusError> {
    let key = prefix.service_key(&topics::ROBOT_RECOVER);
    let replies = session
        .get(key.clone())
        .timeout(timeout)
        .wait()
        .map_err(|e| BusError::Declare {
            what: "query",
            key,
            message: e.to_string(),
        })?;
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            if let Ok(r) = decode_sample::<RecoveryReply>(sample) {
                return Ok(Some(r));
            }
        }
    }
    Ok(None)
}
