//! The message contract of the twin: every node publishes and reads these types, on these
//! key expressions, in this wire format, and nothing else passes between nodes.
//!
//! - Messages carry a sequence number and a source timestamp ([`Stamp`], ROS 2's
//!   `builtin_interfaces/Time`).
//! - The wire format is CDR little endian with the ROS 2 encapsulation header; where a ROS 2
//!   message matches, the layout starts with it ([`Message::ROS2_PREFIX`]).
//! - Zenoh's encoding field carries `application/cdr` with the schema `twin.Type/VERSION`
//!   ([`schema`]); [`decode`] refuses another type or version with a typed error.
//! - Key expressions are declared once, typed, in [`topics`], under a configurable [`Prefix`].
//!
//! ```
//! use twin_protocol::{decode, encode, schema, JointVelocityCommand, Message, Stamp};
//! let cmd = JointVelocityCommand {
//!     seq: 3, controller_id: 1, stamp: Stamp::default(), dq: [0.1; 7], finished: false,
//! };
//! let mut buf = Vec::new();
//! encode(&cmd, &mut buf);
//! let back: JointVelocityCommand = decode(Some(&schema::<JointVelocityCommand>()), &buf).unwrap();
//! assert_eq!(back, cmd);
//! ```

pub mod cdr;
mod error;
#[macro_use]
mod layout;
mod live;
mod messages;
pub mod origin;
pub mod ros2;
mod services;
pub mod topics;
mod torque;
mod world;

use serde::Serialize;

pub use error::{DecodeError, PrefixError};
pub use live::LiveStatus;
pub use messages::*;
pub use origin::Origin;
pub use topics::{Prefix, Service, Topic};
pub use torque::{JointTorqueCommand, JointTorques};
pub use twin_types::{Coded, Stamp};

/// Zenoh encoding of every message: the schema goes after the `;`.
pub const ENCODING: &str = "application/cdr";

/// A message of the contract: its schema name, version and CDR layout.
pub trait Message: Sized {
    /// Schema name, `twin.Type`.
    const TYPE: &'static str;
    /// Wire version; bumped on any layout change.
    const VERSION: u16;
    /// The ROS 2 message this layout starts with, if any.
    const ROS2_PREFIX: Option<&'static str>;

