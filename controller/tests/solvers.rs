//! The exact small solvers agree with clarabel on random problems, and clarabel updated in
//! place gives what a freshly built clarabel gives.

use controller::solver::{
    solve_interval, solve_polygon, ClarabelNull, NullProblem, Objective, SolveStatus, MAX_VARS,
};
use proptest::prelude::*;
use twin_model::{Matrix7, Vector7};

/// A problem with orthonormal columns (as a null-space basis has) and row bounds around a
/// random point, widened or narrowed at random; `infeasible` shifts one row past reach.
fn problem(vars: usize, seed: [f64; 32], objective: u8) -> NullProblem {
    let mut m = Matrix7::zeros();
    for j in 0..vars {
        for i in 0..7 {
            m[(i, j)] = seed[(i + 7 * j) % 32] - 0.5 + if i == j { 0.3 } else { 0.0 };
        }
    }
    let q = m.qr().q();
    let mut columns = Matrix7::zeros();
    for j in 0..vars {
        columns.set_column(j, &q.column(j));
    }
    let x0: Vec<f64> = (0..vars).map(|j| 2.0 * seed[20 + j] - 1.0).collect();
    let centre = (0..vars).fold(Vector7::zeros(), |acc, j| acc + columns.column(j) * x0[j]);
    let lower = Vector7::from_fn(|i, _| {
        centre[i] - 0.5 * seed[(i + 11) % 32] - if seed[31] > 0.9 { -0.8 } else { 0.0 }
    });
    let upper = Vector7::from_fn(|i, _| centre[i] + 0.5 * seed[(i + 3) % 32]);
    let mut c = [0.0; MAX_VARS];
    for j in 0..vars {
        c[j] = seed[(j + 25) % 32] - 0.5;
    }
    NullProblem {
        vars,
        columns,
        lower,
        upper,
        x_min: [if objective == 2 { 0.0 } else { -10.0 }; MAX_VARS],
        x_max: [10.0; MAX_VARS],
        objective: if objective == 0 {
            Objective::MinNorm
        } else {
            Objective::Linear(c)
        },
    }
}

fn agree(p: &NullProblem, exact: controller::solver::Solution) -> Result<(), TestCaseError> {
    let mut cl = ClarabelNull::new(p.vars);
    let c = cl.solve(p);
    if exact.status == SolveStatus::Optimal {
        prop_assert_eq!(c.status, SolveStatus::Optimal);
        prop_assert!(p.violation(&exact.x) < 1e-8);
        // clarabel minimises |x|^2 / 2: compare what it optimises, not its square root
        let value = |x: &[f64; MAX_VARS]| match p.objective {
            Objective::MinNorm => p.objective_value(x).powi(2),
            Objective::Linear(_) => p.objective_value(x),
        };
        let (fe, fc) = (value(&exact.x), value(&c.x));
        prop_assert!((fe - fc).abs() < 1e-6, "exact {} clarabel {}", fe, fc);
    } else {
        prop_assert!(
            c.status != SolveStatus::Optimal || p.violation(&c.x) > 1e-7,
            "clarabel found {:?}",
            c.x
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn interval_agrees_with_clarabel(seed in prop::array::uniform32(0.0f64..1.0), objective in 0u8..3) {
        let p = problem(1, seed, objective);
        agree(&p, solve_interval(&p))?;
    }

    #[test]
    fn polygon_agrees_with_clarabel(seed in prop::array::uniform32(0.0f64..1.0), objective in 0u8..3) {
        let p = problem(2, seed, objective);
        agree(&p, solve_polygon(&p))?;
    }

    #[test]
    fn in_place_update_matches_a_fresh_solve(seeds in prop::collection::vec(prop::array::uniform32(0.0f64..1.0), 4), vars in 1usize..=4) {
        let mut reused = ClarabelNull::new(vars);
        for (k, seed) in seeds.iter().enumerate() {
            let p = problem(vars, *seed, (k % 3) as u8);
            let a = reused.solve(&p);
            let b = ClarabelNull::new(vars).solve(&p);
            prop_assert_eq!(a.status, b.status);
            if a.status == SolveStatus::Optimal {
                for j in 0..vars {
                    prop_assert!((a.x[j] - b.x[j]).abs() < 1e-9, "{:?} vs {:?}", a.x, b.x);
                }
            }
        }
    }
}

#[test]
fn a_zero_direction_row_outside_its_bounds_is_infeasible() {
    let mut p = problem(1, [0.5; 32], 1);
    p.columns.set_column(0, &Vector7::zeros());
    p.lower[3] = 0.1;
    p.upper[3] = 0.2;
    assert_eq!(solve_interval(&p).status, SolveStatus::Infeasible);
}
