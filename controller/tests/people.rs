//! The people the controller keeps away from: held in the order of their ids whatever order
//! their messages come in, a frame due at a cycle's time waited for, a person who left
//! dropped, and a person past the capacity never ignored: counted, and the arm stopped until
//! everyone is held.

use controller::{
    ControlCycle, CycleInput, HumanDistance, PeopleFrame, Readiness, ScenarioController,
    TrackedPeople, MAX_PEOPLE, MAX_TRACKED_CAPSULES,
};
use twin_model::Vector7;
use twin_types::{BodyCapsule, BodyCapsules, Segment, Stamp};

/// One cycle of `ctl` at rest at `q` and time `t`, with `people`.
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

/// Person `id` at `x` m in front of the base, frame `seq` of a 30 Hz tracker.
fn body(id: &str, x: f64, seq: u64) -> BodyCapsules {
    let t = seq as f64 / 30.0;
    BodyCapsules {
        seq,
        stamp: Stamp::default(),
        person: id.into(),
        time_s: t,
        recording_time_s: t,
        next_time_s: t + 1.0 / 30.0,
        measured_speed_m_s: None,
        capsules: (0..17u8)
            .map(|k| BodyCapsule {
                segment: Segment::EVERY[k as usize],
                a: [x, 0.05 * k as f64, -0.5 + 0.1 * k as f64],
                b: [
                    x + 0.02 * seq as f64,
                    0.05 * k as f64,
                    -0.4 + 0.1 * k as f64,
                ],
                radius: 0.05,
            })
            .collect(),
    }
}

fn drill() -> twin_world::Scenario {
    twin_world::Scenario::from_toml_str(
        r#"
        name = "drill"
        duration_s = 5.0
        start = [0.1, -0.7854, 0.0, -2.3562, 0.0, 2.0071, 0.0]
        method = { kind = "nsbm" }
        task = { rows = [true, true, true, true, true, false], frame = "tool" }
        ee_command = { kind = "twist", twist = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0] }
        cost = { kind = "human_distance" }
    "#,
        "drill.toml",
    )
    .unwrap()
}

#[test]
fn the_cost_holds_its_people_whole_or_not_at_all() {
    let mut cost = HumanDistance::default();
    for k in 0..MAX_PEOPLE {
        cost.push_person(&body(&format!("p{k}"), 1.0 + k as f64, 0).capsules)
            .expect("sixteen people of 17 segments fit");
    }
    assert_eq!(cost.parts().len(), MAX_TRACKED_CAPSULES);
    let e = cost.push_person(&body("p16", 3.0, 0).capsules).unwrap_err();
    assert_eq!((e.held_people, e.capsules), (MAX_PEOPLE, 17));
    assert!(e.to_string().contains("16 people"), "{e}");
    // nothing of the seventeenth was added
    assert_eq!(cost.parts().len(), MAX_TRACKED_CAPSULES);
    assert_eq!(cost.people_held(), MAX_PEOPLE);
}

