//! The responses: every command's statuses, whose bytes differ between versions (version 10
//! inserts the safety-function statuses and shifts the rest), and the response messages.

use super::{Command, CommandHeader, C, HEADER_SIZE};
use crate::wire::Reader;
use crate::{DecodeError, Version};

/// Every status of every command; [`Status::code`] gives its byte for a command and version
/// (the enums differ: version 10 inserts the safety-function statuses and shifts the rest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    Success,
    /// `Connect`.
    IncompatibleLibraryVersion,
    /// `Move`: the motion runs (its end is a second response with the same id).
    MotionStarted,
    Preempted,
    PreemptedDueToActivatedSafetyFunctions,
    CommandRejectedDueToActivatedSafetyFunctions,
    CommandNotPossibleRejected,
    StartAtSingularPoseRejected,
    InvalidArgumentRejected,
    ReflexAborted,
    EmergencyAborted,
    InputErrorAborted,
    Aborted,
    ManualErrorRecoveryRequiredRejected,
    /// `LoadModelLibrary`.
    Error,
}

use Status as S;

fn status_table(version: Version, command: Command) -> &'static [Status] {
    use Version::*;
    match (command, version) {
        (C::Connect, _) => &[S::Success, S::IncompatibleLibraryVersion],
        (C::Move, V5) => &[
            S::Success,
            S::MotionStarted,
            S::Preempted,
            S::CommandNotPossibleRejected,
            S::StartAtSingularPoseRejected,
            S::InvalidArgumentRejected,
            S::ReflexAborted,
            S::EmergencyAborted,
            S::InputErrorAborted,
            S::Aborted,
        ],
        (C::Move, V10) => &[
            S::Success,
            S::MotionStarted,
            S::Preempted,
            S::PreemptedDueToActivatedSafetyFunctions,
            S::CommandRejectedDueToActivatedSafetyFunctions,
            S::CommandNotPossibleRejected,
            S::StartAtSingularPoseRejected,
            S::InvalidArgumentRejected,
            S::ReflexAborted,
            S::EmergencyAborted,
            S::InputErrorAborted,
            S::Aborted,
        ],
        (C::StopMove, V5) => &[
            S::Success,
            S::CommandNotPossibleRejected,
            S::EmergencyAborted,
            S::ReflexAborted,
            S::Aborted,
        ],
        (C::StopMove, V10) => &[
            S::Success,
            S::CommandNotPossibleRejected,
            S::CommandRejectedDueToActivatedSafetyFunctions,
            S::EmergencyAborted,
            S::ReflexAborted,
            S::Aborted,
        ],
        (C::AutomaticErrorRecovery, V5) => &[
            S::Success,
            S::CommandNotPossibleRejected,
            S::ManualErrorRecoveryRequiredRejected,
            S::ReflexAborted,
            S::EmergencyAborted,
            S::Aborted,
        ],
        (C::AutomaticErrorRecovery, V10) => &[
            S::Success,
            S::CommandNotPossibleRejected,
            S::CommandRejectedDueToActivatedSafetyFunctions,
            S::ManualErrorRecoveryRequiredRejected,
            S::ReflexAborted,
            S::EmergencyAborted,
            S::Aborted,
        ],
        (C::LoadModelLibrary, _) => &[S::Success, S::Error],
        (C::GetRobotModel, _) => &[
            S::Success,
            S::CommandNotPossibleRejected,
            S::CommandRejectedDueToActivatedSafetyFunctions,
        ],
        // the getters and setters
        (_, V5) => &[
            S::Success,
            S::CommandNotPossibleRejected,
            S::InvalidArgumentRejected,
        ],
        (_, V10) => &[
            S::Success,
            S::CommandNotPossibleRejected,
            S::InvalidArgumentRejected,
            S::CommandRejectedDueToActivatedSafetyFunctions,
        ],
    }
}

impl Status {
    /// The status byte of `command`'s response in `version` (`None`: not one of its statuses).
    pub fn code(self, version: Version, command: Command) -> Option<u8> {
        status_table(version, command)
            .iter()
            .position(|s| *s == self)
            .map(|i| i as u8)
    }

    pub fn from_code(version: Version, command: Command, code: u8) -> Result<Status, DecodeError> {
        status_table(version, command)
            .get(code as usize)
            .copied()
            .ok_or(DecodeError::BadEnum {
                what: "status",
                value: code as u32,
            })
    }
}

/// `Connect::Status`.
pub type ConnectStatus = Status;

/// A response: header, status byte, then `body` (`Connect`: the server's version;
/// `GetRobotModel`: the URDF; `LoadModelLibrary`: the library; `GetCartesianLimit`: its
/// fields), with the request's id. `None` when `status` is not one of the command's.
pub fn encode_response(
    version: Version,
    command: Command,
    command_id: u32,
    status: Status,
    body: &[u8],
) -> Option<Vec<u8>> {
    let code = command.code(version)?;
    let status = status.code(version, command)?;
    let n = HEADER_SIZE + 1 + body.len();
    let mut out = Vec::with_capacity(n);
    out.extend_from_slice(
        &CommandHeader {
            command: code,
            command_id,
            size: n as u32,
        }
        .encode(),
    );
    out.push(status);
    out.extend_from_slice(body);
    Some(out)
}

/// `Connect`'s response: the status and the server's version (libfranka reports the version
/// in its `IncompatibleVersionException`).
pub fn connect_response(command_id: u32, status: Status, server_version: u16) -> Vec<u8> {
    let code = status.code(Version::V5, C::Connect).unwrap_or(1);
    let mut out = Vec::with_capacity(15);
    out.extend_from_slice(
        &CommandHeader {
            command: 0,
            command_id,
            size: 15,
        }
        .encode(),
    );
    out.push(code);
    out.extend_from_slice(&server_version.to_le_bytes());
    out
}

/// A response as a client reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct Response<'a> {
    pub header: CommandHeader,
    pub status: Status,
    pub body: &'a [u8],
}

impl<'a> Response<'a> {
    /// Decodes a whole response message to `command`.
    pub fn decode(
        version: Version,
        command: Command,
        bytes: &'a [u8],
    ) -> Result<Response<'a>, DecodeError> {
        let header = CommandHeader::decode(bytes)?;
        if header.size as usize != bytes.len() {
            return Err(DecodeError::HeaderSize {
                what: "response",
                declared: header.size,
                got: bytes.len(),
            });
        }
        let mut r = Reader::new("response", &bytes[HEADER_SIZE..]);
        let status = Status::from_code(version, command, r.u8()?)?;
        Ok(Response {
            header,
            status,
            body: r.rest(),
        })
    }
}
