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
            .args(["scenario", "run", &path, "--quiet", "--report"])
            .arg(&ideal)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let ideal: twin_world::Report =
            serde_json::from_str(&std::fs::read_to_string(&ideal).unwrap()).unwrap();
        let twin = twin_report(&format!("twin-{name}.json"), &["run", &path, "--lockstep"]);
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
    let mut sim = spawn_lockstep_sim(&ep, "1500", &report, &["--scenario", &scenario]);
    let _ctl = spawn(&["controller", "--connect", &ep]);
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    let served = read_report(&report);
    assert_eq!(served.report.scenario, "welding-nsbm");
    assert!(served.robot_errors.is_empty(), "{:?}", served.robot_errors);
    assert_eq!(served.missed_cycles, 0);
    let local = twin_report(
        "served-local.json",
        &[
            "run",
            &shipped("welding-nsbm"),
            "--lockstep",
            "--cycles",
            "1500",
        ],
    );
    assert_same_motion(&local, &served);
}

#[test]
fn lockstep_gives_the_same_motion_in_one_process_and_as_separate_processes() {
    let cycles = "1500";
    // the thesis's plane (no person: a tracker's arrivals depend on thread timing)
    let plane = shipped("plane-nsbm");
    // one process, one shared session
    let shared = twin_report(
        "shared.json",
        &["run", &plane, "--lockstep", "--cycles", cycles],
    );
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
    let mut sim = spawn_lockstep_sim(&ep, cycles, &split, &[]);
    let _ctl = spawn(&["controller", "--connect", &ep]);
    assert!(wait(&mut sim, Duration::from_secs(120)).success());
    let split = read_report(&split);
    assert_same_motion(&shared, &split);
    assert!(split.loop_latency_us.p50 > 0.0);

    // and isolated sessions in one process
    let isolated = twin_report(
        "isolated.json",
        &[
            "run",
            &plane,
            "--lockstep",
            "--isolated",
            "--cycles",
            cycles,
        ],
    );
    assert_same_motion(&shared, &isolated);
}

/// `twin run --split`: the twin and the controller as child processes whose command lines the
/// run writes from the same clap types that parse them; the controller gets no scenario file
/// and runs the one the twin serves.
#[test]
fn a_split_run_moves_as_the_shared_one() {
    let path = shipped("welding-nsbm");
    let args = ["run", path.as_str(), "--lockstep", "--cycles", "800"];
    let split = twin_report("split-run.json", &[&args[..], &["--split"]].concat());
    assert_eq!(split.setting, Setting::Split);
    assert_eq!(split.report.scenario, "welding-nsbm");
    let shared = twin_report("shared-run.json", &args);
    assert_same_motion(&shared, &split);
}
