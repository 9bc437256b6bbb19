//! The twin's arm beyond the kinematic interface: the measured state of the dynamic arm, a
//! torque motion's start and cycles, the torques a state reports, the joint controller's
//! hand-over.

use twin_model::{Link, MotionState, Vector7};
use twin_protocol::RobotMode;
use twin_world::Scenario;

use super::{external_wrench, Twin};
use crate::dynamic::TorqueMotion;
use crate::robot::TickEvent;
use crate::torque::CollisionThresholds;

/// The joint torques a robot state reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTorques {
    /// `tau_J`: sensed link torque, gravity included (N m).
    pub tau_j: Vector7,
    /// `tau_J_d`: the last torque command, without gravity (N m; zero outside torque control).
    pub tau_j_d: Vector7,
    /// `dtau_J` (N m/s).
    pub dtau_j: Vector7,
    /// `tau_ext_hat_filtered`: the external torque the robot estimates (N m).
    pub tau_ext: Vector7,
}

/// Why a torque motion could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TorqueStartError {
    #[error("the robot is not idle ({0:?})")]
    NotIdle(RobotMode),
    #[error("the load is not a physical body")]
    Load(#[source] twin_model::ModelError),
}

impl Twin {
    /// The arm's measured state: the dynamic plant's under a torque motion or the joint
    /// controller, the commanded motion itself on the kinematic twin.
    pub fn measured(&self) -> MotionState {
        match (&self.torque, &self.tracking) {
            (None, Some(t)) => t.state(),
            _ => *self.robot.state(),
        }
    }

    /// `SetJointImpedance`: the stiffness of the robot's joint controller on the dynamic arm
    /// (N m/rad; the kinematic twin tracks exactly and keeps none).
    pub fn set_joint_impedance(&mut self, k: &Vector7) {
        if let Some(t) = &mut self.tracking {
            t.set_stiffness(k);
        }
    }

    /// Starts a torque-controlled motion on the dynamic plant from the current state (at rest):
    /// `model_load` is the load the client told the robot of (its model's), `thresholds` its
    /// collision behaviour.
    pub fn start_torque(
        &mut self,
        model_load: twin_model::Load,
        thresholds: CollisionThresholds,
    ) -> Result<(), TorqueStartError> {
        if self.robot.mode() != RobotMode::Idle || self.robot.stopping() {
            return Err(TorqueStartError::NotIdle(self.robot.mode()));
        }
        let model = twin_model::Dynamics::panda()
            .with_load(model_load)
            .map_err(TorqueStartError::Load)?;
        let mut motion = TorqueMotion::new(
            self.robot.state().q,
            self.arm.clone(),
            model,
            &self.scenario.robot.dynamics,
            thresholds,
            *self.robot.limits(),
            twin_model::FRANKA_GRAVITY,
        );
        // on the dynamic arm the motion takes the arm where the joint controller holds it,
        // still settling if the last motion just ended (at rest before any motion: the same)
        if let Some(t) = &self.tracking {
            motion.resume_from(t.plant());
        }
        self.torque = Some(Box::new(motion));
        self.robot.begin_external();
        Ok(())
    }

    /// Whether the arm has a dynamic plant now (the dynamic model, or a torque motion on the
    /// kinematic twin): its torques are then the plant's.
    pub fn has_dynamics(&self) -> bool {
        self.torque.is_some() || self.tracking.is_some()
    }

    /// The load a zenoh torque controller's robot models: the scenario's tool, as the robot's
    /// end-effector setting would give it (none without a tool).
    pub fn tool_load(&self) -> twin_model::Load {
        self.scenario
            .tool
            .as_ref()
            .map_or_else(twin_model::Load::none, |t| {
                twin_model::Load::from_payload(&t.tool().whole)
            })
    }

    /// Whether a torque motion runs.
    pub fn torque_controlled(&self) -> bool {
        self.torque.is_some()
    }

    /// The torques of the current state: in a torque motion the plant's and the robot's
    /// estimate; otherwise the arm holding its pose against gravity and the world's wrench on
    /// the flange as the external torque.
    pub fn torques(&self) -> JointTorques {
        match &self.torque {
            Some(m) => JointTorques {
                tau_j: *m.tau_j(),
                tau_j_d: *m.tau_j_d(),
                dtau_j: *m.dtau_j(),
                tau_ext: *m.tau_ext(),
            },
            None => {
                let q = self.measured().q;
                let flange = self.kin.frame(Link::Flange).translation.vector;
                let tau_ext = self.kin.jacobian().transpose() * self.external_wrench(&flange);
                let tau_j = match &self.tracking {
                    Some(t) => *t.tau_j(),
                    None => self.arm.gravity(&q, &twin_model::FRANKA_GRAVITY) - tau_ext,
                };
                JointTorques {
                    tau_j,
                    tau_j_d: Vector7::zeros(),
                    dtau_j: Vector7::zeros(),
                    tau_ext,
                }
            }
        }
    }

    /// The world's torque on the links this cycle: its wrench at the flange through the
    /// flange's Jacobian.
    pub(super) fn external_torque(&self) -> Vector7 {
        let flange = self.kin.frame(Link::Flange).translation.vector;
        self.kin.jacobian().transpose() * self.external_wrench(&flange)
    }

    /// Ends a torque motion, if one runs: the robot's own controller takes the arm over where
    /// the plant left it, moving as it moved (its kinematic stop starts from that state, and the
    /// joint controller's plant continues the torque motion's). Whether one ran.
    pub(super) fn end_torque(&mut self) -> bool {
        let Some(motion) = self.torque.take() else {
            return false;
        };
        self.robot.take_over();
        if let Some(t) = &mut self.tracking {
            t.resume_from(motion.plant());
        }
        true
    }

    /// The torque motion's cycle, or the robot's own tick.
    pub(super) fn tick(&mut self, command: Option<&Vector7>) -> TickEvent {
        let moving = self.robot.mode() == RobotMode::Move && !self.robot.stopping();
        let Some(motion) = self.torque.as_mut().filter(|_| moving) else {
            self.end_torque();
            return self.robot.tick(command);
        };
        let flange = self.kin.frame(Link::Flange).translation.vector;
        let jacobian = self.kin.jacobian();
        let external = jacobian.transpose()
            * external_wrench(
                &self.kin,
                &self.scenario,
                self.sensor.as_ref(),
                &self.hand,
                self.world.time_s,
                &flange,
            );
        match motion.cycle(command, &external, &jacobian, self.robot.period()) {
            Ok(c) => {
                self.robot.follow(c.state, motion.missed());
                if c.accepted.repeated {
                    TickEvent::Extrapolated
                } else {
                    TickEvent::Applied
                }
            }
            Err(e) => {
                self.end_torque();
                self.robot.abort(e)
            }
        }
    }
}

/// The true arm with the scenario's tool on the flange (none without one).
pub(super) fn arm_of(scenario: &Scenario) -> twin_model::Dynamics {
    let arm = twin_model::Dynamics::panda();
    match &scenario.tool {
        Some(t) => {
            let load = twin_model::Load::from_payload(&t.tool().whole);
            arm.clone().with_load(load).unwrap_or(arm)
        }
        None => arm,
    }
}
