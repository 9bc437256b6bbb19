//! One control cycle: task velocity through the (damped) pseudo-inverse, null-space motion by
//! the selected method under the safe bounds, and the fallbacks that keep every command inside
//! them.

use serde::{Deserialize, Serialize};
use thiserror::Error;
use twin_model::{Kinematics, Matrix7, MotionState, Panda, TaskJacobian, Vector6, Vector7};

pub use crate::config::ControllerConfig;
use crate::cost::Cost;
use crate::solver::{
    solve_interval, NullProblem, NullSolver, Objective, SolveStatus, SolverKind, MAX_VARS,
};
use twin_model::{safe_bounds, stop_command, SafeBounds};
/// How the cycle's command was obtained: the core ends a cycle with `optimal`,
/// `activation_relaxed`, `task_scaled`, `projected`, `safe_stop` or `rejected_input`.
pub use twin_types::CycleStatus;

mod null_space;
pub use twin_world::{Activation, Method, SolverChoice};

/// An input the controller refused; the cycle then commands the jerk-limited stop.
#[derive(Debug, Clone, Copy, PartialEq, Error, Serialize, Deserialize)]
pub enum InputError {
    #[error("measured position of joint {joint} is not finite")]
    NonFinitePosition { joint: usize },
    #[error("task twist component {index} is not finite")]
    NonFiniteTwist { index: usize },
    #[error("tracking correction component {index} is not finite")]
    NonFiniteCorrection { index: usize },
    #[error("cost value or gradient is not finite")]
    NonFiniteCost,
}

/// Settings the controller refuses to start with.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    #[error(transparent)]
    Model(#[from] twin_model::ModelError),
    #[error("activation thresholds must satisfy on < off, got on = {on}, off = {off}")]
    Activation { on: f64, off: f64 },
    #[error("GPM gain must be finite, got {0}")]
    Gain(f64),
}

/// What one cycle did, for logs and plots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    pub status: CycleStatus,
    pub solver: SolverKind,
    /// Activation factor s (3.21).
    pub activation: f64,
    /// OGPM / GPM gain k (0 otherwise).
    pub gain: f64,
    /// NSBM coefficients a (entries past `null_dim` zero).
    pub coefficients: [f64; MAX_VARS],
    /// Null-space dimension r = 7 - m.
    pub null_dim: usize,
    /// Fraction of the task velocity executed.
    pub task_scale: f64,
    /// w(q) and the clearance the activation used.
    pub cost: f64,
    pub clearance: f64,
    /// Manipulability of the task Jacobian.
    pub manipulability: f64,
    /// The refused input, when status is `RejectedInput`.
    pub input_error: Option<InputError>,
}

/// What one cycle's task asks of [`Controller::step`]: the measured positions `q` and their
/// kinematics (computed once by the caller for the controller, its costs and the report),
/// the desired TCP twist (base frame, linear first; rows outside the task are ignored) and
/// a `correction` twist added to it (the tracking feedback towards the reference pose):
/// where the full task and the null motion fit the bounds the correction is part of the
/// task; where they do not, it is dropped before the task is scaled down or the null motion
/// projected.
#[derive(Debug, Clone, Copy)]
pub struct TaskInput<'a> {
    pub kin: &'a Kinematics,
    pub q: &'a Vector7,
    pub twist: Vector6,
    pub correction: Vector6,
}

impl<'a> TaskInput<'a> {
    /// The task `twist` at `q` (whose kinematics `kin` are), without a correction.
    pub fn new(kin: &'a Kinematics, q: &'a Vector7, twist: Vector6) -> Self {
        TaskInput {
            kin,
            q,
            twist,
            correction: Vector6::zeros(),
        }
    }

    /// This task with `correction` added where it fits.
    pub fn corrected(self, correction: Vector6) -> Self {
        TaskInput { correction, ..self }
    }
}

/// The command of one cycle and how it was obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// Joint velocity command (rad/s), inside the safe bounds except for raw GPM.
    pub dq: Vector7,
    /// The part of it that comes from the task, J+ v scaled (rad/s).
    pub dq_task: Vector7,
    pub diagnostics: Diagnostics,
}

/// Largest |x| the box admits (rad/s): above any joint speed, so it only bounds the polygon.
const BOX: f64 = 10.0;
/// A projected gradient smaller than this fraction of the gradient is numerically zero.
const ZERO_DIRECTION: f64 = 1e-6;

