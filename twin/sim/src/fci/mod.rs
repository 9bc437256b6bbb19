//! The twin as a robot libfranka connects to (Franka Control Interface): the command
//! connection on TCP port 1337 and the 1 kHz state and command exchange over UDP, in robot
//! server version 5 (the Panda's, libfranka 0.9) or 10 (libfranka 0.18 and newer) as the
//! client's `Connect` asks. Pure session logic in [`session`], sockets in [`server`].

pub mod client;
pub mod faults;
pub mod server;
pub mod session;

pub use client::FciClient;
pub use faults::LinkFaults;
pub use server::{FciServer, FciStats};
pub use session::{FciSession, Handled, PANDA_FCI_URDF};
