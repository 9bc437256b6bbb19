//! Source timestamps.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

/// A source timestamp: seconds and nanoseconds since the Unix epoch (ROS 2's
/// `builtin_interfaces/Time`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Serialize, Deserialize)]
pub struct Stamp {
    pub sec: i32,
    pub nanosec: u32,
}

impl Stamp {
    /// The wall clock now.
    pub fn now() -> Self {
        Self::from_system(SystemTime::now())
    }

    /// A stamp `t` seconds after the epoch of a clock that starts at zero: the twin's own
    /// time, which lockstep runs and the ideal runner stamp their messages with, so that a
    /// run's message stream is the same every time (0 for a negative or non-finite `t`).
    pub fn from_clock_s(t: f64) -> Self {
        let d = Duration::try_from_secs_f64(t).unwrap_or_default();
        Stamp {
            sec: d.as_secs().min(i32::MAX as u64) as i32,
            nanosec: d.subsec_nanos(),
        }
    }

    /// From a system time (saturating before the epoch and after 2038).
    pub fn from_system(t: SystemTime) -> Self {
        let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
        Stamp {
            sec: d.as_secs().min(i32::MAX as u64) as i32,
            nanosec: d.subsec_nanos(),
        }
    }

    /// Nanoseconds since the epoch (0 before it), as MCAP and rmw_zenoh count time.
    pub fn as_nanos(&self) -> u64 {
        self.sec.max(0) as u64 * 1_000_000_000 + self.nanosec as u64
    }

    /// Seconds since the epoch.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// How old this stamp is by the local clock (zero if it is in the future).
    pub fn age(&self) -> Duration {
        let now = Stamp::now().as_secs_f64();
        Duration::from_secs_f64((now - self.as_secs_f64()).max(0.0))
    }
}
