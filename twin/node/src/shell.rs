//! The node's shell around [`Twin`]: the inbox its subscriptions fill (commands, diagnostics,
//! the operator's answers, each command's latency), the real-time clock, and the publishers
//! and services of one cycle.

use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use twin_bus::zenoh::pubsub::Subscriber;
use twin_bus::zenoh::query::Queryable;
use twin_bus::zenoh::Session;
use twin_bus::{lock, on_message, serve, serve_scenario, Pub};
use twin_protocol::{
    topics, DecodeError, Diagnostics, FrankaError, JointTorqueCommand, JointTorques,
    JointVelocityCommand, Message, Obstacles, OperatorWrench, Prefix, RecoveryReply, RobotMode,
    RobotState, Stamp, Stepping, Topic, Wrench,
};
use twin_types::Chain;
use twin_world::Histogram;

use crate::{SimError, SimNodeConfig};
use twin_sim::policy::LOCKSTEP_POLL;
use twin_sim::Twin;

/// Publication times and diagnostics are kept for this many recent cycles.
pub(crate) const RING: usize = 64;

/// A zenoh command of either interface, as the inbox keeps it: the robot follows one controller
/// and, within a motion, one interface (the motion's first command chooses it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Command {
    pub(crate) seq: u64,
    pub(crate) controller_id: u64,
    /// Joint velocities (rad/s) or, when `torque`, link torques without gravity (N m).
    pub(crate) values: [f64; 7],
    pub(crate) torque: bool,
    /// The controller hands the robot back (libfranka's `MotionFinished`).
    pub(crate) finished: bool,
}

impl From<JointVelocityCommand> for Command {
    fn from(c: JointVelocityCommand) -> Self {
        Command {
            seq: c.seq,
            controller_id: c.controller_id,
            values: c.dq,
            torque: false,
            finished: c.finished,
        }
    }
}

impl From<JointTorqueCommand> for Command {
    fn from(c: JointTorqueCommand) -> Self {
        Command {
            seq: c.seq,
            controller_id: c.controller_id,
            values: c.tau,
            torque: true,
            finished: c.finished,
        }
    }
}

/// Commands and diagnostics as they arrive, with the latency of each command against its
/// state's publication. Fixed-size: nothing allocates per cycle (the latency histogram's
/// memory is set up front).
pub(crate) struct Inbox {
    pub(crate) latest: Option<Command>,
    /// Latency of `latest` (us), if its state's publication time was known.
    pub(crate) latest_latency: Option<f64>,
    pub(crate) published: [(u64, Instant); RING],
    pub(crate) diagnostics: [Option<Diagnostics>; RING],
    pub(crate) latencies: Histogram,
    pub(crate) invalid: u64,
    /// The controller the robot follows (set by its first applied command, cleared when idle).
    pub(crate) owner: Option<u64>,
    /// Commands of other controllers, refused.
    pub(crate) foreign: u64,
    /// The newest state published: a command answering an older one came past its cycle.
    pub(crate) newest: Option<u64>,
    /// The recent states published while the robot moved (by seq, as `published`): only a
    /// command to one of those is late (an idle robot just moved on to its next state).
    pub(crate) moving: [u64; RING],
    /// A controller whose command once came without diagnostics within lockstep's whole wait:
    /// it sends none, and its later cycles wait for them only briefly. Every other controller's
    /// diagnostics are waited for as its command is, so that a slow link cannot lose them.
    pub(crate) without_diagnostics: Option<u64>,
    /// Commands that came after their cycle had ended, never acted on.
    pub(crate) late: u64,
    /// The operator's newest message, and (lockstep) whether the operator lags: past one
    /// wait for it, not waited for again until it answers a state.
    pub(crate) operator: Option<OperatorWrench>,
    pub(crate) operator_late: bool,
    /// The node's thread waits on the condition variable: only then does an arrival wake it
    /// (a notification is a system call, and in a shared session every answer arrives on
    /// the waiting thread itself, before it waits).
    pub(crate) waiting: bool,
}

impl Inbox {
    pub(crate) fn published_at(&self, seq: u64) -> Option<Instant> {
        let (s, t) = self.published[(seq as usize) % RING];
        (s == seq).then_some(t)
    }

    pub(crate) fn diagnostics_of(&self, seq: u64) -> Option<Diagnostics> {
        self.diagnostics[(seq as usize) % RING].filter(|d| d.seq == seq)
    }

