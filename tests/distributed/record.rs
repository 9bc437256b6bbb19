//! Recording and replay through the real binary: a 60 s lockstep run recorded whole, a
//! recording killed mid-run readable up to its last chunk and repaired, the Python `mcap`
//! reader decoding every message by its ROS 2 definition, a replay into a live controller
//! reproducing the recorded commands bit for bit, and the recorder's bounded queue.

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use bridges::replay::{read_all, replay, Pace, ReplayConfig};
use twin_protocol::AnyMessage;

use super::*;

pub(crate) fn scenario(name: &str) -> String {
    format!("{}/../../data/scenarios/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// `twin run SCENARIO --lockstep --cycles N --record FILE`, to its end.
pub(crate) fn record_run(name: &str, cycles: usize, out: &Path) {
    let run = RunArgs {
        quiet: true,
        cycles: Some(cycles),
        record: Some(out.into()),
        ..lockstep_run(&scenario(name))
    };
    let status = Command::new(TWIN)
        .args(run.argv())
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
}

/// Every message of a recording by key, each decoded (a failure names the key).
pub(crate) fn by_key(bytes: &[u8]) -> (BTreeMap<String, Vec<AnyMessage>>, Option<String>) {
    let (all, cut) = read_all(bytes).unwrap();
    let mut out: BTreeMap<String, Vec<AnyMessage>> = BTreeMap::new();
    for (key, m) in all {
        let m = m.unwrap_or_else(|e| panic!("{key}: {e}"));
        out.entry(key).or_default().push(m);
    }
    (out, cut)
}

pub(crate) fn seqs(ms: &[AnyMessage]) -> Vec<u64> {
    ms.iter().map(|m| m.seq().unwrap()).collect()
}

pub(crate) fn summary_metadata(bytes: &[u8]) -> BTreeMap<String, String> {
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == bridges::record::METADATA_NAME)
        .expect("the recorder's metadata");
    mcap::read::metadata(bytes, index).unwrap().metadata
}

#[test]
fn a_60_s_lockstep_run_is_recorded_whole() {
    let out = tmp("sixty.mcap");
    record_run("plane-ogpm.toml", 60_000, &out);
    let bytes = std::fs::read(&out).unwrap();
    let (keys, cut) = by_key(&bytes);
    assert_eq!(cut, None);
    // states from seq 0, none missing: those the twin sent while it waited for a controller
    // (2 ms each), then the one the first command answered and one after each cycle
    let states = seqs(&keys["twin/robot/state"]);
    let last = *states.last().unwrap();
    assert_eq!(states, (0..=last).collect::<Vec<_>>());
    let commands = seqs(&keys["twin/robot/command"]);
    let first = commands[0];
    assert_eq!(
        last - first,
        60_000,
        "one state per cycle after the first command"
    );
    // the controller answered every state from then on, diagnostics with each
    assert_eq!(commands, (first..=last).collect::<Vec<_>>());
    let diagnostics = seqs(&keys["twin/controller/diagnostics"]);
    assert_eq!(diagnostics, commands);
    // the world came with every state
    assert_eq!(seqs(&keys["twin/world/obstacles"]), states);
    let meta = summary_metadata(&bytes);
    assert_eq!(meta["gaps"], "0");
    assert_eq!(meta["dropped"], "0");
    assert_eq!(meta["twin/robot/state.messages"], states.len().to_string());
    // chunked and indexed
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(
        summary.chunk_indexes.len() > 10,
        "{}",
        summary.chunk_indexes.len()
    );
    let stats = summary.stats.as_ref().unwrap();
    let count = |topic: &str| {
        let (id, _) = summary
            .channels
            .iter()
            .find(|(_, c)| c.topic == topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        stats.channel_message_counts[id] as usize
    };
    assert_eq!(count("/twin/robot/state"), states.len());
    assert_eq!(count("/twin/robot/command"), commands.len());
    // Foxglove's channels at 50 Hz of the twin's clock: 60 s, a frame every 20 ms
    for topic in ["/tf", "/scene"] {
        assert!(
            (3000..=3002).contains(&count(topic)),
            "{topic}: {}",
            count(topic)
        );
    }
    // the path every fifth frame
    assert!(
        (600..=601).contains(&count("/ee_path")),
        "{}",
        count("/ee_path")
    );
    assert_eq!(count("/robot_description"), 1);
    // the scenario rides along
    let attachments: Vec<_> = summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.clone())
        .collect();
    assert_eq!(attachments, ["scenario.toml"]);
}

#[test]
fn a_recording_killed_mid_run_is_readable_to_its_last_chunk_and_repairs() {
    let out = tmp("killed.mcap");
    let run = RunArgs {
        quiet: true,
        cycles: Some(100_000_000),
        record: Some(out.clone()),
        ..lockstep_run(&scenario("welding-nsbm.toml"))
    };
    let mut run = Proc(
        Command::new(TWIN)
            .args(run.argv())
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    // a few chunks on disk, then SIGKILL: no summary, no footer, a chunk cut in half
    let t0 = Instant::now();
    while std::fs::metadata(&out).map_or(0, |m| m.len()) < 3 * 256 * 1024 {
        assert!(t0.elapsed() < Duration::from_secs(60), "nothing recorded");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    run.0.kill().unwrap();
    run.0.wait().unwrap();
    let bytes = std::fs::read(&out).unwrap();
    assert!(mcap::Summary::read(&bytes).is_err() || mcap::Summary::read(&bytes).unwrap().is_none());
    let (keys, _cut) = by_key(&bytes);
    let states = &keys["twin/robot/state"];
    assert!(states.len() > 1000, "{} states readable", states.len());
    // what is readable is a whole prefix of the run
    assert_eq!(seqs(states), (0..states.len() as u64).collect::<Vec<_>>());

    // a repair onto its own input is refused (it would cut what is still readable), and the
    // cut file is left as it was
    let repair = |to: &Path| {
        Command::new(TWIN)
            .args(repair_of(&out, to).argv())
            .output()
            .unwrap()
    };
    let in_place = repair(&out);
    assert!(!in_place.status.success());
    let err = String::from_utf8_lossy(&in_place.stderr);
    assert!(err.contains("give --out another path"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), bytes);

    let fixed = tmp("killed-fixed.mcap");
    let repaired = repair(&fixed);
    assert!(
        repaired.status.success(),
        "{}",
        String::from_utf8_lossy(&repaired.stderr)
    );
    let fixed_bytes = std::fs::read(&fixed).unwrap();
    let (fixed_keys, cut) = by_key(&fixed_bytes);
    assert_eq!(cut, None);
    assert_eq!(fixed_keys["twin/robot/state"].len(), states.len());
    let meta = summary_metadata(&fixed_bytes);
    assert_eq!(meta["gaps"], "0");
    assert!(meta.contains_key("repaired"));
    assert_eq!(meta["twin/robot/state.messages"], states.len().to_string());
}

#[test]
fn the_python_mcap_reader_decodes_every_message_by_its_ros2_definition() {
    let Some(python) = python_or_skip("`mcap` and `mcap-ros2-support`") else {
        return;
    };
    let out = tmp("python.mcap");
    record_run("human-path-nsbm.toml", 2000, &out);
    let script = format!(
        "{}/../../tests/python/read_recording.py",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = Command::new(python).arg(script).arg(&out).output().unwrap();
    let stdout = succeeded(&o);
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let channels = report["channels"].as_object().unwrap();
    let (keys, _) = by_key(&std::fs::read(&out).unwrap());
    // the contract's keys, and Foxglove's own channels beside them
    assert_eq!(channels.len(), keys.len() + 4, "{channels:?}");
    for (key, ms) in &keys {
        let c = &channels[&format!("/{key}")];
        assert_eq!(c["decoded"].as_u64().unwrap(), ms.len() as u64, "{key}");
        assert!(c["schema"].as_str().unwrap().starts_with("twin_msgs/msg/"));
    }
    for (topic, schema) in [
        ("/tf", "foxglove.FrameTransforms"),
        ("/scene", "foxglove.SceneUpdate"),
        ("/ee_path", "foxglove.PosesInFrame"),
        ("/robot_description", "std_msgs/msg/String"),
    ] {
        assert_eq!(channels[topic]["schema"], schema);
    }
    // 2000 cycles at 50 Hz of the twin's clock: a frame every 20 cycles
    let frames = channels["/scene"]["decoded"].as_u64().unwrap();
    assert!((100..=102).contains(&frames), "{frames}");
    assert_eq!(channels["/robot_description"]["decoded"], 1);
    assert_eq!(
        report["scene_entities"],
        serde_json::json!(["arm", "closest/person1", "obstacles", "person/person1"])
    );
    // a cylinder per arm capsule (the spheres cap them)
    assert_eq!(
        report["arm_cylinders"].as_u64().unwrap() as usize,
        twin_model::RobotCapsules::panda().len()
    );
    let children: Vec<String> = serde_json::from_value(report["tf_children"].clone()).unwrap();
    assert_eq!(
        children,
        (1..=8)
            .map(|i| format!("panda_link{i}"))
            .collect::<Vec<_>>()
    );
    assert!(report["urdf_links"].as_u64().unwrap() >= 8);
    // field values as Python decoded them, against ours
    let states = &keys["twin/robot/state"];
    let AnyMessage::RobotState(last) = states.last().unwrap() else {
        panic!()
    };
    let py_q: Vec<f64> = serde_json::from_value(report["last_state_position"].clone()).unwrap();
    assert_eq!(py_q, last.q.to_vec());
    assert_eq!(report["last_state_seq"].as_u64().unwrap(), last.seq);
    let person = keys.keys().find(|k| k.contains("human/capsules/")).unwrap();
    let AnyMessage::BodyCapsules(b) = keys[person].last().unwrap() else {
        panic!()
    };
    assert_eq!(
        report["last_capsules_count"].as_u64().unwrap(),
        b.capsules.len() as u64
    );
}

#[test]
fn replay_into_a_controller_in_lockstep_reproduces_the_recorded_commands_bit_for_bit() {
    let out = tmp("replay.mcap");
    record_run("plane-ogpm.toml", 5000, &out);
    let (keys, _) = by_key(&std::fs::read(&out).unwrap());
    let recorded: Vec<_> = keys["twin/robot/command"]
        .iter()
        .map(|m| match m {
            AnyMessage::JointVelocityCommand(c) => *c,
            _ => panic!(),
        })
        .collect();

    // a controller with no scenario of its own, on another prefix: it runs the scenario the
    // replay serves from the recording
    let ep = free_loopback_endpoint().unwrap();
    let session = open(config_with(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let ctl = controller(ZenohArgs {
        prefix: "replayed".into(),
        ..connect_to(&ep)
    });
    let mut ctl = Proc(
        Command::new(TWIN)
            .args(ctl.argv())
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let cfg = ReplayConfig {
        file: out.clone(),
        keys: vec![],
        pace: Pace::Step {
            timeout: Duration::from_secs(20),
        },
        prefix: Some(Prefix::new("replayed").unwrap()),
        serve_scenario: true,
    };
    let stats = replay(&session, &cfg, &stop).unwrap();
    let _ = ctl.0.kill();
    assert_eq!(stats.commands.len(), recorded.len());
    for (live, rec) in stats.commands.iter().zip(&recorded) {
        assert_eq!(live.seq, rec.seq);
        let bits = |c: &JointVelocityCommand| c.dq.map(f64::to_bits);
        assert_eq!(bits(live), bits(rec), "command {}", rec.seq);
    }
    // the recorded commands themselves were not published: only state and world
    assert!(stats
        .published
        .keys()
        .all(|k| !k.ends_with("robot/command")));
    assert_eq!(
        stats.published["replayed/robot/state"] as usize,
        keys["twin/robot/state"].len()
    );
}

/// `twin replay --step` of a recording with a person: each person's frame goes out before the
/// state of its time, so a controller in lockstep answers every state as it did when
/// recorded, and the replay says so.
#[test]
fn replay_step_of_a_run_with_a_person_reproduces_every_command_and_says_so() {
    let out = tmp("replay-person.mcap");
    // the default run's scenario with its person
    record_run("human-path-nsbm.toml", 4000, &out);
    let (keys, _) = by_key(&std::fs::read(&out).unwrap());
    let commands = keys["twin/robot/command"].len();
    assert!(keys.keys().any(|k| k.contains("human/capsules/")));
    let ep = free_loopback_endpoint().unwrap();
    let ctl = controller(ZenohArgs {
        prefix: "replayed-person".into(),
        ..connect_to(&ep)
    });
    let mut ctl = Proc(
        Command::new(TWIN)
            .args(ctl.argv())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let replay = twin::cli::ReplayArgs {
        zenoh: ZenohArgs {
            prefix: "replayed-person".into(),
            ..listen_on(&ep)
        },
        step: true,
        ..parsed(&[out.to_str().unwrap()])
    };
    let o = Command::new(TWIN).args(replay.argv()).output().unwrap();
    let _ = ctl.0.kill();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let line = format!(
        "{commands} of {commands} commands equal to the recording (largest difference 0e0 rad/s)"
    );
    assert!(err.contains(&line), "`{line}` not in: {err}");
}

/// `twin run plane-ogpm --quiet --cycles 20000 --listen EP`: a real-time run to record.
fn live_run(ep: &str) -> RunArgs {
    RunArgs {
        file: Some(scenario("plane-ogpm.toml").into()),
        quiet: true,
        cycles: Some(20000),
        listen: vec![ep.into()],
        ..defaults()
    }
}

#[test]
fn the_recorder_node_counts_what_its_full_queue_dropped() {
    let _turn = real_time_turn();
    let ep = free_loopback_endpoint().unwrap();
    let _run = spawn_silent(live_run(&ep).argv());
    std::thread::sleep(Duration::from_millis(500));
    // a queue of one sample: the four messages of a cycle arrive together, most are dropped
    let out = tmp("dropping.mcap");
    let record = RecordArgs {
        queue: 1,
        duration_s: Some(2.0),
        ..record_from(&ep, &out)
    };
    let o = Command::new(TWIN).args(record.argv()).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let bytes = std::fs::read(&out).unwrap();
    let meta = summary_metadata(&bytes);
    let num = |k: &str| meta[k].parse::<u64>().unwrap();
    assert!(num("dropped") > 0, "{meta:?}");
    assert!(
        stderr.contains(&format!("{} dropped", num("dropped"))),
        "{stderr}"
    );
    // a dropped sample is a hole in its key's sequence, unless it was the last; it is the
    // recorder's own drop, counted by key. What the run's real-time publishers (Drop
    // congestion control) let zenoh drop on a loaded machine is lost on the way: not the
    // recorder's, and named in its report, run by run
    assert!(
        num("gaps") > 0 && num("gaps") <= num("dropped") + num("lost"),
        "{meta:?}"
    );
    let per_key = |suffix: &str| -> u64 {
        meta.iter()
            .filter(|(k, _)| k.ends_with(suffix))
            .map(|(_, v)| v.parse::<u64>().unwrap())
            .sum()
    };
    assert_eq!(per_key(".dropped"), num("dropped"), "{meta:?}");
    assert_eq!(per_key(".lost"), num("lost"), "{meta:?}");
    assert!(
        stderr.contains(&format!("({} lost on the way,", num("lost"))),
        "{stderr}"
    );
    assert_eq!(
        num("lost") > 0,
        stderr.contains("lost on the way (zenoh dropped them before the recorder's subscriber)"),
        "{stderr}"
    );
    // what was kept decodes, in order per key
    let (keys, cut) = by_key(&bytes);
    assert_eq!(cut, None);
    let states = seqs(&keys["twin/robot/state"]);
    assert!(states.windows(2).all(|w| w[1] > w[0]));
}

#[test]
fn a_recorder_that_waits_for_room_loses_nothing_and_stops_when_asked() {
    let _turn = real_time_turn();
    let ep = free_loopback_endpoint().unwrap();
    let _run = spawn_silent(live_run(&ep).argv());
    std::thread::sleep(Duration::from_millis(500));
    // a queue of one sample, and the callbacks wait for room instead of dropping
    let out = tmp("blocking.mcap");
    let record = RecordArgs {
        queue: 1,
        block_when_full: true,
        duration_s: Some(1.5),
        ..record_from(&ep, &out)
    };
    let mut rec = Proc(
        Command::new(TWIN)
            .args(record.argv())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = rec.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the recorder did not stop"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success());
    let bytes = std::fs::read(&out).unwrap();
    let meta = summary_metadata(&bytes);
    assert_eq!(meta["dropped"], "0", "{meta:?}");
    let (keys, cut) = by_key(&bytes);
    assert_eq!(cut, None);
    assert!(keys["twin/robot/state"].len() > 100);
}

/// A guiding run recorded: the operator's wrench and body travel like every other message,
/// and the sensor's readings carry the handle's weight and the operator's push.
#[test]
fn a_guiding_run_records_the_operator_and_the_sensor() {
    let out = tmp("guiding.mcap");
    record_run("guide-triangle-xy.toml", 3000, &out);
    let (keys, cut) = by_key(&std::fs::read(&out).unwrap());
    assert!(cut.is_none());
    let ops = &keys["twin/operator/wrench"];
    assert!(ops.len() >= 3000, "{}", ops.len());
    assert!(keys.contains_key("twin/human/capsules/operator"));
    let AnyMessage::OperatorWrench(late) = &ops[2500] else {
        panic!()
    };
    // 2.5 s in, the operator pulls the handle along the path
    assert!(late.force.iter().any(|f| f.abs() > 0.1), "{late:?}");
    let AnyMessage::Wrench(w) = keys["twin/robot/wrench"].last().unwrap() else {
        panic!()
    };
    // the handle (0.25 kg) beyond the sensor: about 2.5 N of weight in the reading
    let f = nalgebra::Vector3::from(w.force).norm();
    assert!((1.5..4.5).contains(&f), "{w:?}");
}

/// A recording the fuzzer made (a chunk whose records ask the mcap crate for 52 GiB, which
/// aborted the process) is repaired up to its bad chunk by the real binary: the command ends
/// normally, says where and why it stopped, and the repaired file reads to its end and keeps
/// the reason in its metadata.
#[test]
fn a_malformed_recording_is_repaired_up_to_its_bad_record_not_aborted_on() {
    let bad = format!(
        "{}/../../tests/fuzz/regressions/recording/crash-b2c204f7175fc332f118e27ae879210cabb7a878",
        env!("CARGO_MANIFEST_DIR")
    );
    let fixed = tmp("fuzzed-fixed.mcap");
    let o = Command::new(TWIN)
        .args(repair_of(Path::new(&bad), &fixed).argv())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("was cut: a chunk's record"), "{err}");
    // (the fuzzer's bytes need not decode as messages: only the file's structure is checked)
    let bytes = std::fs::read(&fixed).unwrap();
    let (all, cut) = read_all(&bytes).unwrap();
    assert_eq!(cut, None);
    // the bad chunk is the input's first (at byte 3763): nothing before it holds a message,
    // and the repaired file says where and why the input ended
    assert!(all.is_empty(), "{} messages", all.len());
    let meta = summary_metadata(&bytes);
    assert!(
        meta["repaired"].contains("at byte 3763"),
        "{:?}",
        meta.get("repaired")
    );
}

/// The soak's recording counted 228 "gaps" on `robot/command` that were states no controller
/// answered (stale ones it refused), and could not have told them from messages zenoh lost:
/// every publisher now numbers its puts (the origin attached to each message), and the recorder
/// names a hole in one publisher's count, by key, publisher and count, apart from the holes in
/// the sequence numbers.
#[test]
fn the_recorder_names_a_message_lost_on_the_way_apart_from_a_state_nobody_answered() {
    use bridges::node::{summary_line, RecordConfig, Recording};
    use std::sync::Arc;
    use twin_protocol::Origin;
    let session = open(config_with(&[], &[]).unwrap()).unwrap();
    let prefix = Prefix::new("lost-on-the-way").unwrap();
    let out = tmp("lost-on-the-way.mcap");
    let mut cfg = RecordConfig::new(&out, prefix.clone());
    cfg.foxglove_hz = None;
    let rec = Recording::start(&session, cfg).unwrap();

    // the project's publisher numbers what it puts from 0, under an id of its own
    let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
    let s2 = seen.clone();
    let key = prefix.key(&topics::ROBOT_COMMAND);
    let _watch = session
        .declare_subscriber(key.clone())
        .callback(move |s| {
            let o = s
                .attachment()
                .and_then(|a| Origin::from_bytes(&a.to_bytes()));
            s2.lock().unwrap().push(o);
        })
        .wait()
        .unwrap();
    let command = |seq| JointVelocityCommand {
        seq,
        controller_id: 1,
        stamp: Stamp::default(),
        dq: [0.0; 7],
        finished: false,
    };
    let mut ours = twin_bus::Pub::new(&session, &prefix, &topics::ROBOT_COMMAND).unwrap();
    for seq in [1, 2, 3] {
        ours.put(&command(seq)).unwrap();
    }
    let origins = std::mem::take(&mut *seen.lock().unwrap());
    let first = origins[0].expect("an origin on the message");
    assert_eq!(
        origins,
        (0..3)
            .map(|count| Some(Origin { count, ..first }))
            .collect::<Vec<_>>()
    );

    // another publisher on the key: states 6 and 7 unanswered (sequence gaps), its message
    // numbered 2 lost on the way
    let p = session
        .declare_publisher(key.clone())
        .encoding(twin_protocol::encoding::<JointVelocityCommand>())
        .wait()
        .unwrap();
    let mut buf = Vec::new();
    for (seq, count) in [(4, 0), (5, 1), (8, 3), (9, 4)] {
        twin_protocol::encode(&command(seq), &mut buf);
        let origin = Origin {
            publisher: 99,
            count,
        };
        p.put(buf.clone())
            .attachment(origin.to_bytes().to_vec())
            .wait()
            .unwrap();
    }
    let stats = rec.stop().unwrap();
    let k = &stats.keys[&key];
    assert_eq!(
        (k.messages, k.gaps, k.lost, k.dropped),
        (7, 2, 1, 0),
        "{k:?}"
    );
    assert_eq!(
        (
            k.lost_runs[0].publisher,
            k.lost_runs[0].first,
            k.lost_runs[0].count
        ),
        (99, 2, 1)
    );
    let line = summary_line(&stats, &out);
    assert!(
        line.contains("(1 lost on the way, 0 dropped, 2 sequence gaps)")
            && line.contains(&format!(
                "lost on the way (zenoh dropped them before the recorder's subscriber): {key}: \
                 publisher 0000000000000063: messages 2..=2 (1)"
            )),
        "{line}"
    );
    let meta = summary_metadata(&std::fs::read(&out).unwrap());
    assert_eq!(meta[&format!("{key}.lost")], "1");
}

/// `twin run SCENARIO --lockstep --repeatable --cycles N --record OUT`, to its end; the file.
fn repeatable_run(name: &str, cycles: usize, out: &Path) -> Vec<u8> {
    let run = RunArgs {
        quiet: true,
        cycles: Some(cycles),
        record: Some(out.into()),
        repeatable: true,
        ..lockstep_run(&scenario(name))
    };
    let o = Command::new(TWIN).args(run.argv()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read(out).unwrap()
}

/// Two recordings equal byte for byte, or a failure naming the first message that differs.
fn assert_same_file(what: &str, a: &[u8], b: &[u8]) {
    if a == b {
        return;
    }
    let (ma, _) = read_all(a).unwrap();
    let (mb, _) = read_all(b).unwrap();
    let first = ma
        .iter()
        .zip(&mb)
        .position(|(x, y)| x.0 != y.0 || format!("{:?}", x.1) != format!("{:?}", y.1));
    panic!(
        "{what}: {} and {} bytes, {} and {} messages; the first that differs: {:?}",
        a.len(),
        b.len(),
        ma.len(),
        mb.len(),
        first.map(|i| (i, &ma[i], mb.get(i)))
    );
}

/// What copper-rs promises of a deterministic run (A == A): the same lockstep run with
/// `--repeatable`, recorded twice, gives two MCAP files equal byte for byte. A person, the
/// simulated operator and the Foxglove scene all in it; a difference is named by the first
/// message it is in.
#[test]
fn a_repeatable_lockstep_run_records_the_same_file_twice() {
    for (name, cycles) in [
        ("human-path-nsbm.toml", 2500),
        ("guide-triangle-xy.toml", 1500),
    ] {
        let a = repeatable_run(name, cycles, &tmp(&format!("repeat-a-{name}.mcap")));
        let b = repeatable_run(name, cycles, &tmp(&format!("repeat-b-{name}.mcap")));
        assert_same_file(name, &a, &b);
        // a run, not an empty file: the states, their commands and the people in it
        let (keys, cut) = by_key(&a);
        assert_eq!(cut, None);
        assert!(keys["twin/robot/state"].len() >= cycles, "{name}");
        assert!(keys["twin/robot/command"].len() >= cycles - 10, "{name}");
        assert!(keys.keys().any(|k| k.contains("human/capsules/")), "{name}");
    }
}

/// And A == replay(A): the repeatable recording replayed with `--step` into a repeatable
/// controller and recorded again by a repeatable recorder gives the same file: the same
/// commands and diagnostics, the same people and scene, byte for byte. The three share one
/// session in this process, each subscribed before the replay's first message (the
/// controller's subscription seen before the recorder's, which matches everything, exists).
#[test]
fn a_repeatable_recording_replayed_through_the_controller_records_the_same_file() {
    use std::sync::Arc;
    use twin_bus::zenoh::Wait;
    let name = "human-path-nsbm.toml";
    let a_path = tmp("replay-a.mcap");
    let a = repeatable_run(name, 2000, &a_path);
    let session = open(config_with(&[], &[]).unwrap()).unwrap();
    let prefix = Prefix::default();
    let stop = Arc::new(AtomicBool::new(false));
    let mut node = controller::node::NodeConfig::new(
        twin_world::Scenario::from_file(std::path::Path::new(&scenario(name))).unwrap(),
        prefix.clone(),
    );
    node.repeatable = true;
    let (s2, stop2) = (session.clone(), stop.clone());
    let ctl = std::thread::spawn(move || controller::node::run(&s2, &node, &stop2));
    // the controller has subscribed once the state key has a subscriber (nothing else here
    // subscribes to it yet)
    let probe = session
        .declare_publisher(prefix.key(&topics::ROBOT_STATE))
        .wait()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(60);
    while !probe.matching_status().wait().unwrap().matching() {
        assert!(Instant::now() < until, "the controller did not subscribe");
        std::thread::sleep(Duration::from_millis(10));
    }
    drop(probe);
    let b_path = tmp("replay-b.mcap");
    let mut cfg = bridges::RecordConfig::new(&b_path, prefix.clone());
    cfg.overflow = bridges::Overflow::Block;
    cfg.repeatable = true;
    let rec = bridges::Recording::start(&session, cfg).unwrap();
    let replayed = ReplayConfig {
        file: a_path.clone(),
        keys: vec![],
        pace: Pace::Step {
            timeout: Duration::from_secs(20),
        },
        prefix: None,
        serve_scenario: true,
    };
    let stats = replay(&session, &replayed, &AtomicBool::new(false)).unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    ctl.join().unwrap().unwrap();
    rec.stop().unwrap();
    assert!(stats.commands.len() >= 1990, "{}", stats.commands.len());
    assert_same_file("replayed", &a, &std::fs::read(&b_path).unwrap());
}
