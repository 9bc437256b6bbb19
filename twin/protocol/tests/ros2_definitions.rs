//! Every ROS 2 definition of `twin_protocol::ros2` read by a small independent `.msg` parser
//! and CDR walker, over the bytes `encode` writes: each field lands where the definition says
//! (alignment included), the walk ends exactly at the last byte, and named fields carry the
//! values the message was built with. Foxglove and `mcap-ros2-support` decode the same way.

use std::collections::HashMap;

use twin_protocol::ros2::{self, Ros2Schema};
use twin_protocol::*;

#[derive(Debug, Clone, PartialEq)]
enum Value {
    F(f64),
    I(i128),
    S(String),
}

struct Walker<'a> {
    types: HashMap<String, Vec<(String, String)>>,
    bytes: &'a [u8],
    pos: usize,
    out: Vec<(String, Value)>,
}

fn parse(def: &str) -> HashMap<String, Vec<(String, String)>> {
    let mut types = HashMap::new();
    let mut name = String::new();
    let mut fields = Vec::new();
    for line in def.lines() {
        let line = line.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        if line.starts_with("=====") {
            types.insert(std::mem::take(&mut name), std::mem::take(&mut fields));
            continue;
        }
        if let Some(n) = line.strip_prefix("MSG: ") {
            name = n.to_string();
            continue;
        }
        let (ty, field) = line.split_once(' ').unwrap();
        assert!(!field.contains('='), "constants are not used: {line}");
        fields.push((ty.to_string(), field.trim().to_string()));
    }
    types.insert(name, fields);
    types
}

impl Walker<'_> {
    fn align(&mut self, n: usize) {
        while !(self.pos - 4).is_multiple_of(n) {
            self.pos += 1;
        }
    }

    fn take(&mut self, n: usize) -> &[u8] {
        self.align(n);
        let b = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        b
    }

    fn u32(&mut self) -> usize {
        u32::from_le_bytes(self.take(4).try_into().unwrap()) as usize
    }

    fn one(&mut self, ty: &str, path: String) {
        let v = match ty {
            "float64" => Value::F(f64::from_le_bytes(self.take(8).try_into().unwrap())),
            "uint64" => Value::I(u64::from_le_bytes(self.take(8).try_into().unwrap()) as i128),
            "int32" => Value::I(i32::from_le_bytes(self.take(4).try_into().unwrap()) as i128),
            "uint32" => Value::I(self.u32() as i128),
            "uint8" | "bool" => Value::I(self.take(1)[0] as i128),
            "string" => {
                let n = self.u32();
                let s = &self.bytes[self.pos..self.pos + n];
                self.pos += n;
                assert_eq!(s.last(), Some(&0), "{path}: a string ends with NUL");
                Value::S(String::from_utf8(s[..n - 1].to_vec()).unwrap())
            }
            nested => {
                let key = nested.replace("/msg/", "/");
                let fields = self.types.get(&key).cloned();
                let fields = fields.unwrap_or_else(|| panic!("{path}: no MSG: {key}"));
                for (t, f) in fields {
                    self.field(&t, &format!("{path}.{f}"));
                }
                return;
            }
        };
        self.out.push((path, v));
    }

    fn field(&mut self, ty: &str, path: &str) {
        if let Some((base, n)) = ty.split_once('[') {
            let n = n.trim_end_matches(']');
            let count = if n.is_empty() {
                self.u32()
            } else {
                n.parse().unwrap()
            };
            for i in 0..count {
                self.one(base, format!("{path}[{i}]"));
            }
        } else {
            self.one(ty, path.trim_start_matches('.').to_string());
        }
    }
}

fn walk(schema: &Ros2Schema, bytes: &[u8]) -> HashMap<String, Value> {
    let types = parse(schema.definition);
    let mut w = Walker {
        types,
        bytes,
        pos: 4,
        out: Vec::new(),
    }
    .run();
    assert_eq!(
        w.pos,
        bytes.len(),
        "{}: bytes left after the walk",
        schema.name
    );
    w.out.drain(..).collect()
}

impl Walker<'_> {
    fn run(mut self) -> Self {
        let main = self.types[""].clone();
        for (t, f) in main {
            self.field(&t, &f);
        }
        self
    }
}

fn bytes<M: Message>(m: &M) -> Vec<u8> {
    let mut b = Vec::new();
    encode(m, &mut b);
    b
}

fn stamp() -> Stamp {
    Stamp {
        sec: 1_700_000_000,
        nanosec: 123_456_789,
    }
}

