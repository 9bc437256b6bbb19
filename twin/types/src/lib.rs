//! The project's vocabulary: one home for every concept more than one crate names. The robot's
//! mode and libfranka's errors ([`franka`]), what a control cycle ended with, the null-space
//! methods and the solvers ([`control`]), the tracked body's segments and capsules ([`body`]),
//! obstacle planes ([`world`]) and source timestamps ([`Stamp`]).
//!
//! It sits at the bottom of the crate graph with serde as its only dependency: the model, the
//! world, the controller, the tracker, the twin and the FCI wire types all name these types,
//! and the message contract (`twin-protocol`) serialises them directly, each enum by its
//! [`Coded::code`]. Python reads the same names from [`python_module`] (committed as
//! `examples/python/twin_names.py`, kept equal by a test).

pub mod body;
mod chain;
mod coded;
pub mod control;
pub mod franka;
mod python;
mod stamp;
pub mod world;

pub use body::{
    due_at, BodyCapsule, BodyCapsules, PerSegment, Segment, DUE_SLACK_S, MAX_CAPSULES_PER_BODY,
    MAX_PERSON_ID,
};
pub use chain::Chain;
pub use coded::Coded;
pub use control::{method_label, CycleStatus, Method, MethodKind, SolverKind, Stepping};
pub use franka::{FrankaError, RobotMode};
pub use python::python_module;
pub use stamp::Stamp;
pub use world::{Plane, Planes, MAX_PLANES};
