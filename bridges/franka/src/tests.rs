//! The gates' rules and the state's mapping.
use super::*;
use twin_model::Q_START;

fn gate() -> Gate {
    Gate::at_rest(Vector7::from(Q_START), JointLimits::panda())
}

#[test]
fn a_command_within_the_bounds_passes_and_one_beyond_them_stops_the_arm() {
    let mut g = gate();
    let small = Vector7::repeat(1e-4);
    assert_eq!(g.next(Some(&small)), (small, Verdict::Sent));
    let jump = Vector7::repeat(1.0);
    let (dq, v) = g.next(Some(&jump));
    assert!(
        matches!(v, Verdict::Stopping(StopReason::Refused(_))),
        "{v:?}"
    );
    assert!(dq.amax() <= small.amax());
    // it keeps stopping, whatever comes, until at rest
    let mut k = 0;
    loop {
        let (dq, v) = g.next(Some(&small));
        k += 1;
        if let Verdict::Stopped(_) = v {
            assert_eq!(dq, Vector7::zeros());
            break;
        }
        assert!(k < 100, "{v:?}");
    }
    assert_eq!(g.counts().refused, 1);
}

#[test]
fn a_missing_command_is_extrapolated_then_the_arm_is_stopped_before_the_robot_would() {
    let mut g = gate();
    let check = MotionCheck::new(JointLimits::panda());
    // speed up joint 1 along a gentle ramp
    for k in 1..=200 {
        let mut dq = Vector7::zeros();
        dq[0] = 0.5 * (k as f64 / 200.0).powi(2);
        assert_eq!(g.next(Some(&dq)).1, Verdict::Sent);
    }
    let mut prev = *g.commanded();
    let mut verdicts = Vec::new();
    for _ in 0..2000 {
        let (dq, v) = g.next(None);
        // every command the robot's own check passes
        prev = check.check(&prev, &dq).unwrap();
        verdicts.push(v);
        if matches!(v, Verdict::Stopped(_)) {
            break;
        }
    }
    let extrapolated = verdicts
        .iter()
        .take_while(|v| **v == Verdict::Extrapolated)
        .count();
    assert_eq!(extrapolated as u32, STALE_STOP_CYCLES);
    assert_eq!(verdicts[extrapolated], Verdict::Stopping(StopReason::Stale));
    assert!(matches!(
        verdicts.last(),
        Some(Verdict::Stopped(StopReason::Stale))
    ));
    assert_eq!(prev.dq, Vector7::zeros());
}

#[test]
fn a_command_a_hair_beyond_a_bound_is_clamped_into_it() {
    let mut g = gate();
    let l = JointLimits::panda();
    // from rest one step reaches at most j T^2: a hair more breaks the jerk bound
    let mut dq = Vector7::zeros();
    dq[1] = l.dddq_max[1] * 1e-6 * (1.0 + 5e-7);
    let (sent, v) = g.next(Some(&dq));
    assert_eq!(v, Verdict::Sent);
    assert!(sent[1] < dq[1] && sent[1] > 0.99 * dq[1], "{sent}");
    assert_eq!(g.counts().clamped, 1);
    MotionCheck::new(l)
        .check(&MotionState::at_rest(Vector7::from(Q_START)), &sent)
        .unwrap();
}

/// Whatever the controller sends (or fails to), every command the gate lets out passes the
/// robot's own stream check.
#[test]
fn nothing_the_gate_sends_breaks_a_bound() {
    use proptest::prelude::*;
    let answers = proptest::collection::vec(
        prop_oneof![
            3 => proptest::array::uniform7(-2e-3..2e-3f64).prop_map(Some),
            1 => proptest::array::uniform7(-3.0..3.0f64).prop_map(Some),
            1 => Just(None),
            1 => Just(Some([f64::NAN; 7])),
        ],
        1..300,
    );
    proptest!(|(answers in answers)| {
        let mut g = gate();
        let check = MotionCheck::new(JointLimits::panda());
        let mut prev = MotionState::at_rest(Vector7::from(Q_START));
        let mut dq_prev = Vector7::zeros();
        for a in answers {
            // the controller's small steps are increments on its last command
            let answer = a.map(|d| dq_prev + Vector7::from(d));
            let (dq, _) = g.next(answer.as_ref());
            prop_assert!(dq.iter().all(|v| v.is_finite()));
            prev = check.check(&prev, &dq).map_err(|e| TestCaseError::fail(e.to_string()))?;
            dq_prev = dq;
        }
    });
}

