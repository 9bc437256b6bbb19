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
//!
//! With [`Rows::WithNullSpace`] (the command's default) each controller also runs with the
//! shipped person beside the path, and every row says what its null space costs: the same run
//! again with the human-distance cost off, and the differences in the operator's force (the
//! wrench the null space puts on the handle) and in how far the handle falls behind the
//! operator's path.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use twin_world::{AdmittanceMode, EeCommand, GuidingScheme, Report, Scenario};

use crate::ideal::InLoopPerson;
use crate::selection::{load_person, resolve, PersonFile, Placement, Selection};
use crate::LabError;
use human_tracker::SuitRecording;
use twin_world::CostSpec;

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
    pub fn scenario(self) -> Result<Scenario, LabError> {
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
            thesis_terms_only: false,
            wrench: [0.0; 6],
            from_s: 0.0,
            to_s: f64::INFINITY,
            mass_kg: Some(mass),
            inertia_kg_m2: Some(0.1),
            damping_n_s_m: Some(0.5),
            damping_nm_s: Some(0.5),
        }
    }

    /// Whether it commands joint torques (and so carries the posture term and the guards).
    pub fn uses_torque(&self) -> bool {
        matches!(
            self,
            GuidingController::TranslationalImpedance | GuidingController::Helping
        )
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

/// Which rows the comparison runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rows {
    /// One per scenario and controller: Figures 2.65-2.67.
    Thesis,
    /// Those, a row per controller with the shipped person beside the path (for a scenario
    /// without people of its own), and on every row the null space's part in its figures.
    WithNullSpace,
}

/// Where the comparison's bystander stands beside a path without people of its own: the
/// shipped person facing the arm, as in `guide-circle-yz-bystander` (the suit's floor 2.54 cm
/// under the table's floor).
pub const BYSTANDER: Placement = Placement {
    at: [0.3, -0.95, -0.7753886462595116],
    yaw_deg: 90.0,
};

/// One row of the comparison (`None` figures: not run).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GuidingRow {
    pub scenario: String,
    pub controller: GuidingController,
    /// Whether the comparison's bystander ([`BYSTANDER`]) stood beside the path.
    #[serde(default)]
    pub bystander: bool,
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
    /// Fraction of cycles the null space was active.
    #[serde(default)]
    pub null_space_active_fraction: Option<f64>,
    /// What the null space adds (the run with the human-distance cost less the run without
    /// it, both without speed and separation monitoring, whose slowing the null space changes
    /// by moving the arm away from people): to the operator's mean force (N), the wrench it
    /// puts on the handle, and to the handle's mean distance behind the operator's path (m).
    /// `None` unless asked for.
    #[serde(default)]
    pub null_space_force_n: Option<f64>,
    #[serde(default)]
    pub null_space_path_error_m: Option<f64>,
    /// A torque scheme's run as the thesis wrote it, without the posture term and the guards
    /// this project adds (`ee_command.thesis_terms_only`): whether the ranking rests on them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thesis_terms: Option<ThesisTerms>,
    /// Why a row was not run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A torque scheme's figures without the posture term and the guards, over the part of the run
/// before its first reflex (a joint meeting its bound as the elbow drifts in the null space);
/// `None` figures: the run ended before a figure could be measured.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ThesisTerms {
    pub mean_force_n: Option<f64>,
    pub mean_speed_m_s: Option<f64>,
    pub lap_time_s: Option<f64>,
    pub mean_tracking_error_m: Option<f64>,
    /// The time the figures are over (s): the whole run, or up to the reflex.
    pub measured_s: f64,
    /// The reflex that ended the run early, by libfranka's name.
    pub reflex: Option<String>,
}

/// The shortest run without the terms whose figures the table gives (s): a lap's first part.
pub const THESIS_TERMS_MIN_S: f64 = 2.0;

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
    fn load(&self) -> Result<(Scenario, Selection), LabError> {
        match self {
            Source::File(path) => Ok((Scenario::from_file(path)?, Selection::file(path))),
            Source::Embedded(path) => Ok((path.scenario()?, Selection::default())),
        }
    }
}

