//! SSM's stopping distance under joint coupling (the reliability issue's section 7): S_s taken
//! as v_r T_s / 2 assumes every joint brakes on one profile, but each joint of the twin's
//! jerk-limited stop brakes on its own. A joint that moves the closest point away and stands
//! early leaves the ones moving it closer still going, so the point comes closer during the
//! stop than its approach speed says. Here the twin's stop itself is run, step by step through
//! the bounds check, and the point's real approach (forward kinematics, not the Jacobian) is
//! measured against both estimates.

use controller::ssm::{stop_estimate, Approach};
use nalgebra::{Point3, Vector3};
use twin_model::{
    stop_command, JointLimits, Link, MotionCheck, MotionState, Panda, SafeBoundsConfig, Vector7,
};

/// The farthest the flange's origin comes along `-normal` during the twin's stop from `s`.
fn measured_approach(panda: &Panda, mut s: MotionState, normal: &Vector3<f64>) -> f64 {
    let limits = JointLimits::panda();
    let cfg = SafeBoundsConfig::default();
    let check = MotionCheck::new(limits);
    let p0 = panda.forward_kinematics(&s.q).origin(Link::Flange);
    let mut worst: f64 = 0.0;
    for _ in 0..5000 {
        let dq = stop_command(&s, &limits, &cfg);
        s = check.check(&s, &dq).expect("the stop keeps the bounds");
        let p = panda.forward_kinematics(&s.q).origin(Link::Flange);
        worst = worst.max(-normal.dot(&(p - p0)));
        if s.dq.iter().all(|v| v.abs() < 1e-12) {
            return worst;
        }
    }
    panic!("the arm did not stop");
}

/// The flange at the start pose, the person below it (the normal, body to robot, +z):
/// joint 2 (acceleration bound 7.5 rad/s^2, the slowest to stop) moves it towards them and
/// joint 4 (12.5 rad/s^2) moves it away almost as fast, so the approach speed is small.
#[test]
fn joints_that_stop_at_different_times_bring_the_point_closer_than_its_approach_speed_says() {
    let panda = Panda::default();
    let limits = JointLimits::panda();
    let q = Vector7::from(twin_model::Q_START);
    let kin = panda.forward_kinematics(&q);
    let flange = kin.frame(Link::Flange) * Point3::origin();
    let jac = kin.point_jacobian_world(Link::Flange, &flange.coords);
    let normal = Vector3::new(0.0, 0.0, 1.0);
    let c: Vector7 = -(jac.transpose() * normal);
    assert!(c[1].abs() > 0.1 && c[3].abs() > 0.1, "{c:?}");
    // joint 2 towards the person at 1 rad/s, joint 4 away, leaving 0.02 m/s of approach
    let mut dq = Vector7::zeros();
    dq[1] = c[1].signum();
    dq[3] = -(c[1].abs() - 0.02) / c[3];
    assert!(dq[3].abs() < limits.dq_max[3], "{dq:?}");
    let approach = Approach::at_point(&jac, &normal, &dq, &dq);
    assert!((approach.speed - 0.02).abs() < 1e-12, "{approach:?}");
    let stop = stop_estimate(&limits, &dq, &Vector7::zeros());
    let state = MotionState {
        q,
        dq,
        ddq: Vector7::zeros(),
    };
    let measured = measured_approach(&panda, state, &normal);
    let single = stop.single_profile_distance(approach.speed);
    let coupled = stop.approach_distance(&approach.joints);
    println!(
        "approach {:.3} m/s, T_s {:.4} s: measured {:.2} mm, v_r T_s / 2 {:.2} mm, \
         sum_i max(0, c_i dq_i) k_i {:.2} mm",
        approach.speed,
        stop.time_s,
        measured * 1e3,
        single * 1e3,
        coupled * 1e3
    );
    // the single profile is too short by more than the measurement's own second-order error
    assert!(measured > 5.0 * single, "{measured} vs {single}");
    // the coupled bound holds, with room only for the linearisation
    assert!(coupled >= measured, "{coupled} vs {measured}");
    assert!(coupled < 4.0 * measured, "{coupled} vs {measured}");
}

/// The bound holds over random motions at random poses (each within its velocity bound, no
/// acceleration in the wrong direction), to first order: the measured approach never exceeds
/// it by more than the stop's second-order motion.
#[test]
fn the_coupled_bound_holds_over_random_motions() {
    let panda = Panda::default();
    let limits = JointLimits::panda();
    // a small deterministic generator: the same cases every run
    let mut seed: u64 = 0x5eed_55f0;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut single_short = 0;
    for case in 0..200 {
        let q = Vector7::from_fn(|i, _| {
            let (lo, hi) = (limits.q_min[i] + 0.4, limits.q_max[i] - 0.4);
            lo + (hi - lo) * next()
        });
        let dq = Vector7::from_fn(|i, _| (2.0 * next() - 1.0) * 0.5 * limits.dq_max[i]);
        let normal =
            Vector3::new(2.0 * next() - 1.0, 2.0 * next() - 1.0, 2.0 * next() - 1.0).normalize();
        let kin = panda.forward_kinematics(&q);
        let flange = kin.origin(Link::Flange);
        let jac = kin.point_jacobian_world(Link::Flange, &flange);
        let approach = Approach::at_point(&jac, &normal, &dq, &dq);
        let stop = stop_estimate(&limits, &dq, &Vector7::zeros());
        let state = MotionState {
            q,
            dq,
            ddq: Vector7::zeros(),
        };
        let measured = measured_approach(&panda, state, &normal);
        let coupled = stop.approach_distance(&approach.joints);
        if measured > stop.single_profile_distance(approach.speed) + 1e-4 {
            single_short += 1;
        }
        // second order: half the largest point acceleration over the joints' travel squared,
        // bounded by the arm's reach (about 1.2 m) times the travel in radians squared
        let travel: f64 = (0..7).map(|i| dq[i].abs() * stop.joint_travel_s[i]).sum();
        let second_order = 0.5 * 1.2 * travel * travel;
        assert!(
            measured <= coupled + second_order,
            "case {case}: measured {measured} > bound {coupled} + {second_order}"
        );
    }
    println!("the single-profile estimate was short in {single_short} of 200 cases");
    assert!(single_short > 0);
}
