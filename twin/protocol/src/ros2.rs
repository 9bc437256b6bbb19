//! The contract's messages as ROS 2 message definitions (`.msg`, in MCAP's `ros2msg` schema
//! encoding), so that tools which decode ROS 2 CDR by its definition (Foxglove, the Python
//! `mcap-ros2-support` and `rosbags` packages) read every field of a recording with no code of
//! ours.
//!
//! Each definition spells the layout [`crate::Message::write`] produces, field for field. The
//! flat messages' definitions follow from the same table as their write and read
//! (`message!`, in the crate's `layout` module); the four whose layouts nest are spelt here. A
//! message whose layout starts with a ROS 2 message ([`crate::Message::ROS2_PREFIX`]) starts
//! with that message's fields, and the twin's own fields follow under their own names. The
//! enums travel as `uint8`; their values are listed in comments beside the field. Nested types
//! follow the main definition, each after a line of 80 `=` and `MSG: package/Type`, as MCAP's
//! `ros2msg` encoding asks.

/// A message's ROS 2 type name and its definition with every nested type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ros2Schema {
    /// `twin_msgs/msg/RobotState`, ...
    pub name: &'static str,
    /// The `.msg` text, nested types appended.
    pub definition: &'static str,
}

// the messages whose layout is one flat table (`message!`): their definitions follow from it
pub use crate::live::LIVE_STATUS;
pub use crate::messages::{DIAGNOSTICS, JOINT_VELOCITY_COMMAND};
pub use crate::services::{RECOVERY_REPLY, SCENARIO_REPLY};
pub use crate::torque::{JOINT_TORQUES, JOINT_TORQUE_COMMAND};
pub use crate::world::OPERATOR_WRENCH;

/// `twin.RobotState/1`: `sensor_msgs/msg/JointState`, then the twin's state.
pub const ROBOT_STATE: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/RobotState",
    definition: with_header!(
        "# twin.RobotState/1: sensor_msgs/msg/JointState's fields, then the twin's own\n\
         std_msgs/Header header\n\
         string[] name\n\
         float64[] position\n\
         float64[] velocity\n\
         float64[] effort\n\
         uint64 seq\n\
         float64 time_s\n\
         float64[7] dq_c\n\
         float64[7] ddq_c\n\
         float64[3] flange_position\n\
         float64[4] flange_orientation\n\
         # 0 idle, 1 move, 2 reflex\n\
         uint8 mode\n\
         # libfranka's errors: 0 none, 1 joint_motion_generator_position_limits_violation,\n\
         # 2 ..._velocity_limits_violation, 3 ..._velocity_discontinuity,\n\
         # 4 ..._acceleration_discontinuity, 5 communication_constraints_violation\n\
         uint8 error\n\
         # 0 real time, 1 lockstep\n\
         uint8 stepping\n\
         uint32 missed_cycles\n\
         uint64 last_command_seq\n"
    ),
};

/// `twin.Wrench/1`: `geometry_msgs/msg/WrenchStamped`, then the sequence number.
pub const WRENCH: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/Wrench",
    definition: with_header!(
        "# twin.Wrench/1: geometry_msgs/msg/WrenchStamped's fields, then the twin's own\n",
        "std_msgs/Header header\n",
        "geometry_msgs/Wrench wrench\n",
        "uint64 seq\n",
        sep!(),
        "MSG: geometry_msgs/Wrench\n",
        "geometry_msgs/Vector3 force\n",
        "geometry_msgs/Vector3 torque\n",
        sep!(),
        "MSG: geometry_msgs/Vector3\n",
        "float64 x\n",
        "float64 y\n",
        "float64 z\n",
    ),
};

/// `twin.Obstacles/1`.
pub const OBSTACLES: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/Obstacles",
    definition: with_header!(
        "# twin.Obstacles/1: the simulated world's planes, n . p = offset, in panda_link0\n",
        "std_msgs/Header header\n",
        "uint64 seq\n",
        "float64 time_s\n",
        "twin_msgs/Plane[] planes\n",
        sep!(),
        "MSG: twin_msgs/Plane\n",
        "float64[3] normal\n",
        "float64 offset\n",
    ),
};

/// `twin.BodyCapsules/4`.
pub const BODY_CAPSULES: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/BodyCapsules",
    definition: with_header!(
        "# twin.BodyCapsules/4: one tracked person as capsules in panda_link0 (none: the\n",
        "# person has left)\n",
        "std_msgs/Header header\n",
        "uint64 seq\n",
        "string person\n",
        "float64 time_s\n",
        "float64 recording_time_s\n",
        "# when the next frame is due, on the clock of time_s (inf: none follows)\n",
        "float64 next_time_s\n",
        "# the fastest capsule end point's speed as the tracker measured it, m/s (NaN: none)\n",
        "float64 measured_speed_m_s\n",
        "twin_msgs/Capsule[] capsules\n",
        sep!(),
        "MSG: twin_msgs/Capsule\n",
        twin_types::segment_msg_comment!(),
        "uint8 segment\n",
        "float64[3] a\n",
        "float64[3] b\n",
        "float64 radius\n",
    ),
};

/// The ROS 2 schema of a contract type (`twin.RobotState`, without the version).
pub fn schema_of(twin_type: &str) -> Option<Ros2Schema> {
    crate::ros2_schema_of(twin_type)
}

/// Every schema, in the contract's order, for tests and documentation.
pub const ALL: [Ros2Schema; crate::ROS2_SCHEMAS.len()] = crate::ROS2_SCHEMAS;
