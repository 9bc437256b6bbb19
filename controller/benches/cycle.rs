//! One full control cycle (kinematics, basis, cost gradient, safe bounds, solve) per method,
//! with the exact small solvers and with clarabel side by side in the same run. Each case
//! replays a shipped scenario (3000 cycles); per-cycle p50/p99 come from timing every cycle,
//! criterion times whole replays. Ratios clarabel / exact are printed at the end.

use std::hint::black_box;
use std::time::Instant;

use controller::{CycleInput, Method, ScenarioController, SolverChoice};
use criterion::{criterion_group, Criterion};
use twin_world::{Percentiles, Scenario};

/// The scenario's 3000 cycles on an ideal arm that integrates each command; the time of each
/// cycle (us) and the cycles run.
fn run(s: &Scenario) -> (Percentiles, usize) {
    let mut ctl = ScenarioController::new(s).unwrap();
    let people = ctl.people_frame();
    let mut q = twin_model::Vector7::from(s.start);
    let dq = twin_model::Vector7::zeros();
    let mut times = Vec::with_capacity(3000);
    for k in 0..3000 {
        let world = s.world_at(k as f64 * 1e-3);
        let started = Instant::now();
        let kin = ctl.controller().panda().forward_kinematics(&q);
        let cycle = ctl.step(&CycleInput {
            kin: &kin,
            q: &q,
            dq: &dq,
            world: &world,
            people: &people,
        });
        times.push(started.elapsed().as_secs_f64() * 1e6);
        q += cycle.out.dq * 1e-3;
    }
    (Percentiles::of(&mut times), 3000)
}

fn load(name: &str) -> Scenario {
    let path = format!(
        "{}/../data/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    Scenario::from_file(path).expect("shipped scenario")
}

fn cases() -> Vec<(String, Scenario)> {
    let mut out = Vec::new();
    for (name, file) in [
        ("ogpm 6-D", "plane-ogpm"),
        ("nsbm 6-D", "plane-nsbm"),
        ("ogpm 5-D", "welding-ogpm"),
        ("nsbm 5-D", "welding-nsbm"),
    ] {
        for solver in [SolverChoice::Auto, SolverChoice::Clarabel] {
            let mut s = load(file);
            s.solver = solver;
            let label = format!(
                "{name} {}",
                if solver == SolverChoice::Auto {
                    "exact"
                } else {
                    "clarabel"
                }
            );
            out.push((label, s));
        }
    }
    let mut gpm = load("plane-gpm-k10");
    gpm.method = Method::Gpm {
        gain: 10.0,
        enforce_bounds: true,
    };
    out.push(("gpm 6-D (no solve)".into(), gpm));
    out
}

fn bench(c: &mut Criterion) {
    let cases = cases();
    let mut g = c.benchmark_group("control_cycle_x3000");
    g.sample_size(10);
    for (label, s) in &cases {
        g.bench_function(label.as_str(), |b| {
            b.iter(|| black_box(run(black_box(s)).1))
        });
    }
    g.finish();

    println!("\nper-cycle time over 5 x 3000 cycles (us):");
    let mut p99s = Vec::new();
    for (label, s) in &cases {
        let mut p50 = Vec::new();
        let mut p99 = Vec::new();
        for _ in 0..5 {
            let (t, _) = run(s);
            p50.push(t.p50);
            p99.push(t.p99);
        }
        p50.sort_by(f64::total_cmp);
        p99.sort_by(f64::total_cmp);
        println!(
            "  {label:<22} p50 {:>7.2}  p99 {:>7.2}  (target p99 < 20)",
            p50[2], p99[2]
        );
        p99s.push((label.clone(), p50[2], p99[2]));
    }
    for pair in p99s
        .chunks(2)
        .filter(|c| c.len() == 2 && c[1].0.contains("clarabel"))
    {
        println!(
            "  {:<22} clarabel / exact: p50 {:.1}x, p99 {:.1}x",
            pair[0].0.trim_end_matches(" exact"),
            pair[1].1 / pair[0].1,
            pair[1].2 / pair[0].2
        );
    }
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
