//! Thesis-style figures with `plotters`, as PNG and SVG: the joints' positions, velocities,
//! accelerations and jerks against their bounds (the layout of Figures 3.5-3.6), the distance
//! with the null-space activation, OGPM's gain or NSBM's coefficients, the end effector's
//! drift, and bar charts of a `twin compare` table.
//!
//! A run's series come from its JSON report (`twin run --report`) or from a recording (its
//! robot states and controller diagnostics); accelerations and jerks are differences of the
//! velocities, as the robot checks them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use twin_model::JointLimits;
use twin_protocol::AnyMessage;
use twin_world::report::Report;

mod bars;
mod lines;
pub use bars::{compare_rows, plot_bars, plot_compare, CompareBars};
pub use lines::{plot_lines, LinePanel};

/// DejaVu Sans (its licence beside it in `data/fonts/`), embedded so the figures have text on
/// a machine without fonts.
const FONT: &[u8] = include_bytes!("../../../data/fonts/DejaVuSans.ttf");

/// What went wrong drawing; the cause, when there is one, is the error's
/// [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{0}")]
    Io(PathBuf, #[source] std::io::Error),
    /// Input with nothing to draw.
    #[error("{0}: {1}")]
    Input(PathBuf, String),
    /// A recording whose messages could not be read.
    #[error("{0}")]
    Recording(PathBuf, #[source] bridges::RecordError),
    /// A file that is neither MCAP nor JSON.
    #[error("{0}: neither MCAP nor JSON")]
    NotJson(PathBuf, #[source] serde_json::Error),
    /// JSON that is neither a run report nor a `twin compare` table.
    #[error("{0}: not a run report nor a compare.json")]
    NotReport(PathBuf, #[source] serde_json::Error),
    /// plotters' backend failed (its error, boxed: one type per backend).
    #[error("drawing {0}")]
    Draw(PathBuf, #[source] Err),
}

/// One run's time series.
#[derive(Debug, Clone, Default)]
pub struct Series {
    pub title: String,
    pub t: Vec<f64>,
    pub q: Vec<[f64; 7]>,
    pub dq: Vec<[f64; 7]>,
    /// The cost's distance (the thesis's plane), m; NaN where there is none.
    pub distance: Vec<f64>,
    /// The closest robot-human distance, m; NaN with nobody.
    pub human_distance: Vec<f64>,
    /// Activation s (3.20)-(3.21).
    pub s: Vec<f64>,
    pub gain: Vec<f64>,
    pub coefficients: Vec<[f64; 6]>,
    pub null_dim: usize,
    /// End-effector drift (m, rad); empty when the source has none.
    pub drift_m: Vec<f64>,
    pub drift_rad: Vec<f64>,
}

fn finite_or_nan(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        f64::NAN
    }
}

impl Series {
    /// From a run report.
    pub fn from_report(r: &Report) -> Self {
        let mut s = Series {
            title: format!("{} ({:?})", r.scenario, r.method).to_lowercase(),
            ..Default::default()
        };
        for x in &r.time_series {
            s.t.push(x.t);
            s.q.push(x.q);
            s.dq.push(x.dq);
            s.distance.push(finite_or_nan(x.distance));
            s.human_distance.push(finite_or_nan(x.human_distance));
            s.s.push(x.s);
            s.gain.push(x.gain);
            let c = x.coefficients.as_slice();
            s.null_dim = s.null_dim.max(c.len());
            let mut a = [0.0; 6];
            a[..c.len()].copy_from_slice(c);
            s.coefficients.push(a);
            s.drift_m.push(x.drift_m);
            s.drift_rad.push(x.drift_rad);
        }
        s
    }

    /// From a recording: each robot state with the diagnostics that answered it.
    pub fn from_mcap(bytes: &[u8], name: &str) -> Result<Self, bridges::RecordError> {
        let (messages, _cut) = bridges::record::read_all(bytes)?;
        let mut diag = BTreeMap::new();
        let mut states = Vec::new();
        for (_, m) in messages {
            match m {
                Ok(AnyMessage::RobotState(st)) => states.push(st),
                Ok(AnyMessage::Diagnostics(d)) => {
                    diag.insert(d.seq, d);
                }
                _ => {}
            }
        }
        let mut s = Series {
            title: name.to_string(),
            ..Default::default()
        };
        for st in states {
            // the states a controller answered (not those sent while the twin waited)
            let Some(d) = diag.get(&st.seq) else { continue };
            s.t.push(st.time_s);
            s.q.push(st.q);
            s.dq.push(st.dq);
            s.distance.push(finite_or_nan(d.clearance));
            s.human_distance.push(if d.people > 0 {
                finite_or_nan(d.human_distance_m)
            } else {
                f64::NAN
            });
            s.s.push(d.activation);
            s.gain.push(d.gain);
            s.null_dim = s.null_dim.max(d.null_dim as usize);
            s.coefficients.push(d.coefficients);
        }
        Ok(s)
    }

    /// Differences of `v` over time (per joint), the first sample repeated.
    fn derivative(t: &[f64], v: &[[f64; 7]]) -> Vec<[f64; 7]> {
        let mut out = Vec::with_capacity(v.len());
        for i in 0..v.len() {
            if i == 0 {
                out.push([0.0; 7]);
                continue;
            }
            let dt = (t[i] - t[i - 1]).max(1e-9);
            let mut d = [0.0; 7];
            for j in 0..7 {
                d[j] = (v[i][j] - v[i - 1][j]) / dt;
            }
            out.push(d);
        }
        if out.len() > 1 {
            out[0] = out[1];
        }
        out
    }
}

fn init_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // the embedded font is a valid TrueType file: a failure here is a build defect
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The colours of the seven joints.
fn joint_color(j: usize) -> RGBColor {
    const C: [RGBColor; 7] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
    ];
    C[j % 7]
}

fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-9);
    (lo - pad * span, hi + pad * span)
}

