//! The lockstep runner without zenoh: the controller core and the twin's own robot loop
//! ([`Twin`]) stepped as fast as the CPU allows, with the robot as an *ideal arm* that executes
//! every command and counts the ones the real robot would refuse (so raw GPM can be studied).
//! It is the same loop the zenoh node runs, with the kinematics of each cycle computed once
//! and shared by the controller, its cost and the report; where no bound breaks, its motion is
//! the zenoh twin's bit for bit. People are replayed in the loop itself, each cycle getting
//! the frame due at its time, so a run with people is deterministic (what `twin compare`
//! needs to put methods side by side on the same recording).

use std::time::Instant;

use controller::{wire, ScenarioController};
use human_tracker::{Placement, Replay, SuitRecording};
use twin_protocol::BodyCapsules;
use twin_sim::Twin;
use twin_world::{Report, Scenario, ScenarioError};

/// One person replayed in the loop.
pub struct InLoopPerson {
    replay: Replay,
    body: BodyCapsules,
    /// The frame before `body`'s capsules (for the person's speed), its buffer reused.
    prev: Vec<twin_protocol::Capsule>,
    /// (frame, lap) last delivered.
    last: Option<(usize, u64)>,
    /// Twin time the last frame was delivered at (s).
    delivered_at: f64,
    speed: f64,
}

impl InLoopPerson {
    /// `None` for a recording without frames.
    pub fn new(id: &str, rec: SuitRecording, placement: &Placement) -> Option<Self> {
        Some(InLoopPerson {
            replay: Replay::new(rec, placement, true)?,
            body: Replay::message(id),
            prev: Vec::with_capacity(17),
            last: None,
            delivered_at: 0.0,
            speed: 0.0,
        })
    }

    /// Delivers the frame due at `t` if it is new; returns whether it was.
    fn update(&mut self, t: f64) -> bool {
        let Some(due) = self.replay.due(t) else {
            return false;
        };
        if self.last == Some((due.frame, due.lap)) {
            return false;
        }
        let prev_time = self.body.recording_time_s;
        // the two buffers swap: nothing is allocated per frame
        std::mem::swap(&mut self.prev, &mut self.body.capsules);
        self.replay.body_into(&due, &mut self.body);
        if self.last.is_some() {
            let dt = self.body.recording_time_s - prev_time;
            if let Some(v) = controller::ssm::body_speed(&self.prev, &self.body.capsules, dt) {
                self.speed = v;
            }
        }
        self.body.time_s = t;
        self.last = Some((due.frame, due.lap));
        self.delivered_at = t;
        true
    }
}

/// Runs `scenario` for its duration (or `cycles`); `progress(cycle, total)` every 100 cycles.
pub fn run(
    scenario: &Scenario,
    cycles: Option<usize>,
    progress: impl FnMut(usize, usize),
) -> Result<Report, ScenarioError> {
    run_with_people(scenario, cycles, &mut [], progress)
}

/// [`run`] with people replayed in the loop: each cycle the controller gets every person's
/// frame due at the cycle's time.
pub fn run_with_people(
    scenario: &Scenario,
    cycles: Option<usize>,
    people: &mut [InLoopPerson],
    mut progress: impl FnMut(usize, usize),
) -> Result<Report, ScenarioError> {
    let mut ctl = ScenarioController::new(scenario)?;
    let total = cycles.unwrap_or((scenario.duration_s / twin_model::CYCLE_S).round() as usize);
    let mut twin = Twin::new(scenario, false, Some(total))?;
    let method = scenario.method;
    let mut frames = 0u64;
    for k in 0..total {
        let q = twin.robot().state().q;
        let t = twin.time_s();
        if !people.is_empty() {
            for p in people.iter_mut() {
                if p.update(t) {
                    frames += 1;
                }
            }
            let cost = ctl.people_mut();
            cost.clear();
            for p in people.iter() {
                cost.push_person(&p.body.capsules);
            }
            let speed = people.iter().map(|p| p.speed).fold(0.0, f64::max);
            ctl.set_human_speed(speed);
        }
        let started = Instant::now();
        let cycle = ctl.step_with(twin.kinematics(), &q, twin.world());
        let us = started.elapsed().as_secs_f64() * 1e6;
        let mut diagnostics = wire::to_wire(k as u64, &method, &cycle, us);
        if !people.is_empty() {
            diagnostics.people = people.len().min(u8::MAX as usize) as u8;
            diagnostics.human_frames = frames;
            diagnostics.human_age_s = people
                .iter()
                .map(|p| t - p.delivered_at)
                .fold(0.0, f64::max);
        }
        twin.step(Some(&cycle.out.dq), Some(&diagnostics), us);
        if k % 100 == 0 {
            progress(k, total);
        }
    }
    progress(total, total);
    Ok(twin.finish().report)
}
