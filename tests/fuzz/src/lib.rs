//! The fuzz targets' bodies: every decoder that takes outside bytes, each with the property it
//! must keep beyond not panicking. The `cargo fuzz` targets in `fuzz_targets/` call one each;
//! the workspace's `tests/tests/fuzz_regressions.rs` includes this file and runs every saved
//! crash and the seed corpus through the same bodies on the stable toolchain.

use std::io::Cursor;

use twin_protocol::{
    decode, encode, parse_schema, AnyMessage, BodyCapsules, Diagnostics, JointVelocityCommand,
    Message, Obstacles, OperatorWrench, RecoveryReply, RobotState, ScenarioReply, Wrench,
};

/// A target's body: one input.
pub type Body = fn(&[u8]);

/// The targets, by name (each `fuzz_targets/NAME.rs` and each folder of the corpus).
pub const TARGETS: [(&str, Body); 9] = [
    ("contract", contract),
    ("recording", recording),
    ("suit_mcap", suit_mcap),
    ("bvh", bvh),
    ("mvnx", mvnx),
    ("scenario", scenario),
    ("fci_tcp", fci_tcp),
    ("fci_udp", fci_udp),
    ("mvn", mvn),
];

/// Decodes as `M`; what decodes must encode to bytes that decode to the same encoding.
fn round_trip<M: Message>(bytes: &[u8]) {
    let Ok(m) = decode::<M>(None, bytes) else {
        return;
    };
    let mut first = Vec::new();
    encode(&m, &mut first);
    let again: M = decode(None, &first).expect("an encoded message decodes");
    let mut second = Vec::new();
    encode(&again, &mut second);
    assert_eq!(first, second, "{} does not round-trip", M::TYPE);
}

/// The message contract: the first byte picks the message type (and whether the schema
/// string names it right), the rest is the sample's payload.
pub fn contract(data: &[u8]) {
    let Some((&pick, bytes)) = data.split_first() else {
        return;
    };
    match pick % 9 {
        0 => round_trip::<RobotState>(bytes),
        1 => round_trip::<JointVelocityCommand>(bytes),
        2 => round_trip::<Wrench>(bytes),
        3 => round_trip::<Diagnostics>(bytes),
        4 => round_trip::<Obstacles>(bytes),
        5 => round_trip::<BodyCapsules>(bytes),
        6 => round_trip::<OperatorWrench>(bytes),
        7 => round_trip::<RecoveryReply>(bytes),
        _ => round_trip::<ScenarioReply>(bytes),
    }
    // the encoding string as a peer sends it, whatever it says
    if let Ok(text) = std::str::from_utf8(bytes) {
        if let Some((schema, payload)) = text.split_once('\n') {
            let _ = parse_schema(schema);
            let _ = AnyMessage::decode(schema, payload.as_bytes());
        }
    }
}

/// A project recording (MCAP) as `twin replay`, `twin plot` and `--repair` read it: every
/// message decoded, the metadata read, and a repair of it that reads back to its end.
pub fn recording(data: &[u8]) {
    let _ = bridges::record::read_all(data);
    let _ = bridges::record::read_metadata(data);
    let mut out = Cursor::new(Vec::new());
    if bridges::repair::repair_bytes(data, &mut out).is_ok() {
        let (_, cut) = bridges::record::read_all(out.get_ref()).expect("a repaired file reads");
        assert!(cut.is_none(), "a repaired file is cut: {cut:?}");
    }
}

/// A suit recording (MCAP) as the human tracker replays it.
pub fn suit_mcap(data: &[u8]) {
    if let Ok(r) = human_tracker::suit_file::read(data, "fuzz") {
        check_recording(&r);
    }
}

/// A BVH capture, parsed and imported as a suit recording.
pub fn bvh(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(bvh) = human_tracker::Bvh::from_str(text, "fuzz") else {
        return;
    };
    if let Ok((r, _)) =
        human_tracker::import_bvh(&bvh, "fuzz", &human_tracker::ImportOptions::default())
    {
        check_recording(&r);
    }
}

/// An Xsens MVNX export.
pub fn mvnx(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(r) = human_tracker::mvnx::read_str(text, "fuzz") {
            check_recording(&r);
        }
    }
}

