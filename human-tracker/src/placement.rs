//! Where a live suit's frame lies in the robot's base frame: read from the file `twin
//! calibrate-suit` writes, or fitted from pairs of one point seen in both frames (the hand's
//! grip on the handle, in the suit's frame and by the robot's kinematics) by the least-squares
//! rigid fit of Kabsch and Umeyama (no scale), with its residual and a refusal where the
//! poses cannot fix a rotation.

use crate::body::PerSegment;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The suit frame in the robot's base frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SuitPlacement {
    /// Where the suit frame's origin lies (m).
    pub translation_m: [f64; 3],
    /// Its rotation, w, x, y, z.
    pub rotation_wxyz: [f64; 4],
    /// The fit's root mean square residual (mm), when fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_mm: Option<f64>,
    /// The pairs fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poses: Option<usize>,
}

/// Why a placement could not be read or fitted.
#[derive(Debug, thiserror::Error)]
pub enum PlacementError {
    #[error("{path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a suit placement")]
    Parse {
        path: String,
        #[source]
        source: toml::de::Error,
    },
    #[error("{path}: the rotation {0:?} is not a rotation (zero or not finite)", path = .1)]
    Rotation([f64; 4], String),
    #[error("{got} poses fitted: at least {need} are needed")]
    TooFew { got: usize, need: usize },
    #[error(
        "the poses are degenerate (nearly on one line: their spread's second direction is \
         {spread_mm:.1} mm, at least {need_mm:.0} mm needed): hold the handle at poses apart in \
         more than one direction"
    )]
    Degenerate { spread_mm: f64, need_mm: f64 },
    #[error(
        "the fit's residual is {residual_mm:.1} mm, above {limit_mm:.0} mm: the hand did not \
         stay on the handle, or the suit's frame moved during the calibration"
    )]
    Residual { residual_mm: f64, limit_mm: f64 },
}

/// The fewest poses a fit takes.
pub const MIN_POSES: usize = 3;
/// The poses' second principal spread (mm) below which they are a line.
pub const MIN_SPREAD_MM: f64 = 20.0;
/// The largest residual a fit is accepted with (mm).
pub const MAX_RESIDUAL_MM: f64 = 30.0;

impl SuitPlacement {
    pub fn isometry(&self) -> Isometry3<f64> {
        let [w, x, y, z] = self.rotation_wxyz;
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.translation_m)),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }

    pub fn of(iso: &Isometry3<f64>) -> Self {
        let q = iso.rotation;
        SuitPlacement {
            translation_m: iso.translation.vector.into(),
            rotation_wxyz: [q.w, q.i, q.j, q.k],
            residual_mm: None,
            poses: None,
        }
    }

    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, PlacementError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| PlacementError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    pub fn from_toml_str(text: &str, name: &str) -> Result<Self, PlacementError> {
        let p: SuitPlacement = toml::from_str(text).map_err(|source| PlacementError::Parse {
            path: name.to_string(),
            source,
        })?;
        let r = p.rotation_wxyz;
        let n = r.iter().map(|x| x * x).sum::<f64>();
        if !(n.is_finite() && n > 1e-12 && p.translation_m.iter().all(|x| x.is_finite())) {
            return Err(PlacementError::Rotation(r, name.to_string()));
        }
        Ok(p)
    }

    pub fn to_toml(&self) -> String {
        format!(
            "# the suit frame in the robot's base frame (twin calibrate-suit)\n{}",
            toml::to_string(self).expect("a placement serialises")
        )
    }
}

