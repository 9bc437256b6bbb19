//! The human-distance cost and the NSBM cycle with tracked people, each timed per call (p50 /
//! p99 over many calls) side by side with a baseline in the same run, and printed as ratios:
//! - the cost and its gradient for 1 and 10 people (17 capsules each; ten in a workcell, 0.5 m
//!   to 2.3 m from the base, and ten crowding the arm, every pair within the cut-off) against
//!   the distances alone of the same pairs by parry's general GJK on capsule shapes (1 person);
//! - the NSBM cycle (kinematics, basis, cost, safe bounds, solve; the 5-D drill task) with
//!   1 and 10 people against the same cycle with the thesis's plane cost;
//! - the scenario controller's whole cycle on human-path-nsbm (that cycle, plus the tracking
//!   feedback, the closest pair for the diagnostics and speed and separation monitoring) with 1
//!   and 10 people (in a workcell, and crowding the arm), against the same scenario with nobody
//!   tracked;
//! - every robot-body pair's exact distance brute force (no cull), 1 person and 10 crowding: the
//!   floor the cost's culls are measured against.
//!
//! `cargo bench -p controller --bench human_cost`

use std::hint::black_box;
use std::time::Instant;

use controller::{Controller, ControllerConfig, Cost, HumanDistance, Method, PlaneDistance};
use nalgebra::Vector3;
use twin_model::{Panda, RobotCapsules, TaskSelection, Vector6, Vector7};
use twin_types::{BodyCapsule, Segment};
use twin_world::Percentiles;

/// Person `k`: with `crowded`, every person 0.45 m from the base (the worst case: every pair
/// within the cut-off); otherwise a workcell, person k at 0.5 + 0.2 k m.
fn person(k: usize, crowded: bool) -> Vec<BodyCapsule> {
    let angle = k as f64 * 0.6;
    let r = if crowded { 0.45 } else { 0.5 + 0.2 * k as f64 };
    let c = Vector3::new(r * angle.cos() + 0.2, r * angle.sin(), 0.0);
    (0..17u8)
        .map(|s| {
            let a = c + Vector3::new(0.0, 0.0, -0.7 + 0.09 * s as f64);
            BodyCapsule {
                segment: Segment::EVERY[s as usize],
                a: a.into(),
                b: (a + Vector3::new(0.05, 0.08, 0.15)).into(),
                radius: 0.05,
            }
        })
        .collect()
}

fn cost_with(people: usize, crowded: bool) -> HumanDistance {
    let mut c = HumanDistance::default();
    for k in 0..people {
        c.push_person(&person(k, crowded)).expect("the person fits");
    }
    c
}

fn time(n: usize, mut f: impl FnMut(usize)) -> Percentiles {
    let mut t = Vec::with_capacity(n);
    for k in 0..n {
        let s = Instant::now();
        f(k);
        t.push(s.elapsed().as_secs_f64() * 1e6);
    }
    Percentiles::of(&mut t)
}

