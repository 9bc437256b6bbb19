//! FK + flange Jacobian + null-space basis per pose: this crate against the `k` crate loading
//! the shipped URDF (its Jacobian, then a dynamic-size QR of J^T for the basis, the same math
//! a `k` user would write). Both run in the same criterion group over the same fixed-seed poses;
//! the ratio of medians is printed at the end.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use twin_model::{JointLimits, Panda, TaskJacobian, TaskSelection, Vector7};

fn poses(n: usize) -> Vec<[f64; 7]> {
    // fixed-seed LCG: the same poses every run, spread over the joint ranges
    let l = JointLimits::panda();
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    (0..n)
        .map(|_| {
            let mut q = [0.0; 7];
            for (i, qi) in q.iter_mut().enumerate() {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                *qi = l.q_min[i] + u * (l.q_max[i] - l.q_min[i]);
            }
            q
        })
        .collect()
}

fn ours(panda: &Panda, q: &[f64; 7]) -> f64 {
    let kin = panda.forward_kinematics(&Vector7::from(*q));
    let jac = kin.jacobian();
    let task = TaskJacobian::from_full(&kin, &jac, &TaskSelection::full());
    let b = task.null_space_basis();
    b.columns[(0, 0)] + jac[(0, 0)]
}

struct KBaseline {
    chain: k::SerialChain<f64>,
}

impl KBaseline {
    fn new() -> Self {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/panda/panda.urdf");
        let chain = k::Chain::<f64>::from_urdf_file(path).expect("shipped URDF loads in k");
        let end = chain.find("panda_joint8").expect("flange joint");
        let arm = k::SerialChain::from_end(end);
        KBaseline { chain: arm }
    }

    fn run(&self, q: &[f64; 7]) -> f64 {
        use k::nalgebra::DMatrix;
        self.chain.set_joint_positions_unchecked(q);
        self.chain.update_transforms();
        let jac = k::jacobian(&self.chain);
        let mut jt = DMatrix::<f64>::zeros(7, 7);
        jt.slice_mut((0, 0), (7, 6)).copy_from(&jac.transpose());
        let basis = jt.qr().q();
        basis[(0, 6)] + jac[(0, 0)]
    }
}

fn median_ns(mut f: impl FnMut(), iters: usize) -> f64 {
    let mut samples: Vec<f64> = (0..31)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..iters {
                f();
            }
            t.elapsed().as_nanos() as f64 / iters as f64
        })
        .collect();
    samples.sort_by(|a, b| a.total_cmp(b));
    samples[samples.len() / 2]
}

fn bench(c: &mut Criterion) {
    let panda = Panda::default();
    let kb = KBaseline::new();
    let qs = poses(64);
    // the two agree on the flange Jacobian before we time them
    for q in &qs {
        kb.chain.set_joint_positions_unchecked(q);
        kb.chain.update_transforms();
        let jk = k::jacobian(&kb.chain);
        let jo = panda.jacobian(&Vector7::from(*q));
        for r in 0..6 {
            for col in 0..7 {
                assert!(
                    (jk[(r, col)] - jo[(r, col)]).abs() < 1e-9,
                    "k and twin-model disagree"
                );
            }
        }
    }
    let mut g = c.benchmark_group("fk_jacobian_nullspace");
    g.bench_function("twin-model", |b| {
        b.iter(|| qs.iter().map(|q| ours(&panda, black_box(q))).sum::<f64>())
    });
    g.bench_function("k-0.32", |b| {
        b.iter(|| qs.iter().map(|q| kb.run(black_box(q))).sum::<f64>())
    });
    g.finish();

    let ours_ns = median_ns(
        || {
            black_box(qs.iter().map(|q| ours(&panda, black_box(q))).sum::<f64>());
        },
        200,
    ) / qs.len() as f64;
    let k_ns = median_ns(
        || {
            black_box(qs.iter().map(|q| kb.run(black_box(q))).sum::<f64>());
        },
        200,
    ) / qs.len() as f64;
    println!(
        "\nFK + Jacobian + null-space basis per pose: twin-model {ours_ns:.0} ns, k {k_ns:.0} ns, ratio {:.3}x (target <= 0.5x)",
        ours_ns / k_ns
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
