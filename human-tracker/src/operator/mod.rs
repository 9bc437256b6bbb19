//! The simulated operator as a person: a body of the suit's 17 segments standing in front of
//! the handle (following it as it moves, as someone guiding a tool steps with it), both
//! hands on the handle, each arm reaching its hand by a two-link solution with the elbow
//! down and out. Its capsules are published like any tracked person's, and its node answers
//! every robot state with the hands' wrench (`twin_world::Operator`). The loop is pure
//! ([`OperatorLoop`]: the ideal runner drives it without zenoh); its node is [`run`] (feature `node`).

use crate::body::PerSegment;
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use twin_model::Pose;
use twin_protocol::{due_at, BodyCapsules, OperatorWrench, RobotState, Stamp};
use twin_world::{Operator, OperatorSpec, Scenario};

use crate::body::{BodyError, BodyModel, Segment, SegmentCapsule};
use crate::recording::{capsules_of, SuitFrame};

/// The operator's body frames per second (a suit's rate).
pub const BODY_RATE_HZ: f64 = 30.0;

/// Half the distance between the two hands on the handle (m).
pub const HANDS_APART_M: f64 = 0.08;

/// The operator's body: the suit's geometry for their stature, placed in front of the handle.
#[derive(Debug, Clone)]
pub struct OperatorBody {
    body: BodyModel,
    spec: OperatorSpec,
    caps: PerSegment<SegmentCapsule>,
}

impl OperatorBody {
    pub fn new(spec: &OperatorSpec) -> Result<Self, BodyError> {
        Ok(OperatorBody {
            body: BodyModel::from_height(spec.height_m)?,
            spec: spec.clone(),
            caps: [SegmentCapsule::default(); Segment::COUNT],
        })
    }

    /// The operator's body model.
    pub fn body(&self) -> &BodyModel {
        &self.body
    }

    /// Where the suit frame stands for a grip at `grip` (base frame): its floor point
    /// `stand_m` in front of the grip (+x), facing the robot (-x).
    pub fn placement(&self, grip: &Vector3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(grip.x + self.spec.stand_m, grip.y, self.spec.floor_z_m),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        )
    }

    /// The body's frame (suit frame) with both hands at the grip (base frame) and the suit's
    /// placement.
    pub fn frame(&self, grip: &Vector3<f64>, t: f64) -> (Isometry3<f64>, SuitFrame) {
        let placement = self.placement(grip);
        let g = placement.inverse() * Point3::from(*grip);
        let root = self.body.segment(Segment::Pelvis).origin_in_parent;
        let mut orientations = [UnitQuaternion::identity(); Segment::COUNT];
        let standing = SuitFrame::from_orientations(&self.body, t, root, orientations);
        for (upper, fore, hand, side) in [
            (
                Segment::LeftUpperArm,
                Segment::LeftForeArm,
                Segment::LeftHand,
                1.0,
            ),
            (
                Segment::RightUpperArm,
                Segment::RightForeArm,
                Segment::RightHand,
                -1.0,
            ),
        ] {
            let shoulder = standing.positions[upper.index()];
            let l1 = self.body.segment(fore).origin_in_parent.norm();
            let l2 = self.body.segment(hand).origin_in_parent.norm();
            let palm = 0.5 * self.body.segment(hand).b.norm();
            let target = g.coords + Vector3::new(0.0, side * HANDS_APART_M, 0.0);
            let (elbow, wrist) = reach(&shoulder, &target, l1, l2, palm, side);
            let down = -Vector3::z();
            let ua = UnitQuaternion::from_rotation_matrix(&turn(&down, &(elbow - shoulder)));
            let fa = UnitQuaternion::from_rotation_matrix(&turn(&down, &(wrist - elbow)));
            // the hand from the wrist to the handle: its palm (the middle of its capsule) on
            // the grip, as a hand holding a handle has it (and a suit's calibration takes it)
            let ha = UnitQuaternion::from_rotation_matrix(&turn(&down, &(target - wrist)));
            orientations[upper.index()] = ua;
            orientations[fore.index()] = fa;
            orientations[hand.index()] = ha;
        }
        (
            placement,
            SuitFrame::from_orientations(&self.body, t, root, orientations),
        )
    }

    /// The body's capsules (base frame) into `msg` (its capsule buffer reused).
    pub fn capsules_into(&mut self, grip: &Vector3<f64>, t: f64, msg: &mut BodyCapsules) {
        let (placement, frame) = self.frame(grip, t);
        capsules_of(&self.body, &frame, &placement, &mut self.caps);
        msg.capsules.clear();
        msg.capsules
            .extend(self.caps.iter().map(twin_types::BodyCapsule::from));
    }
}

/// The shortest turn from `a` to `b`.
fn turn(a: &Vector3<f64>, b: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::rotation_between(a, b)
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
}

