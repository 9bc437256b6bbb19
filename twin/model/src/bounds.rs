//! Safe bounds (thesis (3.7)-(3.19)): the interval of next joint velocities from which every
//! lower level can still be stopped in time, so that a stream of commands that always takes any
//! value of the interval (an extreme one included) never breaks a position, velocity,
//! acceleration or jerk bound of Table 3.1. The controller bounds its commands with it and the
//! robot brakes along its stop ([`stop_command`]), so it lives here, below both.
//!
//! Each level is bounded by the closed form of (3.15): with the next level's rate R applied
//! against it, a quantity x whose first step is u1 (x advances by u1 T, then u1 falls by R T
//! each step) peaks at `x0 + u1^2/(2R) + u1 T/2`. Setting the peak to the bound X gives
//! `u1_max = -R (T/2 - sqrt((R T^2 + 8 (X - x0)) / (4R)))` ((3.15) with the errata in
//! `docs/safe-bounds.md`: R is the next level's bound). The peak expression is invariant
//! along the braking sequence, so a state that satisfied the bound keeps a braking option at
//! every later step; the discrete peak exceeds the closed form by at most `R T^2 / 8`, which is
//! the velocity margin `dq_mar`.

use crate::{JointLimits, MotionState, Vector7};
use serde::{Deserialize, Serialize};

/// Settings of the safe-bound computation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafeBoundsConfig {
    /// Control period T (s); default 1 ms.
    pub period: f64,
    /// Relative shrink of every rate bound against floating-point noise; default 1e-6.
    pub shrink: f64,
    /// Deceleration used by the position level (3.16)-(3.17), as a fraction of the
    /// acceleration bound; default 1.0 as in the thesis.
    pub position_decel_fraction: f64,
    /// Commands that may be lost in a row without breaking a bound: the robot then continues
    /// at constant acceleration (FCI's model for a lost packet), so the velocity bound is
    /// lowered by `lost_cycles T ddq_max` and the position bounds by what that adds to the
    /// stopping distance. Default 3, libfranka's `kTolNumberPacketsLost` for the Panda.
    pub lost_cycles: f64,
}

impl Default for SafeBoundsConfig {
    fn default() -> Self {
        SafeBoundsConfig {
            period: crate::CYCLE_S,
            shrink: 1e-6,
            position_decel_fraction: 1.0,
            lost_cycles: 3.0,
        }
    }
}

/// The admissible next joint velocities `lo <= dq <= hi`, and the velocity targets of the
/// position level that produced them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeBounds {
    /// Lowest admissible next velocity per joint (rad/s).
    pub lo: Vector7,
    /// Highest admissible next velocity per joint (rad/s).
    pub hi: Vector7,
    /// dq_{min,safe} of (3.17) (rad/s).
    pub dq_min_safe: Vector7,
    /// dq_{max,safe} of (3.16) (rad/s).
    pub dq_max_safe: Vector7,
}

impl SafeBounds {
    /// Clamps a command into the interval, joint by joint.
    pub fn clamp(&self, dq: &Vector7) -> Vector7 {
        Vector7::from_fn(|i, _| dq[i].clamp(self.lo[i], self.hi[i]))
    }

    /// Whether `dq` lies in the interval within `tol`.
    pub fn contains(&self, dq: &Vector7, tol: f64) -> bool {
        (0..7).all(|i| dq[i] >= self.lo[i] - tol && dq[i] <= self.hi[i] + tol)
    }
}

/// (3.15): the largest first step u1 so that braking at rate `r` from `x0` peaks at `bound`;
/// `None` when even braking at once cannot keep `x0` below it.
#[inline]
fn max_first_step(r: f64, x0: f64, bound: f64, t: f64) -> Option<f64> {
    let arg = (r * t * t + 8.0 * (bound - x0)) / (4.0 * r);
    (arg >= 0.0).then(|| -r * (t / 2.0 - arg.sqrt()))
}

/// Per-joint constants derived from the bounds and the period.
#[derive(Debug, Clone, Copy)]
struct JointRates {
    v: f64,
    a: f64,
    j: f64,
    a_pos: f64,
    q_mar: f64,
}

fn joint_rates(limits: &JointLimits, cfg: &SafeBoundsConfig, i: usize) -> JointRates {
    let t = cfg.period;
    let s = 1.0 - cfg.shrink;
    let j = limits.dddq_max[i] * s;
    let a = limits.ddq_max[i] * s;
    // dq_mar: the discrete velocity peak exceeds the closed form by at most J T^2 / 8.
    // lost commands: constant acceleration for `lost_cycles` cycles may add n T A.
    let lost = cfg.lost_cycles.max(0.0) * t;
    let v = (limits.dq_max[i] * s - j * t * t / 8.0 - lost * a).max(0.0);
    let a_pos = a * cfg.position_decel_fraction;
    // q_mar: while the acceleration ramps from +A to -A_pos at the jerk bound the joint still
    // runs at up to v, and the position level rounds like the velocity one (A_pos T^2 / 8);
    // doubled for the lag of tracking a moving velocity target.
    // Lost commands add the distance run meanwhile and the longer stop it leads to.
    let q_mar = 2.0 * v * (a + a_pos) / j + a_pos * t * t + 2.0 * lost * limits.dq_max[i];
    JointRates {
        v,
        a,
        j,
        a_pos,
        q_mar,
    }
}

