//! Scenarios (TOML, shipped in `data/scenarios/`) and the lockstep runner: the controller and an
//! ideal velocity-integrating arm, stepped as fast as the CPU allows, with the report of the
//! thesis's metrics.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;
use twin_model::{
    Bound, JointLimits, LinkCapsules, MotionCheck, MotionState, Panda, Pose, TaskFrame,
    TaskSelection, Vector6, Vector7,
};

use crate::admittance::{
    admittance_step, wrench_to_base, AdmittanceMode, AdmittanceParams, AdmittanceState,
};
use crate::controller::{
    Activation, ConfigError, Controller, ControllerConfig, Method, StepOutput, StepStatus,
};
use crate::cost::{Cost, JointLimitDistance, Manipulability, NoCost, PlaneDistance};
use crate::solver::{SolverChoice, SolverKind};

/// The default scenario (the thesis's plane case with NSBM), embedded so every command works
/// from any directory.
pub const DEFAULT_SCENARIO: &str = include_str!("../../data/scenarios/plane-nsbm.toml");

/// Loads `path`, or the embedded default when none is given.
pub fn load_or_default(path: Option<&Path>) -> Result<Scenario, ScenarioError> {
    match path {
        Some(p) => Scenario::from_file(p),
        None => Scenario::from_toml_str(DEFAULT_SCENARIO, "embedded plane-nsbm.toml"),
    }
}

/// Why a scenario could not be loaded or run.
#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {message}")]
    Io { path: String, message: String },
    #[error("scenario {source_name}: {message}")]
    Parse {
        source_name: String,
        message: String,
    },
    #[error("scenario {source_name}: {message}")]
    Invalid {
        source_name: String,
        message: String,
    },
    #[error("scenario {source_name}: {source}")]
    Config {
        source_name: String,
        source: ConfigError,
    },
}

/// Task rows: a preset or explicit rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TaskSpec {
    /// `"full"` (6-D) or `"welding"` (5-D, rotation about the tool's y free).
    Preset(String),
    /// Explicit rows (vx, vy, vz, wx, wy, wz) and frame.
    Rows {
        rows: [bool; 6],
        #[serde(default)]
        frame: TaskFrame,
    },
}

impl TaskSpec {
    fn selection(&self) -> Result<TaskSelection, String> {
        match self {
            TaskSpec::Preset(p) if p == "full" => Ok(TaskSelection::full()),
            TaskSpec::Preset(p) if p == "welding" => Ok(TaskSelection::welding()),
            TaskSpec::Preset(p) => Err(format!(
                "unknown task preset `{p}` (use \"full\" or \"welding\")"
            )),
            TaskSpec::Rows { rows, frame } => Ok(TaskSelection {
                rows: *rows,
                frame: *frame,
            }),
        }
    }
}

/// What the end effector is asked to do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EeCommand {
    /// Hold position and orientation (the case studies).
    Hold,
    /// A constant base-frame twist (m/s, rad/s) from `from_s` to `to_s`.
    Twist {
        twist: [f64; 6],
        #[serde(default)]
        from_s: f64,
        #[serde(default = "infinity")]
        to_s: f64,
    },
    /// Admittance control on a constant wrench (sensor frame = flange) from `from_s` to `to_s`.
    Admittance {
        mode: AdmittanceMode,
        wrench: [f64; 6],
        #[serde(default)]
        from_s: f64,
        #[serde(default = "infinity")]
        to_s: f64,
    },
}

fn infinity() -> f64 {
    f64::INFINITY
}

/// The moving obstacle of the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Obstacle {
    None,
    /// A plane `normal . x = offset`, its offset moving at `speed` from `start_offset` until it
    /// reaches `stop_offset` (thesis section 3.3: x = -0.5 m to -0.1 m at 0.4 m/s).
    Plane {
        normal: [f64; 3],
        start_offset: f64,
        speed: f64,
        stop_offset: f64,
    },
}

