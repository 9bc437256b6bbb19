//! Xsens MVN's network stream, pure: what the sender writes, the live source reads into the
//! same capsules the offline replay gives (once the wire's single precision is applied), and
//! every fault a network or a sender makes is counted exactly, none half applied, none a panic.

use human_tracker::body::SegmentCapsule;
use human_tracker::mvn::decode::{Datagram, Header, Payload};
use human_tracker::mvn::stream::{Faults, StreamConfig, Streamer};
use human_tracker::mvn::{
    encode, LiveFrame, LiveSource, MessageType, MvnSource, Refusal, SourceConfig,
};
use human_tracker::recording::capsules_of;
use human_tracker::{suit_file, Placement, SuitRecording};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

fn shipped() -> SuitRecording {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    suit_file::read_file(format!("{root}/data/humans/test_mocapbank.suit.mcap")).unwrap()
}

fn placement() -> Placement {
    Placement {
        at: [1.1, -0.2, -0.75],
        yaw_deg: 160.0,
    }
}

fn source() -> MvnSource {
    MvnSource::new(SourceConfig {
        characters: None,
        capacity: 16,
        placement: placement().isometry(),
        anchor_start: false,
        height_m: 1.75,
    })
    .unwrap()
}

fn streamer(rate: f64, faults: Faults) -> Streamer {
    let mut cfg = StreamConfig::new("bystander");
    cfg.rate_hz = Some(rate);
    cfg.faults = faults;
    Streamer::new(shipped(), cfg).unwrap()
}

fn clean() -> Faults {
    Faults {
        split: 1,
        ..Faults::default()
    }
}

/// Streams `samples` samples of `s` into `src`; every frame out, in order.
fn run(s: &mut Streamer, src: &mut MvnSource, samples: u64) -> Vec<LiveFrame> {
    let (mut out, mut frames) = (Vec::new(), Vec::new());
    for _ in 0..samples {
        let t = s.next_sample(&mut out);
        for d in &out {
            src.datagram(d, t, &mut frames);
        }
    }
    s.flush(&mut out);
    for d in &out {
        src.datagram(d, 0.0, &mut frames);
    }
    frames
}

/// The recording as the wire carries it: every position and quaternion in single precision,
/// the body as the receiver sizes it from the scale message's T-pose origins.
fn as_on_the_wire(rec: &SuitRecording) -> SuitRecording {
    let mut r = rec.clone();
    let f32v = |v: &Vector3<f64>| v.map(|x| x as f32 as f64);
    for f in &mut r.frames {
        for p in &mut f.positions {
            *p = f32v(p);
        }
        for q in &mut f.orientations {
            *q = UnitQuaternion::from_quaternion(Quaternion::new(
                q.w as f32 as f64,
                q.i as f32 as f64,
                q.j as f32 as f64,
                q.k as f32 as f64,
            ));
        }
    }
    let origins = encode::t_pose_origins(&rec.body).map(|(_, o)| Vector3::from(o.map(f64::from)));
    r.body =
        human_tracker::mvnx::calibration_body(&[UnitQuaternion::identity(); 17], &origins).unwrap();
    r
}

fn expected(wire: &SuitRecording, frame: usize) -> [SegmentCapsule; 17] {
    let mut caps = [SegmentCapsule::default(); 17];
    capsules_of(
        &wire.body,
        &wire.frames[frame],
        &placement().isometry(),
        &mut caps,
    );
    caps
}

#[test]
fn a_23_segment_pose_is_760_bytes_and_reads_back_field_for_field() {
    let rec = shipped();
    let s = streamer(60.0, clean());
    let pose = s.segments_of_frame(3);
    let mut buf = Vec::new();
    encode::quaternion_pose(&mut buf, &encode::Stamp::body(1111, 41_672, 0), &pose);
    assert_eq!(buf.len(), 760);
    let d = Datagram::decode(&buf).unwrap();
    let h = d.header;
    assert_eq!(h.kind, MessageType::QuaternionPose);
    assert_eq!(
        (
            h.sample,
            h.fragment,
            h.last,
            h.items,
            h.time_ms,
            h.character
        ),
        (1111, 0, true, 23, 41_672, 0)
    );
    assert_eq!(
        (h.body_segments, h.props, h.fingers, h.payload_size),
        (23, 0, 0, 736)
    );
    let Payload::QuaternionPose(items) = d.payload else {
        panic!("a pose")
    };
    let back: Vec<_> = items.iter().collect();
    assert_eq!(back, pose);
    // the pelvis is the recording's, in single precision
    let p = rec.frames[3].positions[0];
    assert_eq!(back[0].position, [p.x as f32, p.y as f32, p.z as f32]);
}

