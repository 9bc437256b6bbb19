//! The human-distance cost: the whole arm kept away from tracked people, every robot link
//! capsule against every body capsule, with the closest pair for the diagnostics and SSM.

use arrayvec::ArrayVec;
use nalgebra::Vector3;
use twin_model::proximity::{RobotCapsules, WorldCapsule, MAX_ROBOT_CAPSULES};
use twin_model::{capsule_distance, Kinematics, Link, Panda, Vector7};
use twin_types::{BodyCapsule, Segment};

use super::{Cost, CostEval};

/// People the human-distance cost holds at most: the documented maximum of a cell (a person
/// beyond it is never ignored: the controller counts them as not held and stops the arm).
pub const MAX_PEOPLE: usize = 16;

/// Body capsules the human-distance cost holds at most: [`MAX_PEOPLE`] people of the suit's
/// [`Segment::COUNT`] segments (a person with more capsules takes more of the room).
pub const MAX_TRACKED_CAPSULES: usize = MAX_PEOPLE * Segment::COUNT;

/// A person the human-distance cost could not hold (its people or capsules full); nothing of
/// them was added.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the human-distance cost holds {MAX_PEOPLE} people and {MAX_TRACKED_CAPSULES} capsules: a person of {capsules} capsules does not fit beside the {held_people} people ({held_capsules} capsules) held")]
pub struct PersonNotHeld {
    pub capsules: usize,
    pub held_people: usize,
    pub held_capsules: usize,
}

/// One body capsule of the human-distance cost: where it is, and whose segment it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPart {
    pub capsule: WorldCapsule,
    /// The person's index (in the order they were added) and the segment
    /// ([`twin_types::Segment`]).
    pub person: u8,
    pub segment: Segment,
    /// How much of the capsule's radius is the growth of a person not seen for a while (m;
    /// zero while tracked): the distance to where they were last seen is the pair's distance
    /// plus this.
    pub grown_m: f64,
}

/// The closest robot-human pair of one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPair {
    /// Surface distance (m), negative in penetration.
    pub distance: f64,
    /// The robot capsule's link, and the body part.
    pub link: Link,
    pub part: BodyPart,
    /// The closest point of the robot capsule's axis (base frame), and the unit normal from
    /// the body towards it: the point's velocity along `-normal` is its approach speed.
    pub robot_point: Vector3<f64>,
    pub normal: Vector3<f64>,
}

/// w(q) = -(smooth minimum of the robot-human capsule distances): the whole arm kept away from
/// tracked people. The smooth minimum is `-ln(sum exp(-beta d_i)) / beta` over every pair
/// within `cutoff` (beta the `sharpness`, 1/m; it tends to the minimum as beta grows), and its
/// gradient is exact: `sum softmax_i n_i^T J_p(p_i)` with n_i the pair's normal and J_p the
/// positional Jacobian at the robot-side axis point p_i (the distance's derivative along any
/// motion of the link is the normal's component of that point's velocity). The clearance on
/// which the activation (3.20)-(3.21) runs is the smallest distance itself. The base capsule
/// (link 0) cannot move and is left out of the cost; the report counts it.
#[derive(Debug, Clone)]
pub struct HumanDistance {
    robot: RobotCapsules,
    parts: ArrayVec<BodyPart, MAX_TRACKED_CAPSULES>,
    /// Each part's bounding sphere, computed once when the person is added (the cull's
    /// lower bounds then cost one square root a pair).
    spheres: ArrayVec<Sphere, MAX_TRACKED_CAPSULES>,
    /// Per person: a sphere holding all its capsules, and its range in `parts`.
    groups: ArrayVec<(Sphere, usize, usize), MAX_PEOPLE>,
    people: u8,
    /// Smooth-minimum sharpness beta (1/m).
    pub sharpness: f64,
    /// Pairs whose bounding spheres are farther apart than this (m) are skipped.
    pub cutoff: f64,
}

impl Default for HumanDistance {
    fn default() -> Self {
        Self::new(RobotCapsules::panda())
    }
}

impl HumanDistance {
    /// No people yet; sharpness 40 /m (pairs 5 cm farther than the closest weigh e^-2 as much),
    /// cut-off 0.6 m (beyond the activation's default 0.25 m).
    pub fn new(robot: RobotCapsules) -> Self {
        HumanDistance {
            robot,
            parts: ArrayVec::new(),
            spheres: ArrayVec::new(),
            groups: ArrayVec::new(),
            people: 0,
            sharpness: 40.0,
            cutoff: 0.6,
        }
    }

    /// Forgets every person (keeps the room).
    pub fn clear(&mut self) {
        self.parts.clear();
        self.spheres.clear();
        self.groups.clear();
        self.people = 0;
    }

