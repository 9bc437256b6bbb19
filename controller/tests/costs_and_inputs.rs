//! Cost gradients against finite differences of their values, and refused inputs.

use controller::{
    Controller, ControllerConfig, Cost, CycleStatus, InputError, JointLimitDistance,
    Manipulability, PlaneDistance, TaskInput,
};
use proptest::prelude::*;
use twin_model::{JointLimits, Panda, Vector6, Vector7, Q_START};

fn gradient_matches<C: Cost>(cost: &C, q: &Vector7, tol: f64) -> Result<(), TestCaseError> {
    let panda = Panda::default();
    let eval = cost.evaluate(&panda, &panda.forward_kinematics(q), q);
    let h = 1e-5;
    for i in 0..7 {
        let (mut qp, mut qm) = (*q, *q);
        qp[i] += h;
        qm[i] -= h;
        let wp = cost
            .evaluate(&panda, &panda.forward_kinematics(&qp), &qp)
            .value;
        let wm = cost
            .evaluate(&panda, &panda.forward_kinematics(&qm), &qm)
            .value;
        let fd = (wp - wm) / (2.0 * h);
        prop_assert!(
            (eval.gradient[i] - fd).abs() < tol,
            "joint {}: {} vs {}",
            i + 1,
            eval.gradient[i],
            fd
        );
    }
    Ok(())
}

fn random_q() -> impl Strategy<Value = Vector7> {
    prop::array::uniform7(0.05f64..0.95).prop_map(|u| {
        let l = JointLimits::panda();
        Vector7::from_fn(|i, _| l.q_min[i] + u[i] * (l.q_max[i] - l.q_min[i]))
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn cost_gradients_match_finite_differences(q in random_q(), x in -0.6f64..0.0) {
        gradient_matches(&PlaneDistance::thesis(x), &q, 1e-7)?;
        gradient_matches(&JointLimitDistance, &q, 1e-7)?;
        gradient_matches(&Manipulability, &q, 1e-4)?;
    }
}

#[test]
fn non_finite_inputs_are_refused_with_their_name_and_a_safe_stop() {
    let q = Vector7::from(Q_START);
    let mut c = Controller::new(ControllerConfig::default(), Panda::default(), q).unwrap();
    let mut twist = Vector6::zeros();
    twist[4] = f64::NAN;
    let kin = c.panda().forward_kinematics(&q);
    let out = c.step(
        &TaskInput::new(&kin, &q, twist),
        &PlaneDistance::thesis(-0.3),
    );
    assert_eq!(out.diagnostics.status, CycleStatus::RejectedInput);
    assert_eq!(
        out.diagnostics.input_error,
        Some(InputError::NonFiniteTwist { index: 4 })
    );
    assert!(out.dq.iter().all(|v| v.is_finite() && *v == 0.0));
    // a non-finite tracking correction is named as such, not as the twist
    let mut correction = Vector6::zeros();
    correction[1] = f64::INFINITY;
    let out = c.step(
        &TaskInput::new(&kin, &q, Vector6::zeros()).corrected(correction),
        &PlaneDistance::thesis(-0.3),
    );
    assert_eq!(
        out.diagnostics.input_error,
        Some(InputError::NonFiniteCorrection { index: 1 })
    );
    assert!(out.dq.iter().all(|v| v.is_finite() && *v == 0.0));
    let mut bad_q = q;
    bad_q[2] = f64::INFINITY;
    let bad_kin = c.panda().forward_kinematics(&bad_q);
    let out = c.step(
        &TaskInput::new(&bad_kin, &bad_q, Vector6::zeros()),
        &PlaneDistance::thesis(-0.3),
    );
    assert_eq!(
        out.diagnostics.input_error,
        Some(InputError::NonFinitePosition { joint: 3 })
    );
}

#[test]
fn bad_settings_are_refused() {
    let q = Vector7::from(Q_START);
    let mut cfg = ControllerConfig::default();
    cfg.activation.on = 0.3;
    assert!(Controller::new(cfg, Panda::default(), q).is_err());
    let mut cfg = ControllerConfig::default();
    cfg.task.rows = [false; 6];
    assert!(Controller::new(cfg, Panda::default(), q).is_err());
}

#[test]
fn a_task_velocity_jump_is_scaled_not_sent() {
    // 1 m/s along x from rest cannot be reached in one cycle: the task is scaled, direction kept
    let q = Vector7::from(Q_START);
    let cfg = ControllerConfig {
        method: controller::Method::None,
        ..ControllerConfig::default()
    };
    let mut c = Controller::new(cfg, Panda::default(), q).unwrap();
    let twist = Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let kin = c.panda().forward_kinematics(&q);
    let out = c.step(&TaskInput::new(&kin, &q, twist), &controller::NoCost);
    assert_eq!(out.diagnostics.status, CycleStatus::TaskScaled);
    let sigma = out.diagnostics.task_scale;
    assert!(sigma > 0.0 && sigma < 0.01, "{sigma}");
    let v = Panda::default().jacobian(&q) * out.dq;
    assert!(
        (v[0] - sigma).abs() < 1e-9 && v.rows(1, 5).norm() < 1e-9,
        "{v}"
    );
}
