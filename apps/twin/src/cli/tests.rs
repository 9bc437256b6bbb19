//! Every options struct's `to_args` parses back into the same options.

use std::ffi::OsString;

use clap::Parser;
use controller::node::ControllerArgs;
use twin_bus::ZenohArgs;

use super::*;

#[derive(Parser)]
struct Sim {
    #[command(flatten)]
    args: SimArgs,
}

#[derive(Parser)]
struct Ctl {
    #[command(flatten)]
    args: ControllerArgs,
}

#[derive(Parser)]
struct Run {
    #[command(flatten)]
    args: RunArgs,
}

#[derive(Parser)]
struct Compare {
    #[command(flatten)]
    args: CompareArgs,
}

#[derive(Parser)]
struct Op {
    #[command(flatten)]
    args: human_tracker::operator::OperatorArgs,
}

fn zenoh() -> ZenohArgs {
    ZenohArgs {
        connect: vec!["tcp/127.0.0.1:1".into(), "tcp/127.0.0.1:2".into()],
        listen: vec!["tcp/127.0.0.1:3".into()],
        mode: Some(twin_bus::Mode::Client),
        zenoh_config: Some("/tmp/z config.json5".into()),
        prefix: "lab/twin2".into(),
    }
}

#[test]
fn child_command_lines_parse_back_into_the_same_options() {
    let sim = SimArgs {
        zenoh: zenoh(),
        scenario: Some("data/scenarios/welding-nsbm.toml".into()),
        lockstep: true,
        cycles: Some(0),
        wait_s: 12.5,
        report: Some("/tmp/r.json".into()),
        quiet: true,
        fci: Some("127.0.0.7:1337".parse().unwrap()),
        stats_every_s: Some(600.0),
        realtime: twin_bus::realtime::Realtime::Enforce,
    };
    let argv = std::iter::once(OsString::from("sim")).chain(sim.to_args());
    assert_eq!(Sim::parse_from(argv).args, sim);
    let bare = SimArgs {
        zenoh: ZenohArgs {
            prefix: "twin".into(),
            ..ZenohArgs::default()
        },
        scenario: None,
        lockstep: false,
        cycles: None,
        wait_s: 60.0,
        report: None,
        quiet: false,
        fci: None,
        stats_every_s: None,
        realtime: twin_bus::realtime::Realtime::Try,
    };
    assert_eq!(Sim::parse_from(["sim"]).args, bare);

    let ctl = ControllerArgs {
        zenoh: zenoh(),
        scenario: None,
        deadline_ms: 2.5,
        allow_unbounded_gpm: true,
        wait_s: 3.0,
        payload: Some("/tmp/drill payload.toml".into()),
        realtime: twin_bus::realtime::Realtime::Ignore,
        repeatable: true,
    };
    let argv = std::iter::once(OsString::from("controller")).chain(ctl.to_args());
    assert_eq!(Ctl::parse_from(argv).args, ctl);

    let op = human_tracker::operator::OperatorArgs {
        zenoh: zenoh(),
        scenario: Some("/tmp/guide circle.toml".into()),
        wait_s: 0.5,
    };
    let argv = std::iter::once(OsString::from("operator")).chain(op.to_args());
    assert_eq!(Op::parse_from(argv).args, op);
    let bare = Op::parse_from(["operator"]).args;
    let argv = std::iter::once(OsString::from("operator")).chain(bare.to_args());
    assert_eq!(Op::parse_from(argv).args, bare);
}