    /// Adds one person's capsules (base frame), whole or not at all: a person who does not fit
    /// (past [`MAX_PEOPLE`] or [`MAX_TRACKED_CAPSULES`]) is an error the caller must act on.
    pub fn push_person(&mut self, capsules: &[BodyCapsule]) -> Result<(), PersonNotHeld> {
        self.push_person_without(capsules, &[])
    }

    /// [`HumanDistance::push_person`] leaving out the capsules of the segments in `skip` (a
    /// hand-guiding operator's hands and forearms, which touch the handle by design).
    pub fn push_person_without(
        &mut self,
        capsules: &[BodyCapsule],
        skip: &[Segment],
    ) -> Result<(), PersonNotHeld> {
        self.push_person_grown(capsules, skip, 0.0)
    }

    /// [`HumanDistance::push_person_without`] with every capsule's radius grown by `grow_m`:
    /// where a person not seen for a while may be by now (see
    /// [`crate::people::unseen_growth_m`]).
    pub fn push_person_grown(
        &mut self,
        capsules: &[BodyCapsule],
        skip: &[Segment],
        grow_m: f64,
    ) -> Result<(), PersonNotHeld> {
        let grow_m = if grow_m.is_finite() {
            grow_m.max(0.0)
        } else {
            0.0
        };
        let kept = |c: &&BodyCapsule| !skip.contains(&c.segment);
        let n = capsules.iter().filter(kept).count();
        if n == 0 {
            return Ok(());
        }
        if self.groups.is_full() || self.parts.remaining_capacity() < n {
            return Err(PersonNotHeld {
                capsules: n,
                held_people: self.groups.len(),
                held_capsules: self.parts.len(),
            });
        }
        let person = self.people;
        self.people = self.people.saturating_add(1);
        let start = self.parts.len();
        for c in capsules.iter().filter(kept) {
            let capsule = WorldCapsule {
                a: Vector3::from(c.a),
                b: Vector3::from(c.b),
                radius: c.radius + grow_m,
            };
            self.spheres.push(Sphere::of(&capsule));
            self.parts.push(BodyPart {
                capsule,
                person,
                segment: c.segment,
                grown_m: grow_m,
            });
        }
        // the person's bounding sphere (as a capsule of zero length) for a cull in bulk
        let mine = &self.parts[start..];
        if !mine.is_empty() {
            let n = mine.len() as f64;
            let c = mine
                .iter()
                .map(|p| (p.capsule.a + p.capsule.b) * 0.5)
                .sum::<Vector3<f64>>()
                / n;
            let r = mine
                .iter()
                .map(|p| {
                    ((p.capsule.a - c).norm().max((p.capsule.b - c).norm())) + p.capsule.radius
                })
                .fold(0.0, f64::max);
            // (as the bounding sphere of a zero-length capsule at c of radius r, exactly)
            self.groups.push((
                Sphere {
                    centre: c,
                    radius: r,
                },
                start,
                self.parts.len(),
            ));
        }
        Ok(())
    }

    /// People held.
    pub fn people_held(&self) -> usize {
        self.people as usize
    }

    /// The body parts held.
    pub fn parts(&self) -> &[BodyPart] {
        &self.parts
    }

    /// The robot's capsules placed at `kin`, with their bounding spheres.
    fn placed(&self, kin: &Kinematics) -> Placed {
        let mut capsules = self.robot.clone();
        capsules.update(kin);
        let mut spheres = [Sphere::default(); MAX_ROBOT_CAPSULES];
        for (s, c) in spheres.iter_mut().zip(capsules.world()) {
            *s = Sphere::of(c);
        }
        Placed { capsules, spheres }
    }

    /// The closest robot-human pair at `kin` over every capsule, the base included (exact, no
    /// cut-off); `None` with nobody tracked.
    pub fn closest(&self, kin: &Kinematics) -> Option<ClosestPair> {
        self.closest_placed(&self.placed(kin))
    }

    /// [`HumanDistance::closest`] of the robot placed as `r`.
    fn closest_placed(&self, r: &Placed) -> Option<ClosestPair> {
        let mut best: Option<ClosestPair> = None;
        for i in 0..r.capsules.len() {
            for (sphere, from, to) in &self.groups {
                // a person, then a capsule, whose bounding spheres are farther than the best
                // pair so far cannot hold a closer one
                if best.is_some_and(|b| r.spheres[i].gap(sphere) >= b.distance) {
                    continue;
                }
                self.offer_parts(&mut best, r, i, *from..*to);
            }
        }
        best
    }

