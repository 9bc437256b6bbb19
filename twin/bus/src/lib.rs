//! Zenoh for the twin's nodes: one way to configure a session from the command line, and typed
//! publishers and subscribers over [`twin_protocol`] (the encoding field carries the schema, and
//! a sample that does not decode is counted and reported, never a panic).
//!
//! Defaults work on one machine without multicast: the robot side (`twin sim`) listens on
//! [`DEFAULT_ENDPOINT`], the other nodes connect to it, and gossip over those links lets peers
//! find each other. Multicast scouting stays off unless a `--zenoh-config` file turns it on.

use std::marker::PhantomData;
use std::path::PathBuf;
use std::sync::Once;
use std::time::Instant;

use thiserror::Error;
use twin_protocol::{decode, encode, encoding, DecodeError, Message, Prefix, Topic};
use zenoh::bytes::Encoding;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;
use zenoh::{Config, Session, Wait};

pub use zenoh;

pub mod realtime;
mod service;
mod subscribe;
pub use service::{query, serve, serve_scenario};
pub use subscribe::{Latest, Received, Sub};

/// The clock a node stamps a message of a cycle with: the wall clock in real time, the
/// twin's own time (`time_s`) in lockstep, where a run must give the same messages every time.
/// The cores take the stamp as an argument; this is the one place a node chooses it.
pub fn stamp_for(stepping: twin_protocol::Stepping, time_s: f64) -> twin_protocol::Stamp {
    match stepping {
        twin_protocol::Stepping::Lockstep => twin_protocol::Stamp::from_clock_s(time_s),
        twin_protocol::Stepping::RealTime => twin_protocol::Stamp::now(),
    }
}

/// Locks `m`, taking the data over from a holder that panicked: the nodes' shared state is
/// plain values kept consistent between statements, so a poisoned lock must not read as
/// "nothing there" (a person absent, a command lost).
pub fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Where the robot side listens and the others connect when nothing is said.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// The runtime setting that halves zenoh's loopback latency on this kind of machine (measured
/// here: 70-85 us round trip instead of 150-190 us over TCP loopback): hand work over to the
/// application threads.
pub const LOW_LATENCY_RUNTIME: &str =
    "(rx:(handover:app),acc:(handover:app),tx:(handover:app),net:(handover:app),app:(worker_threads:2))";

/// Sets `ZENOH_RUNTIME` to [`LOW_LATENCY_RUNTIME`] unless the user set it; call before the
/// first session opens (zenoh reads it once).
pub fn tune_runtime() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("ZENOH_RUNTIME").is_none() {
            std::env::set_var("ZENOH_RUNTIME", LOW_LATENCY_RUNTIME);
        }
    });
}

/// Why the bus could not do what was asked.
#[derive(Debug, Error)]
pub enum BusError {
    #[error("zenoh config {path}")]
    ConfigFile {
        path: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("zenoh setting `{key}` = {value}")]
    Setting {
        key: String,
        value: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("cannot open a zenoh session")]
    Open(#[source] zenoh::Error),
    #[error("zenoh {what} on `{key}`")]
    Declare {
        what: &'static str,
        key: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("publishing on `{key}`")]
    Put {
        key: String,
        #[source]
        source: zenoh::Error,
    },
    #[error(transparent)]
    Prefix(#[from] twin_protocol::PrefixError),
}

/// A session's role in the zenoh network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "lower")]
pub enum Mode {
    Peer,
    Client,
    Router,
}

impl Mode {
    fn as_str(&self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        }
    }
}

/// What a node does about endpoints when the command line names none.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The robot side: listens on [`DEFAULT_ENDPOINT`].
    Listener,
    /// Everything else: connects to [`DEFAULT_ENDPOINT`].
    Connector,
    /// No default endpoint (a run whose nodes share one session).
    Local,
}

/// The zenoh setting of the batches a link's queue holds for the default (data) priority, and
/// the value every node takes: zenoh's largest (its default is 2, 128 KiB: a quarter of a
/// second of a 1 kHz run's messages).
pub const TX_QUEUE_KEY: &str = "transport/link/tx/queue/size/data";
pub const TX_QUEUE_BATCHES: usize = 16;

/// The zenoh options every node takes.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ZenohArgs {
    /// Endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable).
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Zenoh mode (default peer).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// A zenoh JSON5 config file; the flags above override what it says.
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Key prefix shared by the nodes of one twin.
    #[arg(long, default_value = twin_protocol::topics::DEFAULT_PREFIX)]
    pub prefix: String,
}

