//! The live tracker's work per datagram of MVN's stream (a 23-segment quaternion pose), the
//! socket and the bus aside: the datagram decoded and checked alone (the baseline), then
//! through the live source (ordered, the frame built, its 17 capsules placed), then with the
//! body message encoded as it is put on the bus. The node's own receive-to-publish figures
//! (socket and zenoh included) are in its report (`human-tracker live`'s last line).

use std::hint::black_box;

use criterion::{criterion_group, Criterion};
use human_tracker::mvn::decode::Datagram;
use human_tracker::mvn::stream::{StreamConfig, Streamer};
use human_tracker::mvn::{LiveSource, MvnSource, SourceConfig};
use human_tracker::{suit_file, Placement, Replay};

fn bench(c: &mut Criterion) {
    let rec = suit_file::read_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/humans/test_mocapbank.suit.mcap"
    ))
    .unwrap();
    let mut cfg = StreamConfig::new("bench");
    cfg.rate_hz = Some(240.0);
    cfg.types = vec![human_tracker::mvn::MessageType::QuaternionPose];
    let mut s = Streamer::new(rec, cfg).unwrap();
    // a second of samples, cycled: each datagram a newer sample than the last
    let mut out = Vec::new();
    let mut datagrams = Vec::new();
    for _ in 0..240 {
        s.next_sample(&mut out);
        datagrams.extend(out.iter().cloned());
    }
    let mut src = MvnSource::new(SourceConfig {
        characters: None,
        capacity: 16,
        placement: Placement::default().isometry(),
        anchor_start: true,
        height_m: 1.75,
    })
    .unwrap();
    let mut frames = Vec::with_capacity(4);
    let mut msg = Replay::message("mvn0");
    let mut buf = Vec::with_capacity(2048);
    let mut g = c.benchmark_group("live_datagram");
    let mut k = 0usize;
    g.bench_function("decoded and checked (baseline)", |b| {
        b.iter(|| {
            k = (k + 1) % datagrams.len();
            black_box(Datagram::decode(black_box(&datagrams[k])).is_ok())
        })
    });
    // the counter wraps every second of samples: far back, a restart each lap, applied
    g.bench_function("through the live source", |b| {
        b.iter(|| {
            k = (k + 1) % datagrams.len();
            frames.clear();
            src.datagram(black_box(&datagrams[k]), 0.0, &mut frames);
            black_box(&frames);
        })
    });
    g.bench_function("through the live source, the body message encoded", |b| {
        b.iter(|| {
            k = (k + 1) % datagrams.len();
            frames.clear();
            src.datagram(black_box(&datagrams[k]), 0.0, &mut frames);
            for f in &frames {
                msg.capsules.clear();
                msg.capsules
                    .extend(f.capsules.iter().map(twin_types::BodyCapsule::from));
                twin_protocol::encode(&msg, &mut buf);
            }
            black_box(&buf);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
