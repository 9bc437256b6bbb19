//! The ROS 2 bridge as a ROS 2 node on rmw_zenoh would meet it: a Python subscriber with
//! only `eclipse-zenoh` and `rosbags` checks the keys, the type hashes against rosbags' own,
//! the CDR bytes against rosbags' serialisation, the attachment and the liveliness graph.

use super::*;

#[test]
fn joint_states_and_wrench_reach_a_ros2_subscriber_on_rmw_zenohs_layout() {
    let Some(python) = python_or_skip("`eclipse-zenoh` and `rosbags`") else {
        return;
    };
    let _turn = real_time_turn();
    let ep = free_loopback_endpoint().unwrap();
    let scenario = format!(
        "{}/../../data/scenarios/admittance-full.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    // a run that ends by itself, so that it says what its bridge dropped
    let run = RunArgs {
        file: Some(scenario.into()),
        quiet: true,
        cycles: Some(8000),
        ros2: Some(7),
        listen: vec![ep.clone()],
        ..defaults()
    };
    let mut run = Command::new(TWIN)
        .args(run.argv())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let script = format!(
        "{}/../../tests/python/ros2_subscriber.py",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = Command::new(python)
        .arg(script)
        .args([&ep, "7", "50"])
        .output()
        .unwrap();
    let status = run.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(run.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{err}");
    // the bridge's own count of what its full queue dropped (it says nothing when none)
    let dropped: u64 = err
        .lines()
        .find_map(|l| l.strip_prefix("the ROS 2 bridge dropped "))
        .and_then(|l| l.split_whitespace().next()?.parse().ok())
        .unwrap_or(0);
    let stdout = succeeded(&o);
    let r: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(r["errors"], serde_json::json!([]), "{}", r["errors"]);
    let mut missed = 0;
    for topic in ["joint_states", "wrench"] {
        assert!(r["counts"][topic].as_u64().unwrap() >= 50, "{topic}");
        // the attachment's sequence numbers count every sample the bridge took, one it dropped
        // too: a gap is a drop, and zenoh itself (blocking, reliable) loses nothing once the
        // subscriber's routes have settled (the script's first 0.2 s are not counted)
        let seqs: Vec<i64> = serde_json::from_value(r["seqs"][topic].clone()).unwrap();
        assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{topic}: {seqs:?}");
        missed += seqs
            .windows(2)
            .map(|w| (w[1] - w[0] - 1) as u64)
            .sum::<u64>();
    }
    println!(
        "the subscriber missed {missed} samples, the bridge reports {dropped} dropped; every gap, \
         the settling window's too: {}",
        r["gaps"]
    );
    assert!(
        missed <= dropped,
        "missed {missed}, the bridge dropped {dropped}: {err}"
    );
    let js = &r["first"]["joint_states"];
    let names: Vec<String> = serde_json::from_value(js["names"].clone()).unwrap();
    assert_eq!(names, twin_protocol::JOINT_NAMES);
    assert_eq!(js["frame_id"], "panda_link0");
    assert_eq!(r["first"]["wrench"]["frame_id"], "ft_sensor");
    assert_ne!(
        js["gid"], r["first"]["wrench"]["gid"],
        "a GID per publisher"
    );
    // the graph: the node and a publisher per topic, with type and hash
    let tokens: Vec<String> = serde_json::from_value(r["tokens"].clone()).unwrap();
    assert!(
        tokens.iter().any(|t| t.contains("/NN/%/%/panda_twin")),
        "{tokens:?}"
    );
    for (topic, ty) in bridges::ros2::TOPICS {
        let hash = bridges::ros2::type_hash(ty).unwrap();
        let dds = bridges::ros2::dds_type_name(ty);
        assert!(
            tokens
                .iter()
                .any(|t| t.contains("/MP/") && t.contains(&format!("%{topic}/{dds}/{hash}/"))),
            "{topic}: {tokens:?}"
        );
    }
}
