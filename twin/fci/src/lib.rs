//! libfranka's FCI wire protocol as pure Rust types, for the twin's FCI server and a later
//! bridge to a real arm: the TCP command messages ([`service`]) and the 1 kHz UDP robot state
//! and robot command ([`rbk`]), each in the packed little-endian layout of libfranka's
//! `research_interface` headers (Apache-2.0), for two robot server versions:
//!
//! - [`Version::V5`]: the Panda's (libfranka 0.9.x), the robot the thesis ran on;
//! - [`Version::V10`]: the current one (libfranka 0.18 and newer): the state in single
//!   precision, the model fetched as a URDF with `GetRobotModel`.
//!
//! No I/O and no allocation on the 1 kHz path: states and commands encode into and decode from
//! caller-owned buffers.

#[cfg(feature = "client")]
pub mod client;
pub mod rbk;
pub mod service;
mod wire;

#[cfg(feature = "client")]
pub use client::{ClientError, FciClient};
pub use rbk::{ControllerMode, ErrorSet, MotionGeneratorMode, RobotCommand, RobotMode, RobotState};
pub use service::{
    Command, CommandHeader, ConnectStatus, Deviation, MoveControllerMode, MoveMotionGenerator,
    MoveRequest, Request, Status, COMMAND_PORT, HEADER_SIZE,
};

/// A robot server version this crate speaks (`research_interface::robot::kVersion`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Version {
    /// libfranka 0.9.x, the Panda's last.
    V5,
    /// libfranka 0.18 and newer.
    V10,
}

impl Version {
    pub const ALL: [Version; 2] = [Version::V5, Version::V10];

    /// The number the client's `Connect` carries.
    pub fn number(self) -> u16 {
        match self {
            Version::V5 => 5,
            Version::V10 => 10,
        }
    }

    pub fn from_number(n: u16) -> Option<Version> {
        match n {
            5 => Some(Version::V5),
            10 => Some(Version::V10),
            _ => None,
        }
    }
}

impl std::fmt::Display for Version {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "robot server version {}", self.number())
    }
}

/// Why bytes did not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("{what}: {got} bytes, {needed} needed")]
    Truncated {
        what: &'static str,
        needed: usize,
        got: usize,
    },
    #[error("{what}: {got} bytes, the layout of {version} has exactly {expected}")]
    Size {
        what: &'static str,
        version: Version,
        expected: usize,
        got: usize,
    },
    #[error("command {code} is not a command of {version}")]
    UnknownCommand { version: Version, code: u32 },
    #[error("{what}: {value} is not one of its values")]
    BadEnum { what: &'static str, value: u32 },
    #[error("{what}: the header says {declared} bytes, the message has {got}")]
    HeaderSize {
        what: &'static str,
        declared: u32,
        got: usize,
    },
    #[error("{command} is not a request a client sends in {version}")]
    NotInVersion {
        command: &'static str,
        version: Version,
    },
}
