//! `twin record`, `twin replay`, `twin viz`, `twin plot` and `twin ros2`: thin shells over
//! `bridges` (the options of record, replay and plot are the library's, [`twin::cli`], for
//! the tests to start them with).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use bridges::replay::{Pace, ReplayConfig};
use bridges::{Overflow, RecordConfig, Recording};
use twin::cli::{PlotArgs, RecordArgs, ReplayArgs};
use twin_bus::{Role, ZenohArgs};

/// `twin record`: every message of the chosen keys into MCAP, or the repair of a cut file.
pub fn record(args: &RecordArgs, stop: &AtomicBool) -> Result<()> {
    if let Some(input) = &args.repair {
        let r = bridges::repair::repair(input, &args.out)
            .with_context(|| format!("repairing {}", input.display()))?;
        match &r.cut {
            Some(why) => eprintln!("{} was cut: {why}", input.display()),
            None => eprintln!("{} was complete", input.display()),
        }
        eprintln!("{}", bridges::node::summary_line(&r.stats, &args.out));
        return Ok(());
    }
    let session = args.zenoh.open(Role::Connector)?;
    let mut cfg = RecordConfig::new(&args.out, args.zenoh.prefix()?);
    cfg.keys = args.key_exprs.clone();
    cfg.queue = args.queue;
    cfg.repeatable = args.repeatable;
    cfg.overflow = if args.block_when_full {
        Overflow::Block
    } else {
        Overflow::Drop
    };
    let rec = Recording::start(&session, cfg)
        .with_context(|| format!("recording into {}", args.out.display()))?;
    eprintln!("recording into {}; Ctrl-C to stop", args.out.display());
    let until = args
        .duration_s
        .map(|s| Instant::now() + Duration::from_secs_f64(s.clamp(0.0, 1e7)));
    while !stop.load(Ordering::Relaxed) && until.is_none_or(|u| Instant::now() < u) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let stats = rec.stop()?;
    eprintln!("{}", bridges::node::summary_line(&stats, &args.out));
    Ok(())
}

/// `twin replay`: a recording published back over zenoh.
pub fn replay(args: &ReplayArgs, stop: &AtomicBool) -> Result<()> {
    if !(args.rate.is_finite() && args.rate > 0.0) {
        anyhow::bail!("--rate must be a positive number, got {}", args.rate);
    }
    let session = args.zenoh.open(Role::Connector)?;
    let cfg = ReplayConfig {
        file: args.file.clone(),
        keys: args.key_exprs.clone(),
        pace: if args.step {
            Pace::Step {
                timeout: Duration::from_secs_f64(args.step_timeout_s.clamp(0.001, 1e6)),
            }
        } else if args.as_fast_as_possible {
            Pace::AsFastAsPossible
        } else {
            Pace::Recorded { rate: args.rate }
        },
        prefix: Some(args.zenoh.prefix()?),
        serve_scenario: true,
    };
    let stats = bridges::replay::replay(&session, &cfg, stop)
        .with_context(|| format!("replaying {}", args.file.display()))?;
    let total: u64 = stats.published.values().sum();
    eprintln!(
        "replayed {total} messages on {} keys from {}{}",
        stats.published.len(),
        args.file.display(),
        stats
            .cut
            .map(|c| format!(" (the file is cut: {c})"))
            .unwrap_or_default()
    );
    if args.step {
        eprintln!(
            "{} commands answered the replayed states; {}",
            stats.commands.len(),
            stats.comparison
        );
        if stats.stepped_real_time > 0 {
            eprintln!(
                "{} states of a real-time run were stepped (marked lockstep): a real-time run's \
                 commands depend on its timing, so a stepped one answers them as a controller \
                 would with every state on time",
                stats.stepped_real_time
            );
        }
    }
    Ok(())
}

/// `twin viz`: the live Foxglove view of a running twin.
#[derive(Debug, Clone, clap::Args)]
pub struct VizArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Where the Foxglove app connects (WebSocket), HOST:PORT.
    #[arg(long, default_value = bridges::viz::DEFAULT_ADDR)]
    pub foxglove: String,
    /// Rate of the scene channels (Hz of the twin's clock).
    #[arg(long, default_value_t = bridges::scene::DEFAULT_HZ)]
    pub hz: f64,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    pub duration_s: Option<f64>,
}

pub fn viz(args: &VizArgs, stop: &AtomicBool) -> Result<()> {
    let session = args.zenoh.open(Role::Connector)?;
    let mut cfg = bridges::viz::VizConfig::new(args.zenoh.prefix()?);
    cfg.addr = args.foxglove.clone();
    cfg.hz = args.hz;
    let viz = bridges::viz::Viz::start(&session, &cfg)?;
    let host = args
        .foxglove
        .rsplit_once(':')
        .map_or("127.0.0.1", |(h, _)| h);
    // the port on a line of its own, for scripts that asked for port 0
    println!("ws://{host}:{}", viz.port());
    eprintln!(
        "Foxglove: open ws://{host}:{} in the Foxglove app; Ctrl-C to stop",
        viz.port()
    );
    let until = args
        .duration_s
        .map(|s| Instant::now() + Duration::from_secs_f64(s.clamp(0.0, 1e7)));
    while !stop.load(Ordering::Relaxed) && until.is_none_or(|u| Instant::now() < u) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let dropped = viz.dropped();
    viz.stop();
    if dropped > 0 {
        eprintln!("the view dropped {dropped} samples (its queue was full)");
    }
    Ok(())
}

/// `twin plot`: the figures of a run report, a recording or a `compare.json`.
pub fn plot(args: &PlotArgs) -> Result<()> {
    let files = twin_plot::plot_file(&args.input, &args.out)?;
    for f in files {
        println!("{}", f.display());
    }
    Ok(())
}

/// `twin ros2`: a running twin's state and wrench as ROS 2 topics on rmw_zenoh.
#[derive(Debug, Clone, clap::Args)]
pub struct Ros2Args {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// ROS_DOMAIN_ID.
    #[arg(long, default_value_t = 0)]
    pub domain_id: u32,
    /// The ROS 2 node name the topics appear under.
    #[arg(long, default_value = "panda_twin")]
    pub node_name: String,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    pub duration_s: Option<f64>,
}

pub fn ros2(args: &Ros2Args, stop: &AtomicBool) -> Result<()> {
    let session = args.zenoh.open(Role::Connector)?;
    let mut cfg = bridges::ros2::Ros2Config::new(args.zenoh.prefix()?);
    cfg.domain_id = args.domain_id;
    cfg.node_name = args.node_name.clone();
    let bridge = bridges::ros2::Ros2Bridge::start(&session, &cfg)?;
    for k in bridge.keys() {
        eprintln!("publishing {k}");
    }
    let until = args
        .duration_s
        .map(|s| Instant::now() + Duration::from_secs_f64(s.clamp(0.0, 1e7)));
    while !stop.load(Ordering::Relaxed) && until.is_none_or(|u| Instant::now() < u) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let dropped = bridge.dropped();
    if dropped > 0 {
        eprintln!("the ROS 2 bridge dropped {dropped} samples (its queue was full)");
    }
    Ok(())
}
