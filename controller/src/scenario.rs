//! The controller side of a scenario, pure: given the measured positions, their kinematics and
//! the world as the wire delivered it, one command. The controller node is a thin shell around
//! it, and the ideal-arm runner drives it directly.

use nalgebra::{Rotation3, Vector3};
use twin_model::{
    Kinematics, Link, Matrix3x7, MotionState, Panda, Pose, TaskSelection, Vector6, Vector7,
};
use twin_world::{AdmittanceMode, CostSpec, EeCommand, Scenario, ScenarioError, WorldFrame};

use crate::admittance::{admittance_step, wrench_to_base, AdmittanceParams, AdmittanceState};
use crate::controller::{
    Controller, ControllerConfig, CycleStatus, Diagnostics, StepOutput, TaskInput,
};
use crate::cost::{
    ClosestPair, Cost, CostEval, HumanDistance, JointLimitDistance, Manipulability, NoCost,
    PlaneDistance,
};
use crate::people::PeopleFrame;
use crate::solver::{SolverKind, MAX_VARS};
use crate::ssm::{
    stop_estimate, Approach, Ssm, SsmCycle, SsmTarget, SCALE_DECREASE_PER_CYCLE,
    SCALE_RECOVERY_PER_CYCLE,
};
use arrayvec::ArrayVec;

mod torque;
pub use torque::TorqueCycle;

/// The controller settings a scenario asks for.
pub fn controller_config(scenario: &Scenario) -> Result<ControllerConfig, ScenarioError> {
    let mut config = ControllerConfig {
        method: scenario.method,
        task: scenario.task_selection(),
        limits: scenario.limits()?,
        activation: scenario.activation,
        solver: scenario.solver,
        ..ControllerConfig::default()
    };
    if let Some(n) = scenario.lost_cycles {
        config.bounds.lost_cycles = n;
    }
    Ok(config)
}

/// The scenario's cost for one cycle, without boxing.
enum ScenarioCost<'a> {
    None(NoCost),
    /// The people's cost; with `caution` (someone stale) its clearance is taken as zero, so
    /// the activation is full on whatever the last seen distance.
    Human(&'a HumanDistance, Option<CostEval>, bool),
    Plane(PlaneDistance),
    JointLimits(JointLimitDistance),
    Manipulability(Manipulability),
}

impl Cost for ScenarioCost<'_> {
    fn evaluate(&self, panda: &Panda, kin: &Kinematics, q: &Vector7) -> CostEval {
        match self {
            ScenarioCost::None(c) => c.evaluate(panda, kin, q),
            ScenarioCost::Human(c, done, caution) => {
                // evaluated already, with the closest pair, at these kinematics
                let mut e = match done {
                    Some(e) => *e,
                    None => c.evaluate(panda, kin, q),
                };
                if *caution {
                    e.clearance = e.clearance.min(0.0);
                }
                e
            }
            ScenarioCost::Plane(c) => c.evaluate(panda, kin, q),
            ScenarioCost::JointLimits(c) => c.evaluate(panda, kin, q),
            ScenarioCost::Manipulability(c) => c.evaluate(panda, kin, q),
        }
    }
}

/// The controller of a scenario: its controller, admittance and cost.
pub struct ScenarioController {
    scenario: Scenario,
    controller: Controller,
    admittance: AdmittanceState,
    params: AdmittanceParams,
    period: f64,
    /// Where the end effector should be: the start pose moved by the executed feedforward.
    reference: Reference,
    /// Speed and separation monitoring, when the scenario asks for it.
    ssm: Option<Ssm>,
    /// The task part of the last command (for the approach speed SSM attributes to the task).
    last_dq_task: Vector7,
    /// The wrist sensor as the controller knows it: where it sits, what to subtract from its
    /// reading, its dead band (`None`: the reading is taken as it comes, at the flange).
    sensing: Option<Sensing>,
    /// The last cycle ran with someone tracked whom the cost cannot hold: they may be
    /// anywhere, so the arm stops (and a reset keeps it stopped).
    unheld: bool,
    /// The factor that stop puts on the task and the null-space motion (1: not stopping).
    protective: f64,
    /// The torque-interface scheme, when the scenario guides with impedance or helping.
    torque: Option<crate::guiding::TorqueGuiding>,
}

