//! The live tracker node (`human-tracker live --mvn udp/ADDRESS:PORT`): a thin shell around a
//! [`LiveSource`]: the socket's datagrams in, each tracked person's body out on
//! `human/capsules/<person>` as the replay node publishes a recording's (stamped with its
//! receive time, the suit's time code as its recording time), and the source's counters on
//! stderr and `human/live/status`. A person silent longer than the stale time is said to be
//! stale; the controller's own stale rule then applies to their last body (it ages).

use std::io::Read;
use std::net::{SocketAddr, TcpListener, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use thiserror::Error;
use twin_bus::zenoh::Session;
use twin_bus::{BusError, Pub};
use twin_protocol::{topics, BodyCapsules, LiveStatus, Prefix, PrefixError, Stamp};
use twin_world::Histogram;

use crate::mvn::{LiveCounters, LiveFrame, LiveSource, MvnSource, SourceConfig, MAX_DATAGRAM};

/// Where the stream comes in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// Datagrams on a UDP socket bound here (MVN's default).
    Udp(SocketAddr),
    /// MVN's TCP streaming: the messages back to back on a connection MVN opens to here.
    Tcp(SocketAddr),
}

impl Endpoint {
    /// `udp/ADDRESS:PORT` or `tcp/ADDRESS:PORT` (zenoh's locator form; a bare `ADDRESS:PORT` is
    /// UDP).
    pub fn parse(text: &str) -> Result<Self, String> {
        let (proto, addr) = match text.split_once('/') {
            Some((p, a)) => (p, a),
            None => ("udp", text),
        };
        let a: SocketAddr = addr.parse().map_err(|e| {
            format!("`{text}`: {e} (expected udp/ADDRESS:PORT, e.g. udp/0.0.0.0:9763)")
        })?;
        match proto {
            "udp" => Ok(Endpoint::Udp(a)),
            "tcp" => Ok(Endpoint::Tcp(a)),
            p => Err(format!("`{text}`: protocol `{p}` (udp or tcp)")),
        }
    }

    pub fn address(&self) -> SocketAddr {
        match self {
            Endpoint::Udp(a) | Endpoint::Tcp(a) => *a,
        }
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::Udp(a) => write!(f, "udp/{a}"),
            Endpoint::Tcp(a) => write!(f, "tcp/{a}"),
        }
    }
}

/// Why the live node could not run.
#[derive(Debug, Error)]
pub enum LiveError {
    #[error("cannot listen for the MVN stream on {endpoint}")]
    Bind {
        endpoint: Endpoint,
        #[source]
        source: std::io::Error,
    },
    #[error("reading the MVN stream on {endpoint}")]
    Read {
        endpoint: Endpoint,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Person(#[from] PrefixError),
    #[error("the body's height: {0}")]
    Height(#[from] crate::body::BodyError),
}

/// What the live node needs besides its session.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    pub prefix: Prefix,
    pub endpoint: Endpoint,
    pub source: SourceConfig,
    /// Character `c` is the person `{person_prefix}{c}`.
    pub person_prefix: String,
    /// A person silent this long is stale (s).
    pub stale_s: f64,
    /// Counters on stderr this often (s; `None`: at the end only).
    pub report_every_s: Option<f64>,
    /// Stop after this many body frames, or after this long (s).
    pub max_frames: Option<u64>,
    pub duration_s: Option<f64>,
    pub quiet: bool,
    /// Stamp each body with the twin's clock (the newest robot state's `time_s` when it
    /// arrived) instead of the node's own, so that a run's recording holds its live people on
    /// the twin's time, as the replay node's are.
    pub twin_clock: bool,
}

/// What the node did: the source's counters and the receive-to-publish latency.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveStats {
    pub counters: LiveCounters,
    pub published: u64,
    pub characters: Vec<u8>,
    /// Every character whose body the stream carried, followed or not.
    pub in_stream: Vec<u8>,
    /// Receive to publish (us).
    pub latency_us: twin_world::Percentiles,
    /// What the user should change in MVN, if the stream carries no usable pose.
    pub hint: Option<String>,
    pub scale_error: Option<String>,
}

impl std::fmt::Display for LiveStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = &self.counters;
        write!(
            f,
            "human-tracker live: {} datagrams, {} samples applied, {} lost (holes in the sample \
             counter; a sender may skip samples), {} out of order and {} duplicates dropped, {} \
             restarts, {} refused{}, {} split samples dropped, {} datagrams of other characters, \
             {} beyond the people capacity, {} props ignored; characters {:?}; receive to \
             publish p50 {:.0} us, p99 {:.0} us, max {:.0} us",
            c.datagrams,
            c.samples_applied,
            c.samples_lost,
            c.out_of_order,
            c.duplicates,
            c.restarts,
            c.refused_total(),
            refusals(c),
            c.incomplete,
            c.foreign_characters,
            c.over_capacity,
            c.props_ignored,
            self.characters,
            self.latency_us.p50,
            self.latency_us.p99,
            self.latency_us.max,
        )
    }
}

