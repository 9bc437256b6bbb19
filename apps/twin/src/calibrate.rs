//! `twin calibrate-suit`: the live suit's frame registered to the robot's base. The operator
//! holds the handle (the scenario's tool's grip, whose place the robot's kinematics give) at
//! a few poses while the suit streams; each pose is taken where the grip and the hands have held
//! still for a second (`human_tracker::placement::Calibration`), and the rigid fit of the hands'
//! point against the grip is written as the placement `twin run --people-placement` and
//! `twin human-tracker live --placement` take.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use human_tracker::live::Endpoint;
use human_tracker::mvn::{LiveSource, MvnSource, SourceConfig, MAX_DATAGRAM};
use human_tracker::placement::{hand_point, Calibration, CalibrationConfig, Hands, SuitPlacement};
use nalgebra::{Isometry3, Point3, Vector3};
use twin_bus::{Role, ZenohArgs};

/// `twin calibrate-suit`.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct CalibrateArgs {
    /// Where MVN's Network Streamer sends (udp/ADDRESS:PORT).
    #[arg(long, default_value = "udp/0.0.0.0:9763")]
    pub mvn: String,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The character holding the handle.
    #[arg(long, default_value_t = 0)]
    pub character: u8,
    /// The hands on the handle.
    #[arg(long, value_enum, default_value_t)]
    pub hands: Hands,
    /// Poses to take.
    #[arg(long, default_value_t = 6)]
    pub poses: usize,
    /// How long a pose is held (s).
    #[arg(long, default_value_t = 1.0)]
    pub hold_s: f64,
    /// The grip in the flange frame, X,Y,Z (m; default the twin's scenario's tool's).
    #[arg(long, allow_hyphen_values = true)]
    pub grip: Option<String>,
    /// Give up after this long (s).
    #[arg(long, default_value_t = 300.0)]
    pub timeout_s: f64,
    /// The placement to write (TOML).
    #[arg(long)]
    pub out: PathBuf,
}

impl CalibrateArgs {
    /// Its subcommand: `twin calibrate-suit`.
    pub const NAME: &'static str = "calibrate-suit";

    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = vec!["--mvn".into(), (&self.mvn).into()];
        a.extend(self.zenoh.to_args());
        a.extend(["--character".into(), self.character.to_string().into()]);
        let hands = clap::ValueEnum::to_possible_value(&self.hands).expect("shown");
        a.extend(["--hands".into(), hands.get_name().into()]);
        a.extend(["--poses".into(), self.poses.to_string().into()]);
        a.extend(["--hold-s".into(), self.hold_s.to_string().into()]);
        if let Some(g) = &self.grip {
            a.extend(["--grip".into(), g.into()]);
        }
        a.extend(["--timeout-s".into(), self.timeout_s.to_string().into()]);
        a.extend(["--out".into(), (&self.out).into()]);
        a
    }
}

/// The grip in the flange frame: `--grip`, else the twin's scenario's tool's (the flange itself
/// without a tool).
fn grip_of(args: &CalibrateArgs, session: &twin_bus::zenoh::Session) -> Result<Vector3<f64>> {
    if let Some(g) = &args.grip {
        let v: Vec<f64> = g
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| anyhow::anyhow!("--grip `{g}`: {e} (expected X,Y,Z in m)"))?;
        match v[..] {
            [x, y, z] if v.iter().all(|c| c.is_finite()) => return Ok(Vector3::new(x, y, z)),
            _ => bail!("--grip `{g}`: expected X,Y,Z in m"),
        }
    }
    let reply = twin_bus::query(
        session,
        &args.zenoh.prefix()?,
        &twin_protocol::topics::SCENARIO,
        Duration::from_secs(5),
    )?
    .context("no twin answered with its scenario within 5 s: give the grip with --grip X,Y,Z")?;
    let sc = twin_world::Scenario::from_toml_str(&reply.toml, "the twin's scenario")?;
    Ok(sc.tool.map_or_else(Vector3::zeros, |t| t.tool().grip))
}

