//! `twin expected-motion`: a guiding scenario's measured motion against the motion its desired
//! dynamics (2.40) promise for the wrench the controller acted on, as the thesis draws them for
//! its impedance and admittance tests (the rotation about z, Figures 2.7-2.10; the diagonal,
//! Figures 2.15-2.31). The admittance commands exactly its promise and the arm tracks it, so the
//! two agree up to the joints' bounds; an impedance renders its promise through the arm's
//! transmissions and the robot's torque loop, which its model lacks, so they part. The run is
//! the ideal runner's, in lockstep: the same figures every time.

use std::path::{Path, PathBuf};

use controller::ScenarioController;
use serde::{Deserialize, Serialize};
use twin_sim::Twin;
use twin_world::{Report, Scenario};

use crate::LabError;

/// The six axes' names and units, in the twist's order.
pub const AXES: [(&str, &str, &str); 6] = [
    ("x", "m/s", "N"),
    ("y", "m/s", "N"),
    ("z", "m/s", "N"),
    ("rx", "rad/s", "N m"),
    ("ry", "rad/s", "N m"),
    ("rz", "rad/s", "N m"),
];

/// Below this root mean square promise (m/s, rad/s) an axis's ratio is not given.
pub const RATIO_FLOOR: f64 = 1e-3;

/// One axis over the run: root mean squares of the expected and the measured velocity, and of
/// their difference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisFigures {
    pub rms_expected: f64,
    pub rms_measured: f64,
    pub rms_error: f64,
    /// The largest expected and measured speed along the axis.
    pub peak_expected: f64,
    pub peak_measured: f64,
}

/// The cycles between two samples of `expected-motion.json`'s series by default: 100 Hz, so a
/// 27 s run writes about 1 MB instead of 10 (every cycle: `--series-every 1`).
pub const SERIES_EVERY: usize = 10;

/// A run's expected and measured motion (`expected-motion.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ExpectedRun {
    pub scenario: String,
    pub frame: Frame,
    /// `None` when the scheme promises no motion of its own (the helping controller); over
    /// every cycle of the run, whatever the series' rate.
    pub axes: Option<[AxisFigures; 6]>,
    /// The time between two samples of the series below (s): the cycle (1 ms) in memory, the
    /// rate written (see [`SERIES_EVERY`]) in the file.
    #[serde(default = "cycle_s")]
    pub series_period_s: f64,
    pub t: Vec<f64>,
    /// The wrench the controller acted on (about the TCP: N, N m), in `frame`.
    pub wrench: Vec<[f64; 6]>,
    /// The twist the desired dynamics promise for it, and the twist measured (J dq of the
    /// robot's measured state), at the TCP in `frame` (m/s, rad/s).
    pub expected: Option<Vec<[f64; 6]>>,
    pub measured: Vec<[f64; 6]>,
    /// The TCP's roll, pitch and yaw from its start orientation (deg): the orientation along
    /// the path that the thesis plots beside the velocities.
    pub orientation_deg: Vec<[f64; 3]>,
}

fn cycle_s() -> f64 {
    twin_model::CYCLE_S
}

impl ExpectedRun {
    /// The run with every `every`-th sample of its series (the first included); the figures
    /// stay those of every cycle.
    pub fn every(&self, every: usize) -> ExpectedRun {
        let every = every.max(1);
        fn pick<T: Copy>(v: &[T], k: usize) -> Vec<T> {
            v.iter().step_by(k).copied().collect()
        }
        ExpectedRun {
            scenario: self.scenario.clone(),
            frame: self.frame,
            axes: self.axes,
            series_period_s: self.series_period_s * every as f64,
            t: pick(&self.t, every),
            wrench: pick(&self.wrench, every),
            expected: self.expected.as_deref().map(|e| pick(e, every)),
            measured: pick(&self.measured, every),
            orientation_deg: pick(&self.orientation_deg, every),
        }
    }
}

/// The frame the wrench and the twists are drawn in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    /// The robot's base frame (a path's axes).
    #[default]
    Base,
    /// The TCP's frame, turning with the tool (a twist about the tool's own axis).
    Tool,
}

/// A twist or wrench in the base frame, expressed in `frame` (the TCP's rotation `r`).
fn in_frame(v: &nalgebra::Vector6<f64>, r: &nalgebra::Rotation3<f64>, frame: Frame) -> [f64; 6] {
    match frame {
        Frame::Base => (*v).into(),
        Frame::Tool => {
            let lin = r.inverse() * v.fixed_rows::<3>(0);
            let ang = r.inverse() * v.fixed_rows::<3>(3);
            [lin[0], lin[1], lin[2], ang[0], ang[1], ang[2]]
        }
    }
}