/// The end effector's reference pose (base frame), integrating the feedforward twist as the
/// controller executed it (times its task scale), so a slowed task never builds up a lag.
#[derive(Debug, Clone, Copy)]
struct Reference {
    position: Vector3<f64>,
    rotation: Rotation3<f64>,
}

impl Reference {
    fn at(pose: &Pose) -> Self {
        Reference {
            position: pose.translation.vector,
            rotation: pose.rotation,
        }
    }

    /// The twist that closes the gap from `tcp` to the reference in `1/gain` seconds (the
    /// orientation as far as the task constrains it).
    fn feedback(&self, tcp: &Pose, gain: f64, task: &TaskSelection) -> Vector6 {
        let dp = (self.position - tcp.translation.vector) * gain;
        let dr = task.orientation_error(&tcp.rotation, &self.rotation) * gain;
        Vector6::new(dp[0], dp[1], dp[2], dr[0], dr[1], dr[2])
    }

    fn advance(&mut self, twist: &Vector6, dt: f64) {
        self.position += Vector3::new(twist[0], twist[1], twist[2]) * dt;
        self.rotation =
            Rotation3::new(Vector3::new(twist[3], twist[4], twist[5]) * dt) * self.rotation;
    }
}

/// What the controller knows of the wrist sensor.
#[derive(Debug, Clone, Copy)]
struct Sensing {
    /// The sensor's origin in the flange frame.
    offset: Vector3<f64>,
    /// What to subtract (`None`: not compensated).
    compensation: Option<twin_model::SensorLoad>,
    deadband: (f64, f64),
}

impl Sensing {
    fn of(scenario: &Scenario) -> Option<Self> {
        let spec = scenario.sensor.as_ref()?;
        let tool = scenario.tool.clone().unwrap_or_default().tool();
        Some(Sensing {
            offset: twin_world::tool::sensor_offset(&tool, spec.mount),
            compensation: scenario.compensation.map(|c| c.load()),
            deadband: (spec.deadband_n, spec.deadband_nm),
        })
    }

    /// The operator's wrench from a reading (sensor frame), and the sensor's pose.
    fn wrench(&self, reading: &Vector6, flange: &Pose) -> (Vector6, Pose) {
        let sensor = twin_world::tool::sensor_pose(flange, &self.offset);
        let w = match &self.compensation {
            Some(load) => reading - load.reading(sensor.rotation.matrix()),
            None => *reading,
        };
        let w = twin_world::tool::deadband(&w, self.deadband.0, self.deadband.1);
        (w, sensor)
    }
}

/// The task speed while a tracked person is stale (their last seen place is all the
/// controller knows): a quarter.
pub const CAUTION_TASK_SCALE: f64 = 0.25;

/// Everything one cycle of [`ScenarioController`] takes, as one value: the measured motion and
/// its kinematics, the world as the wire delivered it and the people as the shell's inbox
/// made them ([`crate::TrackedPeople::fill`]). The node and the ideal-arm runner build the
/// same value; the controller keeps nothing of it past the cycle but what its own state
/// integrates.
#[derive(Debug, Clone, Copy)]
pub struct CycleInput<'a> {
    /// The kinematics of `q`.
    pub kin: &'a Kinematics,
    /// Measured joint positions (rad).
    pub q: &'a Vector7,
    /// Measured joint velocities (rad/s): the torque schemes' damping reads them.
    pub dq: &'a Vector7,
    pub world: &'a WorldFrame,
    pub people: &'a PeopleFrame,
}

/// One cycle of [`ScenarioController`]: the command and the task twist it was asked for.
#[derive(Debug, Clone, Copy)]
pub struct ControlCycle {
    pub out: StepOutput,
    /// Task twist asked for (base frame, before the task scale): the feedforward the reference
    /// pose integrates (the tracking feedback is not in it).
    pub twist: Vector6,
    /// The closest robot-human pair at the measured pose, over every capsule and whatever the
    /// cost (the evaluation's figure); `None` with nobody tracked.
    pub closest: Option<ClosestPair>,
    /// What speed and separation monitoring decided (`None` without it or nobody tracked).
    pub ssm: Option<SsmCycle>,
    /// How fast the command's null-space part alone moves the closest robot point away from
    /// the person (m/s along the pair's normal; 0 with nobody tracked): times the period, the
    /// thesis's "distance increase" of Figure 3.14 for the closest robot-human pair.
    pub null_distance_rate_m_s: f64,
}

