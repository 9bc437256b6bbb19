//! The simulated Panda: the robot's joint-velocity interface ([`robot`], pure, as Franka's FCI
//! treats a command stream), the one robot loop in its scenario's world ([`twin`], pure: state,
//! world and report of each cycle) and its zenoh node ([`node`], a thin shell). It depends on
//! the world, the model and the bus, never on the controller.

pub mod fci;
pub mod node;
pub mod robot;
pub mod twin;

pub use node::{request_recovery, RunReport, Setting, SimError, SimNodeConfig};
pub use robot::{RecoverError, SimConfig, SimRobot, TickEvent};
pub use twin::{RobotErrorEvent, Twin, TwinOutcome};
