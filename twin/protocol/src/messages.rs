//! The messages. Where a ROS 2 message matches, the wire layout starts with that message's
//! exact CDR layout (`sensor_msgs/JointState`, `geometry_msgs/WrenchStamped`) and the twin's
//! own fields follow, so a ROS 2 reader of that type decodes the prefix and ignores the rest.

use serde::{Deserialize, Serialize};

use crate::cdr::{Reader, Writer};
use crate::error::DecodeError;
use crate::{Message, Stamp};
use twin_types::Coded;

/// Joint names as `sensor_msgs/JointState` carries them (franka_ros's names).
pub const JOINT_NAMES: [&str; 7] = [
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
];

/// Frame of the robot state and of every base-frame quantity.
pub const BASE_FRAME: &str = "panda_link0";
/// Frame of the wrist force/torque sensor.
pub const SENSOR_FRAME: &str = "ft_sensor";

pub use twin_types::{CycleStatus, FrankaError, MethodKind, RobotMode, SolverKind, Stepping};

/// Reads a one-byte code of the vocabulary, refusing one that names no value.
pub(crate) fn read_coded<T: Coded>(
    r: &mut Reader<'_>,
    field: &'static str,
) -> Result<T, DecodeError> {
    let value = r.u8()?;
    T::from_code(value).ok_or(DecodeError::InvalidEnum { field, value })
}

pub(crate) fn check_finite(
    message: &'static str,
    field: &'static str,
    v: &[f64],
) -> Result<(), DecodeError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(DecodeError::NonFinite { message, field })
    }
}

pub(crate) fn write_header(w: &mut Writer<'_>, stamp: &Stamp, frame: &str) {
    w.i32(stamp.sec);
    w.u32(stamp.nanosec);
    w.str(frame);
}

pub(crate) fn read_header(r: &mut Reader<'_>) -> Result<Stamp, DecodeError> {
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    let _frame = r.str()?;
    Ok(Stamp { sec, nanosec })
}

/// The robot's state, published every cycle. Starts with `sensor_msgs/JointState`
/// (position = q, velocity = dq, effort empty).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    pub seq: u64,
    pub stamp: Stamp,
    /// Time since the run started (s); 0 until a controller first commands.
    pub time_s: f64,
    pub q: [f64; 7],
    pub dq: [f64; 7],
    /// Last commanded velocity and the acceleration it implies (libfranka's `dq_d`, `ddq_d`).
    pub dq_c: [f64; 7],
    pub ddq_c: [f64; 7],
    pub flange_position: [f64; 3],
    /// Flange orientation as a unit quaternion (x, y, z, w).
    pub flange_orientation: [f64; 4],
    pub mode: RobotMode,
    pub error: FrankaError,
    pub stepping: Stepping,
    /// Consecutive cycles without a command for the current state.
    pub missed_cycles: u32,
    /// Sequence number of the last command applied.
    pub last_command_seq: u64,
}

impl Message for RobotState {
    const TYPE: &'static str = "twin.RobotState";
    const VERSION: u16 = 1;
    const ROS2_PREFIX: Option<&'static str> = Some("sensor_msgs/msg/JointState");

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, BASE_FRAME);
        w.u32(7);
        for n in JOINT_NAMES {
            w.str(n);
        }
        w.f64_seq(&self.q);
        w.f64_seq(&self.dq);
        w.f64_seq(&[]);
        w.u64(self.seq);
        w.f64(self.time_s);
        w.f64s(&self.dq_c);
        w.f64s(&self.ddq_c);
        w.f64s(&self.flange_position);
        w.f64s(&self.flange_orientation);
        w.u8(self.mode.code());
        w.u8(self.error.code());
        w.u8(self.stepping.code());
        w.u32(self.missed_cycles);
        w.u64(self.last_command_seq);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let stamp = read_header(r)?;
        let at = r.position();
        let names = r.seq_len(5)?;
        if names != 7 {
            return Err(DecodeError::Length {
                field: "name",
                at,
                expected: 7,
                got: names,
            });
        }
        for _ in 0..7 {
            r.str()?;
        }
        let q = r.f64_seq_exact::<7>("position")?;
        let dq = r.f64_seq_exact::<7>("velocity")?;
        let effort = r.seq_len(8)?;
        for _ in 0..effort {
            r.f64()?;
        }
        let m = RobotState {
            stamp,
            q,
            dq,
            seq: r.u64()?,
            time_s: r.f64()?,
            dq_c: r.f64s()?,
            ddq_c: r.f64s()?,
            flange_position: r.f64s()?,
            flange_orientation: r.f64s()?,
            mode: read_coded(r, "mode")?,
            error: read_coded(r, "error")?,
            stepping: read_coded(r, "stepping")?,
            missed_cycles: r.u32()?,
            last_command_seq: r.u64()?,
        };
        for (field, v) in [
            ("q", &m.q[..]),
            ("dq", &m.dq[..]),
            ("dq_c", &m.dq_c[..]),
            ("ddq_c", &m.ddq_c[..]),
            ("flange_position", &m.flange_position[..]),
            ("flange_orientation", &m.flange_orientation[..]),
            ("time_s", std::slice::from_ref(&m.time_s)),
        ] {
            check_finite(Self::TYPE, field, v)?;
        }
        Ok(m)
    }
}

