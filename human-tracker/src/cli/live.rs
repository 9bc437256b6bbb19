//! `human-tracker live` (a live suit's stream in, people out on the bus) and `human-tracker
//! stream` (a recording sent as MVN sends a suit, for labs without one and for tests).

use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use twin_bus::{Role, ZenohArgs};

use super::ImportArgs;
use crate::live::{Endpoint, LiveConfig, LiveStats};
use crate::load_recording;
use crate::mvn::stream::{Faults, StreamConfig, Streamer, WRITABLE};
use crate::mvn::{MessageType, SourceConfig};
use crate::placement::SuitPlacement;
use crate::replay::Placement;

/// The project's people capacity: the controller's cost holds 16 people.
pub const PEOPLE_CAPACITY: usize = 16;

/// `human-tracker live`: a live suit's stream as tracked people.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct LiveArgs {
    /// Where MVN's Network Streamer sends: udp/ADDRESS:PORT (MVN's default port is 9763) or
    /// tcp/ADDRESS:PORT.
    #[arg(long, default_value = "udp/0.0.0.0:9763")]
    pub mvn: String,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The characters to follow, e.g. 0,1 (default all, up to --capacity).
    #[arg(long, default_value = "all")]
    pub characters: String,
    /// The most people followed at once (the controller holds 16).
    #[arg(long, default_value_t = PEOPLE_CAPACITY)]
    pub capacity: usize,
    /// Where each person's first body stands in the robot's base frame (the floor point under
    /// the pelvis), X,Y,Z in m, as the replay node places a recording's start (default
    /// 1,0,-0.75).
    #[arg(long, allow_hyphen_values = true, conflicts_with = "placement")]
    pub at: Option<String>,
    /// The suit frame's heading about the base's z axis (deg; default 180).
    #[arg(long, allow_hyphen_values = true, conflicts_with = "placement")]
    pub yaw_deg: Option<f64>,
    /// The suit frame's placement as `twin calibrate-suit` measured it (TOML): the suit
    /// frame's own origin placed, not the person's start.
    #[arg(long)]
    pub placement: Option<PathBuf>,
    /// The body's height until the suit's scale message sizes it (m).
    #[arg(long, default_value_t = 1.75)]
    pub height_m: f64,
    /// Character C is the person PREFIX + C (`mvn0`, `mvn1`, ...).
    #[arg(long, default_value = "mvn")]
    pub person_prefix: String,
    /// A character silent this long is stale (ms).
    #[arg(long, default_value_t = 100.0)]
    pub stale_ms: f64,
    /// The counters on stderr this often (s).
    #[arg(long, default_value_t = 10.0)]
    pub report_every_s: f64,
    /// Stop after this many body frames.
    #[arg(long)]
    pub max_frames: Option<u64>,
    /// Stop after this long (s).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// No counters on stderr but the last.
    #[arg(long)]
    pub quiet: bool,
    /// Stamp the bodies with the twin's clock (its robot states' time) instead of the node's.
    #[arg(long)]
    pub twin_clock: bool,
}

impl LiveArgs {
    /// Defaults for a stream at `mvn`, as the command line gives them.
    pub fn at(mvn: &str) -> Self {
        LiveArgs {
            mvn: mvn.to_string(),
            zenoh: ZenohArgs::default(),
            characters: "all".into(),
            capacity: PEOPLE_CAPACITY,
            at: None,
            yaw_deg: None,
            placement: None,
            height_m: 1.75,
            person_prefix: "mvn".into(),
            stale_ms: 100.0,
            report_every_s: 10.0,
            max_frames: None,
            duration_s: None,
            quiet: false,
            twin_clock: false,
        }
    }

