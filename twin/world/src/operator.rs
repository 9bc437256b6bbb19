//! The simulated operator who guides the handle (`[operator]`): their hand target moves along
//! a path at a steady speed, three laps from the start pose, keeping the start orientation;
//! their hands are tied to the handle by a stiffness and a damping, which is the wrench they
//! put on it. The thesis's hand-guiding tests (sections 2.3.3 and 2.8): a triangle in the x-y
//! plane, a circle in the x-y plane and one in the y-z plane, three times each, from q0.
//! Pure: the handle's pose in, the wrench and the target out.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use twin_model::{Pose, Vector6};

/// The path the hand target follows, through the start point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidingPath {
    /// An equilateral triangle in the x-y plane: from the start along +y, then back across
    /// towards the robot (-x), then home.
    TriangleXy,
    /// A circle in the x-y plane, its centre towards the robot (-x) from the start.
    CircleXy,
    /// A circle in the y-z plane, its centre below the start.
    CircleYz,
    /// The diagonal of the thesis's impedance tests (section 2.4.2, Figures 2.15-2.31): in the
    /// x-y plane along (-x, +y), from the start to one end, back through the start to the other
    /// end and home; `extent_m` is the diagonal's length.
    DiagonalXy,
}

impl GuidingPath {
    /// The plane the path lies in: its normal (base frame).
    pub fn normal(&self) -> Vector3<f64> {
        match self {
            GuidingPath::TriangleXy | GuidingPath::CircleXy | GuidingPath::DiagonalXy => {
                Vector3::z()
            }
            GuidingPath::CircleYz => Vector3::x(),
        }
    }

    /// The path's length for an extent `e` (the triangle's side, the circle's diameter, the
    /// diagonal's length, run there and back).
    pub fn length(&self, e: f64) -> f64 {
        match self {
            GuidingPath::TriangleXy => 3.0 * e,
            GuidingPath::DiagonalXy => 2.0 * e,
            GuidingPath::CircleXy | GuidingPath::CircleYz => std::f64::consts::PI * e,
        }
    }

    /// The point at arc length `s` from the start (modulo one lap), relative to the start.
    pub fn point(&self, e: f64, s: f64) -> Vector3<f64> {
        let l = self.length(e);
        let s = s.rem_euclid(l);
        match self {
            GuidingPath::TriangleXy => {
                let h = e * 3f64.sqrt() / 2.0;
                let corners = [
                    Vector3::zeros(),
                    Vector3::new(0.0, e, 0.0),
                    Vector3::new(-h, e / 2.0, 0.0),
                ];
                let k = ((s / e).floor() as usize).min(2);
                let f = (s - k as f64 * e) / e;
                corners[k] + (corners[(k + 1) % 3] - corners[k]) * f
            }
            GuidingPath::CircleXy => {
                let r = e / 2.0;
                let th = s / r;
                Vector3::new(r * (th.cos() - 1.0), r * th.sin(), 0.0)
            }
            GuidingPath::CircleYz => {
                let r = e / 2.0;
                let th = s / r;
                Vector3::new(0.0, r * th.sin(), r * (th.cos() - 1.0))
            }
            GuidingPath::DiagonalXy => {
                let d = Vector3::new(-1.0, 1.0, 0.0) / 2f64.sqrt();
                let along = if s < e / 2.0 {
                    s
                } else if s < 1.5 * e {
                    e - s
                } else {
                    s - 2.0 * e
                };
                d * along
            }
        }
    }
}

