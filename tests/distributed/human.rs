//! The human tracker as the run's third node: its body capsules reach the controller at the
//! recording's rate (30 Hz for the shipped capture), measured from the controller's own
//! diagnostics, in one process and with every node its own process.

use super::*;

fn humans(file: &str) -> String {
    format!("{}/../../data/humans/{file}", env!("CARGO_MANIFEST_DIR"))
}

fn assert_recording_rate(r: &RunReport, min_frames: u64) {
    let h = r
        .report
        .human
        .as_ref()
        .expect("body capsules reached the controller");
    assert_eq!(h.people, 1);
    assert!(h.frames >= min_frames, "{h:?}");
    assert!((h.rate_hz - 30.0).abs() < 0.5, "{h:?}");
    // never older than a frame period and a little
    assert!(h.max_age_s < 0.1, "{h:?}");
}

#[test]
fn a_person_reaches_the_controller_at_the_recording_rate_in_one_process() {
    let suit = humans("test_mocapbank.suit.mcap");
    let r = twin_report(
        "human-shared.json",
        RunArgs {
            lockstep: true,
            cycles: Some(6000),
            human: vec![suit.into()],
            human_at: vec!["1.0,0.2,-0.75,180".into()],
            ..defaults()
        },
    );
    // 6 s of twin time at 30 Hz
    assert_recording_rate(&r, 175);
    assert_eq!(r.setting, Setting::Shared);
}

#[test]
fn two_people_are_two_trackers_on_one_key_space() {
    let (suit, bvh) = (
        humans("test_mocapbank.suit.mcap"),
        humans("test_mocapbank.bvh"),
    );
    let r = twin_report(
        "human-two.json",
        RunArgs {
            lockstep: true,
            cycles: Some(4000),
            human: vec![suit.into(), bvh.into()],
            human_at: vec!["1.0,0.5,-0.75".into(), "0.0,-1.0,-0.75,90".into()],
            ..defaults()
        },
    );
    let h = r.report.human.clone().expect("bodies arrived");
    assert_eq!(h.people, 2);
    assert!((h.rate_hz - 60.0).abs() < 1.0, "{h:?}");
}

#[test]
fn a_person_reaches_the_controller_at_the_recording_rate_across_processes() {
    // the BVH, imported on the fly by the tracker's own process
    let bvh = humans("test_mocapbank.bvh");
    let r = twin_report(
        "human-split.json",
        RunArgs {
            lockstep: true,
            split: true,
            cycles: Some(8000),
            human: vec![bvh.into()],
            ..defaults()
        },
    );
    assert_eq!(r.setting, Setting::Split);
    // the tracker's process may join a little after the twin starts
    assert_recording_rate(&r, 60);
}

#[test]
fn a_person_in_real_time_arrives_at_the_recording_rate() {
    let _turn = real_time_turn();
    let suit = humans("test_mocapbank.suit.mcap");
    let r = twin_report(
        "human-rt.json",
        RunArgs {
            cycles: Some(2500),
            human: vec![suit.into()],
            ..defaults()
        },
    );
    let h = r.report.human.clone().expect("bodies arrived");
    // the tracker keeps the wall clock: it publishes each frame when it is due, never ahead
    // of the recording, and skips the frames a stalled machine made it miss (so only the
    // upper bound is the recording's rate; the lower one only says it kept publishing). The
    // report's rate is per second of twin time, which lags the wall when the twin is late.
    let per_wall_s = h.frames as f64 / r.wall_time_s;
    assert!(h.frames >= 30, "{h:?}");
    assert!(
        per_wall_s <= 30.0 * 1.05 + 2.0 / r.wall_time_s,
        "{per_wall_s} Hz, {h:?}, {} s",
        r.wall_time_s
    );
}

