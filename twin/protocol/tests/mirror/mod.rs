//! The robot state as a plain serde struct in the same field order, for the `cdr` crate: an
//! independent implementation of the layout the hand-written codec writes.

// Shared by several test and bench targets; each uses a part of it.
#![allow(dead_code)]

use serde::{Deserialize, Serialize};
use twin_protocol::{RobotState, BASE_FRAME, JOINT_NAMES};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// sensor_msgs/JointState, then the twin's fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MirrorState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
    pub seq: u64,
    pub time_s: f64,
    pub dq_c: [f64; 7],
    pub ddq_c: [f64; 7],
    pub flange_position: [f64; 3],
    pub flange_orientation: [f64; 4],
    pub mode: u8,
    pub error: u8,
    pub stepping: u8,
    pub missed_cycles: u32,
    pub last_command_seq: u64,
}

impl MirrorState {
    pub fn of(s: &RobotState) -> Self {
        MirrorState {
            header: Header {
                stamp: Time {
                    sec: s.stamp.sec,
                    nanosec: s.stamp.nanosec,
                },
                frame_id: BASE_FRAME.into(),
            },
            name: JOINT_NAMES.iter().map(|n| n.to_string()).collect(),
            position: s.q.to_vec(),
            velocity: s.dq.to_vec(),
            effort: vec![],
            seq: s.seq,
            time_s: s.time_s,
            dq_c: s.dq_c,
            ddq_c: s.ddq_c,
            flange_position: s.flange_position,
            flange_orientation: s.flange_orientation,
            mode: s.mode as u8,
            error: s.error as u8,
            stepping: s.stepping as u8,
            missed_cycles: s.missed_cycles,
            last_command_seq: s.last_command_seq,
        }
    }
}

pub fn sample_state() -> RobotState {
    RobotState {
        seq: 42,
        stamp: twin_protocol::Stamp {
            sec: 1_700_000_000,
            nanosec: 5,
        },
        time_s: 0.042,
        q: [0.0, -0.78, 0.0, -2.35, 0.0, 2.0, 0.0],
        dq: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7],
        dq_c: [0.1; 7],
        ddq_c: [-1.0; 7],
        flange_position: [0.344, 0.0, 0.638],
        flange_orientation: [1.0, 0.0, 0.0, 0.0],
        mode: twin_protocol::RobotMode::Move,
        error: twin_protocol::FrankaError::JointMotionGeneratorVelocityDiscontinuity,
        stepping: twin_protocol::Stepping::RealTime,
        missed_cycles: 2,
        last_command_seq: 41,
    }
}
