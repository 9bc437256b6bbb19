//! The controller's cycle as the contract's diagnostics message.

use twin_protocol::{Diagnostics as WireDiagnostics, Stamp};
use twin_types::Coded;

use crate::controller::Method;
use crate::scenario::ControlCycle;
use crate::solver::MAX_VARS;

/// The diagnostics message of a cycle answering robot state `seq`, stamped `stamp` (the
/// node's clock: the wall clock in real time, the twin's in lockstep).
pub fn to_wire(
    seq: u64,
    stamp: Stamp,
    method: &Method,
    cycle: &ControlCycle,
    solve_time_us: f64,
) -> WireDiagnostics {
    let d = &cycle.out.diagnostics;
    WireDiagnostics {
        seq,
        stamp,
        method: method.kind(),
        status: d.status,
        solver: d.solver,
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
        // to the person as last seen (a stale person's growth is the separation's to carry)
        human_distance_m: cycle
            .closest
            .map_or(f64::INFINITY, |c| c.distance + c.part.grown_m),
        closest_link: cycle.closest.map_or(u8::MAX, |c| c.link.index() as u8),
        closest_segment: cycle.closest.map_or(u8::MAX, |c| c.part.segment.code()),
        stale_people: 0,
        protective_separation_m: cycle.ssm.map_or(f64::INFINITY, |s| {
            s.protective_separation_m + cycle.closest.map_or(0.0, |c| c.part.grown_m)
        }),
        approach_speed_m_s: cycle.ssm.map_or(0.0, |s| s.approach_speed_m_s),
        ssm_scale: cycle.ssm.map_or(1.0, |s| s.scale),
        null_distance_rate_m_s: cycle.null_distance_rate_m_s,
        people_over_capacity: 0,
        controller_id: 0,
    }
}

/// A torque scheme's cycle on the wire: the idle cycle's figures (no task twist) with the
/// measured joint velocities `dq` as its motion (a torque command asks for none), the null
/// space's activation, cost and clearance, status `Optimal`.
pub fn torque_to_wire(
    seq: u64,
    stamp: Stamp,
    method: &Method,
    idle: &ControlCycle,
    cycle: &crate::scenario::TorqueCycle,
    dq: &twin_model::Vector7,
    solve_time_us: f64,
) -> WireDiagnostics {
    let mut d = to_wire(seq, stamp, method, idle, solve_time_us);
    d.dq = (*dq).into();
    d.status = twin_protocol::CycleStatus::Optimal;
    d.activation = cycle.activation;
    d.cost = cycle.cost;
    d.clearance = cycle.clearance;
    d
}
