//! A torque-controlled motion on the dynamic plant: the robot's side of Franka's torque
//! interface around the [`Plant`]. Each cycle the command is checked ([`TorqueCheck`]), the
//! robot adds its own gravity compensation (from *its* model: the arm and the load the client
//! set, which need not be the plant's), the sum must lie in the motors' range, the plant moves,
//! and the robot estimates the external torque as its model's expectation minus what the
//! sensors measure, so unmodelled friction and a wrong load show up there as on the real arm.

use nalgebra::{Matrix6, Vector3};
use twin_model::{Dynamics, JointLimits, Matrix6x7, MotionState, Vector6, Vector7, CYCLE_S};
use twin_types::FrankaError;
use twin_world::robot::DynamicsSpec;

use crate::plant::Plant;
use crate::torque::{collision_reflex, in_range, Accepted, CollisionThresholds, TorqueCheck};

/// Cut-off of the first-order filter on the external-torque estimate
/// (`tau_ext_hat_filtered`; Hz). Assumption: Franka does not document its filter; this is
/// libfranka's default cut-off for its own command filter (`kDefaultCutoffFrequency`).
pub const EXTERNAL_TORQUE_CUTOFF_HZ: f64 = 100.0;

/// A torque motion in progress.
#[derive(Debug, Clone)]
pub struct TorqueMotion {
    check: TorqueCheck,
    plant: Plant,
    /// The robot's own model (arm and the client's load), for its gravity compensation and
    /// its estimate.
    model: Dynamics,
    thresholds: CollisionThresholds,
    limits: JointLimits,
    gravity: Vector3<f64>,
    /// `tau_ext_hat_filtered` (N m).
    tau_ext: Vector7,
    /// `dtau_J` (N m/s).
    dtau_j: Vector7,
    filter: f64,
}

/// One accepted cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueCycle {
    pub state: MotionState,
    pub accepted: Accepted,
}

impl TorqueMotion {
    /// Starts from rest at `q0`: `arm` is the true arm and load, `model` the robot's idea of
    /// them.
    pub fn new(
        q0: Vector7,
        arm: Dynamics,
        model: Dynamics,
        spec: &DynamicsSpec,
        thresholds: CollisionThresholds,
        limits: JointLimits,
        gravity: Vector3<f64>,
    ) -> Self {
        TorqueMotion {
            check: TorqueCheck::new(CYCLE_S),
            plant: Plant::new(q0, arm, spec, gravity),
            model,
            thresholds,
            limits,
            gravity,
            tau_ext: Vector7::zeros(),
            dtau_j: Vector7::zeros(),
            filter: 1.0 - (-std::f64::consts::TAU * EXTERNAL_TORQUE_CUTOFF_HZ * CYCLE_S).exp(),
        }
    }

    /// One cycle of `period` (s) with the command that arrived (N m without gravity, or none)
    /// while `external` acts on the links (N m); `jacobian` the flange's, for the estimated
    /// wrench. An error is the reflex the robot raises.
    pub fn cycle(
        &mut self,
        command: Option<&Vector7>,
        external: &Vector7,
        jacobian: &Matrix6x7,
        period: f64,
    ) -> Result<TorqueCycle, FrankaError> {
        let accepted = self.check.check(command)?;
        let g_model = self.model.gravity(self.plant.q(), &self.gravity);
        let target = accepted.commanded + g_model;
        in_range(&target)?;
        let before = *self.plant.tau_j();
        self.plant.step(&target, external, period);
        self.dtau_j = (self.plant.tau_j() - before) / period;
        let state = MotionState {
            q: *self.plant.q(),
            dq: *self.plant.dq(),
            ddq: *self.plant.ddq(),
        };
        for i in 0..7 {
            if state.q[i] <= self.limits.q_min[i] || state.q[i] >= self.limits.q_max[i] {
                return Err(FrankaError::JointPositionLimitsViolation);
            }
            if state.dq[i].abs() >= self.limits.dq_max[i] {
                return Err(FrankaError::JointVelocityViolation);
            }
        }
        let expected = self
            .model
            .inverse_dynamics(&state.q, &state.dq, &state.ddq, &self.gravity);
        let raw = expected - self.plant.tau_j();
        self.tau_ext += (raw - self.tau_ext) * self.filter;
        let wrench = wrench_of(jacobian, &self.tau_ext);
        if let Some(e) = collision_reflex(&self.tau_ext, &wrench, &self.thresholds) {
            return Err(e);
        }
        Ok(TorqueCycle { state, accepted })
    }

    /// Consecutive cycles without a command.
    pub fn missed(&self) -> u32 {
        self.check.missed()
    }

    /// `tau_J`: the sensed link torque, gravity included (N m).
    pub fn tau_j(&self) -> &Vector7 {
        self.plant.tau_j()
    }

    /// `tau_J_d`: the last command (N m, without gravity).
    pub fn tau_j_d(&self) -> &Vector7 {
        self.check.last()
    }