/// What the command line gives without flags: no endpoints given, the default mode and
/// prefix (`twin`), as the nodes' own defaults.
impl Default for ZenohArgs {
    fn default() -> Self {
        ZenohArgs {
            connect: Vec::new(),
            listen: Vec::new(),
            mode: None,
            zenoh_config: None,
            prefix: twin_protocol::topics::DEFAULT_PREFIX.into(),
        }
    }
}

fn set(config: &mut Config, key: &str, value: String) -> Result<(), BusError> {
    config
        .insert_json5(key, &value)
        .map_err(|source| BusError::Setting {
            key: key.into(),
            value,
            source,
        })
}

fn endpoints(list: &[String]) -> String {
    serde_json::to_string(list).unwrap_or_else(|_| "[]".into())
}

impl ZenohArgs {
    /// The command line that parses back into these options (for the child processes of a
    /// split run).
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = Vec::new();
        for e in &self.connect {
            a.extend(["--connect".into(), e.into()]);
        }
        for e in &self.listen {
            a.extend(["--listen".into(), e.into()]);
        }
        if let Some(m) = self.mode {
            a.extend(["--mode".into(), m.as_str().into()]);
        }
        if let Some(f) = &self.zenoh_config {
            a.extend(["--zenoh-config".into(), f.into()]);
        }
        a.extend(["--prefix".into(), (&self.prefix).into()]);
        a
    }

    /// The key prefix, validated.
    pub fn prefix(&self) -> Result<Prefix, BusError> {
        Ok(Prefix::new(&self.prefix)?)
    }

    /// The session config for a node of `role`.
    pub fn config(&self, role: Role) -> Result<Config, BusError> {
        let mut config = match &self.zenoh_config {
            Some(path) => Config::from_file(path).map_err(|source| BusError::ConfigFile {
                path: path.display().to_string(),
                source,
            })?,
            None => {
                let mut c = Config::default();
                set(&mut c, "scouting/multicast/enabled", "false".into())?;
                // the most batches zenoh allows towards each peer (lazily allocated): a peer
                // that stalls for tens of milliseconds (a descheduled recorder) no longer makes
                // the real-time publishers' Drop congestion control lose its messages
                set(&mut c, TX_QUEUE_KEY, TX_QUEUE_BATCHES.to_string())?;
                c
            }
        };
        let mode = self.mode.unwrap_or(Mode::Peer);
        if self.zenoh_config.is_none() || self.mode.is_some() {
            set(&mut config, "mode", format!("\"{}\"", mode.as_str()))?;
        }
        let (mut listen, mut connect) = (self.listen.clone(), self.connect.clone());
        if listen.is_empty() && connect.is_empty() && self.zenoh_config.is_none() {
            match (role, mode) {
                (Role::Listener, _) | (_, Mode::Router) => listen.push(DEFAULT_ENDPOINT.into()),
                (Role::Connector, _) => connect.push(DEFAULT_ENDPOINT.into()),
                (Role::Local, _) => {}
            }
        }
        if listen.is_empty() && !connect.is_empty() && mode == Mode::Peer {
            // peers form a mesh: one that only connects also listens on a free port, so the
            // peers it learns of by gossip (a tracker, a recorder) can reach it; on loopback
            // when everything it connects to is local, on a socket of its own when everything
            // it connects to is one
            let unix = connect.iter().all(|e| e.starts_with("unixsock-stream/"));
            let local = connect
                .iter()
                .all(|e| e.contains("127.0.0.1") || e.contains("[::1]") || e.contains("localhost"));
            listen.push(if unix {
                format!("unixsock-stream/{}", fresh_socket_path().display())
            } else if local {
                "tcp/127.0.0.1:0".into()
            } else {
                "tcp/[::]:0".into()
            });
        }
        if !listen.is_empty() || self.zenoh_config.is_none() {
            set(&mut config, "listen/endpoints", endpoints(&listen))?;
        }
        if !connect.is_empty() || self.zenoh_config.is_none() {
            set(&mut config, "connect/endpoints", endpoints(&connect))?;
        }
        if !connect.is_empty() {
            // keep retrying the connection at start: the other side may come up later, and
            // a node started with it should join within a tenth of a second, not zenoh's
            // default backoff of 1 s doubling to 4 s
            set(&mut config, "connect/timeout_ms", "-1".into())?;
            set(
                &mut config,
                "connect/retry",
                "{ period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2 }".into(),
            )?;
        }
        Ok(config)
    }

    /// Opens the session for a node of `role`.
    pub fn open(&self, role: Role) -> Result<Session, BusError> {
        open(self.config(role)?)
    }
}