/// A two-link arm from `shoulder` (upper arm `l1`, forearm `l2`) reaching with the palm, `palm`
/// past the wrist, to `target`: the elbow down and out to the arm's side (`side` +1 left, -1
/// right, suit frame); a target out of reach is reached for with the arm straight.
fn reach(
    shoulder: &Vector3<f64>,
    target: &Vector3<f64>,
    l1: f64,
    l2: f64,
    palm: f64,
    side: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let to = target - shoulder;
    let u = if to.norm() > 1e-9 {
        to.normalize()
    } else {
        -Vector3::z()
    };
    let wrist_d = (to.norm() - palm).clamp((l1 - l2).abs() + 1e-3, l1 + l2 - 1e-6);
    let cos_a = ((l1 * l1 + wrist_d * wrist_d - l2 * l2) / (2.0 * l1 * wrist_d)).clamp(-1.0, 1.0);
    let pole = Vector3::new(0.0, 0.4 * side, -1.0);
    let p = pole - u * pole.dot(&u);
    let p = if p.norm() > 1e-9 {
        p.normalize()
    } else {
        Vector3::new(0.0, side, 0.0)
    };
    let elbow = shoulder + l1 * (cos_a * u + (1.0 - cos_a * cos_a).sqrt() * p);
    (elbow, shoulder + u * wrist_d)
}

/// The flange's pose in a robot state.
pub fn flange_of(state: &RobotState) -> Pose {
    let [x, y, z, w] = state.flange_orientation;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    Pose::from_parts(
        Translation3::from(Vector3::from(state.flange_position)),
        q.to_rotation_matrix(),
    )
}

/// The operator in the loop: their hands' wrench answering each state, their body when a
/// frame is due. Pure; the node and the ideal runner drive it.
pub struct OperatorLoop {
    operator: Option<Operator>,
    spec: OperatorSpec,
    grip_local: Vector3<f64>,
    body: OperatorBody,
    msg: BodyCapsules,
    frames: u64,
    /// The last state's answer, for a state sent again.
    wrench: Option<OperatorWrench>,
}

/// What the operator answers one state with.
pub struct OperatorAnswer<'a> {
    pub wrench: OperatorWrench,
    /// Their body, when a frame is due.
    pub body: Option<&'a BodyCapsules>,
}

impl OperatorLoop {
    /// The operator of a scenario (`None` without one).
    pub fn of(scenario: &Scenario) -> Result<Option<Self>, BodyError> {
        let Some(spec) = &scenario.operator else {
            return Ok(None);
        };
        let tool = scenario.tool.clone().unwrap_or_default().tool();
        let mut msg = crate::replay::Replay::message(&spec.id);
        msg.capsules.reserve(Segment::COUNT);
        Ok(Some(OperatorLoop {
            operator: None,
            spec: spec.clone(),
            grip_local: tool.grip,
            body: OperatorBody::new(spec)?,
            msg,
            frames: 0,
            wrench: None,
        }))
    }

    /// The person id the body is published under.
    pub fn id(&self) -> &str {
        &self.spec.id
    }

    /// Answers the state at time `t` with seq `seq` and the flange at `flange`, its messages
    /// stamped `stamp` (the node's clock); the body when its next frame is due at `t` (the
    /// first at once).
    pub fn answer(&mut self, seq: u64, stamp: Stamp, t: f64, flange: &Pose) -> OperatorAnswer<'_> {
        let grip_local = self.grip_local;
        let spec = &self.spec;
        let op = self
            .operator
            .get_or_insert_with(|| Operator::new(spec, grip_local, flange).taking_hold_at(t));
        let out = op.step(t, flange);
        let wrench = OperatorWrench {
            seq,
            stamp,
            time_s: t,
            force: [out.wrench[0], out.wrench[1], out.wrench[2]],
            torque: [out.wrench[3], out.wrench[4], out.wrench[5]],
            target: out.target.into(),
            grip: out.grip.into(),
        };
        self.wrench = Some(wrench);
        let due = self.frames as f64 / BODY_RATE_HZ;
        let body = if due_at(t, due) {
            self.body.capsules_into(&out.grip, t, &mut self.msg);
            self.msg.seq = self.frames;
            self.msg.stamp = stamp;
            self.msg.time_s = t;
            self.msg.recording_time_s = t;
            self.frames += 1;
            self.msg.next_time_s = self.frames as f64 / BODY_RATE_HZ;
            Some(&self.msg)
        } else {
            None
        };
        OperatorAnswer { wrench, body }
    }

    /// The wrench of the last state answered, if any (for the same state sent again).
    pub fn last_wrench(&self) -> Option<&OperatorWrench> {
        self.wrench.as_ref()
    }

    /// The last body published (for repeats to a late subscriber), if any.
    pub fn last_body(&self) -> Option<&BodyCapsules> {
        (self.frames > 0).then_some(&self.msg)
    }
}

#[cfg(feature = "node")]
mod node;
#[cfg(feature = "node")]
pub use node::{main_with, run, OperatorArgs, OperatorStats};