/// The controller: owns the commanded motion state (the robot checks consecutive commands) and
/// the solver, built once.
#[derive(Debug)]
pub struct Controller {
    config: ControllerConfig,
    panda: Panda,
    solver: NullSolver,
    last: MotionState,
    /// Factor on the null-space speed bound this cycle (speed and separation monitoring).
    null_scale: f64,
}

impl Controller {
    /// Validates the settings and prepares the solver for the task's null-space size, so the
    /// 1 kHz path allocates nothing. The arm starts at rest at `q0`.
    pub fn new(config: ControllerConfig, panda: Panda, q0: Vector7) -> Result<Self, ConfigError> {
        config.task.validate()?;
        config.limits.validate()?;
        let a = config.activation;
        if a.on.is_nan() || a.off.is_nan() || a.on >= a.off {
            return Err(ConfigError::Activation {
                on: a.on,
                off: a.off,
            });
        }
        if let Method::Gpm { gain, .. } = config.method {
            if !gain.is_finite() {
                return Err(ConfigError::Gain(gain));
            }
        }
        let mut solver = NullSolver::new(config.solver);
        let r = 7 - config.task.dim();
        // the method's problem, and the task-scaling problem over (sigma, x)
        match config.method {
            Method::Ogpm => {
                solver.prepare(1);
                solver.prepare(2);
            }
            Method::Nsbm => {
                solver.prepare(r);
                if r < MAX_VARS {
                    solver.prepare(r + 1);
                }
            }
            _ => {}
        }
        let panda = Panda {
            limits: config.limits,
            ..panda
        };
        Ok(Controller {
            config,
            panda,
            solver,
            last: MotionState::at_rest(q0),
            null_scale: 1.0,
        })
    }

    /// The settings.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The arm model (with the configured limits).
    pub fn panda(&self) -> &Panda {
        &self.panda
    }

    /// Scales the null-space motion's speed bound (3.20) from the next cycle on, in [0, 1]
    /// (speed and separation monitoring slows the null space where it approaches a person).
    pub fn set_null_scale(&mut self, scale: f64) {
        self.null_scale = if scale.is_finite() {
            scale.clamp(0.0, 1.0)
        } else {
            0.0
        };
    }

    /// The last commanded motion.
    pub fn last_command(&self) -> &MotionState {
        &self.last
    }

    /// Resynchronises with a robot whose commanded motion is `state` (after a recovery).
    pub fn reset(&mut self, state: MotionState) {
        self.last = state;
    }

    /// The safe interval of the next command from the last commanded motion at `q`.
    pub fn safe_bounds(&self, q: &Vector7) -> SafeBounds {
        let state = MotionState { q: *q, ..self.last };
        safe_bounds(&state, &self.config.limits, &self.config.bounds)
    }

    /// One jerk-limited stop cycle (inputs stale, peer gone).
    pub fn stop(&mut self, q: &Vector7) -> Vector7 {
        let q = if q.iter().all(|v| v.is_finite()) {
            *q
        } else {
            self.predicted_q()
        };
        let state = MotionState { q, ..self.last };
        let dq = stop_command(&state, &self.config.limits, &self.config.bounds);
        self.commit(&q, &dq);
        dq
    }

    fn predicted_q(&self) -> Vector7 {
        self.last.q + self.last.dq * self.config.bounds.period
    }

    fn commit(&mut self, q: &Vector7, dq: &Vector7) {
        let prev = MotionState { q: *q, ..self.last };
        self.last = prev.advanced(dq, self.config.bounds.period);
    }

    fn stop_output(&mut self, q: &Vector7, mut diag: Diagnostics) -> StepOutput {
        let dq = self.stop(q);
        diag.task_scale = 0.0;
        StepOutput {
            dq,
            dq_task: Vector7::zeros(),
            diagnostics: diag,
        }
    }

