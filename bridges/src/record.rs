//! The recorder's core, no zenoh: messages of the contract into MCAP as they travelled (CDR,
//! with their ROS 2 definitions as `ros2msg` schemas), chunked and indexed, every key's
//! sequence numbers checked, and what it saw summed up in the file's metadata.

use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};

use enumset::EnumSet;
use mcap::read::Options;
use mcap::records::MessageHeader;
use mcap::MessageStream;
use mcap::{Compression, WriteOptions};
use twin_protocol::{parse_schema, ros2, AnyMessage};
use twin_types::Chain;

use crate::RecordError;

/// MCAP metadata record the recorder writes at the end: counts, gaps and drops.
pub const METADATA_NAME: &str = "twin.recording";
/// Attachment holding the scenario the recorded twin served (TOML), when it served one.
pub const SCENARIO_ATTACHMENT: &str = "scenario.toml";
/// Channel metadata keys: the zenoh key the message travelled on and its zenoh encoding.
pub const KEY_META: &str = "zenoh_key";
pub const ENCODING_META: &str = "zenoh_encoding";
/// The profile of the files (MCAP's `ros2` profile: ROS 2 CDR, `ros2msg` schemas).
pub const PROFILE: &str = "ros2";
/// Chunk size: a chunk every ~0.1 s at 1 kHz with people, so a kill loses little.
pub const CHUNK_BYTES: u64 = 256 * 1024;

/// What one key carried.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct KeyStats {
    pub messages: u64,
    /// Sequence numbers skipped (sum of the holes): on a key whose messages answer the robot's
    /// states (commands, diagnostics, the operator's wrench) a state nobody answered, which is
    /// no loss; see [`KeyStats::lost`] for what was lost.
    pub gaps: u64,
    /// Messages a publisher put that never reached the recorder (holes in its count of puts,
    /// the [`Origin`](twin_protocol::Origin) each message carries): zenoh dropped them on the way.
    pub lost: u64,
    /// Messages the recorder's own queue had no room for.
    pub dropped: u64,
    /// The first runs of lost messages, in the order they were noticed.
    pub lost_runs: Vec<LostRun>,
    /// Sequence numbers that went back or repeated (a restarted publisher).
    pub out_of_order: u64,
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
    /// Messages that did not decode as their schema (recorded all the same).
    pub undecodable: u64,
}

impl KeyStats {
    fn see(&mut self, seq: Option<u64>) {
        self.messages += 1;
        let Some(s) = seq else { return };
        match self.last_seq {
            Some(l) if s == l.wrapping_add(1) => {}
            Some(l) if s > l => self.gaps += s - l - 1,
            Some(_) => self.out_of_order += 1,
            None => self.first_seq = Some(s),
        }
        self.last_seq = Some(s);
    }
}

/// A run of messages one publisher put that never reached the recorder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LostRun {
    pub publisher: u64,
    /// The count of the first message lost, and how many in a row.
    pub first: u64,
    pub count: u64,
    /// When the recorder received the publisher's messages before and after the run (ns since
    /// the epoch; none before: the run was lost before the first message arrived, which a hole
    /// cannot show).
    pub after_ns: u64,
    pub before_ns: u64,
}

/// How many runs of lost messages a key keeps (the count of lost messages is exact beyond).
pub const KEPT_RUNS: usize = 32;

impl std::fmt::Display for LostRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "publisher {:016x}: messages {}..={} ({}) between {:.6} s and {:.6} s",
            self.publisher,
            self.first,
            self.first + self.count - 1,
            self.count,
            self.after_ns as f64 * 1e-9,
            self.before_ns as f64 * 1e-9,
        )
    }
}

/// What arrived of each publisher of each key, as the samples arrive (before the recorder's
/// queue, in zenoh's callback): a hole in a publisher's count is a loss on the way, a sample
/// the queue refuses a drop of ours. Pure; the node feeds it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LossBook {
    keys: BTreeMap<String, KeyLoss>,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
struct KeyLoss {
    /// Each publisher's next count and when its last message arrived.
    next: BTreeMap<u64, (u64, u64)>,
    lost: u64,
    dropped: u64,
    runs: Vec<LostRun>,
}

impl LossBook {
    fn key(&mut self, key: &str) -> &mut KeyLoss {
        if !self.keys.contains_key(key) {
            self.keys.insert(key.to_string(), KeyLoss::default());
        }
        self.keys.get_mut(key).expect("inserted")
    }

