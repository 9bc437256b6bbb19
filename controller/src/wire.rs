//! The controller's types on the wire: conversions to and from [`twin_protocol`]'s codes.

use twin_model::Vector7;
use twin_protocol::{Diagnostics as WireDiagnostics, MethodCode, SolverCode, Stamp, StatusCode};

use crate::controller::{Diagnostics, Method, StepStatus};
use crate::scenario::ControlCycle;
use crate::solver::{SolverKind, MAX_VARS};

pub fn method_code(m: &Method) -> MethodCode {
    match m {
        Method::None => MethodCode::None,
        Method::Gpm { .. } => MethodCode::Gpm,
        Method::Ogpm => MethodCode::Ogpm,
        Method::Nsbm => MethodCode::Nsbm,
    }
}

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

/// The controller's status of a wire code (`StaleInput` is the node's, a stop).
pub fn step_status(s: StatusCode) -> StepStatus {
    match s {
        StatusCode::Optimal => StepStatus::Optimal,
        StatusCode::ActivationRelaxed => StepStatus::ActivationRelaxed,
        StatusCode::TaskScaled => StepStatus::TaskScaled,
        StatusCode::Projected => StepStatus::Projected,
        StatusCode::SafeStop | StatusCode::StaleInput => StepStatus::SafeStop,
        StatusCode::RejectedInput => StepStatus::RejectedInput,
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

pub fn solver_kind(s: SolverCode) -> SolverKind {
    match s {
        SolverCode::None => SolverKind::None,
        SolverCode::Interval => SolverKind::Interval,
        SolverCode::Polygon => SolverKind::Polygon,
        SolverCode::Clarabel => SolverKind::Clarabel,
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
        method: method_code(method),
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
    }
}

/// The cycle a diagnostics message describes (for reports built from the wire).
pub fn from_wire(w: &WireDiagnostics) -> ControlCycle {
    ControlCycle {
        out: crate::controller::StepOutput {
            dq: Vector7::from(w.dq),
            dq_task: Vector7::from(w.dq_task),
            diagnostics: Diagnostics {
                status: step_status(w.status),
                solver: solver_kind(w.solver),
                activation: w.activation,
                gain: w.gain,
                coefficients: w.coefficients,
                null_dim: w.null_dim as usize,
                task_scale: w.task_scale,
                cost: w.cost,
                clearance: w.clearance,
                manipulability: w.manipulability,
                input_error: None,
            },
        },
        twist: w.twist.into(),
    }
}
