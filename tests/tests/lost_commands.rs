//! The controller's bounds leave room for 3 lost commands in a row (libfranka's
//! `kTolNumberPacketsLost`): with bursts of lost commands the robot extrapolates at constant
//! acceleration and never faults; with no tolerance the same bursts break the velocity bound
//! where joint 1 rides it.

use controller::{CycleInput, ScenarioController};
use twin_protocol::FrankaError;
use twin_sim::{SimConfig, SimRobot, TickEvent};
use twin_world::{Scenario, DEFAULT_SCENARIO};

fn errors_with_bursts(lost_cycles: f64) -> Vec<FrankaError> {
    let mut sc = Scenario::from_toml_str(DEFAULT_SCENARIO, "default").unwrap();
    sc.lost_cycles = Some(lost_cycles);
    let mut ctl = ScenarioController::new(&sc).unwrap();
    let people = ctl.people_frame();
    let mut robot = SimRobot::new(twin_model::Vector7::from(sc.start), SimConfig::default());
    let mut errors = Vec::new();
    for k in 0..3000 {
        let s = *robot.state();
        let last = ctl.controller().last_command();
        if (last.dq - s.dq).amax() > 1e-12 || (last.ddq - s.ddq).amax() > 1e-9 {
            ctl.resync(s);
        }
        let kin = ctl.controller().panda().forward_kinematics(&s.q);
        let cycle = ctl.step(&CycleInput {
            kin: &kin,
            q: &s.q,
            dq: &s.dq,
            world: &sc.world_at(k as f64 * 1e-3),
            people: &people,
        });
        let lost = k % 41 >= 38;
        if let TickEvent::Raised(e) = robot.tick((!lost).then_some(&cycle.out.dq)) {
            errors.push(e);
        }
    }
    errors
}

#[test]
fn bounds_tolerate_bursts_of_three_lost_commands() {
    assert_eq!(errors_with_bursts(3.0), vec![]);
    assert!(
        !errors_with_bursts(0.0).is_empty(),
        "without the margin a burst breaks a bound"
    );
}
