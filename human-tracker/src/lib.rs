//! The human tracker: a 17-IMU suit (Xsens MVN / Shadow style) as a body of capsules for the
//! robot to keep away from.
//!
//! - [`body`]: the 17 instrumented segments as a kinematic tree, lengths and radii from the
//!   person's height or from a recording's skeleton;
//! - [`bvh`], [`preset`], [`import`]: motion capture (BVH, any channel layout and naming) to a
//!   suit recording, with the raw IMU channels ([`imu`]) synthesised from the motion;
//! - [`mvnx`]: Xsens MVNX exports, read and written;
//! - [`mvn`]: Xsens MVN's real-time network stream, decoded and encoded, and a live source
//!   of people from it;
//! - [`register`]: a capture's floor at z = 0 and its start over the origin, found from the
//!   recording itself;
//! - [`suit_file`]: suit recordings as MCAP;
//! - [`fusion`]: orientation from raw IMU samples (Mahony's filter), validated on real foot
//!   IMUs against motion capture by [`validate`];
//! - [`replay`]: the frame due at a time and its capsules in the robot's base frame;
//! - [`node`] and [`cli`]: the zenoh node and the `human-tracker` command line (feature
//!   `node`, on by default; without it the crate is the pure importers and replay, as the
//!   fuzz targets build it).

pub mod body;
pub mod bvh;
#[cfg(feature = "node")]
pub mod cli;
pub mod fusion;
pub mod import;
pub mod imu;
#[cfg(feature = "node")]
pub mod live;
pub mod load;
pub mod mvn;
pub mod mvnx;
#[cfg(feature = "node")]
pub mod node;
pub mod operator;
pub mod placement;
pub mod predict;
pub mod preset;
pub mod recording;
pub mod register;
pub mod replay;
pub mod suit_file;
pub mod validate;

pub use body::{BodyModel, Segment, SegmentCapsule};
pub use bvh::{Bvh, BvhError, Channel, Joint};
pub use import::{import_bvh, ImportError, ImportOptions, ImportSummary, Units, Up};
pub use load::{load_recording, LoadError};
pub use preset::Preset;
pub use recording::{SuitFrame, SuitRecording};
pub use register::{Floor, Origin, Registration};
pub use replay::{Placement, Replay};