/// What the tracker publishes from a recording that loaded is finite: the capsules of its
/// first and last frames, at the origin.
fn check_recording(r: &human_tracker::SuitRecording) {
    let mut out = [human_tracker::SegmentCapsule::default(); 17];
    let placement = nalgebra::Isometry3::identity();
    for i in [0, r.frames.len().saturating_sub(1)] {
        if i >= r.frames.len() {
            continue;
        }
        r.capsules_into(i, &placement, &mut out);
        for c in &out {
            assert!(
                c.a.iter().chain(c.b.iter()).all(|v| v.is_finite()) && c.radius.is_finite(),
                "a loaded recording gave a capsule that is not finite: {c:?}"
            );
        }
    }
    assert!(r.duration_s().is_finite(), "duration {}", r.duration_s());
}

/// A scenario file (and a payload identification's compensation file): what loads gives
/// finite task twists over its first seconds.
pub fn scenario(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = twin_world::Scenario::from_toml_str(text, "fuzz") {
        for t in [0.0, 0.25, 1.0, 10.0] {
            let w = s.twist_at(t);
            assert!(w.iter().all(|v| v.is_finite()), "twist at {t}: {w:?}");
        }
    }
    let _ = twin_world::CompensationSpec::from_toml_str(text, "fuzz");
}

/// libfranka's TCP messages as the FCI server frames them: a header, its payload, the
/// request for the version the first byte picks; and a response a client would read.
pub fn fci_tcp(data: &[u8]) {
    use franka_fci::{Command, CommandHeader, Request, Version, HEADER_SIZE};
    let Some((&pick, mut rest)) = data.split_first() else {
        return;
    };
    let version = if pick & 1 == 0 {
        Version::V5
    } else {
        Version::V10
    };
    let whole = rest;
    while rest.len() >= HEADER_SIZE {
        let Ok(header) = CommandHeader::decode(&rest[..HEADER_SIZE]) else {
            break;
        };
        let len = header.payload_len();
        let Some(payload) = rest.get(HEADER_SIZE..HEADER_SIZE + len) else {
            break;
        };
        let _ = Request::decode(version, &header, payload);
        rest = &rest[HEADER_SIZE + len..];
    }
    if let Ok(command) = Command::from_code(version, u32::from(pick >> 1)) {
        let _ = franka_fci::service::Response::decode(version, command, whole);
    }
}

/// libfranka's UDP packets: a robot command (what the server reads) and a robot state (what
/// a client reads), in the version the first byte picks.
pub fn fci_udp(data: &[u8]) {
    use franka_fci::{RobotCommand, RobotState, Version};
    let Some((&pick, rest)) = data.split_first() else {
        return;
    };
    let version = if pick & 1 == 0 {
        Version::V5
    } else {
        Version::V10
    };
    let _ = RobotCommand::decode(version, rest);
    let _ = RobotState::decode(version, rest);
}

/// Xsens MVN's network stream: the input cut into datagrams (each a 2-byte length and its
/// bytes) through the live source, as a socket delivers them; every frame it gives is finite,
/// and a whole datagram decodes or is refused, never half read.
pub fn mvn(data: &[u8]) {
    use human_tracker::mvn::{LiveSource, MvnSource, SourceConfig};
    let _ = human_tracker::mvn::decode::Datagram::decode(data);
    let Ok(mut src) = MvnSource::new(SourceConfig {
        characters: None,
        capacity: 4,
        placement: nalgebra::Isometry3::identity(),
        anchor_start: false,
        height_m: 1.75,
    }) else {
        return;
    };
    let mut frames = Vec::new();
    let mut rest = data;
    while rest.len() >= 2 {
        let n = usize::from(u16::from_be_bytes([rest[0], rest[1]])).min(rest.len() - 2);
        src.datagram(&rest[2..2 + n], 0.0, &mut frames);
        rest = &rest[2 + n..];
    }
    for f in &frames {
        for c in &f.capsules {
            assert!(c.a.iter().chain(c.b.iter()).all(|x| x.is_finite()) && c.radius.is_finite());
        }
    }
    let c = src.counters();
    assert!(c.samples_applied <= c.datagrams);
}
