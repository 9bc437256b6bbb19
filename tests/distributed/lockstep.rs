//! Lockstep runs: the same motion in one process, as processes, and on the ideal arm; the scenario the twin serves.

use super::*;

/// The ideal-arm runner (no zenoh) and the twin node in lockstep run the same robot loop: the
/// same motion bit for bit, on the plane case and on the welding case.
#[test]
fn the_ideal_arm_runner_moves_exactly_as_the_lockstep_twin() {
    for name in ["plane-nsbm", "welding-nsbm"] {
        let path = shipped(name);
        let ideal = tmp(&format!("ideal-{name}.json"));
        let out = Command::new(TWIN)
            .args(ideal_run(&path, &ideal).argv())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let ideal: twin_world::Report =
            serde_json::from_str(&std::fs::read_to_string(&ideal).unwrap()).unwrap();
        let twin = twin_report(&format!("twin-{name}.json"), lockstep_run(&path));
        assert!(twin.robot_errors.is_empty());
        assert_eq!(ideal.limit_violations, 0);
        assert_same_report_motion(&ideal, &twin.report);
    }
}

/// `twin sim --scenario welding-nsbm.toml` and a bare `controller`: the controller fetches
/// the twin's scenario and runs the welding case (it used to run the default plane case and
/// break the velocity bound at 0.584 s).
#[test]
fn a_bare_controller_runs_the_scenario_the_twin_serves() {
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp("served.json");
    let scenario = shipped("welding-nsbm");
    let sim = SimArgs {
        scenario: Some(scenario.into()),
        ..lockstep_sim(&ep, 1500, &report)
    };
    let mut sim = spawn(sim.argv());
    let _ctl = spawn(controller(connect_to(&ep)).argv());
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    let served = read_report(&report);
    assert_eq!(served.report.scenario, "welding-nsbm");
    assert!(served.robot_errors.is_empty(), "{:?}", served.robot_errors);
    assert_eq!(served.missed_cycles, 0);
    let local = twin_report(
        "served-local.json",
        RunArgs {
            cycles: Some(1500),
            ..lockstep_run(&shipped("welding-nsbm"))
        },
    );
    assert_same_motion(&local, &served);
}

#[test]
fn lockstep_gives_the_same_motion_in_one_process_and_as_separate_processes() {
    let cycles = 1500;
    // the thesis's plane (no person: a tracker's arrivals depend on thread timing)
    let plane = RunArgs {
        cycles: Some(cycles),
        ..lockstep_run(&shipped("plane-nsbm"))
    };
    // one process, one shared session
    let shared = twin_report("shared.json", plane.clone());
    assert_eq!(shared.report.cycles, 1500);
    assert_eq!(shared.setting, Setting::Shared);
    assert!(shared.robot_errors.is_empty(), "{:?}", shared.robot_errors);
    assert!(
        shared.report.null_space_active_fraction > 0.5,
        "the plane reached the arm"
    );

    // the twin and the controller as two processes over loopback TCP
    let ep = free_loopback_endpoint().unwrap();
    let split = tmp("split.json");
    let mut sim = spawn(lockstep_sim(&ep, cycles, &split).argv());
    let _ctl = spawn(controller(connect_to(&ep)).argv());
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    let split = read_report(&split);
    assert_same_motion(&shared, &split);
    assert!(split.loop_latency_us.p50 > 0.0);

    // and isolated sessions in one process
    let isolated = twin_report(
        "isolated.json",
        RunArgs {
            isolated: true,
            ..plane
        },
    );
    assert_same_motion(&shared, &isolated);
}

/// `twin run --split`: the twin and the controller as child processes whose command lines the
/// run writes from the same clap types that parse them; the controller gets no scenario file
/// and runs the one the twin serves.
#[test]
fn a_split_run_moves_as_the_shared_one() {
    let args = RunArgs {
        cycles: Some(800),
        ..lockstep_run(&shipped("welding-nsbm"))
    };
    let split = twin_report(
        "split-run.json",
        RunArgs {
            split: true,
            ..args.clone()
        },
    );
    assert_eq!(split.setting, Setting::Split);
    assert_eq!(split.report.scenario, "welding-nsbm");
    let shared = twin_report("shared-run.json", args.clone());
    assert_same_motion(&shared, &split);
    // the processes joined over a Unix socket (the default on one host) and over loopback TCP
    let tcp = twin_report(
        "split-tcp-run.json",
        RunArgs {
            split: true,
            link: twin_bus::LocalLink::Tcp,
            ..args
        },
    );
    assert_same_motion(&shared, &tcp);
    // where the time went: the twin's steps and the controller's cycles, inside the loop
    for r in [&shared, &split, &tcp] {
        assert!(r.twin_step_total_us > 0.0 && r.controller_total_us > 0.0);
        let inside = r.twin_step_total_us + r.controller_total_us;
        assert!(
            inside <= r.wall_time_s * 1e6,
            "{inside} us in a {} s loop",
            r.wall_time_s
        );
    }
}

/// The people's part of two runs' reports: what reached the controller and the closest pair.
fn assert_same_people(a: &twin_world::Report, b: &twin_world::Report) {
    let (ha, hb) = (a.human.as_ref().unwrap(), b.human.as_ref().unwrap());
    assert_eq!(ha.people, hb.people);
    assert_eq!(ha.frames, hb.frames);
    assert_eq!(ha.min_distance_m, hb.min_distance_m);
    assert_eq!(ha.min_distance_at_s, hb.min_distance_at_s);
    assert_eq!(ha.time_below_sp_moving_s, hb.time_below_sp_moving_s);
    assert_eq!(ha.time_stale_s, 0.0);
}

