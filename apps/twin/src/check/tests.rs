//! The stream's measures: libfranka's rate limiter and the margins of a state.

use twin_model::JointLimits;

use super::*;

#[test]
fn the_rate_limiter_passes_a_smooth_stream_and_bounds_a_step() {
    // a small change is left alone
    assert_eq!(limit_rate(2.0, 15.0, 7500.0, 0.001, 0.0, 0.0), 0.001);
    // a step of 1 rad/s is cut to one cycle of the largest jerk: 7500 * 1e-6
    let v = limit_rate(2.0, 15.0, 7500.0, 1.0, 0.0, 0.0);
    assert!((v - 7.5e-3).abs() < 1e-12, "{v}");
}

/// A moving robot's state at the start pose, at rest.
fn moving_at_start(stepping: Stepping) -> RobotState {
    RobotState {
        seq: 0,
        stamp: twin_protocol::Stamp::now(),
        time_s: 0.0,
        q: twin_model::Q_START,
        dq: [0.0; 7],
        dq_c: [0.0; 7],
        ddq_c: [0.0; 7],
        flange_position: [0.0; 3],
        flange_orientation: [0.0, 0.0, 0.0, 1.0],
        mode: RobotMode::Move,
        error: twin_protocol::FrankaError::None,
        stepping,
        missed_cycles: 0,
        last_command_seq: 0,
    }
}

#[test]
fn margins_of_a_stream() {
    let mut c = StreamCheck::new(JointLimits::panda());
    let mut s = moving_at_start(Stepping::RealTime);
    s.dq[0] = 1.0875; // half of 2.175
    s.ddq_c[0] = 1.0;
    c.observe(&s);
    let m = c.margins();
    assert!((m.velocity[0] - 0.5).abs() < 1e-12);
    assert!((m.acceleration[0] - 1.0 / 15.0).abs() < 1e-12);
    // from rest to 1 rad/s^2 in a cycle: 1000 rad/s^3 of 7500
    assert!((m.jerk[0] - 1000.0 / 7500.0).abs() < 1e-9);
    // joint 4 at -2.3562 is 0.7156 rad above its lower bound -3.0718
    assert!((m.position[3] - (-2.3562 - -3.0718)).abs() < 1e-12);
    assert_eq!(
        c.rate_limiter().changed_cycles,
        1,
        "a jump from rest is limited"
    );
    // an idle state is not counted
    s.mode = RobotMode::Idle;
    s.dq[0] = 2.0;
    c.observe(&s);
    assert_eq!(c.margins().cycles, 1);
}

#[test]
fn torque_margins_of_a_torque_motion() {
    let mut c = StreamCheck::new(JointLimits::panda());
    let mut s = moving_at_start(Stepping::Lockstep);
    let mut t = twin_protocol::JointTorques {
        seq: 0,
        stamp: s.stamp,
        tau_j: [0.0; 7],
        tau_j_d: [0.0; 7],
        dtau_j: [0.0; 7],
        tau_ext: [0.0; 7],
        controlled: true,
    };
    // a velocity motion has no torque rows
    c.observe(&s);
    assert_eq!(c.margins().torque, None);
    // the first command counts its rate from zero: 0.5 N m in a cycle is 500 N m/s
    s.seq = 1;
    t.seq = 1;
    t.tau_j = [43.5, 0.0, 0.0, 0.0, 0.0, -6.0, 0.0];
    t.tau_j_d[5] = 0.5;
    c.observe_torques(&t);
    c.observe(&s);
    let m = c.margins().torque.clone().expect("torque rows");
    assert_eq!(m.cycles, 1);
    assert!((m.torque[0] - 0.5).abs() < 1e-12 && (m.torque[5] - 0.5).abs() < 1e-12);
    assert!((m.rate[5] - 0.5).abs() < 1e-9, "{:?}", m.rate);
    // torques of another state do not count for this one
    s.seq = 3;
    t.seq = 2;
    t.tau_j[0] = 87.0;
    c.observe_torques(&t);
    c.observe(&s);
    assert_eq!(c.margins().torque.as_ref().unwrap().cycles, 1);
    assert!((c.margins().torque.as_ref().unwrap().torque[0] - 0.5).abs() < 1e-12);
}
