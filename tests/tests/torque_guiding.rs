//! The thesis's joint 7 tests on the dynamic twin (sections 2.4.1 and 2.5): a twist about the
//! flange's z axis (joint 7's) of 0.1 N m for 0.3 s, on the gravity-compensated arm alone (a
//! zero-torque program), under full impedance control (0.5 kg m^2, 0.5 N m s: Figures
//! 2.7-2.10) and under the helping controller (gain 3: Figure 2.36, against 2.11). Measured on
//! the twin, the directions the thesis reports: impedance turns the joint far slower than its
//! own model promises (its command cancels nearly all of the twist, and what is left is less
//! than the friction the model lacks), and helping turns it faster than zero torque does under
//! the same twist, which is the same as needing less twist for the same motion.

use twin_world::{AdmittanceMode, EeCommand, GuidingScheme, Report, Scenario};

const TWIST_NM: f64 = 0.1;
const PUSH_S: f64 = 0.3;

fn twisted(scheme: GuidingScheme, gain: Option<f64>) -> Scenario {
    let mut s = twin_world::load_or_default(None).unwrap();
    s.tool = None;
    s.operator = None;
    s.duration_s = PUSH_S;
    s.ee_command = EeCommand::Admittance {
        mode: AdmittanceMode::Full,
        scheme,
        helping_gain: gain,
        wrench: [0.0, 0.0, 0.0, 0.0, 0.0, TWIST_NM],
        mass_kg: Some(5.0),
        inertia_kg_m2: Some(0.5),
        damping_n_s_m: Some(0.5),
        damping_nm_s: Some(0.5),
        from_s: 0.0,
        to_s: PUSH_S,
    };
    s.validate(&s.name.clone()).unwrap();
    s
}

/// Joint 7's velocity at the end of the push (rad/s), and the run's report.
fn joint_seven(s: &Scenario) -> (f64, Report) {
    let r = twin_lab::ideal::run(s, None, |_, _| {}).unwrap();
    assert_eq!(r.limit_violations, 0, "{:?}", r.violations_by_error);
    (r.time_series.last().unwrap().dq[6], r)
}

#[test]
fn impedance_turns_joint_seven_far_slower_than_it_promises_and_helping_faster_than_zero_torque() {
    let (zero, _) = joint_seven(&twisted(GuidingScheme::Helping, Some(0.0)));
    let (helped, _) = joint_seven(&twisted(GuidingScheme::Helping, None));
    let (impedance, _) = joint_seven(&twisted(GuidingScheme::Impedance, None));
    // the impedance model's own answer, (2.40) about z: w = (tau / D)(1 - e^(-D t / I))
    let expected = TWIST_NM / 0.5 * (1.0 - (-0.5 * PUSH_S / 0.5f64).exp());
    println!(
        "joint 7 after {PUSH_S} s of {TWIST_NM} N m: zero torque {zero:.4}, helping {helped:.4}, \
         impedance {impedance:.5} rad/s (its model: {expected:.4})"
    );
    assert!(
        zero > 0.0 && helped > 0.0,
        "the twist turns the joint its way"
    );
    assert!(
        impedance.abs() < 0.2 * expected,
        "impedance: {impedance} of {expected}"
    );
    assert!(
        helped > 3.0 * zero,
        "helping {helped} against zero torque {zero}"
    );
}
