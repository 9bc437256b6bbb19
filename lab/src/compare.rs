//! `twin compare`: the redundancy resolution methods side by side on one scenario and the same
//! recording, each run in lockstep with the people replayed in the loop (deterministic: every
//! method sees the same frame at the same cycle), as a table (`compare.md`) and JSON
//! (`compare.json`).

use std::path::Path;

use serde::{Deserialize, Serialize};
use twin_world::arrivals::ClosestPair;
use twin_world::{Method, Percentiles, Report};

use crate::selection::{resolve, Selection};
use crate::LabError;

/// The methods compared by default.
pub const DEFAULT_METHODS: &str = "none,gpm:10,ogpm,nsbm";

/// One method's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompareRow {
    /// The method, written as `--methods` names it (`gpm:10`).
    #[serde(with = "twin_types::method_label")]
    pub method: Method,
    /// The smallest robot-human surface distance over every capsule (m; null with nobody).
    #[serde(with = "twin_world::report::infinite_as_null")]
    pub min_distance_m: f64,
    /// Its pair, written `link7 - RightHand` (`-` with nobody).
    #[serde(with = "twin_world::arrivals::closest_pair")]
    pub closest_pair: Option<ClosestPair>,
    pub time_below_0_15_m_s: f64,
    pub time_below_sp_moving_s: f64,
    pub ee_drift_position_m: f64,
    pub ee_drift_orientation_rad: f64,
    pub limit_violations: usize,
    /// The fastest commanded joint speed (rad/s).
    pub max_abs_joint_velocity: f64,
    pub null_space_active_fraction: f64,
    /// What the null space bought per step: the closest pair's distance at the next step with
    /// the null-space command minus without it, mean weighted by the activation (m; the
    /// thesis's Figure 3.14 measure, which NSBM maximises each step (3.27)).
    #[serde(default)]
    pub mean_distance_increase_m: f64,
    /// The controller's cycle time (us): p50, p99, max.
    pub cycle_time_us: Percentiles,
}

/// A comparison: the scenario, who was beside the arm, and one row per method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub scenario: String,
    pub people: Vec<String>,
    pub cycles: usize,
    pub rows: Vec<CompareRow>,
    /// Each method's full run report (time series included), written as `DIR/<method>.json`.
    #[serde(skip)]
    pub reports: Vec<Report>,
}

/// Parses `none,gpm:10,ogpm,nsbm`.
pub fn parse_methods(text: &str) -> Result<Vec<Method>, LabError> {
    let methods = text
        .split(',')
        .filter(|m| !m.trim().is_empty())
        .map(|m| m.parse::<Method>().map_err(LabError::Method))
        .collect::<Result<Vec<_>, _>>()?;
    if methods.is_empty() {
        return Err(LabError::NoMethods);
    }
    Ok(methods)
}

/// The row of one run.
pub fn row(method: &Method, r: &Report) -> CompareRow {
    let h = r.human.as_ref();
    CompareRow {
        method: *method,
        min_distance_m: h.map_or(f64::INFINITY, |h| h.min_distance_m),
        closest_pair: h.and_then(|h| h.closest_pair()),
        time_below_0_15_m_s: h.map_or(0.0, |h| h.time_below_0_15_m_s),
        time_below_sp_moving_s: h.map_or(0.0, |h| h.time_below_sp_moving_s),
        ee_drift_position_m: r.ee_drift_position_m,
        ee_drift_orientation_rad: r.ee_drift_orientation_rad,
        limit_violations: r.limit_violations,
        max_abs_joint_velocity: r.max_abs_joint_velocity.iter().cloned().fold(0.0, f64::max),
        null_space_active_fraction: r.null_space_active_fraction,
        mean_distance_increase_m: r.mean_distance_increase_m,
        cycle_time_us: r.cycle_time_us,
    }
}

