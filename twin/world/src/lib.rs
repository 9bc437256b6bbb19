//! The world every node shares, below the controller and the twin: the scenario schema with
//! its validation ([`scenario`]), what the world holds at each instant ([`timeline`]: obstacle
//! planes and the wrench now, people and the operator as they arrive), what the scenario asks
//! of the controller as plain data ([`control`]), and the run report's metrics ([`report`], its
//! human figures in [`arrivals`]).
//!
//! Pure: no zenoh, no clock. The twin publishes the world a scenario describes; the
//! controller reads it back from the wire into the same types; the report measures the run
//! against it.
//!
//! ```
//! use twin_world::Scenario;
//! let s = twin_world::load_or_default(None).unwrap();
//! let frame = s.world_at(0.5);
//! // the thesis's plane, x = -0.5 m moving at 0.4 m/s
//! assert!((frame.planes[0].offset + 0.3).abs() < 1e-12);
//! let again = Scenario::from_toml_str(&s.to_toml(), "served").unwrap();
//! assert_eq!(again, s);
//! ```

pub mod arrivals;
pub mod control;
pub mod counts;
pub mod guiding;
pub mod histogram;
pub mod operator;
pub mod report;
pub mod robot;
pub mod scenario;
pub mod timeline;
pub mod tool;
mod validate;

pub use control::{Activation, AdmittanceMode, GuidingScheme, Method, SolverChoice};
pub use counts::{CountKey, Counts};
pub use histogram::Histogram;
pub use operator::{GuidingPath, Operator, OperatorOutput, OperatorSpec};
pub use report::{
    CycleRecord, CycleStatus, GuidingFigures, HumanArrivals, Percentiles, Report, ReportBuilder,
    Sample, TrackingFigures,
};
pub use scenario::{
    load_or_default, BoundOverride, CostSpec, EeCommand, Obstacle, PersonSpec, Scenario,
    ScenarioError, SsmSpec, TaskPreset, TaskSpec, DEFAULT_RUN_PERSON, DEFAULT_RUN_SCENARIO,
    DEFAULT_SCENARIO, DEFAULT_TRACKING_GAIN,
};
pub use timeline::{circle_axes, WorldFrame};
pub use tool::{
    CompensationSpec, ForceSensor, SensorMount, SensorSpec, Tool, ToolPreset, ToolSpec,
};
