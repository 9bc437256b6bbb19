//! Line charts of any time series on a grid of panels (the expected against the measured
//! motion of `twin expected-motion`, the thesis's Figures 2.7-2.10 and 2.15-2.31).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{init_font, joint_color, panel, render, Err, PlotError};

/// A panel: its caption and its labelled lines over the shared time axis.
pub type LinePanel = (String, Vec<(String, Vec<f64>)>);

fn lines<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    t: &[f64],
    panels: &[LinePanel],
    grid: (usize, usize),
) -> Result<(), Err>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let cells = root.split_evenly(grid);
    for (cell, (caption, series)) in cells.iter().zip(panels) {
        let coloured: Vec<(String, Vec<f64>, RGBColor)> = series
            .iter()
            .enumerate()
            .map(|(i, (label, v))| (label.clone(), v.clone(), joint_color(i)))
            .collect();
        panel(cell, caption, t, &coloured, &[])?;
    }
    root.present()?;
    Ok(())
}

/// Line charts into `out/stem.{png,svg}`: one panel per [`LinePanel`] on a grid of `grid`
/// (rows, columns) panels, every line over `t` (s).
pub fn plot_lines(
    title: &str,
    t: &[f64],
    panels: &[LinePanel],
    grid: (usize, usize),
    out: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    init_font();
    if t.len() < 2 || panels.is_empty() {
        return Err(PlotError::Input(
            out.into(),
            format!(
                "{} samples, {} panels: nothing to draw",
                t.len(),
                panels.len()
            ),
        ));
    }
    if let Some((caption, _)) = panels
        .iter()
        .find(|(_, s)| s.iter().any(|(_, v)| v.len() != t.len()))
    {
        return Err(PlotError::Input(
            out.into(),
            format!("panel `{caption}`: a line's length is not the time axis's"),
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| PlotError::Io(out.into(), e))?;
    let size = (520 * grid.1 as u32, 360 * grid.0 as u32 + 60);
    render(
        out,
        stem,
        size,
        |a| lines(a, title, t, panels, grid),
        |a| lines(a, title, t, panels, grid),
    )
}
