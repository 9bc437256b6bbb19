//! The dynamic twin's arm, pure: rigid links with Gaz et al.'s inertials and friction, the
//! motors behind the link-side torque sensors, and Franka's inner torque loop, integrated one
//! 1 ms cycle at a time (the model and every parameter's source: [`DynamicsSpec`]).
//!
//! Per cycle the robot hands the plant a *target* link torque (the command plus the robot's
//! own gravity compensation) and the external torque on the links (the operator's hands through
//! the Jacobian). The loop's lag is a first-order filter, exact for any step; the link equation
//! with the motors' apparent inertia,
//!
//! `(M(q) + B / (1 + K_T)) ddq = tau_target + tau_ext - c - g - tau_f(dq) - tau_m,f / (1 + K_T)`,
//!
//! is stepped with the friction taken implicitly (linearised at the current speed): joint 7, a
//! few grams of inertia against a friction slope of about 1.46 N m s/rad at rest, would
//! otherwise ring at 1 kHz. Sub-steps divide the cycle for accuracy, not for stability.

use nalgebra::Vector3;
use twin_model::{Dynamics, Friction, Matrix7, Vector7};
use twin_world::robot::DynamicsSpec;

/// The plant's state and parameters.
#[derive(Debug, Clone)]
pub struct Plant {
    dynamics: Dynamics,
    friction: Friction,
    /// `B / (1 + K_T)`: the motors' inertia as the link feels it through the loop (kg m^2).
    apparent_inertia: Vector7,
    /// `tau_m,f / (1 + K_T)`: the motors' losses as the link feels them (N m).
    apparent_motor_friction: Vector7,
    /// Weight of the new target per cycle in the loop's first-order lag.
    lag: f64,
    gravity: Vector3<f64>,
    substeps: u32,
    q: Vector7,
    dq: Vector7,
    ddq: Vector7,
    /// The regulated target after the loop's lag (N m).
    target: Vector7,
    /// The sensed link torque `tau_J` (N m).
    tau_j: Vector7,
}

/// Sub-steps of a 1 ms cycle.
pub const SUBSTEPS: u32 = 4;

impl Plant {
    /// At rest at `q0`, holding itself (the loop's target the gravity torque), with `dynamics`
    /// (the true arm and load) under `gravity` (base frame, m/s^2).
    pub fn new(
        q0: Vector7,
        dynamics: Dynamics,
        spec: &DynamicsSpec,
        gravity: Vector3<f64>,
    ) -> Self {
        let gain = 1.0 + spec.torque_gain;
        let g = dynamics.gravity(&q0, &gravity);
        Plant {
            friction: Friction::of(spec.friction),
            apparent_inertia: Vector7::from(spec.motor_inertia_kg_m2) / gain,
            apparent_motor_friction: Vector7::from(spec.motor_friction_nm) / gain,
            lag: 1.0
                - (-std::f64::consts::TAU * spec.torque_bandwidth_hz * twin_model::CYCLE_S).exp(),
            dynamics,
            gravity,
            substeps: SUBSTEPS,
            q: q0,
            dq: Vector7::zeros(),
            ddq: Vector7::zeros(),
            target: g,
            tau_j: g,
        }
    }

    pub fn q(&self) -> &Vector7 {
        &self.q
    }

    pub fn dq(&self) -> &Vector7 {
        &self.dq
    }

    /// The link acceleration of the last sub-step (rad/s^2).
    pub fn ddq(&self) -> &Vector7 {
        &self.ddq
    }

    /// The sensed link torque `tau_J`, gravity included (N m).
    pub fn tau_j(&self) -> &Vector7 {
        &self.tau_j
    }

    /// The true arm and load.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }

    /// The load changed on the arm (a tool mounted; libfranka's `SetLoad` only changes the
    /// robot's model, not this).
    pub fn dynamics_mut(&mut self) -> &mut Dynamics {
        &mut self.dynamics
    }

    /// Link friction at the current speed (N m): what the sensors cannot see.
    pub fn friction_torque(&self) -> Vector7 {
        self.friction.torque(&self.dq)
    }

    /// One cycle of `dt` (s): the loop regulates towards `target` (N m, link side, gravity
    /// included) while `external` acts on the links (N m).
    pub fn step(&mut self, target: &Vector7, external: &Vector7, dt: f64) {
        self.target += (target - self.target) * self.lag;
        let h = dt / f64::from(self.substeps);
        for _ in 0..self.substeps {
            self.substep(external, h);
        }
    }

    fn substep(&mut self, external: &Vector7, h: f64) {
        let t = self.dynamics.terms(&self.q, &self.dq, &self.gravity);
        let motor_loss = self
            .apparent_motor_friction
            .component_mul(&self.dq.map(smooth_sign));
        let rhs = self.target + external
            - t.coriolis
            - t.gravity
            - self.friction.torque(&self.dq)
            - motor_loss;
        // implicit in the friction's speed dependence: (M + B' + h df/ddq) ddq = rhs
        let mut m: Matrix7 = t.mass;
        let slope = self.friction.slope(&self.dq);
        for i in 0..7 {
            m[(i, i)] += self.apparent_inertia[i] + h * slope[i];
        }
        let ddq = match m.cholesky() {
            Some(c) => c.solve(&rhs),
            None => Vector7::zeros(),
        };
        self.ddq = ddq;
        self.dq += ddq * h;
        self.q += self.dq * h;
        self.tau_j = self.target - self.apparent_inertia.component_mul(&ddq) - motor_loss;
    }