impl Obstacle {
    /// Plane normal and offset at time `t`.
    pub fn plane_at(&self, t: f64) -> Option<(Vector3<f64>, f64)> {
        match self {
            Obstacle::None => None,
            Obstacle::Plane {
                normal,
                start_offset,
                speed,
                stop_offset,
            } => {
                let n = Vector3::from(*normal).normalize();
                let travelled = start_offset + speed * t;
                let offset = if *speed >= 0.0 {
                    travelled.min(*stop_offset)
                } else {
                    travelled.max(*stop_offset)
                };
                Some((n, offset))
            }
        }
    }
}

/// The null-space cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CostSpec {
    None,
    /// Distance of a link's origin to the obstacle plane (default link 4, as the thesis).
    PlaneDistance {
        #[serde(default = "default_link")]
        link: twin_model::Link,
    },
    JointLimits,
    Manipulability,
}

fn default_link() -> twin_model::Link {
    twin_model::Link::Link4
}

/// One bound overridden: joint (1-based), which bound, new value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoundOverride {
    pub joint: usize,
    pub bound: Bound,
    pub value: f64,
}

/// A scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub duration_s: f64,
    /// Start pose (rad), at rest.
    pub start: [f64; 7],
    pub method: Method,
    #[serde(default = "default_task")]
    pub task: TaskSpec,
    #[serde(default = "default_ee")]
    pub ee_command: EeCommand,
    #[serde(default = "default_obstacle")]
    pub obstacle: Obstacle,
    #[serde(default = "default_cost")]
    pub cost: CostSpec,
    #[serde(default)]
    pub activation: Activation,
    #[serde(default)]
    pub solver: SolverChoice,
    #[serde(default)]
    pub bound_overrides: Vec<BoundOverride>,
    /// Lost commands in a row the bounds tolerate (see `SafeBoundsConfig::lost_cycles`);
    /// default 3 as libfranka; 0 gives the thesis's bounds exactly.
    #[serde(default)]
    pub lost_cycles: Option<f64>,
}

fn default_task() -> TaskSpec {
    TaskSpec::Preset("full".into())
}
fn default_ee() -> EeCommand {
    EeCommand::Hold
}
fn default_obstacle() -> Obstacle {
    Obstacle::None
}
fn default_cost() -> CostSpec {
    CostSpec::None
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates TOML text; `source_name` names it in errors.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            source_name: source_name.into(),
            message: e.to_string(),
        })?;
        s.validate(source_name)?;
        Ok(s)
    }

    fn validate(&self, source_name: &str) -> Result<(), ScenarioError> {
        let invalid = |message: String| ScenarioError::Invalid {
            source_name: source_name.into(),
            message,
        };
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 3600.0) {
            return Err(invalid(format!(
                "duration_s must be in (0, 3600], got {}",
                self.duration_s
            )));
        }
        let task = self.task.selection().map_err(invalid)?;
        task.validate().map_err(|e| invalid(e.to_string()))?;
        let limits = self.limits().map_err(invalid)?;
        limits.validate().map_err(|e| invalid(e.to_string()))?;
        self.controller_config().map_err(invalid)?;
        if let Err(v) = limits.check_position(&Vector7::from(self.start)) {
            return Err(invalid(format!("start pose: {v}")));
        }
        if let Obstacle::Plane {
            normal,
            start_offset,
            speed,
            stop_offset,
        } = &self.obstacle
        {
            let vals = [
                normal[0],
                normal[1],
                normal[2],
                *start_offset,
                *speed,
                *stop_offset,
            ];
            if vals.iter().any(|v| !v.is_finite()) || Vector3::from(*normal).norm() < 1e-9 {
                return Err(invalid(
                    "obstacle plane needs a finite non-zero normal and finite offsets".into(),
                ));
            }
        }
        if matches!(self.cost, CostSpec::PlaneDistance { .. }) && self.obstacle == Obstacle::None {
            return Err(invalid(
                "cost plane_distance needs an obstacle of kind plane".into(),
            ));
        }
        Ok(())
    }

    /// Table 3.1 with the scenario's overrides.
    pub fn limits(&self) -> Result<JointLimits, String> {
        let mut l = JointLimits::panda();
        for o in &self.bound_overrides {
            if !(1..=7).contains(&o.joint) {
                return Err(format!(
                    "bound override names joint {}, joints are 1..7",
                    o.joint
                ));
            }
            let i = o.joint - 1;
            match o.bound {
                Bound::Velocity => l.dq_max[i] = o.value,
                Bound::Acceleration => l.ddq_max[i] = o.value,
                Bound::Jerk => l.dddq_max[i] = o.value,
                Bound::Position => {
                    return Err("position bounds cannot be overridden, only rates".into())
                }
            }
        }
        Ok(l)
    }

    /// The controller settings this scenario asks for.
    pub fn controller_config(&self) -> Result<ControllerConfig, String> {
        let mut config = ControllerConfig {
            method: self.method,
            task: self.task.selection()?,
            limits: self.limits()?,
            activation: self.activation,
            solver: self.solver,
            ..ControllerConfig::default()
        };
        if let Some(n) = self.lost_cycles {
            if !(n.is_finite() && (0.0..=20.0).contains(&n)) {
                return Err(format!("lost_cycles must be in 0..=20, got {n}"));
            }
            config.bounds.lost_cycles = n;
        }
        Ok(config)
    }
}