    /// One cycle: the command for the task `task` asks for at its measured positions, with the
    /// null space minimising `cost`. A non-finite position, twist or correction is refused
    /// (a stop cycle) whatever the kinematics say.
    pub fn step(&mut self, task: &TaskInput, cost: &dyn Cost) -> StepOutput {
        let TaskInput {
            kin,
            q,
            ref twist,
            ref correction,
        } = *task;
        let mut diag = Diagnostics {
            status: CycleStatus::Optimal,
            solver: SolverKind::None,
            activation: 0.0,
            gain: 0.0,
            coefficients: [0.0; MAX_VARS],
            null_dim: 7 - self.config.task.dim(),
            task_scale: 1.0,
            cost: 0.0,
            clearance: f64::INFINITY,
            manipulability: 0.0,
            input_error: None,
        };
        let reject = |diag: &mut Diagnostics, e: InputError| {
            diag.status = CycleStatus::RejectedInput;
            diag.input_error = Some(e);
        };
        if let Some(joint) = q.iter().position(|v| !v.is_finite()) {
            reject(
                &mut diag,
                InputError::NonFinitePosition { joint: joint + 1 },
            );
            return self.stop_output(q, diag);
        }
        if let Some(index) = twist.iter().position(|v| !v.is_finite()) {
            reject(&mut diag, InputError::NonFiniteTwist { index });
            return self.stop_output(q, diag);
        }
        if let Some(index) = correction.iter().position(|v| !v.is_finite()) {
            reject(&mut diag, InputError::NonFiniteCorrection { index });
            return self.stop_output(q, diag);
        }
        let eval = cost.evaluate(&self.panda, kin, q);
        if !eval.value.is_finite()
            || eval.gradient.iter().any(|g| !g.is_finite())
            || eval.clearance.is_nan()
        {
            reject(&mut diag, InputError::NonFiniteCost);
            return self.stop_output(q, diag);
        }
        diag.cost = eval.value;
        diag.clearance = eval.clearance;
        diag.activation = self.config.activation.factor(eval.clearance);

        let tj = TaskJacobian::new(kin, &self.config.task);
        diag.manipulability = tj.manipulability();
        let lambda = if diag.manipulability < self.config.damping_threshold {
            self.config.damping
        } else {
            0.0
        };
        let pinv = tj.damped_pseudo_inverse(lambda);
        let t_plain = pinv * self.config.task.select_twist(kin, twist);
        let t = if correction.iter().any(|c| *c != 0.0) {
            pinv * self.config.task.select_twist(kin, &(twist + correction))
        } else {
            t_plain
        };
        let basis = tj.null_space_basis();
        let bounds = self.safe_bounds(q);

        let result = match self.config.method {
            Method::Gpm {
                gain,
                enforce_bounds,
            } => {
                // (3.2) as printed: dq = J+ v - k (I - J+ J) grad w
                let dq = t - basis.projector() * eval.gradient * gain;
                diag.gain = gain;
                let dq = if enforce_bounds {
                    bounds.clamp(&dq)
                } else {
                    dq
                };
                Some((dq, t))
            }
            Method::None => self.task_only(&t, &bounds, &mut diag),
            Method::Ogpm | Method::Nsbm => {
                Some(self.null_space(&t, &t_plain, &bounds, &basis, &eval, &mut diag))
            }
        };
        match result {
            Some((dq, dq_task)) if dq.iter().all(|v| v.is_finite()) => {
                self.commit(q, &dq);
                StepOutput {
                    dq,
                    dq_task,
                    diagnostics: diag,
                }
            }
            _ => {
                diag.status = CycleStatus::SafeStop;
                self.stop_output(q, diag)
            }
        }
    }

    /// Largest sigma in [0, 1] with `lo <= sigma t <= hi`: a one-variable problem.
    fn task_scale(t: &Vector7, bounds: &SafeBounds) -> Option<f64> {
        let mut columns = Matrix7::zeros();
        columns.set_column(0, t);
        let mut c = [0.0; MAX_VARS];
        c[0] = -1.0;
        let mut x_min = [0.0; MAX_VARS];
        let mut x_max = [0.0; MAX_VARS];
        (x_min[0], x_max[0]) = (0.0, 1.0);
        let p = NullProblem {
            vars: 1,
            columns,
            lower: bounds.lo,
            upper: bounds.hi,
            x_min,
            x_max,
            objective: Objective::Linear(c),
        };
        let sol = solve_interval(&p);
        (sol.status == SolveStatus::Optimal).then_some(sol.x[0])
    }

    fn task_only(
        &self,
        t: &Vector7,
        bounds: &SafeBounds,
        diag: &mut Diagnostics,
    ) -> Option<(Vector7, Vector7)> {
        let sigma = Self::task_scale(t, bounds)?;
        if sigma < 1.0 {
            diag.status = CycleStatus::TaskScaled;
        }
        diag.task_scale = sigma;
        let dq = bounds.clamp(&(t * sigma));
        Some((dq, t * sigma))
    }
}