/// Runs every scenario with every controller, the rows `rows` asks for; `progress(done,
/// total)`.
pub fn compare(
    scenarios: &[PathBuf],
    rows: Rows,
    mut progress: impl FnMut(usize, usize),
) -> Result<(GuidingComparison, Vec<Report>), LabError> {
    let list: Vec<Source> = if scenarios.is_empty() {
        GuidingPath::ALL.into_iter().map(Source::Embedded).collect()
    } else {
        scenarios.iter().map(|p| Source::File(p.clone())).collect()
    };
    let mut runs = Vec::new();
    for source in &list {
        let (scenario, opts) = source.load()?;
        if scenario.operator.is_none() {
            return Err(LabError::NoOperator {
                scenario: scenario.name.clone(),
            });
        }
        // the scenario's people, as `twin compare` replays them (a bystander)
        let people = if matches!(source, Source::File(_)) {
            let (_, people, recordings) = resolve(&opts)?;
            people
                .into_iter()
                .zip(recordings)
                .map(|(p, rec)| (p.id, rec, p.placement, p.leave_s))
                .collect::<Vec<_>>()
        } else {
            Vec::new()
        };
        let alone = people.is_empty();
        runs.push((scenario.clone(), false, people));
        if rows == Rows::WithNullSpace && alone {
            let rec = load_person(&PersonFile::Embedded)?;
            runs.push((
                scenario,
                true,
                vec![("bystander".into(), rec, BYSTANDER, None)],
            ));
        }
    }
    let controllers = GuidingController::ALL;
    let per_run = if rows == Rows::WithNullSpace { 3 } else { 1 };
    let torque = controllers.iter().filter(|c| c.uses_torque()).count();
    let total = runs.len() * (controllers.len() * per_run + torque);
    let mut done = 0;
    let mut out = Vec::new();
    let mut reports = Vec::new();
    for (scenario, bystander, people) in &runs {
        for c in controllers {
            let s = scenario.with_change(|s| s.ee_command = c.command())?;
            let report = run(&s, people)?;
            done += 1;
            progress(done, total);
            let mut row = GuidingRow::of(&s.name, c, *bystander, &report);
            if c.uses_torque() {
                row.thesis_terms = Some(thesis_terms(&s, people)?);
                done += 1;
                progress(done, total);
            }
            if rows == Rows::WithNullSpace {
                // both without speed and separation monitoring, whose slowing the null space
                // changes (it moves the arm from the people): the null space's own part
                let s = s.with_change(|s| s.ssm = None)?;
                let on = run(&s, people)?;
                let s = s.with_change(|s| s.cost = CostSpec::None)?;
                let off = run(&s, people)?;
                done += 2;
                progress(done, total);
                let (on, off) = (on.guiding, off.guiding);
                let d = |f: fn(&twin_world::GuidingFigures) -> f64| {
                    Some(f(on.as_ref()?) - f(off.as_ref()?))
                };
                row.null_space_force_n = d(|g| g.mean_force_n);
                row.null_space_path_error_m = d(|g| g.mean_tracking_error_m);
            }
            out.push(row);
            reports.push(report);
        }
    }
    Ok((GuidingComparison { rows: out }, reports))
}

/// A person of a comparison's run: id, recording, placement, departure.
type Person = (String, SuitRecording, Placement, Option<f64>);

/// One run with its people replayed in the loop.
fn run(s: &Scenario, people: &[Person]) -> Result<Report, LabError> {
    run_for(s, people, None, |_| {})
}

/// [`run`] for `cycles` (the scenario's duration by default), `observe` shown the twin each
/// cycle.
fn run_for(
    s: &Scenario,
    people: &[Person],
    cycles: Option<usize>,
    mut observe: impl FnMut(&twin_sim::Twin),
) -> Result<Report, LabError> {
    let mut in_loop = Vec::new();
    for (id, rec, placement, leave_s) in people {
        in_loop.push(
            InLoopPerson::new(id, rec.clone(), placement)
                .ok_or_else(|| LabError::NoFrames { person: id.clone() })?
                .leaving_at(*leave_s),
        );
    }
    Ok(crate::ideal::run_observed(
        s,
        cycles,
        &mut in_loop,
        |_, _| {},
        |twin, _, _| observe(twin),
    )?)
}