/// The safe interval of the next velocity command from the last commanded motion `state`
/// (position, velocity and acceleration as the robot tracks them), thesis (3.16)-(3.19).
///
/// Jerk and acceleration bounds are hard; the velocity targets of the position level steer the
/// acceleration interval (3.18)-(3.19). Where the two disagree (a target that drops faster than
/// the jerk bound lets the acceleration follow), the hard bounds win and the margins absorb it.
pub fn safe_bounds(
    state: &MotionState,
    limits: &JointLimits,
    cfg: &SafeBoundsConfig,
) -> SafeBounds {
    let t = cfg.period;
    let mut out = SafeBounds {
        lo: Vector7::zeros(),
        hi: Vector7::zeros(),
        dq_min_safe: Vector7::zeros(),
        dq_max_safe: Vector7::zeros(),
    };
    for i in 0..7 {
        let r = joint_rates(limits, cfg, i);
        let (q, dq, ddq) = (state.q[i], state.dq[i], state.ddq[i]);
        // (3.16) / (3.17): velocity targets from the position bounds, never asking to reverse.
        let v_hi = max_first_step(r.a_pos, q, limits.q_max[i] - r.q_mar, t)
            .map_or(0.0, |u| u.clamp(0.0, r.v));
        let v_lo = max_first_step(r.a_pos, -q, -(limits.q_min[i] + r.q_mar), t)
            .map_or(0.0, |u| -u.clamp(0.0, r.v));
        // (3.18) / (3.19): accelerations that keep the velocity within the targets. Unlike the
        // printed clamp at zero these may be negative: a target below the current velocity
        // (the position level braking) must be able to ask for deceleration.
        let a_hi_soft = max_first_step(r.j, dq, v_hi, t).map_or(-r.a, |u| u.clamp(-r.a, r.a));
        let a_lo_soft = max_first_step(r.j, -dq, -v_lo, t).map_or(r.a, |u| (-u).clamp(-r.a, r.a));
        // (3.9) and (3.5): the jerk and acceleration bounds themselves.
        let h_lo = (ddq - r.j * t).max(-r.a).min(ddq + r.j * t);
        let h_hi = (ddq + r.j * t).min(r.a).max(ddq - r.j * t);
        let (mut a_lo, mut a_hi) = (h_lo.max(a_lo_soft), h_hi.min(a_hi_soft));
        if a_lo > a_hi {
            // soft interval outside the hard one: take the hard end nearest to it
            let target = if a_hi_soft < h_lo { h_lo } else { h_hi };
            a_lo = target;
            a_hi = target;
        }
        out.lo[i] = dq + a_lo * t;
        out.hi[i] = dq + a_hi * t;
        out.dq_min_safe[i] = v_lo;
        out.dq_max_safe[i] = v_hi;
    }
    out
}

/// The jerk-limited stop: per joint, the command of the safe interval that brings the velocity
/// to zero along the braking curve of (3.18)-(3.19) with target zero. Used as the fallback when
/// nothing better is feasible, and by the twin's reflex.
pub fn stop_command(state: &MotionState, limits: &JointLimits, cfg: &SafeBoundsConfig) -> Vector7 {
    let t = cfg.period;
    let bounds = safe_bounds(state, limits, cfg);
    Vector7::from_fn(|i, _| {
        let r = joint_rates(limits, cfg, i);
        let (dq, ddq) = (state.dq[i], state.ddq[i]);
        // Braking from |dq| to zero is the mirror of speeding up from zero to |dq| with its
        // peak exactly there: the first step of (3.15) from 0 towards |dq|, reversed. (The
        // form that treats zero as a bound above |dq| has no root below it and would brake at
        // full acceleration, running the velocity past zero.)
        let a_target = if dq > 0.0 {
            max_first_step(r.j, 0.0, dq, t).map_or(-r.a, |u| (-u).clamp(-r.a, r.a))
        } else if dq < 0.0 {
            max_first_step(r.j, 0.0, -dq, t).map_or(r.a, |u| u.clamp(-r.a, r.a))
        } else {
            0.0
        };
        let (h_lo, h_hi) = ((ddq - r.j * t).max(-r.a), (ddq + r.j * t).min(r.a));
        // Last step: zero velocity reachable now, with an acceleration that one jerk step
        // brings back to zero, ends the stop exactly instead of chattering around zero.
        let a_to_zero = -dq / t;
        let a = if a_to_zero >= h_lo && a_to_zero <= h_hi && a_to_zero.abs() <= r.j * t {
            a_to_zero
        } else {
            a_target.clamp(h_lo, h_hi)
        };
        (dq + a * t).clamp(bounds.lo[i], bounds.hi[i])
    })
}

