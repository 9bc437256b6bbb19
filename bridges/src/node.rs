//! The recorder node: subscribes to key expressions on a zenoh session, queues every sample
//! in a bounded queue (zenoh's callback never waits on the disk) and writes them from its own
//! thread into MCAP, a chunk flushed at least every second.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use twin_bus::zenoh::{Session, Wait};
use twin_protocol::topics::SCENARIO;
use twin_protocol::{Prefix, ScenarioReply};

use crate::record::{LossBook, RecordStats, Recorder, KEPT_RUNS};
use crate::scene::Scene;
use crate::RecordError;

/// What to do when the queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overflow {
    /// Drop the sample and count it (real time: the robot's loop never waits on the disk).
    Drop,
    /// Wait for room (lockstep: the run slows down, nothing is lost).
    Block,
}

/// A recording's options.
#[derive(Debug, Clone)]
pub struct RecordConfig {
    pub out: PathBuf,
    pub prefix: Prefix,
    /// Key expressions to record; empty: everything under the prefix.
    pub keys: Vec<String>,
    /// Samples the queue holds (default 65536: a minute of a 1 kHz run).
    pub queue: usize,
    pub overflow: Overflow,
    /// The scenario to attach; `None` asks the twin's `scenario` service once samples arrive.
    pub scenario: Option<ScenarioReply>,
    /// A chunk is flushed at least this often.
    pub flush_every: Duration,
    /// Foxglove's own channels (arm, people, obstacles, path, URDF) at this rate of the
    /// twin's clock (Hz); `None`: the contract's messages only.
    pub foxglove_hz: Option<f64>,
    /// A repeatable recording (a lockstep run's, `twin run --repeatable`): each message logged
    /// at its own stamp (the twin's time) instead of its arrival, written in one canonical
    /// order (log time, key, bytes) whatever order the publishers' threads delivered in, chunks
    /// cut by size and by log time, no wall-clock figure in the metadata: the same run gives
    /// the same file byte for byte.
    pub repeatable: bool,
}

impl RecordConfig {
    pub fn new(out: impl Into<PathBuf>, prefix: Prefix) -> Self {
        RecordConfig {
            out: out.into(),
            prefix,
            keys: Vec::new(),
            queue: 1 << 16,
            overflow: Overflow::Drop,
            scenario: None,
            flush_every: Duration::from_secs(1),
            foxglove_hz: Some(crate::scene::DEFAULT_HZ),
            repeatable: false,
        }
    }

    /// The key expressions recorded.
    pub fn key_exprs(&self) -> Vec<String> {
        if self.keys.is_empty() {
            vec![format!("{}/**", self.prefix.as_str())]
        } else {
            self.keys.clone()
        }
    }
}

/// A sample as the subscriber callback hands it over: zenoh's own (its payload shared, not
/// copied, on the publisher's thread) and when it arrived.
pub(crate) struct Received {
    pub sample: twin_bus::zenoh::sample::Sample,
    pub log_time_ns: u64,
}

impl Received {
    pub fn now(sample: twin_bus::zenoh::sample::Sample) -> Self {
        Received {
            sample,
            log_time_ns: now_ns(),
        }
    }

    pub fn key(&self) -> &str {
        self.sample.key_expr().as_str()
    }

    pub fn encoding(&self) -> String {
        self.sample.encoding().to_string()
    }

    /// The payload, contiguous (copied only if zenoh delivered it in fragments).
    pub fn payload(&self) -> std::borrow::Cow<'_, [u8]> {
        self.sample.payload().to_bytes()
    }

    /// Writes it into `recorder`, returning it decoded.
    fn write_to<W: std::io::Write + std::io::Seek>(
        &self,
        recorder: &mut Recorder<W>,
    ) -> Result<Option<twin_protocol::AnyMessage>, RecordError> {
        recorder.write(
            self.key(),
            &self.encoding(),
            &self.payload(),
            self.log_time_ns,
        )
    }
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// CPU time of the calling thread (s).
pub fn thread_cpu_s() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec for the call to write into.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    if rc == 0 {
        t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
    } else {
        f64::NAN
    }
}

