//! The lockstep runner without zenoh: the controller core and the twin's own robot loop
//! ([`Twin`]) stepped as fast as the CPU allows, with the robot as an *ideal arm* that executes
//! every command and counts the ones the real robot would refuse (so raw GPM can be studied).
//! It is the same loop the zenoh node runs, with the kinematics of each cycle computed once
//! and shared by the controller, its cost and the report; where no bound breaks, its motion is
//! the zenoh twin's bit for bit. People are replayed in the loop itself, each cycle getting
//! the frame due at its time, so a run with people is deterministic (what `twin compare`
//! needs to put methods side by side on the same recording).

use std::time::Instant;

use controller::people::MAX_AGE_S;
use controller::{wire, CycleInput, PeopleFrame, ScenarioController, TrackedPeople};
use human_tracker::operator::OperatorLoop;
use human_tracker::{Placement, Replay, SuitRecording};
use twin_protocol::{due_at, BodyCapsules, Stamp};
use twin_sim::torque::CollisionThresholds;
use twin_sim::Twin;
use twin_world::{Report, Scenario, ScenarioError};

/// One person replayed in the loop: the frame due at each cycle's time, delivered to the
/// controller's people as the tracker node would publish it (the same message, the same
/// `next_time_s`), and their departure when they leave.
pub struct InLoopPerson {
    replay: Replay,
    body: BodyCapsules,
    /// (frame, lap) last delivered.
    last: Option<(usize, u64)>,
    /// When they walk out (s), and whether they have.
    leave_at: f64,
    left: bool,
}

/// The run's people replayed in the loop, each from their recording (in order), placed and
/// leaving as the selection says.
pub fn in_loop_people(
    people: &[crate::PersonRun],
    recordings: &[SuitRecording],
) -> Result<Vec<InLoopPerson>, crate::LabError> {
    people
        .iter()
        .zip(recordings)
        .map(|(p, rec)| {
            InLoopPerson::new(&p.id, rec.clone(), &p.placement)
                .map(|i| i.leaving_at(p.leave_s))
                .ok_or_else(|| crate::LabError::NoFrames {
                    person: p.id.clone(),
                })
        })
        .collect()
}

impl InLoopPerson {
    /// `None` for a recording without frames.
    pub fn new(id: &str, rec: SuitRecording, placement: &Placement) -> Option<Self> {
        Some(InLoopPerson {
            replay: Replay::new(rec, placement, true)?,
            body: Replay::message(id),
            last: None,
            leave_at: f64::INFINITY,
            left: false,
        })
    }

    /// The person walks out of the cell at `t` (s), as a tracker with `--leave-s` says.
    pub fn leaving_at(mut self, t: Option<f64>) -> Self {
        self.leave_at = t.unwrap_or(f64::INFINITY);
        self
    }