/// ` (short 2, magic 1, ...)` for the reasons that occurred.
fn refusals(c: &LiveCounters) -> String {
    let parts: Vec<String> = crate::mvn::Refusal::ALL
        .iter()
        .zip(c.refused)
        .filter(|(_, n)| *n > 0)
        .map(|(r, n)| format!("{} {n}", r.name()))
        .collect();
    if parts.is_empty() {
        String::new()
    } else {
        format!(" ({})", parts.join(", "))
    }
}

/// One person's publisher and message.
struct Person {
    character: u8,
    publisher: Pub<BodyCapsules>,
    msg: BodyCapsules,
    frames: u64,
}

/// The node's state between datagrams.
struct Shell {
    cfg: LiveConfig,
    source: MvnSource,
    people: Vec<Person>,
    frames: Vec<LiveFrame>,
    latency: Histogram,
    published: u64,
    status: Pub<LiveStatus>,
    status_seq: u64,
    start: Instant,
    /// The newest robot state's time (f64 bits; NaN before any), with `twin_clock`.
    twin_time: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl Shell {
    fn datagram(
        &mut self,
        session: &Session,
        bytes: &[u8],
        arrived: Instant,
        stamp: Stamp,
    ) -> Result<(), LiveError> {
        let received_s = arrived.duration_since(self.start).as_secs_f64();
        self.frames.clear();
        self.source.datagram(bytes, received_s, &mut self.frames);
        for i in 0..self.frames.len() {
            let f = self.frames[i];
            let p = match self.people.iter().position(|p| p.character == f.character) {
                Some(p) => p,
                None => {
                    let person = format!("{}{}", self.cfg.person_prefix, f.character);
                    let key = self.cfg.prefix.person_key(&person)?;
                    self.people.push(Person {
                        character: f.character,
                        publisher: Pub::at(session, key)?,
                        msg: crate::replay::Replay::message(&person),
                        frames: 0,
                    });
                    self.people.len() - 1
                }
            };
            let p = &mut self.people[p];
            let twin_t = f64::from_bits(self.twin_time.load(Ordering::Relaxed));
            p.msg.seq = p.frames;
            p.msg.stamp = stamp;
            p.msg.time_s = if twin_t.is_nan() { received_s } else { twin_t };
            p.msg.recording_time_s = f64::from(f.time_ms) * 1e-3;
            p.msg.next_time_s = f64::INFINITY;
            p.msg.measured_speed_m_s = f.measured_speed_m_s;
            p.msg.capsules.clear();
            p.msg
                .capsules
                .extend(f.capsules.iter().map(twin_types::BodyCapsule::from));
            p.publisher.put(&p.msg)?;
            p.frames += 1;
            self.published += 1;
            self.latency.record(arrived.elapsed().as_secs_f64() * 1e6);
        }
        Ok(())
    }

    fn stats(&self) -> LiveStats {
        LiveStats {
            counters: self.source.counters().clone(),
            published: self.published,
            characters: self.source.seen(),
            in_stream: self.source.bodies_in_stream(),
            latency_us: self.latency.percentiles(),
            hint: self.source.hint(),
            scale_error: self.source.scale_error().map(str::to_string),
        }
    }

    /// The counters on `human/live/status`, stamped `stamp`.
    fn publish_status(&mut self, stamp: Stamp) -> Result<(), LiveError> {
        let c = self.source.counters();
        let now = self.start.elapsed().as_secs_f64();
        let l = self.latency.percentiles();
        let status = LiveStatus {
            seq: self.status_seq,
            stamp,
            source: format!("mvn {}", self.cfg.endpoint),
            datagrams: c.datagrams,
            samples_applied: c.samples_applied,
            samples_lost: c.samples_lost,
            out_of_order: c.out_of_order,
            duplicates: c.duplicates,
            restarts: c.restarts,
            refused: c.refused_total(),
            incomplete: c.incomplete,
            foreign: c.foreign_characters,
            over_capacity: c.over_capacity,
            props_ignored: c.props_ignored,
            characters: self.source.seen().len() as u32,
            stale: self.source.stale(now, self.cfg.stale_s).len() as u32,
            latency_p50_us: l.p50,
            latency_p99_us: l.p99,
            latency_max_us: l.max,
        };
        self.status.put(&status)?;
        self.status_seq += 1;
        Ok(())
    }
}

/// Runs the node until `stop`, the frame count or the duration.
pub fn run(session: &Session, cfg: &LiveConfig, stop: &AtomicBool) -> Result<LiveStats, LiveError> {
    let source = MvnSource::new(cfg.source.clone())?;
    let mut shell = Shell {
        status: Pub::new(session, &cfg.prefix, &topics::LIVE_STATUS)?,
        cfg: cfg.clone(),
        source,
        people: Vec::new(),
        frames: Vec::new(),
        latency: Histogram::new(),
        published: 0,
        status_seq: 0,
        start: Instant::now(),
        twin_time: std::sync::Arc::new(std::sync::atomic::AtomicU64::new(f64::NAN.to_bits())),
    };
    let _clock = if cfg.twin_clock {
        let t = shell.twin_time.clone();
        Some(twin_bus::on_message(
            session,
            &cfg.prefix,
            &topics::ROBOT_STATE,
            move |m, _| {
                if let Ok(s) = m {
                    t.store(s.time_s.to_bits(), Ordering::Relaxed);
                }
            },
        )?)
    } else {
        None
    };
    let endpoint = cfg.endpoint;
    let mut last_report = Instant::now();
    let mut last_status = Instant::now();
    let mut stale_said: Vec<u8> = Vec::new();
    let done = |shell: &Shell| {
        stop.load(Ordering::Relaxed)
            || cfg.max_frames.is_some_and(|m| shell.published >= m)
            || cfg
                .duration_s
                .is_some_and(|d| shell.start.elapsed().as_secs_f64() >= d)
    };
    let tick = |shell: &mut Shell| -> Result<(), LiveError> {
        if last_status.elapsed() >= Duration::from_secs(1) {
            shell.publish_status(Stamp::now())?;
            last_status = Instant::now();
            let now = shell.start.elapsed().as_secs_f64();
            let stale = shell.source.stale(now, cfg.stale_s);
            for c in &stale {
                if !stale_said.contains(c) && !cfg.quiet {
                    eprintln!(
                        "human-tracker live: {}{c} silent for more than {:.0} ms: stale",
                        cfg.person_prefix,
                        cfg.stale_s * 1e3
                    );
                }
            }
            stale_said = stale;
        }
        if let Some(every) = cfg.report_every_s {
            if last_report.elapsed().as_secs_f64() >= every && !cfg.quiet {
                eprintln!("{}", shell.stats());
                if let Some(h) = shell.source.hint() {
                    eprintln!("human-tracker live: {h}");
                }
                last_report = Instant::now();
            }
        }
        Ok(())
    };
    match endpoint {
        Endpoint::Udp(a) => serve_udp(&mut shell, session, a, cfg.quiet, done, tick)?,
        Endpoint::Tcp(a) => serve_tcp(&mut shell, session, a, done, tick)?,
    }
    shell.publish_status(Stamp::now())?;
    Ok(shell.stats())
}

/// A read that found nothing this time (its timeout, a non-blocking socket, a signal).
fn idle(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::Interrupted
    )
}