/// The operator (`[operator]`): who, which path, how fast, how firmly they hold the handle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSpec {
    /// Their person id: their body is published as `human/capsules/<id>` (default `operator`).
    #[serde(default = "default_id")]
    pub id: String,
    pub path: GuidingPath,
    /// The triangle's side or the circle's diameter (m; default 0.3).
    #[serde(default = "default_extent")]
    pub extent_m: f64,
    #[serde(default = "default_laps")]
    pub laps: f64,
    /// The hand target's speed along the path (m/s; default 0.1), reached after `ramp_s`.
    #[serde(default = "default_speed")]
    pub speed_m_s: f64,
    #[serde(default = "default_ramp")]
    pub ramp_s: f64,
    /// When the operator starts (s; default 0.5).
    #[serde(default = "default_start")]
    pub start_s: f64,
    /// The hands' hold on the handle: translational stiffness (N/m) and damping (N s/m),
    /// rotational stiffness (N m/rad) and damping (N m s/rad); defaults 300, 25, 3, 0.3 (a
    /// relaxed grip: human arm stiffness is some hundreds of N/m).
    #[serde(default = "default_k")]
    pub stiffness_n_m: f64,
    #[serde(default = "default_d")]
    pub damping_n_s_m: f64,
    #[serde(default = "default_kr")]
    pub rot_stiffness_nm_rad: f64,
    #[serde(default = "default_dr")]
    pub rot_damping_nm_s_rad: f64,
    /// The most a hand pushes (N) and twists (N m): defaults 60 and 5.
    #[serde(default = "default_fmax")]
    pub max_force_n: f64,
    #[serde(default = "default_tmax")]
    pub max_torque_nm: f64,
    /// Their stature (m; default 1.75) and the floor under them (base z, m; default -0.75).
    #[serde(default = "default_height")]
    pub height_m: f64,
    #[serde(default = "default_floor")]
    pub floor_z_m: f64,
    /// How far in front of the handle they stand (m, horizontally along +x; default 0.45).
    #[serde(default = "default_stand")]
    pub stand_m: f64,
}

fn default_id() -> String {
    "operator".into()
}
fn default_extent() -> f64 {
    0.3
}
fn default_laps() -> f64 {
    3.0
}
fn default_speed() -> f64 {
    0.1
}
fn default_ramp() -> f64 {
    1.0
}
fn default_start() -> f64 {
    0.5
}
fn default_k() -> f64 {
    300.0
}
fn default_d() -> f64 {
    25.0
}
fn default_kr() -> f64 {
    3.0
}
fn default_dr() -> f64 {
    0.3
}
fn default_fmax() -> f64 {
    60.0
}
fn default_tmax() -> f64 {
    5.0
}
fn default_height() -> f64 {
    1.75
}
fn default_floor() -> f64 {
    -0.75
}
fn default_stand() -> f64 {
    0.45
}

impl OperatorSpec {
    /// Seconds the guiding takes, from its start to its end (ramps included).
    pub fn guiding_s(&self) -> f64 {
        self.path.length(self.extent_m) * self.laps / self.speed_m_s + self.ramp_s
    }

    /// Arc length along the path at time `t` (m) and the speed then (m/s): half-cosine ramps
    /// up after `start_s` and down at the end, the speed steady between.
    pub fn progress(&self, t: f64) -> (f64, f64) {
        let total = self.path.length(self.extent_m) * self.laps;
        let r = self.ramp_s.max(1e-9);
        // a path shorter than the two ramps cover at full speed (v r) is run at the peak speed
        // that covers it exactly (none at all: the hands hold still)
        let v = self.speed_m_s.min(total / r);
        let tau = t - self.start_s;
        if tau <= 0.0 {
            return (0.0, 0.0);
        }
        // the distance the speed profile covers: ramp up (v r / 2), steady, ramp down
        if v <= 0.0 {
            return (0.0, 0.0);
        }
        let steady = (total - v * r).max(0.0) / v;
        let ramp = |x: f64| {
            let p = std::f64::consts::PI * x / r;
            (
                0.5 * (1.0 - p.cos()) * v,
                v * (0.5 * x - r / (2.0 * std::f64::consts::PI) * p.sin()),
            )
        };
        if tau < r {
            let (sp, s) = ramp(tau);
            (s, sp)
        } else if tau < r + steady {
            (0.5 * v * r + v * (tau - r), v)
        } else if tau < 2.0 * r + steady {
            let x = tau - r - steady;
            let (sp, s) = ramp(r - x);
            (total - s, sp)
        } else {
            (total, 0.0)
        }
    }
}