/// Opens a session (after [`tune_runtime`]).
pub fn open(config: Config) -> Result<Session, BusError> {
    tune_runtime();
    zenoh::open(config).wait().map_err(BusError::Open)
}

/// A config with explicit endpoints and no multicast, for runs that wire sessions themselves.
pub fn config_with(listen: &[String], connect: &[String]) -> Result<Config, BusError> {
    ZenohArgs {
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        ..ZenohArgs::default()
    }
    .config(Role::Local)
}

/// A typed publisher; encodes into a reused buffer and numbers what it puts (the
/// [`Origin`](twin_protocol::Origin) attached to each message), so that a subscriber can tell
/// a message lost on the way.
pub struct Pub<M> {
    publisher: Publisher<'static>,
    key: String,
    buf: Vec<u8>,
    origin: twin_protocol::Origin,
    _m: PhantomData<fn(M)>,
}

/// An id for a new publisher of `session`: its session's id and the process's count of
/// publishers, hashed (unique among the publishers of a key in practice; not secret).
fn publisher_id(session: &Session) -> u64 {
    use std::hash::{Hash, Hasher};
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let mut h = std::hash::DefaultHasher::new();
    session.zid().to_string().hash(&mut h);
    std::process::id().hash(&mut h);
    N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
        .hash(&mut h);
    h.finish()
}

impl<M: Message> Pub<M> {
    /// Declares the publisher of `topic` under `prefix`.
    pub fn new(session: &Session, prefix: &Prefix, topic: &Topic<M>) -> Result<Self, BusError> {
        Self::at(session, prefix.key(topic))
    }

    /// Declares a publisher of `M` on an explicit key (a topic with one key per source, such as
    /// one person's body at [`Prefix::person_key`]).
    pub fn at(session: &Session, key: String) -> Result<Self, BusError> {
        let publisher = session
            .declare_publisher(key.clone())
            .encoding(encoding::<M>())
            .wait()
            .map_err(declare_error("publisher", &key))?;
        Ok(Pub {
            publisher,
            key,
            buf: Vec::with_capacity(512),
            origin: twin_protocol::Origin {
                publisher: publisher_id(session),
                count: 0,
            },
            _m: PhantomData,
        })
    }

    pub fn put(&mut self, m: &M) -> Result<(), BusError> {
        encode(m, &mut self.buf);
        let origin = self.origin;
        self.origin.count += 1;
        self.publisher
            .put(self.buf.as_slice())
            .attachment(origin.to_bytes().to_vec())
            .wait()
            .map_err(|source| BusError::Put {
                key: self.key.clone(),
                source,
            })
    }

    /// The origin the next message will carry.
    pub fn origin(&self) -> twin_protocol::Origin {
        self.origin
    }

    pub fn key(&self) -> &str {
        &self.key
    }
}

fn declare_error<'k>(
    what: &'static str,
    key: &'k str,
) -> impl FnOnce(zenoh::Error) -> BusError + 'k {
    move |source| BusError::Declare {
        what,
        key: key.to_string(),
        source,
    }
}

/// A callback subscriber of `topic`: `on` gets each sample decoded (or why it did not decode)
/// and its arrival time. It runs on zenoh's thread, or on the publisher's thread in a shared
/// session: keep it short.
pub fn on_message<M: Message>(
    session: &Session,
    prefix: &Prefix,
    topic: &Topic<M>,
    on: impl Fn(Result<M, DecodeError>, Instant) + Send + Sync + 'static,
) -> Result<Subscriber<()>, BusError> {
    on_key::<M>(session, prefix.key(topic), on)
}

/// Like [`on_message`], on an explicit key expression (`prefix/human/capsules/*`: every person).
pub fn on_key<M: Message>(
    session: &Session,
    key: String,
    on: impl Fn(Result<M, DecodeError>, Instant) + Send + Sync + 'static,
) -> Result<Subscriber<()>, BusError> {
    let expected = Encoding::from(encoding::<M>());
    session
        .declare_subscriber(key.clone())
        .callback(move |sample| on(decode_expected::<M>(&sample, &expected), Instant::now()))
        .wait()
        .map_err(declare_error("subscriber", &key))
}

