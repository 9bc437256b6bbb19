//! The wire format: golden bytes pin it, round trips cover it, garbage never panics.

mod mirror;

use proptest::prelude::*;
use twin_protocol::*;

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn bytes<M: Message>(m: &M) -> Vec<u8> {
    let mut buf = Vec::new();
    encode(m, &mut buf);
    buf
}

fn stamp() -> Stamp {
    Stamp {
        sec: 1_700_000_000,
        nanosec: 5,
    }
}

/// The robot state the golden and layout tests use, shared with the `cdr`-crate check.
fn state() -> RobotState {
    mirror::sample_state()
}

#[test]
fn golden_wrench_is_a_ros2_wrench_stamped_followed_by_seq() {
    let w = Wrench {
        seq: 7,
        stamp: stamp(),
        force: [1.0, -2.0, 0.5],
        torque: [0.0, 0.25, -1.0],
    };
    let b = bytes(&w);
    assert_eq!(
        hex(&b),
        "00010000\
         00f15365\
         05000000\
         0a000000\
         66745f73656e736f7200\
         0000\
         000000000000f03f\
         00000000000000c0\
         000000000000e03f\
         0000000000000000\
         000000000000d03f\
         000000000000f0bf\
         0700000000000000"
    );
}

#[test]
fn golden_command() {
    let c = JointVelocityCommand {
        seq: 1,
        controller_id: 0x0102,
        stamp: stamp(),
        dq: [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0],
        finished: true,
    };
    assert_eq!(
        hex(&bytes(&c)),
        "00010000\
         00f15365\
         05000000\
         01000000\
         00\
         000000\
         0100000000000000\
         0201000000000000\
         0000000000000000\
         000000000000f03f\
         0000000000000000\
         0000000000000000\
         0000000000000000\
         0000000000000000\
         000000000000f0bf\
         01"
    );
}

/// Reads the bytes as a ROS 2 `sensor_msgs/JointState` reader would, by the IDL layout.
#[test]
fn robot_state_starts_with_a_joint_state() {
    let s = state();
    let b = bytes(&s);
    let mut r = cdr::Reader::new(&b).unwrap();
    assert_eq!(r.i32().unwrap(), s.stamp.sec);
    assert_eq!(r.u32().unwrap(), s.stamp.nanosec);
    assert_eq!(r.str().unwrap(), BASE_FRAME);
    assert_eq!(r.seq_len(1).unwrap(), 7);
    for n in JOINT_NAMES {
        assert_eq!(r.str().unwrap(), n);
    }
    assert_eq!(r.seq_len(8).unwrap(), 7);
    assert_eq!(r.f64s::<7>().unwrap(), s.q);
    assert_eq!(r.seq_len(8).unwrap(), 7);
    assert_eq!(r.f64s::<7>().unwrap(), s.dq);
    assert_eq!(r.seq_len(8).unwrap(), 0, "effort is empty");
    assert_eq!(r.u64().unwrap(), s.seq, "the twin's fields follow");
}

#[test]
fn wrong_type_and_wrong_version_are_refused() {
    let b = bytes(&state());
    assert_eq!(
        decode::<Wrench>(Some(&schema::<RobotState>()), &b),
        Err(DecodeError::WrongType {
            expected: "twin.Wrench",
            got: "twin.RobotState".into()
        })
    );
    assert_eq!(
        decode::<RobotState>(Some("twin.RobotState/2"), &b),
        Err(DecodeError::UnsupportedVersion {
            message: "twin.RobotState",
            supported: 1,
            got: 2
        })
    );
    assert!(matches!(
        decode::<RobotState>(Some("json"), &b),
        Err(DecodeError::BadSchema(_))
    ));
    assert_eq!(
        decode::<RobotState>(Some(&encoding::<RobotState>()), &b),
        Ok(state())
    );
}

#[test]
fn non_finite_commands_are_refused_naming_the_field() {
    let mut c = JointVelocityCommand {
        seq: 1,
        controller_id: 7,
        stamp: stamp(),
        dq: [0.0; 7],
        finished: false,
    };
    c.dq[3] = f64::NAN;
    assert_eq!(
        decode::<JointVelocityCommand>(None, &bytes(&c)),
        Err(DecodeError::NonFinite {
            message: "twin.JointVelocityCommand",
            field: "dq"
        })
    );
}

