//! The thesis's joint 7 tests on the dynamic twin (sections 2.4.1 and 2.5), the shipped
//! `twist-z-*` scenarios: a twist about the flange's z axis (joint 7's) of 0.1 N m for 1.5 s,
//! on the gravity-compensated arm alone (a zero-torque program, Figure 2.11), under full
//! impedance control (0.5 kg m^2, 0.5 N m s: Figures 2.7-2.10) and under the helping
//! controller (gain 3: Figure 2.36). Measured on the twin, the directions the thesis reports:
//! impedance turns the joint far slower than its own desired dynamics promise (its command
//! cancels nearly all of the twist, and what is left is less than the friction the model
//! lacks), and helping turns it faster than zero torque does under the same twist, which is the
//! same as needing less twist for the same motion.

use twin_lab::expected::{self, Frame};
use twin_world::{EeCommand, Report, Scenario};

const TWIST_NM: f64 = 0.1;
const PUSH_S: f64 = 1.5;

fn shipped(name: &str) -> Scenario {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/scenarios");
    Scenario::from_file(data.join(format!("{name}.toml"))).unwrap()
}

/// Joint 7's velocity at the end of the push (rad/s), and the run's report.
fn joint_seven(s: &Scenario) -> (f64, Report) {
    let r = twin_lab::ideal::run(s, None, |_, _| {}).unwrap();
    assert_eq!(r.limit_violations, 0, "{:?}", r.violations_by_error);
    let end = r.time_series.iter().rfind(|x| x.t < PUSH_S).unwrap().dq[6];
    (end, r)
}

#[test]
fn impedance_turns_joint_seven_far_slower_than_it_promises_and_helping_faster_than_zero_torque() {
    let (zero, _) = joint_seven(&shipped("twist-z-gravity"));
    let (helped, _) = joint_seven(&shipped("twist-z-helping"));
    let imp = shipped("twist-z-impedance");
    assert!(matches!(
        imp.ee_command,
        EeCommand::Admittance { wrench, to_s, .. } if wrench[5] == TWIST_NM && to_s == PUSH_S
    ));
    let (run, report) = expected::run(&imp, Frame::Tool, |_, _| {}).unwrap();
    assert_eq!(report.limit_violations, 0);
    let (impedance, _) = joint_seven(&imp);
    // the impedance's desired dynamics, (2.40) about z: w = (tau / D)(1 - e^(-D t / I))
    let promise = TWIST_NM / 0.5 * (1.0 - (-0.5 * PUSH_S / 0.5f64).exp());
    let rz = run.axes.unwrap()[5];
    println!(
        "joint 7 after {PUSH_S} s of {TWIST_NM} N m: zero torque {zero:.4}, helping {helped:.4}, \
         impedance {impedance:.5} rad/s; about the tool's z the impedance promised {:.4} \
         ({promise:.4} by (2.40)) and turned {:.5} at most",
        rz.peak_expected, rz.peak_measured
    );
    // the promise is (2.40)'s, to its discretisation
    assert!(
        (rz.peak_expected - promise).abs() < 1e-3 * promise,
        "{rz:?}"
    );
    // the arm turned the twist's way, at a few percent of it
    assert!(zero > 0.0 && helped > 0.0 && impedance > 0.0);
    assert!(
        rz.peak_measured < 0.05 * rz.peak_expected && rz.rms_measured < 0.05 * rz.rms_expected,
        "{rz:?}"
    );
    assert!(
        helped > 3.0 * zero,
        "helping {helped} against zero torque {zero}"
    );
}

/// The admittance commands its promise: on the triangle (one lap) the arm's measured velocity
/// is the expected one to a percent, where translational impedance at the same path falls
/// short of its own.
#[test]
fn the_admittance_renders_its_promise_and_the_impedance_does_not() {
    let mut s = shipped("guide-triangle-xy");
    s.duration_s = 11.0;
    s.operator.as_mut().unwrap().laps = 1.0;
    let (adm, _) = expected::run(&s, Frame::Base, |_, _| {}).unwrap();
    if let EeCommand::Admittance {
        scheme, mass_kg, ..
    } = &mut s.ee_command
    {
        *scheme = twin_world::GuidingScheme::Impedance;
        *mass_kg = Some(5.0);
    }
    s.validate(&s.name.clone()).unwrap();
    let (imp, report) = expected::run(&s, Frame::Base, |_, _| {}).unwrap();
    assert_eq!(report.limit_violations, 0);
    let (adm, imp) = (adm.axes.unwrap(), imp.axes.unwrap());
    for axis in [0, 1] {
        let ratio = |a: &expected::AxisFigures| a.rms_measured / a.rms_expected;
        println!(
            "axis {axis}: admittance measured/expected {:.4} (rms difference {:.4} m/s), \
             impedance {:.4} ({:.4} m/s)",
            ratio(&adm[axis]),
            adm[axis].rms_error,
            ratio(&imp[axis]),
            imp[axis].rms_error
        );
        assert!((ratio(&adm[axis]) - 1.0).abs() < 0.01, "{:?}", adm[axis]);
        assert!(adm[axis].rms_error < 0.01 * adm[axis].rms_expected);
        assert!(
            imp[axis].rms_error > 10.0 * adm[axis].rms_error,
            "{:?}",
            imp[axis]
        );
    }
}