/// The torque scheme of `s` without the posture term and the guards: the whole run, or, when
/// it ends in a reflex, the run again up to the cycle before it (the same run, to the bit, cut
/// where the robot would have stopped), so that the figures are of guiding, not of a stopped
/// arm.
fn thesis_terms(s: &Scenario, people: &[Person]) -> Result<ThesisTerms, LabError> {
    let mut s = s.clone();
    if let EeCommand::Admittance {
        thesis_terms_only, ..
    } = &mut s.ee_command
    {
        *thesis_terms_only = true;
    }
    let mut cycle = 0usize;
    let mut reflex = None;
    let whole = run_for(&s, people, None, |twin| {
        if reflex.is_none() && twin.robot().mode() == twin_types::RobotMode::Reflex {
            reflex = Some((cycle, twin.robot().error()));
        }
        cycle += 1;
    })?;
    let (report, measured_s, reflex) = match reflex {
        None => (whole, s.duration_s, None),
        Some((k, e)) => {
            // the reflex shows in the state of cycle k: the cycles before it moved the arm
            let cycles = k.saturating_sub(1);
            let cut = run_for(&s, people, Some(cycles), |_| {})?;
            (
                cut,
                cycles as f64 * twin_model::CYCLE_S,
                Some(e.name().to_string()),
            )
        }
    };
    let g = report.guiding.filter(|_| measured_s >= THESIS_TERMS_MIN_S);
    Ok(ThesisTerms {
        mean_force_n: g.map(|g| g.mean_force_n),
        mean_speed_m_s: g.map(|g| g.mean_speed_m_s),
        // a run cut short never arrived: its laps are not measured
        lap_time_s: g.filter(|_| reflex.is_none()).map(|g| g.lap_time_s),
        mean_tracking_error_m: g.map(|g| g.mean_tracking_error_m),
        measured_s,
        reflex,
    })
}

impl GuidingRow {
    /// The row of one run (the null space's part not yet known).
    fn of(scenario: &str, c: GuidingController, bystander: bool, report: &Report) -> Self {
        let g = report.guiding;
        GuidingRow {
            scenario: scenario.to_string(),
            controller: c,
            bystander,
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
            null_space_active_fraction: Some(report.null_space_active_fraction),
            null_space_force_n: None,
            null_space_path_error_m: None,
            thesis_terms: None,
            note: None,
        }
    }

    /// The controller's label, with the bystander when one stood beside the path.
    pub fn label(&self) -> String {
        if self.bystander {
            format!("{} + bystander", self.controller.label())
        } else {
            self.controller.label().to_string()
        }
    }
}

/// The comparison as a Markdown table.
pub fn markdown(c: &GuidingComparison) -> String {
    let signed =
        |v: Option<f64>, digits: usize| v.map_or("n/a".into(), |v| format!("{v:+.digits$}"));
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
        "null space active",
        "null-space force (N)",
        "path error added (mm)",
    ]);
    for r in &c.rows {
        if let Some(note) = &r.note {
            t.short_row([r.scenario.clone(), r.label(), note.clone()]);
            continue;
        }
        t.row([
            r.scenario.clone(),
            r.label(),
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
            r.null_space_active_fraction
                .map_or("n/a".into(), |v| format!("{:.0} %", 100.0 * v)),
            signed(r.null_space_force_n, 3),
            signed(r.null_space_path_error_m.map(|v| v * 1e3), 2),
        ]);
    }
    let mut out = t.to_string();
    out.push_str(&thesis_terms_markdown(c));
    out
}