/// JSON has no infinity: an infinite distance is written as null and read back as infinity.
mod infinite_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}

/// Samples kept for percentiles: about 17 minutes at 1 kHz; past that the older half goes, so
/// an endless run keeps bounded memory and percentiles of its recent past.
pub const PERCENTILE_WINDOW: usize = 1 << 20;

/// Appends a sample, dropping the older half when the window is full.
pub fn push_window(samples: &mut Vec<f64>, x: f64) {
    if samples.len() >= PERCENTILE_WINDOW {
        samples.drain(..PERCENTILE_WINDOW / 2);
    }
    samples.push(x);
}

/// Percentiles of the cycle time (us).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl Percentiles {
    /// From unsorted samples.
    pub fn of(samples: &mut [f64]) -> Self {
        if samples.is_empty() {
            return Percentiles::default();
        }
        samples.sort_by(|a, b| a.total_cmp(b));
        let at = |p: f64| samples[((samples.len() - 1) as f64 * p).round() as usize];
        Percentiles {
            p50: at(0.5),
            p99: at(0.99),
            max: samples[samples.len() - 1],
        }
    }
}

/// One cycle of the time series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub t: f64,
    pub q: [f64; 7],
    pub dq: [f64; 7],
    /// Distance of the cost's point to the obstacle (m), or the cost's clearance (JSON null
    /// when infinite: no obstacle and a cost without clearance).
    #[serde(with = "infinite_as_null")]
    pub distance: f64,
    /// Activation factor s.
    pub s: f64,
    /// OGPM / GPM gain k.
    pub gain: f64,
    /// NSBM coefficients (null-space dimension entries).
    pub coefficients: Vec<f64>,
    pub status: StepStatus,
}

/// The report of a run (JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub scenario: String,
    pub method: String,
    pub cycles: usize,
    pub duration_s: f64,
    /// Smallest distance of the cost's point to the obstacle (m).
    #[serde(with = "infinite_as_null")]
    pub min_distance_m: f64,
    /// Smallest distance of any moving arm capsule surface (links 1..7) to the obstacle plane (m).
    pub min_capsule_distance_m: Option<f64>,
    /// Cycles whose command breaks a bound of Table 3.1 as the robot checks it.
    pub limit_violations: usize,
    /// The same, per libfranka error name.
    pub violations_by_error: BTreeMap<String, usize>,
    pub max_abs_joint_velocity: [f64; 7],
    /// Largest deviation of the TCP from the commanded motion, over the task's rows.
    pub ee_drift_position_m: f64,
    pub ee_drift_orientation_rad: f64,
    /// Fraction of cycles with s > 0.
    pub null_space_active_fraction: f64,
    /// The thesis's "distance increase" (Figure 3.14): next-step distance with the null-space
    /// command minus without it, mean weighted by s (m).
    pub mean_distance_increase_m: f64,
    pub cycle_time_us: Percentiles,
    /// Cycles per step status and per solver.
    pub status_counts: BTreeMap<String, usize>,
    pub solver_counts: BTreeMap<String, usize>,
    pub time_series: Vec<Sample>,
}