    /// The message a tracker would publish at `t`, if any (a new frame, or the departure).
    fn update(&mut self, t: f64) -> Option<&BodyCapsules> {
        if self.left {
            return None;
        }
        if due_at(t, self.leave_at) {
            self.left = true;
            self.body.capsules.clear();
            self.body.time_s = t;
            self.body.next_time_s = f64::INFINITY;
            return Some(&self.body);
        }
        let due = self.replay.due(t)?;
        if self.last == Some((due.frame, due.lap)) {
            return None;
        }
        self.replay.body_into(&due, &mut self.body);
        self.body.time_s = t;
        self.body.next_time_s = due.next_time_s.min(self.leave_at);
        self.last = Some((due.frame, due.lap));
        Some(&self.body)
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
/// frame due at the cycle's time, through the same [`TrackedPeople`] the controller node
/// fills its cycles from.
pub fn run_with_people(
    scenario: &Scenario,
    cycles: Option<usize>,
    people: &mut [InLoopPerson],
    progress: impl FnMut(usize, usize),
) -> Result<Report, ScenarioError> {
    run_observed(scenario, cycles, people, progress, |_, _, _| {})
}

/// [`run_with_people`], with `observe` shown the twin, the controller and the people each
/// cycle just before the controller acts (the twin's measured state, the sensor's reading and
/// the people it will read).
pub fn run_observed(
    scenario: &Scenario,
    cycles: Option<usize>,
    people: &mut [InLoopPerson],
    mut progress: impl FnMut(usize, usize),
    mut observe: impl FnMut(&Twin, &ScenarioController, &PeopleFrame),
) -> Result<Report, ScenarioError> {
    let mut ctl = ScenarioController::new(scenario)?;
    let total = cycles.unwrap_or((scenario.duration_s / twin_model::CYCLE_S).round() as usize);
    let mut twin = Twin::new(scenario, false, Some(total))?;
    let method = scenario.method;
    let mut operator = OperatorLoop::of(scenario)
        .map_err(|e| ScenarioError::rejected(&scenario.name, "operator.height_m", e))?;
    let mut ids: Vec<String> = people.iter().map(|p| p.body.person.clone()).collect();
    ids.extend(operator.as_ref().map(|o| o.id().to_string()));
    let mut tracked = TrackedPeople::new(&ids).with_operator_of(scenario);
    let mut frame = ctl.people_frame();
    // a torque scheme drives a torque motion on the dynamic plant: the robot models the tool
    // the controller knows, its collision thresholds those the zenoh twin chooses
    if let Some(g) = ctl.torque() {
        let thresholds = CollisionThresholds::for_guided(scenario.operator.is_some());
        twin.start_torque(*g.load(), thresholds)
            .map_err(|e| ScenarioError::rejected(&scenario.name, "ee_command.scheme", e))?;
    }
    for k in 0..total {
        // the measured positions, as the node's state carries them (the dynamic arm's)
        let q = twin.measured().q;
        let t = twin.time_s();
        // every message of the run stamped by the twin's clock: the run repeats exactly
        let stamp = Stamp::from_clock_s(t);
        for p in people.iter_mut() {
            if let Some(body) = p.update(t) {
                tracked.update(body);
            }
        }
        // the operator answers this state as its node would: the hands' wrench (read by the
        // sensor from the next cycle on) and the body when a frame is due
        let hands = operator.as_mut().map(|o| {
            // the flange as the robot state carries it (a quaternion), as the node reads it
            let state = twin.state_message(k as u64, stamp, twin_protocol::Stepping::Lockstep, 0);
            let flange = human_tracker::operator::flange_of(&state);
            let answer = o.answer(k as u64, state.stamp, t, &flange);
            if let Some(body) = answer.body {
                tracked.update(body);
            }
            answer.wrench
        });
        let status = tracked.fill(&mut frame, MAX_AGE_S, |b| (t - b.time_s).max(0.0));
        observe(&twin, &ctl, &frame);
        let dq = twin.measured().dq;
        let input = CycleInput {
            kin: twin.kinematics(),
            q: &q,
            dq: &dq,
            world: twin.world(),
            people: &frame,
        };
        if ctl.torque().is_some() {
            let started = Instant::now();
            let cycle = ctl.torque_step(&input);
            let us = started.elapsed().as_secs_f64() * 1e6;
            let diagnostics = cycle.map(|c| {
                let mut d =
                    wire::torque_to_wire(k as u64, stamp, &method, &ctl.idle_cycle(), &c, &dq, us);
                tracked.diagnose(&status, &mut d);
                d
            });
            twin.set_operator(hands.as_ref());
            twin.step(cycle.map(|c| c.tau).as_ref(), diagnostics.as_ref(), us);
            if k % 100 == 0 {
                progress(k, total);
            }
            continue;
        }
        let started = Instant::now();
        let cycle = ctl.step(&input);
        let us = started.elapsed().as_secs_f64() * 1e6;
        let mut diagnostics = wire::to_wire(k as u64, stamp, &method, &cycle, us);
        tracked.diagnose(&status, &mut diagnostics);
        twin.set_operator(hands.as_ref());
        twin.step(Some(&cycle.out.dq), Some(&diagnostics), us);
        if k % 100 == 0 {
            progress(k, total);
        }
    }
    progress(total, total);
    Ok(twin.finish().report)
}
