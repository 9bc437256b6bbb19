//! The live view and the official Foxglove WebSocket client library: npm's
//! `@foxglove/ws-protocol` (`FoxgloveClient`, over the `ws` package) with its own subprotocol,
//! the original `foxglove.websocket.v1` that the viewers built on it (Lichtblick among them)
//! offer, against a lockstep run served live (`tests/js/foxglove_client.js`). Beside the Python
//! client of foxglove.rs, which offers the SDK's `foxglove.sdk.v1`.

use super::*;

/// The npm packages the client needs, as `.ci/run` installs them.
const PACKAGES: [&str; 5] = [
    "@foxglove/ws-protocol",
    "ws",
    "@foxglove/rosmsg",
    "@foxglove/rosmsg2-serialization",
    "protobufjs",
];

/// `node` and the `node_modules` holding [`PACKAGES`] (`TWIN_NODE_MODULES`), or `None` after
/// saying SKIPPED and why.
fn node_or_skip() -> Option<(String, PathBuf)> {
    let why = "(.ci/run installs node and npm from Debian, and the packages from npm into target/ci-node)";
    let Ok(modules) = std::env::var("TWIN_NODE_MODULES") else {
        reference_missing(&format!("TWIN_NODE_MODULES is not set {why}"));
        return None;
    };
    let modules = PathBuf::from(modules);
    if let Some(p) = PACKAGES
        .iter()
        .find(|p| !modules.join(p).join("package.json").is_file())
    {
        reference_missing(&format!("{p} is not in {} {why}", modules.display()));
        return None;
    }
    let node = std::env::var("TWIN_NODE").unwrap_or_else(|_| "node".into());
    match Command::new(&node).arg("--version").output() {
        Ok(o) if o.status.success() => Some((node, modules)),
        _ => {
            reference_missing(&format!("`{node} --version` did not run {why}"));
            None
        }
    }
}

#[test]
fn the_official_foxglove_client_library_subscribes_with_the_original_subprotocol() {
    let Some((node, modules)) = node_or_skip() else {
        return;
    };
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    // the default run (the person beside the arm) in lockstep, long enough for the client to
    // join and read: it is killed when the test ends
    let run = RunArgs {
        quiet: true,
        lockstep: true,
        cycles: Some(2_000_000),
        foxglove: Some(addr.clone()),
        ..defaults()
    };
    let _run = spawn_silent(run.argv());
    let script = format!(
        "{}/../../tests/js/foxglove_client.js",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = Command::new(node)
        .arg(script)
        .arg(format!("ws://{addr}"))
        .env("NODE_PATH", &modules)
        .output()
        .unwrap();
    let stdout = succeeded(&o);
    let r: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(r["subprotocol"], "foxglove.websocket.v1", "{r}");
    assert_eq!(r["errors"], serde_json::json!([]), "{r}");
    assert_eq!(r["server_name"], "panda-twin");
    let advertised: Vec<String> = serde_json::from_value(r["advertised"].clone()).unwrap();
    for topic in [
        "/tf",
        "/scene",
        "/ee_path",
        "/robot_description",
        "/twin/robot/state",
        "/twin/robot/command",
        "/twin/controller/diagnostics",
        "/twin/human/capsules/person1",
    ] {
        assert!(
            advertised.iter().any(|t| t == topic),
            "{topic}: {advertised:?}"
        );
    }
    assert_eq!(r["schemas"]["/scene"], "foxglove.SceneUpdate");
    assert_eq!(
        r["schemas"]["/twin/robot/state"],
        "twin_msgs/msg/RobotState"
    );
    for topic in ["/tf", "/scene", "/twin/robot/state"] {
        assert!(r["counts"][topic].as_u64().unwrap() >= 5, "{topic}: {r}");
    }
    assert_eq!(
        r["scene_entities"],
        serde_json::json!(["arm", "closest/person1", "obstacles", "person/person1"])
    );
    let names: Vec<String> = serde_json::from_value(r["state_names"].clone()).unwrap();
    assert_eq!(names.len(), 7);
    assert_eq!(names[6], "panda_joint7");
    let q: Vec<f64> = serde_json::from_value(r["state_positions"].clone()).unwrap();
    assert_eq!(q.len(), 7);
    assert!(q.iter().all(|x| x.is_finite() && x.abs() < 3.1), "{q:?}");
    assert!(r["state_seq"].as_u64().unwrap() > 0);
    assert_eq!(r["tf_children"][7], "panda_link8");
}