/// `to_args` of `twin run` and `twin compare` (the tests' command lines) parse back into
/// the same options: every field set, and as clap gives them from lines a user types.
#[test]
fn run_and_compare_command_lines_parse_back_into_the_same_options() {
    let back = |args: &RunArgs| {
        let argv = std::iter::once(OsString::from("run")).chain(args.to_args());
        Run::try_parse_from(argv).unwrap().args
    };
    let split = RunArgs {
        file: Some("/tmp/a scenario.toml".into()),
        lockstep: true,
        repeatable: false,
        isolated: false,
        split: true,
        listen: vec![],
        link: twin_bus::LocalLink::Tcp,
        zenoh_config_dir: Some("/tmp/lab pki".into()),
        prefix: "lab/twin2".into(),
        report: Some("/tmp/r.json".into()),
        cycles: Some(0),
        quiet: true,
        human: vec!["/tmp/a.suit.mcap".into(), "/tmp/b.bvh".into()],
        human_at: vec!["-1,0.5,-0.75,90".into(), "0.2,-0.9,-0.775".into()],
        method: Some(twin_world::Method::Gpm {
            gain: 12.5,
            enforce_bounds: false,
        }),
        record: Some("/tmp/run.mcap".into()),
        foxglove: Some("0.0.0.0:9000".into()),
        ros2: Some(7),
        payload: Some("/tmp/drill payload.toml".into()),
        admittance: Some(AdmittanceArg::Translational),
        fci: Some("127.0.0.7:1337".parse().unwrap()),
        robot: None,
        robot_version: crate::cli::FciVersionArg::V5,
        realtime: Some(crate::cli::RealtimeArg::Ignore),
        people: Some("mvn:udp/0.0.0.0:9763".into()),
        people_at: Some("1.2,-0.4,-0.75,150".into()),
        people_placement: None,
        people_only: true,
    };
    assert_eq!(back(&split), split);
    let on_arm = RunArgs {
        fci: None,
        robot: Some("172.16.0.2:1337".parse().unwrap()),
        ..split.clone()
    };
    assert_eq!(back(&on_arm), on_arm);
    let isolated = RunArgs {
        isolated: true,
        split: false,
        repeatable: true,
        listen: vec!["tcp/127.0.0.1:1".into(), "tcp/127.0.0.1:2".into()],
        zenoh_config_dir: None,
        method: Some(twin_world::Method::None),
        admittance: Some(AdmittanceArg::Full),
        ..split.clone()
    };
    assert_eq!(back(&isolated), isolated);
    for line in [
        &["run"][..],
        &["run", "x.toml", "--foxglove", "--ros2"],
        &[
            "run",
            "--method",
            "nsbm",
            "--human",
            "h.bvh",
            "--human-at",
            "-1,0,0",
        ],
    ] {
        let args = Run::try_parse_from(line).unwrap().args;
        assert_eq!(back(&args), args, "{line:?}");
    }

    let back = |args: &CompareArgs| {
        let argv = std::iter::once(OsString::from("compare")).chain(args.to_args());
        Compare::try_parse_from(argv).unwrap().args
    };
    let full = CompareArgs {
        file: Some("/tmp/a scenario.toml".into()),
        methods: "none,gpm:10,nsbm".into(),
        human: vec!["/tmp/a.suit.mcap".into()],
        human_at: vec!["-1,0.5,-0.75,90".into()],
        cycles: Some(1500),
        out: "/tmp/compare out".into(),
        quiet: true,
    };
    assert_eq!(back(&full), full);
    let bare = Compare::try_parse_from(["compare"]).unwrap().args;
    assert_eq!(back(&bare), bare);
}

/// The options clap gives `twin NAME ARGS`, as the binary parses them (flattened into
/// its subcommand).
fn parse<T: clap::Args>(name: &str, args: Vec<OsString>) -> Result<T, clap::Error> {
    let matches = T::augment_args(clap::Command::new("twin"))
        .try_get_matches_from(std::iter::once(OsString::from(name)).chain(args))?;
    <T as clap::FromArgMatches>::from_arg_matches(&matches)
}

// `to_args` of the tools the tests start (echo, record, replay, plot, scenario run,
// compare-guiding, check) parse back into the same options: every field set (negative numbers
// too, which only `FLAG=VALUE` keeps a flag's value), and as clap gives them from lines a user
// types.

/// `args`' own line parses back to `args`.
fn round_trip<T>(name: &str, args: &T, to_args: fn(&T) -> Vec<OsString>)
where
    T: clap::Args + PartialEq + std::fmt::Debug,
{
    let line = to_args(args);
    let back: T = parse(name, line.clone()).unwrap_or_else(|e| panic!("{line:?}: {e}"));
    assert_eq!(&back, args, "{line:?}");
}
/// Each line a user types parses into options whose `to_args` parses back to them.
fn typed<T>(name: &str, lines: &[&[&str]], to_args: fn(&T) -> Vec<OsString>)
where
    T: clap::Args + PartialEq + std::fmt::Debug,
{
    for line in lines {
        let args: T = parse(name, line.iter().map(OsString::from).collect())
            .unwrap_or_else(|e| panic!("{line:?}: {e}"));
        round_trip(name, &args, to_args);
    }
}

#[test]
fn echo_lines_parse_back_into_the_same_options() {
    let echo = EchoArgs {
        key_expr: "twin/**".into(),
        zenoh: zenoh(),
        count: Some(3),
        timeout_s: Some(-0.5),
    };
    round_trip(EchoArgs::NAME, &echo, EchoArgs::to_args);
    typed(
        EchoArgs::NAME,
        &[
            &["twin/robot/state"],
            &["k", "--timeout-s", "0.5", "--count", "1"],
        ],
        EchoArgs::to_args,
    );
}