/// Decodes a sample as `M`, checking the schema in its encoding.
pub fn decode_sample<M: Message>(sample: &Sample) -> Result<M, DecodeError> {
    let enc = sample.encoding().to_string();
    decode::<M>(Some(&enc), &sample.payload().to_bytes())
}

/// Decodes a sample as `M`; when its encoding is exactly `expected` (the usual case) the schema
/// string is not parsed again.
pub fn decode_expected<M: Message>(sample: &Sample, expected: &Encoding) -> Result<M, DecodeError> {
    if sample.encoding() == expected {
        decode::<M>(None, &sample.payload().to_bytes())
    } else {
        decode_sample::<M>(sample)
    }
}

/// A free TCP port on loopback for a run's own endpoints (`tcp/127.0.0.1:PORT`).
pub fn free_loopback_endpoint() -> std::io::Result<String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(format!("tcp/127.0.0.1:{}", l.local_addr()?.port()))
}

/// How the nodes of a run on one host join: loopback TCP, or a Unix domain socket (zenoh's
/// `unixsock-stream`; no TCP stack between the processes). Across hosts it is always TCP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LocalLink {
    Tcp,
    #[default]
    Unix,
}

/// A free endpoint on this host for `link`: a loopback TCP port, or a fresh socket path in the
/// temporary directory (zenoh takes the path, and a `.lock` beside it, and removes both when
/// the session closes).
pub fn free_local_endpoint(link: LocalLink) -> std::io::Result<String> {
    match link {
        LocalLink::Tcp => free_loopback_endpoint(),
        LocalLink::Unix => Ok(format!("unixsock-stream/{}", fresh_socket_path().display())),
    }
}

/// A socket path no one uses: the process, a counter and the clock in the name; in `/tmp`
/// when the temporary directory's path is too long for a socket address (108 bytes). The
/// sockets (and zenoh's `.lock` files beside them) of processes that no longer run, killed
/// before zenoh could remove them, are removed first.
fn fresh_socket_path() -> std::path::PathBuf {
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let name = format!("twin-{}-{n}-{nanos}.sock", std::process::id());
    let dir = std::env::temp_dir();
    let dir = if dir.join(&name).as_os_str().len() < 100 {
        dir
    } else {
        std::path::PathBuf::from("/tmp")
    };
    if n == 0 {
        remove_stale_sockets(&dir);
    }
    dir.join(name)
}