/// Adds the Foxglove frame a message completes, if any.
fn draw<W: std::io::Write + std::io::Seek>(
    recorder: &mut Recorder<W>,
    scene: Option<&mut Scene>,
    m: Option<twin_protocol::AnyMessage>,
) -> Result<(), RecordError> {
    if let (Some(scene), Some(m)) = (scene, m) {
        if let Some(f) = scene.on_message(&m) {
            recorder.write_frame(&f)?;
        }
    }
    Ok(())
}

/// How far (ns of log time) a repeatable recording waits for a message stamped before the
/// newest: a lockstep run's late messages (a cycle's diagnostics after the next state) are a
/// few cycles behind; 100 ms of twin time is far more.
const REORDER_WINDOW_NS: u64 = 100_000_000;

/// A repeatable recording's order: the samples held until nothing stamped before them can
/// still come, then written by (stamp, key, bytes). A sample equal byte for byte to the last
/// one written on its key is a node's repeat (an idle twin's person frame sent again for a
/// controller that joined late): how many repeats there are depends on when the nodes joined,
/// and each carries nothing new, so a repeatable recording keeps it once.
#[derive(Default)]
struct Reorder {
    pending: Vec<Received>,
    last: std::collections::HashMap<String, Vec<u8>>,
    newest: u64,
    /// The log time written up to (a later sample stamped before it is written at once).
    written: u64,
    /// The log time of the last chunk cut.
    chunk_at: u64,
}

impl Reorder {
    /// Takes `s`, logged at its own stamp, and writes what no later sample can precede.
    fn push<W: std::io::Write + std::io::Seek>(
        &mut self,
        mut s: Received,
        recorder: &mut Recorder<W>,
        scene: Option<&mut Scene>,
        chunk_ns: u64,
    ) -> Result<(), RecordError> {
        let stamp = twin_protocol::AnyMessage::decode(&s.encoding(), &s.payload())
            .map_or(self.newest, |m| m.stamp().as_nanos());
        s.log_time_ns = stamp.max(self.written);
        self.newest = self.newest.max(s.log_time_ns);
        self.pending.push(s);
        self.write_before(
            self.newest.saturating_sub(REORDER_WINDOW_NS),
            recorder,
            scene,
            chunk_ns,
        )
    }

    /// Writes every held sample logged before `until` (all: `u64::MAX`), in order.
    fn write_before<W: std::io::Write + std::io::Seek>(
        &mut self,
        until: u64,
        recorder: &mut Recorder<W>,
        mut scene: Option<&mut Scene>,
        chunk_ns: u64,
    ) -> Result<(), RecordError> {
        if !self.pending.iter().any(|s| s.log_time_ns < until) {
            return Ok(());
        }
        self.pending.sort_by(|a, b| {
            (a.log_time_ns, a.key(), a.payload()).cmp(&(b.log_time_ns, b.key(), b.payload()))
        });
        let n = self.pending.partition_point(|s| s.log_time_ns < until);
        for s in self.pending.drain(..n) {
            let payload = s.payload();
            if self.last.get(s.key()).is_some_and(|l| *l == *payload) {
                continue;
            }
            self.last.insert(s.key().to_string(), payload.into_owned());
            if s.log_time_ns >= self.chunk_at.saturating_add(chunk_ns) {
                recorder.flush()?;
                self.chunk_at = s.log_time_ns;
            }
            self.written = s.log_time_ns;
            let m = s.write_to(recorder)?;
            draw(recorder, scene.as_deref_mut(), m)?;
        }
        Ok(())
    }
}

/// Writes `s` now, or through the repeatable order when there is one.
fn take<W: std::io::Write + std::io::Seek>(
    s: Received,
    recorder: &mut Recorder<W>,
    scene: Option<&mut Scene>,
    reorder: Option<&mut Reorder>,
    chunk_ns: u64,
) -> Result<(), RecordError> {
    match reorder {
        Some(r) => r.push(s, recorder, scene, chunk_ns),
        None => {
            let m = s.write_to(recorder)?;
            draw(recorder, scene, m)
        }
    }
}

/// A recorder running on its own thread until [`Recording::stop`].
pub struct Recording {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Result<RecordStats, RecordError>>>,
    out: PathBuf,
}