/// The scenario's cost for one cycle, without boxing.
enum ScenarioCost {
    None(NoCost),
    Plane(PlaneDistance),
    JointLimits(JointLimitDistance),
    Manipulability(Manipulability),
}

impl Cost for ScenarioCost {
    fn evaluate(
        &self,
        panda: &Panda,
        kin: &twin_model::Kinematics,
        q: &Vector7,
    ) -> crate::cost::CostEval {
        match self {
            ScenarioCost::None(c) => c.evaluate(panda, kin, q),
            ScenarioCost::Plane(c) => c.evaluate(panda, kin, q),
            ScenarioCost::JointLimits(c) => c.evaluate(panda, kin, q),
            ScenarioCost::Manipulability(c) => c.evaluate(panda, kin, q),
        }
    }
}

fn plane_distance_of(
    n: &Vector3<f64>,
    offset: f64,
    panda: &Panda,
    q: &Vector7,
    link: twin_model::Link,
) -> f64 {
    let kin = panda.forward_kinematics(q);
    n.dot(&kin.origin(link)) - offset
}

fn key<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

impl Scenario {
    /// The wrench the world applies to the sensor at `t` (sensor frame = flange), if the
    /// scenario asks for admittance control.
    pub fn wrench_at(&self, t: f64) -> Option<Vector6> {
        match &self.ee_command {
            EeCommand::Admittance {
                wrench,
                from_s,
                to_s,
                ..
            } => Some(if t >= *from_s && t < *to_s {
                Vector6::from(*wrench)
            } else {
                Vector6::zeros()
            }),
            _ => None,
        }
    }

    fn invalid(&self, message: String) -> ScenarioError {
        ScenarioError::Invalid {
            source_name: self.name.clone(),
            message,
        }
    }
}

/// The controller side of a scenario, pure: given the measured state, the world's obstacle and
/// the sensor's wrench, one command. The controller node is a thin shell around it, and the
/// lockstep runner below drives it directly.
pub struct ScenarioController {
    scenario: Scenario,
    controller: Controller,
    admittance: AdmittanceState,
    params: AdmittanceParams,
    panda: Panda,
    period: f64,
}

/// One cycle of [`ScenarioController`]: the command and the task twist it was asked for.
#[derive(Debug, Clone, Copy)]
pub struct ControlCycle {
    pub out: StepOutput,
    /// Task twist asked for (base frame, before the task scale).
    pub twist: Vector6,
}

impl ScenarioController {
    /// Builds the controller the scenario asks for, at its start pose.
    pub fn new(scenario: &Scenario) -> Result<Self, ScenarioError> {
        let config = scenario
            .controller_config()
            .map_err(|m| scenario.invalid(m))?;
        let period = config.bounds.period;
        let panda = Panda::default();
        let q0 = Vector7::from(scenario.start);
        let controller =
            Controller::new(config, panda.clone(), q0).map_err(|source| ScenarioError::Config {
                source_name: scenario.name.clone(),
                source,
            })?;
        let kin0 = panda.forward_kinematics(&q0);
        let params = match &scenario.ee_command {
            EeCommand::Admittance {
                mode: AdmittanceMode::Translational,
                ..
            } => AdmittanceParams::translational(),
            _ => AdmittanceParams::full(),
        };
        Ok(ScenarioController {
            scenario: scenario.clone(),
            controller,
            admittance: AdmittanceState::new(kin0.tcp.rotation),
            params,
            panda,
            period,
        })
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
        let kin = self.panda.forward_kinematics(&commanded.q);
        self.admittance = AdmittanceState::new(kin.tcp.rotation);
        self.controller.reset(commanded);
    }