/// The rigid transform that takes `suit` points onto `robot` points in the least-squares sense
/// (Kabsch 1976; Umeyama 1991 without scale), and its residual; refused with too few poses, with
/// poses on a line, or with a residual above [`MAX_RESIDUAL_MM`].
pub fn fit(suit: &[Point3<f64>], robot: &[Point3<f64>]) -> Result<SuitPlacement, PlacementError> {
    let n = suit.len().min(robot.len());
    if n < MIN_POSES {
        return Err(PlacementError::TooFew {
            got: n,
            need: MIN_POSES,
        });
    }
    let mean =
        |v: &[Point3<f64>]| v[..n].iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n as f64;
    let (cs, cr) = (mean(suit), mean(robot));
    // the spread of the poses: a line fixes no rotation about itself
    let mut cov_s = Matrix3::zeros();
    for p in &suit[..n] {
        let d = p.coords - cs;
        cov_s += d * d.transpose();
    }
    let mut ev = cov_s.symmetric_eigen().eigenvalues.as_slice().to_vec();
    ev.sort_by(|a, b| b.total_cmp(a));
    let spread_mm = (ev[1].max(0.0) / n as f64).sqrt() * 1e3;
    if spread_mm < MIN_SPREAD_MM {
        return Err(PlacementError::Degenerate {
            spread_mm,
            need_mm: MIN_SPREAD_MM,
        });
    }
    let mut h = Matrix3::zeros();
    for (s, r) in suit[..n].iter().zip(&robot[..n]) {
        h += (s.coords - cs) * (r.coords - cr).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u.expect("asked for"), svd.v_t.expect("asked for"));
    let v = v_t.transpose();
    // a reflection is no rotation: the smallest direction's sign flipped
    let d = (v * u.transpose()).determinant().signum();
    let fix = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d));
    let rot = v * fix * u.transpose();
    let rotation = UnitQuaternion::from_matrix(&rot);
    let t = cr - rotation * cs;
    let iso = Isometry3::from_parts(Translation3::from(t), rotation);
    let sq: f64 = suit[..n]
        .iter()
        .zip(&robot[..n])
        .map(|(s, r)| (iso * s - r).norm_squared())
        .sum();
    let residual_mm = (sq / n as f64).sqrt() * 1e3;
    if residual_mm > MAX_RESIDUAL_MM {
        return Err(PlacementError::Residual {
            residual_mm,
            limit_mm: MAX_RESIDUAL_MM,
        });
    }
    Ok(SuitPlacement {
        residual_mm: Some(residual_mm),
        poses: Some(n),
        ..SuitPlacement::of(&iso)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn secret() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(1.2, -0.4, -0.78),
            UnitQuaternion::from_euler_angles(0.02, -0.03, 2.4),
        )
    }

    fn poses() -> Vec<Point3<f64>> {
        [
            [0.5, 0.1, 1.0],
            [0.4, -0.2, 1.1],
            [0.6, 0.2, 0.9],
            [0.45, 0.0, 1.3],
            [0.55, -0.1, 0.95],
            [0.5, 0.25, 1.2],
        ]
        .iter()
        .map(|p| Point3::from(Vector3::from(*p)))
        .collect()
    }

    #[test]
    fn the_fit_recovers_a_secret_transform_and_reads_back() {
        let suit = poses();
        let robot: Vec<_> = suit.iter().map(|p| secret() * p).collect();
        let p = fit(&suit, &robot).unwrap();
        let back = p.isometry();
        assert!((back.translation.vector - secret().translation.vector).norm() < 1e-9);
        assert!(back.rotation.angle_to(&secret().rotation) < 1e-9);
        assert!(p.residual_mm.unwrap() < 1e-6);
        let again = SuitPlacement::from_toml_str(&p.to_toml(), "p.toml").unwrap();
        assert_eq!(again, p);
    }

    #[test]
    fn too_few_collinear_or_inconsistent_poses_are_refused() {
        let suit = poses();
        let robot: Vec<_> = suit.iter().map(|p| secret() * p).collect();
        assert!(matches!(
            fit(&suit[..2], &robot[..2]),
            Err(PlacementError::TooFew { got: 2, .. })
        ));
        let line: Vec<_> = (0..5)
            .map(|k| Point3::new(0.1 * k as f64, 0.0, 1.0))
            .collect();
        let on: Vec<_> = line.iter().map(|p| secret() * p).collect();
        let e = fit(&line, &on).unwrap_err();
        assert!(e.to_string().contains("degenerate"), "{e}");
        let mut off = robot.clone();
        off[2].z += 0.2;
        let e = fit(&suit, &off).unwrap_err();
        assert!(matches!(e, PlacementError::Residual { .. }), "{e}");
    }
}

/// How a calibration takes its poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationConfig {
    /// Poses to take before the fit.
    pub poses: usize,
    /// How long both the grip and the hand must hold still for a pose (s).
    pub hold_s: f64,
    /// The most either may move within that time (m).
    pub still_m: f64,
    /// How far a pose's grip must lie from every pose taken (m).
    pub apart_m: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            poses: 6,
            hold_s: 1.0,
            still_m: 0.003,
            apart_m: 0.05,
        }
    }
}