/// What the operator does at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorOutput {
    /// The hands' force (N) and torque (N m, about the grip) on the handle, base frame.
    pub wrench: Vector6,
    /// The hand target (base frame) and the grip point it pulls on.
    pub target: Vector3<f64>,
    pub grip: Vector3<f64>,
}

/// The operator's state between cycles.
#[derive(Debug, Clone)]
pub struct Operator {
    pub spec: OperatorSpec,
    /// The grip's start pose (base frame): the path starts there, its orientation is kept.
    start: Pose,
    grip_local: Vector3<f64>,
    last: Option<(f64, Pose)>,
    /// Scenario time they took hold (s): their path starts then, from where the handle was.
    held_at: f64,
}

impl Operator {
    /// The operator of `spec` holding the handle at `grip_local` (flange frame), the flange at
    /// `flange` when they take hold.
    pub fn new(spec: &OperatorSpec, grip_local: Vector3<f64>, flange: &Pose) -> Self {
        Operator {
            spec: spec.clone(),
            start: *flange * Pose::translation(grip_local.x, grip_local.y, grip_local.z),
            grip_local,
            last: None,
            held_at: 0.0,
        }
    }

    /// The same operator taking hold at scenario time `t` (a new operator node mid-run): the
    /// path starts then, as it starts at 0 for one there from the beginning, instead of
    /// pulling the handle at once to where the path would have been by `t`.
    pub fn taking_hold_at(mut self, t: f64) -> Self {
        self.held_at = t;
        self
    }

    /// The grip's pose at a flange pose.
    pub fn grip(&self, flange: &Pose) -> Pose {
        let g = self.grip_local;
        *flange * Pose::translation(g.x, g.y, g.z)
    }

    /// The hand target at `t` (base frame) and its velocity.
    pub fn target(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (s, v) = self.spec.progress((t - self.held_at).max(0.0));
        let e = self.spec.extent_m;
        let p = self.start.translation.vector + self.spec.path.point(e, s);
        // the direction of travel, by a small step along the path
        let ds = 1e-4;
        let dir = (self.spec.path.point(e, s + ds) - self.spec.path.point(e, s)) / ds;
        (p, dir * v)
    }

    /// The hands' wrench at time `t` on a handle whose flange is at `flange`: the spring and
    /// damper from the grip to the target (its velocity from the last call), bounded by what
    /// a hand puts out.
    pub fn step(&mut self, t: f64, flange: &Pose) -> OperatorOutput {
        let grip = self.grip(flange);
        let (target, target_v) = self.target(t);
        let (v, w) = match self.last {
            Some((t0, g0)) if t > t0 => {
                let dt = t - t0;
                let v = (grip.translation.vector - g0.translation.vector) / dt;
                let w = twin_model::rotation_log(&(grip.rotation * g0.rotation.inverse())) / dt;
                (v, w)
            }
            _ => (Vector3::zeros(), Vector3::zeros()),
        };
        self.last = Some((t, grip));
        let s = &self.spec;
        let force =
            (target - grip.translation.vector) * s.stiffness_n_m + (target_v - v) * s.damping_n_s_m;
        let err = twin_model::rotation_error(&self.start.rotation, &grip.rotation);
        let torque = err * s.rot_stiffness_nm_rad - w * s.rot_damping_nm_s_rad;
        let clamp = |x: Vector3<f64>, m: f64| {
            let n = x.norm();
            if n > m {
                x * (m / n)
            } else {
                x
            }
        };
        let (f, tq) = (clamp(force, s.max_force_n), clamp(torque, s.max_torque_nm));
        OperatorOutput {
            wrench: Vector6::new(f.x, f.y, f.z, tq.x, tq.y, tq.z),
            target,
            grip: grip.translation.vector,
        }
    }

    /// The grip's start pose.
    pub fn start(&self) -> &Pose {
        &self.start
    }
}

