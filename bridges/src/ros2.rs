//! ROS 2 over Zenoh: the robot state as `sensor_msgs/msg/JointState` on `/joint_states` and the
//! wrench as `geometry_msgs/msg/WrenchStamped` on `/wrench`, published the way rmw_zenoh
//! publishes, so a ROS 2 node on `rmw_zenoh_cpp` (Jazzy and later) sees them:
//!
//! - the key `<domain_id>/<topic>/<dds type name>/<type hash>`, e.g.
//!   `0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e...`;
//! - the payload ROS 2 CDR (the twin's messages start with these layouts, so the bytes are
//!   their first fields re-encoded);
//! - the attachment rmw_zenoh reads: sequence number, source timestamp (ns) and the
//!   publisher's 16-byte GID, in zenoh-ext's serialisation;
//! - liveliness tokens for the node and each publisher in rmw_zenoh's graph layout
//!   (`@ros2_lv/...`), so `ros2 topic list` finds them.
//!
//! The type hashes are RIHS01 (REP 2011): SHA-256 of the type description's canonical JSON,
//! computed here from the type definitions and checked in the tests against the published
//! hashes and the `rosbags` package's.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::sync::Arc;
use std::time::Duration;

use sha2::{Digest, Sha256};
use twin_bus::zenoh::bytes::ZBytes;
use twin_bus::zenoh::liveliness::LivelinessToken;
use twin_bus::zenoh::pubsub::{Publisher, Subscriber};
use twin_bus::zenoh::sample::Sample as ZSample;
use twin_bus::zenoh::{Session, Wait};
use twin_protocol::cdr::Writer;
use twin_protocol::topics::{ROBOT_STATE, ROBOT_WRENCH};
use twin_protocol::{decode, Prefix, RobotState, Wrench, JOINT_NAMES};

use crate::RecordError;

/// `type_description_interfaces/msg/FieldType` ids used here.
mod field_type {
    pub const NESTED: u8 = 1;
    pub const INT32: u8 = 6;
    pub const UINT32: u8 = 7;
    pub const DOUBLE: u8 = 11;
    pub const STRING: u8 = 17;
    /// Added to an element type for an unbounded sequence.
    pub const UNBOUNDED_SEQUENCE: u8 = 144;
}

/// One field of a type description (default values do not enter the hash).
#[derive(Debug, Clone, Copy)]
struct Field {
    name: &'static str,
    type_id: u8,
    nested: &'static str,
}

const fn f(name: &'static str, type_id: u8) -> Field {
    Field {
        name,
        type_id,
        nested: "",
    }
}

const fn nested(name: &'static str, type_name: &'static str) -> Field {
    Field {
        name,
        type_id: field_type::NESTED,
        nested: type_name,
    }
}

/// A message type: its name and fields.
#[derive(Debug, Clone, Copy)]
struct TypeDescription {
    name: &'static str,
    fields: &'static [Field],
}

use field_type::*;

const TYPES: [TypeDescription; 6] = [
    TypeDescription {
        name: "builtin_interfaces/msg/Time",
        fields: &[f("sec", INT32), f("nanosec", UINT32)],
    },
    TypeDescription {
        name: "std_msgs/msg/Header",
        fields: &[
            nested("stamp", "builtin_interfaces/msg/Time"),
            f("frame_id", STRING),
        ],
    },
    TypeDescription {
        name: "sensor_msgs/msg/JointState",
        fields: &[
            nested("header", "std_msgs/msg/Header"),
            f("name", STRING + UNBOUNDED_SEQUENCE),
            f("position", DOUBLE + UNBOUNDED_SEQUENCE),
            f("velocity", DOUBLE + UNBOUNDED_SEQUENCE),
            f("effort", DOUBLE + UNBOUNDED_SEQUENCE),
        ],
    },
    TypeDescription {
        name: "geometry_msgs/msg/Vector3",
        fields: &[f("x", DOUBLE), f("y", DOUBLE), f("z", DOUBLE)],
    },
    TypeDescription {
        name: "geometry_msgs/msg/Wrench",
        fields: &[
            nested("force", "geometry_msgs/msg/Vector3"),
            nested("torque", "geometry_msgs/msg/Vector3"),
        ],
    },
    TypeDescription {
        name: "geometry_msgs/msg/WrenchStamped",
        fields: &[
            nested("header", "std_msgs/msg/Header"),
            nested("wrench", "geometry_msgs/msg/Wrench"),
        ],
    },
];

fn describe(name: &str) -> Option<&'static TypeDescription> {
    TYPES.iter().find(|t| t.name == name)
}

