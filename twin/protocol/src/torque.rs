//! The torque interface over zenoh: the controller's joint torques, and the torques the robot
//! senses and estimates (libfranka's `tau_J`, `tau_J_d`, `dtau_J`, `tau_ext_hat_filtered`).

use serde::{Deserialize, Serialize};

use crate::cdr::{Reader, Writer};
use crate::error::DecodeError;
use crate::messages::{check_finite, read_header, write_header, BASE_FRAME};
use crate::{Message, Stamp};

/// A joint-torque command (N m) answering the robot state `seq`: the link-side torque
/// without gravity, which the robot adds from its own model, as libfranka's `Torques`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointTorqueCommand {
    /// The robot state this command answers.
    pub seq: u64,
    /// Who sends it (the robot follows one controller at a time).
    pub controller_id: u64,
    pub stamp: Stamp,
    pub tau: [f64; 7],
    /// libfranka's `MotionFinished`: the controller hands the robot back (it goes idle).
    pub finished: bool,
}

impl Message for JointTorqueCommand {
    const TYPE: &'static str = "twin.JointTorqueCommand";
    const VERSION: u16 = 1;
    const ROS2_PREFIX: Option<&'static str> = None;

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, "");
        w.u64(self.seq);
        w.u64(self.controller_id);
        w.f64s(&self.tau);
        w.bool(self.finished);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let m = JointTorqueCommand {
            stamp: read_header(r)?,
            seq: r.u64()?,
            controller_id: r.u64()?,
            tau: r.f64s()?,
            finished: r.bool()?,
        };
        check_finite(Self::TYPE, "tau", &m.tau)?;
        Ok(m)
    }
}

/// The joint torques of the robot state `seq` (N m, N m/s), as libfranka's `RobotState`
/// names them; published beside the state by the dynamic twin and in torque motions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointTorques {
    pub seq: u64,
    pub stamp: Stamp,
    /// `tau_J`: the sensed link torque, gravity included.
    pub tau_j: [f64; 7],
    /// `tau_J_d`: the last torque command, without gravity (zero outside torque control).
    pub tau_j_d: [f64; 7],
    /// `dtau_J`: the sensed torque's rate.
    pub dtau_j: [f64; 7],
    /// `tau_ext_hat_filtered`: the external torque the robot estimates.
    pub tau_ext: [f64; 7],
    /// A torque motion runs: `tau_j_d` is its controller's command.
    pub controlled: bool,
}

impl Message for JointTorques {
    const TYPE: &'static str = "twin.JointTorques";
    const VERSION: u16 = 1;
    const ROS2_PREFIX: Option<&'static str> = None;

    fn write(&self, w: &mut Writer<'_>) {
        write_header(w, &self.stamp, BASE_FRAME);
        w.u64(self.seq);
        w.f64s(&self.tau_j);
        w.f64s(&self.tau_j_d);
        w.f64s(&self.dtau_j);
        w.f64s(&self.tau_ext);
        w.bool(self.controlled);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let m = JointTorques {
            stamp: read_header(r)?,
            seq: r.u64()?,
            tau_j: r.f64s()?,
            tau_j_d: r.f64s()?,
            dtau_j: r.f64s()?,
            tau_ext: r.f64s()?,
            controlled: r.bool()?,
        };
        for (field, v) in [
            ("tau_j", &m.tau_j),
            ("tau_j_d", &m.tau_j_d),
            ("dtau_j", &m.dtau_j),
            ("tau_ext", &m.tau_ext),
        ] {
            check_finite(Self::TYPE, field, v)?;
        }
        Ok(m)
    }
}
