//! Every subcommand's `to_args` parses back into the same subcommand.

use clap::Parser;
use twin_bus::ZenohArgs;

use super::*;

#[derive(Parser)]
struct Replay {
    #[command(flatten)]
    args: ReplayArgs,
}

#[test]
fn the_replay_command_line_parses_back_into_the_same_options() {
    let full = ReplayArgs {
        file: "/data/a b.bvh".into(),
        zenoh: ZenohArgs {
            connect: vec!["tcp/127.0.0.1:7447".into()],
            listen: vec!["tcp/127.0.0.1:0".into()],
            mode: Some(twin_bus::Mode::Peer),
            zenoh_config: None,
            prefix: "lab/t2".into(),
        },
        import: ImportArgs {
            preset: Some("rigify".into()),
            map: None,
            units: Some(UnitArg::Cm),
            up: UpArg::Z,
            noise_seed: Some(9),
            height: Some(1.8),
            floor: "-0.05".into(),
            origin: OriginArg::Keep,
        },
        person: "alice".into(),
        at: Some("-1,0.5,-0.75".into()),
        yaw_deg: Some(-90.0),
        lockstep: true,
        fuse: true,
        looped: true,
        max_frames: Some(12),
        leave_s: Some(4.5),
        pause: Some("1.5,2".into()),
        wait_s: 0.0,
    };
    let argv = std::iter::once("replay".into()).chain(full.to_args());
    assert_eq!(Replay::parse_from(argv).args, full);
    let bare = Replay::parse_from(["replay", "x.mcap"]).args;
    let argv = std::iter::once("replay".into()).chain(bare.to_args());
    assert_eq!(Replay::parse_from(argv).args, bare);
    assert_eq!(bare.import, ImportArgs::default());
}

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[test]
fn each_subcommand_line_parses_back_into_the_same_subcommand() {
    let import = ImportArgs {
        preset: None,
        map: Some("/tmp/a map.toml".into()),
        units: Some(UnitArg::In),
        up: UpArg::Z,
        noise_seed: None,
        height: None,
        floor: "keep".into(),
        origin: OriginArg::Start,
    };
    for line in [
        &["human-tracker", "import", "a.bvh", "--out", "a.mcap"][..],
        &["human-tracker", "info", "a.mcap"],
        &[
            "human-tracker",
            "info",
            "a.mcap",
            "--json",
            "--floor",
            "-0.1",
        ],
        &[
            "human-tracker",
            "replay",
            "a.mcap",
            "--lockstep",
            "--pause",
            "1.5,2",
        ],
    ] {
        let c = Cli::parse_from(line).command;
        let argv = std::iter::once("human-tracker".into()).chain(c.to_args());
        assert_eq!(Cli::parse_from(argv).command, c, "{line:?}");
    }
    for c in [
        Command::Import {
            file: "/tmp/a b.bvh".into(),
            out: "/tmp/a b.mvnx".into(),
            import: import.clone(),
        },
        Command::Info {
            file: "/tmp/a b.mcap".into(),
            json: true,
            import,
        },
    ] {
        let argv = std::iter::once("human-tracker".into()).chain(c.to_args());
        assert_eq!(Cli::parse_from(argv).command, c);
    }
}

#[derive(Parser)]
struct Live {
    #[command(flatten)]
    args: LiveArgs,
}

#[derive(Parser)]
struct Stream {
    #[command(flatten)]
    args: StreamArgs,
}

#[test]
fn the_live_and_stream_command_lines_parse_back_into_the_same_options() {
    let live = LiveArgs {
        characters: "0,2".into(),
        capacity: 4,
        at: Some("1,-0.5,-0.75".into()),
        yaw_deg: Some(170.0),
        height_m: 1.62,
        person_prefix: "suit".into(),
        stale_ms: 80.0,
        report_every_s: 0.0,
        max_frames: Some(100),
        duration_s: Some(3.5),
        quiet: true,
        twin_clock: true,
        ..LiveArgs::at("tcp/10.0.0.9:9763")
    };
    let argv = std::iter::once("live".into()).chain(live.to_args());
    assert_eq!(Live::parse_from(argv).args, live);
    let bare = Live::parse_from(["live"]).args;
    assert_eq!(bare, LiveArgs::at("udp/0.0.0.0:9763"));
    let stream = Stream::parse_from([
        "stream",
        "a.bvh",
        "--to",
        "udp/127.0.0.1:9763",
        "--rate",
        "120",
        "--loss",
        "0.05",
        "--split",
        "3",
        "--garbage",
        "100",
        "--types",
        "02,21",
    ])
    .args;
    let argv = std::iter::once("stream".into()).chain(stream.to_args());
    assert_eq!(Stream::parse_from(argv).args, stream);
}

#[test]
fn bad_live_and_stream_options_are_named() {
    let e = LiveArgs::at("udp/no-such-host")
        .config()
        .unwrap_err()
        .to_string();
    assert!(e.contains("--mvn") && e.contains("no-such-host"), "{e}");
    let e = LiveArgs::at("sctp/0.0.0.0:1")
        .config()
        .unwrap_err()
        .to_string();
    assert!(e.contains("protocol `sctp`"), "{e}");
    let e = LiveArgs {
        characters: "0,x".into(),
        ..LiveArgs::at("udp/0.0.0.0:9763")
    }
    .config()
    .unwrap_err()
    .to_string();
    assert!(e.contains("--characters"), "{e}");
    let s = Stream::parse_from([
        "stream",
        "a.bvh",
        "--to",
        "udp/127.0.0.1:9",
        "--types",
        "02,01",
    ])
    .args;
    let e = s.config().unwrap_err().to_string();
    assert!(e.contains("type 01") && e.contains("Euler"), "{e}");
}