    /// A sample of `key` arrived at `at_ns` with `origin` (none: a publisher that does not
    /// number its messages; only its sequence numbers can be checked).
    pub fn arrived(&mut self, key: &str, origin: Option<twin_protocol::Origin>, at_ns: u64) {
        let Some(o) = origin else { return };
        let k = self.key(key);
        match k.next.get(&o.publisher).copied() {
            Some((next, after_ns)) if o.count > next => {
                let count = o.count - next;
                k.lost += count;
                if k.runs.len() < KEPT_RUNS {
                    k.runs.push(LostRun {
                        publisher: o.publisher,
                        first: next,
                        count,
                        after_ns,
                        before_ns: at_ns,
                    });
                }
            }
            // a repeat or an older message (zenoh's reliable channel delivers neither) is no loss
            Some((next, _)) if o.count < next => return,
            _ => {}
        }
        k.next.insert(o.publisher, (o.count + 1, at_ns));
    }

    /// A sample of `key` the recorder's queue had no room for.
    pub fn dropped(&mut self, key: &str) {
        self.key(key).dropped += 1;
    }
}

/// What a recording holds, per key.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordStats {
    pub keys: BTreeMap<String, KeyStats>,
    /// Samples the recorder's queue had no room for.
    pub dropped: u64,
}

impl RecordStats {
    pub fn messages(&self) -> u64 {
        self.keys.values().map(|k| k.messages).sum()
    }

    pub fn gaps(&self) -> u64 {
        self.keys.values().map(|k| k.gaps).sum()
    }

    /// Messages lost on the way, every key.
    pub fn lost(&self) -> u64 {
        self.keys.values().map(|k| k.lost).sum()
    }

    /// As MCAP metadata (`twin.recording`): totals, then `KEY.messages`, `KEY.gaps`, ...
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("messages".into(), self.messages().to_string());
        m.insert("gaps".into(), self.gaps().to_string());
        m.insert("lost".into(), self.lost().to_string());
        m.insert("dropped".into(), self.dropped.to_string());
        for (key, k) in &self.keys {
            m.insert(format!("{key}.messages"), k.messages.to_string());
            m.insert(format!("{key}.gaps"), k.gaps.to_string());
            m.insert(format!("{key}.lost"), k.lost.to_string());
            m.insert(format!("{key}.dropped"), k.dropped.to_string());
            if !k.lost_runs.is_empty() {
                let runs: Vec<String> = k.lost_runs.iter().map(LostRun::to_string).collect();
                m.insert(format!("{key}.lost_runs"), runs.join("; "));
            }
            m.insert(format!("{key}.out_of_order"), k.out_of_order.to_string());
            m.insert(format!("{key}.undecodable"), k.undecodable.to_string());
            if let (Some(f), Some(l)) = (k.first_seq, k.last_seq) {
                m.insert(format!("{key}.first_seq"), f.to_string());
                m.insert(format!("{key}.last_seq"), l.to_string());
            }
        }
        m
    }
}

/// An MCAP file being written.
pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: HashMap<(String, String), u16>,
    stats: RecordStats,
    sequence: u32,
    /// Channels of our own topics (Foxglove's, the URDF), by topic.
    own: HashMap<String, u16>,
    buf: Vec<u8>,
}

/// The MCAP options every recording uses: chunked, indexed, zstd.
pub fn write_options() -> WriteOptions {
    WriteOptions::new()
        .profile(PROFILE)
        .library(concat!("panda-twin bridges ", env!("CARGO_PKG_VERSION")))
        .compression(Some(Compression::Zstd))
        .chunk_size(Some(CHUNK_BYTES))
}

impl<W: Write + Seek> Recorder<W> {
    pub fn new(w: W) -> Result<Self, RecordError> {
        Ok(Recorder {
            writer: write_options().create(w)?,
            channels: HashMap::new(),
            stats: RecordStats::default(),
            sequence: 0,
            own: HashMap::new(),
            buf: Vec::new(),
        })
    }

    /// The channel of `key` with `encoding` (`application/cdr;twin.Type/V`), added on first
    /// use: a contract type gets its ROS 2 schema and `cdr`; anything else is kept as bytes
    /// with no schema, its zenoh encoding in the channel's metadata.
    fn channel(&mut self, key: &str, encoding: &str) -> Result<u16, RecordError> {
        if let Some(id) = self.channels.get(&(key.to_string(), encoding.to_string())) {
            return Ok(*id);
        }
        let schema = encoding
            .strip_prefix("application/cdr;")
            .and_then(|s| parse_schema(s).ok())
            .and_then(|(name, _)| ros2::schema_of(name));
        let (schema_id, message_encoding) = match schema {
            Some(s) => (
                self.writer
                    .add_schema(s.name, "ros2msg", s.definition.as_bytes())?,
                "cdr",
            ),
            None => (0, "application/octet-stream"),
        };
        let mut meta = BTreeMap::new();
        meta.insert(KEY_META.to_string(), key.to_string());
        meta.insert(ENCODING_META.to_string(), encoding.to_string());
        let id = self
            .writer
            .add_channel(schema_id, &topic_of(key), message_encoding, &meta)?;
        self.channels
            .insert((key.to_string(), encoding.to_string()), id);
        Ok(id)
    }

