//! The one robot loop, pure: the simulated Panda ([`SimRobot`]) in its scenario's world, with
//! the kinematics computed once per cycle and the report recorded as it runs. The zenoh node
//! and the ideal-arm runner both drive it, so they cannot disagree on what a cycle does.

use nalgebra::UnitQuaternion;
use serde::{Deserialize, Serialize};
use twin_model::{Kinematics, Link, MotionState, Panda, Vector6, Vector7};
use twin_protocol::{
    Diagnostics, FrankaError, OperatorWrench, RobotMode, RobotState, Stamp, Stepping,
};
use twin_world::{
    CycleRecord, ForceSensor, Report, ReportBuilder, Scenario, ScenarioError, ToolSpec, WorldFrame,
};

use crate::dynamic::{JointTracking, TorqueMotion};

mod arm;

use crate::robot::{FinishError, RecoverError, SimConfig, SimRobot, TickEvent};
use arm::arm_of;
pub use arm::{JointTorques, TorqueStartError};

/// A reflex the robot raised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotErrorEvent {
    /// Scenario time (s).
    pub t: f64,
    /// libfranka's name.
    pub error: FrankaError,
    /// The joint (1-7) whose bound the refused command broke, with its value and the bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<f64>,
    /// Cycles in a row the moving robot had no command when it raised this (21 for
    /// `communication_constraints_violation`: more than libfranka's 20 it tolerates).
    #[serde(default)]
    pub cycles_without_command: u32,
    /// How long the stop took, from the cycle that raised it to the robot at rest (s);
    /// `None` while it still brakes when the run ends.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_s: Option<f64>,
    /// The time-optimal stop from the state the robot raised it in, under the same
    /// acceleration and jerk bounds (s): no stop is shorter
    /// ([`twin_model::optimal_stop_time_of`]).
    #[serde(default)]
    pub optimal_stop_s: f64,
}

impl RobotErrorEvent {
    fn raised(t: f64, error: FrankaError, state: &MotionState, robot: &SimRobot) -> Self {
        let v = robot.violation();
        RobotErrorEvent {
            t,
            error,
            joint: v.map(|v| v.joint),
            value: v.map(|v| v.value),
            limit: v.map(|v| v.limit),
            cycles_without_command: robot.missed(),
            stop_s: None,
            optimal_stop_s: twin_model::optimal_stop_time_of(state, robot.limits()),
        }
    }
}

/// What a finished twin hands over.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinOutcome {
    pub report: Report,
    /// Reflexes raised, in order.
    pub robot_errors: Vec<RobotErrorEvent>,
    /// Cycles in which the moving robot got no command and extrapolated.
    pub missed_cycles: u64,
    pub final_state: MotionState,
    pub final_mode: RobotMode,
}

/// The twin of one scenario.
pub struct Twin {
    scenario: Scenario,
    robot: SimRobot,
    panda: Panda,
    /// Kinematics of the robot's current positions.
    kin: Kinematics,
    world: WorldFrame,
    started: bool,
    report: ReportBuilder,
    robot_errors: Vec<RobotErrorEvent>,
    /// The cycle the latest reflex was raised in, while its stop is under way.
    braking_since: Option<usize>,
    missed_cycles: u64,
    /// The wrist sensor, when the scenario simulates one (`[sensor]`).
    sensor: Option<ForceSensor>,
    /// The operator's hands on the handle (base frame, torque about the grip), as last told.
    hand: Vector6,
    /// The operator's message for the coming cycle, if one came.
    operator: Option<OperatorWrench>,
    /// The true arm and the scenario's tool: the torques a state reports, and the plant of a
    /// torque motion.
    arm: twin_model::Dynamics,
    /// The torque motion under way, if any.
    torque: Option<Box<TorqueMotion>>,
    /// The dynamic arm under the robot's joint controller (`[robot] model = "dynamic"`); the
    /// kinematic twin executes the commanded motion exactly.
    tracking: Option<Box<JointTracking>>,
}

