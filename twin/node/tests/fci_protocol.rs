//! The FCI server against the crate's own Rust client, for what libfranka's clients cannot be
//! made to send: another library version, a second client, a torque-only motion asked for
//! directly, a motion with neither a generator nor a controller, a command that is not a number. The real twin node runs (a zenoh session of its
//! own, real time), nothing is mocked.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use franka_fci::{
    ControllerMode, MotionGeneratorMode, MoveControllerMode, MoveMotionGenerator, MoveRequest,
    Request, RobotCommand, RobotMode, Status, Version,
};
use twin_fci_server::client::ClientError;
use twin_fci_server::FciClient;
use twin_node::{RunReport, Setting, SimNodeConfig};
use twin_protocol::{Prefix, Stepping};

/// A loopback address with a free port (not 1337: the Rust client takes any port, and
/// libfranka's tests keep 1337).
fn address() -> std::net::SocketAddr {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap()
}

/// Runs the twin with its FCI server at `a` while `f` talks to it; the twin's report.
fn with_twin(f: impl FnOnce(std::net::SocketAddr)) -> RunReport {
    let a = address();
    let session = twin_bus::open(twin_bus::config_with(&[], &[]).unwrap()).unwrap();
    let mut cfg = SimNodeConfig::new(
        twin_world::load_or_default(None).unwrap(),
        Prefix::default(),
        Stepping::RealTime,
    );
    cfg.cycles = 0;
    cfg.fci = Some(a);
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        let twin = s.spawn(|| twin_node::run(&session, &cfg, Setting::External, |_, _| {}, &stop));
        // the server listens once the twin has started
        let until = std::time::Instant::now() + Duration::from_secs(30);
        while std::net::TcpStream::connect(a).is_err() {
            assert!(
                std::time::Instant::now() < until,
                "the FCI server did not listen"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        // a failed assertion must still stop the twin, or the scope would wait on it forever
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(a)));
        stop.store(true, Ordering::Relaxed);
        let report = twin.join().unwrap().unwrap();
        if let Err(p) = outcome {
            std::panic::resume_unwind(p);
        }
        report
    })
}

fn joint_velocity_move() -> Request {
    Request::Move(MoveRequest::new(
        MoveControllerMode::JointImpedance,
        MoveMotionGenerator::JointVelocity,
    ))
}

const T: Duration = Duration::from_secs(5);