/// The UDP loop: each datagram into the shell, `tick` between reads, until `done`.
fn serve_udp(
    shell: &mut Shell,
    session: &Session,
    a: std::net::SocketAddr,
    quiet: bool,
    done: impl Fn(&Shell) -> bool,
    mut tick: impl FnMut(&mut Shell) -> Result<(), LiveError>,
) -> Result<(), LiveError> {
    let endpoint = Endpoint::Udp(a);
    let socket = UdpSocket::bind(a).map_err(|source| LiveError::Bind { endpoint, source })?;
    // a second's worth of a flood between reads is kept, not dropped by the kernel
    let _ = set_receive_buffer(&socket, 4 << 20);
    socket
        .set_read_timeout(Some(Duration::from_millis(20)))
        .map_err(|source| LiveError::Read { endpoint, source })?;
    if !quiet {
        eprintln!(
            "human-tracker live: MVN stream on {endpoint} (point MVN's Network Streamer \
             here: Position + Orientation (Quaternion), Z-up)"
        );
    }
    let mut buf = vec![0u8; MAX_DATAGRAM + 1];
    while !done(shell) {
        match socket.recv_from(&mut buf) {
            Ok((n, _)) => {
                let arrived = Instant::now();
                shell.datagram(session, &buf[..n], arrived, Stamp::now())?;
            }
            Err(e) if idle(&e) => {}
            Err(source) => return Err(LiveError::Read { endpoint, source }),
        }
        tick(shell)?;
    }
    Ok(())
}

