//! Random poses, velocities, accelerations, twists, wrenches, obstacles, bound overrides and
//! corrupted inputs over many cycles: no command the controller returns breaks a bound.

use controller::{
    admittance_step, AdmittanceParams, AdmittanceState, Controller, ControllerConfig, CycleStatus,
    Method, PlaneDistance, SolverChoice, TaskInput,
};
use proptest::prelude::*;
use twin_model::{
    JointLimits, MotionCheck, MotionState, Panda, TaskFrame, TaskSelection, Vector6, Vector7,
};

#[derive(Debug, Clone)]
struct Case {
    q0: [f64; 7],
    dq0_fraction: [f64; 7],
    method: u8,
    rows: [bool; 6],
    tool_frame: bool,
    scale: [f64; 3],
    seed: u64,
    clarabel: bool,
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop::array::uniform7(0.02f64..0.98),
        prop::array::uniform7(-0.3f64..0.3),
        0u8..4,
        prop::array::uniform6(any::<bool>()),
        any::<bool>(),
        prop::array::uniform3(0.3f64..1.0),
        any::<u64>(),
        any::<bool>(),
    )
        .prop_map(
            |(q0, dq0_fraction, method, rows, tool_frame, scale, seed, clarabel)| Case {
                q0,
                dq0_fraction,
                method,
                rows,
                tool_frame,
                scale,
                seed,
                clarabel,
            },
        )
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

fn run(c: &Case, cycles: usize) -> Result<(), String> {
    let mut limits = JointLimits::panda();
    for i in 0..7 {
        limits.dq_max[i] *= c.scale[0];
        limits.ddq_max[i] *= c.scale[1];
        limits.dddq_max[i] *= c.scale[2];
    }
    let mut rows = c.rows;
    if !rows.iter().any(|r| *r) {
        rows[0] = true;
    }
    let method = match c.method {
        0 => Method::None,
        1 => Method::Ogpm,
        2 => Method::Nsbm,
        _ => Method::Gpm {
            gain: 20.0,
            enforce_bounds: true,
        },
    };
    let config = ControllerConfig {
        method,
        task: TaskSelection {
            rows,
            frame: if c.tool_frame {
                TaskFrame::Tool
            } else {
                TaskFrame::Base
            },
        },
        limits,
        solver: if c.clarabel {
            SolverChoice::Clarabel
        } else {
            SolverChoice::Auto
        },
        ..ControllerConfig::default()
    };
    let q0 =
        Vector7::from_fn(|i, _| limits.q_min[i] + c.q0[i] * (limits.q_max[i] - limits.q_min[i]));
    let panda = Panda::default();
    let mut ctl = Controller::new(config, panda.clone(), q0).map_err(|e| e.to_string())?;
    // start moving: a state the safe bounds accept, reached by a ramp the robot accepted
    let check = MotionCheck::new(limits);
    let mut robot = MotionState::at_rest(q0);
    let target = Vector7::from_fn(|i, _| c.dq0_fraction[i] * limits.dq_max[i]);
    for _ in 0..200 {
        let b = ctl.safe_bounds(&robot.q);
        let dq = b.clamp(&target);
        robot = check.check(&robot, &dq).map_err(|e| format!("ramp: {e}"))?;
        ctl.reset(robot);
    }
    let mut rng = Rng(c.seed | 1);
    let mut adm = AdmittanceState::new(panda.forward_kinematics(&robot.q).tcp.rotation);
    let params = AdmittanceParams::full();
    let mut plane_x = rng.range(-0.6, 0.0);
    let mut wrench = Vector6::zeros();
    for k in 0..cycles {
        if k % 50 == 0 {
            wrench = Vector6::from_fn(|_, _| rng.range(-30.0, 30.0));
            plane_x = rng.range(-0.6, 0.1);
        }
        let kin = panda.forward_kinematics(&robot.q);
        let mut twist = admittance_step(&mut adm, &wrench, &kin.tcp.rotation, &params, 1e-3);
        let mut q = robot.q;
        // corrupt inputs now and then: NaN and infinities must still give safe commands
        match (rng.next() * 100.0) as u32 {
            0 => q[k % 7] = f64::NAN,
            1 => twist[k % 6] = f64::INFINITY,
            2 => twist = Vector6::from_fn(|_, _| rng.range(-5.0, 5.0)), // a jump in the task
            _ => {}
        }
        let mut cost = PlaneDistance::thesis(plane_x);
        if k % 97 == 0 {
            cost.plane.normal = [f64::NAN, 0.0, 0.0];
        }
        let kin = ctl.panda().forward_kinematics(&q);
        let out = ctl.step(&TaskInput::new(&kin, &q, twist), &cost);
        adm.scale(out.diagnostics.task_scale);
        if !q.iter().all(|v| v.is_finite()) {
            assert_eq!(out.diagnostics.status, CycleStatus::RejectedInput);
        }
        robot = check
            .check(&robot, &out.dq)
            .map_err(|e| format!("cycle {k}: {e} ({:?})", out.diagnostics.status))?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn no_command_ever_breaks_a_bound(c in case()) {
        let r = run(&c, 1500);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

/// The same property over 10^7 cycles (1000 random cases of 10 000 cycles each, a fixed seed):
/// `cargo test --release -p controller --test never_breaks -- --ignored` (about 18 minutes on
/// two cores); CI runs the short version above. Prints the cycles run and the violations.
#[test]
#[ignore = "10^7 cycles: run with --release -- --ignored"]
fn ten_million_cycles_never_break_a_bound() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    let (cases, cycles) = (1000usize, 10_000usize);
    let mut failures = Vec::new();
    let started = std::time::Instant::now();
    for k in 0..cases {
        let c = case().new_tree(&mut runner).unwrap().current();
        if let Err(e) = run(&c, cycles) {
            failures.push(format!("case {k} {c:?}: {e}"));
        }
    }
    println!(
        "{} cycles over {cases} cases ({} s): {} violations",
        cases * cycles,
        started.elapsed().as_secs(),
        failures.len()
    );
    assert!(failures.is_empty(), "{failures:#?}");
}