    /// The command line that parses back into these options (`twin run --split`'s child).
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = vec!["--mvn".into(), (&self.mvn).into()];
        a.extend(self.zenoh.to_args());
        a.extend(["--characters".into(), (&self.characters).into()]);
        a.extend(["--capacity".into(), self.capacity.to_string().into()]);
        if let Some(at) = &self.at {
            a.extend(["--at".into(), at.into()]);
        }
        if let Some(y) = self.yaw_deg {
            a.extend(["--yaw-deg".into(), y.to_string().into()]);
        }
        if let Some(p) = &self.placement {
            a.extend(["--placement".into(), p.into()]);
        }
        a.extend(["--height-m".into(), self.height_m.to_string().into()]);
        a.extend(["--person-prefix".into(), (&self.person_prefix).into()]);
        a.extend(["--stale-ms".into(), self.stale_ms.to_string().into()]);
        a.extend([
            "--report-every-s".into(),
            self.report_every_s.to_string().into(),
        ]);
        if let Some(m) = self.max_frames {
            a.extend(["--max-frames".into(), m.to_string().into()]);
        }
        if let Some(d) = self.duration_s {
            a.extend(["--duration-s".into(), d.to_string().into()]);
        }
        if self.quiet {
            a.push("--quiet".into());
        }
        if self.twin_clock {
            a.push("--twin-clock".into());
        }
        a
    }

    /// The node's configuration, every option checked (nothing is bound yet).
    pub fn config(&self) -> Result<LiveConfig> {
        let endpoint = Endpoint::parse(&self.mvn).map_err(|e| anyhow::anyhow!("--mvn {e}"))?;
        let characters = parse_characters(&self.characters)?;
        let anchor_start = self.placement.is_none();
        let placement = match &self.placement {
            Some(f) => SuitPlacement::from_file(f)?.isometry(),
            None => {
                let mut p = match &self.at {
                    Some(at) => Placement::parse(at).map_err(|e| anyhow::anyhow!("--at {e}"))?,
                    None => Placement::default(),
                };
                if let Some(y) = self.yaw_deg {
                    if !y.is_finite() {
                        bail!("--yaw-deg must be a finite number, got {y}");
                    }
                    p.yaw_deg = y;
                }
                p.isometry()
            }
        };
        if !(self.stale_ms.is_finite() && self.stale_ms > 0.0) {
            bail!(
                "--stale-ms must be a positive time in ms, got {}",
                self.stale_ms
            );
        }
        if self.capacity == 0 {
            bail!("--capacity must follow at least one person");
        }
        Ok(LiveConfig {
            prefix: self.zenoh.prefix()?,
            endpoint,
            source: SourceConfig {
                characters,
                capacity: self.capacity,
                placement,
                anchor_start,
                height_m: self.height_m,
            },
            person_prefix: self.person_prefix.clone(),
            stale_s: self.stale_ms * 1e-3,
            report_every_s: (self.report_every_s > 0.0).then_some(self.report_every_s),
            max_frames: self.max_frames,
            duration_s: self.duration_s,
            quiet: self.quiet,
            twin_clock: self.twin_clock,
        })
    }
}

/// `0,1` or `all`.
fn parse_characters(text: &str) -> Result<Option<Vec<u8>>> {
    if text.trim() == "all" {
        return Ok(None);
    }
    let v: Result<Vec<u8>, _> = text.split(',').map(|c| c.trim().parse::<u8>()).collect();
    let v =
        v.map_err(|e| anyhow::anyhow!("--characters `{text}`: {e} (expected e.g. 0,1 or all)"))?;
    if v.is_empty() {
        bail!("--characters `{text}`: none given");
    }
    Ok(Some(v))
}

/// `human-tracker live`: the session opens only once every option is checked.
pub fn live(args: &LiveArgs, stop: &AtomicBool) -> Result<LiveStats> {
    let cfg = args.config()?;
    let session = args.zenoh.open(Role::Connector)?;
    let stats = crate::live::run(&session, &cfg, stop)?;
    if let Some(asked) = &cfg.source.characters {
        let missing: Vec<u8> = asked
            .iter()
            .copied()
            .filter(|c| !stats.characters.contains(c))
            .collect();
        if !missing.is_empty() && stats.counters.datagrams > 0 {
            eprintln!(
                "human-tracker live: characters {missing:?} never appeared; the stream carried {} (--characters)",
                in_stream(&stats)
            );
        }
    }
    if let Some(h) = &stats.hint {
        eprintln!("human-tracker live: {h}");
    }
    if let Some(e) = &stats.scale_error {
        eprintln!("human-tracker live: {e}; the body keeps its size from --height-m");
    }
    Ok(stats)
}

fn in_stream(stats: &LiveStats) -> String {
    if stats.in_stream.is_empty() {
        "no body of any character".into()
    } else {
        format!("the bodies of characters {:?}", stats.in_stream)
    }
}