    /// `dtau_J` (N m/s).
    pub fn dtau_j(&self) -> &Vector7 {
        &self.dtau_j
    }

    /// `tau_ext_hat_filtered` (N m).
    pub fn tau_ext(&self) -> &Vector7 {
        &self.tau_ext
    }

    /// The plant (its friction, its energy).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Starts where the joint controller's plant is (the dynamic arm may still settle after a
    /// motion ended): the measured motion goes on without a jump.
    pub fn resume_from(&mut self, plant: &Plant) {
        self.plant.continue_from(plant);
    }

    /// The robot's own model.
    pub fn model(&self) -> &Dynamics {
        &self.model
    }
}

/// The wrench at the Jacobian's point that explains joint torques `tau` best (least squares,
/// `J^T w = tau`); zero where `J J^T` is singular.
pub fn wrench_of(jacobian: &Matrix6x7, tau: &Vector7) -> Vector6 {
    let jjt: Matrix6<f64> = jacobian * jacobian.transpose();
    match jjt.cholesky() {
        Some(c) => c.solve(&(jacobian * tau)),
        None => Vector6::zeros(),
    }
}

#[cfg(test)]
mod tests_tracking {
    use super::*;
    use twin_model::{FRANKA_GRAVITY, Q_START};

    #[test]
    fn the_internal_controller_tracks_a_commanded_motion_closely() {
        let q0 = Vector7::from(Q_START);
        let mut t = JointTracking::new(
            q0,
            Dynamics::panda(),
            &DynamicsSpec::default(),
            FRANKA_GRAVITY,
        );
        // a smooth 0.3 rad/s bump on joint 4 over 1 s, integrated as the kinematic twin does
        let mut reference = MotionState::at_rest(q0);
        for k in 0..1500 {
            let s = (k as f64 * CYCLE_S).min(1.0);
            let v = 0.15 * (1.0 - (std::f64::consts::TAU * s).cos());
            let mut dq = Vector7::zeros();
            dq[3] = v;
            reference = reference.advanced(&dq, CYCLE_S);
            t.cycle(&reference, &Vector7::zeros(), CYCLE_S);
        }
        let f = t.figures();
        assert_eq!(f.cycles, 1500);
        // precise, as the thesis finds the velocity interface, but not exact
        assert!(f.max_error_rad > 1e-6 && f.max_error_rad < 5e-3, "{f:?}");
        assert_eq!(f.max_error_joint, 4);
        assert!(
            (t.state().q - reference.q).amax() < 5e-4,
            "settled: {}",
            t.state().q - reference.q
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use twin_model::{FrictionModel, Panda, FRANKA_GRAVITY, Q_START};

    fn motion(friction: FrictionModel) -> TorqueMotion {
        let spec = DynamicsSpec {
            friction,
            ..DynamicsSpec::default()
        };
        TorqueMotion::new(
            Vector7::from(Q_START),
            Dynamics::panda(),
            Dynamics::panda(),
            &spec,
            CollisionThresholds::default(),
            JointLimits::panda(),
            FRANKA_GRAVITY,
        )
    }

    #[test]
    fn zero_torque_holds_the_arm_and_estimates_nothing() {
        let mut m = motion(FrictionModel::Gaz2019);
        let j = Panda::default().jacobian(&Vector7::from(Q_START));
        for _ in 0..1000 {
            m.cycle(Some(&Vector7::zeros()), &Vector7::zeros(), &j, CYCLE_S)
                .unwrap();
        }
        assert!((m.plant().q() - Vector7::from(Q_START)).amax() < 1e-9);
        assert!(m.tau_ext().amax() < 1e-6, "{}", m.tau_ext());
    }

    #[test]
    fn a_push_reads_as_external_torque_and_a_hard_one_is_a_reflex() {
        let mut m = motion(FrictionModel::Gaz2019);
        let j = Panda::default().jacobian(&Vector7::from(Q_START));
        let mut push = Vector7::zeros();
        push[0] = 3.0;
        for _ in 0..50 {
            m.cycle(Some(&Vector7::zeros()), &push, &j, CYCLE_S)
                .unwrap();
        }
        // the estimate sees the push, less what friction and the motors took
        assert!(
            m.tau_ext()[0] > 1.0 && m.tau_ext()[0] < 3.5,
            "{}",
            m.tau_ext()[0]
        );
        push[0] = 40.0;
        let mut raised = None;
        for _ in 0..50 {
            if let Err(e) = m.cycle(Some(&Vector7::zeros()), &push, &j, CYCLE_S) {
                raised = Some(e);
                break;
            }
        }
        assert!(
            matches!(
                raised,
                Some(FrankaError::JointReflex | FrankaError::CartesianReflex)
            ),
            "{raised:?}"
        );
    }

    #[test]
    fn computed_torque_with_the_robot_model_gives_the_acceleration_asked() {
        // no friction, a stiff fast loop, no motor inertia: the plant is the model
        let spec = DynamicsSpec {
            friction: FrictionModel::None,
            motor_inertia_kg_m2: [0.0; 7],
            torque_bandwidth_hz: 1e5,
            ..DynamicsSpec::default()
        };
        let q0 = Vector7::from(Q_START);
        let model = Dynamics::panda();
        let mut m = TorqueMotion::new(
            q0,
            Dynamics::panda(),
            model.clone(),
            &spec,
            CollisionThresholds::default(),
            JointLimits::panda(),
            FRANKA_GRAVITY,
        );
        let a = Vector7::from([0.3, -0.2, 0.1, 0.4, -0.5, 0.6, -0.7]);
        let j = Panda::default().jacobian(&q0);
        // ramp in (the rate bound), then hold M a + c
        for k in 1..=200 {
            let s = (k as f64 / 200.0).min(1.0);
            let (q, dq) = (*m.plant().q(), *m.plant().dq());
            let tau = model.mass_matrix(&q) * (a * s) + model.coriolis(&q, &dq);
            m.cycle(Some(&tau), &Vector7::zeros(), &j, CYCLE_S).unwrap();
        }
        let err = (m.plant().ddq() - a).amax();
        assert!(
            err < 0.02 * a.amax(),
            "acceleration {} vs {a}",
            m.plant().ddq()
        );
    }
}

/// libfranka's default joint stiffness of the robot's internal joint impedance controller
/// (N m/rad; `setDefaultBehavior`'s `setJointImpedance`, the `K_theta` of `SetJointImpedance`).
pub const DEFAULT_JOINT_STIFFNESS: [f64; 7] =
    [3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0];

/// The dynamic arm under the robot's internal joint controller (`[robot] model = "dynamic"`,
/// the velocity and position interfaces): the motion generator's commanded state is the
/// reference of a joint impedance controller with the robot's own gravity compensation,
/// `tau = g(q) + K (q_c - q) + D (dq_c - dq)`, and the plant moves under it. `K` is
/// `SetJointImpedance`'s (libfranka's default until set); `D` damps each joint critically for
/// its inertia at the start pose (an assumption: Franka documents neither its damping nor any
/// feed-forward, so there is none).
#[derive(Debug, Clone)]
pub struct JointTracking {
    plant: Plant,
    stiffness: Vector7,
    damping: Vector7,
    /// Each joint's inertia at the start pose with the motors' apparent one (kg m^2).
    inertia: Vector7,
    gravity: Vector3<f64>,
    figures: twin_world::TrackingFigures,
}

impl JointTracking {
    /// At rest at `q0`, `arm` the true arm and load (the robot's model of them the same).
    pub fn new(q0: Vector7, arm: Dynamics, spec: &DynamicsSpec, gravity: Vector3<f64>) -> Self {
        let apparent = Vector7::from(spec.motor_inertia_kg_m2) / (1.0 + spec.torque_gain);
        let inertia = arm.mass_matrix(&q0).diagonal() + apparent;
        let mut t = JointTracking {
            plant: Plant::new(q0, arm, spec, gravity),
            stiffness: Vector7::zeros(),
            damping: Vector7::zeros(),
            inertia,
            gravity,
            figures: twin_world::TrackingFigures::default(),
        };
        t.set_stiffness(&Vector7::from(DEFAULT_JOINT_STIFFNESS));
        t
    }

    /// `SetJointImpedance`: new stiffness (N m/rad), the damping critical for it.
    pub fn set_stiffness(&mut self, k: &Vector7) {
        self.stiffness = k.map(|v| v.max(0.0));
        self.damping = Vector7::from_fn(|i, _| 2.0 * (self.stiffness[i] * self.inertia[i]).sqrt());
    }

    /// One cycle towards the commanded state `reference` while `external` acts on the links;
    /// the measured state after it.
    pub fn cycle(
        &mut self,
        reference: &MotionState,
        external: &Vector7,
        period: f64,
    ) -> MotionState {
        let (q, dq) = (*self.plant.q(), *self.plant.dq());
        let g = self.plant.dynamics().gravity(&q, &self.gravity);
        let tau = g
            + self.stiffness.component_mul(&(reference.q - q))
            + self.damping.component_mul(&(reference.dq - dq));
        self.plant.step(&tau, external, period);
        self.figures.record(&reference.q, self.plant.q());
        self.state()
    }

    /// The measured state.
    pub fn state(&self) -> MotionState {
        MotionState {
            q: *self.plant.q(),
            dq: *self.plant.dq(),
            ddq: *self.plant.ddq(),
        }
    }

    /// The sensed link torque (N m).
    pub fn tau_j(&self) -> &Vector7 {
        self.plant.tau_j()
    }

    /// Takes the arm over where a torque motion left it, moving as it moved.
    pub fn resume_from(&mut self, plant: &Plant) {
        self.plant.continue_from(plant);
    }

    /// The plant the joint controller moves.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// How closely the arm followed so far.
    pub fn figures(&self) -> twin_world::TrackingFigures {
        self.figures
    }
}