#[test]
fn non_finite_torques_are_refused_naming_the_field() {
    let mut c = JointTorqueCommand {
        seq: 1,
        controller_id: 7,
        stamp: stamp(),
        tau: [0.0; 7],
        finished: false,
    };
    c.tau[6] = f64::INFINITY;
    assert_eq!(
        decode::<JointTorqueCommand>(None, &bytes(&c)),
        Err(DecodeError::NonFinite {
            message: "twin.JointTorqueCommand",
            field: "tau"
        })
    );
    let mut t = JointTorques {
        seq: 1,
        stamp: stamp(),
        tau_j: [0.0; 7],
        tau_j_d: [0.0; 7],
        dtau_j: [0.0; 7],
        tau_ext: [0.0; 7],
        controlled: false,
    };
    t.dtau_j[2] = f64::NAN;
    assert_eq!(
        decode::<JointTorques>(None, &bytes(&t)),
        Err(DecodeError::NonFinite {
            message: "twin.JointTorques",
            field: "dtau_j"
        })
    );
    // a command is not a state of torques: the schema says so
    assert!(matches!(
        decode::<JointTorques>(Some(&schema::<JointTorqueCommand>()), &bytes(&c)),
        Err(DecodeError::WrongType { .. })
    ));
}

#[test]
fn big_endian_and_short_input_are_named() {
    assert_eq!(
        decode::<Wrench>(None, &[0, 0, 0, 0, 1, 2]),
        Err(DecodeError::Encapsulation([0, 0]))
    );
    assert!(matches!(
        decode::<Wrench>(None, &[0, 1]),
        Err(DecodeError::Truncated { .. })
    ));
    let b = bytes(&state());
    assert!(matches!(
        decode::<RobotState>(None, &b[..b.len() - 3]),
        Err(DecodeError::Truncated { .. })
    ));
}

fn finite() -> impl Strategy<Value = f64> {
    -1e6f64..1e6
}

prop_compose! {
    fn any_state()(seq in any::<u64>(), sec in any::<i32>(), nanosec in 0u32..1_000_000_000,
                   q in prop::array::uniform7(finite()), dq in prop::array::uniform7(finite()),
                   dq_c in prop::array::uniform7(finite()), ddq_c in prop::array::uniform7(finite()),
                   p in prop::array::uniform3(finite()), o in prop::array::uniform4(finite()),
                   mode in prop::sample::select(RobotMode::ALL), error in prop::sample::select(FrankaError::ALL),
                   stepping in prop::sample::select(Stepping::ALL), missed in any::<u32>(), last in any::<u64>(), t in finite())
        -> RobotState {
        RobotState { seq, stamp: Stamp { sec, nanosec }, time_s: t, q, dq, dq_c, ddq_c, flange_position: p,
            flange_orientation: o, mode, error, stepping, missed_cycles: missed, last_command_seq: last }
    }
}

prop_compose! {
    fn any_diag()(seq in any::<u64>(), method in prop::sample::select(MethodKind::ALL),
                  status in prop::sample::select(CycleStatus::ALL), solver in prop::sample::select(SolverKind::ALL),
                  v in prop::array::uniform6(finite()), null_dim in 0u8..=6,
                  dq in prop::array::uniform7(finite()), dq_task in prop::array::uniform7(finite())) -> Diagnostics {
        Diagnostics { seq, stamp: Stamp::default(), method, status, solver, activation: v[0], gain: v[1], null_dim,
            coefficients: v, task_scale: v[2], solve_time_us: v[3], cost: v[4], clearance: v[5], manipulability: v[0],
            twist: v, dq, dq_task, people: null_dim, human_frames: seq / 3, human_age_s: v[1],
            human_distance_m: v[2], closest_link: null_dim, closest_segment: 3, stale_people: 1,
            protective_separation_m: v[3], approach_speed_m_s: v[4], ssm_scale: v[5],
            null_distance_rate_m_s: v[1], people_over_capacity: null_dim, controller_id: seq ^ 9 }
    }
}

