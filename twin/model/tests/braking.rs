//! Braking through zero (the reliability issue's section 2): a joint already decelerating when
//! a stop starts cannot take its acceleration back to zero faster than the jerk bound lets it,
//! so from velocity v and acceleration a (opposite signs) the velocity runs past zero by at
//! least a^2 / (2 j) - |v| whatever the stop does. This measures the twin's jerk-limited stop
//! against that floor over a grid of such states: it crosses zero only when the state forces
//! it, and then by no more than the floor and one cycle's worth of jerk.

use twin_model::{stop_command, JointLimits, MotionCheck, MotionState, SafeBoundsConfig, Vector7};

/// The stop from `dq0`, `ddq0` on joint `i` (others at rest): the largest velocity of the
/// opposite sign it reaches before it stands, every step checked against the bounds.
fn crossing(i: usize, dq0: f64, ddq0: f64) -> f64 {
    let limits = JointLimits::panda();
    let cfg = SafeBoundsConfig::default();
    let check = MotionCheck::new(limits);
    let mut s = MotionState::at_rest(Vector7::from(twin_model::Q_START));
    s.dq[i] = dq0;
    s.ddq[i] = ddq0;
    let mut worst: f64 = 0.0;
    for _ in 0..5000 {
        let dq = stop_command(&s, &limits, &cfg);
        s = check.check(&s, &dq).expect("the stop keeps the bounds");
        if s.dq[i] * dq0 < 0.0 {
            worst = worst.max(s.dq[i].abs());
        }
        if s.dq.iter().all(|v| v.abs() < 1e-12) && s.ddq.iter().all(|a| a.abs() < 1e-9) {
            return worst;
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
                let c = crossing(i, v, a);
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
