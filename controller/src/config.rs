//! The controller's settings, each with the thesis's default.

use serde::{Deserialize, Serialize};
use twin_model::{JointLimits, SafeBoundsConfig, TaskSelection};
use twin_world::{Activation, Method, SolverChoice};

/// Controller settings; every field has the thesis's default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerConfig {
    /// Null-space method; default NSBM.
    pub method: Method,
    /// Task rows; default the full 6-D twist.
    pub task: TaskSelection,
    /// Joint bounds; default Table 3.1.
    pub limits: JointLimits,
    /// Safe-bound settings.
    pub bounds: SafeBoundsConfig,
    /// Activation thresholds.
    pub activation: Activation,
    /// Solver selection; default exact solvers where they exist.
    pub solver: SolverChoice,
    /// Manipulability under which the damped pseudo-inverse is used (default 0.01).
    pub damping_threshold: f64,
    /// Damping factor lambda of the damped pseudo-inverse (default 0.05).
    pub damping: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            method: Method::Nsbm,
            task: TaskSelection::full(),
            limits: JointLimits::panda(),
            bounds: SafeBoundsConfig::default(),
            activation: Activation::default(),
            solver: SolverChoice::Auto,
            damping_threshold: 0.01,
            damping: 0.05,
        }
    }
}