/// The null space's wrench at the handle (section 2.7, Figures 2.59-2.64), as `twin
/// compare-guiding` measures it: the operator guides the handle along the y-z circle while the
/// bystander of `guide-circle-yz-bystander` moves beside the arm, and each controller runs with
/// the human-distance cost on and off (both without speed and separation monitoring). The
/// difference in the force the operator needs, and in how far the handle falls behind their
/// path, is what the null space puts on the handle. Under admittance (the velocity null space,
/// tracked by the robot's own controller) it is within the sensor's noise. Under translational
/// impedance it is newtons: its null space, projected with the controller's model, leaks
/// through what the model lacks, and it holds the tool's rotations too, which swing the grip.
/// The helping controller's one null direction (the elbow) moves the handle little: there the
/// thesis's "cannot take null-space commands" does not show (docs/guiding.md says why).
#[test]
fn the_null_space_costs_the_operator_nothing_under_admittance_and_newtons_under_impedance() {
    use twin_lab::compare_guiding::{compare, GuidingController, Rows};
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data");
    let mut s = Scenario::from_file(data.join("scenarios/guide-circle-yz-bystander.toml")).unwrap();
    for p in &mut s.people {
        let f = p.file.as_ref().unwrap().replace("../", "");
        p.file = Some(data.join(f).display().to_string());
    }
    s.duration_s = 12.0;
    let dir = std::env::temp_dir().join(format!("twin-null-wrench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("held.toml");
    std::fs::write(&file, s.to_toml()).unwrap();
    let (c, reports) = compare(&[file], Rows::WithNullSpace, |_, _| {}).unwrap();
    // the scenario has its own bystander: no row with the comparison's
    assert_eq!(c.rows.len(), GuidingController::ALL.len());
    let mut added = Vec::new();
    for (row, report) in c.rows.iter().zip(&reports) {
        assert!(!row.bystander);
        assert_eq!(
            row.limit_violations,
            Some(0),
            "{:?}: {:?}",
            row.controller,
            report.violations_by_error
        );
        // the null space did act (the bystander and the operator's body came within reach)
        assert!(
            row.null_space_active_fraction.unwrap() > 0.05,
            "{:?}",
            row.controller
        );
        let (d, e) = (
            row.null_space_force_n.unwrap(),
            row.null_space_path_error_m.unwrap(),
        );
        println!(
            "{:?}: {:.3} N with the null space; it adds {d:+.3} N and {:+.2} mm",
            row.controller,
            row.mean_force_n.unwrap(),
            e * 1e3
        );
        added.push(d.abs());
    }
    // admittance (velocity interface): within the sensor's noise (0.05 N)
    assert!(added[0] < 0.05 && added[1] < 0.05, "{added:?}");
    // translational impedance (torque interface): newtons
    assert!(added[2] > 1.0, "{added:?}");
    assert!(added[3] < added[2], "{added:?}");
}

/// The thesis's null-space test with the hands off the handle (section 2.7, Figures 2.56-2.58
/// against 2.63-2.64): (2.55) on `tau_0 = [1, 0, ..., 0]` N m (ramped in over 50 ms) for
/// 0.3 s, on the
/// twin's plant and, for comparison, on a plant that is the controller's model (no friction,
/// no motors, an ideal torque loop), against the velocity null space (2.56) on the arm that
/// tracks its commands. The torque null space moves the end effector on the twin's plant many
/// times more than on the model's own (where only the neglected dJ/dt dq term moves it); the
/// velocity null space keeps it to the integration's order.
#[test]
fn the_null_space_moves_the_hands_off_end_effector_through_the_torque_interface_only() {
    use controller::torque::{null_space_torque, ModelTerms};
    use twin_model::{Dynamics, JointLimits, Panda, Vector7, CYCLE_S, FRANKA_GRAVITY, Q_START};
    use twin_sim::dynamic::TorqueMotion;
    use twin_sim::torque::CollisionThresholds;
    use twin_world::robot::DynamicsSpec;
    use twin_world::AdmittanceMode;

    // the thesis's gain 5 drives this arm's light null motion past a joint's speed bound
    // within half a second without the real drives' losses; a gain of 1 for 0.3 s stays within
    const GAIN: f64 = 1.0;
    const CYCLES: usize = 300;
    let panda = Panda::default();
    let q0 = Vector7::from(Q_START);
    let tcp0 = panda.forward_kinematics(&q0).tcp;
    let mut tau_0 = Vector7::zeros();
    tau_0[0] = 1.0;
    let drift = |spec: &DynamicsSpec| {
        let model = Dynamics::panda();
        let mut m = TorqueMotion::new(
            q0,
            Dynamics::panda(),
            model.clone(),
            spec,
            CollisionThresholds::GUIDING,
            JointLimits::panda(),
            FRANKA_GRAVITY,
        );
        for k in 0..CYCLES {
            let (q, dq) = (*m.plant().q(), *m.plant().dq());
            let kin = panda.forward_kinematics(&q);
            let terms = ModelTerms::at(&model, &kin, &q, &dq).unwrap();
            // ramped in over 50 ms, within the torque rate
            let gain = GAIN * (k as f64 / 50.0).min(1.0);
            let tau = null_space_torque(AdmittanceMode::Full, gain, &terms, &tau_0).unwrap();
            m.cycle(Some(&tau), &Vector7::zeros(), &kin.jacobian(), CYCLE_S)
                .unwrap();
        }
        let q = *m.plant().q();
        let tcp = panda.forward_kinematics(&q).tcp;
        (
            (tcp.translation.vector - tcp0.translation.vector).norm(),
            (q[0] - q0[0]).abs(),
        )
    };
    let (twin_drift, twin_turn) = drift(&DynamicsSpec::default());
    let rigid = DynamicsSpec {
        friction: twin_model::FrictionModel::None,
        motor_inertia_kg_m2: [0.0; 7],
        motor_friction_nm: [0.0; 7],
        torque_bandwidth_hz: 1e5,
        ..DynamicsSpec::default()
    };
    let (model_drift, model_turn) = drift(&rigid);
    // the velocity null space: (2.56) with k = 0.2 rad/s on the same direction, integrated
    let mut q = q0;
    for _ in 0..CYCLES {
        let kin = panda.forward_kinematics(&q);
        let j = kin.jacobian();
        let pinv = j.svd(true, true).pseudo_inverse(1e-12).unwrap();
        let n = twin_model::Matrix7::identity() - pinv * j;
        q += n * tau_0 * 0.2 * CYCLE_S;
    }
    let velocity_drift =
        (panda.forward_kinematics(&q).tcp.translation.vector - tcp0.translation.vector).norm();
    println!(
        "after 0.3 s: the end effector moved {:.2} mm on the twin's plant (joint 1 turned {:.3} rad), \
         {:.3} mm on the model's ({:.3} rad), {:.4} mm under the velocity null space ({:.3} rad)",
        twin_drift * 1e3,
        twin_turn,
        model_drift * 1e3,
        model_turn,
        velocity_drift * 1e3,
        (q[0] - q0[0]).abs()
    );
    assert!(
        twin_turn > 0.05 && model_turn > 0.05,
        "the arm turned in its null space"
    );
    assert!(
        twin_drift > 3.0 * model_drift,
        "{twin_drift} against {model_drift}"
    );
    assert!(velocity_drift < 1e-3 && velocity_drift < 0.1 * twin_drift);
}

/// The thesis's diagonal (section 2.4.2, Figures 2.15-2.31 and A.9-A.16) on the dynamic arm,
/// one lap of `guide-diagonal-xy`: full impedance with the high inertia and damping (5 kg,
/// 0.5 kg m^2) cannot hold the tool's yaw, which the full admittance holds; translational
/// impedance at 5 kg takes more force than the full impedance and keeps the yaw better, and at
/// 1 kg it takes far less force than at 5 kg, still more than the translational admittance.
#[test]
fn the_diagonal_under_impedance_as_the_thesis_found_it() {
    use twin_world::{AdmittanceMode as Mode, GuidingFigures, GuidingScheme as Scheme};
    let base = Scenario::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/scenarios/guide-diagonal-xy.toml"
    ))
    .unwrap();
    let run = |mode: Mode, scheme: Scheme, mass: f64, inertia: f64| -> GuidingFigures {
        let mut s = base.clone();
        s.duration_s = 11.0;
        s.operator.as_mut().unwrap().laps = 1.0;
        s.ee_command = EeCommand::Admittance {
            mode,
            scheme,
            helping_gain: None,
            thesis_terms_only: false,
            wrench: [0.0; 6],
            mass_kg: Some(mass),
            inertia_kg_m2: Some(inertia),
            damping_n_s_m: Some(0.5),
            damping_nm_s: Some(0.5),
            from_s: 0.0,
            to_s: f64::INFINITY,
        };
        s.validate(&s.name.clone()).unwrap();
        let r = twin_lab::ideal::run(&s, None, |_, _| {}).unwrap();
        assert_eq!(r.limit_violations, 0, "{:?}", r.violations_by_error);
        r.guiding.unwrap()
    };
    let full_imp = run(Mode::Full, Scheme::Impedance, 5.0, 0.5);
    let full_adm = run(Mode::Full, Scheme::Admittance, 1.0, 0.1);
    let trans_imp5 = run(Mode::Translational, Scheme::Impedance, 5.0, 0.5);
    let trans_imp1 = run(Mode::Translational, Scheme::Impedance, 1.0, 0.1);
    let trans_adm = run(Mode::Translational, Scheme::Admittance, 1.0, 0.1);
    for (label, g) in [
        ("full impedance 5 kg", &full_imp),
        ("full admittance 1 kg", &full_adm),
        ("translational impedance 5 kg", &trans_imp5),
        ("translational impedance 1 kg", &trans_imp1),
        ("translational admittance 1 kg", &trans_adm),
    ] {
        println!(
            "{label:30}: force {:.3} N, speed {:.4} m/s, yaw error {:.2} deg",
            g.mean_force_n, g.mean_speed_m_s, g.mean_yaw_error_deg
        );
    }
    assert!(full_imp.mean_yaw_error_deg > 10.0 * full_adm.mean_yaw_error_deg);
    assert!(trans_imp5.mean_force_n > full_imp.mean_force_n);
    assert!(trans_imp5.mean_yaw_error_deg < full_imp.mean_yaw_error_deg);
    assert!(trans_imp5.mean_force_n > 2.0 * trans_imp1.mean_force_n);
    assert!(trans_imp1.mean_force_n > trans_adm.mean_force_n);
}

