//! The lockstep runner without zenoh: the controller core and the twin's own robot loop
//! ([`Twin`]) stepped as fast as the CPU allows, with the robot as an *ideal arm* that executes
//! every command and counts the ones the real robot would refuse (so raw GPM can be studied).
//! It is the same loop the zenoh node runs, with the kinematics of each cycle computed once
//! and shared by the controller, its cost and the report; where no bound breaks, its motion is
//! the zenoh twin's bit for bit.

use std::time::Instant;

use controller::{wire, ScenarioController};
use twin_sim::Twin;
use twin_world::{Report, Scenario, ScenarioError};

/// Runs `scenario` for its duration (or `cycles`); `progress(cycle, total)` every 100 cycles.
pub fn run(
    scenario: &Scenario,
    cycles: Option<usize>,
    mut progress: impl FnMut(usize, usize),
) -> Result<Report, ScenarioError> {
    let mut ctl = ScenarioController::new(scenario)?;
    let total = cycles.unwrap_or((scenario.duration_s / twin_model::CYCLE_S).round() as usize);
    let mut twin = Twin::new(scenario, false, Some(total))?;
    let method = scenario.method;
    for k in 0..total {
        let q = twin.robot().state().q;
        let started = Instant::now();
        let cycle = ctl.step_with(twin.kinematics(), &q, twin.world());
        let us = started.elapsed().as_secs_f64() * 1e6;
        let diagnostics = wire::to_wire(k as u64, &method, &cycle, us);
        twin.step(Some(&cycle.out.dq), Some(&diagnostics), us);
        if k % 100 == 0 {
            progress(k, total);
        }
    }
    progress(total, total);
    Ok(twin.finish().report)
}