#[test]
fn people_flags_must_pair_up() {
    let place_only = RunArgs {
        human_at: vec!["1,0,0".into()],
        cycles: Some(10),
        ..defaults()
    };
    let out = Command::new(TWIN).args(place_only.argv()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("each place needs its person"));
    let missing = RunArgs {
        human: vec!["nowhere.mcap".into()],
        cycles: Some(10),
        ..defaults()
    };
    let out = Command::new(TWIN).args(missing.argv()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("person `person1`") && err.contains("nowhere.mcap"),
        "{err}"
    );
}

#[test]
fn twin_human_tracker_is_the_human_tracker() {
    let info = human_tracker::cli::Command::Info {
        file: humans("test_mocapbank.suit.mcap").into(),
        json: true,
        import: human_tracker::cli::ImportArgs::default(),
    };
    let out = Command::new(TWIN).args(info.argv()).output().unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["frames"], 455);
    assert_eq!(v["rate_hz"].as_f64().unwrap().round(), 30.0);
}

#[test]
fn a_tracker_without_a_place_takes_its_place_from_the_twins_scenario() {
    let scenario = tmp("people.toml");
    let text = std::fs::read_to_string(format!(
        "{}/../../data/scenarios/plane-nsbm.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let place = human_tracker::Placement {
        at: [0.7, -0.4, -0.75],
        yaw_deg: 90.0,
    };
    std::fs::write(
        &scenario,
        format!("{text}\n[[people]]\nid = \"alice\"\nat = [0.7, -0.4, -0.75]\nyaw_deg = 90.0\n"),
    )
    .unwrap();
    let sim_ep = free_loopback_endpoint().unwrap();
    let sim = SimArgs {
        zenoh: listen_on(&sim_ep),
        scenario: Some(scenario),
        lockstep: true,
        quiet: true,
        wait_s: 60.0,
        ..defaults()
    };
    let _sim = spawn(sim.argv());
    // the test's own session listens; the tracker connects to it and to the twin
    let ep = free_loopback_endpoint().unwrap();
    let session = open(config_with(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let got: std::sync::Arc<std::sync::Mutex<Vec<twin_protocol::BodyCapsules>>> =
        Default::default();
    let g2 = got.clone();
    let _sub = twin_bus::on_key::<twin_protocol::BodyCapsules>(
        &session,
        Prefix::default().people_key_expr(),
        move |m, _| g2.lock().unwrap().push(m.unwrap()),
    )
    .unwrap();
    let suit = humans("test_mocapbank.suit.mcap");
    let replay = ReplayArgs {
        zenoh: ZenohArgs {
            connect: vec![sim_ep.clone(), ep.clone()],
            ..defaults()
        },
        person: "alice".into(),
        max_frames: Some(3),
        wait_s: 30.0,
        ..tracker(&suit)
    };
    let out = Command::new(TWIN).args(replay.argv()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("at [0.7, -0.4, -0.75] yaw 90 deg"), "{err}");
    std::thread::sleep(Duration::from_millis(300));
    let got = got.lock().unwrap();
    assert_eq!(got.len(), 3, "{err}");
    // the capsules are the recording's at the scenario's place
    let rec = human_tracker::suit_file::read_file(&suit).unwrap();
    let mut replay = human_tracker::Replay::new(rec, &place, false).unwrap();
    let mut want = human_tracker::Replay::message("alice");
    replay.body_into(&replay.due(0.0).unwrap(), &mut want);
    assert_eq!(got[0].person, "alice");
    for (a, b) in got[0].capsules.iter().zip(&want.capsules) {
        assert_eq!(a, b);
    }
}

#[test]
fn nsbm_with_the_human_cost_keeps_the_person_farther_than_no_cost() {
    let nsbm_file = format!(
        "{}/../../data/scenarios/human-hold-nsbm.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let nsbm = RunArgs {
        cycles: Some(14000),
        ..lockstep_run(&nsbm_file)
    };
    // the same scenario with the null space idle: `--method` replaces the file's
    let none = RunArgs {
        method: Some(twin_world::Method::None),
        ..nsbm.clone()
    };
    let nsbm = twin_report("human-nsbm.json", nsbm);
    let none = twin_report("human-none.json", none);
    assert_eq!(none.report.method, twin_protocol::MethodKind::None);
    assert_eq!(nsbm.report.method, twin_protocol::MethodKind::Nsbm);
    let (a, b) = (nsbm.report.human.unwrap(), none.report.human.unwrap());
    println!(
        "human-hold: nsbm {:.4} m ({:?}), no cost {:.4} m",
        a.min_distance_m,
        a.closest_pair(),
        b.min_distance_m
    );
    assert!(a.min_distance_m > b.min_distance_m + 0.01, "{a:?} vs {b:?}");
    assert_eq!(nsbm.report.limit_violations, 0);
    assert!(nsbm.robot_errors.is_empty());
    assert!(nsbm.report.null_space_active_fraction > 0.1);
    // the task held in closed loop: micrometres, not the open loop's millimetre
    assert!(
        nsbm.report.ee_drift_position_m < 1e-3,
        "{}",
        nsbm.report.ee_drift_position_m
    );
}

/// The end effector's speed (m/s) at each cycle of a run's time series.
pub(crate) fn tcp_speeds(r: &RunReport) -> Vec<f64> {
    let panda = twin_model::Panda::default();
    let tcp = |q: &[f64; 7]| {
        panda
            .forward_kinematics(&Vector7::from(*q))
            .tcp
            .translation
            .vector
    };
    let ts = &r.report.time_series;
    (0..ts.len() - 1)
        .map(|k| (tcp(&ts[k + 1].q) - tcp(&ts[k].q)).norm() / 1e-3)
        .collect()
}

pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The shipped path scenario in lockstep as processes: the twin, a tracker (stalling as
/// `pause` says, `FROM,SECONDS`), and the controller once the first body is on the bus;
/// `during` runs while the run does (with the bodies' subscriber). Its report.
fn path_run_with_tracker(
    name: &str,
    cycles: usize,
    pause: Option<&str>,
    during: impl FnOnce(
        &mut Proc,
        &twin_bus::zenoh::pubsub::Subscriber<
            twin_bus::zenoh::handlers::FifoChannelHandler<twin_bus::zenoh::sample::Sample>,
        >,
    ),
) -> RunReport {
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp(name);
    let scenario = shipped("human-path-nsbm");
    let sim = SimArgs {
        scenario: Some(scenario.into()),
        ..lockstep_sim(&ep, cycles, &report)
    };
    let mut sim = spawn(sim.argv());
    // the tracker first, and the controller once its first body is on the bus: lockstep
    // runs far faster than a process starts, and the person must be there from the start
    let watch = open(config_with(&[], std::slice::from_ref(&ep)).unwrap()).unwrap();
    let bodies = watch
        .declare_subscriber("twin/human/capsules/person1")
        .wait()
        .unwrap();
    let suit = humans("test_mocapbank.suit.mcap");
    let replay = ReplayArgs {
        zenoh: connect_to(&ep),
        lockstep: true,
        pause: pause.map(Into::into),
        ..tracker(&suit)
    };
    let mut tracker = spawn(replay.argv());
    assert!(
        bodies
            .recv_timeout(Duration::from_secs(60))
            .unwrap()
            .is_some(),
        "no body from the tracker"
    );
    let _ctl = spawn(controller(connect_to(&ep)).argv());
    during(&mut tracker, &bodies);
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    read_report(&report)
}

/// A killed tracker leaves its person stale, not gone: the controller keeps them where last
/// seen, grown by where they may have walked since (1.6 m/s times the time unseen past the
/// 0.1 s the separation budgets), says so in every diagnostics (`time_stale_s`), slows the
/// task to a quarter, and speed and separation monitoring stops the arm as that uncertainty
/// reaches it, within the bounds.
#[test]
fn a_killed_tracker_leaves_its_person_stale_and_the_arm_stops() {
    let r = path_run_with_tracker("stale.json", 4000, None, |tracker, bodies| {
        // the tracker dies after 30 frames (1 s of the recording): counted by their twin time,
        // as an idle twin's states have the tracker repeat its frame (as often as the idle
        // twin sends them: a count of samples would depend on that pace)
        let mut seen = std::collections::BTreeSet::new();
        while seen.len() < 30 {
            let s = bodies.recv_timeout(Duration::from_secs(60)).unwrap();
            let s = s.expect("a body within 60 s");
            let body: twin_protocol::BodyCapsules =
                twin_protocol::decode(None, &s.payload().to_bytes()).unwrap();
            seen.insert(body.time_s.to_bits());
        }
        tracker.0.kill().unwrap();
    });
    let h = r.report.human.clone().expect("bodies arrived");
    assert!((25..=40).contains(&h.frames), "{h:?}");
    // the report measures to the person as last seen, not to the grown uncertainty
    assert!(h.min_distance_m > 0.0, "{h:?}");
    assert!(h.time_stale_s > 1.5, "{h:?}");
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
    assert_eq!(r.report.limit_violations, 0);
    let v = tcp_speeds(&r);
    let stale_from = v.len() + 1 - (h.time_stale_s * 1000.0).round() as usize;
    let fresh = median(v[600..stale_from.min(1000)].to_vec());
    let last = median(v[v.len() - 500..].to_vec());
    // where the arm stood still for good, and how long after the person went stale
    let stopped_at = (stale_from..v.len())
        .find(|k| v[*k..].iter().all(|s| *s < 1e-4))
        .expect("the arm stops");
    println!(
        "end effector speed: fresh {fresh:.4} m/s, at the end {last:.6} m/s; stopped {:.3} s after the person went stale",
        (stopped_at - stale_from) as f64 / 1000.0
    );
    assert!(fresh > 0.05, "{fresh}");
    assert!(last < 1e-4, "{last}");
    // it slowed first (the task at a quarter) and stopped once the growth reached it
    assert!(stopped_at > stale_from + 100, "{stopped_at} {stale_from}");
}

/// A tracker that stalls for 2 s and comes back: the person goes stale, the arm slows and stops
/// as the uncertainty grows to reach it, and moves on once the person is seen again.
#[test]
fn a_tracker_that_stalls_and_comes_back_stops_then_frees_the_arm() {
    let r = path_run_with_tracker("stall.json", 6000, Some("1.5,2"), |_, _| {});
    let h = r.report.human.clone().expect("bodies arrived");
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
    assert_eq!(r.report.limit_violations, 0);
    // stale from about 1.6 s (a frame interval and the 0.1 s threshold) to 3.5 s
    assert!((1.7..2.1).contains(&h.time_stale_s), "{h:?}");
    let v = tcp_speeds(&r);
    let ms = |t: f64| (t * 1000.0) as usize;
    let before = median(v[ms(0.8)..ms(1.5)].to_vec());
    let stalled = v[ms(2.5)..ms(3.5)].iter().cloned().fold(0.0, f64::max);
    let after = median(v[ms(5.0)..ms(5.9)].to_vec());
    println!(
        "end effector speed: before {before:.4} m/s, stalled (max) {stalled:.6}, after {after:.4}"
    );
    assert!(before > 0.05, "{before}");
    assert!(
        stalled < 1e-4,
        "the arm stood while the person was unseen: {stalled}"
    );
    assert!(
        after > 0.5 * before,
        "it moves on once the person is seen: {after} vs {before}"
    );
}

/// `twin compare` writes the table, the JSON and each method's report; a bad method is named.
#[test]
fn twin_compare_writes_its_table_json_and_reports() {
    let out = tmp("compare");
    let compare = CompareArgs {
        file: Some(shipped("human-hold-nsbm").into()),
        methods: "none,nsbm".into(),
        cycles: Some(2000),
        quiet: true,
        out: out.clone(),
        ..defaults()
    };
    let run = Command::new(TWIN).args(compare.argv()).output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(md.contains("| nsbm |") && md.contains("| none |"), "{md}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    assert_eq!(json["scenario"], "human-hold-nsbm");
    assert_eq!(json["cycles"], 2000);
    assert_eq!(json["rows"][1]["method"], "nsbm");
    assert!(json["rows"][1]["min_distance_m"].as_f64().unwrap() > 0.0);
    let nsbm: twin_world::Report =
        serde_json::from_str(&std::fs::read_to_string(out.join("nsbm.json")).unwrap()).unwrap();
    assert_eq!(nsbm.time_series.len(), 2000);

    let bad = CompareArgs {
        methods: "nsbm,gpm:fast".into(),
        out: tmp("compare-bad"),
        ..defaults()
    };
    let bad = Command::new(TWIN).args(bad.argv()).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("gpm:fast"), "{err}");
}

/// Seventeen people around the arm, one more than the controller holds: the one it cannot hold
/// may be anywhere, so it is counted (the report's `over_capacity`, the summary) and the arm
/// stays in a protective stop, until someone leaves the cell and everyone is held again.
#[test]
fn a_person_past_the_controllers_capacity_stops_the_arm_until_everyone_is_held() {
    let base = std::fs::read_to_string(shipped("human-path-nsbm")).unwrap();
    let mut text = base[..base.find("[[people]]").unwrap()].to_string();
    let suit = humans("test_mocapbank.suit.mcap");
    for k in 0..17 {
        // on a ring 2.5 m out, facing the arm: far beyond the separation SSM asks for
        let a = 2.0 * std::f64::consts::PI * k as f64 / 17.0;
        let (x, y) = (2.5 * a.cos(), 2.5 * a.sin());
        let leave = if k == 3 { "leave_s = 2.0\n" } else { "" };
        text.push_str(&format!(
            "[[people]]\nid = \"p{k:02}\"\nfile = {suit:?}\nat = [{x}, {y}, -0.775]\nyaw_deg = {}\n{leave}\n",
            a.to_degrees() + 180.0
        ));
    }
    let path = tmp("seventeen.toml");
    std::fs::write(&path, text).unwrap();
    let report = tmp("seventeen.json");
    let run = RunArgs {
        cycles: Some(5000),
        quiet: true,
        report: Some(report.clone()),
        ..lockstep_run(path.to_str().unwrap())
    };
    let o = Command::new(TWIN).args(run.argv()).output().unwrap();
    let out = succeeded(&o);
    let r = read_report(&report);
    let h = r.report.human.clone().unwrap();
    assert_eq!(h.people, 17, "{h:?}");
    assert_eq!(h.over_capacity, 1, "{h:?}");
    // from the start until p03 walks out at 2 s
    assert!((h.time_over_capacity_s - 2.0).abs() < 1e-9, "{h:?}");
    assert!(
        out.contains("1 people past the controller's capacity (16 held at most)"),
        "{out}"
    );
    let speed = |t0: f64, t1: f64| {
        r.report
            .time_series
            .iter()
            .filter(|s| s.t >= t0 && s.t < t1)
            .map(|s| s.dq.iter().fold(0.0f64, |m, v| m.max(v.abs())))
            .fold(0.0, f64::max)
    };
    assert!(
        speed(0.0, 2.0) < 1e-9,
        "the arm moved with someone not held: {}",
        speed(0.0, 2.0)
    );
    assert!(
        speed(3.0, 5.0) > 0.01,
        "the arm did not resume: {}",
        speed(3.0, 5.0)
    );
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
}

/// A guiding scenario in real time, its operator a node of the run: it runs like any other
/// (the robot's bounds hold, the operator's body reaches the controller as a person).
#[test]
fn a_guiding_scenario_runs_in_real_time() {
    let _turn = real_time_turn();
    let r = twin_report(
        "guide-rt.json",
        RunArgs {
            file: Some(shipped("guide-circle-xy").into()),
            cycles: Some(2000),
            ..defaults()
        },
    );
    assert_eq!(r.report.cycles, 2000);
    assert_eq!(r.report.limit_violations, 0);
    let h = r
        .report
        .human
        .clone()
        .expect("the operator reached the controller");
    assert_eq!(h.people, 1);
    assert!(r.report.guiding.is_some());
}
