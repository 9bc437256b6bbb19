//! The human tracker: replays a 17-IMU suit recording as a body of capsules and computes
//! robot-human distances with parry for the null-space cost.
//!
//! Not built yet: this crate holds the place the design gives it in the workspace. Its work
//! arrives with the human-tracker issue; the controller's `Cost` trait is where its distance
//! cost will plug in.
