//! Hand guiding on the twin: the drill identified from noisy static poses, the untouched arm
//! holding still with that compensation and sinking without it, the thesis's three paths with
//! both admittance controllers (the translational-only one keeping the orientation, the full
//! one turning with the operator's torques), the hand target followed within a few
//! millimetres, and a bystander avoided while the operator's guiding arm stops nothing.

use nalgebra::Vector3;
use twin_lab::compare_guiding::{self, GuidingController};
use twin_lab::identify;
use twin_model::{Panda, Vector7};
use twin_world::{Report, Scenario};

fn data(p: &str) -> String {
    format!("{}/../data/{p}", env!("CARGO_MANIFEST_DIR"))
}

fn drill_flange() -> Scenario {
    Scenario::from_toml_str(identify::DEFAULT_SCENARIO, "drill-flange.toml").unwrap()
}

/// The end effector's largest speed and its travel over a run (m/s, m), from the report's q.
fn tcp_motion(r: &Report) -> (f64, Vector3<f64>) {
    let panda = Panda::default();
    let p: Vec<Vector3<f64>> = r
        .time_series
        .iter()
        .map(|s| {
            panda
                .forward_kinematics(&Vector7::from(s.q))
                .tcp
                .translation
                .vector
        })
        .collect();
    let fastest = p
        .windows(2)
        .map(|w| (w[1] - w[0]).norm() / twin_model::CYCLE_S)
        .fold(0.0, f64::max);
    (fastest, p[p.len() - 1] - p[0])
}

#[test]
fn the_drill_is_identified_from_twenty_noisy_poses() {
    let s = drill_flange();
    let id = identify::run(&s, &identify::spread_poses(&s.start, 20)).unwrap();
    let (l, t) = (&id.identified.load, &id.truth);
    assert!((t.payload.mass - 1.839).abs() < 1e-12, "the thesis's drill");
    let mass_err = (l.payload.mass - t.payload.mass).abs() / t.payload.mass;
    assert!(mass_err < 0.01, "mass off by {:.3} %", 100.0 * mass_err);
    let com_err = (l.payload.com - t.payload.com).norm();
    assert!(
        com_err < 2e-3,
        "centre of mass off by {:.2} mm",
        com_err * 1e3
    );
    // the biases within the sensor's noise (its drift's standard deviation, 0.05 N and
    // 0.002 N m by default, is what an average of still readings cannot remove)
    let spec = s.sensor.as_ref().unwrap();
    assert!(
        (l.force_bias - t.force_bias).norm() < spec.force_drift_n,
        "{l:?}"
    );
    assert!(
        (l.torque_bias - t.torque_bias).norm() < spec.torque_drift_nm,
        "{l:?}"
    );
    assert!(id.identified.condition_number < twin_model::MAX_CONDITION);
    println!(
        "mass {:.4} kg ({:.3} %), centre of mass off by {:.3} mm, condition {:.2}",
        l.payload.mass,
        100.0 * mass_err,
        com_err * 1e3,
        id.identified.condition_number
    );
}

#[test]
fn poses_that_only_spin_the_last_joint_are_refused_naming_what_they_leave_out() {
    let s = drill_flange();
    // the flange pointing straight down (the Panda's ready pose), turned about its own axis:
    // gravity always along the sensor's z
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    let ready = [
        0.0,
        -FRAC_PI_4,
        0.0,
        -3.0 * FRAC_PI_4,
        0.0,
        FRAC_PI_2,
        FRAC_PI_4,
    ];
    let poses: Vec<[f64; 7]> = (0..10)
        .map(|k| {
            let mut q = ready;
            q[6] = -2.0 + 0.4 * k as f64;
            q
        })
        .collect();
    let e = identify::run(&s, &poses)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("do not excite every parameter"), "{e}");
    assert!(e.contains("mass") && e.contains("force bias z"), "{e}");
}

#[test]
fn compensated_the_untouched_arm_holds_still_and_uncompensated_it_sinks() {
    let s = drill_flange();
    let id = identify::run(&s, &identify::spread_poses(&s.start, 20)).unwrap();
    let mut held = s.clone();
    held.compensation = Some(twin_world::CompensationSpec::of(&id.identified.load));
    let r = twin_lab::ideal::run(&held, None, |_, _| {}).unwrap();
    assert_eq!(r.cycles, 10_000);
    let (fastest, travel) = tcp_motion(&r);
    assert!(fastest < 1e-3, "the untouched arm moved at {fastest} m/s");
    // uncompensated, the weight reads as a push down: the arm sinks
    let r = twin_lab::ideal::run(&s, None, |_, _| {}).unwrap();
    let (fastest_free, sink) = tcp_motion(&r);
    println!(
        "compensated: {:.2e} m/s at most, {:.2e} m moved; uncompensated: {:.3} m/s, sank {:.3} m",
        fastest,
        travel.norm(),
        fastest_free,
        -sink.z
    );
    assert!(
        sink.z < -0.1,
        "the uncompensated arm did not sink: {sink:?}"
    );
}