    /// Offers every part in `range` not culled by its bounding sphere against `best`.
    fn offer_parts(
        &self,
        best: &mut Option<ClosestPair>,
        r: &Placed,
        i: usize,
        range: std::ops::Range<usize>,
    ) {
        let (rc, rs) = (&r.capsules.world()[i], &r.spheres[i]);
        for (part, sphere) in self.parts[range.clone()].iter().zip(&self.spheres[range]) {
            if best.is_some_and(|b| rs.gap(sphere) >= b.distance) {
                continue;
            }
            self.offer(best, rc, r.capsules.link(i), part);
        }
    }

    /// Each held person's closest pair at `kin` (in the order they were added), over every
    /// robot capsule, the base included: what speed and separation monitoring weighs person
    /// by person, each at their own speed.
    pub fn closest_of_each(&self, kin: &Kinematics, out: &mut ArrayVec<ClosestPair, MAX_PEOPLE>) {
        out.clear();
        let r = self.placed(kin);
        for (sphere, from, to) in &self.groups {
            let mut best: Option<ClosestPair> = None;
            for i in 0..r.capsules.len() {
                if best.is_some_and(|b| r.spheres[i].gap(sphere) >= b.distance) {
                    continue;
                }
                self.offer_parts(&mut best, &r, i, *from..*to);
            }
            if let Some(b) = best {
                out.push(b);
            }
        }
    }

    /// Keeps the pair of `rc` and `part` in `best` if it is closer.
    fn offer(
        &self,
        best: &mut Option<ClosestPair>,
        rc: &WorldCapsule,
        link: Link,
        part: &BodyPart,
    ) {
        let pair = capsule_distance(rc, &part.capsule);
        if best.is_none_or(|b| pair.distance < b.distance) {
            *best = Some(ClosestPair {
                distance: pair.distance,
                link,
                part: *part,
                robot_point: pair.axis_first,
                normal: pair.normal,
            });
        }
    }
}

/// A capsule's bounding sphere, as [`WorldCapsule::bounding_sphere`] computes it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Sphere {
    centre: Vector3<f64>,
    radius: f64,
}

impl Sphere {
    fn of(c: &WorldCapsule) -> Self {
        let (centre, radius) = c.bounding_sphere();
        Sphere { centre, radius }
    }

    /// The lower bound of the distance of the capsules in `self` and `other`:
    /// [`twin_model::proximity::lower_bound`] to the bit, from spheres computed once.
    #[inline]
    fn gap(&self, other: &Sphere) -> f64 {
        (self.centre - other.centre).norm() - self.radius - other.radius
    }
}

/// The robot placed for one evaluation, with its capsules' bounding spheres.
struct Placed {
    capsules: RobotCapsules,
    spheres: [Sphere; MAX_ROBOT_CAPSULES],
}

/// Pairs weighing less than e^-WEIGHT_SPAN of the closest in the smooth minimum are left out
/// (their share is below 3e-9).
const WEIGHT_SPAN: f64 = 20.0;

/// Pairs kept between the two passes without recomputing them: every pair of ten people
/// crowding the arm (10 x 17 capsules x 9 moving robot capsules); past it pass 2 computes them
/// again. 2048 pairs of 64 bytes: 128 KiB of stack.
const PAIR_ROOM: usize = 1024;

/// How far (m) a pair's lower bound must lie beyond the smooth minimum's span before the pair
/// is skipped unseen: far more than the rounding by which a computed distance can fall below
/// its bound, so a skipped pair is one whose weight would have been left out anyway.
const SPAN_MARGIN: f64 = 1e-6;

impl Cost for HumanDistance {
    fn evaluate(&self, _: &Panda, kin: &Kinematics, _: &Vector7) -> CostEval {
        self.evaluate_with_closest(kin).0
    }
}

impl HumanDistance {
    /// The cost and, from the same distances, the closest pair over every capsule (what
    /// [`HumanDistance::closest`] returns): the cost's own pass already has every moving
    /// link's pairs within the cut-off exactly, so only the fixed base's pairs are added (and
    /// everything, when no pair is within the cut-off).
    pub fn evaluate_with_closest(&self, kin: &Kinematics) -> (CostEval, Option<ClosestPair>) {
        let r = self.placed(kin);
        let mut best: Option<ClosestPair> = None;
        let eval = self.evaluate_placed(kin, &r, &mut best);
        let best = match best {
            // a culled pair (its lower bound past the cut-off) may be closer than one past it
            Some(b) if b.distance > self.cutoff => self.closest_placed(&r),
            None if !self.parts.is_empty() => self.closest_placed(&r),
            found => {
                // the base's pairs, which the cost leaves out
                let mut best = found;
                for i in 0..r.capsules.len() {
                    if r.capsules.link(i).moving_joints() == 0 {
                        self.offer_parts(&mut best, &r, i, 0..self.parts.len());
                    }
                }
                best
            }
        };
        (eval, best)
    }

