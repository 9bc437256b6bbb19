//! The bridge to a real arm asks the arm as libfranka does: its requests and its command
//! datagrams, captured on their way to the twin's FCI server, against the official clients'.

use super::fci::{fci_at, free_fci_host, libfranka_python};
use super::franka::{arm, arm_up, bridge_args, spawn_logged};
use super::*;
use std::sync::{Arc, Mutex};
use twin::cli::{FciVersionArg, FrankaArgs};

/// The golden requests of the official clients (`twin/fci/tests/golden`: pylibfranka 0.21.3 for
/// version 10, panda-python 1.1.1's libfranka 0.9.2 for version 5, captured at a server).
fn golden(version: franka_fci::Version) -> Vec<franka_fci::Request> {
    let file = match version {
        franka_fci::Version::V5 => "v5-requests.json",
        franka_fci::Version::V10 => "v10-requests.json",
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../twin/fci/tests/golden")
        .join(file);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    json.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let hex = r["hex"].as_str().unwrap();
            let b: Vec<u8> = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                .collect();
            let h = franka_fci::CommandHeader::decode(&b).unwrap();
            franka_fci::Request::decode(version, &h, &b[franka_fci::HEADER_SIZE..]).unwrap()
        })
        .collect()
}

/// A TCP relay from `listen` to the arm at `to`, keeping every byte the client sent (the
/// states and commands go over UDP directly between the client and the arm).
fn capturing_relay(
    listen: std::net::SocketAddr,
    to: std::net::SocketAddr,
) -> std::thread::JoinHandle<Vec<u8>> {
    let server = std::net::TcpListener::bind(listen).unwrap();
    std::thread::spawn(move || {
        let (mut client, _) = server.accept().unwrap();
        let mut arm = std::net::TcpStream::connect(to).unwrap();
        let (mut c2, mut a2) = (client.try_clone().unwrap(), arm.try_clone().unwrap());
        // the arm's answers back to the client, as they come
        let back = std::thread::spawn(move || {
            let _ = std::io::copy(&mut a2, &mut c2);
        });
        let mut sent = Vec::new();
        let mut buf = [0u8; 4096];
        loop {
            match std::io::Read::read(&mut client, &mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    sent.extend_from_slice(&buf[..n]);
                    if std::io::Write::write_all(&mut arm, &buf[..n]).is_err() {
                        break;
                    }
                }
            }
        }
        let _ = arm.shutdown(std::net::Shutdown::Both);
        let _ = back.join();
        sent
    })
}

/// The command connection's bytes `client` (given the relay's host) sent through a
/// [`capturing_relay`] to a fresh lockstep arm on `scenario` (its run `sim_cycles` long, 0:
/// until the client is done).
fn requests_through_relay(
    name: &str,
    scenario: &str,
    sim_cycles: usize,
    client: impl FnOnce(&str),
) -> Vec<u8> {
    let (host, relay_host) = (free_fci_host(), free_fci_host());
    let mut sim = arm(&host, scenario, sim_cycles, &tmp(&format!("{name}.json")));
    let relay = capturing_relay(fci_at(&relay_host).unwrap(), arm_up(&host));
    client(&relay_host);
    let bytes = relay.join().unwrap();
    interrupt(&mut sim);
    bytes
}