type Err = Box<dyn std::error::Error + Send + Sync>;

/// One panel: lines over time, dashed horizontal bounds.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    t: &[f64],
    lines: &[(String, Vec<f64>, RGBColor)],
    bounds: &[f64],
) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    let (t0, t1) = (
        t.first().copied().unwrap_or(0.0),
        t.last().copied().unwrap_or(1.0).max(1e-6),
    );
    let all = lines
        .iter()
        .flat_map(|(_, v, _)| v.iter().copied())
        .chain(bounds.iter().copied());
    let (lo, hi) = range(all, 0.08);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(6)
        .x_label_area_size(26)
        .y_label_area_size(52)
        .build_cartesian_2d(t0..t1, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .light_line_style(WHITE.mix(0.0))
        .label_style(("sans-serif", 11))
        .draw()?;
    for b in bounds {
        chart.draw_series(DashedLineSeries::new(
            [(t0, *b), (t1, *b)],
            6,
            4,
            BLACK.mix(0.6).stroke_width(1),
        ))?;
    }
    let labelled = lines.len() > 1;
    for (label, v, color) in lines {
        let c = *color;
        let s = chart.draw_series(LineSeries::new(
            t.iter()
                .zip(v)
                .filter(|(_, y)| y.is_finite())
                .map(|(x, y)| (*x, *y)),
            c.stroke_width(1),
        ))?;
        if labelled {
            s.label(label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2)));
        }
    }
    if labelled {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 11))
            .draw()?;
    }
    Ok(())
}

fn column(v: &[[f64; 7]], j: usize) -> Vec<f64> {
    v.iter().map(|x| x[j]).collect()
}

/// Figures 3.5-3.6 style: a row per joint, a column per derivative, each against its bounds.
fn joints<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: &Series,
    l: &JointLimits,
) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("{}: joints against their bounds", s.title),
        ("sans-serif", 22),
    )?;
    let ddq = Series::derivative(&s.t, &s.dq);
    let dddq = Series::derivative(&s.t, &ddq);
    let cells = root.split_evenly((7, 4));
    for j in 0..7 {
        let c = joint_color(j);
        let cols: [(String, Vec<f64>, Vec<f64>); 4] = [
            (
                format!("q{} (rad)", j + 1),
                column(&s.q, j),
                vec![l.q_min[j], l.q_max[j]],
            ),
            (
                format!("dq{} (rad/s)", j + 1),
                column(&s.dq, j),
                vec![-l.dq_max[j], l.dq_max[j]],
            ),
            (
                format!("ddq{} (rad/s²)", j + 1),
                column(&ddq, j),
                vec![-l.ddq_max[j], l.ddq_max[j]],
            ),
            (
                format!("dddq{} (rad/s³)", j + 1),
                column(&dddq, j),
                vec![-l.dddq_max[j], l.dddq_max[j]],
            ),
        ];
        for (k, (caption, v, b)) in cols.into_iter().enumerate() {
            panel(
                &cells[4 * j + k],
                &caption,
                &s.t,
                &[(caption.clone(), v, c)],
                &b,
            )?;
        }
    }
    root.present()?;
    Ok(())
}

