//! `twin run`: the twin and the controller for one scenario, in one process on one shared
//! zenoh session (default), on isolated sessions over loopback TCP (`--isolated`), or as
//! separate processes (`--split`).

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use controller::node::{ControllerArgs, NodeConfig, NodeStats};
use twin_bus::{config_with, free_loopback_endpoint, open, ZenohArgs};
use twin_protocol::{Prefix, Stepping};
pub use twin_sim::Setting;
use twin_sim::{RunReport, SimNodeConfig};
use twin_world::Scenario;

use crate::cli::SimArgs;

/// A run's options.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Scenario file; `None` for the embedded default.
    pub scenario_path: Option<PathBuf>,
    pub stepping: Stepping,
    pub setting: Setting,
    /// Extra endpoints the run listens on, so outside tools can join.
    pub listen: Vec<String>,
    pub prefix: Prefix,
    /// Cycles to run (default: the scenario's duration).
    pub cycles: Option<usize>,
    /// The `twin` executable for `--split` (default: this one).
    pub exe: Option<PathBuf>,
}

/// Runs a scenario on the twin with the controller node; `progress(cycle, total)`.
/// `stop` ends the run early (its report covers the cycles run).
pub fn run(
    opts: &RunOptions,
    progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunReport> {
    let scenario = twin_world::load_or_default(opts.scenario_path.as_deref())?;
    let mut sim_cfg = SimNodeConfig::new(scenario.clone(), opts.prefix.clone(), opts.stepping);
    if let Some(c) = opts.cycles {
        sim_cfg.cycles = c;
    }
    match opts.setting {
        Setting::Shared => {
            let session =
                open(config_with(&opts.listen, &[])?).context("opening the shared session")?;
            in_process(&session, &session, scenario, &sim_cfg, opts, progress, stop)
        }
        Setting::Isolated => {
            let ep = free_loopback_endpoint()?;
            let mut listen = vec![ep.clone()];
            listen.extend(opts.listen.iter().cloned());
            let twin = open(config_with(&listen, &[])?).context("opening the twin's session")?;
            let ctl = open(config_with(&[], &[ep])?).context("opening the controller's session")?;
            in_process(&twin, &ctl, scenario, &sim_cfg, opts, progress, stop)
        }
        Setting::Split => split(opts, &sim_cfg),
        Setting::External => bail!("a run starts its own nodes: use `twin sim` for a twin alone"),
    }
}

fn in_process(
    twin: &twin_bus::zenoh::Session,
    ctl: &twin_bus::zenoh::Session,
    scenario: Scenario,
    sim_cfg: &SimNodeConfig,
    opts: &RunOptions,
    progress: impl FnMut(usize, usize),
    stop_run: &AtomicBool,
) -> Result<RunReport> {
    let stop = Arc::new(AtomicBool::new(false));
    let mut node_cfg = NodeConfig::new(scenario, opts.prefix.clone());
    node_cfg.allow_unbounded_gpm = true; // the twin is where raw GPM may be tried
    let (session, s2) = (ctl.clone(), stop.clone());
    let controller = std::thread::Builder::new()
        .name("controller".into())
        .spawn(move || controller::node::run(&session, &node_cfg, &s2))?;
    let result = twin_sim::node::run(twin, sim_cfg, opts.setting, progress, stop_run);
    stop.store(true, Ordering::Relaxed);
    let stats: NodeStats = match controller.join() {
        Ok(r) => r?,
        Err(_) => bail!("the controller thread panicked"),
    };
    let mut report = result?;
    report.invalid_samples += stats.invalid_samples;
    Ok(report)
}

/// Kills the child on drop, so no node outlives a failed run.
struct ChildGuard(Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn split(opts: &RunOptions, sim_cfg: &SimNodeConfig) -> Result<RunReport> {
    let exe = match &opts.exe {
        Some(e) => e.clone(),
        None => std::env::current_exe().context("finding the twin executable")?,
    };
    let ep = free_loopback_endpoint()?;
    let dir = std::env::temp_dir().join(format!("twin-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let report_path = dir.join("report.json");
    let zenoh = |listen: Vec<String>, connect: Vec<String>| ZenohArgs {
        listen,
        connect,
        prefix: opts.prefix.as_str().into(),
        ..ZenohArgs::default()
    };
    let mut listen = vec![ep.clone()];
    listen.extend(opts.listen.iter().cloned());
    let sim_args = SimArgs {
        zenoh: zenoh(listen, vec![]),
        scenario: opts.scenario_path.clone(),
        lockstep: opts.stepping == Stepping::Lockstep,
        cycles: Some(sim_cfg.cycles),
        wait_s: 60.0,
        report: Some(report_path.clone()),
        quiet: true,
    };
    // the controller runs the scenario the twin serves: no file of its own
    let ctl_args = ControllerArgs {
        zenoh: zenoh(vec![], vec![ep]),
        scenario: None,
        deadline_ms: 5.0,
        allow_unbounded_gpm: true,
        wait_s: 60.0,
    };
    let mut sim = Command::new(&exe);
    sim.arg("sim").args(sim_args.to_args());
    let mut ctl = Command::new(&exe);
    ctl.arg("controller").args(ctl_args.to_args());
    let mut twin = ChildGuard(
        sim.stdout(Stdio::null())
            .spawn()
            .with_context(|| format!("starting {} sim", exe.display()))?,
    );
    let _controller = ChildGuard(
        ctl.stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .with_context(|| format!("starting {} controller", exe.display()))?,
    );
    let status = twin.0.wait()?;
    if !status.success() {
        bail!("the twin process failed ({status})");
    }
    let text = std::fs::read_to_string(&report_path)
        .with_context(|| format!("reading the twin's report {}", report_path.display()))?;
    let mut report: RunReport = serde_json::from_str(&text)?;
    report.setting = Setting::Split;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(report)
}

/// A few lines for a person.
pub fn summary(r: &RunReport) -> String {
    let rep = &r.report;
    let errors = if r.robot_errors.is_empty() {
        "none".to_string()
    } else {
        r.robot_errors
            .iter()
            .map(|e| format!("{} at {:.3} s", e.error.name(), e.t))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "{} ({}, {} {}): {} cycles, {:.3} s in {:.3} s ({:.0}x real time)\n\
         min distance {:.4} m (capsules {}), null space active {:.0} %\n\
         robot errors: {errors}; missed cycles {}\n\
         loop latency p50 {:.0} us, p99 {:.0} us, max {:.0} us; controller p99 {:.1} us",
        rep.scenario,
        label(&rep.method),
        label(&r.setting),
        label(&r.stepping),
        rep.cycles,
        rep.duration_s,
        r.wall_time_s,
        rep.duration_s / r.wall_time_s.max(1e-9),
        rep.min_distance_m,
        rep.min_capsule_distance_m
            .map_or("-".into(), |d| format!("{d:.4} m")),
        100.0 * rep.null_space_active_fraction,
        r.missed_cycles,
        r.loop_latency_us.p50,
        r.loop_latency_us.p99,
        r.loop_latency_us.max,
        rep.cycle_time_us.p99,
    )
}

/// The snake-case name an enum has in reports (`real_time`, `nsbm`, ...).
pub fn label(v: &impl serde::Serialize) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        Ok(other) => other.to_string(),
        Err(_) => "?".into(),
    }
}
