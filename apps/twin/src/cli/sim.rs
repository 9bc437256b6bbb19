//! `twin sim`'s options: the simulated Panda node on its own.

use std::ffi::OsString;
use std::path::PathBuf;

use twin_bus::ZenohArgs;

use super::parse_fci_address;
/// `twin sim`: the simulated Panda node.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Scenario whose start pose, bounds and world to simulate (and to serve to the other
    /// nodes); default plane-nsbm.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Wait for each cycle's command instead of ticking at 1 kHz.
    #[arg(long)]
    pub lockstep: bool,
    /// Cycles to run once a controller has taken control (default: the scenario's);
    /// 0 runs until Ctrl-C (the report then has no time series).
    #[arg(long)]
    pub cycles: Option<usize>,
    /// Seconds to wait for a controller.
    #[arg(long, default_value_t = 60.0)]
    pub wait_s: f64,
    /// Write the JSON report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also be a robot libfranka connects to (FCI, robot server versions 5 and 10): listen on
    /// HOST (port 1337, or HOST:PORT). With it the twin runs until Ctrl-C unless --cycles.
    #[arg(long, value_name = "HOST", value_parser = parse_fci_address)]
    pub fci: Option<std::net::SocketAddr>,
    /// Every this many seconds of driven cycles, a line on stderr with the window's missed
    /// cycles and loop-latency percentiles (for soaks; scripts/soak.sh reads them).
    #[arg(long, value_name = "SECONDS")]
    pub stats_every_s: Option<f64>,
    /// Real-time scheduling in real time (not in lockstep), as libfranka's RealtimeConfig:
    /// try (SCHED_FIFO and locked memory where the system grants them, saying which was),
    /// enforce (or not start) or ignore.
    #[arg(long, value_enum, default_value_t = twin_bus::realtime::Realtime::Try)]
    pub realtime: twin_bus::realtime::Realtime,
}

impl SimArgs {
    /// Its subcommand: `twin sim`.
    pub const NAME: &'static str = "sim";

    /// The command line that parses back into these options.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a = self.zenoh.to_args();
        if let Some(p) = &self.scenario {
            a.extend(["--scenario".into(), p.into()]);
        }
        if self.lockstep {
            a.push("--lockstep".into());
        }
        if let Some(c) = self.cycles {
            a.extend(["--cycles".into(), c.to_string().into()]);
        }
        a.extend(["--wait-s".into(), self.wait_s.to_string().into()]);
        if let Some(p) = &self.report {
            a.extend(["--report".into(), p.into()]);
        }
        if self.quiet {
            a.push("--quiet".into());
        }
        if let Some(f) = self.fci {
            a.extend(["--fci".into(), f.to_string().into()]);
        }
        if let Some(s) = self.stats_every_s {
            a.extend(["--stats-every-s".into(), s.to_string().into()]);
        }
        a.extend(["--realtime".into(), self.realtime.name().into()]);
        a
    }
}