/// The null space's wrench at the handle while the operator holds it still (section 2.7,
/// Figures 2.59-2.64): the hands keep the handle where it starts (no laps, 8 s) while the
/// bystander of `guide-circle-yz-bystander` steps and crouches beside the arm and the
/// human-distance cost moves it in its null space. The velocity null space moves the joints
/// and puts no wrench on the handle beyond the sensor's noise; the torque null space of
/// translational impedance does.
#[test]
fn holding_still_the_operator_feels_the_torque_null_space_and_not_the_velocity_one() {
    use twin_lab::compare_guiding::{compare, GuidingController, Rows};
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data");
    let mut s = Scenario::from_file(data.join("scenarios/guide-circle-yz-bystander.toml")).unwrap();
    for p in &mut s.people {
        let f = p.file.as_ref().unwrap().replace("../", "");
        p.file = Some(data.join(f).display().to_string());
    }
    let o = s.operator.as_mut().unwrap();
    o.laps = 0.0;
    o.ramp_s = 8.0;
    s.duration_s = o.start_s + o.ramp_s;
    let dir = std::env::temp_dir().join(format!("twin-null-hold-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("held-still.toml");
    std::fs::write(&file, s.to_toml()).unwrap();
    let (c, reports) = compare(&[file], Rows::WithNullSpace, |_, _| {}).unwrap();
    let row = |ctl: GuidingController| c.rows.iter().position(|r| r.controller == ctl).unwrap();
    let mut wrench = Vec::new();
    for ctl in GuidingController::ALL {
        let (r, report) = (&c.rows[row(ctl)], &reports[row(ctl)]);
        assert_eq!(r.limit_violations, Some(0), "{ctl:?}");
        let f = r.null_space_force_n.unwrap();
        println!(
            "{ctl:?}: held still, {:.3} N with the null space, {f:+.3} N of it; the handle \
             {:.2} mm from the hands; joints up to {:.3} rad/s",
            r.mean_force_n.unwrap(),
            r.mean_tracking_error_m.unwrap() * 1e3,
            report
                .max_abs_joint_velocity
                .iter()
                .fold(0.0f64, |a, b| a.max(*b))
        );
        wrench.push(f.abs());
    }
    // the velocity null space moved the arm, and nothing reached the handle beyond the
    // sensor's noise (0.05 N)
    let adm = &reports[row(GuidingController::TranslationalAdmittance)];
    assert!(adm.max_abs_joint_velocity.iter().any(|v| *v > 0.01));
    assert!(wrench[0] < 0.05 && wrench[1] < 0.05, "{wrench:?}");
    // the torque null space of translational impedance pushes the handle into the hands
    assert!(
        wrench[2] > 0.05 && wrench[2] > 5.0 * wrench[0].max(wrench[1]),
        "{wrench:?}"
    );
}
