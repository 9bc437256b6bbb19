//! Capsule distances against a closed-form segment-to-segment distance: random pairs, crossing
//! and parallel axes, penetration; the cull never changes a minimum below its cut-off.

use nalgebra::Vector3;
use proptest::prelude::*;
use twin_model::proximity::{closest_pair, for_each_pair, lower_bound, WorldCapsule};
use twin_model::{capsule_distance, Kinematics, Panda, RobotCapsules, Vector7};

/// The closest distance of point `p` to segment `a`-`b`.
fn point_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let u = b - a;
    let l = u.norm_squared();
    let t = if l > 0.0 {
        ((p - a).dot(&u) / l).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + u * t - p).norm()
}

/// Closed form: the minimum is at the lines' common perpendicular when it falls inside both
/// segments, else on an end point of one of them against the other segment.
fn segment_segment(
    p0: &Vector3<f64>,
    p1: &Vector3<f64>,
    q0: &Vector3<f64>,
    q1: &Vector3<f64>,
) -> f64 {
    let mut best = point_segment(p0, q0, q1)
        .min(point_segment(p1, q0, q1))
        .min(point_segment(q0, p0, p1))
        .min(point_segment(q1, p0, p1));
    let (u, v, w) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, b, c, d, e) = (u.dot(&u), u.dot(&v), v.dot(&v), u.dot(&w), v.dot(&w));
    let den = a * c - b * b;
    if den > 1e-12 * a * c {
        let s = (b * e - c * d) / den;
        let t = (a * e - b * d) / den;
        if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
            best = best.min((p0 + u * s - (q0 + v * t)).norm());
        }
    }
    best
}

fn v3() -> impl Strategy<Value = Vector3<f64>> {
    prop::array::uniform3(-1.0f64..1.0).prop_map(Vector3::from)
}

fn capsule() -> impl Strategy<Value = WorldCapsule> {
    (v3(), v3(), 0.0f64..0.2).prop_map(|(a, b, radius)| WorldCapsule { a, b, radius })
}

fn check(p: &WorldCapsule, q: &WorldCapsule) -> Result<(), TestCaseError> {
    let got = capsule_distance(p, q);
    let want = segment_segment(&p.a, &p.b, &q.a, &q.b) - p.radius - q.radius;
    prop_assert!(
        (got.distance - want).abs() < 1e-9,
        "{} vs {want}",
        got.distance
    );
    // the axis points lie on their segments and are that far apart
    let axis = (got.axis_first - got.axis_second).norm();
    prop_assert!((axis - p.radius - q.radius - got.distance).abs() < 1e-12);
    prop_assert!(point_segment(&got.axis_first, &p.a, &p.b) < 1e-9);
    prop_assert!(point_segment(&got.axis_second, &q.a, &q.b) < 1e-9);
    prop_assert!((got.normal.norm() - 1.0).abs() < 1e-12);
    // the witnesses sit on the surfaces, the normal from the second towards the first
    let (wp, wq) = got.witnesses(p.radius, q.radius);
    prop_assert!(((wp - wq).dot(&got.normal) - got.distance).abs() < 1e-9);
    prop_assert!(lower_bound(p, q) <= got.distance + 1e-12);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]

    #[test]
    fn random_capsules_match_the_closed_form(p in capsule(), q in capsule()) {
        check(&p, &q)?;
    }

    #[test]
    fn parallel_axes_match_the_closed_form(a in v3(), dir in v3(), off in v3(), s in -1.5f64..1.5, l in 0.01f64..1.0, r in 0.0f64..0.2) {
        prop_assume!(dir.norm() > 1e-3);
        let d = dir.normalize() * l;
        let p = WorldCapsule { a, b: a + d, radius: r };
        let q = WorldCapsule { a: a + off + d * s, b: a + off + d * (s + 0.7), radius: 0.1 };
        check(&p, &q)?;
    }

    #[test]
    fn crossing_axes_give_the_full_overlap(c in v3(), u in v3(), w in v3(), r1 in 0.01f64..0.2, r2 in 0.01f64..0.2) {
        prop_assume!(u.norm() > 1e-2 && w.norm() > 1e-2 && u.normalize().cross(&w.normalize()).norm() > 1e-2);
        // both axes pass through c: the capsules overlap by both radii
        let p = WorldCapsule { a: c - u, b: c + u, radius: r1 };
        let q = WorldCapsule { a: c - w * 0.5, b: c + w, radius: r2 };
        let got = capsule_distance(&p, &q);
        prop_assert!((got.distance + r1 + r2).abs() < 1e-9, "{}", got.distance);
        prop_assert!(got.distance < 0.0);
        prop_assert!((got.normal.norm() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn penetration_is_negative_and_separation_positive() {
    let p = WorldCapsule {
        a: Vector3::zeros(),
        b: Vector3::x(),
        radius: 0.1,
    };
    for (gap, want) in [(0.5, 0.3), (0.2, 0.0), (0.15, -0.05)] {
        let q = WorldCapsule {
            a: Vector3::new(0.5, gap, -1.0),
            b: Vector3::new(0.5, gap, 1.0),
            radius: 0.1,
        };
        let d = capsule_distance(&p, &q);
        assert!((d.distance - want).abs() < 1e-12, "{gap}: {}", d.distance);
        assert!((d.normal + Vector3::y()).norm() < 1e-12);
    }
}

#[test]
fn the_cull_keeps_every_minimum_below_its_cutoff() {
    let mut robot = RobotCapsules::panda();
    let panda = Panda::default();
    let kin: Kinematics = panda.forward_kinematics(&Vector7::from(twin_model::Q_START));
    robot.update(&kin);
    assert_eq!(
        robot.len(),
        twin_model::LinkCapsules::panda().capsules.len()
    );
    let mut rng = 12345u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng % 10_000) as f64 / 10_000.0
    };
    for _ in 0..2000 {
        let body: Vec<WorldCapsule> = (0..17)
            .map(|_| {
                let c = Vector3::new(2.0 * next() - 0.5, 2.0 * next() - 1.0, 1.5 * next() - 0.5);
                let d = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 0.5;
                WorldCapsule {
                    a: c,
                    b: c + d,
                    radius: 0.05 + 0.1 * next(),
                }
            })
            .collect();
        let exact = closest_pair(robot.world(), &body).unwrap().pair.distance;
        for cutoff in [0.1, 0.3, 1.0] {
            let mut computed = 0;
            let min = for_each_pair(robot.world(), &body, cutoff, |_| computed += 1);
            assert!(min <= exact + 1e-12);
            if exact < cutoff {
                assert_eq!(min, exact);
            }
            assert!(computed <= robot.len() * 17);
        }
    }
}
