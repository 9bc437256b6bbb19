//! The `twin` binary as a user runs it: real process, real output.

use std::ffi::{OsStr, OsString};
use std::process::Command;

use controller::node::ControllerArgs;
use twin::cli::{RunArgs, ScenarioRunArgs, SimArgs};

fn twin<S: AsRef<OsStr>>(args: &[S]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(args)
        .output()
        .expect("twin runs")
}

/// The options a subcommand has when none is given (what clap gives an empty line).
fn defaults<T: clap::Args>() -> T {
    let matches = T::augment_args(clap::Command::new("twin")).get_matches_from(["twin"]);
    <T as clap::FromArgMatches>::from_arg_matches(&matches).unwrap()
}

/// `twin SUBCOMMAND ARGS`, ARGS from the options' `to_args` (each parsed back by a unit test
/// beside its struct).
fn line(subcommand: &str, args: Vec<OsString>) -> Vec<OsString> {
    std::iter::once(subcommand.into()).chain(args).collect()
}

/// `twin scenario run [FILE] --quiet [--report REPORT]`.
fn scenario_run(file: Option<&str>, report: Option<&std::path::Path>) -> Vec<OsString> {
    let args = ScenarioRunArgs {
        file: file.map(Into::into),
        report: report.map(Into::into),
        quiet: true,
    };
    [OsString::from("scenario")]
        .into_iter()
        .chain(line(ScenarioRunArgs::NAME, args.to_args()))
        .collect()
}

// `--help` and the `fk` lines below are written out: their point is what a user types (`fk`'s
// options are inline in the binary's main.rs, and `--q=` takes the negative angles in its word)

#[test]
fn help_lists_subcommands() {
    let out = twin(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("fk"), "{text}");
}

#[test]
fn fk_json_of_the_ready_pose() {
    let out = twin(&[
        "fk",
        "--q=0,-0.785398163,0,-2.35619449,0,1.570796327,0.785398163",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let frames = v["frames"].as_array().unwrap();
    let names: Vec<&str> = frames.iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "joint7", "flange"]
    );
    let flange = &frames[7];
    let p: Vec<f64> = flange["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (p[0] - 0.306891).abs() < 1e-5 && p[1].abs() < 1e-9 && (p[2] - 0.590282).abs() < 1e-5,
        "{p:?}"
    );
    assert!((flange["rotation"][2][2].as_f64().unwrap() + 1.0).abs() < 1e-6);
    let jac = v["jacobian"].as_array().unwrap();
    assert_eq!(jac.len(), 6);
    assert!(jac.iter().all(|r| r.as_array().unwrap().len() == 7));
    let ns = v["null_space"].as_array().unwrap();
    assert_eq!(ns.len(), 7);
    let norm: f64 = ns.iter().map(|r| r[0].as_f64().unwrap().powi(2)).sum();
    assert!((norm - 1.0).abs() < 1e-9);
}

#[test]
fn bad_q_exits_nonzero_naming_the_problem() {
    for (arg, needle) in [
        ("--q=1,2,3", "got 3"),
        ("--q=0,0,zero,-1,0,1,0", "joint 3"),
        ("--q=0,0,0,0.5,0,1,0", "joint 4"),
    ] {
        let out = twin(&["fk", arg]);
        assert!(!out.status.success(), "{arg} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{arg}: {err}");
    }
    let out = twin(&[
        "fk",
        "--q=0,0,0,0.5,0,1,0",
        "--allow-out-of-bounds",
        "--json",
    ]);
    assert!(out.status.success());
}

