//! The Franka Emika Panda that every node agrees on: modified-DH kinematics, Jacobians,
//! null-space bases, the joint bounds of thesis Table 3.1 and the link collision capsules.
//!
//! This crate is the bottom of the dependency graph: pure, synchronous and allocation-free on
//! the 1 kHz path (fixed-size nalgebra types only). Loaders (URDF capsules) are the only code
//! that touches text, and they take bytes as well as paths.
//!
//! ```
//! use twin_model::{Panda, Link};
//! let panda = Panda::default();
//! let kin = panda.forward_kinematics(&twin_model::Q_READY.into());
//! let flange = kin.frame(Link::Flange);
//! assert!((flange.translation.vector.z - 0.590282).abs() < 1e-6);
//! ```

// Per-joint loops index several parallel vectors at once, as the equations do.
#![allow(clippy::needless_range_loop)]

mod bounds;
pub mod capsules;
mod dynamics;
mod error;
mod friction;
mod kinematics;
mod limits;
mod nullspace;
mod payload;
pub mod proximity;
mod rotation;
mod urdf;

pub use bounds::{
    optimal_stop_time, optimal_stop_time_of, safe_bounds, stop_command, SafeBounds,
    SafeBoundsConfig,
};
pub use capsules::{Capsule, LinkCapsules};
pub use dynamics::{
    Dynamics, DynamicsTerms, Inertial, LinkInertials, Load, FRANKA_GRAVITY, PANDA_FCI_URDF,
};
pub use error::{ModelError, SharedError};
pub use friction::{Friction, FrictionModel};
pub use kinematics::{Kinematics, Link, Panda, DH, FLANGE_D};
pub use limits::{
    Bound, CollisionThresholds, JointLimits, LimitViolation, MotionCheck, MotionState, DTAU_MAX,
    TAU_MAX,
};
pub use nullspace::{NullSpaceBasis, TaskFrame, TaskJacobian, TaskSelection};
pub use payload::{
    identify, EndEffector, Identified, IdentifyError, Payload, SensorLoad, StaticReading, GRAVITY,
    MAX_CONDITION,
};
pub use proximity::{capsule_distance, PairDistance, RobotCapsules, WorldCapsule};
pub use rotation::{rotation_angle, rotation_error, rotation_log};

use nalgebra::{SMatrix, SVector};

/// Number of joints of the arm.
pub const N_JOINTS: usize = 7;
/// Control period of the Franka interface, T = 1 ms (thesis section 3.2).
pub const CYCLE_S: f64 = 1e-3;

/// Joint vector (rad, rad/s, ...).
pub type Vector7 = SVector<f64, 7>;
/// Twist or wrench, linear part first.
pub type Vector6 = SVector<f64, 6>;
/// Geometric Jacobian, linear rows first.
pub type Matrix6x7 = SMatrix<f64, 6, 7>;
/// Positional Jacobian of a point.
pub type Matrix3x7 = SMatrix<f64, 3, 7>;
/// Joint-space square matrix (projectors, bases).
pub type Matrix7 = SMatrix<f64, 7, 7>;
/// Pseudo-inverse of a task Jacobian padded to six rows.
pub type Matrix7x6 = SMatrix<f64, 7, 6>;
/// Rigid transform with a rotation matrix (cheap to compose and to read rows from).
pub type Pose = nalgebra::IsometryMatrix3<f64>;

/// Franka's "ready" pose, used by its examples: flange at (0.3069, 0, 0.5903) m.
pub const Q_READY: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// The thesis's start pose (section 3.3) with joint 4 negative as Franka's convention and
/// Table 3.1 require (the thesis prints +2.3562): flange at about (0.344, 0, 0.638) m.
#[allow(clippy::approx_constant)] // the thesis's printed values, not pi/4
pub const Q_START: [f64; 7] = [0.0, -0.7854, 0.0, -2.3562, 0.0, 2.0071, 0.0];