/// Byte for byte, the bridge's `Connect`, `AutomaticErrorRecovery` and `Move` are what the
/// official clients send for the same calls (but for the command's id and the client's own
/// UDP port): captured on their way to the twin's FCI server, in both versions (a joint
/// velocity motion in version 10, a torque motion in version 5, as the captures have them).
#[test]
fn the_bridge_asks_the_arm_as_libfranka_does() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    for version in [FciVersionArg::V5, FciVersionArg::V10] {
        let v = version.version().unwrap();
        // version 5's official capture moved by torques: the bridge does too there (the
        // project's torque controller on the twist scenario), by joint velocities in version 10
        let plane = match version {
            FciVersionArg::V5 => shipped("twist-z-gravity"),
            _ => shipped("plane-nsbm"),
        };
        let bytes = requests_through_relay(
            &format!("franka-bytes-{version:?}"),
            &plane,
            600,
            |relay_host| {
                let ep = free_loopback_endpoint().unwrap();
                let bridge = FrankaArgs {
                    version,
                    cycles: Some(300),
                    ..bridge_args(listen_on(&ep), relay_host, &plane)
                };
                let mut b = spawn(bridge.argv());
                // once the bridge publishes the arm's states: a recovery while the arm is idle, then
                // the controller's motion
                let (_s, mut states) = observer(&ep);
                next_state(&mut states, Duration::from_secs(60));
                let rec = Command::new(TWIN)
                    .args(recover_line(&connect_to(&ep)))
                    .output()
                    .unwrap();
                assert!(
                    rec.status.success(),
                    "{}",
                    String::from_utf8_lossy(&rec.stderr)
                );
                let mut ctl = spawn(controller(connect_to(&ep)).argv());
                assert!(wait(&mut b, Duration::from_secs(60)).success());
                ctl.0.kill().unwrap();
                let _ = ctl.0.wait();
            },
        );
        // the requests as sent, one by one
        let sent = requests_in(v, &bytes);
        let names: Vec<_> = sent.iter().map(|(_, r, _)| r.command()).collect();
        assert_eq!(
            names,
            [
                franka_fci::Command::Connect,
                franka_fci::Command::AutomaticErrorRecovery,
                franka_fci::Command::Move
            ],
            "{version:?}"
        );
        let official = golden(v);
        for (id, r, m) in &sent {
            let same = match r {
                // the official client's Connect, with this client's UDP port
                franka_fci::Request::Connect { udp_port, .. } => official
                    .iter()
                    .find_map(|o| match o {
                        franka_fci::Request::Connect { version, .. } => {
                            Some(franka_fci::Request::Connect {
                                version: *version,
                                udp_port: *udp_port,
                            })
                        }
                        _ => None,
                    })
                    .unwrap(),
                other => official
                    .iter()
                    .find(|o| o.command() == other.command())
                    .unwrap_or_else(|| panic!("no {:?} in the capture", other.command()))
                    .clone(),
            };
            assert_eq!(&same.encode(v, *id).unwrap(), m, "{version:?}: {r:?}");
        }
    }
}

/// The datagrams a relay kept.
type Datagrams = Arc<Mutex<Vec<Vec<u8>>>>;

/// A relay of the arm's whole FCI link (the command connection, with the client's UDP port in
/// its `Connect` replaced by the relay's, and the 1 kHz datagrams both ways), keeping every
/// command datagram the client sent.
fn command_relay(
    listen: std::net::SocketAddr,
    to: std::net::SocketAddr,
) -> (std::thread::JoinHandle<()>, Datagrams) {
    use std::io::{Read, Write};
    use std::net::UdpSocket;
    let commands = Arc::new(Mutex::new(Vec::new()));
    let kept = commands.clone();
    let server = std::net::TcpListener::bind(listen).unwrap();
    let handle = std::thread::spawn(move || {
        let (mut client, peer) = server.accept().unwrap();
        let mut arm = std::net::TcpStream::connect(to).unwrap();
        let udp = UdpSocket::bind((std::net::Ipv4Addr::LOCALHOST, 0)).unwrap();
        udp.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let relay_port = udp.local_addr().unwrap().port();
        // the client's Connect: header, then its version and UDP port
        let mut connect = [0u8; franka_fci::HEADER_SIZE + 4];
        client.read_exact(&mut connect).unwrap();
        let client_port = u16::from_le_bytes([connect[14], connect[15]]);
        connect[14..16].copy_from_slice(&relay_port.to_le_bytes());
        arm.write_all(&connect).unwrap();
        let (mut c2, mut a2) = (client.try_clone().unwrap(), arm.try_clone().unwrap());
        std::thread::spawn(move || {
            let _ = std::io::copy(&mut a2, &mut c2);
        });
        std::thread::spawn(move || {
            let _ = std::io::copy(&mut client, &mut arm);
        });
        let client_udp = std::net::SocketAddr::new(peer.ip(), client_port);
        let mut arm_udp = None;
        let mut buf = [0u8; 4096];
        let mut quiet = 0;
        // until the link has been silent for 2 s
        while quiet < 10 {
            let Ok((n, from)) = udp.recv_from(&mut buf) else {
                quiet += 1;
                continue;
            };
            quiet = 0;
            if from == client_udp {
                kept.lock().unwrap().push(buf[..n].to_vec());
                if let Some(a) = arm_udp {
                    let _ = udp.send_to(&buf[..n], a);
                }
            } else {
                arm_udp = Some(from);
                let _ = udp.send_to(&buf[..n], client_udp);
            }
        }
    });
    (handle, commands)
}

