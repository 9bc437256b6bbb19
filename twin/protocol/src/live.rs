//! What a live tracker did with its stream (`human/live/status`, once a second): the live
//! source's counters, so that a lab sees on the bus what its suit's network delivered.

use serde::{Deserialize, Serialize};

message! {
    /// A live tracker's counters (datagrams and samples since it started).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct LiveStatus: "twin.LiveStatus" / 1, frame "";
    ros2 LIVE_STATUS = "twin_msgs/msg/LiveStatus",
        ": what a live tracker did with its stream, once a second";
    {
        seq: u64,
        /// The stream, e.g. `mvn udp/0.0.0.0:9763`.
        source: string,
        datagrams: u64,
        samples_applied: u64,
        /// Holes in the sender's sample counter (a sender may also skip samples).
        samples_lost: u64
            => "# holes in the sender's sample counter (a sender may also skip samples)\n",
        /// Dropped: older than the newest applied (never published after it), or seen already.
        out_of_order: u64,
        duplicates: u64,
        /// A sender that started again (its counter far back).
        restarts: u64,
        /// Malformed datagrams refused (by reason in the tracker's own report).
        refused: u64,
        /// Split samples dropped whole for a missing fragment.
        incomplete: u64,
        /// Datagrams of characters not followed, and beyond the people capacity.
        foreign: u64,
        over_capacity: u64,
        /// Pose datagrams of props and tracked objects, never taken for a body.
        props_ignored: u64,
        /// People followed, and of them silent past the stale time.
        characters: u32,
        stale: u32,
        /// Receive to publish (us).
        latency_p50_us: f64 => "# receive to publish, us\n",
        latency_p99_us: f64,
        latency_max_us: f64,
    }
}
