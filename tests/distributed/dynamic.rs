//! The dynamic twin (`[robot] model = "dynamic"`: the commanded motion tracked by the robot's
//! joint controller on the plant) is as deterministic as the kinematic one: the same motion
//! bit for bit in one session, in isolated sessions and as processes.

use super::*;

#[test]
fn the_dynamic_arm_moves_alike_in_every_layout() {
    let path = shipped("human-path-nsbm-dynamic");
    let args = RunArgs {
        cycles: Some(3000),
        ..lockstep_run(&path)
    };
    let shared = twin_report("dynamic-shared.json", args.clone());
    assert!(shared.robot_errors.is_empty(), "{:?}", shared.robot_errors);
    let tracking = shared.report.tracking.expect("tracking figures");
    assert_eq!(tracking.cycles, 3000);
    // the arm lags its commands, a little
    assert!(
        tracking.max_error_rad > 1e-6 && tracking.max_error_rad < 1e-2,
        "{tracking:?}"
    );
    for (name, other) in [
        (
            "dynamic-isolated.json",
            RunArgs {
                isolated: true,
                ..args.clone()
            },
        ),
        (
            "dynamic-split.json",
            RunArgs {
                split: true,
                ..args.clone()
            },
        ),
    ] {
        let other = twin_report(name, other);
        assert_same_motion(&shared, &other);
        assert_eq!(other.report.tracking, shared.report.tracking);
    }
    // and it is not the kinematic arm: the same scenario without [robot] moves otherwise
    let kinematic = twin_report(
        "dynamic-kinematic.json",
        RunArgs {
            cycles: Some(3000),
            ..lockstep_run(&shipped("human-path-nsbm"))
        },
    );
    assert!(kinematic.report.tracking.is_none());
    let last = |r: &RunReport| r.report.time_series.last().unwrap().q;
    assert_ne!(last(&kinematic), last(&shared));
}

/// A torque scheme over zenoh (the helping controller's joint torques on
/// `robot/command/torque`, the operator's hands pushing the plant): the same motion bit for bit
/// in one session, isolated sessions and as processes, every command a torque, none refused.
#[test]
fn a_torque_controller_guides_alike_in_every_layout() {
    let path = shipped("guide-triangle-xy-helping");
    let args = RunArgs {
        cycles: Some(2000),
        ..lockstep_run(&path)
    };
    let shared = twin_report("helping-shared.json", args.clone());
    assert!(shared.robot_errors.is_empty(), "{:?}", shared.robot_errors);
    assert_eq!(shared.refused_commands, 0);
    assert_eq!(shared.missed_cycles, 0);
    let g = shared.report.guiding.expect("guiding figures");
    // the operator's hands moved the handle along the path
    assert!(g.mean_speed_m_s > 0.03, "{g:?}");
    for (name, other) in [
        (
            "helping-isolated.json",
            RunArgs {
                isolated: true,
                ..args.clone()
            },
        ),
        (
            "helping-split.json",
            RunArgs {
                split: true,
                ..args.clone()
            },
        ),
    ] {
        let other = twin_report(name, other);
        assert_same_motion(&shared, &other);
    }
}

/// Full impedance (the diagonal's high inertia and damping, its joint torques from the
/// controller's own model) over zenoh: the same motion bit for bit in one session and as
/// processes, and the same as the ideal runner's, which `twin compare-guiding` and `twin
/// expected-motion` use.
#[test]
fn an_impedance_controller_guides_alike_in_every_layout_and_in_the_ideal_runner() {
    let path = shipped("guide-diagonal-xy");
    let args = RunArgs {
        cycles: Some(1500),
        ..lockstep_run(&path)
    };
    let shared = twin_report("impedance-shared.json", args.clone());
    assert!(shared.robot_errors.is_empty(), "{:?}", shared.robot_errors);
    assert_eq!(shared.refused_commands, 0);
    let split = twin_report(
        "impedance-split.json",
        RunArgs {
            split: true,
            ..args.clone()
        },
    );
    assert_same_motion(&shared, &split);
    let scenario = twin_world::Scenario::from_file(&path).unwrap();
    let ideal = twin_lab::ideal::run(&scenario, Some(1500), |_, _| {}).unwrap();
    assert_eq!(ideal.limit_violations, 0);
    assert_eq!(ideal.time_series.len(), shared.report.time_series.len());
    for (a, b) in ideal.time_series.iter().zip(&shared.report.time_series) {
        assert_eq!(a.q, b.q, "q at t = {}", a.t);
    }
}