fn individual_json(t: &TypeDescription) -> String {
    let fields: Vec<String> = t
        .fields
        .iter()
        .map(|x| {
            format!(
                "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": 0, \
                 \"string_capacity\": 0, \"nested_type_name\": \"{}\"}}}}",
                x.name, x.type_id, x.nested
            )
        })
        .collect();
    format!(
        "{{\"type_name\": \"{}\", \"fields\": [{}]}}",
        t.name,
        fields.join(", ")
    )
}

/// The canonical JSON REP 2011 hashes: the type, then every type it refers to (transitively),
/// sorted by name; Python's `json.dumps` separators `", "` and `": "`.
fn hashable_json(name: &str) -> Option<String> {
    let main = describe(name)?;
    let mut refs: Vec<&TypeDescription> = Vec::new();
    let mut todo: Vec<&str> = main.fields.iter().map(|x| x.nested).collect();
    while let Some(n) = todo.pop() {
        if n.is_empty() || refs.iter().any(|r| r.name == n) {
            continue;
        }
        let t = describe(n)?;
        todo.extend(t.fields.iter().map(|x| x.nested));
        refs.push(t);
    }
    refs.sort_by_key(|t| t.name);
    let refs: Vec<String> = refs.into_iter().map(individual_json).collect();
    Some(format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        individual_json(main),
        refs.join(", ")
    ))
}

/// The RIHS01 type hash of `sensor_msgs/msg/JointState`-style names this bridge publishes.
pub fn type_hash(name: &str) -> Option<String> {
    let json = hashable_json(name)?;
    let digest = Sha256::digest(json.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    Some(format!("RIHS01_{hex}"))
}

/// `sensor_msgs/msg/JointState` -> `sensor_msgs::msg::dds_::JointState_`, as rmw_zenoh names
/// types in keys.
pub fn dds_type_name(name: &str) -> String {
    match name.rsplit_once('/') {
        Some((pkg, t)) => format!("{}::dds_::{t}_", pkg.replace('/', "::")),
        None => name.to_string(),
    }
}

/// The key a topic's messages travel on: `<domain>/<topic>/<dds type>/<hash>`.
pub fn topic_key(domain_id: u32, topic: &str, type_name: &str) -> Option<String> {
    Some(format!(
        "{domain_id}/{}/{}/{}",
        topic.trim_matches('/'),
        dds_type_name(type_name),
        type_hash(type_name)?
    ))
}

/// rmw_zenoh's default QoS in its liveliness tokens (reliable, volatile, keep last 10).
pub const DEFAULT_QOS: &str = "::,10:,:,:,,";

/// `sensor_msgs/msg/JointState` of a robot state, ROS 2 CDR, into `buf`.
pub fn joint_state_cdr(s: &RobotState, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf);
    w.i32(s.stamp.sec);
    w.u32(s.stamp.nanosec);
    w.str(twin_protocol::BASE_FRAME);
    w.u32(7);
    for n in JOINT_NAMES {
        w.str(n);
    }
    w.f64_seq(&s.q);
    w.f64_seq(&s.dq);
    w.f64_seq(&[]);
}

/// `geometry_msgs/msg/WrenchStamped` of the sensor's wrench, ROS 2 CDR, into `buf`.
pub fn wrench_stamped_cdr(m: &Wrench, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf);
    w.i32(m.stamp.sec);
    w.u32(m.stamp.nanosec);
    w.str(twin_protocol::SENSOR_FRAME);
    w.f64s(&m.force);
    w.f64s(&m.torque);
}

/// The attachment rmw_zenoh sends with every sample and reads on receipt.
pub fn attachment(sequence_number: i64, source_timestamp_ns: i64, gid: &[u8; 16]) -> ZBytes {
    let mut s = zenoh_ext::ZSerializer::new();
    s.serialize(sequence_number);
    s.serialize(source_timestamp_ns);
    s.serialize(gid);
    s.finish()
}

/// A bridge's options.
#[derive(Debug, Clone)]
pub struct Ros2Config {
    /// The twin's prefix to read.
    pub prefix: Prefix,
    /// ROS_DOMAIN_ID.
    pub domain_id: u32,
    /// The ROS 2 node the topics appear under.
    pub node_name: String,
}

impl Ros2Config {
    pub fn new(prefix: Prefix) -> Self {
        Ros2Config {
            prefix,
            domain_id: 0,
            node_name: "panda_twin".into(),
        }
    }
}

/// What the bridge publishes: `/joint_states` and `/wrench`.
pub const TOPICS: [(&str, &str); 2] = [
    ("joint_states", "sensor_msgs/msg/JointState"),
    ("wrench", "geometry_msgs/msg/WrenchStamped"),
];

