//! Split samples joined: a sample sent in several datagrams (datagram counters 0x00, 0x01, ...,
//! the last with bit 0x80) is its fragments' payloads in order, its items their sum. A sample
//! whose fragments do not all come, in order, is dropped whole: it is never half applied.

use super::decode::Header;
use super::{MessageType, Refusal, HEADER_LEN};

/// The most bytes held for samples not yet whole (a split glove pose is a few kB).
pub const MAX_PENDING_BYTES: usize = 1 << 20;

/// What a datagram gave.
#[derive(Debug, PartialEq, Eq)]
pub enum Assembled<'a> {
    /// A whole sample: the datagram itself, or its fragments joined into one (header first).
    Whole(&'a [u8]),
    /// A fragment kept until its sample is whole.
    Waiting,
}

#[derive(Debug)]
struct Pending {
    character: u8,
    kind: MessageType,
    sample: u32,
    next: u8,
    items: usize,
    /// The first fragment's header, then the payloads so far.
    bytes: Vec<u8>,
}

/// Joins split samples, one pending per character and type.
#[derive(Debug, Default)]
pub struct Reassembler {
    pending: Vec<Pending>,
    joined: Vec<u8>,
    /// Samples dropped whole for a missing or misplaced fragment.
    pub incomplete: u64,
}

impl Reassembler {
    pub fn new() -> Self {
        Self::default()
    }

    /// A datagram (its header decoded): the whole sample it completes, if any; a fragment that
    /// cannot belong to a whole sample is refused (its sample dropped, counted).
    pub fn push<'a>(
        &'a mut self,
        h: &Header,
        datagram: &'a [u8],
    ) -> Result<Assembled<'a>, Refusal> {
        if h.fragment == 0 && h.last {
            return Ok(Assembled::Whole(datagram));
        }
        let payload = &datagram[HEADER_LEN..];
        let at = self
            .pending
            .iter()
            .position(|p| p.character == h.character && p.kind == h.kind);
        if h.fragment == 0 {
            // a new sample of this character and type: an unfinished one before it is lost
            if let Some(i) = at {
                self.pending.swap_remove(i);
                self.incomplete += 1;
            }
            if self.held() + datagram.len() > MAX_PENDING_BYTES {
                self.incomplete += 1;
                return Err(Refusal::Fragment);
            }
            self.pending.push(Pending {
                character: h.character,
                kind: h.kind,
                sample: h.sample,
                next: 1,
                items: usize::from(h.items),
                bytes: datagram.to_vec(),
            });
            return Ok(Assembled::Waiting);
        }
        let Some(i) = at else {
            // a fragment whose first never came (or was dropped)
            return Err(Refusal::Fragment);
        };
        let held = self.held();
        let p = &mut self.pending[i];
        if p.sample != h.sample || p.next != h.fragment || held + payload.len() > MAX_PENDING_BYTES
        {
            self.pending.swap_remove(i);
            self.incomplete += 1;
            return Err(Refusal::Fragment);
        }
        p.bytes.extend_from_slice(payload);
        p.items += usize::from(h.items);
        p.next += 1;
        if !h.last {
            return Ok(Assembled::Waiting);
        }
        let p = self.pending.swap_remove(i);
        let size = p.bytes.len() - HEADER_LEN;
        let (Ok(size), Ok(items)) = (u16::try_from(size), u8::try_from(p.items)) else {
            self.incomplete += 1;
            return Err(Refusal::Oversized);
        };
        self.joined.clear();
        self.joined.extend_from_slice(&p.bytes);
        self.joined[10] = 0x80;
        self.joined[11] = items;
        self.joined[22..24].copy_from_slice(&size.to_be_bytes());
        Ok(Assembled::Whole(&self.joined))
    }

    /// The sample the last [`Assembled::Whole`] of joined fragments holds, taken out to read
    /// while the reassembler goes on ([`Reassembler::give_back`] returns its buffer).
    pub fn take_joined(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.joined)
    }

    /// The buffer [`Reassembler::take_joined`] took, for the next joined sample.
    pub fn give_back(&mut self, buf: Vec<u8>) {
        self.joined = buf;
    }

    fn held(&self) -> usize {
        self.pending.iter().map(|p| p.bytes.len()).sum()
    }
}
