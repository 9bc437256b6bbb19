//! Braking through zero (the reliability issue's section 2): a joint already decelerating when
//! a stop starts cannot take its acceleration back to zero faster than the jerk bound lets it,
//! so from velocity v and acceleration a (opposite signs) the velocity runs past zero by at
//! least a^2 / (2 j) - |v| whatever the stop does. This measures the twin's jerk-limited stop
//! against that floor over a grid of such states: it crosses zero only when the state forces
//! it, and then by no more than the floor and one cycle's worth of jerk.

use twin_model::{
    optimal_stop_time, stop_command, JointLimits, MotionCheck, MotionState, SafeBoundsConfig,
    Vector7,
};

/// The stop from `dq0`, `ddq0` on joint `i` (others at rest): the largest velocity of the
/// opposite sign it reaches before it stands, and the cycles it takes, every step checked
/// against the bounds.
fn crossing(i: usize, dq0: f64, ddq0: f64) -> (f64, usize) {
    let limits = JointLimits::panda();
    let cfg = SafeBoundsConfig::default();
    let check = MotionCheck::new(limits);
    let mut s = MotionState::at_rest(Vector7::from(twin_model::Q_START));
    s.dq[i] = dq0;
    s.ddq[i] = ddq0;
    let mut worst: f64 = 0.0;
    for k in 1..5000 {
        let dq = stop_command(&s, &limits, &cfg);
        s = check.check(&s, &dq).expect("the stop keeps the bounds");
        if s.dq[i] * dq0 < 0.0 {
            worst = worst.max(s.dq[i].abs());
        }
        if s.dq.iter().all(|v| v.abs() < 1e-12) && s.ddq.iter().all(|a| a.abs() < 1e-9) {
            return (worst, k);
        }
    }
    panic!("no stop from {dq0}, {ddq0} on joint {}", i + 1);
}

#[test]
fn the_stop_crosses_zero_only_as_far_as_the_jerk_bound_forces() {
    let limits = JointLimits::panda();
    let t = 1e-3;
    let mut forced_max: f64 = 0.0;
    let mut worst_excess: f64 = f64::NEG_INFINITY;
    for i in [0usize, 1, 3, 6] {
        let (a_max, j) = (limits.ddq_max[i], limits.dddq_max[i]);
        for fa in [0.2, 0.5, 0.8, 0.95] {
            for fv in [0.0005, 0.002, 0.005, 0.01, 0.02, 0.05, 0.2, 0.5] {
                let a = -fa * a_max; // decelerating a positive velocity
                let v = fv * limits.dq_max[i];
                let floor = (a * a / (2.0 * j) - v).max(0.0);
                let (c, _) = crossing(i, v, a);
                // one cycle of the discrete profile: a jerk step's velocity, and the first
                // step's own acceleration
                let slack = j * t * t + a.abs() * t;
                assert!(
                    c <= floor + slack,
                    "joint {}: v {v:.4}, a {a:.2}: crossed by {c:.5}, the floor {floor:.5}",
                    i + 1
                );
                if floor == 0.0 {
                    // not forced: at most the discretisation's own step
                    assert!(c <= slack, "joint {}: v {v}, a {a}: {c}", i + 1);
                }
                forced_max = forced_max.max(floor);
                worst_excess = worst_excess.max(c - floor);
            }
        }
    }
    println!(
        "largest forced crossing {forced_max:.4} rad/s; the stop's largest excess over it {worst_excess:.5} rad/s"
    );
}

/// The reflex's stop against the time-optimal stop under the same bounds, over a grid of
/// velocities and accelerations of either sign: never shorter (the optimum is a lower bound,
/// which checks it), and longer by at most a few cycles of the discrete profile.
#[test]
fn the_stop_takes_no_longer_than_the_jerk_limited_optimum() {
    let limits = JointLimits::panda();
    let t = 1e-3;
    let mut worst: f64 = 0.0;
    for i in [0usize, 3, 4, 6] {
        let (a_max, j) = (limits.ddq_max[i], limits.dddq_max[i]);
        for fv in [-0.9, -0.3, -0.01, 0.0, 0.001, 0.05, 0.4, 0.95] {
            for fa in [-0.9, -0.4, 0.0, 0.3, 0.9] {
                let (v, a) = (fv * limits.dq_max[i], fa * a_max);
                if v == 0.0 && a == 0.0 {
                    continue;
                }
                let (_, cycles) = crossing(i, v, a);
                let took = cycles as f64 * t;
                let optimum = optimal_stop_time(v, a, a_max, j);
                assert!(
                    took >= optimum - t,
                    "joint {}: v {v:.3}, a {a:.2}: {took} s beats the optimum {optimum} s",
                    i + 1
                );
                assert!(
                    took <= optimum + 4.0 * t,
                    "joint {}: v {v:.3}, a {a:.2}: the stop took {took:.4} s, the optimum {optimum:.4} s",
                    i + 1
                );
                worst = worst.max(took - optimum);
            }
        }
    }
    println!(
        "the stop's largest excess over the optimum: {:.1} ms",
        worst * 1e3
    );
}
