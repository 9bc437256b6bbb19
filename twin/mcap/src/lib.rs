//! MCAP files from outside, read safely. The mcap crate (0.26) allocates what a record declares
//! before it reads it: a string's u32 length (`reserve_exact` of up to 4 GiB for a record of a
//! few bytes) and, in its message stream, a chunk's records without a bound (found by fuzzing:
//! a 36 KB file asked for 52 GiB, which aborts the process). [`bounded`] walks a file's records
//! itself, inside chunks too, checks every length each record declares against the bytes it
//! has, and gives the longest prefix of whole, sane records: the readers then read that prefix
//! with the mcap crate, and say why the rest was left.
//!
//! Pure: no I/O; it decompresses each chunk once, with the mcap crate's own decompressors,
//! bounded by [`MAX_CHUNK_BYTES`].

use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// The largest uncompressed chunk accepted (bytes): far above any recorder's (the mcap crate
/// writes chunks of about 768 KiB, ROS 2 bags of a few MiB), far below what would exhaust a
/// robot PC's memory.
pub const MAX_CHUNK_BYTES: u64 = 512 << 20;

/// The file's sane part and why it ends before the file does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bounded<'a> {
    /// The magic and the whole, sane records that follow it (the whole file when it is sane).
    pub bytes: &'a [u8],
    /// Why the records after `bytes` were left (`None`: every byte was read).
    pub stopped: Option<Stop>,
}

/// Why a walk stopped before the end of the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Fewer than 8 bytes, or no MCAP magic at the start.
    NotMcap,
    /// The file ends inside the record that starts at `at` (a recording cut short).
    Cut { at: usize },
    /// The record at `at` (inside the chunk starting there, when `in_chunk`) declares more than
    /// it has: `what`.
    Bad {
        at: usize,
        opcode: u8,
        in_chunk: bool,
        what: &'static str,
    },
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::NotMcap => write!(f, "not an MCAP file (no magic)"),
            Stop::Cut { at } => write!(f, "the file ends inside the record at byte {at}"),
            Stop::Bad {
                at,
                opcode,
                in_chunk,
                what,
            } => write!(
                f,
                "{} record 0x{opcode:02x} at byte {at}: {what}",
                if *in_chunk { "a chunk's" } else { "the" }
            ),
        }
    }
}

/// The fields of a record body, in order.
#[derive(Clone, Copy)]
enum Field {
    Fixed(usize),
    /// u32 length and that many bytes (a string, or a map or array's bytes).
    Len32,
    /// u64 length and that many bytes.
    Len64,
    /// Everything left (a message's data).
    Rest,
}

use Field::*;

/// The layout of each record type of the MCAP specification (opcodes 0x01-0x0f); `None` for an
/// opcode it does not define (skipped by readers, so only its length is checked).
fn layout(opcode: u8) -> Option<&'static [Field]> {
    Some(match opcode {
        0x01 => &[Len32, Len32],                  // Header: profile, library
        0x02 => &[Fixed(20)],                     // Footer
        0x03 => &[Fixed(2), Len32, Len32, Len32], // Schema: id, name, encoding, data
        0x04 => &[Fixed(4), Len32, Len32, Len32], // Channel: ids, topic, encoding, metadata
        0x05 => &[Fixed(22), Rest],               // Message
        0x06 => &[Fixed(28), Len32, Len64],       // Chunk: times, size, crc; compression, records
        0x07 => &[Fixed(2), Len32],               // MessageIndex
        0x08 => &[Fixed(32), Len32, Fixed(8), Len32, Fixed(16)], // ChunkIndex
        0x09 => &[Fixed(16), Len32, Len32, Len64, Fixed(4)], // Attachment
        0x0a => &[Fixed(40), Len32, Len32],       // AttachmentIndex
        0x0b => &[Fixed(42), Len32],              // Statistics
        0x0c => &[Len32, Len32],                  // Metadata: name, map
        0x0d => &[Fixed(16), Len32],              // MetadataIndex
        0x0e => &[Fixed(17)],                     // SummaryOffset
        0x0f => &[Fixed(4)],                      // DataEnd
        _ => return None,
    })
}

