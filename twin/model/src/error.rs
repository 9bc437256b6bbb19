use thiserror::Error;

/// Everything that can go wrong while building or loading the model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A URDF could not be read or parsed.
    #[error("URDF {source_name}: {message}")]
    Urdf {
        source_name: String,
        message: String,
    },
    /// A link's collision elements are not a cylinder capped by two spheres.
    #[error("URDF {source_name}: link `{link}` collision {index}: {message}")]
    NotACapsule {
        source_name: String,
        link: String,
        index: usize,
        message: String,
    },
    /// A file could not be read.
    #[error("cannot read {path}: {message}")]
    Io { path: String, message: String },
    /// A joint vector had the wrong number of entries.
    #[error("expected {expected} joint values, got {got}")]
    WrongJointCount { expected: usize, got: usize },
    /// A value that must be finite was NaN or infinite.
    #[error("{what} of joint {joint} is not finite ({value})")]
    NotFinite {
        what: &'static str,
        joint: usize,
        value: f64,
    },
    /// Task row selection selected no rows.
    #[error("a task must select between 1 and 6 rows, got {0}")]
    TaskDimension(usize),
    /// The task Jacobian is (numerically) rank deficient; use the damped pseudo-inverse.
    #[error("task Jacobian is singular (manipulability {manipulability:e})")]
    Singular { manipulability: f64 },
    /// A limit set is inconsistent (min above max, non-positive rate bound).
    #[error("joint {joint}: {message}")]
    BadLimits { joint: usize, message: String },
}