/// A running bridge; stops on drop.
pub struct Ros2Bridge {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    keys: Vec<String>,
    dropped: Arc<AtomicU64>,
}

/// A publisher's GID of 16 bytes from its session and key: SHA-256's first half (stable for a
/// session, distinct between two bridges publishing the same topic from two sessions).
fn gid_of(s: &str) -> [u8; 16] {
    let d = Sha256::digest(s.as_bytes());
    let mut g = [0u8; 16];
    g.copy_from_slice(&d[..16]);
    g
}

/// A topic's publisher and the GID its samples carry.
type TopicPublisher = (Publisher<'static>, [u8; 16]);

/// A sample of the twin's state (0) or wrench (1), as the subscribers hand it over.
type Handed = (usize, ZSample);

/// The node's liveliness token (rmw_zenoh's `NN` entry), by which the ROS 2 graph finds it.
fn declare_node_token(
    session: &Session,
    cfg: &Ros2Config,
    zid: &str,
    node: &str,
) -> Result<LivelinessToken, RecordError> {
    let lv_node = format!("@ros2_lv/{}/{zid}/0/0/NN/%/%/{node}", cfg.domain_id);
    session
        .liveliness()
        .declare_token(lv_node.clone())
        .wait()
        .map_err(|e| RecordError::Liveliness(lv_node, e))
}

/// Each of [`TOPICS`] in turn: its publisher with its GID, then its liveliness token (an `MP`
/// entry) pushed onto `tokens`; the publishers and their keys in the order of [`TOPICS`].
fn declare_topics(
    session: &Session,
    cfg: &Ros2Config,
    zid: &str,
    node: &str,
    tokens: &mut Vec<LivelinessToken>,
) -> Result<(Vec<TopicPublisher>, Vec<String>), RecordError> {
    let mut keys = Vec::new();
    let mut publishers = Vec::new();
    for (i, (topic, type_name)) in TOPICS.iter().enumerate() {
        let key = topic_key(cfg.domain_id, topic, type_name).expect("a known type");
        // a reliable ROS 2 subscriber gets every sample: the bridge's own thread waits for
        // the link rather than let zenoh drop one (its queue absorbs the wait, and what a
        // full queue drops is counted and leaves a gap in the sequence numbers)
        let p = session
            .declare_publisher(key.clone())
            .encoding(twin_bus::zenoh::bytes::Encoding::APPLICATION_CDR)
            .congestion_control(twin_bus::zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(|e| RecordError::Publish(key.clone(), e))?;
        let lv = format!(
            "@ros2_lv/{}/{zid}/0/{}/MP/%/%/{node}/%{topic}/{}/{}/{DEFAULT_QOS}",
            cfg.domain_id,
            i + 1,
            dds_type_name(type_name),
            type_hash(type_name).expect("a known type"),
        );
        tokens.push(
            session
                .liveliness()
                .declare_token(lv.clone())
                .wait()
                .map_err(|e| RecordError::Liveliness(lv, e))?,
        );
        publishers.push((p, gid_of(&format!("{zid}/{key}"))));
        keys.push(key);
    }
    Ok((publishers, keys))
}

/// Subscribes to the twin's state and wrench; a callback only hands its sample to `tx`, and
/// one a full queue drops is counted in `dropped` and in its topic's `lost`.
fn subscribe_twin(
    session: &Session,
    cfg: &Ros2Config,
    tx: &SyncSender<Handed>,
    dropped: &Arc<AtomicU64>,
    lost: &Arc<[AtomicU64; 2]>,
) -> Result<Vec<Subscriber<()>>, RecordError> {
    let mut subs = Vec::new();
    for (k, key) in [cfg.prefix.key(&ROBOT_STATE), cfg.prefix.key(&ROBOT_WRENCH)]
        .into_iter()
        .enumerate()
    {
        let tx = tx.clone();
        let dropped = dropped.clone();
        let lost = lost.clone();
        subs.push(
            session
                .declare_subscriber(key.clone())
                .callback(move |s| {
                    // every sample takes a sequence number, a dropped one too: a ROS 2
                    // subscriber sees the drop as a gap, as rmw_zenoh's lost-message count
                    if tx.try_send((k, s)).is_err() {
                        dropped.fetch_add(1, Ordering::Relaxed);
                        lost[k].fetch_add(1, Ordering::Relaxed);
                    }
                })
                .wait()
                .map_err(|e| RecordError::Subscribe(key, e))?,
        );
    }
    Ok(subs)
}

/// The bridge's loop: each sample handed over decoded, re-encoded as its ROS 2 message and
/// published with rmw_zenoh's attachment, until `stop` or the subscribers are gone; a sample
/// zenoh refused to publish is counted in `dropped` (its sequence number is a gap, as a full
/// queue's drop is).
fn republish(
    rx: &Receiver<Handed>,
    publishers: &[TopicPublisher],
    lost: &[AtomicU64; 2],
    dropped: &AtomicU64,
    stop: &AtomicBool,
) {
    let mut buf = Vec::with_capacity(512);
    let mut seq = [0i64; 2];
    while !stop.load(Ordering::Relaxed) {
        let (k, sample) = match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(m) => m,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let bytes = sample.payload().to_bytes();
        let stamp = if k == 0 {
            let Ok(s) = decode::<RobotState>(None, &bytes) else {
                continue;
            };
            joint_state_cdr(&s, &mut buf);
            s.stamp
        } else {
            let Ok(w) = decode::<Wrench>(None, &bytes) else {
                continue;
            };
            wrench_stamped_cdr(&w, &mut buf);
            w.stamp
        };
        // the samples dropped since the last one of this topic leave their gap
        seq[k] += 1 + lost[k].swap(0, Ordering::Relaxed) as i64;
        let ts = stamp.as_nanos() as i64;
        let (p, gid) = &publishers[k];
        if p.put(buf.clone())
            .attachment(attachment(seq[k], ts, gid))
            .wait()
            .is_err()
        {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl Ros2Bridge {
    /// Subscribes to the twin's state and wrench and republishes them as ROS 2 topics.
    pub fn start(session: &Session, cfg: &Ros2Config) -> Result<Self, RecordError> {
        let zid = session.zid().to_string();
        let node = cfg.node_name.replace('/', "%");
        let mut tokens = vec![declare_node_token(session, cfg, &zid, &node)?];
        let (publishers, keys) = declare_topics(session, cfg, &zid, &node, &mut tokens)?;

        // the callbacks run on the publisher's thread (the twin's loop on a shared session):
        // they only hand zenoh's sample over; decoding happens on the bridge's thread
        let (tx, rx) = sync_channel::<Handed>(1024);
        let dropped = Arc::new(AtomicU64::new(0));
        let lost: Arc<[AtomicU64; 2]> = Arc::new([AtomicU64::new(0), AtomicU64::new(0)]);
        let subs = subscribe_twin(session, cfg, &tx, &dropped, &lost)?;
        let stop = Arc::new(AtomicBool::new(false));
        let (stop_t, dropped_t) = (stop.clone(), dropped.clone());
        let thread = std::thread::Builder::new()
            .name("twin-ros2".into())
            .spawn(move || {
                let _keep = (subs, tokens);
                republish(&rx, &publishers, &lost, &dropped_t, &stop_t);
            })
            .map_err(|source| RecordError::Spawn {
                thread: "twin-ros2",
                source,
            })?;
        Ok(Ros2Bridge {
            stop,
            thread: Some(thread),
            keys,
            dropped,
        })
    }

    /// Samples the bridge dropped because its queue was full (the topics then skip them).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The zenoh keys published (`/joint_states`, `/wrench`).
    pub fn keys(&self) -> &[String] {
        &self.keys
    }
}

impl Drop for Ros2Bridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_published_type_hashes_come_out() {
        // Jazzy's sensor_msgs/msg/JointState.json and geometry_msgs/msg/WrenchStamped.json
        assert_eq!(
            type_hash("sensor_msgs/msg/JointState").unwrap(),
            "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
        );
        assert_eq!(
            type_hash("geometry_msgs/msg/WrenchStamped").unwrap(),
            "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77"
        );
        assert_eq!(type_hash("nope/msg/Nope"), None);
    }

    #[test]
    fn keys_and_attachments_follow_rmw_zenoh() {
        assert_eq!(
            dds_type_name("sensor_msgs/msg/JointState"),
            "sensor_msgs::msg::dds_::JointState_"
        );
        let key = topic_key(7, "/joint_states", "sensor_msgs/msg/JointState").unwrap();
        assert!(key.starts_with("7/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_"));
        // i64, i64, then the GID as a sequence: its length (a varint) and 16 bytes
        let a = attachment(3, 1_000_000_007, &[9u8; 16])
            .to_bytes()
            .into_owned();
        assert_eq!(a.len(), 8 + 8 + 1 + 16);
        assert_eq!(&a[..8], &3i64.to_le_bytes());
        assert_eq!(&a[8..16], &1_000_000_007i64.to_le_bytes());
        assert_eq!(a[16], 16);
        assert_eq!(&a[17..], &[9u8; 16]);
    }
}