    /// Takes on the motion state of another plant of the same arm (a torque motion handing the
    /// arm to the joint controller): position, velocity, acceleration and the loop's torque,
    /// so that the hand-over is continuous.
    pub fn continue_from(&mut self, other: &Plant) {
        self.q = other.q;
        self.dq = other.dq;
        self.ddq = other.ddq;
        self.target = other.target;
        self.tau_j = other.tau_j;
    }

    /// Kinetic energy of links, load and the motors' apparent inertia (J).
    pub fn kinetic_energy(&self) -> f64 {
        self.dynamics.kinetic_energy(&self.q, &self.dq)
            + 0.5 * self.dq.component_mul(&self.dq).dot(&self.apparent_inertia)
    }

    /// Potential energy in the plant's gravity (J).
    pub fn potential_energy(&self) -> f64 {
        self.dynamics.potential_energy(&self.q, &self.gravity)
    }
}

/// A sign that is continuous through zero (within 1 mrad/s), so a Coulomb loss has no jump.
fn smooth_sign(v: f64) -> f64 {
    (v / 1e-3).clamp(-1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use twin_model::{FrictionModel, FRANKA_GRAVITY, Q_START};

    fn spec(friction: FrictionModel) -> DynamicsSpec {
        DynamicsSpec {
            friction,
            ..DynamicsSpec::default()
        }
    }

    /// The plant at rest at the thesis's start pose, with `friction`.
    fn at_start(friction: FrictionModel) -> (Vector7, Plant) {
        let q0 = Vector7::from(Q_START);
        let p = Plant::new(q0, Dynamics::panda(), &spec(friction), FRANKA_GRAVITY);
        (q0, p)
    }

    #[test]
    fn compensated_gravity_holds_the_arm_still() {
        let (q0, mut p) = at_start(FrictionModel::Gaz2019);
        for _ in 0..2000 {
            let g = p.dynamics().gravity(p.q(), &FRANKA_GRAVITY);
            p.step(&g, &Vector7::zeros(), 1e-3);
        }
        assert!((p.q() - q0).amax() < 1e-9, "{}", (p.q() - q0).amax());
    }

    /// The largest energy error of 0.5 s of free fall from a push, with `substeps` per cycle.
    fn energy_drift(substeps: u32) -> (f64, f64) {
        let (q0, mut p) = at_start(FrictionModel::None);
        p.lag = 1.0; // the loop exact: no torque but what is asked
        p.substeps = substeps;
        let mut push = Vector7::zeros();
        push[0] = 2.0;
        push[3] = -2.0;
        push[6] = 0.2;
        let g = p.dynamics().gravity(&q0, &FRANKA_GRAVITY);
        p.step(&(g + push), &Vector7::zeros(), 0.05);
        let e0 = p.kinetic_energy() + p.potential_energy();
        let mut worst: f64 = 0.0;
        for _ in 0..500 {
            p.step(&Vector7::zeros(), &Vector7::zeros(), 1e-3);
            worst = worst.max((p.kinetic_energy() + p.potential_energy() - e0).abs());
        }
        (worst, p.kinetic_energy())
    }

    #[test]
    fn free_motion_without_friction_keeps_its_energy_to_first_order() {
        let (coarse, moving) = energy_drift(4); // about 0.23 J of 69 J, 0.06 J at h/4
        let (fine, _) = energy_drift(16);
        assert!(moving > 0.1, "the arm moves: kinetic energy {moving} J");
        // semi-implicit Euler: the error is of the order of the step, a quarter with a
        // quarter of it
        assert!(
            coarse < 0.01 * moving,
            "energy error {coarse} J of {moving} J"
        );
        let ratio = coarse / fine;
        assert!(
            (2.5..6.0).contains(&ratio),
            "error {coarse} J at h, {fine} J at h/4: {ratio}"
        );
    }

    #[test]
    fn joint_seven_released_stops_without_ringing() {
        let (_, mut p) = at_start(FrictionModel::Gaz2019);
        let mut push = Vector7::zeros();
        push[6] = 1.0;
        for _ in 0..200 {
            let g = p.dynamics().gravity(p.q(), &FRANKA_GRAVITY);
            p.step(&g, &push, 1e-3);
        }
        assert!(p.dq()[6] > 0.1, "{}", p.dq()[6]);
        let mut sign_changes = 0;
        let mut last = p.dq()[6];
        for _ in 0..3000 {
            let g = p.dynamics().gravity(p.q(), &FRANKA_GRAVITY);
            p.step(&g, &Vector7::zeros(), 1e-3);
            if p.dq()[6].signum() != last.signum() && p.dq()[6].abs() > 1e-9 {
                sign_changes += 1;
            }
            last = p.dq()[6];
        }
        assert!(
            p.dq()[6].abs() < 1e-3,
            "joint 7 still turns at {}",
            p.dq()[6]
        );
        assert_eq!(sign_changes, 0, "joint 7 rang after release");
    }
}
