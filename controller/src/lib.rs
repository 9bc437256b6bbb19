//! The controller core: admittance control (thesis (2.40)) mapped to joints, and null-space
//! redundancy resolution by GPM (3.1)-(3.2), OGPM (3.22) and NSBM (3.23)-(3.27) under the safe
//! bounds (3.7)-(3.21), so that no command it returns breaks a bound of Table 3.1.
//!
//! Pure and synchronous: no zenoh, no files, no clock. A node (or the scenario runner) owns a
//! [`Controller`], feeds it the measured joint positions, the desired task twist and a cost,
//! and sends the returned joint velocities.
//!
//! ```
//! use controller::{Controller, ControllerConfig, PlaneDistance, TaskInput};
//! use twin_model::{Panda, Vector6, Vector7};
//! let q0 = Vector7::from([0.1, -0.7854, 0.0, -2.3562, 0.0, 2.0071, 0.0]);
//! let mut c = Controller::new(ControllerConfig::default(), Panda::default(), q0).unwrap();
//! let bounds = c.safe_bounds(&q0);
//! let kin = c.panda().forward_kinematics(&q0);
//! let out = c.step(&TaskInput::new(&kin, &q0, Vector6::zeros()), &PlaneDistance::thesis(-0.3));
//! assert!(bounds.contains(&out.dq, 1e-12));
//! ```

// Per-joint loops index several parallel vectors at once, as the equations do.
#![allow(clippy::needless_range_loop)]

pub mod admittance;
mod config;
pub mod controller;
pub mod cost;
pub mod guiding;
mod projection;
pub mod scenario;
pub mod solver;
pub mod ssm;
pub mod torque;
pub mod wire;

/// The zenoh node (feature `node`, on by default): a thin shell over [`scenario::ScenarioController`].
#[cfg(feature = "node")]
pub mod node;
pub mod people;

pub use admittance::{
    admittance_step, wrench_to_base, AdmittanceMode, AdmittanceParams, AdmittanceState,
};
pub use controller::{
    Activation, ConfigError, Controller, ControllerConfig, CycleStatus, Diagnostics, InputError,
    Method, StepOutput, TaskInput,
};
pub use cost::{
    Cost, CostEval, HumanDistance, JointLimitDistance, Manipulability, NoCost, PersonNotHeld,
    PlaneDistance, MAX_PEOPLE, MAX_TRACKED_CAPSULES,
};
pub use people::{PeopleFrame, PeopleStatus, Readiness, TrackedPeople};
pub use scenario::{controller_config, ControlCycle, CycleInput, ScenarioController};
pub use solver::{SolveStatus, SolverChoice, SolverKind};
pub use twin_model::{safe_bounds, stop_command, SafeBounds, SafeBoundsConfig};
pub use twin_world::{Scenario, ScenarioError};
