//! Why an experiment could not run or write its results: one variant per kind of failure,
//! each naming what failed and where (the messages the launcher prints).

use std::path::PathBuf;

use human_tracker::LoadError;
use twin_model::IdentifyError;
use twin_plot::PlotError;
use twin_world::ScenarioError;

/// Why an experiment of the lab failed; the cause, when there is one, is its `source()`.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    /// A file or directory could not be created, written or read (`what`: "creating", ...).
    #[error("{what} {}", path.display())]
    Io {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// A result that could not be written as JSON into its file.
    #[error("writing {}", path.display())]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// A pose set file that is not TOML `poses = [[q1, ..., q7], ...]`.
    #[error("{}", path.display())]
    Poses {
        path: PathBuf,
        #[source]
        source: toml::de::Error,
    },
    /// A scenario (or a payload file) that could not be loaded, or that its runner refused.
    #[error(transparent)]
    Scenario(Box<ScenarioError>),
    /// A `--methods` entry that is not a method (the parser's message).
    #[error("{0}")]
    Method(String),
    /// A method of a comparison that the scenario refuses.
    #[error("method {method}")]
    MethodRefused {
        method: String,
        #[source]
        source: Box<ScenarioError>,
    },
    /// `--methods` without any method.
    #[error("--methods names no method (e.g. {})", crate::compare::DEFAULT_METHODS)]
    NoMethods,
    /// `--admittance` on a scenario whose end effector is not admittance controlled.
    #[error("--admittance: scenario {scenario} does not use admittance control")]
    NoAdmittance { scenario: String },
    /// A person's recording that could not be read.
    #[error("person `{person}`")]
    Person {
        person: String,
        #[source]
        source: Box<LoadError>,
    },
    /// A recording (not a run's person) that could not be read.
    #[error(transparent)]
    Recording(Box<LoadError>),
    /// A person whose recording has no frames to replay.
    #[error("person `{person}` has no frames")]
    NoFrames { person: String },
    /// A guiding comparison of a scenario without an operator.
    #[error("scenario {scenario} has no [operator]: nothing to guide")]
    NoOperator { scenario: String },
    /// A payload identification of a scenario without a wrist sensor.
    #[error("scenario {scenario} has no [sensor]: there is nothing to identify")]
    NoSensor { scenario: String },
    /// A pose of the set with a joint (1 to 7) closer than 0.05 rad to its limits.
    #[error(
        "pose {pose}: joint {joint} at {q:.3} rad is not within its limits [{min:.3}, {max:.3}] \
         (with 0.05 rad to spare)"
    )]
    PoseOutsideLimits {
        pose: usize,
        joint: usize,
        q: f64,
        min: f64,
        max: f64,
    },
    /// A move of the pose set that stopped the arm in a reflex (libfranka's error name).
    #[error("the move to pose {pose} raised {reflex} (the pose set asks too much of the arm)")]
    Reflex { pose: usize, reflex: &'static str },
    /// The twin has no load on its sensor to compare the identification with.
    #[error("the twin's sensor")]
    NoSensorLoad,
    /// The readings that do not determine the payload.
    #[error(transparent)]
    Identify(#[from] IdentifyError),
    /// A chart that could not be drawn or written.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Boxed: a scenario's error is the largest, and every experiment returns a `LabError`.
impl From<ScenarioError> for LabError {
    fn from(e: ScenarioError) -> Self {
        LabError::Scenario(Box::new(e))
    }
}

/// Boxed as a scenario's error is.
impl From<LoadError> for LabError {
    fn from(e: LoadError) -> Self {
        LabError::Recording(Box::new(e))
    }
}

/// Writes `value` as JSON (indented when `pretty`) into `path`, naming the file in the error.
pub(crate) fn write_json(
    path: &std::path::Path,
    value: &impl serde::Serialize,
    pretty: bool,
) -> Result<(), LabError> {
    let text = if pretty {
        serde_json::to_string_pretty(value)
    } else {
        serde_json::to_string(value)
    }
    .map_err(|source| LabError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    std::fs::write(path, text).map_err(|source| LabError::Io {
        path: path.to_path_buf(),
        what: "writing",
        source,
    })
}
