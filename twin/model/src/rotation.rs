//! Rotation differences as rotation vectors (the log map of SO(3)), well conditioned at every
//! angle: the one place in the workspace that turns a rotation into an angle.
//!
//! nalgebra's `Rotation3::scaled_axis()` takes the angle from `acos((trace - 1) / 2)`; rounding
//! pushes that argument just above 1 for about 1 % of rotations within 1e-7 rad of the identity,
//! and the result is NaN. Here the angle is `atan2(|vee(skew R)|, (trace - 1) / 2)`, whose
//! first argument carries full relative precision near the identity, and near pi the axis comes
//! from the symmetric part, where the skew part has vanished into rounding.

use nalgebra::{Rotation3, Vector3};

/// The rotation vector `theta * axis` of `r` (theta in [0, pi]): `exp(log(r)) = r`.
///
/// Near the identity it is the vee of the skew part (`(R - R^T) / 2`) scaled by
/// `theta / sin(theta)`; past pi / 2 the axis is the dominant column of the symmetric part
/// `R + R^T - 2 cos(theta) I = 2 (1 - cos(theta)) a a^T`, signed by the skew part. Finite for
/// every finite rotation matrix; allocation-free.
pub fn rotation_log(r: &Rotation3<f64>) -> Vector3<f64> {
    let m = r.matrix();
    // vee((R - R^T) / 2) = sin(theta) a
    let s = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) * 0.5;
    let sin = s.norm();
    let cos = ((m[(0, 0)] + m[(1, 1)] + m[(2, 2)] - 1.0) * 0.5).clamp(-1.0, 1.0);
    let theta = sin.atan2(cos);
    if cos >= 0.0 {
        // theta <= pi / 2: sin(theta) >= theta * 2 / pi, so the ratio is well defined
        if sin == 0.0 {
            return Vector3::zeros();
        }
        return s * (theta / sin);
    }
    // theta in (pi / 2, pi]: 1 - cos(theta) in (1, 2]
    let k = 1.0 / (2.0 * (1.0 - cos));
    let d = Vector3::new(m[(0, 0)], m[(1, 1)], m[(2, 2)]);
    let i = d.imax();
    // column i of a a^T, from the symmetric part
    let mut col = Vector3::zeros();
    for j in 0..3 {
        let sym = if i == j {
            2.0 * (m[(i, i)] - cos)
        } else {
            m[(i, j)] + m[(j, i)]
        };
        col[j] = sym * k;
    }
    // col = a_i a, with a_i^2 = col[i] >= 1/3
    let a = col / col[i].max(f64::MIN_POSITIVE).sqrt();
    let a = a / a.norm();
    let a = if a.dot(&s) < 0.0 { -a } else { a };
    a * theta
}

/// The rotation vector `e` (base frame) that turns `current` into `target`:
/// `exp([e]x) current = target`, i.e. `log(target current^T)`. Its norm is the angle between
/// them; an orientation controller commands an angular velocity along it.
pub fn rotation_error(target: &Rotation3<f64>, current: &Rotation3<f64>) -> Vector3<f64> {
    rotation_log(&(target * current.inverse()))
}

/// The angle between two rotations (rad, in [0, pi]).
pub fn rotation_angle(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    rotation_error(a, b).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_is_zero_and_half_turns_are_pi() {
        assert_eq!(rotation_log(&Rotation3::identity()), Vector3::zeros());
        for axis in [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()] {
            let r = Rotation3::from_axis_angle(&axis, std::f64::consts::PI);
            let v = rotation_log(&r);
            assert!((v.norm() - std::f64::consts::PI).abs() < 1e-15, "{v}");
            assert!((v.normalize().dot(&axis).abs() - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn the_log_of_exp_is_the_vector_across_the_angle_range() {
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        for k in 0..=1000 {
            let theta = std::f64::consts::PI * k as f64 / 1000.0 * 0.999_999;
            let v = rotation_log(&Rotation3::new(axis * theta));
            assert!((v - axis * theta).norm() < 1e-14, "theta {theta}: {v}");
        }
    }
}