    /// Records one sample received at `log_time_ns` (ns since the epoch) and returns it
    /// decoded. The message's sequence number is checked against the key's last one; a
    /// sample that does not decode is recorded all the same and counted.
    pub fn write(
        &mut self,
        key: &str,
        encoding: &str,
        payload: &[u8],
        log_time_ns: u64,
    ) -> Result<Option<AnyMessage>, RecordError> {
        let channel_id = self.channel(key, encoding)?;
        // `application/cdr;twin.Type/V`: decode reads the schema past the `;`
        let decoded = AnyMessage::decode(encoding, payload).ok();
        let publish_time = decoded
            .as_ref()
            .map_or(log_time_ns, |m| m.stamp().as_nanos());
        let stats = self.stats.keys.entry(key.to_string()).or_default();
        stats.see(decoded.as_ref().and_then(AnyMessage::seq));
        if decoded.is_none() {
            stats.undecodable += 1;
        }
        self.put(channel_id, payload, log_time_ns, publish_time)?;
        Ok(decoded)
    }

    /// One message on a known channel, numbered in file order.
    fn put(
        &mut self,
        channel_id: u16,
        data: &[u8],
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), RecordError> {
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence: self.sequence,
                log_time,
                publish_time,
            },
            data,
        )?;
        Ok(())
    }

    /// The channel of a topic of our own (not a zenoh key), added on first use.
    fn own_channel(
        &mut self,
        topic: &str,
        schema: Option<(&str, &str, &[u8])>,
        message_encoding: &str,
    ) -> Result<u16, RecordError> {
        if let Some(id) = self.own.get(topic) {
            return Ok(*id);
        }
        let schema_id = match schema {
            Some((name, encoding, data)) => self.writer.add_schema(name, encoding, data)?,
            None => 0,
        };
        let id = self
            .writer
            .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())?;
        self.own.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Records a Foxglove message (protobuf, with the SDK's schema) on `topic`.
    pub fn write_foxglove<T: foxglove::Encode<Error: Send + Sync + 'static>>(
        &mut self,
        topic: &str,
        msg: &T,
        log_time_ns: u64,
    ) -> Result<(), RecordError> {
        let id = match self.own.get(topic) {
            Some(id) => *id,
            None => {
                let schema = T::get_schema();
                let schema = schema
                    .as_ref()
                    .map(|s| (s.name.as_str(), s.encoding.as_str(), &s.data[..]));
                self.own_channel(topic, schema, &T::get_message_encoding())?
            }
        };
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        msg.encode(&mut buf)
            .map_err(|e| RecordError::Encode(topic.to_string(), Box::new(e)))?;
        let r = self.put(id, &buf, log_time_ns, log_time_ns);
        self.buf = buf;
        r
    }

    /// Copies a message of one of our own channels (Foxglove's, the URDF) from another file.
    pub fn copy_own(
        &mut self,
        channel: &mcap::Channel<'_>,
        data: &[u8],
        log_time_ns: u64,
    ) -> Result<(), RecordError> {
        let schema = channel
            .schema
            .as_ref()
            .map(|s| (s.name.as_str(), s.encoding.as_str(), &s.data[..]));
        let id = self.own_channel(&channel.topic, schema, &channel.message_encoding)?;
        self.put(id, data, log_time_ns, log_time_ns)
    }

    /// Records one frame of the Foxglove scene.
    pub fn write_frame(&mut self, f: &crate::scene::Frame) -> Result<(), RecordError> {
        use crate::scene::{PATH_TOPIC, SCENE_TOPIC, TF_TOPIC};
        self.write_foxglove(TF_TOPIC, &f.transforms, f.time_ns)?;
        self.write_foxglove(SCENE_TOPIC, &f.scene, f.time_ns)?;
        match &f.path {
            Some(p) => self.write_foxglove(PATH_TOPIC, p, f.time_ns),
            None => Ok(()),
        }
    }

    /// Records the arm's URDF on `/robot_description` (`std_msgs/msg/String`, ROS 2 CDR),
    /// where Foxglove's 3D panel finds it.
    pub fn write_robot_description(&mut self, log_time_ns: u64) -> Result<(), RecordError> {
        use crate::scene::{ros2_string, ROS2_STRING, URDF, URDF_TOPIC};
        let id = self.own_channel(
            URDF_TOPIC,
            Some(("std_msgs/msg/String", "ros2msg", ROS2_STRING.as_bytes())),
            "cdr",
        )?;
        self.put(id, &ros2_string(URDF), log_time_ns, log_time_ns)
    }

    /// Samples lost before they reached the recorder (its queue was full).
    pub fn add_dropped(&mut self, n: u64) {
        self.stats.dropped += n;
    }

    /// Attaches the scenario the twin served.
    pub fn attach_scenario(&mut self, toml: &str, log_time_ns: u64) -> Result<(), RecordError> {
        self.writer.attach(&mcap::Attachment {
            log_time: log_time_ns,
            create_time: log_time_ns,
            name: SCENARIO_ATTACHMENT.into(),
            media_type: "application/toml".into(),
            data: std::borrow::Cow::Borrowed(toml.as_bytes()),
        })?;
        Ok(())
    }

    /// Ends the current chunk and flushes it to the file: everything so far survives a kill.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush()?;
        Ok(())
    }

    pub fn stats(&self) -> &RecordStats {
        &self.stats
    }

    /// Takes the losses and drops the node noted as the samples arrived into the statistics
    /// (before [`Recorder::finish`]).
    pub fn note_losses(&mut self, book: LossBook) {
        for (key, l) in book.keys {
            let k = self.stats.keys.entry(key).or_default();
            k.lost += l.lost;
            k.dropped += l.dropped;
            k.lost_runs.extend(l.runs);
        }
    }

    /// Writes the metadata, the summary and the footer.
    pub fn finish(mut self, extra: &BTreeMap<String, String>) -> Result<RecordStats, RecordError> {
        let mut metadata = self.stats.to_metadata();
        metadata.extend(extra.iter().map(|(k, v)| (k.clone(), v.clone())));
        self.writer.write_metadata(&mcap::records::Metadata {
            name: METADATA_NAME.into(),
            metadata,
        })?;
        self.writer.finish()?;
        Ok(self.stats)
    }
}

