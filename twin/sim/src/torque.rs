//! Franka's joint-torque interface as the robot checks it, pure: one call per 1 ms cycle with
//! the torque command that arrived (or none). The command is the link-side torque *without*
//! gravity; the robot adds its own gravity compensation before the torque loop.
//!
//! As libfranka documents the robot's conditions for torque control ("Robot and interface
//! specifications", Limits for Panda): the torque rate `|dtau_d| < 1000 N m/s` is necessary
//! (beyond it `controller_torque_discontinuity`), and the torque range 87, 87, 87, 87, 12, 12,
//! 12 N m the motors can give ([`in_range`]: Franka documents the range but not the reflex a
//! torque beyond it raises; the twin names it `tau_j_range_violation`, the error of a joint
//! torque out of its range); a lost packet repeats the last torque, and more than 20 in a row
//! raise `communication_constraints_violation`. `SetCollisionBehavior`'s upper thresholds on
//! the estimated external torque give `joint_reflex` / `cartesian_reflex`
//! ([`collision_reflex`]).

use twin_model::{Vector6, Vector7, N_JOINTS};
use twin_types::FrankaError;

pub use twin_model::{CollisionThresholds, DTAU_MAX, TAU_MAX};

/// Consecutive lost commands tolerated (libfranka's communication constraint).
pub const MAX_MISSED: u32 = 20;

/// What the robot makes of one cycle's torque command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accepted {
    /// The command as sent (N m, without gravity), echoed as `tau_J_d` (the repeated one when
    /// a packet was lost).
    pub commanded: Vector7,
    /// Whether this cycle's packet was lost and the last torque repeated.
    pub repeated: bool,
}

/// The checks of a torque-controlled motion.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueCheck {
    last: Vector7,
    missed: u32,
    period: f64,
}

impl TorqueCheck {
    /// A motion starting from zero commanded torque (`tau_J_d` is zero before it).
    pub fn new(period: f64) -> Self {
        TorqueCheck {
            last: Vector7::zeros(),
            missed: 0,
            period,
        }
    }

    /// The last command accepted (`tau_J_d`).
    pub fn last(&self) -> &Vector7 {
        &self.last
    }

    /// Consecutive cycles without a command.
    pub fn missed(&self) -> u32 {
        self.missed
    }

    /// One cycle: the command that arrived, if any.
    pub fn check(&mut self, command: Option<&Vector7>) -> Result<Accepted, FrankaError> {
        let (commanded, repeated) = match command {
            None => {
                self.missed += 1;
                if self.missed > MAX_MISSED {
                    return Err(FrankaError::CommunicationConstraintsViolation);
                }
                (self.last, true)
            }
            Some(t) => {
                self.missed = 0;
                // a non-finite torque has no rate the robot could follow
                if !t.iter().all(|v| v.is_finite()) {
                    return Err(FrankaError::ControllerTorqueDiscontinuity);
                }
                let rate = (t - self.last).amax() / self.period;
                if rate > DTAU_MAX {
                    return Err(FrankaError::ControllerTorqueDiscontinuity);
                }
                (*t, false)
            }
        };
        self.last = commanded;
        Ok(Accepted {
            commanded,
            repeated,
        })
    }
}

/// Whether a link torque (gravity included) is within what the motors can give
/// ([`TAU_MAX`]); `tau_j_range_violation` when not.
pub fn in_range(tau: &Vector7) -> Result<(), FrankaError> {
    if (0..N_JOINTS).all(|i| tau[i].abs() <= TAU_MAX[i]) {
        Ok(())
    } else {
        Err(FrankaError::TauJRangeViolation)
    }
}

/// The reflex an estimated external torque and wrench raise, if any: a joint's torque above
/// its upper threshold gives `joint_reflex`, a wrench component above its upper threshold
/// `cartesian_reflex`.
pub fn collision_reflex(
    tau_ext: &Vector7,
    wrench: &Vector6,
    thresholds: &CollisionThresholds,
) -> Option<FrankaError> {
    if (0..N_JOINTS).any(|i| tau_ext[i].abs() > thresholds.upper_torque[i]) {
        return Some(FrankaError::JointReflex);
    }
    if (0..6).any(|i| wrench[i].abs() > thresholds.upper_force[i]) {
        return Some(FrankaError::CartesianReflex);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ramp_within_the_rate_is_applied_and_a_step_beyond_it_refused() {
        let mut c = TorqueCheck::new(1e-3);
        let mut t = Vector7::zeros();
        for _ in 0..50 {
            t[0] += 0.9; // 900 N m/s
            let a = c.check(Some(&t)).unwrap();
            assert_eq!(a.commanded, t);
            assert!(!a.repeated);
        }
        let mut step = t;
        step[3] += 1.1; // 1100 N m/s
        assert_eq!(
            c.check(Some(&step)),
            Err(FrankaError::ControllerTorqueDiscontinuity)
        );
        let mut nan = t;
        nan[6] = f64::NAN;
        assert_eq!(
            TorqueCheck::new(1e-3).check(Some(&nan)),
            Err(FrankaError::ControllerTorqueDiscontinuity)
        );
    }

    #[test]
    fn a_lost_packet_repeats_the_last_torque_twenty_times() {
        let mut c = TorqueCheck::new(1e-3);
        let t = Vector7::repeat(0.5);
        c.check(Some(&t)).unwrap();
        for _ in 0..MAX_MISSED {
            let a = c.check(None).unwrap();
            assert!(a.repeated);
            assert_eq!(a.commanded, t);
        }
        assert_eq!(
            c.check(None),
            Err(FrankaError::CommunicationConstraintsViolation)
        );
    }

    #[test]
    fn a_torque_beyond_the_motor_is_out_of_range() {
        let mut t = Vector7::from(TAU_MAX);
        assert_eq!(in_range(&t), Ok(()));
        assert_eq!(in_range(&-t), Ok(()));
        t[6] = 12.01;
        assert_eq!(in_range(&t), Err(FrankaError::TauJRangeViolation));
    }

    #[test]
    fn the_upper_thresholds_raise_the_reflexes() {
        let th = CollisionThresholds::default();
        let mut tau = Vector7::zeros();
        let wrench = Vector6::zeros();
        assert_eq!(collision_reflex(&tau, &wrench, &th), None);
        tau[6] = -12.5;
        assert_eq!(
            collision_reflex(&tau, &wrench, &th),
            Some(FrankaError::JointReflex)
        );
        let mut w = Vector6::zeros();
        w[2] = 21.0;
        assert_eq!(
            collision_reflex(&Vector7::zeros(), &w, &th),
            Some(FrankaError::CartesianReflex)
        );
    }
}