    /// Continues from the robot's commanded motion when it differs from the last command sent
    /// (the robot extrapolated cycles whose command was late), keeping the admittance state.
    pub fn resync(&mut self, commanded: MotionState) {
        self.controller.reset(commanded);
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
                diagnostics: crate::controller::Diagnostics {
                    status: StepStatus::SafeStop,
                    solver: SolverKind::None,
                    activation: 0.0,
                    gain: 0.0,
                    coefficients: [0.0; crate::solver::MAX_VARS],
                    null_dim: 0,
                    task_scale: 0.0,
                    cost: 0.0,
                    clearance: f64::MAX,
                    manipulability: 0.0,
                    input_error: None,
                },
            },
            twist: Vector6::zeros(),
        }
    }

    /// One cycle at scenario time `t`: `plane` is the obstacle as the world publishes it,
    /// `wrench` the sensor reading (ignored unless the scenario uses admittance).
    pub fn step(
        &mut self,
        t: f64,
        q: &Vector7,
        plane: Option<(Vector3<f64>, f64)>,
        wrench: Option<&Vector6>,
    ) -> ControlCycle {
        let kin = self.panda.forward_kinematics(q);
        let cost = match (&self.scenario.cost, plane) {
            (CostSpec::PlaneDistance { link }, Some((n, offset))) => {
                ScenarioCost::Plane(PlaneDistance {
                    link: *link,
                    point: Vector3::zeros(),
                    normal: n,
                    offset,
                })
            }
            (CostSpec::JointLimits, _) => ScenarioCost::JointLimits(JointLimitDistance),
            (CostSpec::Manipulability, _) => ScenarioCost::Manipulability(Manipulability),
            _ => ScenarioCost::None(NoCost),
        };
        let twist = match &self.scenario.ee_command {
            EeCommand::Hold => Vector6::zeros(),
            EeCommand::Twist {
                twist,
                from_s,
                to_s,
            } => {
                if t >= *from_s && t < *to_s {
                    Vector6::from(*twist)
                } else {
                    Vector6::zeros()
                }
            }
            EeCommand::Admittance { .. } => {
                let w = wrench.copied().unwrap_or_else(Vector6::zeros);
                let flange = *kin.frame(twin_model::Link::Flange);
                let wb = wrench_to_base(&w, &flange, &kin.tcp);
                admittance_step(
                    &mut self.admittance,
                    &wb,
                    &kin.tcp.rotation,
                    &self.params,
                    self.period,
                )
            }
        };
        let out = self.controller.step(q, &twist, &cost);
        self.admittance.scale(out.diagnostics.task_scale);
        ControlCycle { out, twist }
    }
}

/// What the report needs of one executed cycle.
#[derive(Debug, Clone, Copy)]
pub struct CycleRecord<'a> {
    /// Scenario time of the cycle (s).
    pub t: f64,
    /// Joint positions the command was computed at, and after the robot executed it.
    pub q: &'a Vector7,
    pub q_next: &'a Vector7,
    /// The controller's cycle, or `None` if no command arrived (the robot extrapolated or
    /// stopped).
    pub control: Option<&'a ControlCycle>,
    /// The libfranka error the robot raised on this cycle's command, if any.
    pub violation: Option<&'static str>,
    /// Time the controller took (us).
    pub cycle_us: f64,
}

/// Accumulates the report of a run, cycle by cycle, whoever runs the cycles.
pub struct ReportBuilder {
    scenario: Scenario,
    panda: Panda,
    capsules: LinkCapsules,
    task: TaskSelection,
    period: f64,
    plane_link: twin_model::Link,
    report: Report,
    cycle_us: Vec<f64>,
    active: usize,
    weighted_increase: f64,
    weight: f64,
    ref_pos: Vector3<f64>,
    ref_rot: Rotation3<f64>,
    keep_time_series: bool,
}

impl ReportBuilder {
    /// Keeps only the metrics, not the per-cycle time series (runs without an end).
    pub fn without_time_series(mut self) -> Self {
        self.keep_time_series = false;
        self.report.time_series = Vec::new();
        self
    }

