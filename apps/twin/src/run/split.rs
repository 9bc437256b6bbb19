//! `twin run --split`: every node its own process, joined over loopback TCP, each command
//! line written by the same clap types that parse it.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::{bail, Context, Result};
use controller::node::ControllerArgs;
use human_tracker::cli::{ImportArgs, ReplayArgs};
use human_tracker::node::Clock;
use twin_bus::ZenohArgs;
use twin_node::{RunReport, SimNodeConfig};
use twin_protocol::Stepping;
use twin_world::Scenario;

use super::{tracker_cfg, PersonFile, PersonRun, RunOptions, Setting};
use crate::cli::SimArgs;

/// Kills the child on drop, so no node outlives a failed run.
struct ChildGuard(Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// What every child process of a split run shares: the executable, the twin's endpoint, the
/// run's folder and how each node's zenoh session is configured.
struct Launch<'a> {
    exe: PathBuf,
    ep: String,
    dir: PathBuf,
    opts: &'a RunOptions,
}

impl Launch<'_> {
    /// A node's zenoh options: loopback TCP with the twin listening, or the lab's
    /// configurations, every node a client of a router with its own certificate.
    fn zenoh(&self, node: &str, listen: Vec<String>, connect: Vec<String>) -> ZenohArgs {
        let prefix = self.opts.prefix.as_str().into();
        match self.opts.zenoh_config_dir.as_deref() {
            Some(dir) => ZenohArgs {
                zenoh_config: Some(dir.join(format!("{node}.json5"))),
                prefix,
                ..ZenohArgs::default()
            },
            None => ZenohArgs {
                listen,
                connect,
                prefix,
                ..ZenohArgs::default()
            },
        }
    }

    /// A node connected to the twin.
    fn connected(&self, node: &str) -> ZenohArgs {
        self.zenoh(node, vec![], vec![self.ep.clone()])
    }

    /// Starts `twin ARGS` (its stdout silenced, its stderr too unless `stderr`), named `what`
    /// in the error.
    fn spawn(&self, args: &[OsString], what: &str, stderr: bool) -> Result<ChildGuard> {
        let mut cmd = Command::new(&self.exe);
        cmd.args(args).stdout(Stdio::null());
        if !stderr {
            cmd.stderr(Stdio::null());
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("starting {} {what}", self.exe.display()))?;
        Ok(ChildGuard(child))
    }

    /// With the lab's configurations: their router, after checking the folder has them.
    fn router(&self) -> Result<Option<ChildGuard>> {
        let Some(dir) = self.opts.zenoh_config_dir.as_deref() else {
            return Ok(None);
        };
        for node in ["router", "twin", "controller"] {
            let f = dir.join(format!("{node}.json5"));
            if !f.is_file() {
                bail!(
                    "{} not found: --zenoh-config-dir takes the folder \
                     scripts/make-lab-certs.sh wrote",
                    f.display()
                );
            }
        }
        let args: [OsString; 3] = [
            "router".into(),
            "--zenoh-config".into(),
            dir.join("router.json5").into(),
        ];
        Ok(Some(self.spawn(&args, "router", false)?))
    }

    /// The scenario file the twin serves: the run's own copy when the embedded default,
    /// people, a method, a payload or an admittance mode given on the command line make it
    /// differ from a file's.
    fn served_scenario(&self, scenario: &Scenario) -> Result<Option<PathBuf>> {
        let sel = &self.opts.selection;
        let replaced = sel.people.is_some()
            || sel.method.is_some()
            || sel.payload.is_some()
            || sel.admittance.is_some();
        if !replaced && sel.scenario_path.is_some() {
            return Ok(sel.scenario_path.clone());
        }
        let path = self.dir.join("scenario.toml");
        std::fs::write(&path, scenario.to_toml())
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(Some(path))
    }

    /// The twin node, writing its report to `report`.
    fn twin(
        &self,
        scenario: &Scenario,
        sim_cfg: &SimNodeConfig,
        report: &Path,
    ) -> Result<ChildGuard> {
        let mut listen = vec![self.ep.clone()];
        listen.extend(self.opts.listen.iter().cloned());
        let args = SimArgs {
            zenoh: self.zenoh("twin", listen, vec![]),
            scenario: self.served_scenario(scenario)?,
            lockstep: self.opts.stepping == Stepping::Lockstep,
            cycles: Some(sim_cfg.cycles),
            wait_s: 60.0,
            report: Some(report.to_path_buf()),
            quiet: true,
            fci: sim_cfg.fci,
            stats_every_s: None,
            realtime: realtime_of(self.opts.stepping),
        };
        let mut line: Vec<OsString> = vec!["sim".into()];
        line.extend(args.to_args());
        self.spawn(&line, "sim", true)
    }

    /// The controller node, running the scenario the twin serves (its compensation
    /// included): no file of its own.
    fn controller(&self) -> Result<ChildGuard> {
        let args = ControllerArgs {
            zenoh: self.connected("controller"),
            scenario: None,
            deadline_ms: 5.0,
            allow_unbounded_gpm: true,
            wait_s: 60.0,
            payload: None,
            realtime: realtime_of(self.opts.stepping),
            repeatable: false, // --repeatable is refused with --split
        };
        let mut line: Vec<OsString> = vec!["controller".into()];
        line.extend(args.to_args());
        self.spawn(&line, "controller", false)
    }

    /// The operator node, playing the scenario the twin serves.
    fn operator(&self) -> Result<ChildGuard> {
        let args = human_tracker::operator::OperatorArgs {
            zenoh: self.connected("operator"),
            scenario: None,
            wait_s: 60.0,
        };
        let mut line: Vec<OsString> = vec!["operator".into()];
        line.extend(args.to_args());
        self.spawn(&line, "operator", false)
    }

    /// A human tracker replaying person `p` (the embedded recording written to the run's
    /// folder first).
    fn tracker(&self, p: &PersonRun) -> Result<ChildGuard> {
        let cfg = tracker_cfg(p, self.opts);
        let file = match &p.file {
            PersonFile::Embedded => {
                let path = self.dir.join(format!("{}.suit.mcap", p.id));
                std::fs::write(&path, twin_lab::EMBEDDED_PERSON)
                    .with_context(|| format!("writing {}", path.display()))?;
                path
            }
            PersonFile::Path(path) => path.clone(),
        };
        let args = ReplayArgs {
            file,
            zenoh: self.connected("human-tracker"),
            import: ImportArgs::default(),
            person: p.id.clone(),
            at: Some(format!(
                "{},{},{}",
                p.placement.at[0], p.placement.at[1], p.placement.at[2]
            )),
            yaw_deg: Some(p.placement.yaw_deg),
            lockstep: cfg.clock == Clock::Twin,
            fuse: false,
            looped: cfg.looped,
            max_frames: None,
            leave_s: p.leave_s,
            pause: None,
            wait_s: 0.0,
        };
        let mut line: Vec<OsString> = vec!["human-tracker".into(), "replay".into()];
        line.extend(args.to_args());
        self.spawn(&line, &format!("human-tracker for `{}`", p.id), false)
    }
}

