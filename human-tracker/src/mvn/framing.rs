//! MVN's TCP streaming: the same messages back to back on one connection, framed by the
//! magic and the header's payload size alone (so a sender from MVN 2018 on).

use super::{HEADER_LEN, MAX_DATAGRAM};

/// The bytes of a connection cut into messages.
#[derive(Debug, Default)]
pub struct TcpFramer {
    buf: Vec<u8>,
    /// Bytes skipped looking for a message's start (garbage, or a sender without sizes).
    pub skipped: u64,
}

impl TcpFramer {
    /// Appends what the connection delivered.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next whole message, if one is buffered.
    pub fn next_message(&mut self) -> Option<Vec<u8>> {
        loop {
            let start = self.buf.windows(4).position(|w| w == b"MXTP");
            let start = match start {
                Some(s) => s,
                None => {
                    // keep the last three bytes: the magic may be cut between reads
                    let keep = self.buf.len().min(3);
                    self.skipped += (self.buf.len() - keep) as u64;
                    self.buf.drain(..self.buf.len() - keep);
                    return None;
                }
            };
            if start > 0 {
                self.skipped += start as u64;
                self.buf.drain(..start);
            }
            if self.buf.len() < HEADER_LEN {
                return None;
            }
            let size = usize::from(u16::from_be_bytes([self.buf[22], self.buf[23]]));
            if size == 0 || HEADER_LEN + size > MAX_DATAGRAM {
                // no size to frame by: past this magic to the next
                self.skipped += 4;
                self.buf.drain(..4);
                continue;
            }
            if self.buf.len() < HEADER_LEN + size {
                return None;
            }
            return Some(self.buf.drain(..HEADER_LEN + size).collect());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_cut_at_their_sizes_across_reads_and_past_garbage() {
        let mut m = b"MXTP02".to_vec();
        m.extend_from_slice(&[0; 16]);
        m.extend_from_slice(&4u16.to_be_bytes());
        m.extend_from_slice(&[1, 2, 3, 4]);
        let mut stream = b"junk".to_vec();
        stream.extend_from_slice(&m);
        stream.extend_from_slice(&m);
        let mut f = TcpFramer::default();
        let mut got = Vec::new();
        for chunk in stream.chunks(7) {
            f.push(chunk);
            while let Some(x) = f.next_message() {
                got.push(x);
            }
        }
        assert_eq!(got, [m.clone(), m]);
        assert_eq!(f.skipped, 4);
    }
}
