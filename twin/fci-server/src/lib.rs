//! The twin as a robot libfranka connects to (Franka Control Interface): the command
//! connection on TCP port 1337 and the 1 kHz state and command exchange over UDP, in robot
//! server version 5 (the Panda's, libfranka 0.9) or 10 (libfranka 0.18 and newer) as the
//! client's `Connect` asks. Pure session logic in [`session`], sockets in [`server`], faults
//! injected on the link in [`faults`], and (re-exported from `franka-fci`) a Rust client
//! ([`client`]) for what libfranka's clients cannot be made to send. It drives the pure twin core (`twin-sim`) and knows nothing
//! of zenoh.

pub mod faults;
pub mod model_library;
pub mod server;
pub mod session;

pub use faults::LinkFaults;
/// The FCI client moved next to the wire types (`franka_fci::client`); kept here for the
/// server's tests and benchmarks.
pub use franka_fci::{client, FciClient};
pub use server::{FciServer, FciStats};
pub use session::{FciSession, Handled, PANDA_FCI_URDF};

/// A loopback address whose port 1337 (libfranka's, which its clients cannot change) is free:
/// every 127.x.y.z is loopback on Linux, so several twins, tests or checks run side by side.
/// Each call starts its search elsewhere (the process id and a counter), so parallel callers
/// rarely try the same address.
pub fn free_loopback_address() -> std::io::Result<std::net::SocketAddr> {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let first = NEXT.fetch_add(97, std::sync::atomic::Ordering::Relaxed);
    let pid = std::process::id();
    for k in first..first + 4096 {
        let n = pid.wrapping_mul(31).wrapping_add(k.wrapping_mul(7919)) % 50_000;
        let ip = std::net::Ipv4Addr::new(127, (10 + n / 250 % 200) as u8, (n % 250 + 1) as u8, 2);
        let a = std::net::SocketAddr::new(ip.into(), franka_fci::COMMAND_PORT);
        if std::net::TcpListener::bind(a).is_ok() {
            return Ok(a);
        }
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::AddrNotAvailable,
        "no loopback address with a free port 1337 (is the loopback interface up?)",
    ))
}

/// The guard of `m`, poisoned or not: a panicked peer thread leaves the server's state whole
/// (every update under the lock is a plain assignment).
pub(crate) fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}
