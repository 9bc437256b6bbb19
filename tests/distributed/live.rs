//! Live people end to end: `twin run --people mvn:udp/...` tracks the person a suit streams
//! (here `human-tracker stream` of the shipped capture at the scenario's placement, a suit
//! as MVN's Network Streamer sends one) and keeps the arm away from them as from the same
//! person replayed from the recording; the run's `--record` holds what the live tracker
//! published, bit for bit, and replays in lockstep; a sender killed mid-run leaves the person
//! stale and the arm stops, within its bounds, no reflex.

use super::human::{median, tcp_speeds};
use super::*;

/// The shipped path scenario's person: where it stands (`X,Y,Z,YAW`).
const AT: &str = "0.75,0,-0.7753886462595116,180";

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `twin run SCENARIO --people mvn:udp/127.0.0.1:PORT --people-only` in real time.
fn live_run(
    scenario: &str,
    port: u16,
    ep: &str,
    cycles: usize,
    report: &Path,
    record: Option<&Path>,
) -> RunArgs {
    RunArgs {
        file: Some(shipped(scenario).into()),
        cycles: Some(cycles),
        quiet: true,
        listen: vec![ep.to_string()],
        report: Some(report.into()),
        record: record.map(Path::to_path_buf),
        people: Some(format!("mvn:udp/127.0.0.1:{port}")),
        people_at: Some(AT.into()),
        people_only: true,
        realtime: Some(twin::cli::RealtimeArg::Ignore),
        ..defaults()
    }
}

/// The sender of the shipped capture at its own rate, `extra` flags.
fn sender(port: u16, extra: &[&str]) -> Proc {
    let mut a: Vec<OsString> = vec!["human-tracker".into(), "stream".into()];
    a.push(
        format!(
            "{}/../../data/humans/test_mocapbank.suit.mcap",
            env!("CARGO_MANIFEST_DIR")
        )
        .into(),
    );
    a.extend(["--to".into(), format!("udp/127.0.0.1:{port}").into()]);
    a.extend(extra.iter().map(OsString::from));
    spawn_silent(a)
}