#[test]
fn record_lines_parse_back_into_the_same_options() {
    let record = RecordArgs {
        key_exprs: vec!["twin/robot/state".into(), "twin/human/**".into()],
        out: "/tmp/a recording.mcap".into(),
        zenoh: zenoh(),
        duration_s: Some(-2.5),
        queue: 1,
        block_when_full: true,
        repair: Some("/tmp/cut file.mcap".into()),
        repeatable: false,
    };
    round_trip(RecordArgs::NAME, &record, RecordArgs::to_args);
    typed(
        RecordArgs::NAME,
        &[
            &["--out", "r.mcap"],
            &["--repair", "cut.mcap", "--out", "r.mcap"],
        ],
        RecordArgs::to_args,
    );
}

#[test]
fn replay_lines_parse_back_into_the_same_options() {
    let replay = ReplayArgs {
        file: "/tmp/a recording.mcap".into(),
        key_exprs: vec!["twin/robot/state".into()],
        zenoh: zenoh(),
        rate: -2.0,
        as_fast_as_possible: false,
        step: false,
        step_timeout_s: 0.25,
    };
    round_trip(ReplayArgs::NAME, &replay, ReplayArgs::to_args);
    // --step and --as-fast-as-possible conflict with a --rate given at all
    for (step, as_fast_as_possible) in [(true, false), (false, true)] {
        let paced = ReplayArgs {
            rate: ReplayArgs::DEFAULT_RATE,
            step,
            as_fast_as_possible,
            ..replay.clone()
        };
        round_trip(ReplayArgs::NAME, &paced, ReplayArgs::to_args);
    }
    typed(
        ReplayArgs::NAME,
        &[
            &["r.mcap"],
            &["r.mcap", "--step"],
            &["r.mcap", "--rate", "2"],
        ],
        ReplayArgs::to_args,
    );
}

#[test]
fn plot_and_scenario_run_lines_parse_back_into_the_same_options() {
    let plot = PlotArgs {
        input: "/tmp/a report.json".into(),
        out: "/tmp/the plots".into(),
    };
    round_trip(PlotArgs::NAME, &plot, PlotArgs::to_args);
    typed(PlotArgs::NAME, &[&["r.json"]], PlotArgs::to_args);

    let scenario = ScenarioRunArgs {
        file: Some("/tmp/a scenario.toml".into()),
        report: Some("/tmp/r.json".into()),
        quiet: true,
    };
    round_trip(ScenarioRunArgs::NAME, &scenario, ScenarioRunArgs::to_args);
    typed(ScenarioRunArgs::NAME, &[&[]], ScenarioRunArgs::to_args);
}

#[test]
fn compare_guiding_lines_parse_back_into_the_same_options() {
    let guiding = CompareGuidingArgs {
        scenarios: vec!["/tmp/a path.toml".into(), "/tmp/b.toml".into()],
        out: "/tmp/compare guiding".into(),
        quiet: true,
        no_null_space: true,
    };
    round_trip(
        CompareGuidingArgs::NAME,
        &guiding,
        CompareGuidingArgs::to_args,
    );
    typed(
        CompareGuidingArgs::NAME,
        &[&["--out", "dir"]],
        CompareGuidingArgs::to_args,
    );
}

#[test]
fn check_lines_parse_back_into_the_same_options() {
    let check = crate::check::CheckArgs {
        scenario: Some("/tmp/a scenario.toml".into()),
        out: "/tmp/check out".into(),
        delay_ms: 30.0,
        delay_every_s: 0.5,
        jitter_ms: -1.0,
        loss: 0.01,
        loss_burst: 3,
        cpu_load: 0.5,
        seed: 7,
        lockstep: true,
        zenoh: true,
        timeout_s: 12.5,
        duration_s: Some(4.0),
        // the program's own options are its, not check's
        program: vec![
            "python3".into(),
            "--out".into(),
            "-v".into(),
            "{host}".into(),
        ],
    };
    round_trip(
        crate::check::CheckArgs::NAME,
        &check,
        crate::check::CheckArgs::to_args,
    );
    typed(
        crate::check::CheckArgs::NAME,
        &[
            &["--out", "d", "--", "prog"],
            &[
                "--lockstep",
                "--out",
                "d",
                "--delay-ms",
                "30",
                "--",
                "p",
                "{host}",
            ],
        ],
        crate::check::CheckArgs::to_args,
    );
}
