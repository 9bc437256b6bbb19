//! A scenario's torque scheme cycle (impedance, helping): the operator's wrench and the
//! measured motion in, the joint torques and what the null space saw out.

use twin_model::{Kinematics, Vector7};

use super::{CycleInput, ScenarioController};
use crate::cost::CostEval;
use crate::people::PeopleFrame;

/// One cycle of a torque scheme: its command and its null space's figures.
#[derive(Debug, Clone, Copy)]
pub struct TorqueCycle {
    /// Joint torques without gravity (N m).
    pub tau: Vector7,
    /// The null space's activation (0 to 1) and the cost's value and clearance.
    pub activation: f64,
    pub cost: f64,
    pub clearance: f64,
}

impl ScenarioController {
    /// A torque scheme's cycle: the joint torques (without gravity) for the measured motion
    /// and the sensor's reading, and what its null space saw; `None` when the scenario guides
    /// by admittance.
    pub fn torque_step(&mut self, input: &CycleInput) -> Option<TorqueCycle> {
        let CycleInput {
            kin,
            q,
            dq,
            world,
            people,
        } = *input;
        self.unheld = people.unheld;
        let f = self.operator_wrench(kin, world);
        let (away, eval, activation) = self.null_torque_direction(kin, people);
        let tau = self.torque.as_mut()?.command(kin, q, dq, &f, &away);
        Some(TorqueCycle {
            tau,
            activation,
            cost: eval.map_or(0.0, |e| e.value),
            clearance: eval.map_or(f64::INFINITY, |e| e.clearance),
        })
    }

    /// The torque schemes' null-space direction from the human-distance cost: its descent
    /// direction at [`crate::guiding::NULL_TORQUE_NM`], times the activation at the people's
    /// clearance (zero without that cost or without people; with someone stale, fully on);
    /// with the cost's evaluation and the activation.
    pub fn null_torque_direction(
        &self,
        kin: &Kinematics,
        people: &PeopleFrame,
    ) -> (Vector7, Option<CostEval>, f64) {
        if !self.needs_people() || people.cost().parts().is_empty() {
            return (Vector7::zeros(), None, 0.0);
        }
        let (eval, _) = people.cost().evaluate_with_closest(kin);
        let clearance = if people.caution {
            eval.clearance.min(0.0)
        } else {
            eval.clearance
        };
        let a = self.scenario.activation.factor(clearance);
        let norm = eval.gradient.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return (Vector7::zeros(), Some(eval), a);
        }
        let away = -eval.gradient / norm * (crate::guiding::NULL_TORQUE_NM * a);
        (away, Some(eval), a)
    }
}