/// The torque schemes without the posture term and the guards beside their rows, and the
/// order by mean force of each path's controllers both ways.
fn thesis_terms_markdown(c: &GuidingComparison) -> String {
    let f = |v: Option<f64>, digits: usize| v.map_or("n/a".into(), |v| format!("{v:.digits$}"));
    let mut t = crate::Table::new([
        "scenario",
        "controller",
        "mean force (N): with the terms / without",
        "mean speed (m/s): with / without",
        "lap time (s): with / without",
        "measured without (s)",
        "ended by",
    ]);
    let mut any = false;
    for r in c.rows.iter().filter(|r| r.note.is_none()) {
        let Some(x) = &r.thesis_terms else { continue };
        any = true;
        t.row([
            r.scenario.clone(),
            r.label(),
            format!("{} / {}", f(r.mean_force_n, 3), f(x.mean_force_n, 3)),
            format!("{} / {}", f(r.mean_speed_m_s, 4), f(x.mean_speed_m_s, 4)),
            format!("{} / {}", f(r.lap_time_s, 2), f(x.lap_time_s, 2)),
            format!("{:.1}", x.measured_s),
            x.reflex.clone().unwrap_or_else(|| "the run's end".into()),
        ]);
    }
    if !any {
        return String::new();
    }
    let mut out = format!(
        "\nThe torque schemes as the thesis wrote them, without the null-space posture term and \
         the joint-limit and velocity guards this project adds (over the run up to its first \
         reflex, if any; no figure under {THESIS_TERMS_MIN_S} s):\n\n{t}"
    );
    let mut scenarios: Vec<&str> = c.rows.iter().map(|r| r.scenario.as_str()).collect();
    scenarios.dedup();
    for name in scenarios {
        let rows: Vec<&GuidingRow> = c
            .rows
            .iter()
            .filter(|r| r.scenario == name && !r.bystander && r.note.is_none())
            .collect();
        let order = |pick: &dyn Fn(&GuidingRow) -> Option<f64>| {
            let mut v: Vec<(f64, &str)> = rows
                .iter()
                .filter_map(|r| Some((pick(r)?, r.controller.label())))
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v.iter().map(|(_, l)| *l).collect::<Vec<_>>().join(" < ")
        };
        let with = order(&|r| r.mean_force_n);
        let without = order(&|r| match &r.thesis_terms {
            Some(x) => x.mean_force_n,
            None => r.mean_force_n,
        });
        out.push_str(&format!(
            "\n{name}, by mean force: {with} (with the terms); {without} (the torque schemes \
             without)\n"
        ));
    }
    out
}

/// Writes `compare-guiding.json`, `compare-guiding.md` and a bar chart per scenario (PNG and
/// SVG, the layout of Figures 2.65-2.67) into `out`; returns the files written.
pub fn write(c: &GuidingComparison, out: &Path) -> Result<Vec<PathBuf>, LabError> {
    std::fs::create_dir_all(out).map_err(|source| LabError::Io {
        path: out.to_path_buf(),
        what: "creating",
        source,
    })?;
    let json = out.join("compare-guiding.json");
    crate::error::write_json(&json, c, true)?;
    let md = out.join("compare-guiding.md");
    std::fs::write(
        &md,
        format!(
            "# twin compare-guiding\n\nEach scenario with the simulated operator in the loop: the admittance controllers on the joint velocity interface, translational impedance and the helping controller on the torque interface of the dynamic arm. The null space's part in a row: the run with the human-distance cost less the run without it, both without speed and separation monitoring (whose slowing the null space changes by moving the arm away from people).\n\n{}",
            markdown(c)
        ),
    )
    .map_err(|source| LabError::Io {
        path: md.clone(),
        what: "writing",
        source,
    })?;
    let mut files = vec![json, md];
    let mut scenarios: Vec<&str> = c.rows.iter().map(|r| r.scenario.as_str()).collect();
    scenarios.dedup();
    for name in scenarios {
        let run: Vec<&GuidingRow> = c
            .rows
            .iter()
            .filter(|r| r.scenario == name && r.note.is_none() && !r.bystander)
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
        files.extend(twin_plot::plot_bars(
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
