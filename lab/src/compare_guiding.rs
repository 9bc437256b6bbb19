//! `twin compare-guiding`: the thesis's comparison of the hand-guiding controllers (section
//! 2.8, Figures 2.65-2.67) on the twin: each guiding scenario run with the simulated operator
//! in the loop, once per controller, and the figures side by side: mean force, mean speed,
//! mean distance from the path's plane, mean roll, pitch and yaw error, and the time a lap
//! took. The admittance controllers command joint velocities to the arm; translational
//! impedance and the helping controller command joint torques to the dynamic plant (rigid
//! links, Gaz et al.'s friction, the motors behind the torque loop), from the controller's own
//! rigid-body model, which lacks the friction and the transmission, as on the real robot. The
//! operator is the same for every controller (the scenario's hands: stiffness, damping, target
//! speed, force limit), fixed before any run.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use twin_world::{AdmittanceMode, EeCommand, GuidingScheme, Report, Scenario};

use crate::ideal::InLoopPerson;
use crate::selection::{resolve, Selection};

/// The thesis's three guiding paths (Figures 2.65-2.67), embedded: the scenarios the
/// comparison runs without arguments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GuidingPath {
    TriangleXy,
    CircleXy,
    CircleYz,
}

impl GuidingPath {
    /// In the order of the thesis's figures.
    pub const ALL: [GuidingPath; 3] = [
        GuidingPath::TriangleXy,
        GuidingPath::CircleXy,
        GuidingPath::CircleYz,
    ];

    /// The scenario's name (its file's stem in `data/scenarios`).
    pub fn scenario_name(self) -> &'static str {
        match self {
            GuidingPath::TriangleXy => "guide-triangle-xy",
            GuidingPath::CircleXy => "guide-circle-xy",
            GuidingPath::CircleYz => "guide-circle-yz",
        }
    }

    /// The scenario's TOML, embedded.
    pub fn toml(self) -> &'static str {
        match self {
            GuidingPath::TriangleXy => include_str!("../../data/scenarios/guide-triangle-xy.toml"),
            GuidingPath::CircleXy => include_str!("../../data/scenarios/guide-circle-xy.toml"),
            GuidingPath::CircleYz => include_str!("../../data/scenarios/guide-circle-yz.toml"),
        }
    }

    /// The embedded scenario, its handle's compensation resolved.
    pub fn scenario(self) -> Result<Scenario> {
        Ok(Scenario::from_toml_str_resolving(
            self.toml(),
            &format!("embedded {}.toml", self.scenario_name()),
            |_| Ok(DRILL_HANDLE.to_string()),
        )?)
    }
}

/// The identified handle the embedded scenarios compensate with.
const DRILL_HANDLE: &str = include_str!("../../data/payloads/drill-handle.toml");

/// The controllers of section 2.8 (Figures 2.65-2.67): translational admittance (1 kg,
/// 0.5 N s/m), full admittance (1 kg, 0.1 kg m^2, 0.5 N s/m, 0.5 N m s), translational
/// impedance (5 kg, 0.5 N s/m) and the helping controller (gain 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidingController {
    TranslationalAdmittance,
    FullAdmittance,
    TranslationalImpedance,
    Helping,
}

impl GuidingController {
    /// In the order of the table.
    pub const ALL: [GuidingController; 4] = [
        GuidingController::TranslationalAdmittance,
        GuidingController::FullAdmittance,
        GuidingController::TranslationalImpedance,
        GuidingController::Helping,
    ];

    /// The scenario's end-effector command for this controller.
    fn command(&self) -> EeCommand {
        let (mode, scheme, mass) = match self {
            GuidingController::TranslationalAdmittance => (
                AdmittanceMode::Translational,
                GuidingScheme::Admittance,
                1.0,
            ),
            GuidingController::FullAdmittance => {
                (AdmittanceMode::Full, GuidingScheme::Admittance, 1.0)
            }
            GuidingController::TranslationalImpedance => {
                (AdmittanceMode::Translational, GuidingScheme::Impedance, 5.0)
            }
            GuidingController::Helping => (AdmittanceMode::Full, GuidingScheme::Helping, 1.0),
        };
        EeCommand::Admittance {
            mode,
            scheme,
            helping_gain: None,
            wrench: [0.0; 6],
            from_s: 0.0,
            to_s: f64::INFINITY,
            mass_kg: Some(mass),
            inertia_kg_m2: Some(0.1),
            damping_n_s_m: Some(0.5),
            damping_nm_s: Some(0.5),
        }
    }

