//! The contract's messages as ROS 2 message definitions (`.msg`, in MCAP's `ros2msg` schema
//! encoding), so that tools which decode ROS 2 CDR by its definition (Foxglove, the Python
//! `mcap-ros2-support` and `rosbags` packages) read every field of a recording with no code of
//! ours.
//!
//! Each definition spells the layout [`crate::Message::write`] produces, field for field: a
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

macro_rules! sep {
    () => {
        "================================================================================\n"
    };
}

/// A definition: its parts, then `std_msgs/Header` and `builtin_interfaces/Time`, which every
/// message of the contract starts with.
macro_rules! with_header {
    ($($part:expr),+ $(,)?) => {
        concat!(
            $($part,)+
            sep!(),
            "MSG: std_msgs/Header\n",
            "builtin_interfaces/Time stamp\n",
            "string frame_id\n",
            sep!(),
            "MSG: builtin_interfaces/Time\n",
            "int32 sec\n",
            "uint32 nanosec\n"
        )
    };
}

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

/// `twin.JointVelocityCommand/1`.
pub const JOINT_VELOCITY_COMMAND: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/JointVelocityCommand",
    definition: with_header!(
        "# twin.JointVelocityCommand/1\n\
         std_msgs/Header header\n\
         uint64 seq\n\
         uint64 controller_id\n\
         float64[7] dq\n\
         bool finished\n"
    ),
};

/// `twin.JointTorqueCommand/1`.
pub const JOINT_TORQUE_COMMAND: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/JointTorqueCommand",
    definition: with_header!(
        "# twin.JointTorqueCommand/1: link-side torques without gravity (N m)\n\
         std_msgs/Header header\n\
         uint64 seq\n\
         uint64 controller_id\n\
         float64[7] tau\n\
         bool finished\n"
    ),
};

/// `twin.JointTorques/1`.
pub const JOINT_TORQUES: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/JointTorques",
    definition: with_header!(
        "# twin.JointTorques/1: libfranka's tau_J, tau_J_d, dtau_J, tau_ext_hat_filtered\n\
         std_msgs/Header header\n\
         uint64 seq\n\
         float64[7] tau_j\n\
         float64[7] tau_j_d\n\
         float64[7] dtau_j\n\
         float64[7] tau_ext\n\
         bool controlled\n"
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

/// `twin.Diagnostics/5`.
pub const DIAGNOSTICS: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/Diagnostics",
    definition: with_header!(
        "# twin.Diagnostics/5: what the controller did in one cycle\n\
         std_msgs/Header header\n\
         uint64 seq\n\
         # 0 none, 1 gpm, 2 ogpm, 3 nsbm\n\
         uint8 method\n\
         # 0 optimal, 1 activation_relaxed, 2 task_scaled, 3 projected, 4 safe_stop,\n\
         # 5 rejected_input, 6 stale_input\n\
         uint8 status\n\
         # 0 none, 1 interval, 2 polygon, 3 clarabel\n\
         uint8 solver\n\
         float64 activation\n\
         float64 gain\n\
         uint8 null_dim\n\
         float64[6] coefficients\n\
         float64 task_scale\n\
         float64 solve_time_us\n\
         float64 cost\n\
         float64 clearance\n\
         float64 manipulability\n\
         float64[6] twist\n\
         float64[7] dq\n\
         float64[7] dq_task\n\
         uint8 people\n\
         uint64 human_frames\n\
         float64 human_age_s\n\
         float64 human_distance_m\n\
         uint8 closest_link\n\
         uint8 closest_segment\n\
         uint8 stale_people\n\
         float64 protective_separation_m\n\
         float64 approach_speed_m_s\n\
         float64 ssm_scale\n\
         # m/s the null-space motion moves the closest robot point away from the person\n\
         float64 null_distance_rate_m_s\n\
         # tracked people past the controller's capacity (the arm stops while any)\n\
         uint8 people_over_capacity\n\
         # the controller that sent them (its commands' controller_id)\n\
         uint64 controller_id\n"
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

/// `twin.OperatorWrench/1`.
pub const OPERATOR_WRENCH: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/OperatorWrench",
    definition: with_header!(
        "# twin.OperatorWrench/1: the simulated operator's hands on the handle, panda_link0\n\
         std_msgs/Header header\n\
         # the robot state answered\n\
         uint64 seq\n\
         float64 time_s\n\
         # N, and N m about the grip\n\
         float64[3] force\n\
         float64[3] torque\n\
         float64[3] target\n\
         float64[3] grip\n"
    ),
};

/// `twin.RecoveryReply/1`.
pub const RECOVERY_REPLY: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/RecoveryReply",
    definition: with_header!(
        "# twin.RecoveryReply/1\n\
         std_msgs/Header header\n\
         uint8 cleared\n\
         bool recovered\n\
         string message\n"
    ),
};

/// `twin.ScenarioReply/1`.
pub const SCENARIO_REPLY: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/ScenarioReply",
    definition: with_header!(
        "# twin.ScenarioReply/1: the scenario, TOML\n\
         std_msgs/Header header\n\
         string name\n\
         string toml\n"
    ),
};

/// `twin.LiveStatus/1`.
pub const LIVE_STATUS: Ros2Schema = Ros2Schema {
    name: "twin_msgs/msg/LiveStatus",
    definition: with_header!(
        "# twin.LiveStatus/1: what a live tracker did with its stream, once a second\n\
         std_msgs/Header header\n\
         uint64 seq\n\
         string source\n\
         uint64 datagrams\n\
         uint64 samples_applied\n\
         # holes in the sender's sample counter (a sender may also skip samples)\n\
         uint64 samples_lost\n\
         uint64 out_of_order\n\
         uint64 duplicates\n\
         uint64 restarts\n\
         uint64 refused\n\
         uint64 incomplete\n\
         uint64 foreign\n\
         uint64 over_capacity\n\
         uint64 props_ignored\n\
         uint32 characters\n\
         uint32 stale\n\
         # receive to publish, us\n\
         float64 latency_p50_us\n\
         float64 latency_p99_us\n\
         float64 latency_max_us\n"
    ),
};

/// The ROS 2 schema of a contract type (`twin.RobotState`, without the version).
pub fn schema_of(twin_type: &str) -> Option<Ros2Schema> {
    crate::ros2_schema_of(twin_type)
}

/// Every schema, in the contract's order, for tests and documentation.
pub const ALL: [Ros2Schema; crate::ROS2_SCHEMAS.len()] = crate::ROS2_SCHEMAS;