/// The zenoh key a recorded channel's messages travelled on (`None` for the channels the
/// recorder adds of its own: Foxglove's and the URDF).
pub fn channel_key(c: &mcap::Channel<'_>) -> Option<String> {
    c.metadata.get(KEY_META).cloned()
}

/// The zenoh encoding a recorded channel's messages travelled with (`""` if not recorded).
pub fn channel_encoding(c: &mcap::Channel<'_>) -> String {
    c.metadata.get(ENCODING_META).cloned().unwrap_or_default()
}

/// A recording mapped read-only into memory: a byte slice the OS pages in as it is read, so
/// replaying or repairing hours of recording takes the memory of a chunk or two, not the
/// file's size (`twin bench replay` measures both).
pub struct McapFile {
    map: memmap2::Mmap,
}

impl std::ops::Deref for McapFile {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        &self.map
    }
}

/// The file mapped, checked to be MCAP before anything reads it.
pub fn read_mcap(path: &std::path::Path) -> Result<McapFile, RecordError> {
    let io = |e| RecordError::Io(path.into(), e);
    let file = std::fs::File::open(path).map_err(io)?;
    let not_mcap =
        || RecordError::Unreadable(path.into(), "it does not start with the MCAP magic".into());
    if file.metadata().map_err(io)?.len() < 8 {
        return Err(not_mcap());
    }
    // SAFETY: the map is read-only and private to this process. A recording is only ever
    // appended to (the recorder writes it front to back and `--repair` writes a new file), so
    // the mapped bytes do not change under the reader; truncating a file while it is being
    // replayed is outside what these commands support.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
    if &map[..8] != mcap::MAGIC {
        return Err(not_mcap());
    }
    Ok(McapFile { map })
}

/// The MCAP topic of a zenoh key: the key with a leading `/`, as ROS 2 names topics.
pub fn topic_of(key: &str) -> String {
    format!("/{key}")
}

/// The recorder's metadata (`twin.recording`) of a finished file, if it has one.
pub fn read_metadata(bytes: &[u8]) -> Option<BTreeMap<String, String>> {
    // the summary is read from the end: only a file whose every record is sane
    if twin_mcap::bounded(bytes).stopped.is_some() {
        return None;
    }
    let summary = mcap::Summary::read(bytes).ok()??;
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == METADATA_NAME)?;
    mcap::read::metadata(bytes, index).ok().map(|m| m.metadata)
}