#[test]
fn a_torque_is_rate_limited_held_when_late_and_brought_to_zero_when_stale() {
    let mut g = TorqueGate::new();
    let mut tau = Vector7::zeros();
    tau[5] = 5.0;
    // a step of 5 N m comes in at the arm's rate
    let (sent, v) = g.next(Some(&tau));
    assert_eq!(v, Verdict::Sent);
    assert!((sent[5] - DTAU_STEP).abs() < 1e-12);
    assert_eq!(g.counts().clamped, 1);
    for _ in 0..10 {
        g.next(Some(&tau));
    }
    let held = *g.last();
    for _ in 0..STALE_STOP_CYCLES {
        assert_eq!(g.next(None), (held, Verdict::Extrapolated));
    }
    let mut k = 0;
    let mut prev = held;
    loop {
        let (t, v) = g.next(None);
        assert!((t - prev).amax() <= DTAU_MAX * CYCLE_S);
        prev = t;
        k += 1;
        if matches!(v, Verdict::Stopped(StopReason::Stale)) {
            assert_eq!(t, Vector7::zeros());
            break;
        }
        assert!(k < 100);
    }
    // beyond the range, or not finite: refused, and brought to zero
    let mut g = TorqueGate::new();
    tau[5] = 13.0;
    assert_eq!(
        TorqueGate::admits(&tau),
        Err(StopReason::TorqueRange {
            joint: 5,
            value: 13.0
        })
    );
    assert!(matches!(g.next(Some(&tau)).1, Verdict::Stopped(_)));
    tau[5] = f64::NAN;
    assert_eq!(
        TorqueGate::admits(&tau),
        Err(StopReason::NotFinite { joint: 5 })
    );
}

#[test]
fn a_command_that_is_not_finite_never_reaches_the_arm() {
    let mut g = gate();
    let mut bad = Vector7::zeros();
    bad[3] = f64::NAN;
    assert_eq!(g.admits(&bad), Err(StopReason::NotFinite { joint: 3 }));
    let (dq, v) = g.next(Some(&bad));
    assert!(dq.iter().all(|v| v.is_finite()));
    assert_eq!(v, Verdict::Stopped(StopReason::NotFinite { joint: 3 }));
}

#[test]
fn the_arm_s_errors_and_modes_reach_the_contract_by_libfranka_s_names() {
    let mut s = fci::RobotState {
        robot_mode: fci::RobotMode::Reflex,
        ..Default::default()
    };
    s.reflex_reason =
        fci::ErrorSet::default().with(FrankaError::JointMotionGeneratorVelocityLimitsViolation);
    assert_eq!(
        error_of(&s),
        FrankaError::JointMotionGeneratorVelocityLimitsViolation
    );
    assert_eq!(mode_of(s.robot_mode), RobotMode::Reflex);
    s.errors = fci::ErrorSet::default().with(FrankaError::CommunicationConstraintsViolation);
    assert_eq!(error_of(&s), FrankaError::CommunicationConstraintsViolation);
    s.robot_mode = fci::RobotMode::Idle;
    s.errors = fci::ErrorSet::default();
    assert_eq!(error_of(&s), FrankaError::None);
    assert_eq!(mode_of(fci::RobotMode::UserStopped), RobotMode::Reflex);
    assert_eq!(mode_of(fci::RobotMode::Move), RobotMode::Move);
}

#[test]
fn the_arm_is_told_of_the_scenario_s_tool_and_of_a_guiding_person() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios");
    let guide = twin_world::Scenario::from_file(data.join("guide-circle-yz.toml")).unwrap();
    let r = arm_setup(&guide);
    assert_eq!(r.len(), 2);
    let fci::Request::SetLoad { m_load, i_load, .. } = &r[0] else {
        panic!("{:?}", r[0]);
    };
    // the thesis's drill, handle included: 1.839 kg (section 2.3.2)
    assert!((m_load - 1.839).abs() < 1e-12, "{m_load}");
    assert!(i_load.iter().all(|v| v.is_finite()));
    assert!(matches!(
        r[1],
        fci::Request::SetCollisionBehavior { upper_torque_thresholds_nominal, .. }
            if upper_torque_thresholds_nominal == [100.0; 7]
    ));
    // a scenario without a tool or a person tells the arm nothing
    let plane = twin_world::Scenario::from_file(data.join("plane-nsbm.toml")).unwrap();
    assert!(arm_setup(&plane).is_empty());
}
