//! The `controller` binary against a test session that plays the robot: it answers a state
//! with a command carrying that state's sequence number, and refuses a stale one.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use twin_bus::{config_with, free_loopback_endpoint, open, Pub, Received, Sub};
use twin_protocol::{
    topics, Diagnostics, FrankaError, JointVelocityCommand, Prefix, RobotMode, RobotState, Stamp,
    StatusCode, Stepping,
};

struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn state(seq: u64, stamp: Stamp, stepping: Stepping) -> RobotState {
    RobotState {
        seq,
        stamp,
        time_s: 0.0,
        q: twin_model::Q_START,
        dq: [0.0; 7],
        dq_c: [0.0; 7],
        ddq_c: [0.0; 7],
        flange_position: [0.0; 3],
        flange_orientation: [0.0, 0.0, 0.0, 1.0],
        mode: RobotMode::Idle,
        error: FrankaError::None,
        stepping,
        missed_cycles: 0,
        last_command_seq: 0,
    }
}

#[test]
fn the_controller_binary_answers_states_and_refuses_stale_ones() {
    let ep = free_loopback_endpoint().unwrap();
    let session = open(config_with(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let p = Prefix::default();
    let mut states = Pub::<RobotState>::new(&session, &p, &topics::ROBOT_STATE).unwrap();
    let mut commands =
        Sub::<JointVelocityCommand>::new(&session, &p, &topics::ROBOT_COMMAND).unwrap();
    let mut diags = Sub::<Diagnostics>::new(&session, &p, &topics::CONTROLLER_DIAGNOSTICS).unwrap();
    let _ctl = Proc(
        Command::new(env!("CARGO_BIN_EXE_controller"))
            .args(["--connect", &ep])
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );

    // lockstep states until the controller answers one (it needs a moment to connect)
    let until = Instant::now() + Duration::from_secs(60);
    let mut seq = 0;
    let answered = loop {
        assert!(Instant::now() < until, "the controller never answered");
        seq += 1;
        states
            .put(&state(seq, Stamp::now(), Stepping::Lockstep))
            .unwrap();
        if let Received::Message(c) = commands.recv_timeout(Duration::from_millis(100)) {
            break c;
        }
    };
    assert!(answered.seq <= seq && answered.seq > 0);
    assert!(answered.dq.iter().all(|v| v.is_finite() && v.abs() < 1e-2));
    // its diagnostics came first and name the method of the default scenario
    let d = loop {
        match diags.recv_timeout(Duration::from_secs(5)) {
            Received::Message(d) if d.seq == answered.seq => break d,
            Received::Message(_) => continue,
            other => panic!("no diagnostics: {other:?}"),
        }
    };
    assert_eq!(d.method, twin_protocol::MethodCode::Nsbm);
    // its cost needs the plane, and no obstacle was ever published: it holds still (stop)
    assert_eq!(d.status, StatusCode::SafeStop);

    // drain, then a real-time state stamped a second ago: no command, a StaleInput diagnostic
    while let Received::Message(_) = commands.recv_timeout(Duration::from_millis(200)) {}
    let old = Stamp::from_system(std::time::SystemTime::now() - Duration::from_secs(1));
    states.put(&state(10_000, old, Stepping::RealTime)).unwrap();
    let stale = loop {
        match diags.recv_timeout(Duration::from_secs(5)) {
            Received::Message(d) if d.seq == 10_000 => break d,
            Received::Message(_) => continue,
            other => panic!("no diagnostics for the stale state: {other:?}"),
        }
    };
    assert_eq!(stale.status, StatusCode::StaleInput);
    while let Received::Message(c) = commands.recv_timeout(Duration::from_millis(300)) {
        assert_ne!(c.seq, 10_000, "a stale state was acted on");
    }
}