impl Recording {
    /// Subscribes on `session` and starts writing `cfg.out`; returns once subscribed, so
    /// that what is published after this call is recorded.
    pub fn start(session: &Session, cfg: RecordConfig) -> Result<Self, RecordError> {
        let file = File::create(&cfg.out).map_err(|e| RecordError::Io(cfg.out.clone(), e))?;
        let recorder = Recorder::new(BufWriter::with_capacity(1 << 20, file))?;
        let (tx, rx) = sync_channel::<Received>(cfg.queue.max(1));
        let dropped = Arc::new(AtomicU64::new(0));
        // what arrived of each publisher, noted before the queue: a hole there was lost on the
        // way, a sample the queue refuses is ours
        let book = Arc::new(Mutex::new(LossBook::default()));
        let subscribers = subscribe(session, &cfg, tx, &dropped, &book)?;
        let stop = Arc::new(AtomicBool::new(false));
        let writer = Writer {
            recorder,
            rx,
            subscribers,
            stop: stop.clone(),
            dropped,
            book,
            session: session.clone(),
        };
        let out = cfg.out.clone();
        let thread = std::thread::Builder::new()
            .name("twin-record".into())
            .spawn(move || writer.run(cfg))
            .map_err(|e| RecordError::Io(out.clone(), e))?;
        Ok(Recording {
            stop,
            thread: Some(thread),
            out,
        })
    }

    /// Stops subscribing, writes what is queued, the metadata and the summary.
    pub fn stop(mut self) -> Result<RecordStats, RecordError> {
        self.stop.store(true, Ordering::Relaxed);
        let t = self.thread.take().expect("joined once");
        t.join().unwrap_or(Err(RecordError::Panicked))
    }

    pub fn path(&self) -> &Path {
        &self.out
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        if let Some(t) = self.thread.take() {
            self.stop.store(true, Ordering::Relaxed);
            let _ = t.join();
        }
    }
}

/// What a recording holds: `recorded N messages on K keys (L lost on the way, D dropped, G
/// sequence gaps) into FILE`, then a line for each run of lost messages, by key (a gap in the
/// sequence numbers of a key that answers states is a state nobody answered, no loss).
pub fn summary_line(stats: &RecordStats, path: &Path) -> String {
    let mut s = format!(
        "recorded {} messages on {} keys ({} lost on the way, {} dropped, {} sequence gaps) into {}",
        stats.messages(),
        stats.keys.len(),
        stats.lost(),
        stats.dropped,
        stats.gaps(),
        path.display()
    );
    for (key, k) in &stats.keys {
        for run in &k.lost_runs {
            s.push_str(&format!(
                "\nlost on the way (zenoh dropped them before the recorder's subscriber): {key}: {run}"
            ));
        }
        if k.lost > k.lost_runs.iter().map(|r| r.count).sum::<u64>() {
            s.push_str(&format!(
                "\nlost on the way: {key}: {} in all (the first {KEPT_RUNS} runs named)",
                k.lost
            ));
        }
    }
    s
}

/// The subscribers of a recording: each sample booked by its publisher's count as it arrives,
/// then queued for the writer (refused when full with [`Overflow::Drop`], and counted).
fn subscribe(
    session: &Session,
    cfg: &RecordConfig,
    tx: SyncSender<Received>,
    dropped: &Arc<AtomicU64>,
    book: &Arc<Mutex<LossBook>>,
) -> Result<Vec<twin_bus::zenoh::pubsub::Subscriber<()>>, RecordError> {
    let mut subscribers = Vec::new();
    for key in cfg.key_exprs() {
        let tx: SyncSender<Received> = tx.clone();
        let dropped = dropped.clone();
        let book = book.clone();
        let overflow = cfg.overflow;
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |s| {
                let sample = Received::now(s);
                let origin = sample
                    .sample
                    .attachment()
                    .and_then(|a| twin_protocol::Origin::from_bytes(&a.to_bytes()));
                let mut book = book.lock().unwrap_or_else(PoisonError::into_inner);
                book.arrived(sample.key(), origin, sample.log_time_ns);
                match overflow {
                    Overflow::Drop => {
                        if let Err(TrySendError::Full(s)) = tx.try_send(sample) {
                            dropped.fetch_add(1, Ordering::Relaxed);
                            book.dropped(s.key());
                        }
                    }
                    // an error means the recording ended: nothing to keep it for
                    Overflow::Block => {
                        drop(book);
                        let _ = tx.send(sample);
                    }
                }
            })
            .wait()
            .map_err(|e| RecordError::Subscribe(key.clone(), e))?;
        subscribers.push(sub);
    }
    Ok(subscribers)
}

