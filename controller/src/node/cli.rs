//! `controller`'s command line and its start: the options, the scenario fetched from the twin
//! (or checked against it), real-time scheduling, then the node.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use twin_bus::{Role, ZenohArgs};
use twin_world::{Scenario, ScenarioError};

use super::{run, twin_scenario, NodeConfig, NodeError, NodeStats};
use crate::scenario::ScenarioController;

/// `controller`'s command line.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ControllerArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Scenario (TOML) to check against the twin's; default: run the scenario the twin serves.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Refuse robot states older than this (ms, by their source stamp; real-time runs only).
    #[arg(long, default_value_t = 5.0)]
    pub deadline_ms: f64,
    /// Send raw GPM (which ignores the bounds) instead of refusing such a scenario.
    #[arg(long)]
    pub allow_unbounded_gpm: bool,
    /// Seconds to wait for the twin to serve its scenario.
    #[arg(long, default_value_t = 60.0)]
    pub wait_s: f64,
    /// Compensate the wrist sensor's readings with this file from `twin identify-payload`
    /// (in place of the scenario's `[compensation]`).
    #[arg(long)]
    pub payload: Option<PathBuf>,
    /// Real-time scheduling for the node's threads, as libfranka's RealtimeConfig: try
    /// (SCHED_FIFO and locked memory where the system grants them, saying which was),
    /// enforce (or not start) or ignore.
    #[arg(long, value_enum, default_value_t = twin_bus::realtime::Realtime::Try)]
    pub realtime: twin_bus::realtime::Realtime,
    /// For a repeatable lockstep run (`twin run --repeatable`, or its recording replayed with
    /// `twin replay --step`): the id fixed and the solve times on the twin's clock (0), so that
    /// the same states give the same messages byte for byte.
    #[arg(long)]
    pub repeatable: bool,
}

impl ControllerArgs {
    /// The command line that parses back into these options.
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a = self.zenoh.to_args();
        if let Some(p) = &self.scenario {
            a.extend(["--scenario".into(), p.into()]);
        }
        a.extend([
            "--deadline-ms".into(),
            self.deadline_ms.to_string().into(),
            "--wait-s".into(),
            self.wait_s.to_string().into(),
        ]);
        if self.allow_unbounded_gpm {
            a.push("--allow-unbounded-gpm".into());
        }
        if let Some(p) = &self.payload {
            a.extend(["--payload".into(), p.into()]);
        }
        a.extend(["--realtime".into(), self.realtime.name().into()]);
        if self.repeatable {
            a.push("--repeatable".into());
        }
        a
    }
}

/// Runs the node from its command line until `stop` is set (the binaries set it on Ctrl-C or
/// SIGTERM, with the handler installed before the session opens so no signal is lost).
pub fn main_with(args: &ControllerArgs, stop: &AtomicBool) -> Result<NodeStats, NodeError> {
    let local = match &args.scenario {
        Some(p) => Some((p.as_path(), Scenario::from_file(p)?)),
        None => None,
    };
    let prefix = args.zenoh.prefix()?;
    // before the session opens: zenoh's threads, where the cycles run, inherit the policy
    let granted = twin_bus::realtime::take(args.realtime)?;
    eprintln!("controller: {granted}");
    let session = args.zenoh.open(Role::Connector)?;
    let wait = Duration::from_secs_f64(args.wait_s.clamp(0.1, 86_400.0));
    let scenario = match twin_scenario(&session, &prefix, local, wait, stop) {
        // stopped (Ctrl-C) before a twin answered: nothing ran, nothing failed
        Err(NodeError::Stopped) => return Ok(NodeStats::default()),
        other => other?,
    };
    let mut scenario = scenario;
    if let Some(p) = &args.payload {
        let text = std::fs::read_to_string(p).map_err(|e| ScenarioError::Io {
            path: p.display().to_string(),
            source: e.into(),
        })?;
        scenario.compensation = Some(twin_world::CompensationSpec::from_toml_str(
            &text,
            &p.display().to_string(),
        )?);
    }
    if let Some(m) = ScenarioController::new(&scenario)?.uncompensated_tool() {
        eprintln!(
            "controller: {m} kg hang beyond the wrist sensor and no compensation is loaded \
             ([compensation] or --payload FILE from `twin identify-payload`): the admittance \
             will move the arm under their weight"
        );
    }
    let mut cfg = NodeConfig::new(scenario, prefix);
    cfg.deadline = Duration::from_secs_f64((args.deadline_ms / 1e3).clamp(1e-4, 60.0));
    cfg.allow_unbounded_gpm = args.allow_unbounded_gpm;
    cfg.repeatable = args.repeatable;
    // the robot stops itself within 20 cycles once this node is gone
    run(&session, &cfg, stop)
}
