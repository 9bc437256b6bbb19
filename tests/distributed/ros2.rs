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
        "{}/../data/scenarios/admittance-full.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let _run = spawn_silent(&[
        "run", &scenario, "--quiet", "--cycles", "30000", "--ros2", "7", "--listen", &ep,
    ]);
    let script = format!(
        "{}/../tests/python/ros2_subscriber.py",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = Command::new(python)
        .arg(script)
        .args([&ep, "7", "50"])
        .output()
        .unwrap();
    let stdout = succeeded(&o);
    let r: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(r["errors"], serde_json::json!([]), "{}", r["errors"]);
    for topic in ["joint_states", "wrench"] {
        assert!(r["counts"][topic].as_u64().unwrap() >= 50, "{topic}");
        // the attachment's sequence numbers count up by one per sample
        let seqs: Vec<i64> = serde_json::from_value(r["seqs"][topic].clone()).unwrap();
        assert!(
            seqs.windows(2).all(|w| w[1] == w[0] + 1),
            "{topic}: {seqs:?}"
        );
    }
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