/// The recording's writer thread: the queue into the file until told to stop, then what is
/// still queued, the losses and the summary.
struct Writer {
    recorder: Recorder<BufWriter<File>>,
    rx: std::sync::mpsc::Receiver<Received>,
    subscribers: Vec<twin_bus::zenoh::pubsub::Subscriber<()>>,
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
    book: Arc<Mutex<LossBook>>,
    session: Session,
}

impl Writer {
    fn run(self, cfg: RecordConfig) -> Result<RecordStats, RecordError> {
        let Writer {
            mut recorder,
            rx,
            subscribers,
            stop,
            dropped,
            book,
            session,
        } = self;
        let mut scene = cfg.foxglove_hz.map(Scene::new);
        let mut reorder = cfg.repeatable.then(Reorder::default);
        let chunk_ns = cfg.flush_every.as_nanos().min(u64::MAX as u128) as u64;
        // what belongs to the whole run: at its start, log time 0 when repeatable
        let at_start = || if cfg.repeatable { 0 } else { now_ns() };
        if scene.is_some() {
            recorder.write_robot_description(at_start())?;
        }
        let mut asked = false;
        if let Some(sc) = &cfg.scenario {
            recorder.attach_scenario(&sc.toml, at_start())?;
            asked = true;
        }
        let mut last_flush = Instant::now();
        loop {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(s) => {
                    if !asked {
                        asked = true;
                        let scenario = twin_bus::query(
                            &session,
                            &cfg.prefix,
                            &SCENARIO,
                            Duration::from_millis(500),
                        )
                        .ok()
                        .flatten();
                        if let Some(sc) = &scenario {
                            recorder.attach_scenario(&sc.toml, at_start())?;
                        }
                    }
                    take(s, &mut recorder, scene.as_mut(), reorder.as_mut(), chunk_ns)?;
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            if reorder.is_none() && last_flush.elapsed() >= cfg.flush_every {
                recorder.flush()?;
                last_flush = Instant::now();
            }
            if stop.load(Ordering::Relaxed) {
                // undeclaring waits for callbacks in flight, and one may be waiting for room in
                // the queue (`Overflow::Block`): keep writing while the subscribers go, then
                // what is queued (all of it is kept)
                let undeclare = std::thread::Builder::new()
                    .name("twin-record-undeclare".into())
                    .spawn(move || drop(subscribers))
                    .map_err(|e| RecordError::Io(cfg.out.clone(), e))?;
                while !undeclare.is_finished() {
                    if let Ok(s) = rx.recv_timeout(Duration::from_millis(5)) {
                        take(s, &mut recorder, scene.as_mut(), reorder.as_mut(), chunk_ns)?;
                    }
                }
                let _ = undeclare.join();
                while let Ok(s) = rx.try_recv() {
                    take(s, &mut recorder, scene.as_mut(), reorder.as_mut(), chunk_ns)?;
                }
                break;
            }
        }
        if let Some(r) = reorder.as_mut() {
            r.write_before(u64::MAX, &mut recorder, scene.as_mut(), chunk_ns)?;
        }
        recorder.add_dropped(dropped.load(Ordering::Relaxed));
        let book = std::mem::take(&mut *book.lock().unwrap_or_else(PoisonError::into_inner));
        recorder.note_losses(book);
        let mut extra = BTreeMap::new();
        // what the recording cost this thread (the callbacks' copies are the publishers'
        // threads' and not in it)
        if !cfg.repeatable {
            extra.insert("recorder_cpu_s".into(), format!("{:.6}", thread_cpu_s()));
        }
        extra.insert("prefix".into(), cfg.prefix.as_str().to_string());
        extra.insert("key_exprs".into(), cfg.key_exprs().join(","));
        recorder.finish(&extra)
    }
}