#[test]
fn the_thesis_paths_the_translational_admittance_keeps_the_orientation_the_full_one_turns() {
    let (c, _) = compare_guiding::compare(&[], compare_guiding::Rows::Thesis, |_, _| {}).unwrap();
    let run = |ctl: GuidingController| {
        c.rows
            .iter()
            .filter(move |r| r.controller == ctl)
            .collect::<Vec<_>>()
    };
    let trans = run(GuidingController::TranslationalAdmittance);
    let full = run(GuidingController::FullAdmittance);
    assert_eq!((trans.len(), full.len()), (3, 3));
    for (t, f) in trans.iter().zip(&full) {
        let rpy = |r: &compare_guiding::GuidingRow| {
            [
                r.mean_roll_error_deg,
                r.mean_pitch_error_deg,
                r.mean_yaw_error_deg,
            ]
            .map(Option::unwrap)
        };
        assert!(
            rpy(t).iter().all(|e| *e < 0.5),
            "{}: {:?}",
            t.scenario,
            rpy(t)
        );
        // the grip below the flange puts a moment on the handle that the full admittance
        // turns into rotation
        let (rt, rf) = (rpy(t), rpy(f));
        assert!(
            rf[0] + rf[1] > 10.0 * (rt[0] + rt[1]) && rf[0] > 0.2,
            "{}: {rf:?}",
            f.scenario
        );
        for r in [t, f] {
            assert_eq!(r.limit_violations, Some(0), "{}", r.scenario);
            // the hand target followed within 5 mm
            assert!(
                r.max_tracking_error_m.unwrap() < 5e-3,
                "{}: {:?}",
                r.scenario,
                r.max_tracking_error_m
            );
            assert!(
                (r.mean_speed_m_s.unwrap() - 0.1).abs() < 0.01,
                "{:?}",
                r.mean_speed_m_s
            );
        }
    }
    // the torque-interface controllers ran on the dynamic plant, within every bound (a
    // torque or rate beyond the robot's would be a reflex, counted as a violation), and the
    // thesis's ranking of the effort holds on every path: admittance least, the helping
    // controller next, translational impedance most (section 2.8)
    let imp = run(GuidingController::TranslationalImpedance);
    let help = run(GuidingController::Helping);
    assert_eq!((imp.len(), help.len()), (3, 3));
    for ((t, i), h) in trans.iter().zip(&imp).zip(&help) {
        for r in [i, h] {
            assert_eq!(r.note, None);
            assert_eq!(
                r.limit_violations,
                Some(0),
                "{} {:?}",
                r.scenario,
                r.controller
            );
        }
        let force = |r: &compare_guiding::GuidingRow| r.mean_force_n.unwrap();
        println!(
            "{}: mean force admittance {:.3}, helping {:.3}, impedance {:.3} N",
            t.scenario,
            force(t),
            force(h),
            force(i)
        );
        assert!(force(t) < force(h) && force(h) < force(i), "{}", t.scenario);
    }
}

#[test]
fn a_bystander_is_avoided_while_the_operators_guiding_arm_stops_nothing() {
    let path = data("scenarios/guide-circle-yz-bystander.toml");
    let (c, reports) =
        compare_guiding::compare(&[path.into()], compare_guiding::Rows::Thesis, |_, _| {}).unwrap();
    let alone = twin_lab::ideal::run(
        &Scenario::from_file(data("scenarios/guide-circle-yz.toml")).unwrap(),
        None,
        |_, _| {},
    )
    .unwrap();
    for (row, r) in c.rows.iter().zip(&reports) {
        assert_eq!(r.limit_violations, 0, "{:?}", row.controller);
        let h = r.human.as_ref().unwrap();
        assert_eq!(h.people, 2);
        // no protective stop: the operator's hands and forearms touch the handle by design
        let stops = r.time_series.iter().filter(|s| s.ssm_scale == 0.0).count();
        assert_eq!(
            stops, 0,
            "{:?}: {stops} cycles in a protective stop",
            row.controller
        );
        // the torque schemes have no speed and separation monitoring (it scales the
        // velocity interface's twist): the null space alone keeps them from the bystander
        if matches!(
            row.controller,
            GuidingController::TranslationalImpedance | GuidingController::Helping
        ) {
            assert!(h.min_distance_m > 0.05, "{:?}: {h:?}", row.controller);
            continue;
        }
        // the bystander is acted on: SSM slows the arm for them, which it never does for
        // the operator alone
        let slowed = r.time_series.iter().filter(|s| s.ssm_scale < 0.99).count();
        assert!(slowed > 100, "{:?}: slowed {slowed} cycles", row.controller);
        assert!(h.min_distance_m > 0.1, "{h:?}");
    }
    assert!(alone.time_series.iter().all(|s| s.ssm_scale == 1.0));
}