    pub fn label(&self) -> &'static str {
        match self {
            GuidingController::TranslationalAdmittance => "translational admittance",
            GuidingController::FullAdmittance => "full admittance",
            GuidingController::TranslationalImpedance => "translational impedance",
            GuidingController::Helping => "helping",
        }
    }
}

/// One row of the comparison (`None` figures: not run).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GuidingRow {
    pub scenario: String,
    pub controller: GuidingController,
    pub mean_force_n: Option<f64>,
    pub mean_speed_m_s: Option<f64>,
    pub mean_plane_distance_m: Option<f64>,
    pub mean_roll_error_deg: Option<f64>,
    pub mean_pitch_error_deg: Option<f64>,
    pub mean_yaw_error_deg: Option<f64>,
    pub lap_time_s: Option<f64>,
    /// The hand target's mean and largest distance from the grip (m).
    pub mean_tracking_error_m: Option<f64>,
    pub max_tracking_error_m: Option<f64>,
    /// Cycles the robot would have refused.
    pub limit_violations: Option<usize>,
    /// Why a row was not run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// The comparison (`compare-guiding.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GuidingComparison {
    pub rows: Vec<GuidingRow>,
}

/// A scenario to compare: a file, or one of the thesis's paths, embedded.
enum Source {
    File(PathBuf),
    Embedded(GuidingPath),
}

impl Source {
    fn load(&self) -> Result<(Scenario, Selection)> {
        match self {
            Source::File(path) => Ok((Scenario::from_file(path)?, Selection::file(path))),
            Source::Embedded(path) => Ok((path.scenario()?, Selection::default())),
        }
    }
}

/// Runs every scenario with every controller; `progress(done, total)`.
pub fn compare(
    scenarios: &[PathBuf],
    mut progress: impl FnMut(usize, usize),
) -> Result<(GuidingComparison, Vec<Report>)> {
    let list: Vec<Source> = if scenarios.is_empty() {
        GuidingPath::ALL.into_iter().map(Source::Embedded).collect()
    } else {
        scenarios.iter().map(|p| Source::File(p.clone())).collect()
    };
    let controllers = GuidingController::ALL;
    let total = list.len() * controllers.len();
    let mut rows = Vec::new();
    let mut reports = Vec::new();
    for (k, source) in list.iter().enumerate() {
        let (scenario, opts) = source.load()?;
        if scenario.operator.is_none() {
            anyhow::bail!(
                "scenario {} has no [operator]: nothing to guide",
                scenario.name
            );
        }
        // the scenario's people, as `twin compare` replays them (a bystander)
        let people = if matches!(source, Source::File(_)) {
            let (_, people, recordings) = resolve(&opts)?;
            people.into_iter().zip(recordings).collect::<Vec<_>>()
        } else {
            Vec::new()
        };
        for (j, c) in controllers.iter().enumerate() {
            let mut s = scenario.clone();
            s.ee_command = c.command();
            s.validate(&s.name.clone())?;
            let mut in_loop = Vec::new();
            for (p, rec) in &people {
                in_loop.push(
                    InLoopPerson::new(&p.id, rec.clone(), &p.placement)
                        .with_context(|| format!("person `{}` has no frames", p.id))?
                        .leaving_at(p.leave_s),
                );
            }
            let report = crate::ideal::run_with_people(&s, None, &mut in_loop, |_, _| {})?;
            progress(k * controllers.len() + j + 1, total);
            let g = report.guiding;
            rows.push(GuidingRow {
                scenario: scenario.name.clone(),
                controller: *c,
                mean_force_n: g.map(|g| g.mean_force_n),
                mean_speed_m_s: g.map(|g| g.mean_speed_m_s),
                mean_plane_distance_m: g.map(|g| g.mean_plane_distance_m),
                mean_roll_error_deg: g.map(|g| g.mean_roll_error_deg),
                mean_pitch_error_deg: g.map(|g| g.mean_pitch_error_deg),
                mean_yaw_error_deg: g.map(|g| g.mean_yaw_error_deg),
                lap_time_s: g.map(|g| g.lap_time_s),
                mean_tracking_error_m: g.map(|g| g.mean_tracking_error_m),
                max_tracking_error_m: g.map(|g| g.max_tracking_error_m),
                limit_violations: Some(report.limit_violations),
                note: None,
            });
            reports.push(report);
        }
    }
    Ok((GuidingComparison { rows }, reports))
}

