//! Robot-human distances: every robot link capsule against every body capsule, with witness
//! points and the normal, by parry's segment-to-segment closest points minus the radii (a
//! capsule pair costs about 70 ns this way, against about 2 us for GJK on the capsules). A
//! bounding-sphere test first skips pairs that cannot be within a cut-off, so far pairs cost
//! a few flops. Penetration gives a negative distance, never a missing one. Allocation-free.

use nalgebra::{Point3, Vector3};
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::closest_points::closest_points_segment_segment_with_locations_nD;
use parry3d_f64::shape::SegmentPointLocation;

use crate::{Kinematics, Link, LinkCapsules};

/// A capsule in the base frame: the points within `radius` of the segment `a`-`b` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldCapsule {
    pub a: Vector3<f64>,
    pub b: Vector3<f64>,
    pub radius: f64,
}

impl WorldCapsule {
    /// The centre and radius of a sphere holding the capsule.
    #[inline]
    pub fn bounding_sphere(&self) -> (Vector3<f64>, f64) {
        (
            (self.a + self.b) * 0.5,
            0.5 * (self.b - self.a).norm() + self.radius,
        )
    }
}

/// The distance between two capsules and where it is taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairDistance {
    /// Surface to surface (m); negative when they overlap (minus the penetration depth).
    pub distance: f64,
    /// The closest points of the two axes: on the first capsule's (the robot's) and the second's.
    pub axis_first: Vector3<f64>,
    pub axis_second: Vector3<f64>,
    /// Unit normal from the second capsule towards the first: moving the first along it
    /// increases the distance at rate 1.
    pub normal: Vector3<f64>,
}

impl PairDistance {
    /// The witness points on the two surfaces (inside the other capsule when they overlap).
    pub fn witnesses(&self, first_radius: f64, second_radius: f64) -> (Vector3<f64>, Vector3<f64>) {
        (
            self.axis_first - self.normal * first_radius,
            self.axis_second + self.normal * second_radius,
        )
    }
}

#[inline]
fn pvec(v: &Vector3<f64>) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

#[inline]
fn param(loc: &SegmentPointLocation) -> f64 {
    match *loc {
        SegmentPointLocation::OnVertex(0) => 0.0,
        SegmentPointLocation::OnVertex(_) => 1.0,
        SegmentPointLocation::OnEdge([_, s]) => s,
    }
}

/// The distance between capsules `p` and `q`, with its witnesses and normal.
#[inline]
pub fn capsule_distance(p: &WorldCapsule, q: &WorldCapsule) -> PairDistance {
    let (pa, pb, qa, qb) = (pvec(&p.a), pvec(&p.b), pvec(&q.a), pvec(&q.b));
    let (lp, lq) = closest_points_segment_segment_with_locations_nD((&pa, &pb), (&qa, &qb));
    let (s, t) = (param(&lp), param(&lq));
    let on_p = p.a + (p.b - p.a) * s;
    let on_q = q.a + (q.b - q.a) * t;
    let d = on_p - on_q;
    let axis = d.norm();
    let normal = if axis > 1e-12 {
        d / axis
    } else {
        // the axes touch: any direction across both is a separating direction of the surfaces
        let c = (p.b - p.a).cross(&(q.b - q.a));
        if c.norm() > 1e-12 {
            c.normalize()
        } else {
            let u = p.b - p.a;
            let any = if u.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            let n = u.cross(&any);
            if n.norm() > 1e-12 {
                n.normalize()
            } else {
                Vector3::z()
            }
        }
    };
    PairDistance {
        distance: axis - p.radius - q.radius,
        axis_first: on_p,
        axis_second: on_q,
        normal,
    }
}

/// A lower bound on the distance of two capsules from their bounding spheres (cheap).
#[inline]
pub fn lower_bound(p: &WorldCapsule, q: &WorldCapsule) -> f64 {
    let (cp, rp) = p.bounding_sphere();
    let (cq, rq) = q.bounding_sphere();
    (cp - cq).norm() - rp - rq
}

/// Most robot capsules the proximity query holds.
pub const MAX_ROBOT_CAPSULES: usize = 16;

/// The robot's capsules with the link each is fixed to, placed in the base frame per cycle.
#[derive(Debug, Clone)]
pub struct RobotCapsules {
    links: [Link; MAX_ROBOT_CAPSULES],
    local: [(Vector3<f64>, Vector3<f64>, f64); MAX_ROBOT_CAPSULES],
    world: [WorldCapsule; MAX_ROBOT_CAPSULES],
    len: usize,
}

impl RobotCapsules {
    /// From a collision model (the first [`MAX_ROBOT_CAPSULES`] capsules).
    pub fn new(model: &LinkCapsules) -> Self {
        let zero = WorldCapsule {
            a: Vector3::zeros(),
            b: Vector3::zeros(),
            radius: 0.0,
        };
        let mut r = RobotCapsules {
            links: [Link::Link0; MAX_ROBOT_CAPSULES],
            local: [(Vector3::zeros(), Vector3::zeros(), 0.0); MAX_ROBOT_CAPSULES],
            world: [zero; MAX_ROBOT_CAPSULES],
            len: 0,
        };
        for c in model.capsules.iter().take(MAX_ROBOT_CAPSULES) {
            r.links[r.len] = c.link;
            r.local[r.len] = (c.a, c.b, c.radius);
            r.len += 1;
        }
        r
    }

    /// The Panda's arm, links 0 to 7 (the shipped collision model).
    pub fn panda() -> Self {
        Self::new(&LinkCapsules::panda())
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The link capsule `i` is fixed to.
    pub fn link(&self, i: usize) -> Link {
        self.links[i]
    }

    /// Places every capsule for the kinematics `kin`.
    pub fn update(&mut self, kin: &Kinematics) {
        for i in 0..self.len {
            let f = kin.frame(self.links[i]);
            let (a, b, r) = self.local[i];
            self.world[i] = WorldCapsule {
                a: (f * Point3::from(a)).coords,
                b: (f * Point3::from(b)).coords,
                radius: r,
            };
        }
    }

    /// The capsules as last placed.
    pub fn world(&self) -> &[WorldCapsule] {
        &self.world[..self.len]
    }
}

/// One robot-body pair's distance, named by index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    pub robot: usize,
    pub body: usize,
    pub pair: PairDistance,
}

/// Calls `each` with every robot-body pair whose distance may be below `cutoff` (computed
/// exactly), and returns the smallest distance found, or the smallest lower bound when every
/// pair was skipped (so the result is never above the true minimum by more than the spheres'
/// slack, and never missing).
pub fn for_each_pair(
    robot: &[WorldCapsule],
    body: &[WorldCapsule],
    cutoff: f64,
    mut each: impl FnMut(&Closest),
) -> f64 {
    let mut min = f64::INFINITY;
    for (i, r) in robot.iter().enumerate() {
        for (j, h) in body.iter().enumerate() {
            let lb = lower_bound(r, h);
            if lb > cutoff {
                min = min.min(lb);
                continue;
            }
            let pair = capsule_distance(r, h);
            min = min.min(pair.distance);
            each(&Closest {
                robot: i,
                body: j,
                pair,
            });
        }
    }
    min
}

/// The closest robot-body pair, exactly (no cut-off).
pub fn closest_pair(robot: &[WorldCapsule], body: &[WorldCapsule]) -> Option<Closest> {
    let mut best: Option<Closest> = None;
    let mut bound = f64::INFINITY;
    for_each_pair(robot, body, f64::INFINITY, |c| {
        if c.pair.distance < bound {
            bound = c.pair.distance;
            best = Some(*c);
        }
    });
    best
}
