//! The rotation error is finite and equals the true angle everywhere: random rotations, within
//! 1e-12..1e-6 rad of the identity (where nalgebra's `scaled_axis` returns NaN for about 1 % of
//! products, which stopped the translational admittance at random) and within 1e-9 of pi.

use nalgebra::{Rotation3, Unit, Vector3};
use proptest::prelude::*;
use twin_model::{rotation_angle, rotation_error, rotation_log};

fn unit_axis() -> impl Strategy<Value = Unit<Vector3<f64>>> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("zero axis", |(x, y, z)| x * x + y * y + z * z > 1e-4)
        .prop_map(|(x, y, z)| Unit::new_normalize(Vector3::new(x, y, z)))
}

fn rotation() -> impl Strategy<Value = Rotation3<f64>> {
    (unit_axis(), 0.0..std::f64::consts::PI).prop_map(|(a, t)| Rotation3::from_axis_angle(&a, t))
}

/// 1e-12 relative, or 1e-15 absolute near zero.
fn close(got: f64, want: f64) -> bool {
    (got - want).abs() <= (1e-12 * want).max(1e-15)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]

    #[test]
    fn random_rotations_give_their_angle(a in unit_axis(), theta in 0.0..std::f64::consts::PI) {
        let v = rotation_log(&Rotation3::from_axis_angle(&a, theta));
        prop_assert!(v.iter().all(|x| x.is_finite()));
        prop_assert!(close(v.norm(), theta), "{} vs {}", v.norm(), theta);
        if theta > 1e-6 && theta < std::f64::consts::PI - 1e-6 {
            prop_assert!((v / theta - a.into_inner()).norm() < 1e-9, "axis of {v}");
        }
    }

    /// The orientation hold's case: a rotation, a tiny error, and the rotation's inverse.
    #[test]
    fn tiny_errors_around_any_rotation(
        r in rotation(),
        a in unit_axis(),
        exponent in -12.0f64..-6.0,
    ) {
        let eps = 10f64.powf(exponent);
        let target = Rotation3::from_axis_angle(&a, eps) * r;
        let e = rotation_error(&target, &r);
        prop_assert!(e.iter().all(|x| x.is_finite()), "{e}");
        prop_assert!((e.norm() - eps).abs() <= (1e-12 * eps).max(1e-15) + 1e-15,
            "{} vs {eps}", e.norm());
        // the same directly at the identity, where the products add no rounding
        let v = rotation_log(&Rotation3::from_axis_angle(&a, eps));
        prop_assert!(close(v.norm(), eps), "{} vs {eps}", v.norm());
    }

    #[test]
    fn within_a_nanoradian_of_pi(a in unit_axis(), off in 0.0f64..1e-9) {
        let theta = std::f64::consts::PI - off;
        let v = rotation_log(&Rotation3::from_axis_angle(&a, theta));
        prop_assert!(v.iter().all(|x| x.is_finite()));
        prop_assert!(close(v.norm(), theta), "{} vs {theta}", v.norm());
        // the axis up to sign (a half turn about a and about -a are the same rotation)
        prop_assert!((v.normalize().dot(&a).abs() - 1.0).abs() < 1e-12);
    }

    /// exp(log(R)) = R: the error vector really turns one rotation into the other.
    #[test]
    fn the_error_turns_current_into_target(t in rotation(), c in rotation()) {
        let e = rotation_error(&t, &c);
        let back = Rotation3::new(e) * c;
        prop_assert!((back.matrix() - t.matrix()).amax() < 1e-12);
        prop_assert!(close(rotation_angle(&t, &c), rotation_angle(&c, &t)));
    }
}

/// The bug's own case: 200000 near-identity products (a random rotation, a tiny one, the
/// inverse), of which nalgebra 0.35's `scaled_axis` turns about 1 % into NaN; none here.
#[test]
fn near_identity_products_never_give_nan() {
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..200_000 {
        let axis = Vector3::new(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5);
        let r = Rotation3::new(axis * 6.0);
        let tiny = Rotation3::new(Vector3::new(uniform(), uniform(), uniform()) * 1e-8);
        let product = r * tiny * r.inverse();
        let e = rotation_log(&product);
        assert!(e.iter().all(|x| x.is_finite()), "{product}");
        assert!(e.norm() < 1e-7);
    }
}
