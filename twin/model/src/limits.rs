//! Joint bounds (thesis Table 3.1) and the check a Franka applies to a joint-velocity stream.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::{ModelError, Vector7, CYCLE_S, N_JOINTS};

/// The torque each joint's motor can give (N m; libfranka's "Limits for Panda", `tau_j_max`).
pub const TAU_MAX: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// The largest torque rate a command may have (N m/s; libfranka's `dtau_j_max`, and its
/// `kMaxTorqueRate`).
pub const DTAU_MAX: f64 = 1000.0;

/// Per-joint bounds. Position bounds are asymmetric, rate bounds symmetric (thesis section 3.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    /// Lower position bound q_min (rad).
    pub q_min: Vector7,
    /// Upper position bound q_max (rad).
    pub q_max: Vector7,
    /// Velocity bound dq_max (rad/s).
    pub dq_max: Vector7,
    /// Acceleration bound ddq_max (rad/s^2).
    pub ddq_max: Vector7,
    /// Jerk bound dddq_max (rad/s^3).
    pub dddq_max: Vector7,
}

impl JointLimits {
    /// Franka's documented bounds, thesis Table 3.1.
    pub fn panda() -> Self {
        JointLimits {
            q_max: Vector7::from([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]),
            q_min: Vector7::from([
                -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
            ]),
            dq_max: Vector7::from([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]),
            ddq_max: Vector7::from([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]),
            dddq_max: Vector7::from([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]),
        }
    }

    /// Checks that the bounds make sense: finite, min below max, positive rate bounds.
    pub fn validate(&self) -> Result<(), ModelError> {
        for i in 0..7 {
            let bad = |message: String| {
                Err(ModelError::BadLimits {
                    joint: i + 1,
                    message,
                })
            };
            let values = [
                self.q_min[i],
                self.q_max[i],
                self.dq_max[i],
                self.ddq_max[i],
                self.dddq_max[i],
            ];
            if values.iter().any(|v| !v.is_finite()) {
                return bad(format!("bounds must be finite, got {values:?}"));
            }
            if self.q_min[i] >= self.q_max[i] {
                return bad(format!(
                    "q_min {} is not below q_max {}",
                    self.q_min[i], self.q_max[i]
                ));
            }
            if self.dq_max[i] <= 0.0 || self.ddq_max[i] <= 0.0 || self.dddq_max[i] <= 0.0 {
                return bad("velocity, acceleration and jerk bounds must be positive".into());
            }
        }
        Ok(())
    }

    /// The first joint whose position lies outside its bounds, if any.
    pub fn check_position(&self, q: &Vector7) -> Result<(), LimitViolation> {
        for i in 0..7 {
            let v = q[i];
            if v.is_nan() || v < self.q_min[i] || v > self.q_max[i] {
                let limit = if v < self.q_min[i] {
                    self.q_min[i]
                } else {
                    self.q_max[i]
                };
                return Err(LimitViolation {
                    joint: i + 1,
                    bound: Bound::Position,
                    value: v,
                    limit,
                });
            }
        }
        Ok(())
    }
}

/// Which level of the bounds a value broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bound {
    Position,
    Velocity,
    Acceleration,
    Jerk,
}

impl Bound {
    /// libfranka's name for the reflex a commanded joint-velocity stream raises when it breaks
    /// this bound.
    pub const fn franka_error(self) -> &'static str {
        match self {
            Bound::Position => "joint_motion_generator_position_limits_violation",
            Bound::Velocity => "joint_motion_generator_velocity_limits_violation",
            Bound::Acceleration => "joint_motion_generator_velocity_discontinuity",
            Bound::Jerk => "joint_motion_generator_acceleration_discontinuity",
        }
    }
}

/// A joint broke a bound: which joint (1-based), which bound, the value and the limit.
#[derive(Debug, Clone, Copy, PartialEq, Error, Serialize, Deserialize)]
#[error("{}: joint {joint} {bound:?} {value} exceeds {limit}", bound.franka_error())]
pub struct LimitViolation {
    pub joint: usize,
    pub bound: Bound,
    pub value: f64,
    pub limit: f64,
}

/// Last commanded motion of every joint, as the robot tracks it to check the next command:
/// position, commanded velocity and the acceleration implied by the last two commands.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MotionState {
    pub q: Vector7,
    pub dq: Vector7,
    pub ddq: Vector7,
}

impl MotionState {
    /// At rest at `q`.
    pub fn at_rest(q: Vector7) -> Self {
        MotionState {
            q,
            dq: Vector7::zeros(),
            ddq: Vector7::zeros(),
        }
    }

    /// State after the robot executes velocity `dq` for one cycle: `q += dq T`,
    /// `ddq = (dq - dq_prev) / T` (backward differences, thesis (3.10)).
    pub fn advanced(&self, dq: &Vector7, period: f64) -> Self {
        MotionState {
            q: self.q + dq * period,
            dq: *dq,
            ddq: (dq - self.dq) / period,
        }
    }
}

/// The check the robot applies to each joint-velocity command: the velocity bound, the
/// acceleration and jerk computed from consecutive commands, and the position it leads to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionCheck {
    pub limits: JointLimits,
    /// Control period (s); default 1 ms.
    pub period: f64,
    /// Relative slack for floating-point noise in the finite differences; default 1e-9.
    pub relative_tolerance: f64,
}

