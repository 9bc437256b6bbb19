//! The human-distance cost: its gradient against central finite differences of w(q) on random
//! poses and people, its clearance the exact smallest distance, and NSBM with it moving the
//! arm away from a person while the end effector holds still.

use controller::{
    ControlCycle, Controller, ControllerConfig, Cost, CycleInput, HumanDistance, Method,
    PeopleFrame, ScenarioController, TaskInput,
};
use nalgebra::Vector3;
use proptest::prelude::*;
use twin_model::{Panda, Vector6, Vector7, Q_START};
use twin_types::{BodyCapsule, Segment};

/// A person-sized bundle of capsules around `c`, leaning by `tilt`.
fn person(c: Vector3<f64>, tilt: Vector3<f64>) -> Vec<BodyCapsule> {
    (0..17u8)
        .map(|k| {
            let a = c + tilt * (k as f64 / 17.0) + Vector3::new(0.0, 0.0, 0.1 * k as f64 - 0.8);
            let b = a + Vector3::new(0.05, 0.1, 0.2);
            BodyCapsule {
                segment: Segment::EVERY[k as usize],
                a: a.into(),
                b: b.into(),
                radius: 0.04 + 0.005 * k as f64,
            }
        })
        .collect()
}

/// NSBM on the drill task (the tool's spin free, a 2-D null space), the end effector moving at
/// 5 cm/s along y, the human cost with the activation from `on` to `off` (m).
fn drill_scenario(on: f64, off: f64) -> twin_world::Scenario {
    let text = format!(
        r#"
        name = "drill"
        duration_s = 2.0
        start = [0.1, -0.7854, 0.0, -2.3562, 0.0, 2.0071, 0.0]
        method = {{ kind = "nsbm" }}
        task = {{ rows = [true, true, true, true, true, false], frame = "tool" }}
        ee_command = {{ kind = "twist", twist = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0] }}
        cost = {{ kind = "human_distance" }}
        activation = {{ on = {on}, off = {off} }}
    "#
    );
    twin_world::Scenario::from_toml_str(&text, "drill.toml").unwrap()
}