    /// The cost at the placed robot `r`; `best` gets the closest moving pair within the
    /// cut-off (none if no pair is within it).
    fn evaluate_placed(
        &self,
        kin: &Kinematics,
        r: &Placed,
        best: &mut Option<ClosestPair>,
    ) -> CostEval {
        let beta = self.sharpness.max(1e-6);
        // pass 1: every pair within the cut-off, exactly, kept (up to PAIR_ROOM) for pass 2;
        // a pair whose bound lies beyond the span of the smallest distance so far can neither
        // be the minimum nor weigh in pass 2, and is not computed
        let reach = WEIGHT_SPAN / beta + SPAN_MARGIN;
        let (mut m, mut bound) = (f64::INFINITY, f64::INFINITY);
        let mut kept: ArrayVec<(f64, Vector3<f64>, Vector3<f64>, u8), PAIR_ROOM> = ArrayVec::new();
        let mut overflow = false;
        for (i, rc) in r.capsules.world().iter().enumerate() {
            let joints = r.capsules.link(i).moving_joints();
            if joints == 0 {
                continue;
            }
            let rs = &r.spheres[i];
            // a person, then a part: past the cut-off (its bound kept for the clearance) or
            // beyond the span of the smallest distance so far, not computed
            let culled = |sphere: &Sphere, bound: &mut f64, m: f64| {
                let lb = rs.gap(sphere);
                if lb > self.cutoff {
                    *bound = bound.min(lb);
                }
                lb > self.cutoff || lb > m + reach
            };
            for (sphere, from, to) in &self.groups {
                if culled(sphere, &mut bound, m) {
                    continue;
                }
                let parts = self.parts[*from..*to].iter().zip(&self.spheres[*from..*to]);
                for (part, sphere) in parts {
                    if culled(sphere, &mut bound, m) {
                        continue;
                    }
                    let pair = capsule_distance(rc, &part.capsule);
                    m = m.min(pair.distance);
                    if best.is_none_or(|b| pair.distance < b.distance) {
                        *best = Some(ClosestPair {
                            distance: pair.distance,
                            link: r.capsules.link(i),
                            part: *part,
                            robot_point: pair.axis_first,
                            normal: pair.normal,
                        });
                    }
                    let entry = (pair.distance, pair.normal, pair.axis_first, joints as u8);
                    overflow |= kept.try_push(entry).is_err();
                }
            }
        }
        if !m.is_finite() {
            // nobody within the cut-off: no pull, the clearance a lower bound
            return CostEval {
                value: -bound.min(1e3),
                gradient: Vector7::zeros(),
                clearance: bound,
            };
        }
        // pass 2: the weights exp(-beta (d - m)) of the pairs that count, and per link depth the
        // weighted sums of n and p x n, from which the gradient follows in one sweep:
        // (z_j x (p - o_j)) . n = z_j . (p x n) - z_j . (o_j x n)
        let span = m + WEIGHT_SPAN / beta;
        let mut sum = 0.0;
        let mut by_joints = [(Vector3::zeros(), Vector3::zeros()); 8];
        let mut add = |d: f64, n: &Vector3<f64>, p: &Vector3<f64>, joints: usize| {
            if d > span {
                return;
            }
            let w = (-beta * (d - m)).exp();
            sum += w;
            by_joints[joints].0 += n * w;
            by_joints[joints].1 += p.cross(n) * w;
        };
        if overflow {
            // more pairs than the room: compute them again
            for (i, rc) in r.capsules.world().iter().enumerate() {
                let joints = r.capsules.link(i).moving_joints();
                if joints == 0 {
                    continue;
                }
                for (part, sphere) in self.parts.iter().zip(&self.spheres) {
                    if r.spheres[i].gap(sphere) > span.min(self.cutoff) {
                        continue;
                    }
                    let pair = capsule_distance(rc, &part.capsule);
                    add(pair.distance, &pair.normal, &pair.axis_first, joints);
                }
            }
        } else {
            for (d, n, p, joints) in &kept {
                add(*d, n, p, *joints as usize);
            }
        }
        let mut grad = Vector7::zeros();
        // joint j moves every link that j or more joints move: sum from the tip down
        let (mut n_sum, mut pn_sum) = (Vector3::zeros(), Vector3::zeros());
        for j in (1..=7).rev() {
            n_sum += by_joints[j].0;
            pn_sum += by_joints[j].1;
            let z = kin.joint_axis(j);
            let o = kin.frames[j].translation.vector;
            grad[j - 1] = z.dot(&pn_sum) - z.dot(&o.cross(&n_sum));
        }
        let soft_min = m - sum.ln() / beta;
        CostEval {
            value: -soft_min,
            gradient: -(grad / sum),
            clearance: m,
        }
    }
}
