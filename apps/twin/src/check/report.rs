//! What a check found: the reflexes, the stream's margins, the faults applied, and
//! `check.json`, `check.md` and the plots that say it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use twin_model::JointLimits;
use twin_node::RunReport;
use twin_protocol::RobotState;

use super::CheckArgs;

/// A reflex the robot raised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reflex {
    pub t_s: f64,
    pub error: String,
    /// The joint (1-7) whose bound broke, with the value and the bound (none for lost
    /// commands).
    pub joint: Option<usize>,
    pub value: Option<f64>,
    pub limit: Option<f64>,
}

/// Per joint, over the cycles the robot was driven: the largest |dq|, |ddq|, |dddq| as
/// fractions of their bounds, and the closest approach to a position bound (rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    pub velocity: [f64; 7],
    pub acceleration: [f64; 7],
    pub jerk: [f64; 7],
    pub position: [f64; 7],
    /// Cycles they were taken over.
    pub cycles: u64,
    /// A torque program's: its torques against their bounds (none without a torque motion).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<TorqueMargins>,
}

/// Per joint, over the cycles a torque motion ran: the largest sensed link torque |tau_J| as a
/// fraction of the joint's range (87 / 12 N m) and the largest rate of the command tau_J_d as
/// a fraction of the robot's 1000 N m/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TorqueMargins {
    pub torque: [f64; 7],
    pub rate: [f64; 7],
    pub cycles: u64,
}

/// What libfranka's rate limiter (its joint velocity `limitRate`, the Panda's constants of
/// libfranka 0.9) would have done to the stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateLimiterEffect {
    /// Cycles in which it would have changed some joint's command by over 1e-6 rad/s.
    pub changed_cycles: u64,
    /// The largest change per joint (rad/s).
    pub max_change: [f64; 7],
}

/// `check.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckReport {
    pub program: Vec<String>,
    pub exit_code: Option<i32>,
    pub reflexes: Vec<Reflex>,
    pub margins: Margins,
    pub lost_cycles: u64,
    /// Commands that came in time over the cycles a motion ran.
    pub success_rate: f64,
    pub rate_limiter: RateLimiterEffect,
    /// The faults injected.
    pub faults: FaultsApplied,
    /// The twin's own report of the run.
    pub twin: RunReport,
}

/// The faults of a check, as given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultsApplied {
    pub delay_ms: f64,
    pub delay_every_s: f64,
    pub jitter_ms: f64,
    pub loss: f64,
    pub loss_burst: u32,
    pub cpu_load: f64,
    pub seed: u64,
}

/// The check's report from the twin's: reflexes, margins, lost cycles and the faults applied.
pub(super) fn check_report(
    args: &CheckArgs,
    report: RunReport,
    margins: Margins,
    rate_limiter: RateLimiterEffect,
    exit_code: Option<i32>,
) -> CheckReport {
    let (lost, commands) = match &report.fci {
        Some(f) => (f.lost_cycles, f.commands),
        None => (
            report.missed_cycles,
            margins.cycles.saturating_sub(report.missed_cycles),
        ),
    };
    let success_rate = if lost + commands == 0 {
        1.0
    } else {
        commands as f64 / (lost + commands) as f64
    };
    CheckReport {
        program: args.program.clone(),
        exit_code,
        reflexes: report
            .robot_errors
            .iter()
            .map(|e| Reflex {
                t_s: e.t,
                error: e.error.name().into(),
                joint: e.joint,
                value: e.value,
                limit: e.limit,
            })
            .collect(),
        margins,
        lost_cycles: lost,
        success_rate,
        rate_limiter,
        faults: FaultsApplied {
            delay_ms: args.delay_ms,
            delay_every_s: args.delay_every_s,
            jitter_ms: args.jitter_ms,
            loss: args.loss,
            loss_burst: args.loss_burst,
            cpu_load: args.cpu_load,
            seed: args.seed,
        },
        twin: report,
    }
}

/// Writes check.json, check.md and the joints against their bounds over the run.
pub(super) fn write(
    c: &CheckReport,
    states: &[RobotState],
    limits: &JointLimits,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let json = dir.join("check.json");
    std::fs::write(&json, serde_json::to_string_pretty(c)?)
        .with_context(|| format!("cannot write {}", json.display()))?;
    let md = dir.join("check.md");
    std::fs::write(&md, markdown(c)).with_context(|| format!("cannot write {}", md.display()))?;
    let mut files = vec![json, md];
    if !states.is_empty() {
        let t0 = states[0].time_s;
        let series = twin_plot::Series {
            title: format!("twin check: {}", c.program.join(" ")),
            t: states.iter().map(|s| s.time_s - t0).collect(),
            q: states.iter().map(|s| s.q).collect(),
            dq: states.iter().map(|s| s.dq).collect(),
            distance: vec![f64::NAN; states.len()],
            human_distance: vec![f64::NAN; states.len()],
            s: vec![f64::NAN; states.len()],
            ..twin_plot::Series::default()
        };
        files.extend(twin_plot::plot_run(&series, limits, &dir.join("margins"))?);
    }
    Ok(files)
}

/// A row of the margins table: its name, then one figure per joint.
fn row(t: &mut twin_lab::Table, name: &str, v: &[f64; 7], digits: usize) {
    t.row(std::iter::once(name.to_string()).chain(v.iter().map(|x| format!("{x:.digits$}"))));
}

/// check.md: the verdict and the tables.
pub fn markdown(c: &CheckReport) -> String {
    let mut s = format!("# twin check: `{}`\n\n", c.program.join(" "));
    if c.reflexes.is_empty() {
        s += "**No reflex**: a Panda would have run this stream.\n\n";
    } else {
        let mut t = twin_lab::Table::new(["t (s)", "error", "joint", "value", "bound"]);
        for r in &c.reflexes {
            let f = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.4}"));
            t.row([
                format!("{:.3}", r.t_s),
                r.error.to_string(),
                r.joint.map_or("-".into(), |j| j.to_string()),
                f(r.value),
                f(r.limit),
            ]);
        }
        s += &format!("**A Panda would have stopped**:\n\n{t}\n");
    }
    let m = &c.margins;
    let mut t = twin_lab::Table::new(["", "J1", "J2", "J3", "J4", "J5", "J6", "J7"]);
    row(&mut t, "velocity", &m.velocity, 3);
    row(&mut t, "acceleration", &m.acceleration, 3);
    row(&mut t, "jerk", &m.jerk, 3);
    row(&mut t, "position (rad)", &m.position, 3);
    if let Some(tm) = &m.torque {
        row(&mut t, "torque", &tm.torque, 3);
        row(&mut t, "torque rate", &tm.rate, 3);
    }
    s += &format!(
        "Margins over {} driven cycles (fractions of each bound; position: closest approach, rad):\n\n{t}",
        m.cycles
    );
    s += &format!(
        "\nLost cycles: {}; command success rate {:.4}.\n\nlibfranka's rate limiter would have changed {} cycles (largest change per joint, rad/s: {}).\n",
        c.lost_cycles,
        c.success_rate,
        c.rate_limiter.changed_cycles,
        c.rate_limiter
            .max_change
            .iter()
            .map(|x| format!("{x:.2e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let f = &c.faults;
    s += &format!(
        "\nFaults injected: stall {} ms every {} s, jitter {} ms, loss {} (bursts of {}), CPU load {}, seed {}.\n",
        f.delay_ms, f.delay_every_s, f.jitter_ms, f.loss, f.loss_burst, f.cpu_load, f.seed
    );
    s
}