impl Twin {
    /// The robot at rest at the scenario's start pose, with the scenario's bounds; room in the
    /// report for `expected_cycles`, or an endless run (`None`: metrics only, no time series).
    pub fn new(
        scenario: &Scenario,
        reflexes: bool,
        expected_cycles: Option<usize>,
    ) -> Result<Self, ScenarioError> {
        let cfg = SimConfig {
            limits: scenario.limits()?,
            reflexes,
            ..SimConfig::default()
        };
        let q0 = Vector7::from(scenario.start);
        let panda = Panda::default();
        let kin = panda.forward_kinematics(&q0);
        let report = match expected_cycles {
            Some(n) => ReportBuilder::new(scenario, &kin, n),
            None => ReportBuilder::new(scenario, &kin, 0).without_time_series(),
        };
        let mut sensor = scenario.sensor.as_ref().map(|spec| {
            let tool = scenario
                .tool
                .as_ref()
                .map(ToolSpec::tool)
                .unwrap_or_else(|| ToolSpec::default().tool());
            ForceSensor::new(spec, &tool)
        });
        let mut world = scenario.world_at(0.0);
        if let Some(s) = &mut sensor {
            world.wrench = Some(read_sensor(s, scenario, 0.0, &kin, &Vector6::zeros(), 0.0));
        }
        let arm = arm_of(scenario);
        Ok(Twin {
            world,
            sensor,
            hand: Vector6::zeros(),
            operator: None,
            scenario: scenario.clone(),
            robot: SimRobot::new(q0, cfg),
            panda,
            kin,
            started: false,
            report,
            robot_errors: Vec::with_capacity(16),
            braking_since: None,
            missed_cycles: 0,
            tracking: (scenario.robot.model == twin_world::robot::RobotModel::Dynamic).then(|| {
                Box::new(JointTracking::new(
                    q0,
                    arm.clone(),
                    &scenario.robot.dynamics,
                    twin_model::FRANKA_GRAVITY,
                ))
            }),
            arm,
            torque: None,
        })
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    pub fn robot(&self) -> &SimRobot {
        &self.robot
    }

    /// Kinematics of the current positions (computed once per cycle, for everyone).
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The world of the current cycle.
    pub fn world(&self) -> &WorldFrame {
        &self.world
    }

    /// Scenario time of the current cycle (s); it starts when a controller first commands.
    pub fn time_s(&self) -> f64 {
        self.world.time_s
    }

    /// Whether a controller has commanded yet.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Cycles run since the start.
    pub fn cycles(&self) -> usize {
        self.report.cycles()
    }

    /// The robot state message of the current cycle, stamped `stamp` (the node's wall clock,
    /// or [`Stamp::from_clock_s`] of the twin's time where a run must repeat exactly).
    pub fn state_message(
        &self,
        seq: u64,
        stamp: Stamp,
        stepping: Stepping,
        last_command_seq: u64,
    ) -> RobotState {
        let s = self.robot.state();
        let m = self.measured();
        let flange = self.kin.frame(Link::Flange);
        let quat = UnitQuaternion::from_rotation_matrix(&flange.rotation);
        RobotState {
            seq,
            stamp,
            time_s: self.world.time_s,
            q: m.q.into(),
            dq: m.dq.into(),
            dq_c: s.dq.into(),
            ddq_c: s.ddq.into(),
            flange_position: flange.translation.vector.into(),
            flange_orientation: [quat.i, quat.j, quat.k, quat.w],
            mode: self.robot.mode(),
            error: self.robot.error(),
            stepping,
            missed_cycles: self.robot.missed(),
            last_command_seq,
        }
    }

    /// What the operator's hands do in the coming cycle (the message answering this cycle's
    /// state; `None` when none came: the hands hold as they were). The sensor reads it from
    /// the next cycle on, as a real sensor reads a push a sample after it.
    pub fn set_operator(&mut self, message: Option<&OperatorWrench>) {
        self.operator = message.copied();
        if let Some(m) = message {
            self.hand = Vector6::new(
                m.force[0],
                m.force[1],
                m.force[2],
                m.torque[0],
                m.torque[1],
                m.torque[2],
            );
        }
    }

    /// The operator's hands leave the handle (their node went silent): the sensor reads the
    /// tool alone from the next cycle, and an admittance controller comes to rest.
    pub fn release_hands(&mut self) {
        self.hand = Vector6::zeros();
        self.operator = None;
    }

    /// The true load on the sensor and its bias (`None` without a simulated sensor).
    pub fn sensor_load(&self) -> Option<twin_model::SensorLoad> {
        self.sensor.as_ref().map(|s| s.load)
    }

    /// One cycle: the command that arrived for it (if any) with the controller's diagnostics
    /// of it and its computation time (us). Allocation-free but for a raised reflex.
    pub fn step(
        &mut self,
        command: Option<&Vector7>,
        diagnostics: Option<&Diagnostics>,
        cycle_us: f64,
    ) -> TickEvent {
        let before = *self.robot.state();
        let measured_before = self.measured();
        let mode = self.robot.mode();
        let event = self.tick(command);
        if !self.started && event == TickEvent::Idle {
            return event;
        }
        // the joint controller moves the dynamic arm from the first driven cycle on (before it,
        // at rest, it holds exactly: a run is the same however long the twin idled first)
        if self.torque.is_none() && self.tracking.is_some() {
            let external = self.external_torque();
            if let Some(t) = &mut self.tracking {
                t.cycle(self.robot.state(), &external, self.robot.period());
            }
        }
        self.started = true;
        if command.is_none() && mode == RobotMode::Move {
            self.missed_cycles += 1;
        }
        let violation = match event {
            TickEvent::Raised(e) => {
                self.robot_errors.push(RobotErrorEvent::raised(
                    self.world.time_s,
                    e,
                    &before,
                    &self.robot,
                ));
                self.braking_since = Some(self.report.cycles());
                (e != FrankaError::CommunicationConstraintsViolation).then_some(e)
            }
            TickEvent::Violated(e) => Some(e),
            _ => None,
        };
        let applied = command.is_some()
            && matches!(
                event,
                TickEvent::Applied | TickEvent::Raised(_) | TickEvent::Violated(_)
            );
        let measured = self.measured();
        let kin_next = self.panda.forward_kinematics(&measured.q);
        self.report.record(&CycleRecord {
            t: self.world.time_s,
            kin: &self.kin,
            kin_next: &kin_next,
            q: &measured_before.q,
            executed: &measured.dq,
            world: &self.world,
            control: if applied { diagnostics } else { None },
            violation,
            cycle_us,
            operator: self.operator.as_ref(),
        });
        self.kin = kin_next;
        let t = self.report.cycles() as f64 * self.robot.period();
        self.world = self.scenario.world_at(t);
        if let Some(s) = &mut self.sensor {
            let period = self.robot.period();
            self.world.wrench = Some(read_sensor(
                s,
                &self.scenario,
                t,
                &self.kin,
                &self.hand,
                period,
            ));
        }
        self.operator = None;
        if let Some(from) = self.braking_since {
            if self.robot.at_rest() {
                // the raising cycle braked too: it counts
                let cycles = self.report.cycles() - from;
                if let Some(e) = self.robot_errors.last_mut() {
                    e.stop_s = Some(cycles as f64 * self.robot.period());
                }
                self.braking_since = None;
            }
        }
        event
    }

    /// Clears a reflex once the robot stands still (libfranka's `automaticErrorRecovery`).
    pub fn recover(&mut self) -> Result<FrankaError, RecoverError> {
        self.robot.recover()
    }

    /// Ends the current motion at rest (see [`SimRobot::finish`]); a torque motion hands the
    /// arm to the robot's own controller, which brakes it to rest.
    pub fn finish_motion(&mut self) -> Result<(), FinishError> {
        if self.end_torque() {
            self.robot.stop();
            return Ok(());
        }
        self.robot.finish()
    }

    /// Brakes to rest without an error, then idles (see [`SimRobot::stop`]).
    pub fn stop_motion(&mut self) {
        self.end_torque();
        self.robot.stop()
    }

    /// Puts the robot in reflex with `error`, recorded as the reflexes it raised are.
    pub fn abort(&mut self, error: FrankaError) {
        if self.robot.mode() == RobotMode::Reflex {
            return;
        }
        self.end_torque();
        let before = *self.robot.state();
        self.robot.abort(error);
        let mut event = RobotErrorEvent::raised(self.world.time_s, error, &before, &self.robot);
        (event.joint, event.value, event.limit) = (None, None, None);
        // the abort braked once already, outside a cycle: it counts as the stop's first
        if self.robot.at_rest() {
            event.stop_s = Some(self.robot.period());
            self.braking_since = None;
        } else {
            self.braking_since = Some(self.report.cycles().saturating_sub(1));
        }
        self.robot_errors.push(event);
    }

    /// The wrench the world exerts on the arm (base frame; the torque about `point`, base
    /// frame): the operator's hands at the grip and the scenario's applied wrench at the
    /// flange. What a robot's external-wrench estimate would show, without its noise.
    pub fn external_wrench(&self, point: &nalgebra::Vector3<f64>) -> Vector6 {
        external_wrench(
            &self.kin,
            &self.scenario,
            self.sensor.as_ref(),
            &self.hand,
            self.world.time_s,
            point,
        )
    }

    /// The report and what the robot went through; the twin goes on with an empty report
    /// (a node's services may still hold it).
    pub fn finish(&mut self) -> TwinOutcome {
        let fresh = ReportBuilder::new(&self.scenario, &self.kin, 0).without_time_series();
        let mut report = std::mem::replace(&mut self.report, fresh).finish();
        report.tracking = self.tracking.as_ref().map(|t| t.figures());
        TwinOutcome {
            final_state: self.measured(),
            final_mode: self.robot.mode(),
            report,
            robot_errors: std::mem::take(&mut self.robot_errors),
            missed_cycles: self.missed_cycles,
        }
    }
}

/// The world's wrench on the arm at `t` (base frame; the torque about `point`): the hands at
/// the grip and the scenario's applied wrench at the flange.
fn external_wrench(
    kin: &Kinematics,
    scenario: &Scenario,
    sensor: Option<&ForceSensor>,
    hand: &Vector6,
    t: f64,
    point: &nalgebra::Vector3<f64>,
) -> Vector6 {
    let flange = kin.frame(Link::Flange);
    let r = flange.rotation;
    let grip = match sensor {
        Some(s) => flange * nalgebra::Point3::from(s.grip()),
        None => nalgebra::Point3::from(flange.translation.vector),
    };
    let f_hand = hand.fixed_rows::<3>(0).into_owned();
    let mut tau = hand.fixed_rows::<3>(3) + (grip.coords - point).cross(&f_hand);
    let mut f = f_hand;
    if let Some(applied) = scenario.wrench_at(t) {
        let fa = r * applied.fixed_rows::<3>(0);
        f += fa;
        tau += r * applied.fixed_rows::<3>(3) + (flange.translation.vector - point).cross(&fa);
    }
    Vector6::new(f[0], f[1], f[2], tau[0], tau[1], tau[2])
}

/// The simulated sensor's reading at time `t` and the kinematics `kin` (sensor frame): the
/// hands' wrench, the scenario's own applied wrench then, the weight beyond the sensor, and
/// its errors (`dt` since the last reading, for the drift).
fn read_sensor(
    sensor: &mut ForceSensor,
    scenario: &Scenario,
    t: f64,
    kin: &Kinematics,
    hand: &Vector6,
    dt: f64,
) -> Vector6 {
    let applied = scenario.wrench_at(t).unwrap_or_else(Vector6::zeros);
    sensor.read(kin.frame(Link::Flange), hand, &applied, dt)
}