#[test]
fn people_are_held_in_id_order_whatever_order_they_arrive_in() {
    let (mut a, mut b) = (TrackedPeople::default(), TrackedPeople::default());
    for (id, x) in [("bob", 0.8), ("alice", 1.1), ("carol", 0.9)] {
        a.update(&body(id, x, 0));
    }
    for (id, x) in [("carol", 0.9), ("alice", 1.1), ("bob", 0.8)] {
        b.update(&body(id, x, 0));
    }
    let ids = |p: &TrackedPeople| {
        p.people()
            .iter()
            .map(|p| p.body.person.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(ids(&a), ["alice", "bob", "carol"]);
    assert_eq!(ids(&a), ids(&b));
    let (mut fa, mut fb) = (
        PeopleFrame::of_scenario(&drill()),
        PeopleFrame::of_scenario(&drill()),
    );
    a.fill(&mut fa, 0.1, |_| 0.0);
    b.fill(&mut fb, 0.1, |_| 0.0);
    assert_eq!(fa.cost().parts(), fb.cost().parts());
    // a repeated frame (a tracker repeating itself for a late controller) changes nothing
    let frames = a.frames();
    a.update(&body("bob", 0.8, 0));
    assert_eq!(a.frames(), frames);
    // the next frame gives the speed between the two
    a.update(&body("bob", 0.8, 1));
    let bob = &a.people()[1];
    assert!(
        (bob.speed_m_s - 0.02 * 30.0).abs() < 1e-9,
        "{}",
        bob.speed_m_s
    );
}

#[test]
fn a_frame_due_is_waited_for_and_a_scenario_person_before_they_first_publish() {
    let mut p = TrackedPeople::new(&["alice".to_string()]);
    // nobody seen: alice may be anywhere
    assert_eq!(p.readiness(0.0), Readiness::Waiting);
    let mut frame = PeopleFrame::of_scenario(&drill());
    assert_eq!(
        p.fill(&mut frame, 0.1, |_| 0.0).stale,
        1,
        "the unseen count as stale"
    );
    p.update(&body("alice", 1.0, 0));
    assert_eq!(p.readiness(0.0), Readiness::Ready);
    assert_eq!(p.readiness(0.02), Readiness::Ready);
    // frame 1 is due at 1/30 s: a state of that time waits for it
    assert_eq!(p.readiness(1.0 / 30.0), Readiness::Waiting);
    p.update(&body("alice", 1.0, 1));
    assert_eq!(p.readiness(1.0 / 30.0), Readiness::Ready);
    // a tracker that stops: given up after the wait, no longer waited for, aging into stale
    assert_eq!(p.readiness(0.07), Readiness::Waiting);
    assert_eq!(p.give_up(0.07), 1);
    assert_eq!(p.readiness(0.5), Readiness::Ready);
    let s = p.fill(&mut frame, 0.1, |b| 0.5 - b.time_s);
    assert_eq!((s.tracked, s.stale), (1, 1));
    // until they publish again, when the wait holds again
    p.update(&body("alice", 1.0, 15));
    assert_eq!(p.readiness(16.0 / 30.0), Readiness::Waiting);
    // a person who leaves is no longer tracked, nor expected
    let mut left = body("alice", 1.0, 16);
    left.capsules.clear();
    p.update(&left);
    assert!(p.people().is_empty());
    assert_eq!(p.missing(), 0);
    assert_eq!(p.readiness(100.0), Readiness::Ready);
}

#[test]
fn a_person_the_cost_cannot_hold_stops_the_arm_until_everyone_is_held() {
    let scenario = drill();
    let mut ctl = ScenarioController::new(&scenario).unwrap();
    let mut people = TrackedPeople::default();
    let mut frame = ctl.people_frame();
    // seventeen people, far from the arm (2 m and more): nothing to avoid but the count
    for k in 0..17 {
        people.update(&body(&format!("p{k:02}"), 2.0 + 0.1 * k as f64, 0));
    }
    let q = Vector7::from(scenario.start);
    let t = |k: usize| k as f64 * twin_model::CYCLE_S;
    let mut dq_max: f64 = 0.0;
    for k in 0..500 {
        let s = people.fill(&mut frame, 0.1, |_| 0.0);
        assert_eq!((s.tracked, s.over_capacity), (17, 1));
        assert!(frame.unheld);
        let c = cycle(&mut ctl, &q, t(k), &frame);
        dq_max = dq_max.max(c.out.dq.amax());
    }
    assert!(ctl.unheld());
    assert_eq!(
        dq_max, 0.0,
        "an arm at rest stays at rest while someone is not held"
    );
    // one leaves: everyone is held again and the task comes back (ramped, within the bounds)
    let mut left = body("p05", 0.0, 1);
    left.capsules.clear();
    people.update(&left);
    let mut last = 0.0;
    for k in 500..1500 {
        let s = people.fill(&mut frame, 0.1, |_| 0.0);
        assert_eq!(s.over_capacity, 0);
        last = cycle(&mut ctl, &q, t(k), &frame).twist[1];
    }
    assert!(!ctl.unheld());
    assert!(
        (last - 0.05).abs() < 1e-12,
        "the task is back at full speed: {last}"
    );
}

/// A person unseen for t seconds may be anywhere within v_h t of where they were: their
/// capsules grow by 1.6 m/s (ISO 13855, or the scenario's fixed SSM speed) times the time past
/// the 0.1 s the stale threshold budgets, and are back to their size once seen again.
#[test]
fn a_person_unseen_grows_by_where_they_may_have_walked() {
    use controller::people::{unseen_growth_m, UNSEEN_SPEED_M_S};
    assert_eq!(unseen_growth_m(0.05, 0.1, 1.6), 0.0, "fresh: unchanged");
    assert!((unseen_growth_m(1.1, 0.1, 1.6) - 1.6).abs() < 1e-12);
    assert_eq!(unseen_growth_m(f64::NAN, 0.1, 1.6), 0.0);
    let mut people = TrackedPeople::default();
    people.update(&body("bob", 0.8, 0));
    let mut frame = PeopleFrame::of_scenario(&drill());
    assert_eq!(frame.unseen_speed_m_s(), UNSEEN_SPEED_M_S);
    let radii = |f: &PeopleFrame| {
        f.cost()
            .parts()
            .iter()
            .map(|p| p.capsule.radius)
            .collect::<Vec<_>>()
    };
    people.fill(&mut frame, 0.1, |_| 0.02);
    assert!(
        radii(&frame).iter().all(|r| *r == 0.05),
        "tracked: as measured"
    );
    let status = people.fill(&mut frame, 0.1, |_| 0.6);
    assert_eq!(status.stale, 1);
    assert!(
        radii(&frame).iter().all(|r| (r - 0.85).abs() < 1e-12),
        "{:?}",
        radii(&frame)
    );
    assert!(frame
        .cost()
        .parts()
        .iter()
        .all(|p| (p.grown_m - 0.8).abs() < 1e-12));
    // a scenario that fixes SSM's human speed grows its people at that speed
    let mut sc = drill();
    sc.ssm = Some(twin_world::SsmSpec {
        human_speed_m_s: Some(0.5),
        ..twin_world::SsmSpec::default()
    });
    let mut slow = PeopleFrame::of_scenario(&sc);
    assert_eq!(slow.unseen_speed_m_s(), 0.5);
    people.fill(&mut slow, 0.1, |_| 0.6);
    assert!(radii(&slow).iter().all(|r| (r - 0.3).abs() < 1e-12));
    // seen again: back to size
    people.update(&body("bob", 0.8, 1));
    people.fill(&mut frame, 0.1, |_| 0.0);
    assert!(radii(&frame).iter().all(|r| *r == 0.05));
}

/// A tracker that measures its person's speed (a live suit's segment velocities) is taken at
/// its word; one that does not is differenced between its last two frames.
#[test]
fn a_measured_speed_is_used_and_otherwise_the_frames_are_differenced() {
    let mut p = TrackedPeople::default();
    p.update(&body("alice", 1.0, 0));
    p.update(&body("alice", 1.0, 1));
    // the body's far end moves 0.02 m a frame at 30 Hz: 0.6 m/s, differenced
    let differenced = p.people()[0].speed_m_s;
    assert!((differenced - 0.6).abs() < 1e-9, "{differenced}");
    let mut measured = body("alice", 1.0, 2);
    measured.measured_speed_m_s = Some(1.25);
    p.update(&measured);
    assert_eq!(p.people()[0].speed_m_s, 1.25);
    let mut first = body("bob", 0.9, 0);
    first.measured_speed_m_s = Some(0.4);
    p.update(&first);
    let bob = p.people().iter().find(|x| x.body.person == "bob").unwrap();
    assert_eq!(bob.speed_m_s, 0.4, "a first frame's measured speed");
}