impl ScenarioController {
    /// Builds the controller the scenario asks for, at its start pose.
    pub fn new(scenario: &Scenario) -> Result<Self, ScenarioError> {
        let config = controller_config(scenario)?;
        let period = config.bounds.period;
        let panda = Panda::default();
        let q0 = Vector7::from(scenario.start);
        let kin0 = panda.forward_kinematics(&q0);
        let controller = Controller::new(config, panda, q0)
            .map_err(|e| ScenarioError::rejected(&scenario.name, "method", e))?;
        let params = match &scenario.ee_command {
            EeCommand::Admittance {
                mode,
                mass_kg,
                inertia_kg_m2,
                damping_n_s_m,
                damping_nm_s,
                ..
            } => {
                let mut p = match mode {
                    AdmittanceMode::Translational => AdmittanceParams::translational(),
                    AdmittanceMode::Full => AdmittanceParams::full(),
                };
                crate::admittance::desired_dynamics(
                    &mut p.inertia,
                    &mut p.damping,
                    [*mass_kg, *inertia_kg_m2, *damping_n_s_m, *damping_nm_s],
                );
                p
            }
            _ => AdmittanceParams::full(),
        };
        Ok(ScenarioController {
            scenario: scenario.clone(),
            controller,
            admittance: AdmittanceState::new(kin0.tcp.rotation),
            params,
            period,
            reference: Reference::at(&kin0.tcp),
            ssm: scenario.ssm.map(Ssm::new),
            last_dq_task: Vector7::zeros(),
            sensing: Sensing::of(scenario),
            unheld: false,
            protective: 1.0,
            torque: crate::guiding::TorqueGuiding::of(scenario),
        })
    }

    /// The motion the scenario's guiding promises for the operator's wrench, at rest: the
    /// admittance's or the impedance's desired dynamics (2.40); `None` for the helping
    /// controller and for a scenario that does not guide.
    pub fn expected_motion(&self) -> Option<crate::admittance::ExpectedMotion> {
        use crate::admittance::ExpectedMotion;
        if !matches!(self.scenario.ee_command, EeCommand::Admittance { .. }) {
            return None;
        }
        match &self.torque {
            Some(t) => t
                .impedance()
                .map(|p| ExpectedMotion::new(p.mode, p.inertia, p.damping)),
            None => Some(ExpectedMotion::new(
                self.params.mode,
                self.params.inertia,
                self.params.damping,
            )),
        }
    }

    /// The torque-interface scheme, if the scenario guides through joint torques.
    pub fn torque(&self) -> Option<&crate::guiding::TorqueGuiding> {
        self.torque.as_ref()
    }

    /// The operator's wrench as the sensor gives it (base frame, about the TCP): the reading
    /// less what the controller knows sits on the sensor; a reading that is not finite is none.
    pub fn operator_wrench(&self, kin: &Kinematics, world: &WorldFrame) -> Vector6 {
        let w = world
            .wrench
            .filter(|w| w.iter().all(|v| v.is_finite()))
            .unwrap_or_else(Vector6::zeros);
        let flange = *kin.frame(Link::Flange);
        let (w, sensor) = match &self.sensing {
            Some(s) => s.wrench(&w, &flange),
            None => (w, flange),
        };
        wrench_to_base(&w, &sensor, &kin.tcp)
    }

    /// Whether the last cycle ran with someone not held ([`PeopleFrame::unheld`]).
    pub fn unheld(&self) -> bool {
        self.unheld
    }

    /// Whether a tool weighs on the simulated sensor while nothing compensates it: the
    /// admittance would then move the arm under the tool's weight (said at start-up).
    pub fn uncompensated_tool(&self) -> Option<f64> {
        let s = self.scenario.sensor.as_ref()?;
        let tool = self.scenario.tool.clone().unwrap_or_default().tool();
        let mass = twin_world::tool::load_beyond(&tool, s.mount).mass;
        (mass > 0.0 && self.scenario.compensation.is_none()).then_some(mass)
    }

    /// Whether the scenario's cost keeps the arm away from tracked people.
    pub fn needs_people(&self) -> bool {
        matches!(self.scenario.cost, CostSpec::HumanDistance { .. })
    }