#[test]
fn the_live_source_gives_the_offline_replays_capsules_bit_for_bit() {
    for rate in [240.0, 120.0, 60.0] {
        let mut s = streamer(rate, clean());
        let mut src = source();
        let frames = run(&mut s, &mut src, (rate * 10.0) as u64);
        let c = src.counters();
        assert_eq!(frames.len() as u64, (rate * 10.0) as u64, "{rate} Hz");
        assert_eq!(
            (c.samples_lost, c.out_of_order, c.refused_total()),
            (0, 0, 0)
        );
        assert!(src.sized_by_scale(0), "the body from the suit's own scale");
        assert_eq!(src.name(0), Some("bystander"));
        let wire = as_on_the_wire(s.recording());
        for (k, f) in frames.iter().enumerate() {
            assert_eq!(f.sample, k as u32);
            assert_eq!(
                f.capsules,
                expected(&wire, s.frame_of_sample(k as u64)),
                "{rate} Hz, sample {k}"
            );
        }
        // the suit's own kinematics give the fastest end point's speed: the frames' ends
        // differenced say the same, to the first order of the turn between two samples (the
        // sender differenced its samples; v + w x r against the chord)
        for w in frames[5..].windows(2) {
            let measured = w[1].measured_speed_m_s.expect("21 and 22 of the sample");
            let differenced = w[1]
                .capsules
                .iter()
                .zip(&w[0].capsules)
                .flat_map(|(a, b)| [(a.a - b.a).norm(), (a.b - b.b).norm()])
                .fold(0.0, f64::max)
                * rate;
            assert!(
                (measured - differenced).abs() < 0.1 * differenced + 0.02,
                "{rate} Hz: measured {measured} m/s, differenced {differenced} m/s"
            );
        }
    }
}

/// With the start anchored (`--at`), each person's first body stands where the replay node puts
/// a recording's start: the live capsules are the replay node's own, bit for bit.
#[test]
fn with_the_start_anchored_the_live_capsules_are_the_replay_nodes() {
    let mut s = streamer(120.0, clean());
    let mut src = MvnSource::new(SourceConfig {
        characters: None,
        capacity: 16,
        placement: placement().isometry(),
        anchor_start: true,
        height_m: 1.75,
    })
    .unwrap();
    let frames = run(&mut s, &mut src, 1200);
    let wire = as_on_the_wire(s.recording());
    let mut replay = human_tracker::Replay::new(wire, &placement(), true).unwrap();
    let mut msg = human_tracker::Replay::message("p");
    for (k, f) in frames.iter().enumerate() {
        let due = human_tracker::replay::Due {
            frame: s.frame_of_sample(k as u64),
            recording_time_s: 0.0,
            lap: 0,
            next_time_s: 0.0,
        };
        replay.body_into(&due, &mut msg);
        let live: Vec<twin_types::BodyCapsule> = f.capsules.iter().map(Into::into).collect();
        assert_eq!(live, msg.capsules, "sample {k}");
    }
}

#[test]
fn five_percent_loss_is_counted_sample_for_sample() {
    let faults = Faults {
        loss: 0.05,
        pose_only: true,
        ..clean()
    };
    let mut s = streamer(240.0, faults);
    let mut src = source();
    let mut frames = run(&mut s, &mut src, 2399);
    // the last sample clean: a hole is seen only when a later sample comes
    s.set_faults(clean());
    frames.extend(run(&mut s, &mut src, 1));
    let lost = s.injected.poses_lost;
    assert!(lost > 60 && lost < 180, "{lost}");
    let c = src.counters();
    assert_eq!(c.samples_lost, lost);
    assert_eq!(c.samples_applied, 2400 - lost);
    assert_eq!(frames.len() as u64, 2400 - lost);
}

#[test]
fn reordered_and_duplicated_samples_are_dropped_never_published_after_a_newer() {
    let faults = Faults {
        reorder: 0.05,
        duplicate: 0.05,
        pose_only: true,
        ..clean()
    };
    let mut cfg = StreamConfig::new("p");
    cfg.rate_hz = Some(240.0);
    cfg.faults = faults;
    cfg.types = vec![MessageType::QuaternionPose];
    let mut s = Streamer::new(shipped(), cfg).unwrap();
    let mut src = source();
    let frames = run(&mut s, &mut src, 2400);
    let (i, c) = (s.injected, src.counters());
    assert!(i.reordered > 50 && i.duplicated > 50, "{i:?}");
    assert!(frames.windows(2).all(|w| w[1].sample > w[0].sample));
    // a pose held back arrives after its successor: a hole when the successor comes, then
    // dropped as older
    assert_eq!(c.out_of_order, i.reordered);
    assert_eq!(c.samples_lost, i.reordered);
    assert_eq!(c.duplicates, i.duplicated);
    assert_eq!(c.samples_applied, 2400 - i.reordered);
}