fn joint_q() -> impl Strategy<Value = Vector7> {
    let l = twin_model::JointLimits::panda();
    let ranges: Vec<_> = (0..7)
        .map(|i| (l.q_min[i] + 0.2)..(l.q_max[i] - 0.2))
        .collect();
    ranges.prop_map(Vector7::from_iterator)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn the_gradient_matches_central_differences(
        q in joint_q(),
        c in prop::array::uniform3(-0.8f64..0.8),
        tilt in prop::array::uniform3(-0.3f64..0.3),
        sharpness in 5.0f64..80.0,
    ) {
        let panda = Panda::default();
        let mut cost = HumanDistance::default();
        cost.sharpness = sharpness;
        cost.cutoff = 100.0; // every pair, so the set is the same around q
        cost.push_person(&person(Vector3::from(c), Vector3::from(tilt))).expect("the person fits");
        let w = |q: &Vector7| cost.evaluate(&panda, &panda.forward_kinematics(q), q);
        let e = w(&q);
        let h = 1e-6;
        for j in 0..7 {
            let (mut qp, mut qm) = (q, q);
            qp[j] += h;
            qm[j] -= h;
            let fd = (w(&qp).value - w(&qm).value) / (2.0 * h);
            prop_assert!((fd - e.gradient[j]).abs() < 1e-5 * (1.0 + fd.abs()),
                "joint {j}: fd {fd} vs {}", e.gradient[j]);
        }
        // the soft minimum lies between the minimum and the minimum less ln(N) / beta
        let n: f64 = 10.0 * 17.0;
        prop_assert!(-e.value <= e.clearance + 1e-12);
        prop_assert!(-e.value >= e.clearance - n.ln() / sharpness - 1e-12);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The closest pair, found with the per-person and per-capsule sphere cull, is the
    /// brute-force minimum over every robot capsule and every body capsule of three people.
    #[test]
    fn the_culled_closest_pair_is_the_brute_force_minimum(
        q in joint_q(),
        centres in prop::array::uniform3(prop::array::uniform3(-1.5f64..1.5)),
    ) {
        let panda = Panda::default();
        let kin = panda.forward_kinematics(&q);
        let mut cost = HumanDistance::default();
        let mut all = Vec::new();
        for c in centres {
            let p = person(Vector3::from(c), Vector3::new(0.1, -0.1, 0.0));
            cost.push_person(&p).expect("the person fits");
            all.extend(p);
        }
        let mut robot = twin_model::RobotCapsules::panda();
        robot.update(&kin);
        let mut brute = f64::INFINITY;
        for rc in robot.world() {
            for c in &all {
                let body = twin_model::WorldCapsule {
                    a: Vector3::from(c.a),
                    b: Vector3::from(c.b),
                    radius: c.radius,
                };
                brute = brute.min(twin_model::capsule_distance(rc, &body).distance);
            }
        }
        let closest = cost.closest(&kin).unwrap();
        prop_assert!((closest.distance - brute).abs() < 1e-12, "{} vs {brute}", closest.distance);
        // and the cost's own pass finds the same pair, with the same cost
        let (eval, shared) = cost.evaluate_with_closest(&kin);
        prop_assert_eq!(shared, Some(closest));
        prop_assert_eq!(eval, cost.evaluate(&panda, &kin, &q));
    }
}

#[test]
fn the_clearance_is_the_smallest_distance_of_the_moving_links() {
    let panda = Panda::default();
    let q = Vector7::from(Q_START);
    let kin = panda.forward_kinematics(&q);
    let mut cost = HumanDistance::default();
    cost.push_person(&person(Vector3::new(0.5, 0.3, 0.6), Vector3::zeros()))
        .expect("the person fits");
    let e = cost.evaluate(&panda, &kin, &q);
    let closest = cost.closest(&kin).unwrap();
    // link 0 cannot move: the cost leaves it out, the closest pair does not
    if closest.link.moving_joints() > 0 {
        assert!((e.clearance - closest.distance).abs() < 1e-12);
    } else {
        assert!(e.clearance >= closest.distance);
    }
    // nobody near: no pull at all
    let mut far = HumanDistance::default();
    far.push_person(&person(Vector3::new(5.0, 5.0, 0.0), Vector3::zeros()))
        .expect("the person fits");
    let e = far.evaluate(&panda, &kin, &q);
    assert_eq!(e.gradient, Vector7::zeros());
    assert!(e.clearance > far.cutoff);
}

#[test]
fn nsbm_moves_the_arm_away_from_a_person_while_the_end_effector_holds() {
    let panda = Panda::default();
    let mut q0 = Vector7::from(Q_START);
    q0[0] = 0.1;
    let kin0 = panda.forward_kinematics(&q0);
    // a person standing close to the elbow (frame 4), on its -y side
    let elbow = kin0.frame(twin_model::Link::Link4).translation.vector;
    let mut body = person(elbow + Vector3::new(0.0, -0.3, 0.0), Vector3::zeros());
    for c in &mut body {
        c.a[1] = elbow.y - 0.25;
        c.b[1] = elbow.y - 0.25;
    }
    let mut cost = HumanDistance::default();
    cost.push_person(&body).expect("the person fits");
    let config = ControllerConfig {
        method: Method::Nsbm,
        ..ControllerConfig::default()
    };
    let mut ctl = Controller::new(config, panda.clone(), q0).unwrap();
    let d0 = cost.evaluate(&panda, &kin0, &q0).clearance;
    let mut q = q0;
    for _ in 0..1500 {
        let kin = panda.forward_kinematics(&q);
        let out = ctl.step(&TaskInput::new(&kin, &q, Vector6::zeros()), &cost);
        q += out.dq * twin_model::CYCLE_S;
    }
    let kin = panda.forward_kinematics(&q);
    let d1 = cost.evaluate(&panda, &kin, &q).clearance;
    assert!(d1 > d0 + 0.03, "clearance {d0} -> {d1}");
    let drift = (kin.tcp.translation.vector - kin0.tcp.translation.vector).norm();
    println!(
        "clearance {d0:.4} -> {d1:.4} m, end-effector drift {:.2} mm",
        drift * 1e3
    );
    // the hold is open loop here (a zero task twist, the null space exact to first order):
    // the drift is what 1.5 s of null-space motion at up to the velocity bounds integrates to
    assert!(drift < 2e-3, "end effector drifted {drift} m");
}

#[test]
fn a_stale_person_turns_the_activation_full_on_and_slows_the_task() {
    use controller::scenario::CAUTION_TASK_SCALE;
    let scenario = drill_scenario(0.15, 0.25);
    let mut ctl = ScenarioController::new(&scenario).unwrap();
    let mut people = ctl.people_frame();
    // a person well beyond the activation distance
    people
        .cost_mut()
        .push_person(&person(Vector3::new(1.2, 0.0, 0.6), Vector3::zeros()))
        .expect("the person fits");
    let q = Vector7::from(scenario.start);
    let fresh = cycle(&mut ctl, &q, 0.5, &people);
    assert_eq!(fresh.out.diagnostics.activation, 0.0);
    assert!((fresh.twist[1] - 0.05).abs() < 1e-15);
    // the same person, stale: as if close, and the task at a quarter of its speed
    people.caution = true;
    let stale = cycle(&mut ctl, &q, 0.5, &people);
    assert_eq!(stale.out.diagnostics.activation, 1.0);
    assert!((stale.twist[1] - 0.05 * CAUTION_TASK_SCALE).abs() < 1e-15);
    people.caution = false;
    assert_eq!(
        cycle(&mut ctl, &q, 0.5, &people).out.diagnostics.activation,
        0.0
    );
}

/// One cycle of `ctl` at `q` (at rest) and time `t`, with `people`.
fn cycle(ctl: &mut ScenarioController, q: &Vector7, t: f64, people: &PeopleFrame) -> ControlCycle {
    let kin = ctl.controller().panda().forward_kinematics(q);
    ctl.step(&CycleInput {
        kin: &kin,
        q,
        dq: &Vector7::zeros(),
        world: &twin_world::WorldFrame::empty(t),
        people,
    })
}

/// The null-space part of a cycle's command moves the closest robot point away from the person
/// at the rate the diagnostics report (the thesis's distance increase per period, Figure 3.14):
/// the closest distance's central difference along that motion.
#[test]
fn the_reported_null_distance_rate_is_the_closest_distances_derivative() {
    let scenario = drill_scenario(0.2, 0.4);
    let mut ctl = ScenarioController::new(&scenario).unwrap();
    let mut people = ctl.people_frame();
    let panda = Panda::default();
    let mut q = Vector7::from(scenario.start);
    let elbow = panda
        .forward_kinematics(&q)
        .frame(twin_model::Link::Link4)
        .translation
        .vector;
    people
        .cost_mut()
        .push_person(&person(
            elbow + Vector3::new(0.0, -0.35, 0.0),
            Vector3::zeros(),
        ))
        .expect("the person fits");
    let mut moving = 0;
    for k in 0..400 {
        let c = cycle(&mut ctl, &q, k as f64 * twin_model::CYCLE_S, &people);
        let null = c.out.dq - c.out.dq_task;
        if null.norm() > 1e-3 {
            moving += 1;
            let h = 1e-6;
            let d = |s: f64| {
                let qs = q + null * s;
                people
                    .cost()
                    .closest(&panda.forward_kinematics(&qs))
                    .unwrap()
                    .distance
            };
            let fd = (d(h) - d(-h)) / (2.0 * h);
            assert!(
                (fd - c.null_distance_rate_m_s).abs() <= 1e-6 + 1e-4 * fd.abs(),
                "cycle {k}: reported {} m/s, central difference {fd} m/s",
                c.null_distance_rate_m_s
            );
        }
        q += c.out.dq * twin_model::CYCLE_S;
    }
    assert!(moving > 100, "the null space moved in {moving} cycles");
    // and moving away is what it did
    let last = cycle(&mut ctl, &q, 0.4, &people);
    assert!(last.null_distance_rate_m_s > 0.0, "{last:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// NSBM is never worse than OGPM per step (the thesis, section 3.2): from the same pose and
    /// the same last command (a random motion), under the same bounds, NSBM's null motion improves the linearised
    /// human cost at least as much as OGPM's, since OGPM's command is one NSBM could choose.
    #[test]
    fn per_step_nsbm_improves_the_human_cost_at_least_as_much_as_ogpm(
        q in joint_q(),
        c in prop::array::uniform3(-0.6f64..0.6),
        tilt in prop::array::uniform3(-0.3f64..0.3),
        a in 0.0f64..0.3,
        b in -2.0f64..2.0,
    ) {
        use controller::CycleStatus;
        let panda = Panda::default();
        let mut cost = HumanDistance::default();
        cost.push_person(&person(Vector3::from(c) + Vector3::new(0.0, 0.0, 0.5), Vector3::from(tilt))).expect("the person fits");
        let kin = panda.forward_kinematics(&q);
        let eval = cost.evaluate(&panda, &kin, &q);
        // the drill: rotation about the tool's z free, a 2-D null space
        let task = twin_model::TaskSelection {
            rows: [true, true, true, true, true, false],
            frame: twin_model::TaskFrame::Tool,
        };
        // the arm already moving in the null space along OGPM's direction -N grad w (which OGPM
        // can go on along; any other motion it could not follow in one cycle)
        let basis = twin_model::TaskJacobian::new(&kin, &task).null_space_basis();
        let b2 = basis.columns.columns(0, 2);
        let p = -(b2 * (b2.transpose() * eval.gradient));
        prop_assume!(p.norm() > 1e-9);
        let p = p / p.norm();
        let (dq, ddq) = (p * a, p * b);
        let config = |method| ControllerConfig {
            method,
            task,
            // fully on wherever the person is
            activation: controller::Activation { on: 5.0, off: 6.0, speed: 0.2 },
            ..ControllerConfig::default()
        };
        let gain = |method| {
            let mut ctl = Controller::new(config(method), panda.clone(), q).unwrap();
            // both arms already moving, the same way
            ctl.reset(twin_model::MotionState { q, dq, ddq });
            let kin = panda.forward_kinematics(&q);
        let out = ctl.step(&TaskInput::new(&kin, &q, Vector6::zeros()), &cost);
            // -grad w . dq_null: how fast the null motion lowers the cost
            (out.diagnostics.status, -eval.gradient.dot(&(out.dq - out.dq_task)))
        };
        let (so, go) = gain(Method::Ogpm);
        let (sn, gn) = gain(Method::Nsbm);
        prop_assume!(so == CycleStatus::Optimal && sn == CycleStatus::Optimal);
        prop_assert!(go >= -1e-12, "OGPM made the cost worse: {go}");
        prop_assert!(gn >= go - 1e-9 * (1.0 + go.abs()), "NSBM {gn} < OGPM {go}");
    }
}