/// The ideal-arm runner's report of the same run (`twin compare --methods nsbm --quiet
/// --out DIR` and `args`' people and cycles: it replays the people in its loop, each cycle
/// the frame due at its time).
fn ideal_report(name: &str, args: CompareArgs) -> twin_world::Report {
    let dir = tmp(name);
    let args = CompareArgs {
        methods: "nsbm".into(),
        quiet: true,
        out: dir.clone(),
        ..args
    };
    let o = Command::new(TWIN).args(args.argv()).output().unwrap();
    succeeded(&o);
    serde_json::from_str(&std::fs::read_to_string(dir.join("nsbm.json")).unwrap()).unwrap()
}

/// In lockstep a person is part of the step: the frame due at a state's time reaches the
/// controller before it answers that state, whichever layout carries it. The default run with
/// its person moves bit for bit alike on the ideal arm, on one shared session, on isolated
/// sessions and as processes (it used to differ by up to 18 mrad, the controller taking
/// whichever body frame arrived first).
#[test]
fn lockstep_with_a_person_moves_alike_in_every_layout() {
    let default = RunArgs {
        lockstep: true,
        ..defaults()
    };
    let shared = twin_report("people-shared.json", default.clone());
    assert_eq!(shared.report.cycles, 15_000);
    assert!(shared.report.human.as_ref().unwrap().frames > 400);
    let again = twin_report("people-shared-2.json", default.clone());
    assert_same_motion(&shared, &again);
    let isolated = RunArgs {
        isolated: true,
        ..default.clone()
    };
    let isolated = twin_report("people-isolated.json", isolated);
    assert_same_motion(&shared, &isolated);
    assert_same_people(&shared.report, &isolated.report);
    let split = RunArgs {
        split: true,
        ..default
    };
    let split = twin_report("people-split.json", split);
    assert_same_motion(&shared, &split);
    assert_same_people(&shared.report, &split.report);
    let ideal = ideal_report("people-ideal", defaults());
    assert_same_report_motion(&shared.report, &ideal);
    assert_same_people(&shared.report, &ideal);
}

/// Two people, whose trackers' messages race each other as well as the state: the same motion
/// in every layout (the controller holds people in the order of their ids, not of arrival).
#[test]
fn lockstep_with_two_people_moves_alike_in_every_layout() {
    let suit = format!(
        "{}/../../data/humans/test_mocapbank.suit.mcap",
        env!("CARGO_MANIFEST_DIR")
    );
    let (human, human_at): (Vec<PathBuf>, Vec<String>) = (
        vec![suit.clone().into(), suit.into()],
        vec!["0.8,0.1,-0.775,180".into(), "0.2,-0.9,-0.775,100".into()],
    );
    let two = RunArgs {
        lockstep: true,
        cycles: Some(6000),
        human: human.clone(),
        human_at: human_at.clone(),
        ..defaults()
    };
    let shared = twin_report("two-shared.json", two.clone());
    assert_eq!(shared.report.human.as_ref().unwrap().people, 2);
    for (name, other) in [
        (
            "two-isolated.json",
            RunArgs {
                isolated: true,
                ..two.clone()
            },
        ),
        (
            "two-split.json",
            RunArgs {
                split: true,
                ..two.clone()
            },
        ),
    ] {
        let other = twin_report(name, other);
        assert_same_motion(&shared, &other);
        assert_same_people(&shared.report, &other.report);
    }
    let ideal = ideal_report(
        "two-ideal",
        CompareArgs {
            human,
            human_at,
            cycles: Some(6000),
            ..defaults()
        },
    );
    assert_same_report_motion(&shared.report, &ideal);
    assert_same_people(&shared.report, &ideal);
}

/// Hand guiding: the operator's wrench answers each state and is read by the sensor in the
/// next, their body is a tracked person: the ideal arm (the operator in its loop), one
/// session, isolated sessions and processes (`twin operator` its own) move alike, bit for bit.
#[test]
fn guiding_with_the_operator_moves_alike_in_every_layout() {
    let path = shipped("guide-circle-yz");
    let args = RunArgs {
        cycles: Some(6000),
        ..lockstep_run(&path)
    };
    let shared = twin_report("guide-shared.json", args.clone());
    let g = shared.report.guiding.expect("guiding figures");
    assert!(g.mean_speed_m_s > 0.05, "{g:?}");
    assert_eq!(
        shared.report.human.as_ref().unwrap().people,
        1,
        "the operator is a person"
    );
    for (name, other) in [
        (
            "guide-isolated.json",
            RunArgs {
                isolated: true,
                ..args.clone()
            },
        ),
        (
            "guide-split.json",
            RunArgs {
                split: true,
                ..args.clone()
            },
        ),
    ] {
        let other = twin_report(name, other);
        assert_same_motion(&shared, &other);
        assert_eq!(other.report.guiding, shared.report.guiding);
    }
    let ideal = tmp("guide-ideal.json");
    let o = Command::new(TWIN)
        .args(ideal_run(&path, &ideal).argv())
        .output()
        .unwrap();
    succeeded(&o);
    let mut ideal: twin_world::Report =
        serde_json::from_str(&std::fs::read_to_string(&ideal).unwrap()).unwrap();
    // the ideal run goes the scenario's whole length: compare its first 6000 cycles
    ideal.time_series.truncate(6000);
    for (a, b) in shared.report.time_series.iter().zip(&ideal.time_series) {
        assert_eq!(a.q, b.q, "q at t = {}", a.t);
        assert_eq!(a.dq, b.dq, "dq at t = {}", a.t);
        assert_eq!(
            a.human_distance, b.human_distance,
            "distance at t = {}",
            a.t
        );
    }
}
