//! The torque interface over zenoh: the test plays a torque controller in lockstep against the
//! real twin node (its own thread, one zenoh session), each command answering one state, and
//! reads the torques the twin publishes beside each state. Nothing is mocked.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use twin_bus::{Pub, Received, Sub};
use twin_model::{JointLimits, MotionCheck, MotionState, Vector7};
use twin_node::{RunReport, Setting, SimNodeConfig};
use twin_protocol::{
    topics, FrankaError, JointTorqueCommand, JointTorques, JointVelocityCommand, Prefix, RobotMode,
    RobotState, Stamp, Stepping,
};
use twin_world::robot::RobotModel;

/// The test's torque controller: each command answers the newest state.
struct Controller {
    states: Sub<RobotState>,
    torques: Sub<JointTorques>,
    commands: Pub<JointTorqueCommand>,
    velocities: Pub<JointVelocityCommand>,
    last: RobotState,
    last_torques: Option<JointTorques>,
}

const ID: u64 = 31;

impl Controller {
    fn new(session: &twin_bus::zenoh::Session) -> Self {
        let p = Prefix::default();
        let mut states = Sub::new(session, &p, &topics::ROBOT_STATE).unwrap();
        let torques = Sub::new(session, &p, &topics::ROBOT_TORQUES).unwrap();
        let last = next(&mut states);
        Controller {
            states,
            torques,
            commands: Pub::new(session, &p, &topics::ROBOT_TORQUE_COMMAND).unwrap(),
            velocities: Pub::new(session, &p, &topics::ROBOT_COMMAND).unwrap(),
            last,
            last_torques: None,
        }
    }

    /// Sends `tau` for the newest state; the state after the cycle that took it, with the
    /// torques published beside that state.
    fn send(&mut self, tau: [f64; 7], finished: bool) -> (RobotState, JointTorques) {
        let seq = self.last.seq;
        self.commands
            .put(&JointTorqueCommand {
                seq,
                controller_id: ID,
                stamp: Stamp::now(),
                tau,
                finished,
            })
            .unwrap();
        self.following(seq)
    }

    /// A velocity command for the newest state (the other interface).
    fn send_velocity(&mut self, dq: [f64; 7]) -> (RobotState, JointTorques) {
        let seq = self.last.seq;
        self.velocities
            .put(&JointVelocityCommand {
                seq,
                controller_id: ID,
                stamp: Stamp::now(),
                dq,
                finished: false,
            })
            .unwrap();
        self.following(seq)
    }

    /// Lets the twin run `n` cycles without a command (lockstep waits its short timeout).
    fn silent(&mut self, n: usize) -> Vec<RobotState> {
        (0..n)
            .map(|_| {
                let seq = self.last.seq;
                self.following(seq).0
            })
            .collect()
    }

    fn following(&mut self, seq: u64) -> (RobotState, JointTorques) {
        let s = loop {
            let s = next(&mut self.states);
            if s.seq > seq {
                break s;
            }
        };
        self.last = s;
        // the torques go out before their state: they are in by now
        loop {
            match self.torques.recv_timeout(Duration::from_secs(10)) {
                Received::Message(t) if t.seq == s.seq => {
                    self.last_torques = Some(t);
                    return (s, t);
                }
                Received::Message(_) => {}
                other => panic!("no torques for state {}: {other:?}", s.seq),
            }
        }
    }
}

fn next(sub: &mut Sub<RobotState>) -> RobotState {
    match sub.recv_timeout(Duration::from_secs(30)) {
        Received::Message(m) => m,
        other => panic!("no robot state: {other:?}"),
    }
}

/// Runs the dynamic twin (no operator, lockstep) while `f` plays its controller; its report.
fn with_dynamic_twin(f: impl FnOnce(&mut Controller)) -> RunReport {
    let session = twin_bus::open(twin_bus::config_with(&[], &[]).unwrap()).unwrap();
    let mut sc = twin_world::load_or_default(None).unwrap();
    sc.robot.model = RobotModel::Dynamic;
    sc.operator = None;
    let mut cfg = SimNodeConfig::new(sc, Prefix::default(), Stepping::Lockstep);
    cfg.cycles = 0;
    // a silent controller costs this per cycle (the robot then repeats its last torque)
    cfg.lockstep_timeout = Duration::from_millis(20);
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        let twin = s.spawn(|| twin_node::run(&session, &cfg, Setting::External, |_, _| {}, &stop));
        let mut c = Controller::new(&session);
        // a failed assertion must still stop the twin, or the scope would wait on it forever
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(&mut c)));
        stop.store(true, Ordering::Relaxed);
        let report = twin.join().unwrap().unwrap();
        if let Err(p) = outcome {
            std::panic::resume_unwind(p);
        }
        report
    })
}

fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn zero_torque_holds_and_a_torque_turns_its_joint() {
    let report = with_dynamic_twin(|c| {
        let q0 = c.last.q;
        let (s, t) = c.send([0.0; 7], false);
        assert_eq!(s.mode, RobotMode::Move, "{:?}", s.error);
        // the robot compensates gravity itself: the sensed torque carries it, the command not
        assert!(max_abs(t.tau_j) > 1.0, "{:?}", t.tau_j);
        assert_eq!(t.tau_j_d, [0.0; 7]);
        for _ in 0..499 {
            c.send([0.0; 7], false);
        }
        let drift = max_abs((0..7).map(|i| c.last.q[i] - q0[i]));
        assert!(
            drift < 1e-4,
            "the arm drifted {drift} rad under zero torque"
        );
        let t = c.last_torques.unwrap();
        assert!(max_abs(t.tau_ext) < 0.05, "{:?}", t.tau_ext);

        // half a newton metre on joint 7, ramped within the rate: the joint turns that way,
        // the others barely move, and the command comes back as tau_J_d
        let mut tau = [0.0; 7];
        for k in 1..=100 {
            tau[6] = 0.5 * k as f64 / 100.0;
            c.send(tau, false);
        }
        let (s, t) = c.send(tau, false);
        assert_eq!(t.tau_j_d, tau);
        assert!(s.dq[6] > 0.05, "joint 7 turns: {:?}", s.dq);
        assert!(
            max_abs(s.dq[..6].iter().copied()) < 0.2 * s.dq[6],
            "{:?}",
            s.dq
        );
        // ramped back down to zero, friction brings it to rest
        for k in (0..100).rev() {
            tau[6] = 0.5 * k as f64 / 100.0;
            c.send(tau, false);
        }
        for _ in 0..1500 {
            c.send([0.0; 7], false);
        }
        assert!(
            max_abs(c.last.dq) < 1e-3,
            "the joint stops: {:?}",
            c.last.dq
        );
        // standing, the controller hands the robot back: its own controller brings the arm
        // to rest, and it idles
        let (s, _) = c.send([0.0; 7], true);
        assert_ne!(s.mode, RobotMode::Reflex, "{:?}", s.error);
        let after = c.silent(20);
        assert_eq!(after.last().unwrap().mode, RobotMode::Idle);
    });
    assert!(report.robot_errors.is_empty(), "{:?}", report.robot_errors);
    assert_eq!(report.refused_commands, 0);
    assert_eq!(report.final_mode, RobotMode::Idle);
}

#[test]
fn a_torque_step_beyond_the_rate_is_a_discontinuity_and_the_arm_stops_within_bounds() {
    let report = with_dynamic_twin(|c| {
        for _ in 0..50 {
            c.send([0.0; 7], false);
        }
        // 2 N m in one cycle on joint 1 is 2000 N m/s, over the robot's 1000 N m/s
        let (s, _) = c.send([2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], false);
        assert_eq!(s.mode, RobotMode::Reflex);
        assert_eq!(s.error, FrankaError::ControllerTorqueDiscontinuity);
        let stop = c.silent(50);
        assert!(stop.iter().all(|s| s.mode == RobotMode::Reflex));
        assert_eq!(stop.last().unwrap().dq, [0.0; 7], "the arm stands");
    });
    assert_eq!(
        report.robot_errors.first().map(|e| e.error),
        Some(FrankaError::ControllerTorqueDiscontinuity)
    );
}

#[test]
fn a_silent_torque_controller_repeats_its_torque_then_the_robot_stops_within_its_limits() {
    let report = with_dynamic_twin(|c| {
        // a slow turn of joint 4, then silence
        let mut tau = [0.0; 7];
        for k in 1..=200 {
            tau[3] = 2.0 * k as f64 / 200.0;
            c.send(tau, false);
        }
        let moving = c.last;
        assert!(moving.dq[3].abs() > 1e-3, "{:?}", moving.dq);
        let states = c.silent(400);
        // the lost commands repeat the last torque for 20 cycles, then the reflex
        let raised = states
            .iter()
            .position(|s| s.mode == RobotMode::Reflex)
            .expect("a reflex");
        assert_eq!(raised, 20, "after libfranka's 20 lost commands");
        assert_eq!(
            states[raised].error,
            FrankaError::CommunicationConstraintsViolation
        );
        // the robot's own stop (its commanded motion, which the joint controller then
        // tracks) starts from the arm's motion, keeps within the robot's bounds and ends at
        // rest; the arm itself comes to rest behind it
        let check = MotionCheck::new(JointLimits::panda());
        let mut prev = states[raised - 1];
        for s in &states[raised..] {
            let before = MotionState {
                q: Vector7::from(prev.q),
                dq: Vector7::from(prev.dq_c),
                ddq: Vector7::from(prev.ddq_c),
            };
            if let Err(v) = check.check(&before, &Vector7::from(s.dq_c)) {
                panic!("the stop broke a bound at seq {}: {v}", s.seq);
            }
            prev = *s;
        }
        let last = states.last().unwrap();
        assert_eq!(last.dq_c, [0.0; 7], "the stop ends");
        assert!(max_abs(last.dq) < 1e-4, "the arm stands: {:?}", last.dq);
    });
    assert_eq!(
        report.robot_errors.first().map(|e| e.error),
        Some(FrankaError::CommunicationConstraintsViolation)
    );
}

#[test]
fn a_velocity_command_in_a_torque_motion_is_refused_and_counted() {
    let report = with_dynamic_twin(|c| {
        for _ in 0..10 {
            c.send([0.0; 7], false);
        }
        // the other interface: not acted on (the robot repeats its last torque for it)
        let (s, t) = c.send_velocity([0.3; 7]);
        assert_eq!(s.mode, RobotMode::Move);
        assert!(max_abs(s.dq) < 1e-3, "{:?}", s.dq);
        assert_eq!(t.tau_j_d, [0.0; 7]);
        let (s, _) = c.send([0.0; 7], false);
        assert_eq!(s.mode, RobotMode::Move, "the torque motion goes on");
    });
    assert_eq!(report.refused_commands, 1);
    assert!(report.robot_errors.is_empty(), "{:?}", report.robot_errors);
}