/// A recording's messages in file order, each `(key, decoded or why not)`.
pub type Decoded = Vec<(String, Result<AnyMessage, String>)>;

/// Decodes every message of the contract in a recording (for tests and tools; the
/// recorder's own channels are left out), and says why the reading stopped early if it did.
pub fn read_all(bytes: &[u8]) -> Result<(Decoded, Option<String>), RecordError> {
    let opts: EnumSet<Options> = Options::IgnoreEndMagic.into();
    let mut out = Vec::new();
    let sane = twin_mcap::bounded(bytes);
    // bytes that are no MCAP at all get the mcap crate's own error
    let input = match sane.stopped {
        Some(twin_mcap::Stop::NotMcap) => bytes,
        _ => sane.bytes,
    };
    for m in MessageStream::new_with_options(input, opts)? {
        match m {
            Ok(m) => {
                let Some(key) = channel_key(&m.channel) else {
                    continue;
                };
                let enc = channel_encoding(&m.channel);
                let decoded = AnyMessage::decode(&enc, &m.data).map_err(|e| e.to_string());
                out.push((key, decoded));
            }
            Err(e) => return Ok((out, Some(Chain(&e).to_string()))),
        }
    }
    Ok((out, sane.stopped.map(|s| s.to_string())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_file_is_named_and_its_io_error_told_once() {
        let Err(e) = read_mcap(std::path::Path::new("/nonexistent/r.mcap")) else {
            panic!("a missing file reads");
        };
        assert_eq!(e.to_string(), "/nonexistent/r.mcap");
        let cause = std::error::Error::source(&e).expect("the io error");
        assert_eq!(
            Chain(&e).to_string(),
            format!("/nonexistent/r.mcap: {cause}")
        );
    }

    #[test]
    fn sequence_numbers_count_holes_and_restarts() {
        let mut k = KeyStats::default();
        for s in [5, 6, 7, 10, 11, 3, 4] {
            k.see(Some(s));
        }
        assert_eq!(k.messages, 7);
        assert_eq!(k.gaps, 2);
        assert_eq!(k.out_of_order, 1);
        assert_eq!((k.first_seq, k.last_seq), (Some(5), Some(4)));
    }

    /// The soak's recording reported gaps on `robot/command` that were states no controller
    /// answered (stale ones it refused), not losses: a loss is a hole in one publisher's own
    /// count, told apart from the holes of another publisher of the key and from the messages
    /// with no count.
    #[test]
    fn a_hole_in_a_publishers_count_is_a_loss_and_a_hole_in_the_states_answered_is_not() {
        use twin_protocol::Origin;
        let mut book = LossBook::default();
        let o = |publisher, count| Some(Origin { publisher, count });
        for (count, at) in [(0, 10), (1, 11), (4, 14), (5, 15)] {
            book.arrived("twin/robot/state", o(7, count), at);
        }
        // a second publisher on the same key (a second twin), numbering from its own 0
        book.arrived("twin/robot/state", o(9, 0), 12);
        book.arrived("twin/robot/state", o(9, 1), 13);
        // a repeat, and a message of a publisher that numbers nothing
        book.arrived("twin/robot/state", o(7, 5), 16);
        book.arrived("twin/robot/state", None, 17);
        book.dropped("twin/robot/command");
        let mut stats = RecordStats::default();
        // the commands' sequence numbers have holes: states nobody answered
        let cmd = stats.keys.entry("twin/robot/command".into()).or_default();
        for s in [1, 2, 5] {
            cmd.see(Some(s));
        }
        let mut r = Recorder::new(std::io::Cursor::new(Vec::new())).unwrap();
        r.stats = stats;
        r.note_losses(book);
        let state = &r.stats.keys["twin/robot/state"];
        assert_eq!((state.lost, state.dropped), (2, 0));
        assert_eq!(
            state.lost_runs,
            [LostRun {
                publisher: 7,
                first: 2,
                count: 2,
                after_ns: 11,
                before_ns: 14
            }]
        );
        let command = &r.stats.keys["twin/robot/command"];
        assert_eq!((command.gaps, command.lost, command.dropped), (2, 0, 1));
        let meta = r.stats.to_metadata();
        assert_eq!(meta["lost"], "2");
        assert!(meta["twin/robot/state.lost_runs"].contains("messages 2..=3 (2)"));
    }
}