/// The comparison as a Markdown table.
pub fn markdown(c: &GuidingComparison) -> String {
    let f = |v: Option<f64>, digits: usize| v.map_or("n/a".into(), |v| format!("{v:.digits$}"));
    let mut t = crate::Table::new([
        "scenario",
        "controller",
        "mean force (N)",
        "mean speed (m/s)",
        "plane distance (mm)",
        "roll / pitch / yaw error (deg)",
        "lap time (s)",
        "tracking error mean / max (mm)",
        "limit violations",
    ]);
    for r in &c.rows {
        if let Some(note) = &r.note {
            t.short_row([
                r.scenario.clone(),
                r.controller.label().to_string(),
                note.clone(),
            ]);
            continue;
        }
        t.row([
            r.scenario.clone(),
            r.controller.label().to_string(),
            f(r.mean_force_n, 3),
            f(r.mean_speed_m_s, 4),
            f(r.mean_plane_distance_m.map(|v| v * 1e3), 3),
            format!(
                "{} / {} / {}",
                f(r.mean_roll_error_deg, 4),
                f(r.mean_pitch_error_deg, 4),
                f(r.mean_yaw_error_deg, 4)
            ),
            f(r.lap_time_s, 2),
            format!(
                "{} / {}",
                f(r.mean_tracking_error_m.map(|v| v * 1e3), 2),
                f(r.max_tracking_error_m.map(|v| v * 1e3), 2)
            ),
            r.limit_violations.map_or("n/a".into(), |v| v.to_string()),
        ]);
    }
    t.to_string()
}

/// Writes `compare-guiding.json`, `compare-guiding.md` and a bar chart per scenario (PNG and
/// SVG, the layout of Figures 2.65-2.67) into `out`; returns the files written.
pub fn write(c: &GuidingComparison, out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let json = out.join("compare-guiding.json");
    std::fs::write(&json, serde_json::to_string_pretty(c)?)
        .with_context(|| format!("writing {}", json.display()))?;
    let md = out.join("compare-guiding.md");
    std::fs::write(
        &md,
        format!(
            "# twin compare-guiding\n\nEach scenario with the simulated operator in the loop: the admittance controllers on the joint velocity interface, translational impedance and the helping controller on the torque interface of the dynamic arm.\n\n{}",
            markdown(c)
        ),
    )
    .with_context(|| format!("writing {}", md.display()))?;
    let mut files = vec![json, md];
    let mut scenarios: Vec<&str> = c.rows.iter().map(|r| r.scenario.as_str()).collect();
    scenarios.dedup();
    for name in scenarios {
        let run: Vec<&GuidingRow> = c
            .rows
            .iter()
            .filter(|r| r.scenario == name && r.note.is_none())
            .collect();
        let labels: Vec<String> = run
            .iter()
            .map(|r| r.controller.label().to_string())
            .collect();
        type Pick = fn(&GuidingRow) -> Option<f64>;
        let panels: [(&str, Pick); 6] = [
            ("mean force (N)", |r| r.mean_force_n),
            ("mean speed (m/s)", |r| r.mean_speed_m_s),
            ("mean distance from the plane (mm)", |r| {
                r.mean_plane_distance_m.map(|v| v * 1e3)
            }),
            ("mean roll error (deg)", |r| r.mean_roll_error_deg),
            ("mean pitch error (deg)", |r| r.mean_pitch_error_deg),
            ("mean yaw error (deg)", |r| r.mean_yaw_error_deg),
        ];
        let panels: Vec<(String, Vec<f64>)> = panels
            .iter()
            .map(|(cap, f)| {
                let v = run.iter().map(|r| f(r).unwrap_or(f64::NAN)).collect();
                (cap.to_string(), v)
            })
            .collect();
        files.extend(bridges::plot::plot_bars(
            &format!("{name}: the evaluation parameters (thesis Figures 2.65-2.67)"),
            &labels,
            &panels,
            (2, 3),
            out,
            name,
        )?);
    }
    Ok(files)
}