#[test]
fn versions_clients_and_refusals() {
    let report = with_twin(|a| {
        // a library of version 9 (libfranka 0.15-0.17) is told the version the twin speaks
        match FciClient::connect_as(a, Version::V10, 9, T) {
            Err(ClientError::Incompatible { server, asked }) => {
                assert_eq!((server, asked), (10, 9))
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("version 9 accepted"),
        }
        let mut c = FciClient::connect(a, Version::V10, T).unwrap();
        // one robot, one client
        assert!(matches!(
            FciClient::connect(a, Version::V5, T),
            Err(ClientError::Incompatible { .. })
        ));
        let (status, urdf) = c.request(&Request::GetRobotModel).unwrap();
        assert_eq!(status, Status::Success);
        let urdf = String::from_utf8(urdf).unwrap();
        assert!(
            urdf.contains("<link name=\"link8\">")
                && urdf.contains("position_based_velocity_limits")
        );
        assert!(
            !urdf.contains("finger"),
            "the arm alone: libfranka's model assumes 7 joints"
        );
        // the torque interface asked for directly (version 10's torque-only motion): zero torque
        // on the dynamic arm for 100 cycles, then ended by the client
        let Request::Move(mut m) = joint_velocity_move() else {
            unreachable!()
        };
        m.controller_mode = MoveControllerMode::ExternalController;
        m.motion_generator = MoveMotionGenerator::None;
        assert_eq!(
            c.request(&Request::Move(m)).unwrap().0,
            Status::MotionStarted
        );
        let mut sent = 0;
        while sent < 100 {
            let s = c.read_state().unwrap();
            if s.controller_mode != ControllerMode::ExternalController {
                assert_eq!(sent, 0, "the torque motion ended early: {:?}", s.robot_mode);
                continue;
            }
            sent += 1;
            c.send_command(&RobotCommand {
                message_id: s.message_id,
                torque_command_finished: sent == 100,
                ..RobotCommand::default()
            })
            .unwrap();
        }
        assert_eq!(c.move_end().unwrap(), Status::Success);
        // a motion with neither a generator nor an external controller
        m.controller_mode = MoveControllerMode::JointImpedance;
        m.motion_generator = MoveMotionGenerator::None;
        assert_eq!(
            c.request(&Request::Move(m)).unwrap().0,
            Status::CommandNotPossibleRejected
        );
        // a frame that is no rigid transform
        let (status, _) = c.request(&Request::SetEEToK { ee_t_k: [2.0; 16] }).unwrap();
        assert_eq!(status, Status::InvalidArgumentRejected);

        // a motion whose command is not a number: refused by the robot, never executed
        assert_eq!(
            c.request(&joint_velocity_move()).unwrap().0,
            Status::MotionStarted
        );
        let mut sent = 0;
        let mut q0 = None;
        loop {
            let s = c.read_state().unwrap();
            if s.motion_generator_mode != MotionGeneratorMode::JointVelocity {
                if sent > 0 {
                    assert_eq!(s.robot_mode, RobotMode::Reflex);
                    assert_eq!(s.q, q0.unwrap(), "the arm did not move");
                    assert_eq!(
                        s.reflex_reason.names().collect::<Vec<_>>(),
                        ["joint_motion_generator_velocity_limits_violation"]
                    );
                    break;
                }
                continue;
            }
            q0.get_or_insert(s.q);
            let mut dq = [0.0; 7];
            if sent > 10 {
                dq[2] = f64::NAN;
            }
            c.send_command(&RobotCommand {
                message_id: s.message_id,
                dq_c: dq,
                ..RobotCommand::default()
            })
            .unwrap();
            sent += 1;
            assert!(sent < 10_000, "no reflex");
        }
        assert_eq!(c.move_end().unwrap(), Status::ReflexAborted);
        assert_eq!(
            c.request(&Request::AutomaticErrorRecovery).unwrap().0,
            Status::Success
        );
    });
    let fci = report.fci.unwrap();
    assert_eq!(fci.connections, 1);
    assert_eq!(fci.refused_connections, 2);
    assert_eq!(fci.reflexes, 1);
}

/// `StopMove` in the middle of a motion (what libfranka sends when the program's loop throws):
/// answered with success, the motion's `Move` ended preempted, the arm braking within its
/// bounds to rest and idle, ready for the next motion.
#[test]
fn stop_move_brakes_to_rest_and_idles() {
    let report = with_twin(|a| {
        let mut c = FciClient::connect(a, Version::V5, T).unwrap();
        assert_eq!(
            c.request(&joint_velocity_move()).unwrap().0,
            Status::MotionStarted
        );
        // ramp joint 1 up to 0.2 rad/s (1 rad/s^2, well inside the bounds)
        let mut v = 0.0f64;
        while v < 0.2 {
            let s = c.read_state().unwrap();
            if s.motion_generator_mode != MotionGeneratorMode::JointVelocity {
                continue;
            }
            v = (v + 0.001).min(0.2);
            let mut dq = [0.0; 7];
            dq[0] = v;
            c.send_command(&RobotCommand {
                message_id: s.message_id,
                dq_c: dq,
                ..RobotCommand::default()
            })
            .unwrap();
        }
        let (status, _) = c.request(&Request::StopMove).unwrap();
        assert_eq!(status, Status::Success);
        assert_eq!(c.move_end().unwrap(), Status::Preempted);
        // the arm brakes: from here on no mode of a motion, and it comes to rest
        let limits = twin_model::JointLimits::panda();
        let until = std::time::Instant::now() + Duration::from_secs(10);
        loop {
            let s = c.read_state().unwrap();
            assert_eq!(s.motion_generator_mode, MotionGeneratorMode::Idle);
            assert!(
                s.dq[0].abs() <= limits.dq_max[0]
                    && s.ddq_d[0].abs() <= limits.ddq_max[0] * 1.000001
            );
            if s.dq.iter().all(|x| x.abs() < 1e-9) && s.robot_mode == RobotMode::Idle {
                break;
            }
            assert!(std::time::Instant::now() < until, "did not stop");
        }
        // and the next motion may start
        assert_eq!(
            c.request(&joint_velocity_move()).unwrap().0,
            Status::MotionStarted
        );
        assert_eq!(c.request(&Request::StopMove).unwrap().0, Status::Success);
    });
    assert!(report.robot_errors.is_empty(), "{:?}", report.robot_errors);
    assert_eq!(report.fci.unwrap().motions, 2);
}
