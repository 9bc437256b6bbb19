//! The controller's types on the wire: conversions to and from [`twin_protocol`]'s codes.

use twin_protocol::{Diagnostics as WireDiagnostics, SolverCode, Stamp, StatusCode};

use crate::controller::{Method, StepStatus};
use crate::scenario::ControlCycle;
use crate::solver::{SolverKind, MAX_VARS};

pub fn status_code(s: StepStatus) -> StatusCode {
    match s {
        StepStatus::Optimal => StatusCode::Optimal,
        StepStatus::ActivationRelaxed => StatusCode::ActivationRelaxed,
        StepStatus::TaskScaled => StatusCode::TaskScaled,
        StepStatus::Projected => StatusCode::Projected,
        StepStatus::SafeStop => StatusCode::SafeStop,
        StepStatus::RejectedInput => StatusCode::RejectedInput,
    }
}

pub fn solver_code(s: SolverKind) -> SolverCode {
    match s {
        SolverKind::None => SolverCode::None,
        SolverKind::Interval => SolverCode::Interval,
        SolverKind::Polygon => SolverCode::Polygon,
        SolverKind::Clarabel => SolverCode::Clarabel,
    }
}

/// The diagnostics message of a cycle answering robot state `seq`.
pub fn to_wire(
    seq: u64,
    method: &Method,
    cycle: &ControlCycle,
    solve_time_us: f64,
) -> WireDiagnostics {
    let d = &cycle.out.diagnostics;
    WireDiagnostics {
        seq,
        stamp: Stamp::now(),
        method: method.code(),
        status: status_code(d.status),
        solver: solver_code(d.solver),
        activation: d.activation,
        gain: d.gain,
        null_dim: d.null_dim.min(MAX_VARS) as u8,
        coefficients: d.coefficients,
        task_scale: d.task_scale,
        solve_time_us,
        cost: d.cost,
        clearance: d.clearance,
        manipulability: d.manipulability,
        twist: cycle.twist.into(),
        dq: cycle.out.dq.into(),
        dq_task: cycle.out.dq_task.into(),
        people: 0,
        human_frames: 0,
        human_age_s: 0.0,
        human_distance_m: f64::INFINITY,
        closest_link: u8::MAX,
        closest_segment: u8::MAX,
        stale_people: 0,
    }
}
