//! The bridge's zenoh side: the controller's commands of either interface into one inbox, the
//! recovery and scenario services, and the publishers of the arm's state, torques and world.

use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use twin_bus::zenoh::pubsub::Subscriber;
use twin_bus::zenoh::query::Queryable;
use twin_bus::zenoh::Session;
use twin_bus::{lock, on_message, serve, serve_scenario, BusError, Pub};
use twin_model::{MotionState, Panda};
use twin_protocol::{
    topics, FrankaError, JointTorqueCommand, JointTorques, JointVelocityCommand, Message,
    Obstacles, Prefix, RecoveryReply, RobotState, Stamp, Topic, Wrench,
};

use super::{FrankaConfig, WrenchSource};
use crate::{state_message, CycleInfo};

/// A command of the controller, of either interface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Answer {
    Velocity(JointVelocityCommand),
    Torque(JointTorqueCommand),
}

impl Answer {
    pub(super) fn seq(&self) -> u64 {
        match self {
            Answer::Velocity(c) => c.seq,
            Answer::Torque(c) => c.seq,
        }
    }

    fn controller_id(&self) -> u64 {
        match self {
            Answer::Velocity(c) => c.controller_id,
            Answer::Torque(c) => c.controller_id,
        }
    }

    /// libfranka's `MotionFinished`.
    pub(super) fn finished(&self) -> bool {
        match self {
            Answer::Velocity(c) => c.finished,
            Answer::Torque(c) => c.finished,
        }
    }
}

impl From<JointVelocityCommand> for Answer {
    fn from(c: JointVelocityCommand) -> Self {
        Answer::Velocity(c)
    }
}

impl From<JointTorqueCommand> for Answer {
    fn from(c: JointTorqueCommand) -> Self {
        Answer::Torque(c)
    }
}

/// The newest command of the controller, for the state it answers.
#[derive(Default)]
struct Inbox {
    latest: Option<Answer>,
    owner: Option<u64>,
    foreign: u64,
}

type SharedInbox = Arc<(Mutex<Inbox>, Condvar)>;

/// A recovery request from `robot/recover`, answered by the loop.
pub(super) type Recovery = mpsc::Sender<RecoveryReply>;

pub(super) struct Shell {
    inbox: SharedInbox,
    pub(super) recover: mpsc::Receiver<Recovery>,
    state: Pub<RobotState>,
    torques: Pub<JointTorques>,
    obstacles: Pub<Obstacles>,
    wrench: Pub<Wrench>,
    _subscribers: [Subscriber<()>; 2],
    _services: [Queryable<()>; 2],
}

/// Each command of one interface into the inbox, unless another controller's.
fn on_answer<M: Message + Into<Answer>>(
    session: &Session,
    p: &Prefix,
    topic: &Topic<M>,
    inbox: &SharedInbox,
) -> Result<Subscriber<()>, BusError> {
    let ib = inbox.clone();
    on_message(session, p, topic, move |m: Result<M, _>, _| {
        let Ok(c) = m.map(Into::into) else {
            return;
        };
        let (mutex, cv) = &*ib;
        let mut g = lock(mutex);
        if g.owner.is_some_and(|o| o != c.controller_id()) {
            g.foreign += 1;
            return;
        }
        g.latest = Some(c);
        cv.notify_all();
    })
}

impl Shell {
    pub(super) fn open(session: &Session, cfg: &FrankaConfig) -> Result<Self, BusError> {
        let p = &cfg.prefix;
        let inbox: SharedInbox = Arc::default();
        let velocity = on_answer(session, p, &topics::ROBOT_COMMAND, &inbox)?;
        let torque = on_answer(session, p, &topics::ROBOT_TORQUE_COMMAND, &inbox)?;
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
        let scenario = serve_scenario(session, p, &cfg.scenario.name, cfg.scenario.to_toml())?;
        Ok(Shell {
            inbox,
            recover,
            state: Pub::new(session, p, &topics::ROBOT_STATE)?,
            torques: Pub::new(session, p, &topics::ROBOT_TORQUES)?,
            obstacles: Pub::new(session, p, &topics::WORLD_OBSTACLES)?,
            wrench: Pub::new(session, p, &topics::ROBOT_WRENCH)?,
            _subscribers: [velocity, torque],
            _services: [recover_service, scenario],
        })
    }

    /// The controller's command answering state `seq`, waiting up to `timeout` for it.
    pub(super) fn await_command(&self, seq: u64, timeout: Duration) -> Option<Answer> {
        let (mutex, cv) = &*self.inbox;
        let end = Instant::now() + timeout;
        let mut g = lock(mutex);
        loop {
            if let Some(c) = g.latest.filter(|c| c.seq() == seq) {
                g.owner.get_or_insert(c.controller_id());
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
    pub(super) fn release(&self) {
        lock(&self.inbox.0).owner = None;
    }

    /// The world of the cycle, the arm's torques, then its state (the order the twin
    /// publishes them in); `torque`: a torque motion runs.
    pub(super) fn publish(
        &mut self,
        cfg: &FrankaConfig,
        s: &franka_fci::RobotState,
        commanded: Option<&MotionState>,
        torque: bool,
        panda: &Panda,
        info: &CycleInfo,
    ) -> Result<(), BusError> {
        let world = cfg.scenario.world_at(info.time_s);
        self.obstacles.put(&Obstacles {
            seq: info.seq,
            stamp: Stamp::now(),
            time_s: info.time_s,
            planes: world.planes.clone(),
        })?;
        if cfg.wrench == WrenchSource::Arm {
            let w = s.K_F_ext_hat_K;
            self.wrench.put(&Wrench {
                seq: info.seq,
                stamp: Stamp::now(),
                force: [w[0], w[1], w[2]],
                torque: [w[3], w[4], w[5]],
            })?;
        }
        self.torques.put(&JointTorques {
            seq: info.seq,
            stamp: Stamp::now(),
            tau_j: s.tau_J,
            tau_j_d: s.tau_J_d,
            dtau_j: s.dtau_J,
            tau_ext: s.tau_ext_hat_filtered,
            controlled: torque,
        })?;
        self.state.put(&state_message(s, commanded, panda, info))
    }
}