/// The arm holding its pose while the person goes through the whole capture (15.1 s, looped):
/// the closest approach over the run does not depend on when the suit began to stream.
#[test]
fn a_live_person_is_kept_away_from_as_the_recorded_one_and_recorded() {
    let _turn = real_time_turn();
    let cycles = 16_000;
    // the same scenario with the person from the recording, lockstep: its closest approach.
    // The suit sends segment poses and its T-pose, not this project's capsules: the live
    // tracker sizes the body from the T-pose as MVNX's importer does, so the recording here
    // carries that body too (the motion is the shipped one's)
    let shipped_rec = human_tracker::suit_file::read_file(format!(
        "{}/../../data/humans/test_mocapbank.suit.mcap",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let origins = human_tracker::mvn::encode::t_pose_origins(&shipped_rec.body)
        .map(|(_, o)| nalgebra::Vector3::from(o.map(f64::from)));
    let mut as_sized = shipped_rec.clone();
    as_sized.body = human_tracker::mvnx::calibration_body(
        &[nalgebra::UnitQuaternion::identity(); 17],
        &origins,
    )
    .unwrap();
    let sized = tmp("live-base-person.suit.mcap");
    human_tracker::suit_file::write_file(&as_sized, &sized).unwrap();
    let base = twin_report(
        "live-base.json",
        RunArgs {
            cycles: Some(cycles),
            human: vec![sized],
            human_at: vec![AT.into()],
            ..lockstep_run(&shipped("human-hold-nsbm"))
        },
    );
    let port = free_udp_port();
    let ep = free_loopback_endpoint().unwrap();
    let (report, rec) = (tmp("live-run.json"), tmp("live-run.mcap"));
    let (_w, mut states) = observer(&ep);
    let watch = open(config_with(&[], std::slice::from_ref(&ep)).unwrap()).unwrap();
    let published = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let p2 = published.clone();
    let _bodies = twin_bus::on_key::<twin_protocol::BodyCapsules>(
        &watch,
        "twin/human/capsules/mvn0".into(),
        move |m, _| p2.lock().unwrap().push(m.unwrap()),
    )
    .unwrap();
    let mut run = spawn(live_run("human-hold-nsbm", port, &ep, cycles, &report, Some(&rec)).argv());
    // the suit streams from the run's first state on, its first frame at the run's start
    next_state(&mut states, Duration::from_secs(60));
    let mut suit = sender(port, &["--duration-s", "30"]);
    assert!(wait(&mut run, Duration::from_secs(120)).success());
    suit.0.kill().unwrap();
    let r = read_report(&report);
    let (h, hb) = (
        r.report.human.clone().expect("the live person"),
        base.report.human.clone().unwrap(),
    );
    println!(
        "closest: live {:.4} m ({} frames), recorded {:.4} m",
        h.min_distance_m, h.frames, hb.min_distance_m
    );
    assert_eq!(h.people, 1);
    assert!(h.frames > 400, "{h:?}");
    assert!(
        (h.min_distance_m - hb.min_distance_m).abs() < 0.01,
        "{h:?} against {hb:?}"
    );
    assert_eq!(r.report.limit_violations, 0);
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
    // the recording holds what the live tracker published, bit for bit
    let (keys, cut) = super::record::by_key(&std::fs::read(&rec).unwrap());
    assert_eq!(cut, None);
    let recorded: Vec<_> = keys["twin/human/capsules/mvn0"]
        .iter()
        .map(|m| match m {
            twin_protocol::AnyMessage::BodyCapsules(b) => b.clone(),
            other => panic!("{other:?}"),
        })
        .collect();
    let published = published.lock().unwrap().clone();
    assert!(recorded.len() > 100);
    assert_eq!(recorded, published[..recorded.len()]);
    // and it replays in lockstep into a controller, the people before the states of their time
    let ep2 = free_loopback_endpoint().unwrap();
    let mut ctl = spawn_silent(controller(connect_to(&ep2)).argv());
    let replay = twin::cli::ReplayArgs {
        zenoh: listen_on(&ep2),
        step: true,
        ..parsed(&[rec.to_str().unwrap()])
    };
    let o = Command::new(TWIN).args(replay.argv()).output().unwrap();
    let _ = ctl.0.kill();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("commands equal to the recording"), "{err}");
    assert!(
        err.contains("states of a real-time run were stepped"),
        "{err}"
    );
    println!("{err}");
}

#[test]
fn a_killed_sender_leaves_the_live_person_stale_and_the_arm_stops() {
    let _turn = real_time_turn();
    let port = free_udp_port();
    let ep = free_loopback_endpoint().unwrap();
    let report = tmp("live-killed.json");
    let (_w, mut states) = observer(&ep);
    let mut run = spawn(live_run("human-path-nsbm", port, &ep, 5000, &report, None).argv());
    next_state(&mut states, Duration::from_secs(60));
    let mut suit = sender(port, &["--duration-s", "30"]);
    // the sender dies 1.5 s of twin time into the run
    while next_state(&mut states, Duration::from_secs(60)).time_s < 1.5 {}
    suit.0.kill().unwrap();
    let _ = suit.0.wait();
    assert!(wait(&mut run, Duration::from_secs(120)).success());
    let r = read_report(&report);
    let h = r.report.human.clone().expect("the live person");
    assert!(h.time_stale_s > 2.0, "{h:?}");
    assert!(r.robot_errors.is_empty(), "{:?}", r.robot_errors);
    assert_eq!(r.report.limit_violations, 0);
    let v = tcp_speeds(&r);
    let fresh = median(v[500..1400].to_vec());
    let last = median(v[v.len() - 500..].to_vec());
    println!("end effector speed: fresh {fresh:.4} m/s, at the end {last:.6} m/s");
    assert!(fresh > 0.02, "{fresh}");
    assert!(
        v[v.len() - 500..].iter().all(|s| *s < 1e-4),
        "the arm stopped: {last}"
    );
}

/// `twin calibrate-suit`'s refusals name what is wrong before anything starts: too few poses
/// for a rigid fit, an endpoint that is no UDP one.
#[test]
fn calibrate_suit_refuses_what_cannot_calibrate() {
    for (extra, says) in [
        (&["--poses", "2"][..], "a rigid fit needs 3"),
        (&["--mvn", "tcp/127.0.0.1:9"][..], "reads MVN's UDP stream"),
        (&["--mvn", "udp/nowhere"][..], "--mvn"),
    ] {
        let o = Command::new(TWIN)
            .arg("calibrate-suit")
            .args(["--out", tmp("p.toml").to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{extra:?}: {err}");
    }
}