#[test]
fn truncated_oversized_and_foreign_datagrams_are_refused_by_reason() {
    let faults = Faults {
        truncate: 0.05,
        pose_only: true,
        ..clean()
    };
    let mut s = streamer(120.0, faults);
    let mut src = source();
    let frames = run(&mut s, &mut src, 1200);
    let c = src.counters().clone();
    let i = s.injected;
    let by = |r: Refusal| c.refused[Refusal::ALL.iter().position(|x| *x == r).unwrap()];
    assert_eq!(by(Refusal::Short) + by(Refusal::PayloadSize), i.truncated);
    assert_eq!(frames.len() as u64, 1200 - i.truncated);
    let mut out = Vec::new();
    src.datagram(&vec![0u8; 70_000], 0.0, &mut out);
    let mut bad = b"MXTQ02".to_vec();
    bad.resize(760, 0);
    src.datagram(&bad, 0.0, &mut out);
    let mut digits = b"MXTPx2".to_vec();
    digits.resize(760, 0);
    src.datagram(&digits, 0.0, &mut out);
    let c = src.counters();
    let by = |r: Refusal| c.refused[Refusal::ALL.iter().position(|x| *x == r).unwrap()];
    assert_eq!(
        (
            by(Refusal::Oversized),
            by(Refusal::Magic),
            by(Refusal::Type)
        ),
        (1, 1, 1)
    );
    assert!(out.is_empty());
}

#[test]
fn a_split_sample_is_joined_and_one_with_a_fragment_missing_is_dropped_whole() {
    let faults = Faults {
        split: 3,
        loss: 0.03,
        pose_only: true,
        ..clean()
    };
    let mut s = streamer(120.0, faults);
    let mut src = source();
    let frames = run(&mut s, &mut src, 1200);
    let i = s.injected;
    assert_eq!(i.split, 1200);
    assert!(i.poses_lost > 40, "{i:?}");
    // exactly the samples every fragment of which came, each whole
    assert_eq!(frames.len() as u64, i.whole_poses);
    let wire = as_on_the_wire(s.recording());
    for f in &frames {
        assert_eq!(
            f.capsules,
            expected(&wire, s.frame_of_sample(u64::from(f.sample)))
        );
    }
    assert!(src.counters().incomplete > 0);
}

#[test]
fn a_prop_never_overwrites_a_body_and_two_characters_are_two_people() {
    let mut a = streamer(60.0, clean());
    let mut cfg = StreamConfig::new("second");
    cfg.character = 1;
    cfg.rate_hz = Some(60.0);
    let mut b = Streamer::new(shipped(), cfg).unwrap();
    let mut src = source();
    let (mut out, mut frames) = (Vec::new(), Vec::new());
    let prop = encode::quaternion_pose;
    let mut pbuf = Vec::new();
    for k in 0..600u64 {
        for s in [&mut a, &mut b] {
            let t = s.next_sample(&mut out);
            for d in &out {
                src.datagram(d, t, &mut frames);
            }
        }
        // a tracked object: one segment (id 1) on character 0, between its samples
        let one = [a.segments_of_frame(0)[0]];
        prop(
            &mut pbuf,
            &encode::Stamp::body(k as u32 + 10_000, 0, 0),
            &one,
        );
        src.datagram(&pbuf, 0.0, &mut frames);
    }
    let c = src.counters();
    assert_eq!(c.props_ignored, 600);
    assert_eq!(src.seen(), [0, 1]);
    let wire = as_on_the_wire(a.recording());
    for f in &frames {
        let s = if f.character == 0 { &a } else { &b };
        assert_eq!(
            f.capsules,
            expected(&wire, s.frame_of_sample(u64::from(f.sample)))
        );
    }
    assert_eq!(frames.iter().filter(|f| f.character == 1).count(), 600);
    // a capacity of one follows the first and counts the other
    let mut one = MvnSource::new(SourceConfig {
        capacity: 1,
        ..SourceConfig {
            characters: None,
            capacity: 1,
            placement: placement().isometry(),
            anchor_start: false,
            height_m: 1.75,
        }
    })
    .unwrap();
    let mut a = streamer(60.0, clean());
    let mut cfg = StreamConfig::new("second");
    cfg.character = 1;
    let mut b = Streamer::new(shipped(), cfg).unwrap();
    for _ in 0..10 {
        for s in [&mut a, &mut b] {
            s.next_sample(&mut out);
            for d in &out {
                one.datagram(d, 0.0, &mut frames);
            }
        }
    }
    assert!(one.counters().over_capacity > 0);
    assert_eq!(one.seen(), [0]);
}