/// The command datagrams of `client` (given the relay's host) through a relay to a fresh
/// lockstep arm on `plane-nsbm`.
fn commands_of(name: &str, client: impl FnOnce(&str)) -> Vec<Vec<u8>> {
    let (host, relay_host) = (free_fci_host(), free_fci_host());
    let report = tmp(&format!("franka-commands-{name}.json"));
    let mut sim = arm(&host, &shipped("plane-nsbm"), 400, &report);
    let to = arm_up(&host);
    let (relay, commands) = command_relay(fci_at(&relay_host).unwrap(), to);
    client(&relay_host);
    assert!(wait(&mut sim, Duration::from_secs(60)).success());
    relay.join().unwrap();
    let c = commands.lock().unwrap().clone();
    assert!(c.len() > 100, "{name}: {} commands", c.len());
    c
}

/// Byte for byte, the bridge's joint-velocity command datagrams are pylibfranka 0.21.3's (its
/// `JointVelocities` through `writeOnce`, version 10) and libfranka 0.9.2's (panda-python's
/// callback loop, version 5) but for the message id, the velocities and the motion's end:
/// every other field of the command as libfranka fills it.
#[test]
fn the_bridge_commands_the_arm_as_libfranka_does() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    let Some(python) = libfranka_python() else {
        return;
    };
    for (version, script) in [
        (
            FciVersionArg::V10,
            pylibfranka_velocity_loop as fn(&str) -> String,
        ),
        (FciVersionArg::V5, panda_py_velocity_loop),
    ] {
        same_commands(&python, version, script);
    }
}

/// libfranka 0.9.2 (panda-python) holding the arm still for 0.3 s in its callback loop.
fn panda_py_velocity_loop(host: &str) -> String {
    format!(
        "from panda_py import libfranka as l\n\
         r = l.Robot('{host}', realtime_config=l.RealtimeConfig.kIgnore)\n\
         t = [0.0]\n\
         def cb(s, d):\n\
         \x20   t[0] += d.to_sec()\n\
         \x20   v = l.JointVelocities([0.0] * 7)\n\
         \x20   v.motion_finished = t[0] >= 0.3\n\
         \x20   return v\n\
         r.control_joint_velocity(cb, limit_rate=False, cutoff_frequency=1000.0)\n"
    )
}

/// pylibfranka 0.21.3 holding the arm still for 300 cycles in its active-control loop.
fn pylibfranka_velocity_loop(host: &str) -> String {
    format!(
        "import pylibfranka as f\n\
         r = f.Robot('{host}', f.RealtimeConfig.kIgnore)\n\
         c = r.start_joint_velocity_control(f.ControllerMode.JointImpedance)\n\
         n = 0\n\
         while True:\n\
         \x20   s, d = c.readOnce()\n\
         \x20   n += 1\n\
         \x20   v = f.JointVelocities([0.0] * 7)\n\
         \x20   v.motion_finished = n >= 300\n\
         \x20   c.writeOnce(v)\n\
         \x20   if v.motion_finished:\n\
         \x20       break\n"
    )
}