/// `human-tracker stream`: a recording sent as MVN's Network Streamer sends a suit.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct StreamArgs {
    /// The recording: a suit recording (.mcap), .bvh or .mvnx.
    pub file: PathBuf,
    #[command(flatten)]
    pub import: ImportArgs,
    /// Where to send: udp/HOST:PORT (MVN's default port is 9763) or tcp/HOST:PORT.
    #[arg(long)]
    pub to: String,
    /// Samples a second (default: the recording's rate).
    #[arg(long)]
    pub rate: Option<f64>,
    /// The character id.
    #[arg(long, default_value_t = 0)]
    pub character: u8,
    /// The character's name in the meta data.
    #[arg(long, default_value = "recording")]
    pub name: String,
    /// The message types, in the order each sample sends them (of 02, 12, 13, 21, 22, 23, 24,
    /// 25; the scale and meta data once a second).
    #[arg(long, default_value = "13,12,21,22,02")]
    pub types: String,
    /// Stop after this many samples (default: the recording's duration).
    #[arg(long)]
    pub samples: Option<u64>,
    /// Stop after this long (s).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// The first sample's counter (a counter near 2^32 wraps).
    #[arg(long, default_value_t = 0)]
    pub first_sample: u32,
    /// Faults: the probability of losing, reordering, duplicating or truncating a datagram.
    #[arg(long, default_value_t = 0.0)]
    pub loss: f64,
    #[arg(long, default_value_t = 0.0)]
    pub reorder: f64,
    #[arg(long, default_value_t = 0.0)]
    pub duplicate: f64,
    #[arg(long, default_value_t = 0.0)]
    pub truncate: f64,
    /// Each pose sample in this many datagrams.
    #[arg(long, default_value_t = 1)]
    pub split: usize,
    /// Random datagrams a second beside the stream.
    #[arg(long, default_value_t = 0.0)]
    pub garbage: f64,
    /// The faults' random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Send as fast as possible (a test's), not at the stream's rate.
    #[arg(long)]
    pub fast: bool,
}

impl StreamArgs {
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = vec![self.file.clone().into()];
        a.extend(self.import.to_args());
        a.extend(["--to".into(), (&self.to).into()]);
        if let Some(r) = self.rate {
            a.extend(["--rate".into(), r.to_string().into()]);
        }
        a.extend(["--character".into(), self.character.to_string().into()]);
        a.extend(["--name".into(), (&self.name).into()]);
        a.extend(["--types".into(), (&self.types).into()]);
        if let Some(s) = self.samples {
            a.extend(["--samples".into(), s.to_string().into()]);
        }
        if let Some(d) = self.duration_s {
            a.extend(["--duration-s".into(), d.to_string().into()]);
        }
        a.extend([
            "--first-sample".into(),
            self.first_sample.to_string().into(),
        ]);
        for (flag, v) in [
            ("--loss", self.loss),
            ("--reorder", self.reorder),
            ("--duplicate", self.duplicate),
            ("--truncate", self.truncate),
            ("--garbage", self.garbage),
        ] {
            a.extend([flag.into(), v.to_string().into()]);
        }
        a.extend(["--split".into(), self.split.to_string().into()]);
        a.extend(["--seed".into(), self.seed.to_string().into()]);
        if self.fast {
            a.push("--fast".into());
        }
        a
    }

    /// The stream's configuration, every option checked.
    pub fn config(&self) -> Result<StreamConfig> {
        let mut cfg = StreamConfig::new(&self.name);
        cfg.rate_hz = match self.rate {
            Some(r) if !(r.is_finite() && r > 0.0 && r <= 2000.0) => {
                bail!("--rate must be a rate in (0, 2000] Hz, got {r}")
            }
            r => r,
        };
        cfg.character = self.character;
        cfg.types = parse_types(&self.types)?;
        for (flag, p) in [
            ("--loss", self.loss),
            ("--reorder", self.reorder),
            ("--duplicate", self.duplicate),
            ("--truncate", self.truncate),
        ] {
            if !(0.0..=1.0).contains(&p) {
                bail!("{flag} must be a probability in [0, 1], got {p}");
            }
        }
        if !(self.garbage.is_finite() && self.garbage >= 0.0) {
            bail!(
                "--garbage must be a rate in datagrams a second, got {}",
                self.garbage
            );
        }
        if self.split == 0 || self.split > 127 {
            bail!(
                "--split must be 1 to 127 datagrams a sample, got {}",
                self.split
            );
        }
        cfg.faults = Faults {
            loss: self.loss,
            reorder: self.reorder,
            duplicate: self.duplicate,
            truncate: self.truncate,
            split: self.split,
            garbage_hz: self.garbage,
            pose_only: false,
        };
        cfg.seed = self.seed;
        cfg.first_sample = self.first_sample;
        Ok(cfg)
    }
}

