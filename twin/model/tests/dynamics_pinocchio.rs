//! The dynamics against pinocchio, the library libfranka 0.21's client-side model is built on:
//! `tests/python/pinocchio_dynamics.py` loads the same `data/panda/panda_fci.urdf` the twin serves
//! and evaluates M (`crba`, symmetrised), c (`nonLinearEffects` with gravity off, and
//! `computeCoriolisMatrix` times dq), g (`computeGeneralizedGravity`), the inverse dynamics
//! (`rnea`) and the forward dynamics (`aba`) on 200 random states within the joint limits, half
//! of them with a load added to link8 as libfranka adds it. Every entry must agree to 1e-9
//! absolute (the entries are O(0.01..30), so this is about 1e-10 relative and more).
//!
//! `.ci/run` installs pinocchio (PyPI `pin`) into its venv and names the interpreter in
//! `TWIN_PYTHON`; without either the test says SKIPPED and why.

use std::io::Write;
use std::process::{Command, Stdio};

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_json::{json, Value};
use twin_model::*;

const TOLERANCE: f64 = 1e-9;

/// Fixed-seed LCG in [0, 1): the same states every run.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + self.next() * (hi - lo)
    }
    fn vector7(&mut self, lo: &Vector7, hi: &Vector7) -> Vector7 {
        Vector7::from_fn(|i, _| self.range(lo[i], hi[i]))
    }
}

struct Case {
    q: Vector7,
    dq: Vector7,
    ddq: Vector7,
    tau: Vector7,
    gravity: Vector3<f64>,
    load: Option<Load>,
}

fn cases(n: usize) -> Vec<Case> {
    let l = JointLimits::panda();
    let mut rng = Lcg(0x9E37_79B9_7F4A_7C15);
    (0..n)
        .map(|k| {
            let q = if k == 0 {
                Vector7::from(Q_READY)
            } else {
                rng.vector7(&l.q_min, &l.q_max)
            };
            let dq = rng.vector7(&-l.dq_max, &l.dq_max);
            let ddq = rng.vector7(&-l.ddq_max, &l.ddq_max);
            let tau = Vector7::from_fn(|i, _| {
                rng.range(-1.0, 1.0) * [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0][i]
            });
            // libfranka's gravity for the first half, any direction after
            let gravity = if k < n / 2 {
                FRANKA_GRAVITY
            } else {
                let v = Vector3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                );
                v.normalize() * 9.81
            };
            let load = (k % 2 == 1).then(|| {
                let (a, b) = (rng.range(0.0, 0.02), rng.range(0.0, 0.02));
                // the third moment between |a - b| and a + b: a body's
                let third = (a - b).abs() + rng.next() * (a + b - (a - b).abs());
                let moments = Matrix3::from_diagonal(&Vector3::new(a, b, third));
                let rot = Rotation3::from_euler_angles(
                    rng.range(-3.0, 3.0),
                    rng.range(-1.5, 1.5),
                    rng.range(-3.0, 3.0),
                );
                Load {
                    m_total: rng.range(0.0, 3.0),
                    f_x_ctotal: Vector3::new(
                        rng.range(-0.1, 0.1),
                        rng.range(-0.1, 0.1),
                        rng.range(0.0, 0.2),
                    ),
                    i_total: rot.matrix() * moments * rot.matrix().transpose(),
                }
            });
            Case {
                q,
                dq,
                ddq,
                tau,
                gravity,
                load,
            }
        })
        .collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// Largest absolute difference, asserted within the tolerance.
fn deviation(what: &str, k: usize, ours: &[f64], theirs: &[f64]) -> f64 {
    assert_eq!(ours.len(), theirs.len(), "{what}");
    let dev = ours
        .iter()
        .zip(theirs)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        dev <= TOLERANCE,
        "case {k}: {what} differs from pinocchio by {dev:e}\n ours {ours:?}\n pinocchio {theirs:?}"
    );
    dev
}

#[test]
fn dynamics_agree_with_pinocchio_on_random_states() {
    let Some(python) = twin_tests::python_or_skip("`pin`, pinocchio") else {
        return;
    };
    let root = env!("CARGO_MANIFEST_DIR");
    let cases = cases(200);
    let request = json!({
        "urdf": format!("{root}/../../data/panda/panda_fci.urdf"),
        "cases": cases.iter().map(|c| json!({
            "q": c.q.as_slice(),
            "dq": c.dq.as_slice(),
            "ddq": c.ddq.as_slice(),
            "tau": c.tau.as_slice(),
            "gravity": c.gravity.as_slice(),
            "load": c.load.map(|l| json!({
                "m_total": l.m_total,
                "f_x_ctotal": l.f_x_ctotal.as_slice(),
                "i_total": l.i_total.as_slice(), // column-major, as libfranka's I_total
            })),
        })).collect::<Vec<_>>(),
    });
    let mut child = Command::new(&python)
        .arg(format!("{root}/tests/python/pinocchio_dynamics.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("TWIN_PYTHON={python}: {e}"));
    // a script that died early closed the pipe: its stderr below says why
    let _ = child
        .stdin
        .take()
        .unwrap()
        .write_all(request.to_string().as_bytes());
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reply: Value = serde_json::from_slice(&out.stdout).unwrap();
    if let Some(why) = reply["skip"].as_str() {
        twin_tests::reference_missing(why);
        return;
    }
    let results = reply["results"].as_array().unwrap();
    assert_eq!(results.len(), cases.len());

    let bare = Dynamics::panda();
    let mut max = [0.0f64; 6];
    for (k, (c, r)) in cases.iter().zip(results).enumerate() {
        let d = match c.load {
            Some(l) => bare.clone().with_load(l).unwrap(),
            None => bare.clone(),
        };
        let t = d.terms(&c.q, &c.dq, &c.gravity);
        let m_rows: Vec<f64> = t.mass.transpose().as_slice().to_vec(); // row-major
        let ddq = d.forward_dynamics(&c.q, &c.dq, &c.tau, &c.gravity).unwrap();
        let tau = d.inverse_dynamics(&c.q, &c.dq, &c.ddq, &c.gravity);
        let devs = [
            deviation("M", k, &m_rows, &floats(&r["M"])),
            deviation(
                "c (nonLinearEffects)",
                k,
                t.coriolis.as_slice(),
                &floats(&r["c_nle"]),
            ),
            deviation(
                "c (C dq)",
                k,
                t.coriolis.as_slice(),
                &floats(&r["c_matrix"]),
            ),
            deviation("g", k, t.gravity.as_slice(), &floats(&r["g"])),
            deviation("tau (rnea)", k, tau.as_slice(), &floats(&r["tau"])),
            deviation("ddq (aba)", k, ddq.as_slice(), &floats(&r["ddq"])),
        ];
        for (m, d) in max.iter_mut().zip(devs) {
            *m = m.max(d);
        }
    }
    println!(
        "pinocchio {}: {} states, max |ours - pinocchio|: M {:.1e}, c {:.1e} (nle) {:.1e} (C dq), g {:.1e}, tau {:.1e}, ddq {:.1e}",
        reply["pinocchio"].as_str().unwrap_or("?"),
        cases.len(),
        max[0], max[1], max[2], max[3], max[4], max[5]
    );
}