/// The bridge's commands in `version` against the official client's of `script`.
fn same_commands(python: &str, version: FciVersionArg, script: fn(&str) -> String) {
    let v = version.version().unwrap();
    let official = commands_of(&format!("official-{version:?}"), |host| {
        let out = Command::new(python)
            .args(["-c", &script(host)])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    });
    let bridged = commands_of(&format!("bridge-{version:?}"), |host| {
        let ep = free_loopback_endpoint().unwrap();
        let bridge = FrankaArgs {
            version,
            cycles: Some(300),
            ..bridge_args(listen_on(&ep), host, &shipped("plane-nsbm"))
        };
        let mut b = spawn(bridge.argv());
        let mut ctl = spawn(controller(connect_to(&ep)).argv());
        assert!(wait(&mut b, Duration::from_secs(60)).success());
        ctl.0.kill().unwrap();
        let _ = ctl.0.wait();
    });
    let mut out = [0u8; 512];
    // our codec reads the official client's datagrams and writes them back to the very bytes it
    // sent, so that the comparison below is not of our codec with itself
    for bytes in &official {
        let c = franka_fci::RobotCommand::decode(v, bytes).unwrap();
        let n = c.encode(v, &mut out);
        assert_eq!(&out[..n], &bytes[..], "libfranka's {c:?} re-encoded");
    }
    let template = franka_fci::RobotCommand::decode(v, &official[1]).unwrap();
    for bytes in &bridged {
        let b = franka_fci::RobotCommand::decode(v, bytes).unwrap();
        let expected = franka_fci::RobotCommand {
            message_id: b.message_id,
            dq_c: b.dq_c,
            motion_generation_finished: b.motion_generation_finished,
            ..template
        };
        let n = expected.encode(v, &mut out);
        assert_eq!(
            &out[..n],
            &bytes[..],
            "{b:?} against libfranka's {template:?}"
        );
    }
    // the bridge's last command ends the motion, as libfranka's does
    let last = franka_fci::RobotCommand::decode(v, bridged.last().unwrap()).unwrap();
    assert!(last.motion_generation_finished);
    assert!(
        franka_fci::RobotCommand::decode(v, official.last().unwrap())
            .unwrap()
            .motion_generation_finished
    );
}

/// Before any motion the bridge tells the arm of the scenario's tool (`SetLoad`) and, with a
/// person guiding, of the guiding collision thresholds (`SetCollisionBehavior`): byte for byte
/// (but for the command's id) what pylibfranka 0.21.3 sends for `set_load` and
/// `set_collision_behavior` called with the same values, captured on their way to the twin's
/// FCI server as the bridge's are (only their length and command code were compared before).
#[test]
fn the_bridge_tells_the_arm_of_the_tool_as_libfranka_does() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    let Some(python) = libfranka_python() else {
        return;
    };
    let guide = shipped("guide-circle-yz");
    let bytes = requests_through_relay("franka-setup", &guide, 100, |relay_host| {
        let ep = free_loopback_endpoint().unwrap();
        let bridge = FrankaArgs {
            version: FciVersionArg::V10,
            ..bridge_args(listen_on(&ep), relay_host, &guide)
        };
        let mut b = spawn(bridge.argv());
        let (_s, mut states) = observer(&ep);
        next_state(&mut states, Duration::from_secs(60));
        interrupt(&mut b);
    });
    let v = franka_fci::Version::V10;
    let sent = requests_in(v, &bytes);
    let names: Vec<_> = sent.iter().map(|(_, r, _)| r.command()).collect();
    use franka_fci::Command as C;
    assert_eq!(names, [C::Connect, C::SetLoad, C::SetCollisionBehavior]);
    let franka_fci::Request::SetLoad {
        m_load,
        f_x_cload,
        i_load,
    } = &sent[1].1
    else {
        unreachable!()
    };
    assert!((m_load - 1.839).abs() < 1e-12, "{m_load}");
    let franka_fci::Request::SetCollisionBehavior {
        lower_torque_thresholds_acceleration: lta,
        upper_torque_thresholds_acceleration: uta,
        lower_torque_thresholds_nominal: ltn,
        upper_torque_thresholds_nominal: utn,
        lower_force_thresholds_acceleration: lfa,
        upper_force_thresholds_acceleration: ufa,
        lower_force_thresholds_nominal: lfn,
        upper_force_thresholds_nominal: ufn,
    } = &sent[2].1
    else {
        unreachable!()
    };
    // libfranka's four-array form (the only one pylibfranka binds) sets the acceleration
    // phase's thresholds to the nominal ones
    assert_eq!((lta, uta, lfa, ufa), (ltn, utn, lfn, ufn));
    // the same calls from pylibfranka, with the bridge's values (Python's repr of a float reads
    // back to the same double)
    let list = |v: &[f64]| {
        let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        format!("[{}]", items.join(", "))
    };
    let official = requests_through_relay("franka-setup-official", &guide, 0, |host| {
        let script = format!(
            "import pylibfranka as f\n\
             r = f.Robot('{host}', f.RealtimeConfig.kIgnore)\n\
             r.set_load({m_load:?}, {}, {})\n\
             r.set_collision_behavior({}, {}, {}, {})\n",
            list(f_x_cload),
            list(i_load),
            list(ltn),
            list(utn),
            list(lfn),
            list(ufn),
        );
        let out = Command::new(&python)
            .args(["-c", &script])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    });
    let theirs = requests_in(v, &official);
    for (_, r, ours) in &sent[1..] {
        let (_, _, b) = theirs
            .iter()
            .find(|(_, o, _)| o.command() == r.command())
            .unwrap_or_else(|| panic!("pylibfranka sent no {:?}", r.command()));
        // the header's command id (bytes 4..8) is each client's own count
        let without_id = |m: &[u8]| [&m[..4], &m[8..]].concat();
        assert_eq!(without_id(ours), without_id(b), "{:?}", r.command());
    }
}

