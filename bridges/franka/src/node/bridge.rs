//! The bridge's cycle: one state of the arm in, its world and state out on zenoh, the
//! controller's answer through the gate to the arm.

use std::sync::atomic::Ordering;
use std::time::Instant;

use franka_fci::client::ClientError;
use franka_fci::FciClient;
use franka_fci::{
    Command, MoveControllerMode, MoveMotionGenerator, MoveRequest, Request, RobotCommand, Status,
    Version,
};
use twin_model::{JointLimits, Panda, Vector7, CYCLE_S};
use twin_protocol::{FrankaError, RecoveryReply, Stamp, Stepping};
use twin_world::Histogram;

use super::shell::{Answer, Shell};
use super::{
    FrankaConfig, FrankaNodeError, FrankaStats, Gates, Motion, Stops, APPLIED_WAIT,
    LOCKSTEP_AFTER_MISS, LOCKSTEP_BEFORE_START, LOCKSTEP_GLANCE,
};
use crate::{CycleInfo, Gate, StopReason, TorqueGate, Verdict};

pub(super) struct Bridge<'a> {
    cfg: &'a FrankaConfig,
    client: FciClient,
    shell: Shell,
    panda: Panda,
    limits: JointLimits,
    pub(super) stats: FrankaStats,
    latency: Histogram,
    seq: u64,
    missed: u32,
    last_command_seq: u64,
    /// States since the controller's first command.
    done_cycles: usize,
    motion: Option<Motion>,
    /// The run's end was asked for: the last motion is being stopped.
    ended: bool,
}

impl<'a> Bridge<'a> {
    pub(super) fn new(cfg: &'a FrankaConfig, client: FciClient, shell: Shell) -> Self {
        Bridge {
            stats: FrankaStats {
                version: client.version().number(),
                ..FrankaStats::default()
            },
            cfg,
            client,
            shell,
            panda: Panda::default(),
            limits: JointLimits::panda(),
            latency: Histogram::new(),
            seq: 0,
            missed: 0,
            last_command_seq: 0,
            done_cycles: 0,
            motion: None,
            ended: false,
        }
    }

    pub(super) fn finish(mut self) -> FrankaStats {
        if let Some(m) = self.motion.take() {
            self.stats.gate.add(&m.gates.counts());
        }
        self.stats.latency_us = self.latency.percentiles();
        self.stats
    }

    /// One state of the arm; `false` once the run is over.
    pub(super) fn cycle(&mut self, stops: Stops<'_>) -> Result<bool, FrankaNodeError> {
        let s = self.client.read_newest_state()?;
        let arrived = Instant::now();
        self.stats.states += 1;
        self.arm_answers(&s)?;
        // one reading of both, the stop first: a halt (stored before its stop) is never seen
        // as a stop alone
        let stop_asked = stops.stop.load(Ordering::SeqCst);
        if stops.halt.load(Ordering::SeqCst) {
            self.halt()?;
        }
        if self.ended && self.motion.is_none() {
            return Ok(false);
        }
        if self.motion.is_none() {
            self.recoveries(&s)?;
        }
        if let Some(m) = &mut self.motion {
            if m.finishing || !m.visible(&s) {
                // the motion's end is on its way, or its start not in the arm's state yet
                return Ok(true);
            }
            if let Some(first) = m.first.take() {
                // the first command answers this state: the motion's time zero
                m.origin = Some(s.message_id);
                let (c, verdict, finished) = m.gates.next(Some(&first), s.message_id);
                let finished = finished || matches!(verdict, Verdict::Stopped(_));
                let torque = matches!(m.gates, Gates::Torque(_));
                send(&mut self.client, c, finished, torque)?;
                m.finishing = finished;
                self.latency.record(arrived.elapsed().as_secs_f64() * 1e6);
                return Ok(true);
            }
            if m.unapplied < APPLIED_WAIT {
                if !m.applied(&s) {
                    // sent before the first command arrived
                    m.unapplied += 1;
                    return Ok(true);
                }
                // the state after the cycle that applied it: time zero was the cycle before
                m.unapplied = APPLIED_WAIT;
                m.origin = Some(s.message_id.saturating_sub(1));
            }
        }
        let answer = self.publish_and_wait(&s, arrived)?;
        let stopping = stop_asked || (self.cfg.cycles > 0 && self.done_cycles >= self.cfg.cycles);
        match self.motion {
            None if stopping => return Ok(false),
            None => self.start(&s, answer)?,
            Some(_) => self.drive(&s, answer, stopping, arrived)?,
        }
        Ok(true)
    }

