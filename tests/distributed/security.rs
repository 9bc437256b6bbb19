//! TLS and access control between hosts, under the lab's configurations that
//! `scripts/make-lab-certs.sh` makes from `data/zenoh/`: zenoh itself (the router's access
//! control, not the controller-id check) drops a command put by anyone but the controller's
//! certificate and a state put by anyone but the twin's; a node without a certificate from the
//! lab's CA cannot join; and the split run works under it, moving as the run in one process.
//! Real sessions over real TLS on loopback, each its own zenoh instance.

use std::sync::{Arc, Mutex};

use twin_bus::zenoh::{self, Config};

use super::*;

/// The lab's certificates and configs in a fresh folder, the router on a free port.
fn lab(name: &str, port: u16) -> PathBuf {
    let dir = tmp(&format!("lab-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    let script = format!(
        "{}/../../scripts/make-lab-certs.sh",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = Command::new("bash")
        .arg(script)
        .arg(&dir)
        .args(["--router", &format!("127.0.0.1:{port}")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir
}

fn free_port() -> u16 {
    let ep = free_loopback_endpoint().unwrap();
    ep.rsplit(':').next().unwrap().parse().unwrap()
}

fn config(path: &Path) -> Config {
    Config::from_file(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `node`'s session, failing at once instead of retrying when the router refuses it.
fn open_now(mut cfg: Config) -> zenoh::Result<Session> {
    cfg.insert_json5("connect/timeout_ms", "0").unwrap();
    zenoh::open(cfg).wait()
}

/// What a subscriber of the whole prefix received: (key, payload).
type Seen = Arc<Mutex<Vec<(String, String)>>>;

/// Puts `key` from `who`'s session and then a marker on a key every node may put on, over the
/// same link, until the marker reaches `seen`: a put that was let through arrived before its
/// marker, so whether it did is what the router decided, not a race.
fn put_through_router(session: &Session, who: &str, key: &str, seen: &Seen) -> bool {
    for round in 0..200 {
        let body = format!("{who} on {key} #{round}");
        session.put(key, body.clone()).wait().unwrap();
        let marker = format!("twin/test/marker/{who}");
        session.put(&marker, body.clone()).wait().unwrap();
        let until = Instant::now() + Duration::from_millis(50);
        while Instant::now() < until {
            let s = seen.lock().unwrap();
            if s.iter().any(|(k, b)| *k == marker && *b == body) {
                return s.iter().any(|(k, b)| k == key && *b == body);
            }
            drop(s);
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    panic!("{who}'s marker never arrived through the router");
}

#[test]
fn only_the_controller_may_command_and_only_the_twin_may_report() {
    let port = free_port();
    let pki = lab("acl", port);
    let _router = zenoh::open(config(&pki.join("router.json5")))
        .wait()
        .expect("the router opens");
    let recorder = zenoh::open(config(&pki.join("recorder.json5")))
        .wait()
        .expect("the recorder joins");
    let seen: Seen = Arc::default();
    let sink = seen.clone();
    let _sub = recorder
        .declare_subscriber("twin/**")
        .callback(move |s| {
            let body = s.payload().try_to_string().unwrap_or_default().to_string();
            sink.lock().unwrap().push((s.key_expr().to_string(), body));
        })
        .wait()
        .unwrap();
    let command = "twin/robot/command";
    let torque = "twin/robot/command/torque";
    let state = "twin/robot/state";
    let torques = "twin/robot/torques";
    for (who, key, allowed) in [
        ("controller", command, true),
        ("human-tracker", command, false),
        ("operator", command, false),
        ("controller", torque, true),
        ("operator", torque, false),
        ("twin", state, true),
        ("controller", state, false),
        ("viz", state, false),
        ("twin", torques, true),
        ("operator", torques, false),
    ] {
        let s = zenoh::open(config(&pki.join(format!("{who}.json5"))))
            .wait()
            .unwrap_or_else(|e| panic!("{who} joins: {e}"));
        let through = put_through_router(&s, who, key, &seen);
        println!(
            "{who} on {key}: {}",
            if through { "delivered" } else { "dropped" }
        );
        assert_eq!(through, allowed, "{who} putting on {key}");
        s.close().wait().unwrap();
    }
    // everyone may put elsewhere: the human tracker's capsules went through
    let s = zenoh::open(config(&pki.join("human-tracker.json5")))
        .wait()
        .unwrap();
    assert!(put_through_router(
        &s,
        "human-tracker",
        "twin/human/capsules/p1",
        &seen
    ));
}

#[test]
fn a_node_without_a_certificate_from_the_lab_cannot_join() {
    let port = free_port();
    let pki = lab("join", port);
    let _router = zenoh::open(config(&pki.join("router.json5")))
        .wait()
        .expect("the router opens");
    // the lab's own node joins
    let ok = open_now(config(&pki.join("controller.json5"))).expect("a lab node joins");
    assert!(ok.info().routers_zid().wait().next().is_some());
    ok.close().wait().unwrap();

    // a certificate of the right name from another CA
    let other = lab("other-ca", port);
    let foreign = open_now(config(&other.join("controller.json5")));
    assert!(foreign.is_err(), "a certificate from another CA joined");

    // TLS without a client certificate
    let text = std::fs::read_to_string(pki.join("controller.json5")).unwrap();
    let anonymous: String = text
        .lines()
        .filter(|l| !l.contains("connect_certificate") && !l.contains("connect_private_key"))
        .map(|l| l.replace("enable_mtls: true", "enable_mtls: false"))
        .collect::<Vec<_>>()
        .join("\n");
    let path = pki.join("anonymous.json5");
    std::fs::write(&path, anonymous).unwrap();
    assert!(
        open_now(config(&path)).is_err(),
        "a node without a certificate joined"
    );

    // and plain TCP to the TLS port
    let mut tcp = Config::default();
    tcp.insert_json5("mode", "\"client\"").unwrap();
    tcp.insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .unwrap();
    tcp.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    assert!(open_now(tcp).is_err(), "a plain TCP client joined");
}

#[test]
fn the_split_run_works_under_the_lab_configuration_and_moves_as_in_one_process() {
    let port = free_port();
    let pki = lab("split", port);
    let shared = RunArgs {
        lockstep: true,
        cycles: Some(1500),
        ..defaults()
    };
    let secured = RunArgs {
        split: true,
        zenoh_config_dir: Some(pki),
        ..shared.clone()
    };
    let secured = twin_report("lab-split.json", secured);
    let shared = twin_report("lab-shared.json", shared);
    assert_eq!(secured.setting, Setting::Split);
    assert!(
        secured.robot_errors.is_empty(),
        "{:?}",
        secured.robot_errors
    );
    assert_eq!(secured.missed_cycles, 0);
    assert_same_motion(&secured, &shared);
}