/// The time-optimal stop of one joint from velocity `v` and acceleration `a` to rest (velocity
/// and acceleration zero) under the acceleration bound `a_max` and the jerk bound `j_max`: the
/// continuous bang-bang profile (jerk at its bound towards the peak deceleration, a plateau at
/// `a_max` where it is reached, jerk back to zero). No stop under these bounds is shorter; a
/// state already decelerating past what the jerk bound can undo in time (`a^2 / 2j > |v|`)
/// first runs through zero, and the optimum counts the stop from there. The reflex's stop is
/// measured against it.
pub fn optimal_stop_time(v: f64, a: f64, a_max: f64, j_max: f64) -> f64 {
    // orient so that the velocity is positive (or zero with a non-positive acceleration)
    let (v, a) = if v < 0.0 || (v == 0.0 && a > 0.0) {
        (-v, -a)
    } else {
        (v, a)
    };
    if v == 0.0 && a == 0.0 {
        return 0.0;
    }
    let (am, j) = (a_max.max(f64::MIN_POSITIVE), j_max.max(f64::MIN_POSITIVE));
    let a = a.clamp(-am, am);
    if a < 0.0 && a * a / (2.0 * j) > v {
        // forced through zero: take the acceleration back to zero at once, then stop the
        // opposite velocity that leaves from rest in acceleration
        let v_end = v - a * a / (2.0 * j);
        return -a / j + optimal_stop_time(v_end, 0.0, am, j);
    }
    // peak deceleration of the triangular profile: v + a^2 / 2j = a_p^2 / j
    let a_p = (j * v + a * a / 2.0).sqrt();
    if a_p <= am {
        (a + a_p) / j + a_p / j
    } else {
        let plateau = (v + a * a / (2.0 * j) - am * am / j) / am;
        (a + am) / j + plateau + am / j
    }
}

/// The time-optimal stop of the whole arm from `state` (the slowest joint's
/// [`optimal_stop_time`] under `limits`).
pub fn optimal_stop_time_of(state: &MotionState, limits: &JointLimits) -> f64 {
    (0..7)
        .map(|i| {
            optimal_stop_time(
                state.dq[i],
                state.ddq[i],
                limits.ddq_max[i],
                limits.dddq_max[i],
            )
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_matches_the_thesis_velocity_peak() {
        // u1 from (3.15) puts the peak x0 + u1^2/(2R) + u1 T/2 exactly on the bound
        let (r, x0, bound, t) = (7500.0, 0.3, 2.0, 1e-3);
        let u = max_first_step(r, x0, bound, t).unwrap();
        let peak = x0 + u * u / (2.0 * r) + u * t / 2.0;
        assert!((peak - bound).abs() < 1e-12);
        assert!(max_first_step(r, bound + 0.01, bound, t).is_none());
    }

    #[test]
    fn the_optimal_stop_matches_its_profiles() {
        // triangular from rest acceleration: v = a_p^2 / j, time 2 a_p / j
        let (am, j) = (10.0, 5000.0);
        let t = optimal_stop_time(0.02, 0.0, am, j);
        assert!((t - 2.0 * (0.02f64 * j).sqrt() / j).abs() < 1e-12);
        // with a plateau: v = 1, ramps of am / j each and (v - am^2/j) / am between
        let t = optimal_stop_time(1.0, 0.0, am, j);
        assert!((t - (2.0 * am / j + (1.0 - am * am / j) / am)).abs() < 1e-12);
        // symmetric in the sign, zero at rest
        assert_eq!(
            optimal_stop_time(-1.0, 0.0, am, j),
            optimal_stop_time(1.0, 0.0, am, j)
        );
        assert_eq!(optimal_stop_time(0.0, 0.0, am, j), 0.0);
        // already decelerating shortens it; accelerating away lengthens it
        assert!(optimal_stop_time(0.5, -5.0, am, j) < optimal_stop_time(0.5, 0.0, am, j));
        assert!(optimal_stop_time(0.5, 5.0, am, j) > optimal_stop_time(0.5, 0.0, am, j));
    }

    #[test]
    fn at_rest_far_from_limits_the_interval_is_one_jerk_step_wide() {
        let l = JointLimits::panda();
        let b = safe_bounds(
            &MotionState::at_rest(Vector7::from(crate::Q_START)),
            &l,
            &SafeBoundsConfig::default(),
        );
        for i in 0..7 {
            let step = l.dddq_max[i] * 1e-6;
            assert!((b.hi[i] - step).abs() < step * 1e-5, "joint {i}");
            assert!((b.lo[i] + step).abs() < step * 1e-5);
        }
    }
}