/// `02,13,...`: each a type the sender writes.
fn parse_types(text: &str) -> Result<Vec<MessageType>> {
    let mut out = Vec::new();
    for t in text.split(',') {
        let code: u8 = t
            .trim()
            .parse()
            .map_err(|e| anyhow::anyhow!("--types `{text}`: `{t}`: {e}"))?;
        let kind = MessageType::of_code(code);
        if !WRITABLE.contains(&kind) {
            let known: Vec<String> = WRITABLE
                .iter()
                .map(|k| format!("{:02}", k.code()))
                .collect();
            bail!(
                "--types `{text}`: type {code:02} ({}) is not one the sender writes ({})",
                kind.label(),
                known.join(", ")
            );
        }
        out.push(kind);
    }
    Ok(out)
}

/// What a stream sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamStats {
    pub samples: u64,
    pub injected: crate::mvn::stream::Injected,
    pub span_s: f64,
}

impl std::fmt::Display for StreamStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let i = &self.injected;
        write!(
            f,
            "human-tracker stream: {} samples in {:.2} s, {} datagrams; injected {} lost ({} poses), \
             {} reordered, {} duplicated, {} truncated, {} split, {} garbage",
            self.samples, self.span_s, i.datagrams, i.lost, i.poses_lost, i.reordered, i.duplicated,
            i.truncated, i.split, i.garbage
        )
    }
}

/// `human-tracker stream`: reads the recording, then sends its samples at the stream's rate.
pub fn stream(args: &StreamArgs, stop: &AtomicBool) -> Result<StreamStats> {
    let rec = load_recording(&args.file, &args.import.options()?)?;
    let cfg = args.config()?;
    let to = Endpoint::parse(&args.to).map_err(|e| anyhow::anyhow!("--to {e}"))?;
    let mut s = Streamer::new(rec, cfg)
        .with_context(|| format!("{}: no frames to stream", args.file.display()))?;
    let rate = s.rate_hz();
    let samples = match (args.samples, args.duration_s) {
        (Some(n), _) => n,
        (None, Some(d)) if d.is_finite() && d >= 0.0 => (d * rate).round() as u64,
        (None, Some(d)) => bail!("--duration-s must be a time in s, got {d}"),
        (None, None) => ((s.recording().duration_s() * rate).round() as u64).max(1),
    };
    let mut send = Sender::open(to)?;
    let start = Instant::now();
    let mut out = Vec::new();
    for k in 0..samples {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        if !args.fast {
            let due = start + Duration::from_secs_f64(k as f64 / rate);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        s.next_sample(&mut out);
        for d in &out {
            send.send(d)?;
        }
    }
    s.flush(&mut out);
    for d in &out {
        send.send(d)?;
    }
    Ok(StreamStats {
        samples: s.samples(),
        injected: s.injected,
        span_s: start.elapsed().as_secs_f64(),
    })
}

/// The stream's socket.
enum Sender {
    Udp(UdpSocket, SocketAddr),
    Tcp(TcpStream),
}

impl Sender {
    fn open(to: Endpoint) -> Result<Self> {
        Ok(match to {
            Endpoint::Udp(a) => {
                let local: SocketAddr = if a.is_ipv4() {
                    "0.0.0.0:0".parse().expect("an address")
                } else {
                    "[::]:0".parse().expect("an address")
                };
                let s = UdpSocket::bind(local).context("opening a UDP socket to send from")?;
                Sender::Udp(s, a)
            }
            Endpoint::Tcp(a) => Sender::Tcp(
                TcpStream::connect_timeout(&a, Duration::from_secs(5))
                    .with_context(|| format!("connecting to {to}"))?,
            ),
        })
    }

    fn send(&mut self, d: &[u8]) -> Result<()> {
        match self {
            // a datagram the network refuses (a full buffer) is lost, as on a network
            Sender::Udp(s, a) => {
                let _ = s.send_to(d, *a);
            }
            Sender::Tcp(s) => {
                std::io::Write::write_all(s, d).context("sending on the TCP stream")?
            }
        }
        Ok(())
    }
}
