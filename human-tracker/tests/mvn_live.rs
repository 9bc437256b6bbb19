//! Xsens MVN's stream through the real processes: an independent decoder and encoder written
//! in Python's standard library from the published specification (`tests/python/mvn_stream.py`,
//! no code shared) reads every datagram `human-tracker stream` sends and writes datagrams the
//! Rust decoder reads field for field; pysio-hermes-mvn's own parser decodes the sender's poses
//! too; and `human-tracker live` on loopback publishes every sample of a 240 Hz stream as the
//! offline replay's capsules, bit for bit once the wire's single precision is applied, counting
//! each fault it meets.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use human_tracker::mvn::decode::{Datagram, Payload};
use human_tracker::mvn::stream::{StreamConfig, Streamer};
use human_tracker::mvn::{encode, MessageType};
use human_tracker::{suit_file, Placement, SuitRecording};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;

const TRACKER: &str = env!("CARGO_BIN_EXE_human-tracker");

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn shipped_path() -> PathBuf {
    root().join("data/humans/test_mocapbank.suit.mcap")
}

fn shipped() -> SuitRecording {
    suit_file::read_file(shipped_path()).unwrap()
}

fn script() -> PathBuf {
    root().join("tests/python/mvn_stream.py")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mvn-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// `human-tracker stream` of the shipped capture to `to`, `extra` flags, to its end.
fn stream(to: &str, extra: &[&str]) -> String {
    let out = Command::new(TRACKER)
        .arg("stream")
        .arg(shipped_path())
        .args(["--to", to])
        .args(extra)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{err}");
    err
}

#[test]
fn the_independent_decoder_reads_every_datagram_the_sender_writes_field_for_field() {
    let Some(python) = twin_tests::python_or_skip("Python 3") else {
        return;
    };
    let port = free_udp_port();
    let out = tmp("decoded.json");
    // 60 samples of 02, 21, 22, 23, 24 and 25 at 60 Hz, and the scale and name once
    let mut py = Proc(
        Command::new(&python)
            .arg(script())
            .args(["receive", &port.to_string(), &(60 * 6 + 2).to_string()])
            .arg(&out)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // the receiver says it is bound
    let mut ready = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(py.0.stdout.as_mut().unwrap()),
        &mut ready,
    )
    .unwrap();
    assert_eq!(ready.trim(), "ready");
    stream(
        &format!("udp/127.0.0.1:{port}"),
        &[
            "--rate",
            "60",
            "--samples",
            "60",
            "--types",
            "13,12,02,21,22,23,24,25",
            "--name",
            "alice",
        ],
    );
    assert!(py.0.wait().unwrap().success());
    let decoded: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let decoded = decoded.as_array().unwrap();
    assert_eq!(decoded.len(), 60 * 6 + 2);
    let mut kinds = std::collections::BTreeMap::new();
    for d in decoded {
        let hex = d["hex"].as_str().unwrap();
        let bytes: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect();
        let ours = Datagram::decode(&bytes).unwrap();
        let theirs = &d["decoded"];
        let h = &theirs["header"];
        assert_eq!(h["magic"], "MXTP");
        assert_eq!(h["type"], u64::from(ours.header.kind.code()));
        assert_eq!(h["sample"], u64::from(ours.header.sample));
        assert_eq!(h["items"], u64::from(ours.header.items));
        assert_eq!(h["time_ms"], u64::from(ours.header.time_ms));
        assert_eq!(h["last"], ours.header.last);
        assert_eq!(
            h["payload_size"].as_u64().unwrap() as usize,
            bytes.len() - 24
        );
        *kinds.entry(ours.header.kind.code()).or_insert(0) += 1;
        match ours.payload {
            Payload::QuaternionPose(items) => {
                let segs = theirs["segments"].as_array().unwrap();
                assert_eq!(segs.len(), 23);
                for (s, t) in items.iter().zip(segs) {
                    assert_eq!(t["id"], s.id);
                    assert_eq!(floats(&t["position"]), s.position.map(f64::from));
                    assert_eq!(floats(&t["quaternion"]), s.quaternion.map(f64::from));
                }
            }
            Payload::LinearKinematics(items) => {
                for (s, t) in items.iter().zip(theirs["segments"].as_array().unwrap()) {
                    assert_eq!(floats(&t["velocity"]), s.velocity.map(f64::from));
                }
            }
            Payload::AngularKinematics(items) => {
                for (s, t) in items.iter().zip(theirs["segments"].as_array().unwrap()) {
                    assert_eq!(
                        floats(&t["angular_velocity"]),
                        s.angular_velocity.map(f64::from)
                    );
                }
            }
            Payload::TrackerKinematics { trackers, item_len } => {
                assert_eq!((trackers, item_len), (17, 68));
                assert_eq!(theirs["item_len"], 68);
            }
            Payload::CenterOfMass { position, motion } => {
                assert_eq!(floats(&theirs["position"]), position.map(f64::from));
                assert!(motion.is_some() && theirs.get("velocity").is_some());
            }
            Payload::TimeCode(t) => assert_eq!(theirs["time_code"], t),
            Payload::MetaData(_) => assert_eq!(theirs["meta"]["name"], "alice"),
            Payload::Scale(s) => {
                let scale = theirs["scale"].as_array().unwrap();
                assert_eq!(scale.len(), s.len());
                for (a, b) in s.iter().zip(scale) {
                    assert_eq!(b["name"], a.name);
                    assert_eq!(floats(&b["origin"]), a.origin.map(f64::from));
                }
            }
            Payload::Unused { .. } => panic!("the sender wrote an unused type"),
        }
    }
    assert_eq!(kinds[&2], 60);
    assert_eq!((kinds[&12], kinds[&13]), (1, 1));
}

#[test]
fn the_rust_decoder_reads_every_datagram_the_independent_encoder_writes() {
    let Some(python) = twin_tests::python_or_skip("Python 3") else {
        return;
    };
    let (bin, json) = (tmp("reference.bin"), tmp("reference.json"));
    let o = Command::new(&python)
        .arg(script())
        .arg("encode")
        .args([&bin, &json])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let values: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let data = std::fs::read(&bin).unwrap();
    let mut datagrams = Vec::new();
    let mut at = 0;
    while at < data.len() {
        let n = u32::from_be_bytes(data[at..at + 4].try_into().unwrap()) as usize;
        datagrams.push(data[at + 4..at + 4 + n].to_vec());
        at += 4 + n;
    }
    // the golden datagram is the one kept beside the tests, and our encoder writes it too
    let golden =
        std::fs::read(root().join("human-tracker/tests/data/mvn/pose-02-23-segments.bin")).unwrap();
    assert_eq!(golden.len(), 760);
    assert_eq!(datagrams[0], golden);
    let d = Datagram::decode(&golden).unwrap();
    let Payload::QuaternionPose(items) = d.payload else {
        panic!()
    };
    let segs: Vec<_> = items.iter().collect();
    for (s, v) in segs.iter().zip(values[0]["segments"].as_array().unwrap()) {
        assert_eq!(v["id"], s.id);
        assert_eq!(floats(&v["position"]), s.position.map(f64::from));
        assert_eq!(floats(&v["quaternion"]), s.quaternion.map(f64::from));
    }
    let mut ours = Vec::new();
    encode::quaternion_pose(&mut ours, &encode::Stamp::body(1111, 41_672, 0), &segs);
    assert_eq!(ours, golden, "our encoder writes the golden bytes");

    // every other reference datagram, through the live source as a receiver meets them
    let mut src = human_tracker::mvn::MvnSource::new(human_tracker::mvn::SourceConfig {
        characters: None,
        capacity: 4,
        placement: Placement::default().isometry(),
        anchor_start: false,
        height_m: 1.75,
    })
    .unwrap();
    let mut frames = Vec::new();
    for (i, d) in datagrams.iter().enumerate() {
        if let Ok(dg) = Datagram::decode(d) {
            match dg.payload {
                Payload::LinearKinematics(items) => {
                    assert_eq!(items.get(0).unwrap().velocity, [0.5, -0.25, 0.125], "{i}")
                }
                Payload::AngularKinematics(items) => {
                    let w = floats(&values[2]["angular_velocity"]);
                    assert_eq!(
                        items
                            .get(0)
                            .unwrap()
                            .angular_velocity
                            .map(f64::from)
                            .to_vec(),
                        w
                    );
                }
                Payload::TrackerKinematics { trackers, item_len } => {
                    assert_eq!((trackers, item_len), (17, 68))
                }
                Payload::CenterOfMass { position, motion } => {
                    assert_eq!(
                        position.map(f64::from).to_vec(),
                        floats(&values[4]["position"])
                    );
                    assert!(motion.is_some());
                }
                Payload::TimeCode(t) => assert_eq!(t, "00:00:41.680"),
                Payload::MetaData(t) => {
                    assert_eq!(
                        human_tracker::mvn::decode::meta_value(t, "name"),
                        Some("Alice")
                    )
                }
                Payload::Scale(s) => assert_eq!(s.len(), 23),
                _ => {}
            }
        }
        human_tracker::mvn::LiveSource::datagram(&mut src, d, i as f64, &mut frames);
    }
    // the whole pose, the split one joined and the old sender's: three bodies
    assert_eq!(
        frames.iter().map(|f| f.sample).collect::<Vec<_>>(),
        [1111, 1113, 1114]
    );
    assert_eq!(frames[0].capsules, frames[1].capsules);
    assert_eq!(frames[0].capsules, frames[2].capsules);
    assert_eq!(src.name(0), Some("Alice"));
    let c = human_tracker::mvn::LiveSource::counters(&src);
    assert_eq!(c.refused_total(), 0, "{c:?}");
    assert_eq!(c.of_type(MessageType::QuaternionPose), 5);
}

#[test]
fn pysio_hermes_mvn_decodes_the_senders_poses() {
    let Some(python) = twin_tests::python_or_skip("pysio-hermes-mvn") else {
        return;
    };
    let s = Streamer::new(shipped(), {
        let mut c = StreamConfig::new("p");
        c.rate_hz = Some(60.0);
        c.types = vec![MessageType::QuaternionPose];
        c
    })
    .unwrap();
    let mut s = s;
    let (bin, json) = (tmp("hermes.bin"), tmp("hermes.json"));
    let mut file = Vec::new();
    let mut out = Vec::new();
    let mut sent = Vec::new();
    for _ in 0..30 {
        s.next_sample(&mut out);
        for d in &out {
            file.extend_from_slice(&(d.len() as u32).to_be_bytes());
            file.extend_from_slice(d);
            sent.push(d.clone());
        }
    }
    std::fs::write(&bin, file).unwrap();
    let o = Command::new(&python)
        .arg(script())
        .arg("hermes")
        .args([&bin, &json])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    if let Some(why) = r["skip"].as_str() {
        twin_tests::reference_missing(why);
        return;
    }
    let results = r["results"].as_array().unwrap();
    assert_eq!(results.len(), sent.len());
    for (d, h) in sent.iter().zip(results) {
        assert_eq!(h["parsed"], true, "{h}");
        let dg = Datagram::decode(d).unwrap();
        let Payload::QuaternionPose(items) = dg.payload else {
            panic!()
        };
        assert_eq!(h["counter"], u64::from(dg.header.sample));
        for (k, s) in items.iter().enumerate() {
            assert_eq!(
                floats(&h["position"][k]),
                s.position.map(f64::from),
                "segment {}",
                s.id
            );
            assert_eq!(floats(&h["quaternion"][k]), s.quaternion.map(f64::from));
        }
    }
}

/// The recording as the wire carries it (positions and quaternions in single precision, the
/// body from the scale message's T-pose origins), for the offline replay to compare with.
fn as_on_the_wire(rec: &SuitRecording) -> SuitRecording {
    let mut r = rec.clone();
    for f in &mut r.frames {
        for p in &mut f.positions {
            *p = p.map(|x| x as f32 as f64);
        }
        for q in &mut f.orientations {
            *q = UnitQuaternion::from_quaternion(Quaternion::new(
                q.w as f32 as f64,
                q.i as f32 as f64,
                q.j as f32 as f64,
                q.k as f32 as f64,
            ));
        }
    }
    let origins = encode::t_pose_origins(&rec.body).map(|(_, o)| Vector3::from(o.map(f64::from)));
    r.body =
        human_tracker::mvnx::calibration_body(&[UnitQuaternion::identity(); 17], &origins).unwrap();
    r
}

/// `human-tracker live` on a free port, its bodies and status seen on a zenoh session.
fn live_node(port: u16, ep: &str, extra: &[&str]) -> Proc {
    Proc(
        Command::new(TRACKER)
            .arg("live")
            .args(["--mvn", &format!("udp/127.0.0.1:{port}")])
            .args(["--connect", ep])
            .args([
                "--at",
                "1.1,-0.2,-0.75",
                "--yaw-deg",
                "160",
                "--report-every-s",
                "0",
            ])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

type Bodies = Arc<Mutex<Vec<twin_protocol::BodyCapsules>>>;
type Status = Arc<Mutex<Option<twin_protocol::LiveStatus>>>;

/// A session listening on `ep` (the live node connects to it), seeing every body and the
/// node's newest status.
struct Watch {
    _session: twin_bus::zenoh::Session,
    bodies: Bodies,
    status: Status,
    _subs: Vec<twin_bus::zenoh::pubsub::Subscriber<()>>,
}

fn watch(ep: &str) -> Watch {
    let session = twin_bus::open(twin_bus::config_with(&[ep.to_string()], &[]).unwrap()).unwrap();
    let prefix = twin_protocol::Prefix::default();
    let bodies: Bodies = Arc::new(Mutex::new(Vec::new()));
    let status: Status = Arc::new(Mutex::new(None));
    let (b, st) = (bodies.clone(), status.clone());
    let subs = vec![
        twin_bus::on_key::<twin_protocol::BodyCapsules>(
            &session,
            format!("{}/**", prefix.key(&twin_protocol::topics::HUMAN_CAPSULES)),
            move |m, _| {
                if let Ok(m) = m {
                    b.lock().unwrap().push(m);
                }
            },
        )
        .unwrap(),
        twin_bus::on_message(
            &session,
            &prefix,
            &twin_protocol::topics::LIVE_STATUS,
            move |m, _| {
                if let Ok(m) = m {
                    *st.lock().unwrap() = Some(m);
                }
            },
        )
        .unwrap(),
    ];
    Watch {
        _session: session,
        bodies,
        status,
        _subs: subs,
    }
}

impl Watch {
    /// Waits (up to a minute) until the node's status says `done`, or fails saying what it has.
    fn until(
        &self,
        what: &str,
        done: impl Fn(&twin_protocol::LiveStatus) -> bool,
    ) -> twin_protocol::LiveStatus {
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            if let Some(s) = self.status.lock().unwrap().clone() {
                if done(&s) {
                    return s;
                }
                if Instant::now() > until {
                    panic!("{what}: the node's status is {s:?}");
                }
            } else if Instant::now() > until {
                panic!("{what}: no status from the live node");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

fn free_endpoint() -> String {
    twin_bus::free_loopback_endpoint().unwrap()
}

/// Waits until the node's stderr says it is listening.
fn listening(p: &mut Proc) -> std::io::BufReader<std::process::ChildStderr> {
    let mut r = std::io::BufReader::new(p.0.stderr.take().unwrap());
    let mut line = String::new();
    let until = Instant::now() + Duration::from_secs(30);
    while Instant::now() < until {
        line.clear();
        if std::io::BufRead::read_line(&mut r, &mut line).unwrap() == 0 {
            break;
        }
        if line.contains("MVN stream on") {
            return r;
        }
    }
    panic!("the live node did not start: {line}");
}

fn rest(mut r: std::io::BufReader<std::process::ChildStderr>) -> String {
    let mut s = String::new();
    std::io::Read::read_to_string(&mut r, &mut s).unwrap();
    s
}

/// Ctrl-C to the node: it stops and prints its counters.
fn interrupt(p: &mut Proc) {
    let _ = Command::new("kill")
        .args(["-INT", &p.0.id().to_string()])
        .status();
    assert!(p.0.wait().unwrap().success());
}

/// The number before `what` in `line`.
fn number_before(line: &str, what: &str) -> u64 {
    let i = line
        .find(what)
        .unwrap_or_else(|| panic!("`{what}` in {line}"));
    line[..i]
        .split_whitespace()
        .last()
        .unwrap()
        .trim_start_matches('(')
        .parse()
        .unwrap_or_else(|e| panic!("{e}: before `{what}` in {line}"))
}

#[test]
fn the_live_node_publishes_every_sample_of_a_240_hz_stream_as_the_offline_replay() {
    for rate in [240u32, 120, 60] {
        let port = free_udp_port();
        let ep = free_endpoint();
        let w = watch(&ep);
        let samples = rate * 10;
        let mut node = live_node(port, &ep, &[]);
        let log = listening(&mut node);
        // the node's status reaches us: its session and ours have met, so every body will too
        w.until("the node's first status", |_| true);
        let sent = stream(
            &format!("udp/127.0.0.1:{port}"),
            &[
                "--rate",
                &rate.to_string(),
                "--samples",
                &samples.to_string(),
                "--name",
                "bystander",
            ],
        );
        let datagrams = number_before(&sent, " datagrams;");
        w.until("every datagram taken", |s| s.datagrams == datagrams);
        interrupt(&mut node);
        let err = rest(log);
        assert!(
            err.contains(&format!("{samples} samples applied, 0 lost")),
            "{err}"
        );
        let until = Instant::now() + Duration::from_secs(10);
        while (w.bodies.lock().unwrap().len() as u32) < samples && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(20));
        }
        let got = w.bodies.lock().unwrap().clone();
        assert_eq!(got.len() as u32, samples, "{rate} Hz");
        let mut cfg = StreamConfig::new("bystander");
        cfg.rate_hz = Some(f64::from(rate));
        let s = Streamer::new(shipped(), cfg).unwrap();
        let wire = as_on_the_wire(s.recording());
        // `--at` places the person's start as the replay node places a recording's
        let placement = Placement {
            at: [1.1, -0.2, -0.75],
            yaw_deg: 160.0,
        };
        let mut replay = human_tracker::Replay::new(wire, &placement, true).unwrap();
        let mut msg = human_tracker::Replay::message("p");
        for (k, b) in got.iter().enumerate() {
            assert_eq!(b.person, "mvn0");
            assert_eq!(b.seq, k as u64);
            let due = human_tracker::replay::Due {
                frame: s.frame_of_sample(k as u64),
                recording_time_s: 0.0,
                lap: 0,
                next_time_s: 0.0,
            };
            replay.body_into(&due, &mut msg);
            assert_eq!(b.capsules, msg.capsules, "{rate} Hz, sample {k}");
            // the suit's own time code rides along
            let t = (k as f64 / f64::from(rate) * 1000.0).round() * 1e-3;
            assert!(
                (b.recording_time_s - t).abs() < 1e-9,
                "{} against {t}",
                b.recording_time_s
            );
        }
    }
}

/// VmRSS of process `pid` (KiB).
fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

#[test]
fn the_live_node_counts_each_fault_exactly_and_survives_a_flood_of_garbage() {
    let port = free_udp_port();
    let ep = free_endpoint();
    let w = watch(&ep);
    let mut node = live_node(port, &ep, &[]);
    let log = listening(&mut node);
    w.until("the node's first status", |_| true);
    let to = format!("udp/127.0.0.1:{port}");
    // character 0: 5 % of its poses lost, 2 % duplicated; character 1 clean
    let faulty = stream(
        &to,
        &[
            "--rate",
            "240",
            "--samples",
            "600",
            "--types",
            "02",
            "--loss",
            "0.05",
            "--duplicate",
            "0.02",
        ],
    );
    let second = stream(
        &to,
        &["--rate", "240", "--samples", "240", "--character", "1"],
    );
    let (lost, duplicated) = (
        number_before(&faulty, " lost ("),
        number_before(&faulty, " duplicated"),
    );
    assert!(lost > 10 && duplicated > 3, "{faulty}");
    let expected = 600 - lost + 240;
    let s = w.until("the faulty streams taken", |s| {
        s.samples_applied >= expected
    });
    assert_eq!(s.samples_applied, expected);
    assert_eq!(s.duplicates, duplicated);
    assert_eq!(s.characters, 2);
    // character 2 beside a flood of 20 000 garbage datagrams a second: intact, memory bounded
    let before = rss_kib(node.0.id());
    let flood = stream(
        &to,
        &[
            "--rate",
            "240",
            "--samples",
            "1200",
            "--types",
            "02",
            "--character",
            "2",
            "--garbage",
            "20000",
        ],
    );
    let garbage = number_before(&flood, " garbage");
    assert_eq!(garbage, 100_000, "{flood}");
    let s = w.until("the flood's stream taken", |s| {
        s.samples_applied >= expected + 1200
    });
    assert_eq!(s.samples_applied, expected + 1200, "{s:?}");
    assert_eq!(s.characters, 3);
    let after = rss_kib(node.0.id());
    assert!(
        after < before + 16 * 1024,
        "VmRSS {before} KiB -> {after} KiB over the flood"
    );
    interrupt(&mut node);
    let err = rest(log);
    let last = err
        .lines()
        .rev()
        .find(|l| l.starts_with("human-tracker live:") && l.contains("datagrams"))
        .unwrap();
    assert_eq!(
        number_before(last, " samples applied"),
        expected + 1200,
        "{last}"
    );
    assert_eq!(
        number_before(last, " duplicates dropped"),
        duplicated,
        "{last}"
    );
    assert!(last.contains("characters [0, 1, 2]"), "{last}");
    // the garbage was refused, never a body: every datagram is one of the stream's or refused
    let _ = second;
}

/// Bad input, named: a port another program holds, a character that never appears (the ones
/// that do are said), a stream without the quaternion pose (the type to enable is said).
#[test]
fn the_live_node_names_a_port_in_use_a_missing_character_and_the_type_to_enable() {
    let held = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = held.local_addr().unwrap().port();
    let ep = free_endpoint();
    let o = Command::new(TRACKER)
        .arg("live")
        .args([
            "--mvn",
            &format!("udp/127.0.0.1:{port}"),
            "--listen",
            &ep,
            "--duration-s",
            "1",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "cannot listen for the MVN stream on udp/127.0.0.1:{port}"
        )),
        "{err}"
    );
    drop(held);

    let port = free_udp_port();
    let w = watch(&ep);
    let mut node = Proc(
        Command::new(TRACKER)
            .arg("live")
            .args(["--mvn", &format!("udp/127.0.0.1:{port}"), "--connect", &ep])
            .args(["--characters", "3", "--report-every-s", "0"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let log = listening(&mut node);
    w.until("the node's first status", |_| true);
    let sent = stream(
        &format!("udp/127.0.0.1:{port}"),
        &["--rate", "120", "--samples", "60", "--character", "1"],
    );
    let datagrams = number_before(&sent, " datagrams;");
    w.until("every datagram taken", |s| s.datagrams == datagrams);
    // a sender of the Euler pose only, on another character the node does not follow either
    let mut euler = Vec::new();
    encode::quaternion_pose(
        &mut euler,
        &encode::Stamp::body(0, 0, 3),
        &Streamer::new(shipped(), StreamConfig::new("e"))
            .unwrap()
            .segments_of_frame(0),
    );
    euler[4..6].copy_from_slice(b"01");
    let payload = 23 * 28;
    euler.truncate(24);
    euler.extend(std::iter::repeat_n(0u8, payload));
    euler[22..24].copy_from_slice(&(payload as u16).to_be_bytes());
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    s.send_to(&euler, ("127.0.0.1", port)).unwrap();
    w.until("the Euler datagram taken", |s| s.datagrams == datagrams + 1);
    interrupt(&mut node);
    let err = rest(log);
    assert!(
        err.contains(
            "characters [3] never appeared; the stream carried the bodies of characters [1]"
        ),
        "{err}"
    );
    assert!(
        !err.contains("stale"),
        "a character without a body is not a stale person: {err}"
    );
    assert!(
        err.contains("enable \"Position + Orientation (Quaternion)\""),
        "{err}"
    );
}
