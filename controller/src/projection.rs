//! Stage (D) of the controller's fallbacks: the null-space command nearest to the safe
//! interval, when no null-space command fits it exactly.

use twin_model::{Matrix7, SafeBounds, Vector7};

use crate::solver::MAX_VARS;

/// The x minimising the squared distance of `t + N x` to the box `[lo, hi]`: a convex
/// piecewise quadratic, solved exactly by active-set Gauss-Newton (each step is the least
/// squares on the rows outside the box; a few steps settle the active set).
pub(crate) fn nearest_in_null_space(
    t: &Vector7,
    columns: &Matrix7,
    vars: usize,
    bounds: &SafeBounds,
) -> [f64; MAX_VARS] {
    let mid = (bounds.lo + bounds.hi) * 0.5;
    // start from the projection of the box centre onto the affine null space
    let mut x = [0.0; MAX_VARS];
    let start = columns.tr_mul(&(mid - t));
    x[..vars].copy_from_slice(&start.as_slice()[..vars]);
    for _ in 0..12 {
        let v = (0..vars).fold(*t, |acc, j| acc + columns.column(j) * x[j]);
        let mut h = nalgebra::Matrix6::<f64>::zeros();
        let mut g = nalgebra::Vector6::<f64>::zeros();
        let mut any = false;
        for i in 0..7 {
            let r = if v[i] > bounds.hi[i] {
                v[i] - bounds.hi[i]
            } else if v[i] < bounds.lo[i] {
                v[i] - bounds.lo[i]
            } else {
                continue;
            };
            any = true;
            for a in 0..vars {
                g[a] += columns[(i, a)] * r;
                for b in 0..vars {
                    h[(a, b)] += columns[(i, a)] * columns[(i, b)];
                }
            }
        }
        if !any {
            break;
        }
        for a in vars..6 {
            h[(a, a)] = 1.0;
        }
        for a in 0..vars {
            h[(a, a)] += 1e-12;
        }
        let Some(step) = h.cholesky().map(|c| c.solve(&g)) else {
            break;
        };
        for a in 0..vars {
            x[a] -= step[a];
        }
        if step.norm() < 1e-12 {
            break;
        }
    }
    x
}
