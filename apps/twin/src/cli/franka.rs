//! `twin franka`'s options: the bridge to a real arm, a zenoh node in the twin's place.

use std::ffi::OsString;
use std::path::PathBuf;

use twin_bus::ZenohArgs;

use super::parse_fci_address;

/// `--version`: the robot server version to speak.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FciVersionArg {
    /// Ask the arm (version 10, then what it answers).
    #[default]
    Auto,
    /// The Panda's (libfranka 0.9).
    #[value(name = "5")]
    V5,
    /// The current one (libfranka 0.18 and newer; the FR3).
    #[value(name = "10")]
    V10,
}

impl FciVersionArg {
    /// The version asked for (`None`: ask the arm).
    pub fn version(self) -> Option<franka_fci::Version> {
        match self {
            FciVersionArg::Auto => None,
            FciVersionArg::V5 => Some(franka_fci::Version::V5),
            FciVersionArg::V10 => Some(franka_fci::Version::V10),
        }
    }
}

/// `--realtime`: as libfranka's `RealtimeConfig`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum RealtimeArg {
    /// SCHED_FIFO and locked memory, or the bridge does not start.
    #[default]
    Enforce,
    /// Both asked for; the bridge runs with what is granted, and says what was refused.
    Try,
    /// Neither asked for.
    Ignore,
}

impl RealtimeArg {
    pub fn realtime(self) -> twin_franka::node::Realtime {
        match self {
            RealtimeArg::Enforce => twin_franka::node::Realtime::Enforce,
            RealtimeArg::Try => twin_franka::node::Realtime::Try,
            RealtimeArg::Ignore => twin_franka::node::Realtime::Ignore,
        }
    }
}

/// `--wrench`: where the scenario's sensor reading comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum WrenchArg {
    /// A sensor node of its own publishes `robot/wrench` (the thesis's handle sensor).
    #[default]
    Node,
    /// The arm's own estimate, K_F_ext_hat_K.
    Arm,
}

/// `twin franka`: the bridge to a real Panda or FR3.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct FrankaArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The arm's FCI address: HOST (port 1337) or HOST:PORT.
    #[arg(long, value_name = "HOST", value_parser = parse_fci_address)]
    pub robot: std::net::SocketAddr,
    #[arg(long, value_enum, default_value_t)]
    pub version: FciVersionArg,
    /// The scenario served to the other nodes (its world published beside each state);
    /// default the one `twin sim` serves.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Wait for each state's command (against the twin's own FCI server in lockstep).
    #[arg(long)]
    pub lockstep: bool,
    /// Cycles of motion to run, then stop the arm and end the motion (default: until Ctrl-C).
    #[arg(long)]
    pub cycles: Option<usize>,
    #[arg(long, value_enum, default_value_t)]
    pub wrench: WrenchArg,
    #[arg(long, value_enum, default_value_t)]
    pub realtime: RealtimeArg,
    /// Real time: how long after a state arrives its command may come (us).
    #[arg(long, default_value_t = 500)]
    pub deadline_us: u64,
}

/// A value's name on the command line.
pub(super) fn name<V: clap::ValueEnum>(v: &V) -> OsString {
    v.to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default()
        .into()
}

impl FrankaArgs {
    /// Its subcommand: `twin franka`.
    pub const NAME: &'static str = "franka";

    /// The command line that parses back into these options.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a = self.zenoh.to_args();
        a.extend(["--robot".into(), self.robot.to_string().into()]);
        a.extend(["--version".into(), name(&self.version)]);
        if let Some(p) = &self.scenario {
            a.extend(["--scenario".into(), p.into()]);
        }
        if self.lockstep {
            a.push("--lockstep".into());
        }
        if let Some(c) = self.cycles {
            a.extend(["--cycles".into(), c.to_string().into()]);
        }
        a.extend(["--wrench".into(), name(&self.wrench)]);
        a.extend(["--realtime".into(), name(&self.realtime)]);
        a.extend(["--deadline-us".into(), self.deadline_us.to_string().into()]);
        a
    }
}
