//! One frame to 17 capsules in the robot's base frame (target under 2 us), from a recorded
//! frame (orientations and positions) and from orientations and the root through the body's
//! chain; the BVH's own forward kinematics of the same frame is the baseline in the same run.

use std::hint::black_box;

use criterion::{criterion_group, Criterion};
use human_tracker::recording::capsules_of;
use human_tracker::{import_bvh, Bvh, ImportOptions, Segment, SegmentCapsule};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn bench(c: &mut Criterion) {
    let bvh = Bvh::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/humans/test_mocapbank.bvh"
    ))
    .unwrap();
    let (rec, _) = import_bvh(&bvh, "bench", &ImportOptions::default()).unwrap();
    let placement = Isometry3::from_parts(
        Translation3::new(0.9, -0.3, -0.75),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2.0),
    );
    let frame = rec.frames[200];
    let mut out = [SegmentCapsule::default(); Segment::COUNT];
    let mut poses = vec![Isometry3::identity(); bvh.joints.len()];
    let mut g = c.benchmark_group("one_frame");
    g.bench_function("capsules from a recorded frame", |b| {
        b.iter(|| {
            capsules_of(&rec.body, black_box(&frame), &placement, &mut out);
            black_box(&out);
        })
    });
    g.bench_function("capsules from orientations and root", |b| {
        b.iter(|| {
            rec.body.capsules_into(
                &placement,
                black_box(&frame.positions[0]),
                black_box(&frame.orientations),
                &mut out,
            );
            black_box(&out);
        })
    });
    g.bench_function("baseline: the BVH's forward kinematics", |b| {
        b.iter(|| {
            bvh.poses_into(black_box(200), &mut poses);
            black_box(&poses);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