#[test]
fn every_definition_walks_its_message_to_the_last_byte() {
    let state = RobotState {
        seq: 42,
        stamp: stamp(),
        time_s: 0.042,
        q: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7],
        dq: [1.0; 7],
        dq_c: [2.0; 7],
        ddq_c: [3.0; 7],
        flange_position: [0.3, 0.0, 0.5],
        flange_orientation: [0.0, 1.0, 0.0, 0.0],
        mode: RobotMode::Reflex,
        error: FrankaError::JointMotionGeneratorVelocityDiscontinuity,
        stepping: Stepping::Lockstep,
        missed_cycles: 3,
        last_command_seq: 41,
    };
    let v = walk(&ros2::ROBOT_STATE, &bytes(&state));
    assert_eq!(v["header.stamp.sec"], Value::I(1_700_000_000));
    assert_eq!(v["header.frame_id"], Value::S("panda_link0".into()));
    assert_eq!(v["name[6]"], Value::S("panda_joint7".into()));
    assert_eq!(v["position[2]"], Value::F(0.3));
    assert_eq!(v["seq"], Value::I(42));
    assert_eq!(v["flange_orientation[1]"], Value::F(1.0));
    assert_eq!(v["error"], Value::I(3));
    assert_eq!(v["stepping"], Value::I(1));
    assert_eq!(v["last_command_seq"], Value::I(41));

    let cmd = JointVelocityCommand {
        seq: 7,
        controller_id: 9,
        stamp: stamp(),
        dq: [0.5; 7],
        finished: true,
    };
    let v = walk(&ros2::JOINT_VELOCITY_COMMAND, &bytes(&cmd));
    assert_eq!(v["controller_id"], Value::I(9));
    assert_eq!(v["dq[6]"], Value::F(0.5));
    assert_eq!(v["finished"], Value::I(1));

    let torque = JointTorqueCommand {
        seq: 8,
        controller_id: 3,
        stamp: stamp(),
        tau: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.25],
        finished: false,
    };
    let v = walk(&ros2::JOINT_TORQUE_COMMAND, &bytes(&torque));
    assert_eq!(v["controller_id"], Value::I(3));
    assert_eq!(v["tau[6]"], Value::F(-1.25));
    assert_eq!(v["finished"], Value::I(0));

    let torques = JointTorques {
        seq: 8,
        stamp: stamp(),
        tau_j: [1.0; 7],
        tau_j_d: [2.0; 7],
        dtau_j: [3.0; 7],
        tau_ext: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 4.0],
        controlled: true,
    };
    let v = walk(&ros2::JOINT_TORQUES, &bytes(&torques));
    assert_eq!(v["seq"], Value::I(8));
    assert_eq!(v["tau_j_d[0]"], Value::F(2.0));
    assert_eq!(v["dtau_j[3]"], Value::F(3.0));
    assert_eq!(v["tau_ext[6]"], Value::F(4.0));
    assert_eq!(v["controlled"], Value::I(1));

    let wrench = Wrench {
        seq: 5,
        stamp: stamp(),
        force: [1.0, 2.0, 3.0],
        torque: [4.0, 5.0, 6.0],
    };
    let v = walk(&ros2::WRENCH, &bytes(&wrench));
    assert_eq!(v["wrench.force.z"], Value::F(3.0));
    assert_eq!(v["wrench.torque.x"], Value::F(4.0));
    assert_eq!(v["seq"], Value::I(5));

    let diag = Diagnostics {
        seq: 11,
        stamp: stamp(),
        method: MethodKind::Nsbm,
        status: CycleStatus::TaskScaled,
        solver: SolverKind::Polygon,
        activation: 0.5,
        gain: 0.0,
        null_dim: 2,
        coefficients: [0.1, 0.2, 0.0, 0.0, 0.0, 0.0],
        task_scale: 0.9,
        solve_time_us: 3.0,
        cost: -0.2,
        clearance: 0.2,
        manipulability: 0.08,
        twist: [0.0; 6],
        dq: [0.01; 7],
        dq_task: [0.02; 7],
        people: 1,
        human_frames: 77,
        human_age_s: 0.01,
        human_distance_m: 0.31,
        closest_link: 7,
        closest_segment: 1,
        stale_people: 0,
        protective_separation_m: 0.12,
        approach_speed_m_s: -0.01,
        ssm_scale: 1.0,
        null_distance_rate_m_s: 0.004,
        people_over_capacity: 2,
        controller_id: 0xfeed,
    };
    let v = walk(&ros2::DIAGNOSTICS, &bytes(&diag));
    assert_eq!(v["method"], Value::I(3));
    assert_eq!(v["coefficients[1]"], Value::F(0.2));
    assert_eq!(v["human_frames"], Value::I(77));
    assert_eq!(v["ssm_scale"], Value::F(1.0));
    assert_eq!(v["null_distance_rate_m_s"], Value::F(0.004));
    assert_eq!(v["people_over_capacity"], Value::I(2));
    assert_eq!(v["controller_id"], Value::I(0xfeed));

    let mut planes = Planes::new();
    planes.push(Plane {
        normal: [0.0, 0.0, 1.0],
        offset: 0.25,
    });
    let obstacles = Obstacles {
        seq: 3,
        stamp: stamp(),
        time_s: 0.003,
        planes,
    };
    let v = walk(&ros2::OBSTACLES, &bytes(&obstacles));
    assert_eq!(v["planes[0].offset"], Value::F(0.25));

    let body = BodyCapsules {
        seq: 2,
        stamp: stamp(),
        person: "alice".into(),
        time_s: 1.5,
        recording_time_s: 2.5,
        next_time_s: 1.5 + 1.0 / 30.0,
        measured_speed_m_s: Some(0.75),
        capsules: vec![
            BodyCapsule {
                segment: Segment::T8,
                a: [0.0, 0.1, 0.2],
                b: [0.3, 0.4, 0.5],
                radius: 0.12,
            },
            BodyCapsule {
                segment: Segment::LeftFoot,
                a: [1.0; 3],
                b: [2.0; 3],
                radius: 0.05,
            },
        ],
    };
    let v = walk(&ros2::BODY_CAPSULES, &bytes(&body));
    assert_eq!(v["person"], Value::S("alice".into()));
    assert_eq!(v["next_time_s"], Value::F(1.5 + 1.0 / 30.0));
    assert_eq!(v["capsules[1].segment"], Value::I(16));
    assert_eq!(v["capsules[0].b[2]"], Value::F(0.5));
    assert_eq!(v["capsules[1].radius"], Value::F(0.05));

    let op = OperatorWrench {
        seq: 9,
        stamp: stamp(),
        time_s: 0.009,
        force: [1.0, 2.0, 3.0],
        torque: [0.1, 0.2, 0.3],
        target: [0.5, 0.0, 0.4],
        grip: [0.49, 0.01, 0.4],
    };
    let v = walk(&ros2::OPERATOR_WRENCH, &bytes(&op));
    assert_eq!(v["seq"], Value::I(9));
    assert_eq!(v["torque[2]"], Value::F(0.3));
    assert_eq!(v["grip[1]"], Value::F(0.01));

    let reply = ScenarioReply {
        stamp: stamp(),
        name: "plane-ogpm".into(),
        toml: "name = \"plane-ogpm\"\n".into(),
    };
    let v = walk(&ros2::SCENARIO_REPLY, &bytes(&reply));
    assert_eq!(v["name"], Value::S("plane-ogpm".into()));

    let rec = RecoveryReply {
        stamp: stamp(),
        cleared: FrankaError::CommunicationConstraintsViolation,
        recovered: true,
        message: String::new(),
    };
    let v = walk(&ros2::RECOVERY_REPLY, &bytes(&rec));
    assert_eq!(v["cleared"], Value::I(5));

    let live = LiveStatus {
        seq: 3,
        stamp: stamp(),
        source: "mvn udp/0.0.0.0:9763".into(),
        datagrams: 10,
        samples_applied: 9,
        samples_lost: 1,
        out_of_order: 2,
        duplicates: 3,
        restarts: 0,
        refused: 4,
        incomplete: 5,
        foreign: 6,
        over_capacity: 7,
        props_ignored: 8,
        characters: 2,
        stale: 1,
        latency_p50_us: 12.5,
        latency_p99_us: 80.0,
        latency_max_us: 400.0,
    };
    let v = walk(&ros2::LIVE_STATUS, &bytes(&live));
    assert_eq!(v["source"], Value::S("mvn udp/0.0.0.0:9763".into()));
    assert_eq!(v["props_ignored"], Value::I(8));
    assert_eq!(v["latency_max_us"], Value::F(400.0));
}

#[test]
fn every_type_of_the_contract_has_a_definition() {
    for t in [
        RobotState::TYPE,
        JointVelocityCommand::TYPE,
        JointTorqueCommand::TYPE,
        JointTorques::TYPE,
        Wrench::TYPE,
        Diagnostics::TYPE,
        Obstacles::TYPE,
        BodyCapsules::TYPE,
        OperatorWrench::TYPE,
        RecoveryReply::TYPE,
        ScenarioReply::TYPE,
        LiveStatus::TYPE,
    ] {
        let s = ros2::schema_of(t).unwrap_or_else(|| panic!("{t} has no ROS 2 definition"));
        assert_eq!(s.name, format!("twin_msgs/msg/{}", &t["twin.".len()..]));
        // every nested type named is defined
        let types = parse(s.definition);
        for fields in types.values() {
            for (ty, _) in fields {
                let base = ty.split('[').next().unwrap();
                if base.contains('/') {
                    assert!(types.contains_key(base), "{}: {base} undefined", s.name);
                }
            }
        }
    }
    assert_eq!(ros2::ALL.len(), 12);
    assert!(ros2::schema_of("twin.Nope").is_none());
}