/// Runs `scenario` in the ideal runner and follows its promise cycle by cycle; the series in
/// `frame`.
pub fn run(
    scenario: &Scenario,
    frame: Frame,
    progress: impl FnMut(usize, usize),
) -> Result<(ExpectedRun, Report), LabError> {
    let probe = ScenarioController::new(scenario)?;
    let mut promise = probe.expected_motion();
    let dt = twin_model::CYCLE_S;
    let mut out = ExpectedRun {
        scenario: scenario.name.clone(),
        frame,
        axes: None,
        series_period_s: dt,
        t: Vec::new(),
        wrench: Vec::new(),
        expected: promise.map(|_| Vec::new()),
        measured: Vec::new(),
        orientation_deg: Vec::new(),
    };
    let mut start = None;
    let observe = |twin: &Twin, ctl: &ScenarioController, _: &controller::PeopleFrame| {
        let kin = twin.kinematics();
        let w = ctl.operator_wrench(kin, twin.world());
        let measured = kin.jacobian() * twin.measured().dq;
        let r = &kin.tcp.rotation;
        let start = *start.get_or_insert(*r);
        out.orientation_deg
            .push(twin_world::operator::rpy_error_deg(&start, r));
        out.t.push(twin.time_s());
        out.wrench.push(in_frame(&w, r, frame));
        out.measured.push(in_frame(&measured, r, frame));
        if let (Some(p), Some(e)) = (promise.as_mut(), out.expected.as_mut()) {
            // the promise at this state, then its step under the wrench acted on
            e.push(in_frame(&p.twist, r, frame));
            p.step(&w, dt);
        }
    };
    let report = crate::ideal::run_observed(scenario, None, &mut [], progress, observe)?;
    out.axes = out.expected.as_ref().map(|e| figures(e, &out.measured));
    Ok((out, report))
}

fn figures(expected: &[[f64; 6]], measured: &[[f64; 6]]) -> [AxisFigures; 6] {
    let n = expected.len().max(1) as f64;
    std::array::from_fn(|i| {
        let (mut e2, mut m2, mut d2, mut pe, mut pm) = (0.0, 0.0, 0.0, 0.0f64, 0.0f64);
        for (e, m) in expected.iter().zip(measured) {
            e2 += e[i] * e[i];
            m2 += m[i] * m[i];
            d2 += (e[i] - m[i]).powi(2);
            pe = pe.max(e[i].abs());
            pm = pm.max(m[i].abs());
        }
        AxisFigures {
            rms_expected: (e2 / n).sqrt(),
            rms_measured: (m2 / n).sqrt(),
            rms_error: (d2 / n).sqrt(),
            peak_expected: pe,
            peak_measured: pm,
        }
    })
}

/// The figures as a Markdown table, one row per axis.
pub fn markdown(r: &ExpectedRun) -> String {
    let Some(axes) = &r.axes else {
        return format!(
            "{}: the scheme promises no motion of its own (the helping controller): the \
             measured motion only, in the charts\n",
            r.scenario
        );
    };
    let mut t = crate::Table::new([
        "axis",
        "expected rms / peak",
        "measured rms / peak",
        "rms difference",
        "measured / expected (rms)",
    ]);
    for ((name, unit, _), a) in AXES.iter().zip(axes) {
        // a ratio to a promise of (nearly) nothing says nothing
        let ratio = if a.rms_expected > RATIO_FLOOR {
            format!("{:.3}", a.rms_measured / a.rms_expected)
        } else {
            "n/a".into()
        };
        t.row([
            format!("{name} ({unit})"),
            format!("{:.4} / {:.4}", a.rms_expected, a.peak_expected),
            format!("{:.4} / {:.4}", a.rms_measured, a.peak_measured),
            format!("{:.4}", a.rms_error),
            ratio,
        ]);
    }
    t.to_string()
}

/// Writes `expected-motion.json` (its series every `series_every` cycles), `expected-motion.md`
/// and the chart (PNG and SVG, from every cycle: the wrench acted on, the expected against the
/// measured velocity per axis, and the orientation from the start) into `out`.
pub fn write(r: &ExpectedRun, out: &Path, series_every: usize) -> Result<Vec<PathBuf>, LabError> {
    std::fs::create_dir_all(out).map_err(|source| LabError::Io {
        path: out.to_path_buf(),
        what: "creating",
        source,
    })?;
    let json = out.join("expected-motion.json");
    crate::error::write_json(&json, &r.every(series_every), false)?;
    let md = out.join("expected-motion.md");
    std::fs::write(
        &md,
        format!("# twin expected-motion: {}\n\n{}", r.scenario, markdown(r)),
    )
    .map_err(|source| LabError::Io {
        path: md.clone(),
        what: "writing",
        source,
    })?;
    let col = |v: &[[f64; 6]], i: usize| v.iter().map(|x| x[i]).collect::<Vec<f64>>();
    let mut panels = Vec::new();
    for (i, (name, _, unit)) in AXES.iter().enumerate() {
        panels.push((
            format!("wrench {name} ({unit})"),
            vec![("acted on".to_string(), col(&r.wrench, i))],
        ));
    }
    for (i, (name, unit, _)) in AXES.iter().enumerate() {
        let mut lines = vec![("measured".to_string(), col(&r.measured, i))];
        if let Some(e) = &r.expected {
            lines.push(("expected".to_string(), col(e, i)));
        }
        panels.push((format!("velocity {name} ({unit})"), lines));
    }
    for (i, name) in ["roll", "pitch", "yaw"].iter().enumerate() {
        let v = r.orientation_deg.iter().map(|x| x[i]).collect();
        panels.push((
            format!("{name} from the start (deg)"),
            vec![("measured".to_string(), v)],
        ));
    }
    // rows: force, torque, linear and angular velocity, orientation
    let order = [0, 1, 2, 6, 7, 8, 3, 4, 5, 9, 10, 11, 12, 13, 14];
    let panels: Vec<_> = order.iter().map(|&k| panels[k].clone()).collect();
    let mut files = vec![json, md];
    files.extend(twin_plot::plot_lines(
        &format!(
            "{}: the expected against the measured motion, {} frame (thesis Figures 2.7-2.10, 2.15-2.31)",
            r.scenario,
            match r.frame {
                Frame::Base => "base",
                Frame::Tool => "tool",
            }
        ),
        &r.t,
        &panels,
        (5, 3),
        out,
        "expected-motion",
    )?);
    Ok(files)
}