    /// Appends the CDR body (after the encapsulation header).
    fn write(&self, w: &mut cdr::Writer<'_>);
    /// Reads the CDR body; validates ranges and finiteness.
    fn read(r: &mut cdr::Reader<'_>) -> Result<Self, DecodeError>;

    /// The oldest wire version still read (recordings made before a layout change).
    const OLDEST: u16 = Self::VERSION;

    /// Reads the body of wire version `version` (from [`Message::OLDEST`] to
    /// [`Message::VERSION`]).
    fn read_version(r: &mut cdr::Reader<'_>, version: u16) -> Result<Self, DecodeError> {
        let _ = version;
        Self::read(r)
    }
}

/// `twin.Type/VERSION`, the schema in zenoh's encoding field.
pub fn schema<M: Message>() -> String {
    format!("{}/{}", M::TYPE, M::VERSION)
}

/// The full encoding string, `application/cdr;twin.Type/VERSION`.
pub fn encoding<M: Message>() -> String {
    format!("{ENCODING};{}", schema::<M>())
}

/// Splits a schema `twin.Type/VERSION` into name and version.
pub fn parse_schema(s: &str) -> Result<(&str, u16), DecodeError> {
    let bad = || DecodeError::BadSchema(s.to_string());
    let s = s.strip_prefix("application/cdr;").unwrap_or(s);
    let (name, version) = s.rsplit_once('/').ok_or_else(bad)?;
    let version = version.parse().map_err(|_| bad())?;
    if !name.starts_with("twin.") {
        return Err(bad());
    }
    Ok((name, version))
}

/// Encodes `m` into `buf` (cleared first; no allocation once `buf` has grown).
pub fn encode<M: Message>(m: &M, buf: &mut Vec<u8>) {
    let mut w = cdr::Writer::new(buf);
    m.write(&mut w);
}

/// Decodes bytes of a sample whose encoding schema is `schema` (checked when given: a sample
/// of another type or version is refused, never misread).
pub fn decode<M: Message>(schema: Option<&str>, bytes: &[u8]) -> Result<M, DecodeError> {
    if let Some(s) = schema {
        let (name, version) = parse_schema(s)?;
        if name != M::TYPE {
            return Err(DecodeError::WrongType {
                expected: M::TYPE,
                got: name.to_string(),
            });
        }
        if !(M::OLDEST..=M::VERSION).contains(&version) {
            return Err(DecodeError::UnsupportedVersion {
                message: M::TYPE,
                supported: M::VERSION,
                got: version,
            });
        }
        let mut r = cdr::Reader::new(bytes)?;
        return M::read_version(&mut r, version);
    }
    let mut r = cdr::Reader::new(bytes)?;
    M::read(&mut r)
}

/// The contract's messages, listed once: [`AnyMessage`], its [`AnyMessage::seq`],
/// [`AnyMessage::stamp`] and [`AnyMessage::decode`], and the ROS 2 schema list
/// ([`ros2::schema_of`], [`ros2::ALL`]) all follow from this table. A row is the message's
/// type, its ROS 2 schema in [`ros2`], and `seq` where it carries a sequence number (service
/// replies do not).
macro_rules! contract {
    ($( $name:ident => $ros2:ident [$($seq:ident)?] ),* $(,)?) => {
        /// Any message of the contract, decoded by its schema (for `twin echo` and recorders).
        #[derive(Debug, Clone, PartialEq, Serialize)]
        #[serde(tag = "type")]
        pub enum AnyMessage {
            $( $name($name), )*
        }

        impl AnyMessage {
            /// The message's sequence number (per publisher and key), `None` for service
            /// replies.
            pub fn seq(&self) -> Option<u64> {
                match self {
                    $( AnyMessage::$name(_m) => contract!(@seq _m $($seq)?), )*
                }
            }

            /// The source timestamp.
            pub fn stamp(&self) -> Stamp {
                match self {
                    $( AnyMessage::$name(m) => m.stamp, )*
                }
            }

            /// Decodes by the schema named in the sample's encoding.
            pub fn decode(schema: &str, bytes: &[u8]) -> Result<Self, DecodeError> {
                let (name, _) = parse_schema(schema)?;
                let s = Some(schema);
                Ok(match name {
                    $( $name::TYPE => AnyMessage::$name(decode(s, bytes)?), )*
                    other => {
                        return Err(DecodeError::WrongType {
                            expected: "a twin message",
                            got: other.to_string(),
                        })
                    }
                })
            }
        }

        /// The ROS 2 schema of each message, in the table's order.
        const ROS2_SCHEMAS: [ros2::Ros2Schema; [$(stringify!($name)),*].len()] =
            [$( ros2::$ros2 ),*];

        /// The ROS 2 schema of a contract type (`twin.RobotState`, without the version).
        fn ros2_schema_of(twin_type: &str) -> Option<ros2::Ros2Schema> {
            match twin_type {
                $( $name::TYPE => Some(ros2::$ros2), )*
                _ => None,
            }
        }
    };
    (@seq $m:ident seq) => { Some($m.seq) };
    (@seq $m:ident) => { None };
}

contract! {
    RobotState => ROBOT_STATE [seq],
    JointVelocityCommand => JOINT_VELOCITY_COMMAND [seq],
    JointTorqueCommand => JOINT_TORQUE_COMMAND [seq],
    JointTorques => JOINT_TORQUES [seq],
    Wrench => WRENCH [seq],
    Diagnostics => DIAGNOSTICS [seq],
    Obstacles => OBSTACLES [seq],
    BodyCapsules => BODY_CAPSULES [seq],
    OperatorWrench => OPERATOR_WRENCH [seq],
    RecoveryReply => RECOVERY_REPLY [],
    ScenarioReply => SCENARIO_REPLY [],
    LiveStatus => LIVE_STATUS [seq],
}