/// Removes from `dir` the socket files [`free_local_endpoint`] named (`twin-PID-...sock`, and
/// their `.lock`) whose process no longer runs: a node killed hard leaves its socket behind.
/// How many were removed.
pub fn remove_stale_sockets(dir: &std::path::Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(socket_owner) else {
            continue;
        };
        if !process_runs(pid) && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Removes a Unix socket endpoint's file and zenoh's lock beside it when dropped (nothing for
/// other endpoints): a launcher holds one for the socket its children listen on, so that a
/// child killed hard leaves no file behind once the run ends.
#[derive(Debug)]
pub struct SocketFileGuard(pub String);

impl Drop for SocketFileGuard {
    fn drop(&mut self) {
        if let Some(path) = self.0.strip_prefix("unixsock-stream/") {
            let _ = std::fs::remove_file(path);
            let _ = std::fs::remove_file(format!("{path}.lock"));
        }
    }
}

/// The process id in a socket file's name of ours (`twin-PID-N-NANOS.sock[.lock]`).
fn socket_owner(name: &str) -> Option<u32> {
    let rest = name.strip_prefix("twin-")?;
    if !(rest.ends_with(".sock") || rest.ends_with(".sock.lock")) {
        return None;
    }
    let mut parts = rest.split('-');
    let pid = parts.next()?.parse().ok()?;
    (parts.count() == 2).then_some(pid)
}

/// Whether process `pid` runs (or exists and is another user's).
fn process_runs(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: signal 0 only checks that the process exists; nothing is sent
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// A split run's child killed hard (SIGKILL) left its Unix socket file, and zenoh's lock
    /// beside it, in the temporary directory for good: the next node removes those of
    /// processes that no longer run, and keeps the others.
    #[test]
    fn a_killed_nodes_socket_file_is_removed_and_a_running_ones_kept() {
        let dir = std::env::temp_dir().join(format!("twin-bus-sockets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = [
            format!("twin-{dead}-0-123.sock"),
            format!("twin-{dead}-0-123.sock.lock"),
        ];
        let live = format!("twin-{}-3-456.sock", std::process::id());
        let other = "twin-notes.sock".to_string();
        for f in stale.iter().chain([&live, &other]) {
            std::fs::write(dir.join(f), b"").unwrap();
        }
        assert_eq!(remove_stale_sockets(&dir), 2);
        for f in &stale {
            assert!(!dir.join(f).exists(), "{f}");
        }
        assert!(dir.join(&live).exists() && dir.join(&other).exists());
        let _ = std::fs::remove_dir_all(dir);
    }

    /// `ZenohArgs::default()` had an empty prefix (a derived `Default`) where the command line
    /// gives `twin`: code that built its options from the default joined no twin.
    #[test]
    fn the_default_options_are_the_command_lines_without_flags() {
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            zenoh: ZenohArgs,
        }
        assert_eq!(Cli::parse_from(["node"]).zenoh, ZenohArgs::default());
        assert_eq!(ZenohArgs::default().prefix().unwrap(), Prefix::default());
    }

    #[test]
    fn defaults_listen_on_the_robot_and_connect_elsewhere() {
        let a = ZenohArgs {
            prefix: "twin".into(),
            ..Default::default()
        };
        let l = a.config(Role::Listener).unwrap();
        assert_eq!(
            l.get_json("listen/endpoints").unwrap(),
            format!("[\"{DEFAULT_ENDPOINT}\"]")
        );
        let c = a.config(Role::Connector).unwrap();
        assert_eq!(
            c.get_json("connect/endpoints").unwrap(),
            format!("[\"{DEFAULT_ENDPOINT}\"]")
        );
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json(TX_QUEUE_KEY).unwrap(), "16");
        // a node that starts before its peer joins within 0.1 s of it, not after zenoh's 1-4 s
        assert!(c
            .get_json("connect/retry")
            .unwrap()
            .contains("\"period_init_ms\":100"));
    }

    #[test]
    fn a_missing_config_file_is_named() {
        let a = ZenohArgs {
            zenoh_config: Some("/nonexistent/z.json5".into()),
            ..Default::default()
        };
        let e = a.config(Role::Listener).unwrap_err();
        assert_eq!(e.to_string(), "zenoh config /nonexistent/z.json5");
        // zenoh's reason is the cause, for `{:#}` and `twin_types::Chain` to print
        let cause = std::error::Error::source(&e).expect("zenoh's error");
        assert!(!cause.to_string().is_empty());
    }

    /// zenoh's errors print their cause in their own message and return it as their source:
    /// through `Chain` a cause was printed twice.
    #[test]
    fn a_zenoh_error_prints_each_cause_once() {
        let config = config_with(&["tcp/256.1.1.1:7447".into()], &[]).unwrap();
        let e = open(config).expect_err("an endpoint that cannot be bound");
        let text = twin_types::Chain(&e).to_string();
        let mut cause = std::error::Error::source(&e);
        assert!(cause.is_some(), "{text}");
        while let Some(c) = cause {
            let c_text = c.to_string();
            assert_eq!(text.matches(&c_text).count(), 1, "{c_text:?} in {text:?}");
            cause = c.source();
        }
    }

    #[test]
    fn a_config_file_is_read_and_the_flags_override_it() {
        let path = std::env::temp_dir().join(format!("twin-bus-{}.json5", std::process::id()));
        std::fs::write(
            &path,
            r#"{ mode: "client", connect: { endpoints: ["tcp/10.0.0.1:7447"] } }"#,
        )
        .unwrap();
        let mut a = ZenohArgs {
            zenoh_config: Some(path.clone()),
            ..Default::default()
        };
        let c = a.config(Role::Connector).unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"client\"");
        assert_eq!(
            c.get_json("connect/endpoints").unwrap(),
            "[\"tcp/10.0.0.1:7447\"]"
        );
        a.connect = vec!["tcp/127.0.0.1:9000".into()];
        a.mode = Some(Mode::Peer);
        let c = a.config(Role::Connector).unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"peer\"");
        assert_eq!(
            c.get_json("connect/endpoints").unwrap(),
            "[\"tcp/127.0.0.1:9000\"]"
        );
        std::fs::write(&path, "{ mode: ").unwrap();
        let e = a.config(Role::Connector).unwrap_err().to_string();
        assert!(e.contains(&path.display().to_string()), "{e}");
        let _ = std::fs::remove_file(&path);
    }
}
