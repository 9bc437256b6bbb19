//! A tracked person's body: the 17 instrumented segments of a suit (Xsens MVN's, in the suit's
//! order), the capsules a tracker reports for them in the robot's base frame, and when the
//! next report is due.

use serde::{Deserialize, Serialize};

use crate::{Coded, Stamp};

/// Declares [`Segment`] once: its variants, [`Segment::EVERY`] in the same order, and each
/// one's MVN name, which is its identifier.
macro_rules! segments {
    ($($(#[$doc:meta])* $v:ident),+ $(,)?) => {
        /// The 17 instrumented segments, in the suit's order (parents before children).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        #[repr(u8)]
        pub enum Segment {
            $($(#[$doc])* $v,)+
        }

        impl Segment {
            /// How many segments a body has.
            pub const COUNT: usize = [$(Segment::$v,)+].len();

            /// Every segment, in index order (parents before children).
            pub const EVERY: [Segment; Segment::COUNT] = [$(Segment::$v,)+];

            /// Xsens MVN's name of the segment (`Pelvis`, `T8`, `RightUpperArm`, ...).
            pub fn mvn_name(self) -> &'static str {
                match self {
                    $(Segment::$v => stringify!($v),)+
                }
            }
        }

        /// The segments' names in code order as one `.msg` comment line: the ROS 2 schema's,
        /// so that it cannot list them other than the enum does.
        #[macro_export]
        macro_rules! segment_msg_comment {
            () => {
                concat!("# the suit's segment, by its code from 0:", $(" ", stringify!($v),)+ "\n")
            };
        }
    };
}

segments! {
    Pelvis,
    /// The sternum sensor: the thorax.
    T8,
    Head,
    RightShoulder,
    RightUpperArm,
    RightForeArm,
    RightHand,
    LeftShoulder,
    LeftUpperArm,
    LeftForeArm,
    LeftHand,
    RightUpperLeg,
    RightLowerLeg,
    RightFoot,
    LeftUpperLeg,
    LeftLowerLeg,
    LeftFoot,
}

/// One value per segment, indexed by [`Segment::index`] (in [`Segment::EVERY`]'s order).
pub type PerSegment<T> = [T; Segment::COUNT];

impl Coded for Segment {
    const ALL: &'static [Segment] = &Segment::EVERY;
    #[inline]
    fn code(self) -> u8 {
        self as u8
    }
    /// Xsens MVN's name (`RightForeArm`): the name reports and Python use.
    fn name(self) -> &'static str {
        self.mvn_name()
    }
}

impl std::fmt::Display for Segment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.mvn_name())
    }
}

impl Segment {
    /// The segments of a hand-guiding operator that touch the robot by design (their hands
    /// on the handle and the forearms holding them): left out of the avoidance.
    pub const GUIDING: [Segment; 4] = [
        Segment::RightForeArm,
        Segment::RightHand,
        Segment::LeftForeArm,
        Segment::LeftHand,
    ];

    /// Position in [`Segment::EVERY`].
    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }

    /// The segment at `index` in [`Segment::EVERY`], if any.
    pub fn from_index(index: usize) -> Option<Segment> {
        Segment::EVERY.get(index).copied()
    }

    /// The segment of Xsens MVN's name `name`, if it is one of the 17.
    pub fn from_mvn_name(name: &str) -> Option<Segment> {
        Segment::EVERY
            .iter()
            .copied()
            .find(|s| s.mvn_name() == name)
    }

    /// The segment it hangs from (`None` for the pelvis, the root).
    pub fn parent(self) -> Option<Segment> {
        use Segment::*;
        Some(match self {
            Pelvis => return None,
            T8 | RightUpperLeg | LeftUpperLeg => Pelvis,
            Head | RightShoulder | LeftShoulder => T8,
            RightUpperArm => RightShoulder,
            RightForeArm => RightUpperArm,
            RightHand => RightForeArm,
            LeftUpperArm => LeftShoulder,
            LeftForeArm => LeftUpperArm,
            LeftHand => LeftForeArm,
            RightLowerLeg => RightUpperLeg,
            RightFoot => RightLowerLeg,
            LeftLowerLeg => LeftUpperLeg,
            LeftFoot => LeftLowerLeg,
        })
    }

    /// The segment whose origin ends this one's capsule, for the chain segments (thorax to
    /// head, limbs to their next segment); `None` for the pelvis, head, hands and feet.
    pub fn distal(self) -> Option<Segment> {
        use Segment::*;
        Some(match self {
            T8 => Head,
            RightShoulder => RightUpperArm,
            LeftShoulder => LeftUpperArm,
            RightUpperArm => RightForeArm,
            LeftUpperArm => LeftForeArm,
            RightForeArm => RightHand,
            LeftForeArm => LeftHand,
            RightUpperLeg => RightLowerLeg,
            LeftUpperLeg => LeftLowerLeg,
            RightLowerLeg => RightFoot,
            LeftLowerLeg => LeftFoot,
            _ => return None,
        })
    }
}