/// Checks that `body` holds every field its layout declares, and inside the maps and arrays
/// of strings (Channel's and Metadata's maps) every entry's own length.
fn check_fields(opcode: u8, body: &[u8]) -> Result<(), &'static str> {
    let Some(fields) = layout(opcode) else {
        return Ok(());
    };
    let mut at = 0usize;
    for (k, f) in fields.iter().enumerate() {
        let rest = &body[at.min(body.len())..];
        let (take, inner) = match *f {
            Fixed(n) => (n, None),
            Len32 => {
                let n = rest.get(..4).ok_or("a length runs past the record")?;
                let n = u32::from_le_bytes(n.try_into().expect("4 bytes")) as usize;
                (4 + n, Some((4, n)))
            }
            Len64 => {
                let n = rest.get(..8).ok_or("a length runs past the record")?;
                let n = u64::from_le_bytes(n.try_into().expect("8 bytes"));
                let n = usize::try_from(n).map_err(|_| "a length beyond memory")?;
                (n.checked_add(8).ok_or("a length beyond memory")?, None)
            }
            Rest => (rest.len(), None),
        };
        if take > rest.len() {
            return Err(match f {
                Fixed(_) => "the record is shorter than its fields",
                _ => "a field declares more bytes than the record has",
            });
        }
        // string-to-string maps: Channel's metadata (its 4th field), Metadata's map (its 2nd)
        let map = matches!((opcode, k), (0x04, 3) | (0x0c, 1));
        if let (true, Some((start, n))) = (map, inner) {
            check_string_map(&rest[start..start + n])?;
        }
        at += take;
    }
    if opcode == 0x06 {
        let size = u64::from_le_bytes(body[16..24].try_into().expect("8 bytes"));
        if size > MAX_CHUNK_BYTES {
            return Err("a chunk larger than MAX_CHUNK_BYTES uncompressed");
        }
    }
    Ok(())
}

/// Every key and value of a string map fits in the map's bytes.
fn check_string_map(mut map: &[u8]) -> Result<(), &'static str> {
    while !map.is_empty() {
        let n = map.get(..4).ok_or("a map entry runs past the map")?;
        let n = u32::from_le_bytes(n.try_into().expect("4 bytes")) as usize;
        map = map
            .get(4 + n..)
            .ok_or("a map entry declares more bytes than the map has")?;
    }
    Ok(())
}

/// Every record inside the chunk record `record` (opcode, length and body), decompressed.
/// No record inside may be longer than the chunk's declared uncompressed size (at most
/// [`MAX_CHUNK_BYTES`], checked with its fields).
fn check_chunk(record: &[u8]) -> Result<(), (u8, &'static str)> {
    let size = u64::from_le_bytes(record[9 + 16..9 + 24].try_into().expect("8 bytes"));
    let limit = usize::try_from(size.min(MAX_CHUNK_BYTES)).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_record_length_limit(limit),
    );
    let mut input = record;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(input.len());
                reader.insert(n).copy_from_slice(&input[..n]);
                reader.notify_read(n);
                input = &input[n..];
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                check_fields(opcode, data).map_err(|what| (opcode, what))?
            }
            Err(_) => return Err((0x06, "its records do not decompress or do not fit it")),
        }
    }
    Ok(())
}

/// The longest prefix of `bytes` (an MCAP file, its end magic optional) made of the magic and
/// whole records that declare no more than they hold, chunks' records included.
pub fn bounded(bytes: &[u8]) -> Bounded<'_> {
    if bytes.len() < 8 || &bytes[..8] != mcap::MAGIC {
        return Bounded {
            bytes: &bytes[..0],
            stopped: Some(Stop::NotMcap),
        };
    }
    let mut at = 8;
    let stop = |at: usize, stopped: Stop| Bounded {
        bytes: &bytes[..at],
        stopped: Some(stopped),
    };
    while at < bytes.len() {
        let rest = &bytes[at..];
        // the end magic closes the file
        if rest == mcap::MAGIC {
            return Bounded {
                bytes,
                stopped: None,
            };
        }
        let Some(head) = rest.get(..9) else {
            return stop(at, Stop::Cut { at });
        };
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let end = usize::try_from(len).ok().and_then(|n| n.checked_add(9));
        let Some(body) = end.and_then(|end| rest.get(9..end)) else {
            return stop(at, Stop::Cut { at });
        };
        let bad = |opcode, in_chunk, what| Stop::Bad {
            at,
            opcode,
            in_chunk,
            what,
        };
        if let Err(what) = check_fields(opcode, body) {
            return stop(at, bad(opcode, false, what));
        }
        if opcode == 0x06 {
            if let Err((op, what)) = check_chunk(&rest[..9 + body.len()]) {
                return stop(at, bad(op, true, what));
            }
        }
        at += 9 + body.len();
    }
    Bounded {
        bytes,
        stopped: None,
    }
}