/// The orientation of `r` against `start` as roll, pitch, yaw (deg; x, y, z of the ZYX Euler
/// angles of `start^-1 r`): the thesis's Figures 2.65-2.67 measure these against the start
/// (0, 0, 180 deg in its base frame).
pub fn rpy_error_deg(start: &Rotation3<f64>, r: &Rotation3<f64>) -> [f64; 3] {
    let (roll, pitch, yaw) = (start.inverse() * r).euler_angles();
    [roll.to_degrees(), pitch.to_degrees(), yaw.to_degrees()]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(path: GuidingPath) -> OperatorSpec {
        toml::from_str::<OperatorSpec>(&format!(
            "path = {:?}",
            serde_json::to_value(path).unwrap().as_str().unwrap()
        ))
        .unwrap()
    }

    #[test]
    fn paths_close_and_the_target_runs_three_laps_at_the_speed() {
        for path in [
            GuidingPath::TriangleXy,
            GuidingPath::CircleXy,
            GuidingPath::CircleYz,
            GuidingPath::DiagonalXy,
        ] {
            let s = spec(path);
            let l = path.length(s.extent_m);
            assert!(path.point(s.extent_m, l).norm() < 1e-12, "{path:?} closes");
            assert!(path.point(s.extent_m, 0.0).norm() < 1e-12);
            // in its plane
            assert!(path.point(s.extent_m, 0.37 * l).dot(&path.normal()).abs() < 1e-12);
            let (done, v) = s.progress(s.start_s + s.guiding_s() + 1.0);
            assert!((done - 3.0 * l).abs() < 1e-9 && v == 0.0);
            let (_, v) = s.progress(s.start_s + s.guiding_s() / 2.0);
            assert!((v - 0.1).abs() < 1e-12);
        }
    }

    #[test]
    fn the_diagonal_runs_to_both_ends_through_the_start() {
        let (p, e) = (GuidingPath::DiagonalXy, 0.4);
        let end = Vector3::new(-1.0, 1.0, 0.0) * (0.2 / 2f64.sqrt());
        assert!((p.point(e, 0.2) - end).norm() < 1e-12);
        assert!(p.point(e, 0.4).norm() < 1e-12);
        assert!((p.point(e, 0.6) + end).norm() < 1e-12);
        // continuous where it turns
        for s in [0.2, 0.6] {
            assert!((p.point(e, s - 1e-9) - p.point(e, s + 1e-9)).norm() < 1e-8);
        }
    }

    #[test]
    fn the_hands_pull_the_handle_to_the_target() {
        let s = spec(GuidingPath::CircleXy);
        let mut op = Operator::new(&s, Vector3::new(0.0, 0.0, 0.16), &Pose::identity());
        // before the start: no pull
        let o = op.step(0.0, &Pose::identity());
        assert!(o.wrench.norm() < 1e-12);
        // the handle 1 cm short of the target along y: 3 N towards it
        let t = s.start_s + 3.0;
        let (target, _) = op.target(t);
        let flange = Pose::translation(target.x, target.y - 0.01, target.z - 0.16);
        let mut fresh = Operator::new(&s, Vector3::new(0.0, 0.0, 0.16), &Pose::identity());
        let o = fresh.step(t, &flange);
        assert!(
            (o.wrench[1] - 3.0 - 25.0 * op.target(t).1.y).abs() < 1e-6,
            "{o:?}"
        );
    }

    #[test]
    fn a_short_path_is_run_slower_and_none_at_all_is_held() {
        let mut o = spec(GuidingPath::CircleXy);
        // 0 laps: the target stands, at every time
        o.laps = 0.0;
        for t in [0.0, 0.7, 1.0, 1.5, 3.0] {
            assert_eq!(o.progress(t), (0.0, 0.0), "t = {t}");
        }
        // a path the two ramps would overrun at full speed: covered exactly, never backwards
        o.laps = 0.01;
        let total = o.path.length(o.extent_m) * o.laps;
        let mut last = 0.0;
        for k in 0..400 {
            let (s, v) = o.progress(k as f64 * 0.01);
            assert!(
                s >= last - 1e-12 && v >= 0.0 && v < o.speed_m_s,
                "{k}: {s} {v}"
            );
            last = s;
        }
        assert!((last - total).abs() < 1e-12, "{last} of {total}");
    }
}
