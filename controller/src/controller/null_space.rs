//! The null-space part of a cycle: OGPM (3.22) or NSBM (3.23)-(3.27) as a small problem
//! under the safe bounds, and the staged fallbacks (A)-(D) that keep the command inside them.

use twin_model::{Matrix7, NullSpaceBasis, SafeBounds, Vector7};

use super::{Controller, Diagnostics, Method, BOX, ZERO_DIRECTION};
use crate::cost::CostEval;
use crate::projection::nearest_in_null_space;
use crate::solver::{NullProblem, Objective, SolveStatus, SolverKind, MAX_VARS};
use twin_types::CycleStatus;

impl Controller {
    /// OGPM (3.22) / NSBM (3.23)-(3.26), linearised as (3.27), with the staged fallbacks:
    /// (A) full task, activation bound; (B) full task, least null motion within the safe
    /// bounds; (C) the largest task fraction for which some null motion fits; (D) the
    /// null-space command nearest to the safe interval, clamped.
    pub(super) fn null_space(
        &mut self,
        t: &Vector7,
        t_plain: &Vector7,
        bounds: &SafeBounds,
        basis: &NullSpaceBasis,
        eval: &CostEval,
        diag: &mut Diagnostics,
    ) -> (Vector7, Vector7) {
        let (directions, objective) = self.directions(basis, eval);
        let null = NullStages {
            d: directions,
            bounds,
            method: self.config.method,
            activation: diag.activation,
            speed: self.config.activation.speed.clamp(0.0, 1.0) * self.null_scale,
            dq_max: &self.config.limits.dq_max,
        };
        // (A) the method's own problem, full task; where the correction does not fit, the
        // same without it (the correction is the first thing to give)
        let stage_a = objective.unwrap_or(Objective::MinNorm);
        let tasks: [&Vector7; 2] = [t, t_plain];
        let tries = if t == t_plain { 1 } else { 2 };
        for t in &tasks[..tries] {
            let sol = self.solver.solve(&null.problem(t, true, stage_a));
            if sol.status == SolveStatus::Optimal {
                diag.solver = if objective.is_some() {
                    sol.solver
                } else {
                    SolverKind::None
                };
                return null.finish(&sol.x, t, diag);
            }
        }
        let t = t_plain;
        // (B) activation relaxed: the least null motion the safe bounds allow
        let sol = self
            .solver
            .solve(&null.problem(t, false, Objective::MinNorm));
        if sol.status == SolveStatus::Optimal {
            diag.status = CycleStatus::ActivationRelaxed;
            diag.solver = sol.solver;
            return null.finish(&sol.x, t, diag);
        }
        // (C) scale the task down (direction kept): the largest sigma for which some null
        // motion fits the safe bounds, one LP over (sigma, x); pointless without a task
        if let Some(scaled) = null.scaled_task(t) {
            let sol = self.solver.solve(&scaled);
            if sol.status == SolveStatus::Optimal {
                let sigma = sol.x[0].clamp(0.0, 1.0);
                let ts = t * sigma;
                diag.status = CycleStatus::TaskScaled;
                diag.task_scale = sigma;
                diag.solver = sol.solver;
                let vars = null.d.vars;
                let mut x = [0.0; MAX_VARS];
                x[..vars].copy_from_slice(&sol.x[1..=vars]);
                return null.finish(&x, &ts, diag);
            }
        }
        // (D) the null-space command nearest to the interval, clamped into it
        diag.status = CycleStatus::Projected;
        diag.solver = SolverKind::None;
        let x = nearest_in_null_space(t, &null.d.columns, null.d.vars, bounds);
        null.finish(&x, t, diag)
    }

