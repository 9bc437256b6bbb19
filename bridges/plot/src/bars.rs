//! Bar charts: a `twin compare` table's, and any table's (`twin compare-guiding`'s), one
//! panel per figure, one bar per row.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{init_font, joint_color, range, render, Err, PlotError};

/// One bar chart's caption and the row's figure it shows.
type Figure = fn(&CompareBars) -> f64;

/// Bar charts of a `twin compare` table, one panel per figure.
fn compare<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    rows: &[CompareBars],
) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    let figures: [(&str, Figure); 6] = [
        ("minimum robot-human distance (cm)", |r| {
            r.min_distance_m * 100.0
        }),
        ("time below 0.15 m (s)", |r| r.time_below_0_15_m_s),
        ("end-effector drift (mm)", |r| r.ee_drift_position_m * 1e3),
        ("limit violations (cycles)", |r| r.limit_violations),
        ("max |dq| (rad/s)", |r| r.max_abs_joint_velocity),
        ("cycle time p99 (us)", |r| r.cycle_p99_us),
    ];
    let labels: Vec<String> = rows.iter().map(|r| r.method.clone()).collect();
    let panels: Vec<(String, Vec<f64>)> = figures
        .iter()
        .map(|(c, f)| (c.to_string(), rows.iter().map(f).collect()))
        .collect();
    bars(root, title, &labels, &panels, (2, 3))
}

/// Bar charts side by side: one panel per `(caption, a value per label)`, one bar per label,
/// the label and its figure above it.
fn bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    labels: &[String],
    panels: &[(String, Vec<f64>)],
    grid: (usize, usize),
) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let cells = root.split_evenly(grid);
    for (cell, (caption, values)) in cells.iter().zip(panels) {
        let (lo, hi) = range(values.iter().copied().chain([0.0]), 0.1);
        let n = labels.len() as f64;
        let mut chart = ChartBuilder::on(cell)
            .caption(caption, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(8)
            .y_label_area_size(52)
            .build_cartesian_2d(-0.5..n - 0.5, lo..hi * 1.08)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .label_style(("sans-serif", 12))
            .draw()?;
        let label = TextStyle::from(("sans-serif", 13).into_font()).pos(
            plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Bottom,
            ),
        );
        for (i, (name, v)) in labels.iter().zip(values).enumerate() {
            let x = i as f64;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x - 0.4, 0.0), (x + 0.4, *v)],
                joint_color(i).mix(0.8).filled(),
            )))?;
            let top = if v.is_finite() { v.max(0.0) } else { 0.0 };
            chart.draw_series(std::iter::once(Text::new(
                format!("{name} {}", short(*v)),
                (x, top),
                label.clone(),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}

/// Bar charts of any table into `out/stem.{png,svg}`: one panel per `(caption, a value per
/// label)` on a grid of `grid` (rows, columns) panels.
pub fn plot_bars(
    title: &str,
    labels: &[String],
    panels: &[(String, Vec<f64>)],
    grid: (usize, usize),
    out: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    init_font();
    if labels.is_empty() || panels.is_empty() {
        return Err(PlotError::Input(out.into(), "nothing to draw".into()));
    }
    std::fs::create_dir_all(out).map_err(|e| PlotError::Io(out.into(), e))?;
    let size = (500 * grid.1 as u32, 420 * grid.0 as u32 + 60);
    render(
        out,
        stem,
        size,
        |a| bars(a, title, labels, panels, grid),
        |a| bars(a, title, labels, panels, grid),
    )
}

/// A figure with three significant digits.
fn short(v: f64) -> String {
    if !v.is_finite() {
        "-".into()
    } else if v == 0.0 || v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// A `twin compare` row, as the charts need it.
#[derive(Debug, Clone)]
pub struct CompareBars {
    pub method: String,
    pub min_distance_m: f64,
    pub time_below_0_15_m_s: f64,
    pub ee_drift_position_m: f64,
    pub limit_violations: f64,
    pub max_abs_joint_velocity: f64,
    pub cycle_p99_us: f64,
}

/// A `twin compare` output's bar charts into `out`: `compare.{png,svg}`.
pub fn plot_compare(
    title: &str,
    rows: &[CompareBars],
    out: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    init_font();
    if rows.is_empty() {
        return Err(PlotError::Input(out.into(), "the table has no rows".into()));
    }
    std::fs::create_dir_all(out).map_err(|e| PlotError::Io(out.into(), e))?;
    render(
        out,
        "compare",
        (1500, 900),
        |a| compare(a, title, rows),
        |a| compare(a, title, rows),
    )
}

/// Reads a `compare.json` (`{"scenario": ..., "rows": [...]}`).
pub fn compare_rows(v: &serde_json::Value) -> Option<(String, Vec<CompareBars>)> {
    let scenario = v.get("scenario")?.as_str()?.to_string();
    let num =
        |r: &serde_json::Value, k: &str| r.get(k).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
    let rows = v
        .get("rows")?
        .as_array()?
        .iter()
        .map(|r| CompareBars {
            method: r
                .get("method")
                .and_then(|m| m.as_str())
                .unwrap_or("?")
                .to_string(),
            min_distance_m: num(r, "min_distance_m"),
            time_below_0_15_m_s: num(r, "time_below_0_15_m_s"),
            ee_drift_position_m: num(r, "ee_drift_position_m"),
            limit_violations: num(r, "limit_violations"),
            max_abs_joint_velocity: num(r, "max_abs_joint_velocity"),
            cycle_p99_us: r
                .get("cycle_time_us")
                .and_then(|c| c.get("p99"))
                .and_then(|x| x.as_f64())
                .unwrap_or(f64::NAN),
        })
        .collect();
    Some((scenario, rows))
}
