//! The torque controllers' algebra on a plant that is the controller's own model (rigid links,
//! no friction, no transmission): there impedance control gives exactly the desired dynamics
//! (2.40), the helping controller adds its gain times the operator's torques, and the
//! dynamically consistent null space accelerates no end effector. On the twin's plant the
//! differences are what the model lacks (docs/guiding.md's comparison).

use controller::torque::AdmittanceMode;
use controller::torque::{
    helping_torque, impedance_torque, jacobian_bias, null_space_torque, twist_of, ImpedanceParams,
    ModelTerms, HELPING_GAIN,
};
use proptest::prelude::*;
use twin_model::{Dynamics, Panda, Vector6, Vector7, FRANKA_GRAVITY};

fn state() -> impl Strategy<Value = (Vector7, Vector7)> {
    // around the thesis's start pose, away from singularities
    (
        prop::array::uniform7(-0.4..0.4f64),
        prop::array::uniform7(-0.8..0.8f64),
    )
        .prop_map(|(d, v)| {
            let q = Vector7::from(twin_model::Q_START) + Vector7::from(d);
            (q, Vector7::from(v))
        })
}

/// The end effector's acceleration on the model plant under `tau` (the robot's gravity
/// compensation exact) and the operator's wrench `f`: `J ddq + dJ dq`.
fn ee_acceleration(
    arm: &Dynamics,
    q: &Vector7,
    dq: &Vector7,
    tau: &Vector7,
    f: &Vector6,
) -> Vector6 {
    let kin = Panda::default().forward_kinematics(q);
    let j = kin.jacobian();
    let g = arm.gravity(q, &FRANKA_GRAVITY);
    let ddq = arm
        .forward_dynamics(q, dq, &(tau + g + j.transpose() * f), &FRANKA_GRAVITY)
        .unwrap();
    j * ddq + jacobian_bias(&kin, dq)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// dJ/dt dq against a central difference of J along dq.
    #[test]
    fn the_jacobian_bias_is_the_jacobians_rate((q, dq) in state()) {
        let panda = Panda::default();
        let h = 1e-6;
        let dj = (panda.jacobian(&(q + dq * h)) - panda.jacobian(&(q - dq * h))) / (2.0 * h);
        let numeric = dj * dq;
        let ours = jacobian_bias(&panda.forward_kinematics(&q), &dq);
        prop_assert!((numeric - ours).amax() < 1e-6, "{numeric} vs {ours}");
    }

    /// (2.47) on the model plant: the end effector obeys Lambda_d dv + D_d v = F_ext.
    #[test]
    fn impedance_on_the_model_plant_gives_the_desired_dynamics(
        (q, dq) in state(), f in prop::array::uniform6(-20.0..20.0f64)
    ) {
        let arm = Dynamics::panda();
        let kin = Panda::default().forward_kinematics(&q);
        let m = ModelTerms::at(&arm, &kin, &q, &dq).unwrap();
        let f = Vector6::from(f);
        let v = twist_of(&m.jacobian, &dq);
        let p = ImpedanceParams::full();
        let tau = impedance_torque(&p, &m, &v, &f).unwrap();
        let a = ee_acceleration(&arm, &q, &dq, &tau, &f);
        let desired = (f - p.damping.component_mul(&v)).component_div(&p.inertia);
        prop_assert!((a - desired).amax() < 1e-7, "{a} vs {desired}");
    }

    /// Translational impedance: the linear rows obey (2.40).
    #[test]
    fn translational_impedance_gives_the_desired_linear_dynamics(
        (q, dq) in state(), f in prop::array::uniform3(-20.0..20.0f64)
    ) {
        let arm = Dynamics::panda();
        let kin = Panda::default().forward_kinematics(&q);
        let m = ModelTerms::at(&arm, &kin, &q, &dq).unwrap();
        let f = Vector6::new(f[0], f[1], f[2], 0.0, 0.0, 0.0);
        let v = twist_of(&m.jacobian, &dq);
        let p = ImpedanceParams::translational();
        let tau = impedance_torque(&p, &m, &v, &f).unwrap();
        let a = ee_acceleration(&arm, &q, &dq, &tau, &f);
        for r in 0..3 {
            let desired = (f[r] - p.damping[r] * v[r]) / p.inertia[r];
            prop_assert!((a[r] - desired).abs() < 1e-7, "row {}: {} vs {}", r, a[r], desired);
        }
    }

    /// (2.55) with the dynamically consistent projector: no end-effector acceleration on the
    /// model, in both modes (the translational one frees the rotation).
    #[test]
    fn the_torque_null_space_moves_no_end_effector_on_the_model(
        (q, _) in state(), t in prop::array::uniform7(-5.0..5.0f64)
    ) {
        let arm = Dynamics::panda();
        let kin = Panda::default().forward_kinematics(&q);
        let m = ModelTerms::at(&arm, &kin, &q, &Vector7::zeros()).unwrap();
        let tau_0 = Vector7::from(t);
        let full = null_space_torque(AdmittanceMode::Full, 5.0, &m, &tau_0).unwrap();
        let a = m.jacobian * m.mass_inv * full;
        prop_assert!(a.amax() < 1e-9 * (1.0 + tau_0.amax()), "{a}");
        let trans = null_space_torque(AdmittanceMode::Translational, 5.0, &m, &tau_0).unwrap();
        let a = m.jacobian.fixed_rows::<3>(0) * m.mass_inv * trans;
        prop_assert!(a.amax() < 1e-9 * (1.0 + tau_0.amax()), "{a}");
        // and it is not nothing: a 7-joint arm has one dimension left over a 6-D task
        prop_assert!(full.norm() > 0.0 || tau_0.norm() == 0.0);
    }
}