pub(super) fn split(
    opts: &RunOptions,
    scenario: &Scenario,
    people: &[PersonRun],
    sim_cfg: &SimNodeConfig,
) -> Result<RunReport> {
    let exe = match &opts.exe {
        Some(e) => e.clone(),
        None => std::env::current_exe().context("finding the twin executable")?,
    };
    let dir = std::env::temp_dir().join(format!("twin-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let launch = Launch {
        exe,
        ep: twin_bus::free_local_endpoint(opts.link)?,
        dir,
        opts,
    };
    // the twin's socket goes with the run, however its children ended
    let _socket = twin_bus::SocketFileGuard(launch.ep.clone());
    let report_path = launch.dir.join("report.json");
    let _router = launch.router()?;
    let mut twin = launch.twin(scenario, sim_cfg, &report_path)?;
    // with FCI, the libfranka program is the controller
    let _controller = match sim_cfg.fci {
        Some(_) => None,
        None => Some(launch.controller()?),
    };
    let mut _others = Vec::new();
    if scenario.operator.is_some() {
        _others.push(launch.operator()?);
    }
    for p in people {
        _others.push(launch.tracker(p)?);
    }
    let status = twin.0.wait()?;
    if !status.success() {
        bail!("the twin process failed ({status})");
    }
    let text = std::fs::read_to_string(&report_path)
        .with_context(|| format!("reading the twin's report {}", report_path.display()))?;
    let mut report: RunReport = serde_json::from_str(&text)?;
    report.setting = Setting::Split;
    let _ = std::fs::remove_dir_all(&launch.dir);
    Ok(report)
}

/// The real-time scheduling a split run's node asks for: what the system grants in real
/// time, nothing in lockstep (a batch run as fast as the machine goes).
fn realtime_of(stepping: Stepping) -> twin_bus::realtime::Realtime {
    match stepping {
        Stepping::RealTime => twin_bus::realtime::Realtime::Try,
        Stepping::Lockstep => twin_bus::realtime::Realtime::Ignore,
    }
}