/// Runs every method on the run's scenario and people; `progress(method index, cycle, total)`.
pub fn compare(
    selection: &Selection,
    cycles_per_method: Option<usize>,
    methods: &[Method],
    mut progress: impl FnMut(usize, usize, usize),
) -> Result<Comparison, LabError> {
    let (scenario, people, recordings) = resolve(selection)?;
    let mut rows = Vec::with_capacity(methods.len());
    let mut reports = Vec::with_capacity(methods.len());
    let mut cycles = 0;
    for (k, m) in methods.iter().enumerate() {
        let s =
            scenario
                .with_change(|s| s.method = *m)
                .map_err(|source| LabError::MethodRefused {
                    method: m.label(),
                    source: Box::new(source),
                })?;
        let mut in_loop = crate::ideal::in_loop_people(&people, &recordings)?;
        let report = crate::ideal::run_with_people(&s, cycles_per_method, &mut in_loop, |c, n| {
            progress(k, c, n)
        })?;
        cycles = report.cycles;
        rows.push(row(m, &report));
        reports.push(report);
    }
    Ok(Comparison {
        scenario: scenario.name.clone(),
        people: people
            .iter()
            .map(|p| format!("{} ({})", p.id, p.file))
            .collect(),
        cycles,
        rows,
        reports,
    })
}

/// The comparison as a Markdown table.
pub fn markdown(c: &Comparison) -> String {
    let mut s = format!(
        "# {}: {} cycles ({:.1} s), lockstep, ideal arm\n\npeople: {}\n\n",
        c.scenario,
        c.cycles,
        c.cycles as f64 * twin_model::CYCLE_S,
        if c.people.is_empty() {
            "none".into()
        } else {
            c.people.join(", ")
        }
    );
    let mut t = crate::Table::new([
        "method",
        "min distance (m)",
        "closest pair",
        "< 0.15 m (s)",
        "< S_p moving (s)",
        "drift (mm)",
        "drift (mrad)",
        "limit violations",
        "max abs dq (rad/s)",
        "null space active",
        "distance increase (um/step)",
        "cycle p50 / p99 (us)",
    ]);
    for r in &c.rows {
        t.row([
            r.method.to_string(),
            if r.min_distance_m.is_finite() {
                format!("{:.4}", r.min_distance_m)
            } else {
                "-".into()
            },
            r.closest_pair.map_or("-".into(), |p| p.to_string()),
            format!("{:.3}", r.time_below_0_15_m_s),
            format!("{:.3}", r.time_below_sp_moving_s),
            format!("{:.3}", 1e3 * r.ee_drift_position_m),
            format!("{:.3}", 1e3 * r.ee_drift_orientation_rad),
            r.limit_violations.to_string(),
            format!("{:.3}", r.max_abs_joint_velocity),
            format!("{:.0} %", 100.0 * r.null_space_active_fraction),
            format!("{:.3}", 1e6 * r.mean_distance_increase_m),
            format!("{:.1} / {:.1}", r.cycle_time_us.p50, r.cycle_time_us.p99),
        ]);
    }
    s += &t.to_string();
    s
}

/// Writes `compare.md`, `compare.json` and each method's run report (`nsbm.json`, `gpm-10.json`,
/// with its per-cycle time series) into `dir` (created if missing).
pub fn write(c: &Comparison, dir: &Path) -> Result<(), LabError> {
    std::fs::create_dir_all(dir).map_err(|source| LabError::Io {
        path: dir.to_path_buf(),
        what: "creating",
        source,
    })?;
    let md = dir.join("compare.md");
    std::fs::write(&md, markdown(c)).map_err(|source| LabError::Io {
        path: md.clone(),
        what: "writing",
        source,
    })?;
    let json = dir.join("compare.json");
    write_json(&json, |w| serde_json::to_writer_pretty(w, c))?;
    for (row, report) in c.rows.iter().zip(&c.reports) {
        let path = dir.join(format!("{}.json", row.method.file_stem()));
        write_json(&path, |w| serde_json::to_writer(w, report))?;
    }
    Ok(())
}

/// Creates `path` and writes JSON into it with `to`; either failure names the file.
fn write_json(
    path: &Path,
    to: impl FnOnce(std::io::BufWriter<std::fs::File>) -> serde_json::Result<()>,
) -> Result<(), LabError> {
    let file = std::fs::File::create(path).map_err(|source| LabError::Io {
        path: path.to_path_buf(),
        what: "writing",
        source,
    })?;
    to(std::io::BufWriter::new(file)).map_err(|source| LabError::Json {
        path: path.to_path_buf(),
        source,
    })
}
