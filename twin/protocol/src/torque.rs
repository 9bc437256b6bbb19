//! The torque interface over zenoh: the controller's joint torques, and the torques the robot
//! senses and estimates (libfranka's `tau_J`, `tau_J_d`, `dtau_J`, `tau_ext_hat_filtered`).

use serde::{Deserialize, Serialize};

use crate::messages::BASE_FRAME;

message! {
    /// A joint-torque command (N m) answering the robot state `seq`: the link-side torque
    /// without gravity, which the robot adds from its own model, as libfranka's `Torques`.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct JointTorqueCommand: "twin.JointTorqueCommand" / 1, frame "";
    ros2 JOINT_TORQUE_COMMAND = "twin_msgs/msg/JointTorqueCommand",
        ": link-side torques without gravity (N m)";
    {
        /// The robot state this command answers.
        seq: u64,
        /// Who sends it (the robot follows one controller at a time).
        controller_id: u64,
        tau: f64s<7> [finite],
        /// libfranka's `MotionFinished`: the controller hands the robot back (it goes idle).
        finished: bool,
    }
}

message! {
    /// The joint torques of the robot state `seq` (N m, N m/s), as libfranka's `RobotState`
    /// names them; published beside the state by the dynamic twin and in torque motions.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct JointTorques: "twin.JointTorques" / 1, frame BASE_FRAME;
    ros2 JOINT_TORQUES = "twin_msgs/msg/JointTorques",
        ": libfranka's tau_J, tau_J_d, dtau_J, tau_ext_hat_filtered";
    {
        seq: u64,
        /// `tau_J`: the sensed link torque, gravity included.
        tau_j: f64s<7> [finite],
        /// `tau_J_d`: the last torque command, without gravity (zero outside torque control).
        tau_j_d: f64s<7> [finite],
        /// `dtau_J`: the sensed torque's rate.
        dtau_j: f64s<7> [finite],
        /// `tau_ext_hat_filtered`: the external torque the robot estimates.
        tau_ext: f64s<7> [finite],
        /// A torque motion runs: `tau_j_d` is its controller's command.
        controlled: bool,
    }
}