fn main() {
    let panda = Panda::default();
    let mut q0 = Vector7::from(twin_model::Q_START);
    q0[0] = 0.1;
    let kin = panda.forward_kinematics(&q0);
    let n = 20_000;

    let one = cost_with(1, false);
    let ten = cost_with(10, false);
    let crowd = cost_with(10, true);
    let cost1 = time(n, |_| {
        black_box(one.evaluate(&panda, &kin, &q0));
    });
    let cost10 = time(n, |_| {
        black_box(ten.evaluate(&panda, &kin, &q0));
    });
    let cost_crowd = time(n / 4, |_| {
        black_box(crowd.evaluate(&panda, &kin, &q0));
    });
    // baseline: parry's GJK distance on capsule shapes, the same robot x body pairs, no gradient
    let mut robot = RobotCapsules::panda();
    robot.update(&kin);
    let to = |v: &[f64; 3]| parry3d_f64::math::Vector::new(v[0], v[1], v[2]);
    let shapes: Vec<_> = robot
        .world()
        .iter()
        .map(|c| {
            parry3d_f64::shape::Capsule::new(
                parry3d_f64::math::Vector::new(c.a.x, c.a.y, c.a.z),
                parry3d_f64::math::Vector::new(c.b.x, c.b.y, c.b.z),
                c.radius,
            )
        })
        .collect();
    let body: Vec<_> = person(0, false)
        .iter()
        .map(|c| parry3d_f64::shape::Capsule::new(to(&c.a), to(&c.b), c.radius))
        .collect();
    // baseline: every robot x body pair's exact distance, no cull (what the cost would cost
    // brute force, before its weights and gradient)
    let brute = |people: &[Vec<BodyCapsule>]| {
        let body: Vec<twin_model::WorldCapsule> = people
            .iter()
            .flatten()
            .map(|c| twin_model::WorldCapsule {
                a: c.a.into(),
                b: c.b.into(),
                radius: c.radius,
            })
            .collect();
        let robot = robot.world().to_vec();
        time(n / 4, move |_| {
            let mut m = f64::INFINITY;
            for r in &robot {
                for b in &body {
                    m = m.min(twin_model::capsule_distance(r, b).distance);
                }
            }
            black_box(m);
        })
    };
    let brute1 = brute(&[person(0, false)]);
    let brute_crowd = brute(&(0..10).map(|k| person(k, true)).collect::<Vec<_>>());
    let id = parry3d_f64::math::Pose::IDENTITY;
    let gjk1 = time(n / 10, |_| {
        let mut m = f64::INFINITY;
        for r in &shapes {
            for b in &body {
                m = m.min(
                    parry3d_f64::query::distance(&id, r, &id, b)
                        .unwrap()
                        .distance,
                );
            }
        }
        black_box(m);
    });

    let config = ControllerConfig {
        method: Method::Nsbm,
        task: TaskSelection::welding(),
        ..ControllerConfig::default()
    };
    let cycle = |cost: &dyn Cost| {
        let mut ctl = Controller::new(config.clone(), panda.clone(), q0).unwrap();
        let mut q = q0;
        time(5000, |_| {
            let kin = panda.forward_kinematics(&q);
            let out = ctl.step(
                &controller::TaskInput::new(&kin, &q, Vector6::zeros()),
                cost,
            );
            q += out.dq * 1e-3;
        })
    };
    let plane = cycle(&PlaneDistance::thesis(-0.3));
    let nsbm1 = cycle(&one);
    let nsbm10 = cycle(&ten);
    let nsbm_crowd = cycle(&crowd);

    // the whole scenario cycle: circle task, closed loop, closest pair, SSM
    let path = twin_world::Scenario::from_toml_str(
        include_str!("../../data/scenarios/human-path-nsbm.toml"),
        "human-path-nsbm",
    )
    .unwrap();
    let whole = |people: usize, crowded: bool| {
        let mut ctl = controller::ScenarioController::new(&path).unwrap();
        let mut frame = ctl.people_frame();
        for k in 0..people {
            frame
                .cost_mut()
                .push_person(&person(k, crowded))
                .expect("the person fits");
        }
        frame.set_speed(0.5);
        let mut q = Vector7::from(path.start);
        let dq = Vector7::zeros();
        time(5000, |k| {
            let world = twin_world::WorldFrame::empty(k as f64 * 1e-3);
            let kin = ctl.controller().panda().forward_kinematics(&q);
            let c = ctl.step(&controller::CycleInput {
                kin: &kin,
                q: &q,
                dq: &dq,
                world: &world,
                people: &frame,
            });
            q += c.out.dq * 1e-3;
        })
    };
    let whole0 = whole(0, false);
    let whole1 = whole(1, false);
    let whole10 = whole(10, false);
    let whole_crowd = whole(10, true);

    let row = |name: &str, p: &Percentiles| {
        println!("{name:<44} p50 {:>7.2} us  p99 {:>7.2} us", p.p50, p.p99);
    };
    println!(
        "human-distance cost ({} robot capsules x 17 per person)",
        robot.len()
    );
    row("cost + gradient, 1 person", &cost1);
    row("cost + gradient, 10 people in a workcell", &cost10);
    row("cost + gradient, 10 people crowding the arm", &cost_crowd);
    row("baseline: parry GJK distances, 1 person", &gjk1);
    row("baseline: every pair's distance, 1 person", &brute1);
    row("baseline: every pair's distance, 10 crowding", &brute_crowd);
    println!(
        "ratio GJK distances / our cost with gradient (1 person): {:.1}x",
        gjk1.p50 / cost1.p50
    );
    println!(
        "ratio our cost with gradient / every pair's distance brute force (p99): 1 person \
         {:.2}x, 10 crowding {:.2}x",
        cost1.p99 / brute1.p99,
        cost_crowd.p99 / brute_crowd.p99
    );
    let group = |title: &str, baseline: (&str, &Percentiles), rows: [(&str, &Percentiles); 2]| {
        println!("{title}");
        row(&format!("baseline: {}", baseline.0), baseline.1);
        for (name, p) in rows {
            row(name, p);
        }
        println!(
            "ratio to the baseline: {} {:.2}x, {} {:.2}x (p50)",
            rows[0].0,
            rows[0].1.p50 / baseline.1.p50,
            rows[1].0,
            rows[1].1.p50 / baseline.1.p50
        );
    };
    group(
        "NSBM cycle, 5-D drill task",
        ("thesis plane cost", &plane),
        [("1 person", &nsbm1), ("10 people in a workcell", &nsbm10)],
    );
    row("10 people crowding the arm (worst case)", &nsbm_crowd);
    group(
        "scenario cycle, human-path-nsbm (closed loop, closest pair, SSM)",
        ("nobody tracked", &whole0),
        [("1 person", &whole1), ("10 people in a workcell", &whole10)],
    );
    row("10 people crowding the arm (worst case)", &whole_crowd);
}
