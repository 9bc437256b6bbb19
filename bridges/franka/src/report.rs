//! A real arm's run measured as the twin measures its own (`twin run --robot --report FILE`):
//! the arm's states and the controller's diagnostics of them into the same [`Report`] the
//! twin writes, so that a lab compares a run on its arm with the same run on the twin. Pure:
//! the launcher feeds it what the bus carried.

use serde::Serialize;
use twin_model::{Kinematics, Panda, Vector7};
use twin_protocol::{Diagnostics, FrankaError, RobotMode, RobotState};
use twin_world::{CycleRecord, Report, ReportBuilder, Scenario};

/// A reflex the arm raised, when (the arm's time, s) and by libfranka's name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArmReflex {
    pub t: f64,
    pub error: FrankaError,
}

/// The arm's run: the twin's report, measured from the arm's states, its reflexes, and the
/// states it sent with no diagnostics of the controller's answer (not answered in time).
#[derive(Debug, Clone, Serialize)]
pub struct ArmRun {
    #[serde(flatten)]
    pub report: Report,
    pub robot_errors: Vec<ArmReflex>,
    pub unanswered_states: u64,
}

/// Builds an [`ArmRun`] from the states as they come.
pub struct ArmReport {
    panda: Panda,
    scenario: Scenario,
    builder: Option<ReportBuilder>,
    expected_cycles: usize,
    prev: Option<(RobotState, Kinematics)>,
    /// The newest diagnostics (the controller answers the state before the arm's next).
    diagnostics: Option<Diagnostics>,
    errors: Vec<ArmReflex>,
    last_mode: RobotMode,
    unanswered: u64,
}

impl ArmReport {
    /// For a run of `scenario` of about `expected_cycles` (the time series' capacity).
    pub fn new(scenario: &Scenario, expected_cycles: usize) -> Self {
        ArmReport {
            panda: Panda::default(),
            scenario: scenario.clone(),
            builder: None,
            expected_cycles,
            prev: None,
            diagnostics: None,
            errors: Vec::new(),
            last_mode: RobotMode::Idle,
            unanswered: 0,
        }
    }

    /// The controller's diagnostics of a state.
    pub fn diagnostics(&mut self, d: &Diagnostics) {
        self.diagnostics = Some(*d);
    }

    /// The arm's next state: the cycle before it is recorded (its command's effect is this
    /// state), from the first state the controller answered on.
    pub fn state(&mut self, s: &RobotState) {
        let kin = self.panda.forward_kinematics(&Vector7::from(s.q));
        if s.mode == RobotMode::Reflex && self.last_mode != RobotMode::Reflex {
            self.errors.push(ArmReflex {
                t: s.time_s,
                error: s.error,
            });
        }
        self.last_mode = s.mode;
        if let Some((p, pk)) = self.prev.take() {
            let control = self.diagnostics.filter(|d| d.seq == p.seq);
            if self.builder.is_none() && control.is_some() {
                self.builder = Some(ReportBuilder::new(
                    &self.scenario,
                    &pk,
                    self.expected_cycles,
                ));
            }
            if let Some(b) = &mut self.builder {
                if control.is_none() && p.mode == RobotMode::Move {
                    self.unanswered += 1;
                }
                let world = self.scenario.world_at(p.time_s);
                b.record(&CycleRecord {
                    t: p.time_s,
                    kin: &pk,
                    kin_next: &kin,
                    q: &Vector7::from(p.q),
                    executed: &Vector7::from(s.dq),
                    world: &world,
                    control: control.as_ref(),
                    violation: None,
                    cycle_us: control.map_or(0.0, |d| d.solve_time_us),
                    operator: None,
                });
            }
        }
        self.prev = Some((*s, kin));
    }

    /// The run, or `None` if the controller answered no state.
    pub fn finish(self) -> Option<ArmRun> {
        Some(ArmRun {
            report: self.builder?.finish(),
            robot_errors: self.errors,
            unanswered_states: self.unanswered,
        })
    }
}