    /// The arm's answers on the command connection: a motion's end, with its reason.
    fn arm_answers(&mut self, s: &franka_fci::RobotState) -> Result<(), FrankaNodeError> {
        let v = self.client.version();
        while let Some((h, bytes)) = self.client.poll_response()? {
            if Command::from_code(v, h.command).ok() != Some(Command::Move) {
                continue;
            }
            let status = franka_fci::service::Response::decode(v, Command::Move, &bytes)
                .map_err(ClientError::from)?
                .status;
            if status == Status::ReflexAborted {
                let names: Vec<&str> = s.reflex_reason.names().collect();
                self.stats.reflexes.push(names.join(", "));
            }
            if let Some(m) = self.motion.take() {
                self.stats.gate.add(&m.gates.counts());
            }
            self.shell.release();
        }
        Ok(())
    }

    /// Ends a running motion at once with `StopMove` (its `Move` then ends preempted), as
    /// libfranka's `Robot::stop` does; the run ends.
    fn halt(&mut self) -> Result<(), FrankaNodeError> {
        self.ended = true;
        let Some(m) = &mut self.motion else {
            return Ok(());
        };
        if m.finishing {
            return Ok(());
        }
        m.finishing = true;
        let (status, _) = self.client.request(&Request::StopMove)?;
        self.stats
            .stops
            .push(format!("halted: StopMove, the arm answered {status:?}"));
        Ok(())
    }

    /// `robot/recover` while the arm is idle: libfranka's `AutomaticErrorRecovery`.
    fn recoveries(&mut self, s: &franka_fci::RobotState) -> Result<(), FrankaNodeError> {
        while let Ok(reply) = self.shell.recover.try_recv() {
            let (status, _) = self.client.request(&Request::AutomaticErrorRecovery)?;
            let r = RecoveryReply {
                stamp: Stamp::now(),
                cleared: if status == Status::Success {
                    crate::error_of(s)
                } else {
                    FrankaError::None
                },
                recovered: status == Status::Success,
                message: if status == Status::Success {
                    String::new()
                } else {
                    format!("the arm answered {status:?}")
                },
            };
            let _ = reply.send(r);
        }
        Ok(())
    }

    /// Publishes the cycle and waits for the controller's answer to it.
    fn publish_and_wait(
        &mut self,
        s: &franka_fci::RobotState,
        arrived: Instant,
    ) -> Result<Option<Answer>, FrankaNodeError> {
        let m = self.motion.as_ref();
        let time_s = m
            .and_then(|m| m.origin)
            .map_or(0.0, |o| s.message_id.saturating_sub(o) as f64 * CYCLE_S);
        let info = CycleInfo {
            seq: self.seq,
            stamp: twin_bus::stamp_for(self.cfg.stepping, time_s),
            time_s,
            stepping: self.cfg.stepping,
            missed_cycles: self.missed,
            last_command_seq: self.last_command_seq,
        };
        let commanded = m.and_then(|m| m.gates.commanded().copied());
        let torque = m.is_some_and(|m| matches!(m.gates, Gates::Torque(_)));
        self.shell
            .publish(self.cfg, s, commanded.as_ref(), torque, &self.panda, &info)?;
        let wait = match (self.cfg.stepping, m) {
            (Stepping::RealTime, _) => self.cfg.deadline.saturating_sub(arrived.elapsed()),
            // a controller that missed the last state is likely gone: the gate's stop comes
            // within a second, not after its cycles of full waits
            (Stepping::Lockstep, Some(_)) if self.missed > 0 => {
                self.cfg.lockstep_timeout.min(LOCKSTEP_AFTER_MISS)
            }
            (Stepping::Lockstep, Some(_)) => self.cfg.lockstep_timeout,
            (Stepping::Lockstep, None) if self.stats.motions == 0 => LOCKSTEP_BEFORE_START,
            // an arm a controller has left idles at the cycle rate
            (Stepping::Lockstep, None) => LOCKSTEP_GLANCE,
        };
        let answer = if self.ended {
            None
        } else {
            self.shell.await_command(self.seq, wait)
        };
        self.seq += 1;
        if self.stats.motions > 0 {
            // the run's cycles count from the controller's first command, as the twin's do
            self.done_cycles += 1;
        }
        if let Some(c) = &answer {
            self.last_command_seq = c.seq();
            self.missed = 0;
        } else if self.motion.is_some() {
            self.missed += 1;
        }
        Ok(answer)
    }

