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
    Activation, ConfigError, Controller, ControllerConfig, Method, StepStatus,
};
use crate::cost::{Cost, JointLimitDistance, Manipulability, NoCost, PlaneDistance};
use crate::solver::{SolverChoice, SolverKind};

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
        Ok(ControllerConfig {
            method: self.method,
            task: self.task.selection()?,
            limits: self.limits()?,
            activation: self.activation,
            solver: self.solver,
            ..ControllerConfig::default()
        })
    }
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
    /// Distance of the cost's point to the obstacle (m), or the cost's clearance.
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

/// Runs a scenario in lockstep; `progress(cycle, total)` is called every 100 cycles.
pub fn run(
    scenario: &Scenario,
    mut progress: impl FnMut(usize, usize),
) -> Result<Report, ScenarioError> {
    let source_name = scenario.name.clone();
    let config = scenario
        .controller_config()
        .map_err(|message| ScenarioError::Invalid {
            source_name: source_name.clone(),
            message,
        })?;
    let task = config.task;
    let limits = config.limits;
    let period = config.bounds.period;
    let panda = Panda::default();
    let q0 = Vector7::from(scenario.start);
    let mut controller =
        Controller::new(config, panda.clone(), q0).map_err(|source| ScenarioError::Config {
            source_name: source_name.clone(),
            source,
        })?;
    let capsules = LinkCapsules::panda();
    let check = MotionCheck::new(limits);

    let cycles = (scenario.duration_s / period).round() as usize;
    let mut robot = MotionState::at_rest(q0);
    let kin0 = panda.forward_kinematics(&q0);
    let mut ref_pos = kin0.tcp.translation.vector;
    let mut ref_rot = kin0.tcp.rotation;
    let mut admittance = AdmittanceState::new(kin0.tcp.rotation);

    let mut report = Report {
        scenario: scenario.name.clone(),
        method: scenario.method.name().into(),
        cycles,
        duration_s: cycles as f64 * period,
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
        time_series: Vec::with_capacity(cycles),
    };
    let mut cycle_us = Vec::with_capacity(cycles);
    let (mut active, mut weighted_increase, mut weight) = (0usize, 0.0, 0.0);
    let plane_link = match scenario.cost {
        CostSpec::PlaneDistance { link } => link,
        _ => twin_model::Link::Link4,
    };

    for k in 0..cycles {
        let t = k as f64 * period;
        let q = robot.q;
        let kin = panda.forward_kinematics(&q);
        let plane = scenario.obstacle.plane_at(t);
        let cost = match (&scenario.cost, plane) {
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
        let twist = match &scenario.ee_command {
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
            EeCommand::Admittance {
                mode,
                wrench,
                from_s,
                to_s,
            } => {
                let params = match mode {
                    AdmittanceMode::Full => AdmittanceParams::full(),
                    AdmittanceMode::Translational => AdmittanceParams::translational(),
                };
                let w = if t >= *from_s && t < *to_s {
                    Vector6::from(*wrench)
                } else {
                    Vector6::zeros()
                };
                let flange = *kin.frame(twin_model::Link::Flange);
                let wb = wrench_to_base(&w, &flange, &kin.tcp);
                admittance_step(&mut admittance, &wb, &kin.tcp.rotation, &params, period)
            }
        };

        let started = Instant::now();
        let out = controller.step(&q, &twist, &cost);
        cycle_us.push(started.elapsed().as_secs_f64() * 1e6);
        let d = out.diagnostics;
        admittance.scale(d.task_scale);

        // the robot's check, then the ideal arm executes the command whatever it was
        match check.check(&robot, &out.dq) {
            Ok(next) => robot = next,
            Err(v) => {
                report.limit_violations += 1;
                *report
                    .violations_by_error
                    .entry(v.bound.franka_error().to_string())
                    .or_default() += 1;
                robot = robot.advanced(&out.dq, period);
            }
        }
        for i in 0..7 {
            report.max_abs_joint_velocity[i] =
                report.max_abs_joint_velocity[i].max(out.dq[i].abs());
        }

        // distance metrics against the plane at this cycle
        let distance = match plane {
            Some((n, offset)) => {
                let dist = n.dot(&kin.origin(plane_link)) - offset;
                let with_null =
                    plane_distance_of(&n, offset, &panda, &(q + out.dq * period), plane_link);
                let without =
                    plane_distance_of(&n, offset, &panda, &(q + out.dq_task * period), plane_link);
                weighted_increase += d.activation * (with_null - without);
                weight += d.activation;
                let caps = capsules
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
            None => d.clearance,
        };
        report.min_distance_m = report.min_distance_m.min(distance);
        if d.activation > 0.0 {
            active += 1;
        }
        *report.status_counts.entry(key(&d.status)).or_default() += 1;
        if d.solver != SolverKind::None {
            *report.solver_counts.entry(key(&d.solver)).or_default() += 1;
        }

        // reference motion: integrate the executed task twist
        let executed = twist * d.task_scale;
        ref_pos += Vector3::new(executed[0], executed[1], executed[2]) * period;
        let w = Vector3::new(executed[3], executed[4], executed[5]) * period;
        ref_rot = Rotation3::new(w) * ref_rot;
        let kin_next = panda.forward_kinematics(&robot.q);
        let (dp, dr) = drift(&task, &kin_next.tcp, &ref_pos, &ref_rot);
        report.ee_drift_position_m = report.ee_drift_position_m.max(dp);
        report.ee_drift_orientation_rad = report.ee_drift_orientation_rad.max(dr);

        report.time_series.push(Sample {
            t,
            q: q.into(),
            dq: out.dq.into(),
            distance,
            s: d.activation,
            gain: d.gain,
            coefficients: d.coefficients[..d.null_dim.min(6)].to_vec(),
            status: d.status,
        });
        if k % 100 == 0 {
            progress(k, cycles);
        }
    }
    progress(cycles, cycles);
    report.null_space_active_fraction = active as f64 / cycles.max(1) as f64;
    report.mean_distance_increase_m = if weight > 0.0 {
        weighted_increase / weight
    } else {
        0.0
    };
    report.cycle_time_us = Percentiles::of(&mut cycle_us);
    Ok(report)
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
