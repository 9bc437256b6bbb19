//! Where a message came from: every publisher of the contract numbers what it puts, and the
//! number travels beside the message (a zenoh attachment, not the payload), so that a subscriber
//! tells a message lost on the way (a hole in one publisher's count) from one nobody sent (a
//! hole in the sequence numbers of a reply, such as a command for a state no controller
//! answered). The payload, and so a recording's bytes, do not depend on it.

/// A publisher's id and the count of the message among its puts (0 for the first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Origin {
    pub publisher: u64,
    pub count: u64,
}

impl Origin {
    /// The attachment's length: the id and the count, little endian.
    pub const LEN: usize = 16;

    /// The attachment's bytes.
    pub fn to_bytes(self) -> [u8; Self::LEN] {
        let mut b = [0u8; Self::LEN];
        b[..8].copy_from_slice(&self.publisher.to_le_bytes());
        b[8..].copy_from_slice(&self.count.to_le_bytes());
        b
    }

    /// An attachment's origin; `None` for any other attachment (another middleware's, a
    /// client of its own that attaches nothing or something else).
    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        let b: &[u8; Self::LEN] = b.try_into().ok()?;
        Some(Origin {
            publisher: u64::from_le_bytes(b[..8].try_into().ok()?),
            count: u64::from_le_bytes(b[8..].try_into().ok()?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_origin_reads_back_and_other_attachments_are_none() {
        let o = Origin {
            publisher: 0x0123_4567_89ab_cdef,
            count: 42,
        };
        assert_eq!(Origin::from_bytes(&o.to_bytes()), Some(o));
        assert_eq!(Origin::from_bytes(&[0u8; 15]), None);
        assert_eq!(Origin::from_bytes(&[0u8; 33]), None);
    }
}
