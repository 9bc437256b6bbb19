//! `twin bench lockstep`: where the default run's time goes in lockstep, whole command by whole
//! command (`twin run --lockstep` as a user types it, a process of its own), setting by setting,
//! against the ideal-arm runner on the same scenario (the same cycles with no bus: the
//! baseline the messaging is measured against) and against real time.
//!
//! A row splits the median run's wall time into start-up and shut-down (the whole command less
//! its loop), the twin's steps and the controller's computation (as the run's report sums them),
//! the people's cost (the human-distance cost of every cycle's state, timed on the ideal
//! runner's states, which are the run's to the bit) and the rest of the loop: messaging and
//! waiting.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use twin_lab::ideal::{in_loop_people, run_observed, run_with_people};
use twin_lab::{resolve, Selection};
use twin_node::RunReport;

/// The settings `twin bench lockstep` measures: a name and `twin run --lockstep`'s arguments.
pub const SETTINGS: &[(&str, &[&str])] = &[
    ("shared session", &[]),
    ("isolated, Unix socket", &["--isolated", "--link", "unix"]),
    ("isolated, loopback TCP", &["--isolated", "--link", "tcp"]),
    ("processes, Unix socket", &["--split", "--link", "unix"]),
    ("processes, loopback TCP", &["--split", "--link", "tcp"]),
];

/// One setting's figures, the median run of the repetitions (by whole time).
#[derive(Debug, Clone)]
pub struct Row {
    pub setting: String,
    /// `twin run` from start to exit (s).
    pub whole_s: f64,
    /// The loop: the first command to the end (s).
    pub loop_s: f64,
    /// Summed over the run (s).
    pub twin_s: f64,
    pub controller_s: f64,
}

/// The measurement: the rows, the ideal runner's loop and the people's cost.
#[derive(Debug, Clone)]
pub struct Figures {
    pub scenario: String,
    pub cycles: usize,
    /// Simulated time (s).
    pub sim_s: f64,
    pub rows: Vec<Row>,
    /// The ideal-arm runner's loop, no bus (s, median).
    pub ideal_s: f64,
    /// The human-distance cost over the run's states (s, median).
    pub people_s: f64,
}

/// Measures every setting of `settings` (extra arguments of `twin run --lockstep`, named) with
/// `reps` repetitions each, the twin binary `exe` (default: this one).
pub fn measure(
    reps: usize,
    settings: &[(&str, Vec<String>)],
    exe: Option<PathBuf>,
) -> Result<Figures> {
    let exe = match exe {
        Some(e) => e,
        None => std::env::current_exe()?,
    };
    let reps = reps.max(1);
    let dir = std::env::temp_dir().join(format!("twin-bench-lockstep-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let mut rows = Vec::new();
    let mut cycles = 0;
    for (name, args) in settings {
        let mut runs = Vec::new();
        for k in 0..reps {
            let report = dir.join(format!("{k}.json"));
            let started = Instant::now();
            let out = Command::new(&exe)
                .args(["run", "--lockstep", "--quiet", "--report"])
                .arg(&report)
                .args(args)
                .output()
                .with_context(|| format!("starting {}", exe.display()))?;
            let whole_s = started.elapsed().as_secs_f64();
            if !out.status.success() {
                bail!(
                    "`twin run --lockstep {}` failed: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            let r = read(&report)?;
            cycles = r.report.cycles;
            runs.push(Row {
                setting: name.to_string(),
                whole_s,
                loop_s: r.wall_time_s,
                twin_s: r.twin_step_total_us * 1e-6,
                controller_s: r.controller_total_us * 1e-6,
            });
        }
        runs.sort_by(|a, b| a.whole_s.total_cmp(&b.whole_s));
        rows.push(runs.swap_remove(reps / 2));
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (ideal_s, people_s, scenario) = ideal(reps)?;
    Ok(Figures {
        scenario,
        cycles,
        sim_s: cycles as f64 * twin_model::CYCLE_S,
        rows,
        ideal_s,
        people_s,
    })
}

fn read(path: &Path) -> Result<RunReport> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}", path.display()))
}

/// The default run in the ideal-arm runner: its loop (s, median of `reps`), the people's cost
/// over its states (s, median), the scenario's name.
fn ideal(reps: usize) -> Result<(f64, f64, String)> {
    let (scenario, people, recordings) = resolve(&Selection::default())?;
    let in_loop = || in_loop_people(&people, &recordings);
    let (mut loops, mut costs) = (Vec::new(), Vec::new());
    for _ in 0..reps {
        let mut p = in_loop()?;
        let started = Instant::now();
        run_with_people(&scenario, None, &mut p, |_, _| {})?;
        loops.push(started.elapsed().as_secs_f64());
        // the cost the controller computes in each cycle, on the same states
        let mut p = in_loop()?;
        let mut cost_s = 0.0;
        run_observed(
            &scenario,
            None,
            &mut p,
            |_, _| {},
            |twin, _, people| {
                let started = Instant::now();
                std::hint::black_box(people.cost().evaluate_with_closest(twin.kinematics()));
                cost_s += started.elapsed().as_secs_f64();
            },
        )?;
        costs.push(cost_s);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Ok((median(&mut loops), median(&mut costs), scenario.name))
}

/// The table: per setting the whole command against real time and the ideal runner, and the
/// loop's time per cycle by part.
pub fn table(f: &Figures) -> String {
    let per = |s: f64| s / f.cycles.max(1) as f64 * 1e6;
    let mut out = format!(
        "{} in lockstep: {} cycles ({:.1} s simulated), median of the repetitions\n\
         whole = `twin run --lockstep` start to exit; x real = simulated time / whole;\n\
         per cycle (us): loop = first command to the end; of it the twin's step, the controller\n\
         (without the people's cost), the people's cost, and the rest: messaging and waiting\n\
         {:<26} {:>8} {:>8} {:>10} | {:>7} {:>7} {:>7} {:>7} {:>9}\n",
        f.scenario,
        f.cycles,
        f.sim_s,
        "setting",
        "whole s",
        "x real",
        "start+end s",
        "loop",
        "twin",
        "control",
        "people",
        "messaging",
    );
    for r in &f.rows {
        let controller = (r.controller_s - f.people_s).max(0.0);
        let messaging = (r.loop_s - r.twin_s - r.controller_s).max(0.0);
        out += &format!(
            "{:<26} {:>8.3} {:>7.1}x {:>10.3} | {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>9.2}\n",
            r.setting,
            r.whole_s,
            f.sim_s / r.whole_s,
            (r.whole_s - r.loop_s).max(0.0),
            per(r.loop_s),
            per(r.twin_s),
            per(controller),
            per(f.people_s),
            per(messaging),
        );
    }
    out += &format!(
        "baseline: the ideal-arm runner, the same cycles with no bus: loop {:.3} s ({:.2} us a \
         cycle, {:.0}x real time)\n",
        f.ideal_s,
        per(f.ideal_s),
        f.sim_s / f.ideal_s.max(1e-9)
    );
    for r in &f.rows {
        out += &format!(
            "ratio {}: loop / ideal loop {:.2}x, whole / ideal loop {:.2}x\n",
            r.setting,
            r.loop_s / f.ideal_s.max(1e-9),
            r.whole_s / f.ideal_s.max(1e-9)
        );
    }
    out
}
