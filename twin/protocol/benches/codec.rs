//! Encoding and decoding a robot state: the hand-written codec against the `cdr` crate (serde,
//! the same bytes), in the same criterion group; the ratio of medians is printed at the end.

#[path = "../tests/mirror/mod.rs"]
mod mirror;

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use mirror::{sample_state, MirrorState};
use twin_protocol::{decode, encode, RobotState};

fn median_ns(mut f: impl FnMut(), rounds: usize) -> f64 {
    let mut samples: Vec<f64> = (0..rounds)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..100 {
                f();
            }
            t.elapsed().as_nanos() as f64 / 100.0
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

fn bench(c: &mut Criterion) {
    let s = sample_state();
    let m = MirrorState::of(&s);
    let mut buf = Vec::with_capacity(1024);
    encode(&s, &mut buf);
    let bytes = buf.clone();

    let mut g = c.benchmark_group("robot_state_codec");
    g.bench_function("twin-protocol encode+decode", |b| {
        b.iter(|| {
            encode(black_box(&s), &mut buf);
            decode::<RobotState>(None, black_box(&buf)).unwrap()
        })
    });
    g.bench_function("cdr-0.2 encode+decode", |b| {
        b.iter(|| {
            let v = cdr::serialize::<_, _, cdr::CdrLe>(black_box(&m), cdr::Infinite).unwrap();
            cdr::deserialize::<MirrorState>(black_box(&v)).unwrap()
        })
    });
    g.finish();

    let ours = median_ns(
        || {
            encode(black_box(&s), &mut buf);
            black_box(decode::<RobotState>(None, black_box(&buf)).unwrap());
        },
        300,
    );
    let theirs = median_ns(
        || {
            let v = cdr::serialize::<_, _, cdr::CdrLe>(black_box(&m), cdr::Infinite).unwrap();
            black_box(cdr::deserialize::<MirrorState>(black_box(&v)).unwrap());
        },
        300,
    );
    println!(
        "\nrobot state ({} bytes) encode + decode: twin-protocol {ours:.0} ns, cdr crate {theirs:.0} ns, ratio {:.2}x",
        bytes.len(),
        ours / theirs
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