message! {
    /// A joint-velocity command (rad/s) answering the robot state `seq`.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct JointVelocityCommand: "twin.JointVelocityCommand" / 1, frame "";
    ros2 JOINT_VELOCITY_COMMAND = "twin_msgs/msg/JointVelocityCommand", "";
    {
        /// The robot state this command answers.
        seq: u64,
        /// Who sends it: the robot follows one controller at a time, as FCI accepts one control
        /// connection; commands of another are refused until the robot is idle again.
        controller_id: u64,
        dq: f64s<7> [finite],
        /// libfranka's `MotionFinished`: the controller hands the robot back (it goes idle).
        finished: bool,
    }
}

/// A wrench in the sensor frame (N, N m). Starts with `geometry_msgs/WrenchStamped`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    pub seq: u64,
    pub stamp: Stamp,
    pub force: [f64; 3],
    pub torque: [f64; 3],
}

impl Message for Wrench {
    const TYPE: &'static str = "twin.Wrench";
    const VERSION: u16 = 1;
    const ROS2_PREFIX: Option<&'static str> = Some("geometry_msgs/msg/WrenchStamped");

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, SENSOR_FRAME);
        w.f64s(&self.force);
        w.f64s(&self.torque);
        w.u64(self.seq);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let stamp = read_header(r)?;
        let force = r.f64s()?;
        let torque = r.f64s()?;
        let m = Wrench {
            stamp,
            force,
            torque,
            seq: r.u64()?,
        };
        check_finite(Self::TYPE, "force", &m.force)?;
        check_finite(Self::TYPE, "torque", &m.torque)?;
        Ok(m)
    }
}

message! {
    /// What the controller did in one cycle.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Diagnostics: "twin.Diagnostics" / 5, frame "";
    ros2 DIAGNOSTICS = "twin_msgs/msg/Diagnostics", ": what the controller did in one cycle";
    {
        /// The robot state this cycle answered.
        seq: u64,
        method: coded<MethodKind> => "# 0 none, 1 gpm, 2 ogpm, 3 nsbm\n",
        status: coded<CycleStatus> => "# 0 optimal, 1 activation_relaxed, 2 task_scaled, 3 projected, 4 safe_stop,\n# 5 rejected_input, 6 stale_input\n",
        solver: coded<SolverKind> => "# 0 none, 1 interval, 2 polygon, 3 clarabel\n",
        /// Activation factor s of (3.20)-(3.21).
        activation: f64,
        /// OGPM / GPM gain k.
        gain: f64,
        /// Null-space dimension; `coefficients[..null_dim]` are NSBM's.
        null_dim: u8,
        coefficients: f64s<6>,
        /// Fraction of the task motion executed (1 unless task scaling was needed).
        task_scale: f64,
        solve_time_us: f64,
        cost: f64,
        clearance: f64,
        manipulability: f64,
        /// The task twist asked for this cycle (base frame, before `task_scale`).
        twist: f64s<6>,
        /// The commanded velocity and its task-only part (without null-space motion).
        dq: f64s<7>,
        dq_task: f64s<7>,
        /// People the controller tracks this cycle.
        people: u8,
        /// Body-capsule messages the controller has received since it started (all people).
        human_frames: u64,
        /// Age of the oldest tracked person's newest capsules (s; 0 with nobody tracked): on the
        /// twin's clock in lockstep, by the wall-clock stamps in real time.
        human_age_s: f64,
        /// The closest robot-human surface distance this cycle over every capsule (m; negative in
        /// contact; infinite with nobody tracked), and its pair: the robot link (0-8, the flange 8)
        /// and the body segment (a [`twin_types::Segment`] code), 255 with nobody.
        human_distance_m: f64,
        closest_link: u8,
        closest_segment: u8,
        /// Tracked people whose newest capsules are older than the controller's limit: it acts as
        /// if they stood where last seen, the activation full on and the task slowed.
        stale_people: u8,
        /// Speed and separation monitoring (ISO/TS 15066): the protective separation distance S_p
        /// this cycle (m; infinite without SSM or nobody tracked), the closest point's speed
        /// towards the person (m/s, negative moving away) and the task scale SSM applied.
        protective_separation_m: f64,
        approach_speed_m_s: f64,
        ssm_scale: f64,
        /// How fast this cycle's null-space motion alone moves the closest robot point away from
        /// the person (m/s, negative towards; 0 with nobody tracked): times the period, the
        /// thesis's "distance increase" (Figure 3.14) for the robot-human distance.
        null_distance_rate_m_s: f64
            => "# m/s the null-space motion moves the closest robot point away from the person\n",
        /// Tracked people the controller could not hold (past its capacity): they may be
        /// anywhere, so the arm is brought to a protective stop while any is counted here.
        people_over_capacity: u8
            => "# tracked people past the controller's capacity (the arm stops while any)\n",
        /// The controller that sent them (its commands' `controller_id`): the robot takes the
        /// diagnostics of the controller it follows only.
        controller_id: u64 => "# the controller that sent them (its commands' controller_id)\n",
    }
    validate(m) {
        if m.null_dim > 6 {
            return Err(DecodeError::InvalidEnum {
                field: "null_dim",
                value: m.null_dim,
            });
        }
    }
}

pub use crate::services::{RecoveryReply, ScenarioReply};
pub use crate::world::{Obstacles, OperatorWrench};
pub use twin_types::{
    due_at, BodyCapsule, BodyCapsules, Plane, Planes, Segment, DUE_SLACK_S, MAX_CAPSULES_PER_BODY,
    MAX_PERSON_ID, MAX_PLANES,
};