    /// The command for `seq` if it arrived, its diagnostics, and its latency.
    pub(crate) fn arrival(&self, seq: u64) -> Arrival {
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
    pub(crate) fn operator_due(&self, expected: bool, seq: u64) -> bool {
        expected && !self.operator_late && self.operator.is_none_or(|o| o.seq != seq)
    }
}

/// What arrived for one cycle.
pub(crate) struct Arrival {
    pub(crate) command: Option<Command>,
    pub(crate) diagnostics: Option<Diagnostics>,
    pub(crate) latency: Option<f64>,
    /// The operator's newest message (in lockstep, the one answering this state if it came).
    pub(crate) operator: Option<OperatorWrench>,
}

/// Lockstep: how long a cycle whose command is in waits on for the operator's answer before
/// the operator counts as lagging (the hands then hold as they were).
pub(crate) const OPERATOR_WAIT: Duration = Duration::from_secs(1);

pub(crate) type SharedInbox = Arc<(Mutex<Inbox>, Condvar)>;

/// The twin's 1 kHz clock (real time).
pub(crate) struct Clock {
    pub(crate) base: Instant,
    pub(crate) tick: u64,
    pub(crate) overruns: u64,
    pub(crate) period: Duration,
}

impl Clock {
    pub(crate) fn new() -> Self {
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
    pub(crate) fn wait(&mut self, published: Instant) {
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

/// Subscribes to one interface's commands: each goes into the inbox, unless it is another
/// controller's (refused), its cycle is over (late) or it does not decode (invalid).
fn on_command<M: Message + Into<Command>>(
    session: &Session,
    p: &Prefix,
    topic: &Topic<M>,
    inbox: &SharedInbox,
) -> Result<Subscriber<()>, twin_bus::BusError> {
    let ib = inbox.clone();
    on_message(session, p, topic, move |m: Result<M, DecodeError>, now| {
        let (mutex, cv) = &*ib;
        let mut g = lock(mutex);
        match m.map(Into::into) {
            Ok(c) if g.owner.is_some_and(|o| o != c.controller_id) => g.foreign += 1,
            Ok(c) => {
                let latency = g
                    .published_at(c.seq)
                    .map(|t| now.duration_since(t).as_secs_f64() * 1e6);
                if let Some(us) = latency {
                    g.latencies.record(us);
                }
                if g.newest.is_some_and(|n| c.seq < n) {
                    // its cycle is over: the moving robot extrapolated without it, and
                    // nothing acts on it (an idle one just went on to its next state)
                    let slot = (c.seq as usize) % RING;
                    if g.moving[slot] == c.seq || g.published_at(c.seq).is_none() {
                        g.late += 1;
                    }
                    return;
                }
                g.latest = Some(c);
                g.latest_latency = latency;
                if g.waiting {
                    cv.notify_all();
                }
            }
            Err(_) => g.invalid += 1,
        }
    })
}

/// The node's subscriptions, services and publishers.
pub(crate) struct Shell {
    pub(crate) inbox: SharedInbox,
    /// The scenario has a simulated operator: lockstep waits for their answers too.
    pub(crate) expects_operator: bool,
    pub(crate) twin: Arc<Mutex<Twin>>,
    pub(crate) state: Pub<RobotState>,
    pub(crate) obstacles: Pub<Obstacles>,
    pub(crate) wrench: Pub<Wrench>,
    pub(crate) torques: Pub<JointTorques>,
    pub(crate) _subscribers: [Subscriber<()>; 4],
    pub(crate) _services: [Queryable<()>; 2],
}

impl Shell {
    pub(crate) fn open(
        session: &Session,
        cfg: &SimNodeConfig,
        twin: Twin,
    ) -> Result<Self, SimError> {
        let p = &cfg.prefix;
        let inbox: SharedInbox = Arc::new((
            Mutex::new(Inbox {
                latest: None,
                latest_latency: None,
                published: [(u64::MAX, Instant::now()); RING],
                diagnostics: [None; RING],
                latencies: Histogram::new(),
                invalid: 0,
                owner: None,
                foreign: 0,
                newest: None,
                moving: [u64::MAX; RING],
                without_diagnostics: None,
                late: 0,
                operator: None,
                operator_late: false,
                waiting: false,
            }),
            Condvar::new(),
        ));
        let twin = Arc::new(Mutex::new(twin));
        let commands = on_command(session, p, &topics::ROBOT_COMMAND, &inbox)?;
        let torque_commands = on_command(session, p, &topics::ROBOT_TORQUE_COMMAND, &inbox)?;
        let ib = inbox.clone();
        let operator = on_message(session, p, &topics::OPERATOR_WRENCH, move |m, _| {
            let (mutex, cv) = &*ib;
            let mut g = lock(mutex);
            match m {
                Ok(o) => {
                    g.operator = Some(o);
                    g.operator_late = false;
                    if g.waiting {
                        cv.notify_all();
                    }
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
                    if g.waiting {
                        cv.notify_all();
                    }
                }
                Err(_) => g.invalid += 1,
            }
        })?;
        let tw = twin.clone();
        let recover = serve(session, p, &topics::ROBOT_RECOVER, move || {
            let (recovered, cleared, message) = match lock(&tw).recover() {
                Ok(cleared) => (true, cleared, String::new()),
                Err(e) => (false, FrankaError::None, Chain(&e).to_string()),
            };
            RecoveryReply {
                stamp: Stamp::now(),
                cleared,
                recovered,
                message,
            }
        })?;
        let scenario = serve_scenario(session, p, &cfg.scenario.name, cfg.scenario.to_toml())?;
        Ok(Shell {
            expects_operator: cfg.scenario.operator.is_some(),
            state: Pub::new(session, p, &topics::ROBOT_STATE)?,
            obstacles: Pub::new(session, p, &topics::WORLD_OBSTACLES)?,
            wrench: Pub::new(session, p, &topics::ROBOT_WRENCH)?,
            torques: Pub::new(session, p, &topics::ROBOT_TORQUES)?,
            inbox,
            twin,
            _subscribers: [commands, torque_commands, diagnostics, operator],
            _services: [recover, scenario],
        })
    }

    /// Publishes the world and then the state of cycle `seq`; returns the state and when it
    /// left.
    pub(crate) fn publish(
        &mut self,
        seq: u64,
        stepping: Stepping,
        last_command_seq: u64,
    ) -> Result<(RobotState, Instant), SimError> {
        let (state, world, torques) = {
            let twin = lock(&self.twin);
            let w = twin.world();
            let torques = twin
                .has_dynamics()
                .then(|| (twin.torques(), twin.torque_controlled()));
            (
                twin.state_message(
                    seq,
                    twin_bus::stamp_for(stepping, twin.time_s()),
                    stepping,
                    last_command_seq,
                ),
                (w.planes.clone(), w.wrench),
                torques,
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
        if let Some((t, controlled)) = torques {
            self.torques.put(&JointTorques {
                seq,
                stamp: state.stamp,
                tau_j: t.tau_j.into(),
                tau_j_d: t.tau_j_d.into(),
                dtau_j: t.dtau_j.into(),
                tau_ext: t.tau_ext.into(),
                controlled,
            })?;
        }
        let published = Instant::now();
        {
            let mut g = lock(&self.inbox.0);
            g.published[(seq as usize) % RING] = (seq, published);
            g.moving[(seq as usize) % RING] = if state.mode == RobotMode::Move {
                seq
            } else {
                u64::MAX
            };
            g.newest = Some(seq);
        }
        self.state.put(&state)?;
        Ok((state, published))
    }

    /// Lockstep: waits for the command answering `seq`, then briefly for its diagnostics (a
    /// controller that publishes none costs a short wait, not a cycle).
    pub(crate) fn await_command(&self, seq: u64, timeout: Duration) -> Arrival {
        let (mutex, cv) = &*self.inbox;
        // another session's answer takes two wake-ups of blocked threads to arrive, each
        // tens of microseconds on a virtual machine: a short poll first, giving the CPU to
        // whoever is ready (zenoh's receiving thread among them), then the condition variable
        let until = Instant::now() + LOCKSTEP_POLL;
        while Instant::now() < until {
            let g = lock(mutex);
            let answered = g.latest.filter(|c| c.seq == seq);
            let complete = g.arrival(seq).diagnostics.is_some()
                || answered.is_some_and(|c| g.without_diagnostics == Some(c.controller_id));
            if answered.is_some() && complete {
                break;
            }
            drop(g);
            std::thread::yield_now();
        }
        let mut g = lock(mutex);
        g.waiting = true;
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
        let id = g.latest.filter(|c| c.seq == seq).map(|c| c.controller_id);
        let wait = if id.is_some() && g.without_diagnostics == id {
            Duration::from_millis(20)
        } else {
            timeout
        };
        let (mut g, _) = cv
            .wait_timeout_while(g, wait, |g| {
                g.latest.is_some_and(|c| c.seq == seq) && g.arrival(seq).diagnostics.is_none()
            })
            .unwrap_or_else(PoisonError::into_inner);
        g.waiting = false;
        let arrival = g.arrival(seq);
        if arrival.command.is_some() && arrival.diagnostics.is_none() {
            g.without_diagnostics = id;
        }
        arrival
    }
}