fn round_trip<M: Message + PartialEq + std::fmt::Debug>(m: &M) -> Result<(), TestCaseError> {
    let b = bytes(m);
    prop_assert_eq!(&decode::<M>(Some(&schema::<M>()), &b).unwrap(), m);
    let any = AnyMessage::decode(&schema::<M>(), &b);
    prop_assert!(any.is_ok());
    Ok(())
}

proptest! {
    #[test]
    fn robot_state_round_trips(s in any_state()) { round_trip(&s)?; }

    #[test]
    fn diagnostics_round_trip(d in any_diag()) { round_trip(&d)?; }

    #[test]
    fn obstacles_and_capsules_round_trip(seq in any::<u64>(),
        planes in prop::collection::vec((prop::array::uniform3(finite()), finite()), 0..4),
        caps in prop::collection::vec((any::<u8>(), prop::array::uniform3(finite()), prop::array::uniform3(finite()), 0.0f64..1.0), 0..20)) {
        round_trip(&Obstacles { seq, stamp: Stamp::default(), time_s: 1.5,
            planes: planes.into_iter().map(|(normal, offset)| Plane { normal, offset }).collect() })?;
        round_trip(&BodyCapsules { seq, stamp: Stamp::default(), person: format!("p{seq}"), time_s: 2.5,
            recording_time_s: 0.25, next_time_s: if seq % 2 == 0 { f64::INFINITY } else { 2.5 + 1.0 / 30.0 },
            measured_speed_m_s: (seq % 3 == 0).then_some(0.125 * (seq % 7) as f64),
            capsules: caps.into_iter().map(|(segment, a, b, radius)| BodyCapsule { segment: Segment::from_code(segment % 17).unwrap(), a, b, radius }).collect() })?;
    }

    #[test]
    fn wrench_command_and_reply_round_trip(seq in any::<u64>(), f in prop::array::uniform3(finite()),
        t in prop::array::uniform3(finite()), dq in prop::array::uniform7(finite()), fin in any::<bool>(), msg in ".{0,40}") {
        round_trip(&Wrench { seq, stamp: Stamp::default(), force: f, torque: t })?;
        round_trip(&OperatorWrench { seq, stamp: Stamp::default(), time_s: 0.5, force: f, torque: t, target: t, grip: f })?;
        round_trip(&JointVelocityCommand { seq, controller_id: seq ^ 5, stamp: Stamp::default(), dq, finished: fin })?;
        round_trip(&JointTorqueCommand { seq, controller_id: seq ^ 3, stamp: Stamp::default(), tau: dq, finished: fin })?;
        round_trip(&JointTorques { seq, stamp: Stamp::default(), tau_j: dq, tau_j_d: dq.map(|v| -v), dtau_j: dq, tau_ext: dq, controlled: fin })?;
        round_trip(&RecoveryReply { stamp: Stamp::default(), cleared: FrankaError::CommunicationConstraintsViolation,
            recovered: fin, message: msg })?;
    }

    /// Any bytes, any schema of the contract: an error or a message, never a panic.
    #[test]
    fn garbage_never_panics(garbage in prop::collection::vec(any::<u8>(), 0..600), which in 0usize..10, keep in 0usize..600) {
        let schemas = [schema::<RobotState>(), schema::<JointVelocityCommand>(), schema::<Wrench>(),
            schema::<Diagnostics>(), schema::<Obstacles>(), schema::<BodyCapsules>(), schema::<RecoveryReply>(), schema::<OperatorWrench>(),
            schema::<JointTorqueCommand>(), schema::<JointTorques>()];
        let _ = AnyMessage::decode(&schemas[which], &garbage);
        // a valid message with its tail cut or bytes flipped
        let mut b = bytes(&state());
        b.truncate(keep.max(1));
        let _ = AnyMessage::decode(&schemas[0], &b);
        let mut b = bytes(&state());
        for (i, g) in garbage.iter().enumerate().take(8) {
            let at = (*g as usize * 7 + i * 13) % b.len();
            b[at] ^= g | 1;
        }
        let _ = AnyMessage::decode(&schemas[0], &b);
    }
}