/// A calibration in progress (`twin calibrate-suit`), pure: the robot's grip point and the
/// suit's hand point, each as it comes on one clock; a pose is taken when both have held still
/// for the hold time, apart from the poses taken, as the means over that time.
#[derive(Debug, Clone)]
pub struct Calibration {
    cfg: CalibrationConfig,
    robot: std::collections::VecDeque<(f64, Point3<f64>)>,
    suit: std::collections::VecDeque<(f64, Point3<f64>)>,
    poses: Vec<(Point3<f64>, Point3<f64>)>,
}

/// The mean of a window's points, if they span `hold_s` and stay within `still_m` of it.
fn still(
    w: &std::collections::VecDeque<(f64, Point3<f64>)>,
    now: f64,
    hold_s: f64,
    still_m: f64,
) -> Option<Point3<f64>> {
    let first = w.front()?;
    if now - first.0 < 0.9 * hold_s || w.len() < 3 {
        return None;
    }
    let mean = w.iter().fold(Vector3::zeros(), |a, (_, p)| a + p.coords) / w.len() as f64;
    w.iter()
        .all(|(_, p)| (p.coords - mean).norm() <= still_m)
        .then_some(Point3::from(mean))
}

impl Calibration {
    pub fn new(cfg: CalibrationConfig) -> Self {
        Calibration {
            cfg,
            robot: Default::default(),
            suit: Default::default(),
            poses: Vec::new(),
        }
    }

    fn keep(
        w: &mut std::collections::VecDeque<(f64, Point3<f64>)>,
        t: f64,
        p: Point3<f64>,
        hold_s: f64,
    ) {
        w.push_back((t, p));
        while w.front().is_some_and(|(t0, _)| t - t0 > hold_s) {
            w.pop_front();
        }
    }

    /// The robot's grip point (base frame) at `t` (s); a pose taken now, if one is.
    pub fn robot(&mut self, t: f64, grip: Point3<f64>) -> Option<(Point3<f64>, Point3<f64>)> {
        Self::keep(&mut self.robot, t, grip, self.cfg.hold_s);
        self.take(t)
    }

    /// The suit's hand point (suit frame) at `t` (s); a pose taken now, if one is.
    pub fn suit(&mut self, t: f64, hand: Point3<f64>) -> Option<(Point3<f64>, Point3<f64>)> {
        Self::keep(&mut self.suit, t, hand, self.cfg.hold_s);
        self.take(t)
    }

    fn take(&mut self, t: f64) -> Option<(Point3<f64>, Point3<f64>)> {
        if self.done() {
            return None;
        }
        let c = self.cfg;
        let r = still(&self.robot, t, c.hold_s, c.still_m)?;
        let s = still(&self.suit, t, c.hold_s, c.still_m)?;
        if self.poses.iter().any(|(_, q)| (q - r).norm() < c.apart_m) {
            return None;
        }
        self.poses.push((s, r));
        Some((s, r))
    }

    /// The poses taken: (suit frame, base frame).
    pub fn poses(&self) -> &[(Point3<f64>, Point3<f64>)] {
        &self.poses
    }

    pub fn done(&self) -> bool {
        self.poses.len() >= self.cfg.poses
    }

    /// The fit of the poses taken.
    pub fn fit(&self) -> Result<SuitPlacement, PlacementError> {
        let (s, r): (Vec<_>, Vec<_>) = self.poses.iter().copied().unzip();
        fit(&s, &r)
    }
}

/// The hands' point the grip is held at, from a body's capsules: the midpoint of the hands'
/// capsules' centres (both hands on the handle), or one hand's centre.
pub fn hand_point(capsules: &PerSegment<crate::body::SegmentCapsule>, hands: Hands) -> Point3<f64> {
    use crate::body::Segment;
    let centre = |s: Segment| {
        let c = &capsules[s.index()];
        Point3::from((c.a.coords + c.b.coords) * 0.5)
    };
    match hands {
        Hands::Both => Point3::from(
            (centre(Segment::LeftHand).coords + centre(Segment::RightHand).coords) * 0.5,
        ),
        Hands::Left => centre(Segment::LeftHand),
        Hands::Right => centre(Segment::RightHand),
    }
}

/// Which hands hold the handle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "node", derive(clap::ValueEnum))]
pub enum Hands {
    #[default]
    Both,
    Left,
    Right,
}