/// Capsules one body report may carry (17 segments, room for split torsos and props).
pub const MAX_CAPSULES_PER_BODY: usize = 64;

/// Longest person id (a key-expression chunk).
pub const MAX_PERSON_ID: usize = 64;

/// One capsule of a tracked body: the segment `a`-`b` (base frame, m) swept by a sphere of
/// `radius`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyCapsule {
    pub segment: Segment,
    pub a: [f64; 3],
    pub b: [f64; 3],
    pub radius: f64,
}

/// One tracked person's body as capsules in the base frame at one instant, as their tracker
/// reports it (`human/capsules/<person>`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyCapsules {
    /// Frames this person's tracker has published before this one.
    pub seq: u64,
    /// Wall clock when the frame was measured (for ages across machines).
    pub stamp: Stamp,
    /// Who: the tracker's person id (a key-expression chunk).
    pub person: String,
    /// When the frame was measured, on the twin's clock (the robot state's `time_s`) when the
    /// tracker follows the twin, else seconds since the tracker started.
    pub time_s: f64,
    /// Position in the source recording (s).
    pub recording_time_s: f64,
    /// When this person's next frame is due on the clock of `time_s` (s; infinite when no
    /// frame follows): in lockstep a controller at a time `t` with
    /// [`BodyCapsules::superseded_at`] `(t)` knows a newer frame belongs to its cycle and
    /// waits for it, so every layout sees the same frame at the same cycle.
    pub next_time_s: f64,
    /// The fastest capsule end point's speed as the tracker measured it (m/s): a live suit's
    /// own segment velocities; `None` where it measures none (a recording's replay), and the
    /// controller differences the person's last two frames.
    #[serde(default)]
    pub measured_speed_m_s: Option<f64>,
    /// Empty when the tracker says the person has left the cell (they are then no longer
    /// avoided); a tracker that merely stops leaves its last body in place.
    pub capsules: Vec<BodyCapsule>,
}

/// Slack of the frame-due comparison (s): a frame due at `r` is taken from `r - DUE_SLACK_S` on,
/// so that a clock that lands on the frame's time within rounding takes it.
pub const DUE_SLACK_S: f64 = 1e-9;

impl BodyCapsules {
    /// Whether a newer frame of this person is due at time `t` (the clock of `time_s`): the one
    /// comparison the tracker's replay and every controller make, so they agree to the bit.
    #[inline]
    pub fn superseded_at(&self, t: f64) -> bool {
        due_at(t, self.next_time_s)
    }

    /// Whether the tracker said the person has left (no capsules).
    pub fn left(&self) -> bool {
        self.capsules.is_empty()
    }
}

/// Whether a frame due at `due_time` is due at time `t`: `t + DUE_SLACK_S >= due_time`.
#[inline]
pub fn due_at(t: f64, due_time: f64) -> bool {
    t + DUE_SLACK_S >= due_time
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_a_tree_rooted_at_the_pelvis_and_named_as_mvn_names_them() {
        for s in Segment::EVERY {
            assert_eq!(Segment::from_code(s.code()), Some(s));
            assert_eq!(Segment::from_mvn_name(s.mvn_name()), Some(s));
            if let Some(p) = s.parent() {
                assert!(p.index() < s.index(), "{s} before its parent");
            }
        }
        assert_eq!(
            Segment::GUIDING.map(Segment::index),
            [5, 6, 9, 10],
            "the contract's indices of the guiding segments"
        );
    }
}
