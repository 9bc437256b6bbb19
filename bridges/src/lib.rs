//! Bridges between the twin's Zenoh traffic and the outside world: MCAP recording and replay,
//! Foxglove, plots, Python and ROS 2.
//!
//! Not built yet: this crate holds the place the design gives it in the workspace; its work
//! arrives with the bridges issue.