    /// A report for `scenario`, room reserved for `expected_cycles`.
    pub fn new(scenario: &Scenario, expected_cycles: usize) -> Result<Self, ScenarioError> {
        let config = scenario
            .controller_config()
            .map_err(|m| scenario.invalid(m))?;
        let panda = Panda::default();
        let kin0 = panda.forward_kinematics(&Vector7::from(scenario.start));
        Ok(ReportBuilder {
            scenario: scenario.clone(),
            capsules: LinkCapsules::panda(),
            task: config.task,
            period: config.bounds.period,
            plane_link: match scenario.cost {
                CostSpec::PlaneDistance { link } => link,
                _ => twin_model::Link::Link4,
            },
            report: Report {
                scenario: scenario.name.clone(),
                method: scenario.method.name().into(),
                cycles: 0,
                duration_s: 0.0,
                min_distance_m: f64::INFINITY,
                min_capsule_distance_m: None,
                limit_violations: 0,
                violations_by_error: BTreeMap::new(),
                max_abs_joint_velocity: [0.0; 7],
                ee_drift_position_m: 0.0,
                ee_drift_orientation_rad: 0.0,
                null_space_active_fraction: 0.0,
                mean_distance_increase_m: 0.0,
                cycle_time_us: Percentiles::default(),
                status_counts: BTreeMap::new(),
                solver_counts: BTreeMap::new(),
                time_series: Vec::with_capacity(expected_cycles.min(PERCENTILE_WINDOW)),
            },
            cycle_us: Vec::with_capacity(expected_cycles.min(PERCENTILE_WINDOW)),
            active: 0,
            weighted_increase: 0.0,
            weight: 0.0,
            ref_pos: kin0.tcp.translation.vector,
            ref_rot: kin0.tcp.rotation,
            keep_time_series: true,
            panda,
        })
    }

    /// Adds one executed cycle.
    pub fn record(&mut self, c: &CycleRecord<'_>) {
        let report = &mut self.report;
        report.cycles += 1;
        let kin = self.panda.forward_kinematics(c.q);
        if let Some(name) = c.violation {
            report.limit_violations += 1;
            *report
                .violations_by_error
                .entry(name.to_string())
                .or_default() += 1;
        }
        let dq = (c.q_next - c.q) / self.period;
        let commanded = c.control.map_or(dq, |cc| cc.out.dq);
        for i in 0..7 {
            report.max_abs_joint_velocity[i] =
                report.max_abs_joint_velocity[i].max(commanded[i].abs());
        }
        let plane = self.scenario.obstacle.plane_at(c.t);
        let d = c.control.map(|cc| cc.out.diagnostics);
        let distance = match plane {
            Some((n, offset)) => {
                let link = self.plane_link;
                let dist = n.dot(&kin.origin(link)) - offset;
                if let Some(cc) = c.control {
                    let with_null = plane_distance_of(
                        &n,
                        offset,
                        &self.panda,
                        &(c.q + cc.out.dq * self.period),
                        link,
                    );
                    let without = plane_distance_of(
                        &n,
                        offset,
                        &self.panda,
                        &(c.q + cc.out.dq_task * self.period),
                        link,
                    );
                    let s = cc.out.diagnostics.activation;
                    self.weighted_increase += s * (with_null - without);
                    self.weight += s;
                }
                let caps = self
                    .capsules
                    .capsules
                    .iter()
                    // the base is fixed: the thesis's plane stops at x = -0.1 m, inside it
                    .filter(|c| c.link != twin_model::Link::Link0)
                    .map(|c| {
                        let (a, b) = c.world_segment(&kin);
                        (n.dot(&a) - offset).min(n.dot(&b) - offset) - c.radius
                    })
                    .fold(f64::INFINITY, f64::min);
                report.min_capsule_distance_m =
                    Some(report.min_capsule_distance_m.map_or(caps, |m| m.min(caps)));
                dist
            }
            None => d.map_or(f64::INFINITY, |d| d.clearance),
        };
        report.min_distance_m = report.min_distance_m.min(distance);
        match d {
            Some(d) => {
                if d.activation > 0.0 {
                    self.active += 1;
                }
                *report.status_counts.entry(key(&d.status)).or_default() += 1;
                if d.solver != SolverKind::None {
                    *report.solver_counts.entry(key(&d.solver)).or_default() += 1;
                }
                push_window(&mut self.cycle_us, c.cycle_us);
            }
            None => *report.status_counts.entry("missed".into()).or_default() += 1,
        }

        // reference motion: integrate the executed task twist
        if let Some(cc) = c.control {
            let executed = cc.twist * cc.out.diagnostics.task_scale;
            self.ref_pos += Vector3::new(executed[0], executed[1], executed[2]) * self.period;
            let w = Vector3::new(executed[3], executed[4], executed[5]) * self.period;
            self.ref_rot = Rotation3::new(w) * self.ref_rot;
        }
        let kin_next = self.panda.forward_kinematics(c.q_next);
        let (dp, dr) = drift(&self.task, &kin_next.tcp, &self.ref_pos, &self.ref_rot);
        report.ee_drift_position_m = report.ee_drift_position_m.max(dp);
        report.ee_drift_orientation_rad = report.ee_drift_orientation_rad.max(dr);

        if !self.keep_time_series {
            return;
        }
        report.time_series.push(Sample {
            t: c.t,
            q: (*c.q).into(),
            dq: commanded.into(),
            distance,
            s: d.map_or(0.0, |d| d.activation),
            gain: d.map_or(0.0, |d| d.gain),
            coefficients: d.map_or(Vec::new(), |d| d.coefficients[..d.null_dim.min(6)].to_vec()),
            status: d.map_or(StepStatus::SafeStop, |d| d.status),
        });
    }

