//! The walk over real files: a recording the project wrote passes whole, a cut one stops at
//! its cut record, and the records the fuzzer found (a string of 4 GiB in a header, a chunk
//! whose records ask for 52 GiB) stop it before the mcap crate would allocate for them.

use std::path::Path;
use twin_mcap::{bounded, Stop};

fn repo(path: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(path),
    )
    .expect(path)
}

fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut r = vec![opcode];
    r.extend_from_slice(&(body.len() as u64).to_le_bytes());
    r.extend_from_slice(body);
    r
}

#[test]
fn a_whole_recording_passes_whole_and_a_cut_one_stops_at_its_cut() {
    let whole = repo("tests/fuzz/corpus/recording/run-20.mcap");
    let b = bounded(&whole);
    assert_eq!(b.bytes.len(), whole.len());
    assert_eq!(b.stopped, None);
    let cut = &whole[..whole.len() / 2];
    let b = bounded(cut);
    let Some(Stop::Cut { at }) = b.stopped else {
        panic!("{:?}", b.stopped);
    };
    assert_eq!(b.bytes.len(), at);
    assert!(at > 8 && at <= cut.len());
    // what it keeps is whole records: the mcap crate reads every one of them
    let mut n = 0;
    let opts = mcap::read::Options::IgnoreEndMagic.into();
    for m in mcap::MessageStream::new_with_options(b.bytes, opts).unwrap() {
        m.expect("a whole record");
        n += 1;
    }
    assert!(n > 0);
}

#[test]
fn a_header_declaring_a_4_gib_string_stops_the_walk_at_its_record() {
    let mut file = mcap::MAGIC.to_vec();
    let mut body = 0xffff_fffbu32.to_le_bytes().to_vec();
    body.extend_from_slice(b"ros2");
    file.extend(record(0x01, &body));
    let b = bounded(&file);
    assert_eq!(b.bytes.len(), 8);
    assert!(
        matches!(
            b.stopped,
            Some(Stop::Bad {
                at: 8,
                opcode: 1,
                in_chunk: false,
                ..
            })
        ),
        "{:?}",
        b.stopped
    );
    // and a Channel's metadata map whose entry runs past the map
    let mut file = mcap::MAGIC.to_vec();
    let mut ch = vec![1, 0, 0, 0];
    for s in [&b"/t"[..], b"cdr"] {
        ch.extend_from_slice(&(s.len() as u32).to_le_bytes());
        ch.extend_from_slice(s);
    }
    ch.extend_from_slice(&8u32.to_le_bytes());
    ch.extend_from_slice(&1000u32.to_le_bytes());
    ch.extend_from_slice(b"abcd");
    file.extend(record(0x04, &ch));
    assert!(matches!(
        bounded(&file).stopped,
        Some(Stop::Bad { opcode: 4, .. })
    ));
}

#[test]
fn the_fuzzers_findings_stop_the_walk_where_the_mcap_crate_would_have_allocated() {
    for (path, chunk) in [
        (
            "tests/fuzz/regressions/recording/crash-b2c204f7175fc332f118e27ae879210cabb7a878",
            true,
        ),
        (
            "tests/fuzz/regressions/suit_mcap/oom-7b0edf7823b8814c03e3bb92dc7584cfed3dae49",
            false,
        ),
    ] {
        let bytes = repo(path);
        let b = bounded(&bytes);
        let Some(Stop::Bad { in_chunk, .. }) = b.stopped else {
            panic!("{path}: {:?}", b.stopped);
        };
        assert_eq!(in_chunk, chunk, "{path}: {:?}", b.stopped);
        assert!(b.bytes.len() < bytes.len());
        println!("{path}: {}", b.stopped.unwrap());
    }
}

#[test]
fn a_chunk_larger_than_the_bound_is_refused_before_decompressing() {
    let mut body = vec![0u8; 16];
    body.extend_from_slice(&(twin_mcap::MAX_CHUNK_BYTES + 1).to_le_bytes());
    body.extend_from_slice(&0u32.to_le_bytes());
    body.extend_from_slice(&0u32.to_le_bytes()); // no compression
    body.extend_from_slice(&0u64.to_le_bytes()); // no records
    let mut file = mcap::MAGIC.to_vec();
    file.extend(record(0x06, &body));
    assert!(matches!(
        bounded(&file).stopped,
        Some(Stop::Bad {
            opcode: 6,
            in_chunk: false,
            ..
        })
    ));
}
