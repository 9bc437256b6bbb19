//! The twin and the outside world: MCAP recording of every message of the contract as it
//! travels (ROS 2 CDR with `ros2msg` schemas, readable by Foxglove and the Python `mcap`
//! packages with no code of ours) beside Foxglove's own channels, the repair of a recording
//! cut short, its replay over zenoh with its timing or in lockstep against a controller, and
//! the live view in the Foxglove app.
//!
//! - [`record`]: the pure core, samples into an MCAP writer, sequence numbers checked.
//! - [`node`]: the recorder node, a bounded queue between zenoh and the disk.
//! - [`repair`]: a recording killed mid-run, rewritten complete from its readable chunks.
//! - [`replay`]: a recording published back.
//! - [`scene`]: the twin as Foxglove draws it (pure), for recordings and the live view.
//! - [`viz`]: the live view, the Foxglove SDK's WebSocket server.
//!
//! The figures are their own crate, `twin-plot` (`bridges/plot`), on this one's pure core.
//! The bridge to a real arm is its own crate, `twin-franka` (`bridges/franka`): it shares
//! nothing with the recording but the contract, and its tree holds no simulator.

#[cfg(feature = "node")]
pub mod node;
pub mod record;
pub mod repair;
#[cfg(feature = "node")]
pub mod replay;
#[cfg(feature = "node")]
pub mod ros2;
pub mod scene;
#[cfg(feature = "node")]
pub mod viz;

use std::path::PathBuf;

/// The MCAP crate the recordings are written and read with (its version, for readers).
pub use mcap;
#[cfg(feature = "node")]
pub use node::{Overflow, RecordConfig, Recording};
pub use record::{KeyStats, RecordStats, Recorder};

/// What went wrong recording, repairing or replaying, naming the file or key; the cause, when
/// there is one, is the error's [`source`](std::error::Error::source). The zenoh causes are
/// `zenoh::Error` (a boxed error), spelt out so that the crate's core builds without zenoh.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{0}")]
    Io(PathBuf, #[source] std::io::Error),
    #[error("MCAP")]
    Mcap(#[from] mcap::McapError),
    #[error("{0}: not a readable MCAP file: {1}")]
    Unreadable(PathBuf, String),
    #[error("`{0}` is not an address: HOST:PORT, e.g. 127.0.0.1:8765")]
    Address(String),
    /// The live view's WebSocket server did not start.
    #[error("serving Foxglove on {0}")]
    Serve(String, #[source] foxglove::FoxgloveError),
    /// A channel of the live view (the URDF's) the Foxglove SDK did not declare.
    #[error("declaring the Foxglove channel `{0}`")]
    Channel(String, #[source] foxglove::FoxgloveError),
    #[error("starting the {thread} thread")]
    Spawn {
        thread: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// A Foxglove message that did not encode (its type's own encoding error).
    #[error("encoding a message for `{0}`")]
    Encode(String, #[source] Box<dyn std::error::Error + Send + Sync>),
    /// A key filter that is not a key expression.
    #[error("`{0}` is not a key expression")]
    KeyExpr(String, #[source] Box<dyn std::error::Error + Send + Sync>),
    #[error("subscribing to `{0}`")]
    Subscribe(String, #[source] Box<dyn std::error::Error + Send + Sync>),
    /// A publisher or a queryable that did not declare, or a sample that did not go out.
    #[error("publishing on `{0}`")]
    Publish(String, #[source] Box<dyn std::error::Error + Send + Sync>),
    /// A liveliness token of the ROS 2 graph (rmw_zenoh's) that did not declare.
    #[error("declaring the liveliness token `{0}`")]
    Liveliness(String, #[source] Box<dyn std::error::Error + Send + Sync>),
    #[error("no command answered robot state {seq} within {timeout_s} s (is a controller running in lockstep on this prefix?)")]
    NoCommand { seq: u64, timeout_s: f64 },
    #[error("nobody subscribed to `{key}` within {timeout_s} s (is a controller running on this prefix?)")]
    NoSubscriber { key: String, timeout_s: f64 },
    #[error("the recorder's thread panicked")]
    Panicked,
    #[error("{0}: a repair writes a new file and keeps the cut one; give --out another path")]
    RepairInPlace(PathBuf),
}
