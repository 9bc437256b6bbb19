//! The human tracker: a 17-IMU suit (Xsens MVN / Shadow style) as a body of capsules for the
//! robot to keep away from.
//!
//! Built so far, pure and tested: the body model ([`body`]: the 17 instrumented segments as a
//! kinematic tree, lengths and radii from the person's height) and the BVH reader with its
//! forward kinematics ([`bvh`]). The suit recording (MCAP), the importers' name presets, MVNX,
//! orientation fusion and the replay node follow (see the human-tracker issue).

pub mod body;
pub mod bvh;
pub mod import;
pub mod imu;
pub mod preset;
pub mod recording;
pub mod suit_file;

pub use body::{BodyCapsule, BodyModel, Segment, SEGMENTS};
pub use bvh::{Bvh, BvhError, Channel, Joint};
pub use import::{import_bvh, ImportError, ImportOptions, ImportSummary, Units, Up};
pub use preset::Preset;
pub use recording::{SuitFrame, SuitRecording};
