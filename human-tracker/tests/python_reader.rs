//! An outside reader: the Python `mcap` package (PyPI) reads a suit recording written here with
//! `examples/python/read_suit.py`, and finds the same frames, segments and poses. `.ci/run`
//! installs the package into a venv and names its interpreter in `TWIN_PYTHON`; without it the
//! test says it skipped.

use std::process::Command;

use human_tracker::{import_bvh, suit_file, Bvh, ImportOptions, Segment};

#[test]
fn the_python_mcap_package_reads_a_suit_recording() {
    let Some(python) = twin_tests::python_or_skip("`mcap`") else {
        return;
    };
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let bvh = Bvh::from_file(format!("{root}/data/humans/test_mocapbank.bvh")).unwrap();
    let (rec, _) = import_bvh(&bvh, "test_mocapbank.bvh", &ImportOptions::default()).unwrap();
    let path = std::env::temp_dir().join(format!("suit-py-{}.mcap", std::process::id()));
    suit_file::write_file(&rec, &path).unwrap();
    let out = Command::new(&python)
        .arg(format!("{root}/examples/python/read_suit.py"))
        .arg(&path)
        .arg("100")
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&path);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["frames"], 455);
    assert_eq!(v["imu_frames"], 455);
    assert_eq!(v["rate_hz"].as_f64().unwrap(), rec.rate_hz);
    let names: Vec<&str> = Segment::EVERY.iter().map(|s| s.mvn_name()).collect();
    assert_eq!(v["segments"], serde_json::json!(names));
    let q = &rec.frames[100].orientations[4];
    let py = &v["orientations"]["RightUpperArm"];
    for (i, want) in [q.w, q.i, q.j, q.k].iter().enumerate() {
        assert_eq!(py[i].as_f64().unwrap(), *want);
    }
    let p = &rec.frames[100].positions[0];
    assert_eq!(v["positions"]["Pelvis"][2].as_f64().unwrap(), p.z);
}
