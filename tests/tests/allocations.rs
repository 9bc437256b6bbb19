//! The 1 kHz path allocates nothing in the pure cores (the controller, the twin's robot loop,
//! the report, the people's motion prediction), counted by a global allocator over 1000 cycles after warm-up; and how many
//! allocations remain per cycle in the zenoh shells of a lockstep run on a shared session.
//!
//! One test in this binary, so no other test's allocations are counted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use controller::{wire, ScenarioController};
use twin_sim::Twin;
use twin_world::Scenario;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn shipped(name: &str) -> Scenario {
    let path = format!(
        "{}/../data/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    Scenario::from_file(&path).unwrap()
}

/// Allocations of `cycles` cycles of the pure loop, after `warmup` cycles.
fn pure_loop_allocations(scenario: &Scenario, warmup: usize, cycles: usize) -> u64 {
    pure_loop_with_people(scenario, &[], warmup, cycles)
}

/// The same with `bodies` arriving as the one tracked person's messages (a new frame every
/// 33 cycles, as a 30 Hz tracker's), taken and refilled into the cost every cycle through the
/// controller's `TrackedPeople`, as the controller node and the ideal runner do.
fn pure_loop_with_people(
    scenario: &Scenario,
    bodies: &[twin_protocol::BodyCapsules],
    warmup: usize,
    cycles: usize,
) -> u64 {
    let mut ctl = ScenarioController::new(scenario).unwrap();
    let mut twin = Twin::new(scenario, true, Some(warmup + cycles)).unwrap();
    let mut people = controller::TrackedPeople::new(&[]);
    let mut frame = ctl.people_frame();
    let method = scenario.method;
    let mut counted = 0;
    for k in 0..warmup + cycles {
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let t = twin.time_s();
        if k % 33 == 0 {
            if let Some(b) = bodies.get(k / 33) {
                people.update(b);
            }
        }
        let status = people.fill(&mut frame, 0.1, |b| t - b.time_s);
        let s = *twin.robot().state();
        let cycle = ctl.step(&controller::CycleInput {
            kin: twin.kinematics(),
            q: &s.q,
            dq: &s.dq,
            world: twin.world(),
            people: &frame,
        });
        let mut d = wire::to_wire(
            k as u64,
            twin_protocol::Stamp::default(),
            &method,
            &cycle,
            1.0,
        );
        people.diagnose(&status, &mut d);
        twin.step(Some(&cycle.out.dq), Some(&d), 1.0);
        let _message = twin.state_message(
            k as u64,
            twin_protocol::Stamp::from_clock_s(twin.time_s()),
            twin_protocol::Stepping::Lockstep,
            k as u64,
        );
        if k >= warmup {
            counted += ALLOCATIONS.load(Ordering::Relaxed) - before;
        }
    }
    assert!(twin.started());
    counted
}

/// The same for a torque scheme: the controller's torques (its model's terms, the null space
/// with the person in the cost, the guards) on the dynamic plant's torque motion.
fn torque_loop_with_people(
    scenario: &Scenario,
    bodies: &[twin_protocol::BodyCapsules],
    warmup: usize,
    cycles: usize,
) -> u64 {
    let mut ctl = ScenarioController::new(scenario).unwrap();
    let mut twin = Twin::new(scenario, true, Some(warmup + cycles)).unwrap();
    let load = *ctl.torque().expect("a torque scheme").load();
    twin.start_torque(load, twin_sim::torque::CollisionThresholds::GUIDING)
        .unwrap();
    let mut people = controller::TrackedPeople::new(&[]);
    let mut frame = ctl.people_frame();
    let method = scenario.method;
    let mut counted = 0;
    for k in 0..warmup + cycles {
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let t = twin.time_s();
        if k % 33 == 0 {
            if let Some(b) = bodies.get(k / 33) {
                people.update(b);
            }
        }
        let status = people.fill(&mut frame, 0.1, |b| t - b.time_s);
        let m = twin.measured();
        let cycle = ctl
            .torque_step(&controller::CycleInput {
                kin: twin.kinematics(),
                q: &m.q,
                dq: &m.dq,
                world: twin.world(),
                people: &frame,
            })
            .unwrap();
        let mut d = wire::torque_to_wire(
            k as u64,
            twin_protocol::Stamp::default(),
            &method,
            &ctl.idle_cycle(),
            &cycle,
            &m.dq,
            1.0,
        );
        people.diagnose(&status, &mut d);
        twin.step(Some(&cycle.tau), Some(&d), 1.0);
        let _torques = twin.torques();
        if k >= warmup {
            counted += ALLOCATIONS.load(Ordering::Relaxed) - before;
        }
    }
    assert!(twin.started() && twin.torque_controlled());
    counted
}

#[test]
fn the_pure_cores_allocate_nothing_per_cycle_and_the_shells_little() {
    // the plane case (1-D null space, exact solver), the welding case (2-D, exact polygon)
    // and the welding case with clarabel for every size, and admittance
    for name in [
        "plane-nsbm",
        "welding-nsbm",
        "plane-ogpm",
        "welding-ogpm",
        "admittance-translational",
    ] {
        let n = pure_loop_allocations(&shipped(name), 200, 1000);
        assert_eq!(n, 0, "{name}: {n} allocations in 1000 cycles");
    }
    // the human-aware path: a person beside the arm following its circle, the human-distance
    // cost, the closest pair, SSM and the closed loop, all without allocating
    let rec = twin_lab::load_person(
        &std::path::Path::new(&format!(
            "{}/../data/humans/test_mocapbank.suit.mcap",
            env!("CARGO_MANIFEST_DIR")
        ))
        .into(),
    )
    .unwrap();
    // where the scenario puts them: pairs within the cost's cut-off, activation full on
    let placement = human_tracker::Placement {
        at: [0.75, 0.0, -0.75],
        yaw_deg: 180.0,
    };
    let mut replay = human_tracker::Replay::new(rec, &placement, true).unwrap();
    let bodies: Vec<_> = (0..40)
        .map(|f| {
            let mut body = human_tracker::Replay::message("person1");
            let t = 3.0 + f as f64 / 30.0;
            let due = replay.due(t).unwrap();
            replay.body_into(&due, &mut body);
            body.seq = f;
            body.time_s = f as f64 * 0.033;
            body.next_time_s = body.time_s + 0.033;
            body
        })
        .collect();
    let mut path = shipped("human-path-nsbm");
    path.people.clear();
    let n = pure_loop_with_people(&path, &bodies, 200, 1000);
    assert_eq!(n, 0, "human-path-nsbm: {n} allocations in 1000 cycles");
    // the same on the dynamic arm: the plant, its dynamics and the joint controller
    let mut dynamic = shipped("human-path-nsbm-dynamic");
    dynamic.people.clear();
    let n = pure_loop_with_people(&dynamic, &bodies, 200, 1000);
    assert_eq!(
        n, 0,
        "human-path-nsbm-dynamic: {n} allocations in 1000 cycles"
    );
    // a torque scheme with the person in its null space's cost
    let mut helping = shipped("guide-triangle-xy-helping");
    helping.people.clear();
    let n = torque_loop_with_people(&helping, &bodies, 200, 1000);
    assert_eq!(
        n, 0,
        "guide-triangle-xy-helping: {n} allocations in 1000 cycles"
    );

    // the people's motion predicted each frame: frames in, every point at a horizon out
    let mut motion = human_tracker::predict::Motion::default();
    let mut out = [[0.0; 3]; human_tracker::predict::POINTS];
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for (k, body) in bodies.iter().cycle().take(400).enumerate() {
        motion.push(k as f64 / 30.0, &body.capsules);
        for p in human_tracker::predict::Predictor::ALL {
            std::hint::black_box(motion.predict(p, 0.5, &mut out));
        }
    }
    let n = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(n, 0, "prediction: {n} allocations in 400 frames");

    // clarabel (null spaces above 2-D, or chosen) allocates inside its own `solve`, about
    // once a solve; our side of it (updates in place) allocates nothing
    let mut s = shipped("welding-nsbm");
    s.solver = twin_world::SolverChoice::Clarabel;
    let n = pure_loop_allocations(&s, 200, 1000);
    println!(
        "clarabel for every solve: {:.2} allocations per cycle",
        n as f64 / 1000.0
    );
    assert!(n <= 2000, "{n} allocations in 1000 clarabel cycles");

    // the same loop as zenoh nodes on one shared session, counted between cycles 100 and 1100
    let opts = twin::run::RunOptions {
        selection: twin_lab::Selection::file(format!(
            "{}/../data/scenarios/welding-nsbm.toml",
            env!("CARGO_MANIFEST_DIR")
        )),
        stepping: twin_protocol::Stepping::Lockstep,
        cycles: Some(1200),
        ..twin::run::RunOptions::default()
    };
    let marks = std::sync::Mutex::new((0u64, 0u64));
    let progress = |k: usize, _n: usize| {
        let now = ALLOCATIONS.load(Ordering::Relaxed);
        let mut m = marks.lock().unwrap();
        match k {
            100 => m.0 = now,
            1100 => m.1 = now,
            _ => {}
        }
    };
    let report = twin::run::run(&opts, progress, &AtomicBool::new(false)).unwrap();
    assert_eq!(report.report.cycles, 1200);
    let (a, b) = *marks.lock().unwrap();
    let per_cycle = (b - a) as f64 / 1000.0;
    println!(
        "zenoh shells (twin + controller, shared session): {per_cycle:.1} allocations per cycle"
    );
    // what zenoh does per put and per delivered sample; a regression guard, not a target
    assert!(per_cycle < 200.0, "{per_cycle} allocations per cycle");
}
