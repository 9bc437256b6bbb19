//! What a live tracker did with its stream (`human/live/status`, once a second): the live
//! source's counters, so that a lab sees on the bus what its suit's network delivered.

use serde::{Deserialize, Serialize};

use crate::cdr::{Reader, Writer};
use crate::error::DecodeError;
use crate::messages::{read_header, write_header};
use crate::{Message, Stamp};

/// A live tracker's counters (datagrams and samples since it started).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiveStatus {
    pub seq: u64,
    pub stamp: Stamp,
    /// The stream, e.g. `mvn udp/0.0.0.0:9763`.
    pub source: String,
    pub datagrams: u64,
    pub samples_applied: u64,
    /// Holes in the sender's sample counter (a sender may also skip samples).
    pub samples_lost: u64,
    /// Dropped: older than the newest applied (never published after it), or seen already.
    pub out_of_order: u64,
    pub duplicates: u64,
    /// A sender that started again (its counter far back).
    pub restarts: u64,
    /// Malformed datagrams refused (by reason in the tracker's own report).
    pub refused: u64,
    /// Split samples dropped whole for a missing fragment.
    pub incomplete: u64,
    /// Datagrams of characters not followed, and beyond the people capacity.
    pub foreign: u64,
    pub over_capacity: u64,
    /// Pose datagrams of props and tracked objects, never taken for a body.
    pub props_ignored: u64,
    /// People followed, and of them silent past the stale time.
    pub characters: u32,
    pub stale: u32,
    /// Receive to publish (us).
    pub latency_p50_us: f64,
    pub latency_p99_us: f64,
    pub latency_max_us: f64,
}

impl Message for LiveStatus {
    const TYPE: &'static str = "twin.LiveStatus";
    const VERSION: u16 = 1;
    const ROS2_PREFIX: Option<&'static str> = None;

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, "");
        w.u64(self.seq);
        w.str(&self.source);
        for v in [
            self.datagrams,
            self.samples_applied,
            self.samples_lost,
            self.out_of_order,
            self.duplicates,
            self.restarts,
            self.refused,
            self.incomplete,
            self.foreign,
            self.over_capacity,
            self.props_ignored,
        ] {
            w.u64(v);
        }
        w.u32(self.characters);
        w.u32(self.stale);
        w.f64(self.latency_p50_us);
        w.f64(self.latency_p99_us);
        w.f64(self.latency_max_us);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let stamp = read_header(r)?;
        let seq = r.u64()?;
        let source = r.str()?.to_string();
        let mut c = [0u64; 11];
        for v in &mut c {
            *v = r.u64()?;
        }
        Ok(LiveStatus {
            seq,
            stamp,
            source,
            datagrams: c[0],
            samples_applied: c[1],
            samples_lost: c[2],
            out_of_order: c[3],
            duplicates: c[4],
            restarts: c[5],
            refused: c[6],
            incomplete: c[7],
            foreign: c[8],
            over_capacity: c[9],
            props_ignored: c[10],
            characters: r.u32()?,
            stale: r.u32()?,
            latency_p50_us: r.f64()?,
            latency_p99_us: r.f64()?,
            latency_max_us: r.f64()?,
        })
    }
}