/// The requests a client sent through a [`capturing_relay`], one by one.
fn requests_in(v: franka_fci::Version, bytes: &[u8]) -> Vec<(u32, franka_fci::Request, Vec<u8>)> {
    let mut sent = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let h = franka_fci::CommandHeader::decode(&bytes[at..]).unwrap();
        let m = bytes[at..at + h.size as usize].to_vec();
        let r = franka_fci::Request::decode(v, &h, &m[franka_fci::HEADER_SIZE..]).unwrap();
        sent.push((h.command_id, r, m));
        at += h.size as usize;
    }
    sent
}

/// Ctrl-\ (or a second Ctrl-C) halts: the bridge ends the running motion with `StopMove` at once (the arm
/// brakes by its own means, its `Move` ends preempted), in the bytes pylibfranka 0.21.3's
/// `Robot::stop` sends, and no reflex.
#[test]
fn a_halt_ends_the_motion_with_libfranka_s_stop_move() {
    // many processes busy in lockstep: not beside a real-time test
    let _turn = real_time_turn();
    let Some(python) = libfranka_python() else {
        return;
    };
    let v = franka_fci::Version::V10;
    let plane = shipped("plane-nsbm");
    let official = requests_through_relay("franka-halt-official", &plane, 0, |host| {
        let script = format!(
            "import pylibfranka as f\nr = f.Robot('{host}', f.RealtimeConfig.kIgnore)\nr.stop()\n"
        );
        let out = Command::new(&python)
            .args(["-c", &script])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    });
    let bridged = requests_through_relay("franka-halt", &plane, 0, |host| {
        let ep = free_loopback_endpoint().unwrap();
        let bridge = FrankaArgs {
            version: FciVersionArg::V10,
            ..bridge_args(listen_on(&ep), host, &plane)
        };
        let (mut b, out) = spawn_logged(bridge.argv(), "franka-halt.stderr");
        let mut ctl = spawn(controller(connect_to(&ep)).argv());
        let (_s, mut states) = observer(&ep);
        while next_state(&mut states, Duration::from_secs(60)).time_s < 0.2 {}
        // Ctrl-\: halt at once (a second Ctrl-C does the same)
        // SAFETY: kill(2) on our own child, not yet reaped
        assert_eq!(unsafe { libc::kill(b.0.id() as i32, libc::SIGQUIT) }, 0);
        assert!(wait(&mut b, Duration::from_secs(30)).success());
        ctl.0.kill().unwrap();
        let _ = ctl.0.wait();
        let stderr = std::fs::read_to_string(&out).unwrap();
        assert!(
            stderr.contains("halted: StopMove, the arm answered Success"),
            "{stderr}"
        );
        assert!(!stderr.contains("the arm's reflex"), "{stderr}");
    });
    let stop_of = |bytes: &[u8]| {
        requests_in(v, bytes)
            .into_iter()
            .find(|(_, r, _)| r.command() == franka_fci::Command::StopMove)
            .expect("a StopMove")
    };
    let (id, _, ours) = stop_of(&bridged);
    let (_, theirs, _) = stop_of(&official);
    assert_eq!(theirs.encode(v, id).unwrap(), ours);
}