/// Runs the calibration until its poses are taken (or `stop`, or the timeout), fits them and
/// writes the placement.
pub fn calibrate(args: &CalibrateArgs, stop: &AtomicBool) -> Result<SuitPlacement> {
    let endpoint = Endpoint::parse(&args.mvn).map_err(|e| anyhow::anyhow!("--mvn {e}"))?;
    let Endpoint::Udp(addr) = endpoint else {
        bail!("--mvn {endpoint}: the calibration reads MVN's UDP stream");
    };
    if args.poses < human_tracker::placement::MIN_POSES {
        bail!(
            "--poses {}: a rigid fit needs {} at least",
            args.poses,
            human_tracker::placement::MIN_POSES
        );
    }
    if !(args.hold_s.is_finite() && args.hold_s > 0.0) {
        bail!("--hold-s must be a positive time, got {}", args.hold_s);
    }
    let socket = UdpSocket::bind(addr)
        .with_context(|| format!("cannot listen for the MVN stream on {endpoint}"))?;
    socket.set_read_timeout(Some(Duration::from_millis(20)))?;
    let session = args.zenoh.open(Role::Connector)?;
    let grip = grip_of(args, &session)?;
    let start = Instant::now();
    let cal = Arc::new(Mutex::new(Calibration::new(CalibrationConfig {
        poses: args.poses,
        hold_s: args.hold_s,
        ..CalibrationConfig::default()
    })));
    let total = args.poses;
    let say = move |n: usize, (s, r): (Point3<f64>, Point3<f64>)| {
        eprintln!(
            "twin calibrate-suit: pose {n} of {total}: hands at ({:.3}, {:.3}, {:.3}) in the \
             suit's frame, the grip at ({:.3}, {:.3}, {:.3}) in the robot's",
            s.x, s.y, s.z, r.x, r.y, r.z
        )
    };
    let c2 = cal.clone();
    let states = twin_bus::on_message(
        &session,
        &args.zenoh.prefix()?,
        &twin_protocol::topics::ROBOT_STATE,
        move |m, _| {
            let Ok(s) = m else { return };
            let flange = human_tracker::operator::flange_of(&s);
            let g = flange * Point3::from(grip);
            let mut c = twin_bus::lock(&c2);
            if let Some(p) = c.robot(start.elapsed().as_secs_f64(), g) {
                say(c.poses().len(), p);
            }
        },
    )?;
    let mut source = MvnSource::new(SourceConfig {
        characters: Some(vec![args.character]),
        capacity: 1,
        placement: Isometry3::identity(),
        anchor_start: false,
        height_m: 1.75,
    })?;
    eprintln!(
        "twin calibrate-suit: hold the handle still at {} poses, a second each, apart by 5 cm \
         or more (MVN on {endpoint}, the grip {:?} m in the flange frame)",
        args.poses,
        [grip.x, grip.y, grip.z]
    );
    let mut buf = vec![0u8; MAX_DATAGRAM + 1];
    let mut frames = Vec::new();
    while !twin_bus::lock(&cal).done() {
        if stop.load(Ordering::Relaxed) {
            bail!(
                "stopped with {} of {} poses",
                twin_bus::lock(&cal).poses().len(),
                args.poses
            );
        }
        if start.elapsed().as_secs_f64() > args.timeout_s {
            let c = source.counters();
            bail!(
                "{} of {} poses in {} s ({} body samples from the suit): hold the handle still \
                 longer, or at poses further apart",
                twin_bus::lock(&cal).poses().len(),
                args.poses,
                args.timeout_s,
                c.samples_applied
            );
        }
        let Ok((n, _)) = socket.recv_from(&mut buf) else {
            continue;
        };
        frames.clear();
        source.datagram(&buf[..n], start.elapsed().as_secs_f64(), &mut frames);
        for f in &frames {
            let mut c = twin_bus::lock(&cal);
            if let Some(p) = c.suit(
                start.elapsed().as_secs_f64(),
                hand_point(&f.capsules, args.hands),
            ) {
                say(c.poses().len(), p);
            }
        }
    }
    drop(states);
    let placement = twin_bus::lock(&cal).fit()?;
    std::fs::write(&args.out, placement.to_toml())
        .with_context(|| format!("writing {}", args.out.display()))?;
    Ok(placement)
}