#[test]
fn fk_default_is_the_start_pose_for_people() {
    let out = twin(&["fk"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("flange") && text.contains("null space"),
        "{text}"
    );
}

#[test]
fn scenario_run_writes_the_report() {
    let dir = std::env::temp_dir().join(format!("twin-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let report = dir.join("r.json");
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/scenarios/plane-ogpm.toml"
    );
    let out = twin(&scenario_run(Some(scenario), Some(&report)));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    for key in [
        "scenario",
        "method",
        "cycles",
        "duration_s",
        "min_distance_m",
        "limit_violations",
        "max_abs_joint_velocity",
        "ee_drift_position_m",
        "ee_drift_orientation_rad",
        "null_space_active_fraction",
        "mean_distance_increase_m",
        "cycle_time_us",
        "time_series",
    ] {
        assert!(v.get(key).is_some(), "report lacks {key}");
    }
    assert_eq!(v["cycles"], 3000);
    assert_eq!(v["limit_violations"], 0);
    assert_eq!(v["time_series"].as_array().unwrap().len(), 3000);
    assert!(v["cycle_time_us"]["p99"].as_f64().unwrap() > 0.0);
}

#[test]
fn scenario_run_with_no_file_runs_the_embedded_default() {
    let out = twin(&scenario_run(None, None));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("plane-nsbm"));
}

#[test]
fn bad_scenarios_are_named_with_their_problem() {
    let dir = std::env::temp_dir().join(format!("twin-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("missing.toml", None, "cannot read"),
        ("syntax.toml", Some("name = \"x\"\nduration_s = = 3"), "syntax.toml"),
        (
            "outside.toml",
            Some("name = \"x\"\nduration_s = 1.0\nstart = [0, 0, 0, 0.5, 0, 1, 0]\nmethod = { kind = \"ogpm\" }"),
            "joint 4",
        ),
        (
            "override.toml",
            Some("name = \"x\"\nduration_s = 1.0\nstart = [0, -0.7854, 0, -2.3562, 0, 2.0071, 0]\nmethod = { kind = \"nsbm\" }\n[[bound_overrides]]\njoint = 9\nbound = \"velocity\"\nvalue = 1.0"),
            "`bound_overrides[0].joint` must be in 1..=7, got 9",
        ),
        (
            "preset.toml",
            Some("name = \"x\"\nduration_s = 1.0\nstart = [0, -0.7854, 0, -2.3562, 0, 2.0071, 0]\nmethod = { kind = \"nsbm\" }\ntask = \"drilling\""),
            "unknown task preset `drilling`",
        ),
        (
            "duration.toml",
            Some("name = \"x\"\nduration_s = -1.0\nstart = [0, -0.7854, 0, -2.3562, 0, 2.0071, 0]\nmethod = { kind = \"nsbm\" }"),
            "`duration_s` must be in (0, 3600] s, got -1",
        ),
    ];
    for (name, text, needle) in cases {
        let path = dir.join(name);
        if let Some(t) = text {
            std::fs::write(&path, t).unwrap();
        }
        let out = twin(&scenario_run(path.to_str(), None));
        assert!(!out.status.success(), "{name} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

#[test]
fn node_commands_name_bad_options() {
    let dir = std::env::temp_dir().join(format!("twin-badnode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("broken.json5");
    std::fs::write(&cfg, "{ mode: ").unwrap();
    let lost = dir.join("lost.toml");
    std::fs::write(
        &lost,
        "name = \"x\"\nduration_s = 1.0\nstart = [0, -0.7854, 0, -2.3562, 0, 2.0071, 0]\nmethod = { kind = \"nsbm\" }\nlost_cycles = 50\n",
    )
    .unwrap();
    let run = |file: Option<&str>| RunArgs {
        file: file.map(Into::into),
        quiet: true,
        ..defaults()
    };
    let bad_prefix = RunArgs {
        prefix: "lab/*".into(),
        ..run(None)
    };
    let sim = SimArgs {
        zenoh: twin_bus::ZenohArgs {
            zenoh_config: Some(cfg),
            ..defaults()
        },
        quiet: true,
        ..defaults()
    };
    let ctl = ControllerArgs {
        zenoh: twin_bus::ZenohArgs {
            zenoh_config: Some("/nonexistent/z.json5".into()),
            ..defaults()
        },
        ..defaults()
    };
    let cases: [(Vec<OsString>, &str); 5] = [
        (line("run", bad_prefix.to_args()), "`*`"),
        (
            line("run", run(Some("/nonexistent/s.toml")).to_args()),
            "/nonexistent/s.toml",
        ),
        (line("run", run(lost.to_str()).to_args()), "lost_cycles"),
        (line("sim", sim.to_args()), "broken.json5"),
        (line("controller", ctl.to_args()), "/nonexistent/z.json5"),
    ];
    for (args, needle) in cases {
        let out = twin(&args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// `twin sim` in real time says what real-time scheduling it asked for and what the system
/// granted (libfranka's RealtimeConfig, plus `try`), before it opens its session; `ignore`
/// asks for nothing, and a lockstep twin takes none.
#[test]
fn the_twin_says_which_real_time_scheduling_was_granted() {
    let ep = twin_bus::free_loopback_endpoint().unwrap();
    let said = |extra: &[&str]| {
        let mut a = vec!["sim", "--listen", &ep, "--wait-s", "0.1", "--quiet"];
        a.extend_from_slice(extra);
        String::from_utf8_lossy(&twin(&a).stderr).to_string()
    };
    let tried = said(&["--realtime", "try"]);
    assert!(
        tried.contains("twin sim: SCHED_FIFO priority 80 ") && tried.contains(", memory locking "),
        "{tried}"
    );
    assert!(
        tried.contains("granted") || tried.contains("refused"),
        "{tried}"
    );
    let ignored = said(&["--realtime", "ignore"]);
    assert!(
        ignored.contains("twin sim: real time not asked for"),
        "{ignored}"
    );
    let lockstep = said(&["--lockstep"]);
    assert!(!lockstep.contains("SCHED_FIFO"), "{lockstep}");
}