/// The distance and the activation, the gain or coefficients, the drift.
fn overview<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, s: &Series) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(&s.title, ("sans-serif", 22))?;
    let has_drift = !s.drift_m.is_empty();
    let rows = if has_drift { 4 } else { 3 };
    let cells = root.split_evenly((rows, 1));
    let mut d = Vec::new();
    if s.distance.iter().any(|v| v.is_finite()) {
        d.push((
            "plane distance (m)".to_string(),
            s.distance.clone(),
            RGBColor(31, 119, 180),
        ));
    }
    if s.human_distance.iter().any(|v| v.is_finite()) {
        d.push((
            "robot-human distance (m)".to_string(),
            s.human_distance.clone(),
            RGBColor(214, 39, 40),
        ));
    }
    panel(&cells[0], "distance (m)", &s.t, &d, &[])?;
    panel(
        &cells[1],
        "null-space activation s (3.20)-(3.21)",
        &s.t,
        &[("s".to_string(), s.s.clone(), RGBColor(44, 160, 44))],
        &[0.0, 1.0],
    )?;
    let mut g = Vec::new();
    if s.gain.iter().any(|v| *v != 0.0) {
        g.push((
            "gain k".to_string(),
            s.gain.clone(),
            RGBColor(148, 103, 189),
        ));
    }
    for i in 0..s.null_dim {
        g.push((
            format!("coefficient {}", i + 1),
            s.coefficients.iter().map(|c| c[i]).collect(),
            joint_color(i + 2),
        ));
    }
    panel(&cells[2], "OGPM gain k / NSBM coefficients", &s.t, &g, &[])?;
    if has_drift {
        panel(
            &cells[3],
            "end-effector drift",
            &s.t,
            &[
                (
                    "position (mm)".to_string(),
                    s.drift_m.iter().map(|v| v * 1e3).collect(),
                    RGBColor(31, 119, 180),
                ),
                (
                    "orientation (mrad)".to_string(),
                    s.drift_rad.iter().map(|v| v * 1e3).collect(),
                    RGBColor(255, 127, 14),
                ),
            ],
            &[],
        )?;
    }
    root.present()?;
    Ok(())
}

/// Both formats of one figure: `stem.png` and `stem.svg` in `out`.
fn render(
    out: &Path,
    stem: &str,
    size: (u32, u32),
    png: impl FnOnce(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), Err>,
    svg: impl FnOnce(DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), Err>,
) -> Result<Vec<PathBuf>, PlotError> {
    let p = out.join(format!("{stem}.png"));
    png(BitMapBackend::new(&p, size).into_drawing_area())
        .map_err(|e| PlotError::Draw(p.clone(), e))?;
    let s = out.join(format!("{stem}.svg"));
    svg(SVGBackend::new(&s, size).into_drawing_area())
        .map_err(|e| PlotError::Draw(s.clone(), e))?;
    Ok(vec![p, s])
}

/// A run's figures into `out`: `joints.{png,svg}` and `overview.{png,svg}`.
pub fn plot_run(s: &Series, limits: &JointLimits, out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    init_font();
    if s.t.len() < 2 {
        return Err(PlotError::Input(
            out.into(),
            format!("{} samples: nothing to plot", s.t.len()),
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| PlotError::Io(out.into(), e))?;
    let mut files = render(
        out,
        "joints",
        (1600, 2000),
        |a| joints(a, s, limits),
        |a| joints(a, s, limits),
    )?;
    files.extend(render(
        out,
        "overview",
        (1400, 1200),
        |a| overview(a, s),
        |a| overview(a, s),
    )?);
    Ok(files)
}

/// Draws whatever `input` is (a run report, a `compare.json`, an MCAP recording) into `out`.
pub fn plot_file(input: &Path, out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let limits = JointLimits::panda();
    if let Ok(mapped) = bridges::record::read_mcap(input) {
        let name = input
            .file_stem()
            .map_or("recording".into(), |s| s.to_string_lossy().into_owned());
        let s =
            Series::from_mcap(&mapped, &name).map_err(|e| PlotError::Recording(input.into(), e))?;
        return plot_run(&s, &limits, out);
    }
    let bytes = std::fs::read(input).map_err(|e| PlotError::Io(input.into(), e))?;
    let v: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| PlotError::NotJson(input.into(), e))?;
    if let Some((scenario, rows)) = compare_rows(&v) {
        return plot_compare(&format!("twin compare: {scenario}"), &rows, out);
    }
    let report: Report =
        serde_json::from_value(v).map_err(|e| PlotError::NotReport(input.into(), e))?;
    plot_run(&Series::from_report(&report), &limits, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use twin_types::Chain;

    #[test]
    fn input_that_is_no_report_keeps_the_parser_s_reason_as_the_cause() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.json");
        std::fs::write(&bad, "not json").unwrap();
        let e = plot_file(&bad, dir.path()).unwrap_err();
        assert!(matches!(e, PlotError::NotJson(..)), "{e:?}");
        let outer = format!("{}: neither MCAP nor JSON", bad.display());
        assert_eq!(e.to_string(), outer);
        let text = Chain(&e).to_string();
        assert!(text.starts_with(&format!("{outer}: ")), "{text}");

        std::fs::write(&bad, "{\"hello\": 1}").unwrap();
        let e = plot_file(&bad, dir.path()).unwrap_err();
        assert!(matches!(e, PlotError::NotReport(..)), "{e:?}");
        let outer = format!("{}: not a run report nor a compare.json", bad.display());
        let text = Chain(&e).to_string();
        assert!(text.starts_with(&format!("{outer}: ")), "{text}");
    }
}