    /// Cycles recorded so far.
    pub fn cycles(&self) -> usize {
        self.report.cycles
    }

    /// The report.
    pub fn finish(mut self) -> Report {
        let cycles = self.report.cycles;
        self.report.duration_s = cycles as f64 * self.period;
        self.report.null_space_active_fraction = self.active as f64 / cycles.max(1) as f64;
        self.report.mean_distance_increase_m = if self.weight > 0.0 {
            self.weighted_increase / self.weight
        } else {
            0.0
        };
        self.report.cycle_time_us = Percentiles::of(&mut self.cycle_us);
        self.report
    }
}

/// Runs a scenario in lockstep with an ideal velocity-integrating arm that executes every
/// command (and counts the ones the real robot would refuse); `progress(cycle, total)` is
/// called every 100 cycles.
pub fn run(
    scenario: &Scenario,
    mut progress: impl FnMut(usize, usize),
) -> Result<Report, ScenarioError> {
    let mut ctl = ScenarioController::new(scenario)?;
    let limits = ctl.controller().config().limits;
    let period = ctl.controller().config().bounds.period;
    let check = MotionCheck::new(limits);
    let cycles = (scenario.duration_s / period).round() as usize;
    let mut robot = MotionState::at_rest(Vector7::from(scenario.start));
    let mut builder = ReportBuilder::new(scenario, cycles)?;

    for k in 0..cycles {
        let t = k as f64 * period;
        let q = robot.q;
        let started = Instant::now();
        let cycle = ctl.step(
            t,
            &q,
            scenario.obstacle.plane_at(t),
            scenario.wrench_at(t).as_ref(),
        );
        let cycle_us = started.elapsed().as_secs_f64() * 1e6;
        // the robot's check, then the ideal arm executes the command whatever it was
        let violation = match check.check(&robot, &cycle.out.dq) {
            Ok(next) => {
                robot = next;
                None
            }
            Err(v) => {
                robot = robot.advanced(&cycle.out.dq, period);
                Some(v.bound.franka_error())
            }
        };
        builder.record(&CycleRecord {
            t,
            q: &q,
            q_next: &robot.q,
            control: Some(&cycle),
            violation,
            cycle_us,
        });
        if k % 100 == 0 {
            progress(k, cycles);
        }
    }
    progress(cycles, cycles);
    Ok(builder.finish())
}

/// Position and orientation error of the TCP against the reference, over the task's rows
/// (free rows, such as the welding tip's spin, do not count).
fn drift(
    task: &TaskSelection,
    tcp: &Pose,
    ref_pos: &Vector3<f64>,
    ref_rot: &Rotation3<f64>,
) -> (f64, f64) {
    let dp = tcp.translation.vector - ref_pos;
    let dr = (tcp.rotation * ref_rot.inverse()).scaled_axis();
    let (dp, dr) = match task.frame {
        TaskFrame::Base => (dp, dr),
        TaskFrame::Tool => {
            let rt = tcp.rotation.inverse();
            (rt * dp, rt * dr)
        }
    };
    let pick = |v: Vector3<f64>, offset: usize| {
        Vector3::from_fn(|i, _| if task.rows[offset + i] { v[i] } else { 0.0 }).norm()
    };
    (pick(dp, 0), pick(dr, 3))
}