    /// An empty frame of people for this controller's cycles: its cost's sharpness and
    /// cut-off and its unseen speed from the scenario ([`PeopleFrame::of_scenario`]).
    pub fn people_frame(&self) -> PeopleFrame {
        PeopleFrame::of_scenario(&self.scenario)
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Takes over from the robot's commanded motion (at start, or after a recovery): the
    /// next command must continue it, and admittance restarts at rest at the current pose.
    pub fn reset(&mut self, commanded: MotionState) {
        let kin = self.controller.panda().forward_kinematics(&commanded.q);
        self.admittance = AdmittanceState::new(kin.tcp.rotation);
        self.reference = Reference::at(&kin.tcp);
        self.last_dq_task = Vector7::zeros();
        self.protective = if self.unheld { 0.0 } else { 1.0 };
        if let Some(ssm) = &mut self.ssm {
            ssm.reset();
        }
        self.controller.reset(commanded);
    }

    /// Continues from the robot's commanded motion when it differs from the last command sent
    /// (the robot extrapolated cycles whose command was late), keeping the admittance state.
    pub fn resync(&mut self, commanded: MotionState) {
        self.controller.reset(commanded);
    }

    /// Whether the scenario's cost needs an obstacle plane (a stale or missing one stops the
    /// arm).
    pub fn needs_plane(&self) -> bool {
        matches!(self.scenario.cost, CostSpec::PlaneDistance { .. })
    }

    /// Whether the scenario guides by the wrist sensor's reading: without one the controller
    /// would take the tool's weight as let go, so an idle robot waits for the first reading.
    pub fn needs_wrench(&self) -> bool {
        self.scenario.sensor.is_some()
            && (matches!(self.scenario.ee_command, EeCommand::Admittance { .. })
                || self.torque.is_some())
    }

    /// A jerk-limited stop cycle from the last command (inputs stale).
    pub fn stop_cycle(&mut self, q: &Vector7) -> ControlCycle {
        let dq = self.controller.stop(q);
        let mut c = self.idle_cycle();
        c.out.dq = dq;
        c
    }

    /// The diagnostics of a cycle that commanded nothing (zero velocities, `SafeStop`).
    pub fn idle_cycle(&self) -> ControlCycle {
        ControlCycle {
            out: StepOutput {
                dq: Vector7::zeros(),
                dq_task: Vector7::zeros(),
                diagnostics: Diagnostics {
                    status: CycleStatus::SafeStop,
                    solver: SolverKind::None,
                    activation: 0.0,
                    gain: 0.0,
                    coefficients: [0.0; MAX_VARS],
                    null_dim: 0,
                    task_scale: 0.0,
                    cost: 0.0,
                    clearance: f64::MAX,
                    manipulability: 0.0,
                    input_error: None,
                },
            },
            twist: Vector6::zeros(),
            closest: None,
            ssm: None,
            null_distance_rate_m_s: 0.0,
        }
    }

    /// One cycle: the command for the measured `q` at the world's time, the people kept away
    /// from as `input.people` says (its wrench ignored unless the scenario uses admittance).
    /// The kinematics are the caller's, computed once per cycle for everything that reads
    /// them.
    pub fn step(&mut self, input: &CycleInput) -> ControlCycle {
        let CycleInput {
            kin,
            q,
            world,
            people,
            ..
        } = *input;
        let human = people.cost();
        self.unheld = people.unheld;
        let last = self.controller.last_command();
        if people.unheld && last.dq.amax() == 0.0 && last.ddq.amax() == 0.0 {
            // someone not held may be anywhere: the task and the null-space motion ramp down
            // to a protective stop as SSM's does, and an arm at rest stops without a ramp
            self.protective = 0.0;
        }
        // the cost and the closest pair from one pass over the distances
        let (human_eval, closest) = if human.parts().is_empty() {
            (None, None)
        } else if self.needs_people() {
            let (e, c) = human.evaluate_with_closest(kin);
            (Some(e), c)
        } else {
            (None, human.closest(kin))
        };
        // the closest robot point's positional Jacobian, computed once: SSM's approach and the
        // null space's distance rate both read it
        let jac = closest
            .as_ref()
            .map(|c| kin.point_jacobian_world(c.link, &c.robot_point));
        let ssm = self.ssm_cycle(kin, people, closest.as_ref(), jac.as_ref());
        self.protective = if self.unheld {
            (self.protective - SCALE_DECREASE_PER_CYCLE).max(0.0)
        } else {
            (self.protective + SCALE_RECOVERY_PER_CYCLE).min(1.0)
        };
        let scale = ssm.map_or(1.0, |s| s.scale) * self.protective;
        self.controller
            .set_null_scale(ssm.map_or(1.0, |s| s.null_scale) * self.protective);
        let cost = match (&self.scenario.cost, world.planes.first()) {
            (CostSpec::PlaneDistance { link }, Some(plane)) => ScenarioCost::Plane(PlaneDistance {
                link: *link,
                point: Vector3::zeros(),
                plane: *plane,
            }),
            (CostSpec::JointLimits, _) => ScenarioCost::JointLimits(JointLimitDistance),
            (CostSpec::Manipulability, _) => ScenarioCost::Manipulability(Manipulability),
            (CostSpec::HumanDistance { .. }, _) => {
                ScenarioCost::Human(human, human_eval, people.caution)
            }
            _ => ScenarioCost::None(NoCost),
        };
        let tracking = !matches!(self.scenario.ee_command, EeCommand::Admittance { .. });
        let twist = match &self.scenario.ee_command {
            EeCommand::Admittance { .. } => {
                // a reading that is not finite moves nothing (and never reaches the integrator)
                let wb = self.operator_wrench(kin, world);
                admittance_step(
                    &mut self.admittance,
                    &wb,
                    &kin.tcp.rotation,
                    &self.params,
                    self.period,
                )
            }
            _ => self.scenario.twist_at(world.time_s),
        };
        let twist = if people.caution && self.needs_people() {
            twist * CAUTION_TASK_SCALE
        } else {
            twist
        };
        let twist = twist * scale;
        let gain = self.scenario.tracking_gain;
        let out = if tracking && gain > 0.0 {
            let task = &self.controller.config().task;
            let correction = self.reference.feedback(&kin.tcp, gain, task) * scale;
            self.controller
                .step(&TaskInput::new(kin, q, twist).corrected(correction), &cost)
        } else {
            self.controller.step(&TaskInput::new(kin, q, twist), &cost)
        };
        self.admittance.scale(out.diagnostics.task_scale * scale);
        self.reference
            .advance(&(twist * out.diagnostics.task_scale), self.period);
        self.last_dq_task = out.dq_task;
        let null_distance_rate_m_s = closest
            .as_ref()
            .zip(jac.as_ref())
            .map(|(c, jac)| c.normal.dot(&(jac * (out.dq - out.dq_task))))
            .filter(|r| r.is_finite())
            .unwrap_or(0.0);
        ControlCycle {
            out,
            twist,
            closest,
            ssm,
            null_distance_rate_m_s,
        }
    }

    /// Speed and separation monitoring for this cycle, from the closest pair, its point's
    /// positional Jacobian `jac`, and the last command's motion: `None` without SSM or nobody
    /// tracked.
    fn ssm_cycle(
        &mut self,
        kin: &Kinematics,
        people: &PeopleFrame,
        closest: Option<&ClosestPair>,
        jac: Option<&Matrix3x7>,
    ) -> Option<SsmCycle> {
        let (ssm, c, jac) = (self.ssm.as_mut()?, closest?, jac?);
        let last = self.controller.last_command();
        let stop = stop_estimate(&self.controller.config().limits, &last.dq, &last.ddq);
        let (human, speeds) = (people.cost(), people.speeds());
        if human.people_held() <= 1 || speeds.len() != human.people_held() {
            // one person (or one speed for all): the closest pair at the fastest speed
            // the distance shrinks at the point's velocity against the normal (body -> robot)
            let approach = Approach::at_point(jac, &c.normal, &last.dq, &self.last_dq_task);
            let v_h = ssm.track_human_speed(people.speed_m_s());
            return Some(ssm.step(c.distance, &approach, v_h, &stop));
        }
        // several: each person's own closest pair at their own speed, the tightest applied
        // (a fast bystander does not shrink the room a slow operator's body leaves)
        let mut each = ArrayVec::new();
        human.closest_of_each(kin, &mut each);
        let mut tightest: Option<SsmTarget> = None;
        for (c, (key, speed)) in each.iter().zip(speeds) {
            let jac = kin.point_jacobian_world(c.link, &c.robot_point);
            let approach = Approach::at_point(&jac, &c.normal, &last.dq, &self.last_dq_task);
            let v_h = ssm.track_speed_of(*key, *speed);
            let t = ssm.target(c.distance, &approach, v_h, &stop);
            tightest = Some(tightest.map_or(t, |x| x.tighter(t)));
        }
        ssm.forget_unseen();
        tightest.map(|t| ssm.apply(&t))
    }
}