    /// An idle arm and the controller's command: the pre-flight, then the motion of its
    /// interface.
    fn start(
        &mut self,
        s: &franka_fci::RobotState,
        answer: Option<Answer>,
    ) -> Result<(), FrankaNodeError> {
        let Some(c) = answer.filter(|c| !c.finished()) else {
            return Ok(());
        };
        if s.robot_mode != franka_fci::RobotMode::Idle {
            return Ok(());
        }
        let (gates, checked, mode) = match &c {
            Answer::Velocity(v) => {
                let gate = Gate::at_rest(Vector7::from(s.q), self.limits);
                let checked = gate.admits(&Vector7::from(v.dq));
                let mode = (
                    MoveControllerMode::JointImpedance,
                    MoveMotionGenerator::JointVelocity,
                );
                (Gates::Velocity(gate), checked, mode)
            }
            Answer::Torque(t) => {
                let checked = TorqueGate::admits(&Vector7::from(t.tau));
                // version 5 runs torques beside a joint velocity generator held at zero
                let generator = match self.client.version() {
                    Version::V5 => MoveMotionGenerator::JointVelocity,
                    Version::V10 => MoveMotionGenerator::None,
                };
                let mode = (MoveControllerMode::ExternalController, generator);
                (Gates::Torque(TorqueGate::new()), checked, mode)
            }
        };
        if let Err(reason) = checked {
            self.stats
                .stops
                .push(format!("the motion was not started: {reason}"));
            return Ok(());
        }
        let (status, _) = self
            .client
            .request(&Request::Move(MoveRequest::new(mode.0, mode.1)))?;
        if status != Status::MotionStarted {
            return Err(FrankaNodeError::MoveRefused(status));
        }
        self.stats.motions += 1;
        self.motion = Some(Motion {
            gates,
            first: Some(c),
            origin: None,
            finishing: false,
            unapplied: 0,
        });
        Ok(())
    }

    /// A running motion: the controller's answer (or none) through the gate to the arm.
    fn drive(
        &mut self,
        s: &franka_fci::RobotState,
        answer: Option<Answer>,
        stopping: bool,
        arrived: Instant,
    ) -> Result<(), FrankaNodeError> {
        let Some(m) = &mut self.motion else {
            return Ok(());
        };
        if stopping {
            m.gates.stop(StopReason::Asked);
            self.ended = true;
        }
        let (c, verdict, asked_finish) = m.gates.next(answer.as_ref(), s.message_id);
        let finished = match verdict {
            Verdict::Stopped(reason) => {
                if reason != StopReason::Asked {
                    self.stats.stops.push(reason.to_string());
                }
                true
            }
            Verdict::Sent => asked_finish,
            _ => false,
        };
        let torque = matches!(m.gates, Gates::Torque(_));
        send(&mut self.client, c, finished, torque)?;
        self.latency.record(arrived.elapsed().as_secs_f64() * 1e6);
        m.finishing = finished;
        Ok(())
    }
}

/// Sends a cycle's command, the motion's end flagged as its interface ends it: a velocity
/// motion (and version 5's torques, beside their held generator) by the generator's finish, a
/// version 10 torque motion by the torque command's.
fn send(
    client: &mut FciClient,
    mut c: RobotCommand,
    finished: bool,
    torque: bool,
) -> Result<(), ClientError> {
    if torque && client.version() == Version::V10 {
        c.torque_command_finished = finished;
    } else {
        c.motion_generation_finished = finished;
    }
    client.send_command(&c)
}
