//! A stream that always takes some value of the safe interval (its extremes included) never
//! breaks a bound of Table 3.1, checked the way the robot checks it.

use controller::{safe_bounds, stop_command, SafeBoundsConfig};
use proptest::prelude::*;
use twin_model::{JointLimits, MotionCheck, MotionState, Vector7};

#[derive(Debug, Clone)]
enum Policy {
    /// Always the upper end, then always the lower end.
    BangBang { switch_at: usize },
    /// Seeded choice of end or interior each cycle.
    Random { seed: u64 },
}

fn limits_strategy() -> impl Strategy<Value = JointLimits> {
    (
        prop::array::uniform7(0.2f64..1.0),
        prop::array::uniform7(0.2f64..1.0),
        prop::array::uniform7(0.2f64..1.0),
    )
        .prop_map(|(v, a, j)| {
            let mut l = JointLimits::panda();
            for i in 0..7 {
                l.dq_max[i] *= v[i];
                l.ddq_max[i] *= a[i];
                l.dddq_max[i] *= j[i];
            }
            l
        })
}

fn start_strategy() -> impl Strategy<Value = Vector7> {
    prop::array::uniform7(0.0f64..1.0).prop_map(|u| {
        let l = JointLimits::panda();
        // bias towards the bounds: a quarter of joints start within 2 % of an end
        Vector7::from_fn(|i, _| {
            let x = if u[i] < 0.125 {
                u[i] * 0.16
            } else if u[i] > 0.875 {
                1.0 - (1.0 - u[i]) * 0.16
            } else {
                u[i]
            };
            l.q_min[i] + 0.005 + x * (l.q_max[i] - l.q_min[i] - 0.01)
        })
    })
}

fn run(policy: &Policy, limits: &JointLimits, q0: Vector7, cycles: usize) -> Result<(), String> {
    let cfg = SafeBoundsConfig::default();
    let check = MotionCheck::new(*limits);
    let mut state = MotionState::at_rest(q0);
    let mut rng = match policy {
        Policy::Random { seed } => *seed | 1,
        _ => 1,
    };
    for k in 0..cycles {
        let b = safe_bounds(&state, limits, &cfg);
        let dq = Vector7::from_fn(|i, _| {
            let pick = match policy {
                Policy::BangBang { switch_at } => {
                    if k < *switch_at {
                        1.0
                    } else {
                        0.0
                    }
                }
                Policy::Random { .. } => {
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    match rng % 4 {
                        0 => 0.0,
                        1 => 1.0,
                        _ => (rng >> 11) as f64 / (1u64 << 53) as f64,
                    }
                }
            };
            // joints alternate direction so both position bounds get approached
            let pick = if i % 2 == 0 { pick } else { 1.0 - pick };
            b.lo[i] + pick * (b.hi[i] - b.lo[i])
        });
        state = check
            .check(&state, &dq)
            .map_err(|e| format!("cycle {k}: {e}"))?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn extreme_streams_never_break_a_bound(limits in limits_strategy(), q0 in start_strategy(), switch_at in 0usize..3000, seed in any::<u64>()) {
        prop_assert!(run(&Policy::BangBang { switch_at }, &limits, q0, 4000).is_ok(), "{:?}", run(&Policy::BangBang { switch_at }, &limits, q0, 4000));
        let r = run(&Policy::Random { seed }, &limits, q0, 4000);
        prop_assert!(r.is_ok(), "{:?}", r);
    }
}

#[test]
fn full_speed_into_every_position_bound_stops_in_time() {
    let limits = JointLimits::panda();
    for switch_at in [0, 4000] {
        run(
            &Policy::BangBang { switch_at },
            &limits,
            Vector7::from(twin_model::Q_START),
            6000,
        )
        .unwrap();
    }
}

#[test]
fn stop_command_brings_a_fast_arm_to_rest_within_the_bounds() {
    let limits = JointLimits::panda();
    let cfg = SafeBoundsConfig::default();
    let check = MotionCheck::new(limits);
    let mut state = MotionState::at_rest(Vector7::from(twin_model::Q_START));
    // accelerate every joint along its upper bound for 0.3 s
    for _ in 0..300 {
        let b = safe_bounds(&state, &limits, &cfg);
        state = check.check(&state, &b.hi).unwrap();
    }
    assert!(state.dq.amax() > 1.0);
    let mut cycles = 0;
    while state.dq.amax() > 1e-9 || state.ddq.amax() > 1e-6 {
        let dq = stop_command(&state, &limits, &cfg);
        state = check.check(&state, &dq).unwrap();
        cycles += 1;
        assert!(cycles < 2000, "not stopped after 2 s: {:?}", state.dq);
    }
}