impl MotionCheck {
    /// A checker for `limits` at 1 kHz.
    pub fn new(limits: JointLimits) -> Self {
        MotionCheck {
            limits,
            period: CYCLE_S,
            relative_tolerance: 1e-9,
        }
    }

    /// Checks command `dq` against the previous motion; on success returns the new state.
    /// Velocity is checked first, then acceleration, jerk and position, so the error named is
    /// the one libfranka reports for the most direct cause.
    pub fn check(&self, prev: &MotionState, dq: &Vector7) -> Result<MotionState, LimitViolation> {
        let next = prev.advanced(dq, self.period);
        let l = &self.limits;
        let tol = 1.0 + self.relative_tolerance;
        let jerk = (next.ddq - prev.ddq) / self.period;
        for i in 0..7 {
            let checks = [
                (Bound::Velocity, next.dq[i], l.dq_max[i]),
                (Bound::Acceleration, next.ddq[i], l.ddq_max[i]),
                (Bound::Jerk, jerk[i], l.dddq_max[i]),
            ];
            for (bound, value, limit) in checks {
                if value.is_nan() || value.abs() > limit * tol {
                    let limit = if value < 0.0 { -limit } else { limit };
                    return Err(LimitViolation {
                        joint: i + 1,
                        bound,
                        value,
                        limit,
                    });
                }
            }
        }
        l.check_position(&next.q)?;
        Ok(next)
    }
}

/// `SetCollisionBehavior`'s thresholds: above a *lower* one the robot reports contact, above an
/// *upper* one it stops with a reflex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionThresholds {
    pub lower_torque: [f64; N_JOINTS],
    pub upper_torque: [f64; N_JOINTS],
    pub lower_force: [f64; 6],
    pub upper_force: [f64; 6],
}

impl CollisionThresholds {
    /// For motions a person pushes (hand guiding): 100 N m and 100 N (N m) on every joint and
    /// axis, as libfranka's examples set them for guided motions (the defaults, at 20 N, would
    /// stop a firm push of the handle).
    pub const GUIDING: CollisionThresholds = CollisionThresholds {
        lower_torque: [100.0; N_JOINTS],
        upper_torque: [100.0; N_JOINTS],
        lower_force: [100.0; 6],
        upper_force: [100.0; 6],
    };

    /// The thresholds a torque motion of a scenario starts with: [`Self::GUIDING`] when a
    /// person guides the arm (the scenario has an operator), libfranka's defaults otherwise.
    pub fn for_guided(guided: bool) -> Self {
        if guided {
            Self::GUIDING
        } else {
            Self::default()
        }
    }
}

impl Default for CollisionThresholds {
    /// The values libfranka's examples set (`setDefaultBehavior`); the robot's own defaults
    /// before any `SetCollisionBehavior` are not documented, so the twin takes the same.
    fn default() -> Self {
        let torque = [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0];
        let force = [20.0, 20.0, 20.0, 25.0, 25.0, 25.0];
        CollisionThresholds {
            lower_torque: torque,
            upper_torque: torque,
            lower_force: force,
            upper_force: force,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_of_violation_is_named_like_libfranka() {
        let check = MotionCheck::new(JointLimits::panda());
        let rest = MotionState::at_rest(Vector7::from(crate::Q_START));
        let mut dq = Vector7::zeros();
        dq[1] = 3.0; // over 2.175
        let e = check.check(&rest, &dq).unwrap_err();
        assert_eq!(e.bound, Bound::Velocity);
        assert_eq!(e.joint, 2);
        assert_eq!(
            e.bound.franka_error(),
            "joint_motion_generator_velocity_limits_violation"
        );

        let mut moving = rest;
        moving.dq[2] = 1.0;
        moving.ddq[2] = 0.0;
        let mut dq = moving.dq;
        dq[2] += 0.02; // 20 rad/s^2 > 10
        assert_eq!(
            check.check(&moving, &dq).unwrap_err().bound,
            Bound::Acceleration
        );

        let mut dq = moving.dq;
        dq[2] += 0.006; // 6 rad/s^2 from 0 in one cycle: jerk 6000 > 5000
        assert_eq!(check.check(&moving, &dq).unwrap_err().bound, Bound::Jerk);

        let mut at_edge = MotionState::at_rest(Vector7::from(crate::Q_START));
        at_edge.q[0] = 2.8973 - 1e-5;
        at_edge.dq[0] = 0.02;
        let dq = at_edge.dq;
        let e = check.check(&at_edge, &dq).unwrap_err();
        assert_eq!((e.bound, e.joint), (Bound::Position, 1));
    }

    #[test]
    fn nan_command_is_a_violation() {
        let check = MotionCheck::new(JointLimits::panda());
        let rest = MotionState::at_rest(Vector7::from(crate::Q_START));
        let mut dq = Vector7::zeros();
        dq[4] = f64::NAN;
        let e = check.check(&rest, &dq).unwrap_err();
        assert_eq!(e.joint, 5);
    }

    #[test]
    fn table_3_1_is_valid_and_bad_limits_are_named() {
        JointLimits::panda().validate().unwrap();
        let mut l = JointLimits::panda();
        l.dq_max[3] = 0.0;
        match l.validate() {
            Err(ModelError::BadLimits { joint, .. }) => assert_eq!(joint, 4),
            other => panic!("{other:?}"),
        }
    }
}
