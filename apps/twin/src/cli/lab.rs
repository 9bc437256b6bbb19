//! The experiments' options: `twin compare`, `twin scenario run` and `twin compare-guiding`.

use std::ffi::OsString;
use std::path::PathBuf;

use super::people_args;
use crate::run::Selection;
/// `twin compare`: the methods side by side on one scenario and recording.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct CompareArgs {
    /// Scenario file (TOML); default the embedded human-path-nsbm with the shipped person.
    pub file: Option<PathBuf>,
    /// The methods, comma-separated: none, gpm:K, ogpm, nsbm.
    #[arg(long, default_value = twin_lab::compare::DEFAULT_METHODS)]
    pub methods: String,
    /// A person's recording in place of the scenario's people (repeat for several).
    #[arg(long, value_name = "FILE")]
    pub human: Vec<PathBuf>,
    /// Where the matching --human stands, `X,Y,Z[,YAW_DEG]` in the base frame.
    #[arg(long, value_name = "X,Y,Z[,YAW_DEG]", allow_hyphen_values = true)]
    pub human_at: Vec<String>,
    /// Cycles per method instead of the scenario's duration.
    #[arg(long)]
    pub cycles: Option<usize>,
    /// Folder for compare.md and compare.json.
    #[arg(long, default_value = "compare")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl CompareArgs {
    /// Its subcommand: `twin compare`.
    pub const NAME: &'static str = "compare";

    /// The scenario and people every method shares, and the methods.
    pub fn selection(&self) -> anyhow::Result<(Selection, Vec<twin_world::Method>)> {
        let selection = Selection {
            scenario_path: self.file.clone(),
            people: people_args(&self.human, &self.human_at)?,
            ..Selection::default()
        };
        Ok((selection, twin_lab::compare::parse_methods(&self.methods)?))
    }

    /// The command line that parses back into these options (`twin compare ARGS`).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = self.file.iter().map(Into::into).collect();
        a.extend(["--methods".into(), (&self.methods).into()]);
        for h in &self.human {
            a.extend(["--human".into(), h.into()]);
        }
        for at in &self.human_at {
            a.extend(["--human-at".into(), at.into()]);
        }
        if let Some(c) = self.cycles {
            a.extend(["--cycles".into(), c.to_string().into()]);
        }
        a.extend(["--out".into(), (&self.out).into()]);
        if self.quiet {
            a.push("--quiet".into());
        }
        a
    }
}

/// `twin scenario run`: a scenario in lockstep on the ideal arm, without zenoh.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ScenarioRunArgs {
    /// Scenario file (TOML); default the embedded data/scenarios/plane-nsbm.toml.
    pub file: Option<PathBuf>,
    /// Write the JSON report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl ScenarioRunArgs {
    /// Its subcommand under `twin scenario`: `twin scenario run`.
    pub const NAME: &'static str = "run";

    /// The command line that parses back into these options (`twin scenario run ARGS`).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = self.file.iter().map(Into::into).collect();
        if let Some(p) = &self.report {
            a.extend(["--report".into(), p.into()]);
        }
        if self.quiet {
            a.push("--quiet".into());
        }
        a
    }
}

/// `twin compare-guiding`: the thesis's comparison of the hand-guiding controllers.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct CompareGuidingArgs {
    /// Guiding scenarios (default: the triangle in x-y, the circles in x-y and y-z).
    pub scenarios: Vec<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub quiet: bool,
    /// Only the thesis's rows: no bystander rows and no null-space columns (a quarter of the
    /// runs).
    #[arg(long)]
    pub no_null_space: bool,
}

impl CompareGuidingArgs {
    /// Its subcommand: `twin compare-guiding`.
    pub const NAME: &'static str = "compare-guiding";

    /// The command line that parses back into these options (`twin compare-guiding ARGS`).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = self.scenarios.iter().map(Into::into).collect();
        a.extend(["--out".into(), (&self.out).into()]);
        if self.quiet {
            a.push("--quiet".into());
        }
        if self.no_null_space {
            a.push("--no-null-space".into());
        }
        a
    }
}

/// `twin expected-motion`: a guiding scenario's measured motion against its desired dynamics'.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ExpectedMotionArgs {
    /// A guiding scenario (admittance or impedance; the helping controller promises no motion
    /// of its own, so only the measured is drawn).
    pub scenario: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// The frame of the wrench and the twists: the robot's base, or the tool's (the TCP's).
    #[arg(long, value_enum, default_value_t)]
    pub frame: FrameArg,
    /// Write every N-th cycle's sample of the series into expected-motion.json (default 10:
    /// 100 Hz; 1 writes every cycle); the table and the chart use every cycle.
    #[arg(long, default_value_t = twin_lab::expected::SERIES_EVERY)]
    pub series_every: usize,
    #[arg(long)]
    pub quiet: bool,
}

impl ExpectedMotionArgs {
    /// Its subcommand: `twin expected-motion`.
    pub const NAME: &'static str = "expected-motion";

    /// The command line that parses back into these options (`twin expected-motion ARGS`).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = vec![(&self.scenario).into()];
        a.extend(["--out".into(), (&self.out).into()]);
        if self.frame == FrameArg::Tool {
            a.extend(["--frame".into(), "tool".into()]);
        }
        a.extend([
            "--series-every".into(),
            self.series_every.to_string().into(),
        ]);
        if self.quiet {
            a.push("--quiet".into());
        }
        a
    }
}

/// `--frame`: [`twin_lab::expected::Frame`] on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FrameArg {
    /// The robot's base frame (a path's axes).
    #[default]
    Base,
    /// The TCP's frame, turning with the tool.
    Tool,
}

impl From<FrameArg> for twin_lab::expected::Frame {
    fn from(f: FrameArg) -> Self {
        match f {
            FrameArg::Base => twin_lab::expected::Frame::Base,
            FrameArg::Tool => twin_lab::expected::Frame::Tool,
        }
    }
}