    /// The directions the method's variables scale, and its objective (`None` when the cost's
    /// gradient has no part in the null space: nothing to gain, the least motion is taken).
    fn directions(
        &self,
        basis: &NullSpaceBasis,
        eval: &CostEval,
    ) -> (Directions, Option<Objective>) {
        let period = self.config.bounds.period;
        let gnorm = eval.gradient.norm();
        match self.config.method {
            Method::Ogpm => {
                // (3.1): the GPM direction -(I - J+ J) grad w, scaled by the gain k
                let p = -(basis.projector() * eval.gradient);
                let n = p.norm();
                let mut columns = Matrix7::zeros();
                if n <= ZERO_DIRECTION * gnorm || n == 0.0 {
                    (
                        Directions {
                            vars: 1,
                            columns,
                            norm: 0.0,
                        },
                        None,
                    )
                } else {
                    columns.set_column(0, &(p / n));
                    let mut c = [0.0; MAX_VARS];
                    c[0] = -1.0; // (3.22a): maximise k
                    (
                        Directions {
                            vars: 1,
                            columns,
                            norm: n,
                        },
                        Some(Objective::Linear(c)),
                    )
                }
            }
            _ => {
                // (3.27): w(q + (J+ v + B a) T) ~ const + T grad w . B a
                let r = basis.dim;
                let mut c = [0.0; MAX_VARS];
                let bg = basis.coefficients_of(&eval.gradient);
                for j in 0..r {
                    c[j] = period * bg[j];
                }
                let projected = (0..r).map(|j| bg[j] * bg[j]).sum::<f64>().sqrt();
                let d = Directions {
                    vars: r,
                    columns: basis.columns,
                    norm: 1.0,
                };
                if projected <= ZERO_DIRECTION * gnorm || projected == 0.0 {
                    (Directions { norm: 0.0, ..d }, None)
                } else {
                    (d, Some(Objective::Linear(c)))
                }
            }
        }
    }
}

/// The null-space directions of one cycle: OGPM's one (the projected gradient, unit length),
/// or NSBM's basis.
#[derive(Clone, Copy)]
struct Directions {
    vars: usize,
    columns: Matrix7,
    /// OGPM: the projected gradient's norm (the gain is the variable over it); 0 without one.
    norm: f64,
}

/// What every stage of one cycle's null-space problem shares.
struct NullStages<'a> {
    d: Directions,
    bounds: &'a SafeBounds,
    /// OGPM's one gain or NSBM's coefficients.
    method: Method,
    /// The activation s (3.21) and the scenario's speed fraction of the bound.
    activation: f64,
    speed: f64,
    dq_max: &'a Vector7,
}

impl NullStages<'_> {
    /// The problem for task `t`: the safe bounds around it, with the activation bound (3.20)
    /// when `activation`.
    fn problem(&self, t: &Vector7, activation: bool, objective: Objective) -> NullProblem {
        let mut p = NullProblem {
            vars: self.d.vars,
            columns: self.d.columns,
            lower: self.bounds.lo - t,
            upper: self.bounds.hi - t,
            x_min: [-BOX; MAX_VARS],
            x_max: [BOX; MAX_VARS],
            objective,
        };
        if activation {
            // (3.20): -s dq_max <= dq_null <= s dq_max (times the speed fraction)
            let sv = self.activation * self.speed;
            for i in 0..7 {
                p.lower[i] = p.lower[i].max(-sv * self.dq_max[i]);
                p.upper[i] = p.upper[i].min(sv * self.dq_max[i]);
            }
            if self.method == Method::Ogpm {
                p.x_min[0] = 0.0;
            }
        }
        p
    }

    /// Stage (C)'s problem over (sigma, x): the largest task fraction sigma in [0, 1] for
    /// which some null motion fits the safe bounds; `None` without a task or without room
    /// for sigma's variable.
    fn scaled_task(&self, t: &Vector7) -> Option<NullProblem> {
        let vars = self.d.vars;
        if vars >= MAX_VARS || t.amax() <= 1e-12 {
            return None;
        }
        let mut columns = Matrix7::zeros();
        columns.set_column(0, t);
        for j in 0..vars {
            columns.set_column(j + 1, &self.d.columns.column(j));
        }
        let mut c = [0.0; MAX_VARS];
        c[0] = -1.0;
        let mut x_min = [-BOX; MAX_VARS];
        let mut x_max = [BOX; MAX_VARS];
        x_min[0] = 0.0;
        x_max[0] = 1.0;
        Some(NullProblem {
            vars: vars + 1,
            columns,
            lower: self.bounds.lo,
            upper: self.bounds.hi,
            x_min,
            x_max,
            objective: Objective::Linear(c),
        })
    }

    /// The command of solution `x` for task `t`, clamped into the safe interval, with the
    /// gain (OGPM) or the coefficients (NSBM) in the diagnostics.
    fn finish(
        &self,
        x: &[f64; MAX_VARS],
        t: &Vector7,
        diag: &mut Diagnostics,
    ) -> (Vector7, Vector7) {
        let vars = self.d.vars;
        let null = (0..vars).fold(Vector7::zeros(), |acc, j| {
            acc + self.d.columns.column(j) * x[j]
        });
        if self.method == Method::Ogpm {
            diag.gain = if self.d.norm > 0.0 {
                x[0] / self.d.norm
            } else {
                0.0
            };
        } else {
            diag.coefficients[..vars].copy_from_slice(&x[..vars]);
        }
        (self.bounds.clamp(&(t + null)), *t)
    }
}