#[test]
fn helping_amplifies_the_operators_joint_torques() {
    let q = Vector7::from(twin_model::Q_START);
    let j = Panda::default().jacobian(&q);
    // a torque about the flange's z axis (the thesis's joint 7 test): joint 7 gets three times it
    let z = Panda::default().forward_kinematics(&q).joint_axis(7);
    let f = Vector6::new(0.0, 0.0, 0.0, z.x, z.y, z.z);
    let tau = helping_torque(HELPING_GAIN, &j, &f);
    assert!((tau[6] - 3.0).abs() < 1e-12, "{tau}");
}

/// The thesis's first finding in the model's own terms (section 2.4.1): impedance control
/// renders 0.5 kg m^2 about the flange's axis, but joint 7's own inertia is a few thousandths
/// of that, so the command cancels nearly all of the operator's torque on joint 7 and leaves
/// the rest to accelerate the small link: `tau_c7 + tau_ext7` is about 1 % of `tau_ext7`
/// (the thesis measured its sum as "almost null", Figure 2.9). What friction then does to that
/// remainder the model does not know.
#[test]
fn impedance_cancels_nearly_all_of_a_twist_on_joint_seven() {
    let q = Vector7::from(twin_model::Q_START);
    let arm = Dynamics::panda();
    let kin = Panda::default().forward_kinematics(&q);
    let m = ModelTerms::at(&arm, &kin, &q, &Vector7::zeros()).unwrap();
    let z = kin.joint_axis(7);
    let f = Vector6::new(0.0, 0.0, 0.0, z.x, z.y, z.z) * 1.5;
    let tau = impedance_torque(&ImpedanceParams::full(), &m, &Vector6::zeros(), &f).unwrap();
    let ext = m.jacobian.transpose() * f;
    let left = (tau[6] + ext[6]) / ext[6];
    println!(
        "joint 7: command {:.4}, operator {:.4}, left {:.4}",
        tau[6], ext[6], left
    );
    assert!(left > 0.0 && left < 0.05, "{left}");
}