#[test]
fn a_restarted_sender_and_a_wrapping_counter_are_followed() {
    let mut src = source();
    let mut s = streamer(120.0, clean());
    let first = run(&mut s, &mut src, 600);
    // the sender starts again: its counter and clock back at 0
    let mut again = streamer(120.0, clean());
    let second = run(&mut again, &mut src, 600);
    let c = src.counters();
    assert_eq!((first.len(), second.len()), (600, 600));
    assert_eq!((c.restarts, c.out_of_order, c.samples_lost), (1, 0, 0));
    // a counter that wraps past 2^32
    let mut cfg = StreamConfig::new("w");
    cfg.rate_hz = Some(120.0);
    cfg.first_sample = u32::MAX - 50;
    let mut w = Streamer::new(shipped(), cfg).unwrap();
    let mut src = source();
    let frames = run(&mut w, &mut src, 200);
    assert_eq!(frames.len(), 200);
    assert_eq!(
        (src.counters().samples_lost, src.counters().restarts),
        (0, 0)
    );
    assert!(
        frames.windows(2).any(|w| w[1].sample < w[0].sample),
        "it wrapped"
    );
}

#[test]
fn a_flood_of_garbage_beside_the_stream_leaves_the_stream_intact() {
    let faults = Faults {
        garbage_hz: 20_000.0,
        ..clean()
    };
    let mut s = streamer(240.0, faults);
    let mut src = source();
    let frames = run(&mut s, &mut src, 2400);
    assert_eq!(s.injected.garbage, 200_000);
    assert_eq!(frames.len(), 2400);
    let c = src.counters();
    assert_eq!((c.samples_lost, c.out_of_order, c.duplicates), (0, 0, 0));
    assert_eq!(c.datagrams, s.injected.datagrams);
    let wire = as_on_the_wire(s.recording());
    for f in frames.iter().step_by(97) {
        assert_eq!(
            f.capsules,
            expected(&wire, s.frame_of_sample(u64::from(f.sample)))
        );
    }
}

#[test]
fn an_old_senders_header_with_zero_counts_and_size_reads() {
    let s = streamer(60.0, clean());
    let mut buf = Vec::new();
    encode::quaternion_pose(
        &mut buf,
        &encode::Stamp::body(3, 50, 0),
        &s.segments_of_frame(0),
    );
    for b in &mut buf[17..24] {
        *b = 0;
    }
    let (h, payload) = Header::decode(&buf).unwrap();
    assert_eq!(
        (h.body_segments, h.payload_size, payload.len()),
        (0, 0, 736)
    );
    let mut src = source();
    let mut out = Vec::new();
    src.datagram(&buf, 0.0, &mut out);
    assert_eq!(out.len(), 1);
}

#[test]
fn a_stream_of_euler_poses_only_says_which_type_to_enable() {
    let mut buf = Vec::new();
    let stamp = encode::Stamp::body(0, 0, 0);
    encode::quaternion_pose(
        &mut buf,
        &stamp,
        &streamer(60.0, clean()).segments_of_frame(0),
    );
    // the same bytes under type 01 (28-byte items would not fit, but the type is what counts)
    let mut euler = buf[..24].to_vec();
    euler[4..6].copy_from_slice(b"01");
    euler.extend(std::iter::repeat_n(0u8, 23 * 28));
    euler[22..24].copy_from_slice(&((23 * 28) as u16).to_be_bytes());
    let mut src = source();
    let mut out = Vec::new();
    src.datagram(&euler, 0.0, &mut out);
    assert!(out.is_empty());
    let hint = src.hint().unwrap();
    assert!(
        hint.contains("Position + Orientation (Quaternion)") && hint.contains("type 01"),
        "{hint}"
    );
}

#[test]
fn a_scale_message_that_does_not_fit_the_body_is_refused_and_named() {
    let mut buf = Vec::new();
    let stamp = encode::Stamp::body(0, 0, 0);
    let origins = encode::t_pose_origins(&shipped().body);
    encode::scale(&mut buf, &stamp, &origins[..16]);
    let mut src = source();
    let mut out = Vec::new();
    src.datagram(&buf, 0.0, &mut out);
    assert_eq!(src.counters().scales_refused, 1);
    assert!(
        src.scale_error().unwrap().contains("LeftFoot"),
        "{:?}",
        src.scale_error()
    );
    assert!(!src.sized_by_scale(0));
}