/// The TCP loop: one sender at a time, its stream cut into messages, each into the shell;
/// a sender that hangs up is waited for again.
fn serve_tcp(
    shell: &mut Shell,
    session: &Session,
    a: std::net::SocketAddr,
    done: impl Fn(&Shell) -> bool,
    mut tick: impl FnMut(&mut Shell) -> Result<(), LiveError>,
) -> Result<(), LiveError> {
    let endpoint = Endpoint::Tcp(a);
    let listener = TcpListener::bind(a).map_err(|source| LiveError::Bind { endpoint, source })?;
    listener
        .set_nonblocking(true)
        .map_err(|source| LiveError::Read { endpoint, source })?;
    let mut buf = vec![0u8; MAX_DATAGRAM + 1];
    let mut framer = crate::mvn::framing::TcpFramer::default();
    let mut conn: Option<std::net::TcpStream> = None;
    while !done(shell) {
        if conn.is_none() {
            match listener.accept() {
                Ok((s, _)) => {
                    let _ = s.set_read_timeout(Some(Duration::from_millis(20)));
                    framer = Default::default();
                    conn = Some(s);
                }
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
        if let Some(s) = &mut conn {
            match s.read(&mut buf) {
                Ok(0) => conn = None,
                Ok(n) => {
                    let arrived = Instant::now();
                    framer.push(&buf[..n]);
                    while let Some(m) = framer.next_message() {
                        shell.datagram(session, &m, arrived, Stamp::now())?;
                    }
                }
                Err(e) if idle(&e) => {}
                Err(_) => conn = None,
            }
        }
        tick(shell)?;
    }
    Ok(())
}

/// SO_RCVBUF, as far as the system grants it.
fn set_receive_buffer(socket: &UdpSocket, bytes: i32) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    // SAFETY: a valid socket descriptor and a pointer to an int of the size passed
    let r = unsafe {
        libc::setsockopt(
            socket.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            &bytes as *const i32 as *const libc::c_void,
            std::mem::size_of::<i32>() as libc::socklen_t,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}
