//! MVNX: a file written from the documented layout reads back into the same recording, the
//! PyPI `mvnx` parser reads the same file alike, and bad files say what and where.

use std::process::Command;

use human_tracker::mvnx::{self, MvnxError};
use human_tracker::{import_bvh, Bvh, ImportOptions, Segment, SuitRecording};

fn shipped() -> SuitRecording {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let bvh = Bvh::from_file(format!("{root}/data/humans/test_mocapbank.bvh")).unwrap();
    import_bvh(&bvh, "test_mocapbank.bvh", &ImportOptions::default())
        .unwrap()
        .0
}

/// The error of a read that must fail (without printing a whole recording if it did not).
fn refused(r: Result<SuitRecording, MvnxError>) -> MvnxError {
    match r {
        Ok(rec) => panic!("accepted: {} frames", rec.frames.len()),
        Err(e) => e,
    }
}

#[test]
fn an_mvnx_file_round_trips() {
    let rec = shipped();
    let text = mvnx::write_string(&rec);
    let back = mvnx::read_str(&text, "written.mvnx").unwrap();
    assert_eq!(back.rate_hz, rec.rate_hz);
    assert_eq!(back.frames.len(), rec.frames.len());
    for (a, b) in rec.frames.iter().zip(&back.frames) {
        // MVNX writes whole milliseconds
        assert!(
            (a.time_s - b.time_s).abs() <= 5e-4,
            "{} vs {}",
            a.time_s,
            b.time_s
        );
        for i in 0..17 {
            assert!(a.orientations[i].angle_to(&b.orientations[i]) < 1e-12);
            assert_eq!(a.positions[i], b.positions[i]);
        }
    }
    // the geometry of the identity frame: every origin, and every chain capsule
    for s in Segment::EVERY {
        let (a, b) = (rec.body.segment(s), back.body.segment(s));
        assert!(
            (a.origin_in_parent - b.origin_in_parent).norm() < 1e-12,
            "{s:?} origin"
        );
    }
    for s in [
        human_tracker::Segment::RightUpperArm,
        human_tracker::Segment::LeftLowerLeg,
        human_tracker::Segment::T8,
    ] {
        assert!((rec.body.segment(s).b - back.body.segment(s).b).norm() < 1e-12);
    }
    // the height from the legs' length, as the body table has it
    assert!((back.body.height - rec.body.height).abs() < 0.1 * rec.body.height);
    // raw channels, from the sensors' lists back into segment axes
    let (ra, rb) = (rec.raw.as_ref().unwrap(), back.raw.as_ref().unwrap());
    for k in [0, 100, 454] {
        for i in 0..17 {
            assert!((ra[k][i].acc - rb[k][i].acc).norm() < 1e-9);
            assert!((ra[k][i].gyro - rb[k][i].gyro).norm() < 1e-9);
            assert!((ra[k][i].mag - rb[k][i].mag).norm() < 1e-12);
        }
    }
}

#[test]
fn bad_mvnx_files_name_what_and_where() {
    let rec = shipped();
    let text = mvnx::write_string(&rec);
    // a NaN in one frame's orientations
    let bad = text.replacen(
        "<frame time=\"33\" index=\"1\"",
        "<frame time=\"33\" index=\"1\" x=\"\"",
        1,
    );
    let at = bad.find("index=\"1\" x=\"\"").unwrap();
    let o = bad[at..].find("<orientation>").unwrap() + at + "<orientation>".len();
    let mut bad = bad.clone();
    bad.replace_range(o..o + 1, "nan ");
    let e = mvnx::read_str(&bad, "nan.mvnx").unwrap_err();
    assert!(
        matches!(&e, MvnxError::Frame { frame, field, .. } if frame == "1" && field == "orientation"),
        "{e}"
    );
    // a non-unit quaternion
    let o = text.find("index=\"2\"").unwrap();
    let o = text[o..].find("<orientation>").unwrap() + o + "<orientation>".len();
    let mut bad = text.clone();
    bad.insert(o, '2');
    let e = mvnx::read_str(&bad, "norm.mvnx").unwrap_err();
    assert!(e.to_string().contains("not a unit quaternion"), "{e}");
    assert!(e.to_string().contains("frame 2"), "{e}");
    // a list with a value missing
    let p = text.find("index=\"3\"").unwrap();
    let p = text[p..].find("</position>").unwrap() + p;
    let mut bad = text.clone();
    let cut = bad[..p].rfind(' ').unwrap();
    bad.replace_range(cut..p, "");
    let e = mvnx::read_str(&bad, "short.mvnx").unwrap_err();
    assert!(e.to_string().contains("68 values, expected 69"), "{e}");
    // a segment missing
    let bad = text.replace("label=\"LeftForeArm\"", "label=\"LeftLowerArm\"");
    let e = mvnx::read_str(&bad, "seg.mvnx").unwrap_err();
    assert!(
        matches!(&e, MvnxError::Segments { missing, .. } if missing == &vec!["LeftForeArm"]),
        "{e}"
    );
    // truncated XML
    let e = refused(mvnx::read_str(&text[..text.len() / 2], "cut.mvnx"));
    let message = twin_types::Chain(&e).to_string();
    assert!(message.contains("truncated?"), "{message}");
    // not MVNX at all
    let e = refused(mvnx::read_str("<svg></svg>", "pic.mvnx"));
    assert!(e.to_string().contains("pic.mvnx: no <mvnx>"), "{e}");
}

#[test]
fn the_python_mvnx_package_reads_the_same_file() {
    let Some(python) = twin_tests::python_or_skip("`mvnx`") else {
        return;
    };
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let rec = shipped();
    let path = std::env::temp_dir().join(format!("suit-py-{}.mvnx", std::process::id()));
    mvnx::write_file(&rec, &path).unwrap();
    let back = mvnx::read_file(&path).unwrap();
    let out = Command::new(&python)
        .arg(format!("{root}/examples/python/read_mvnx.py"))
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
    assert_eq!(v["frame_rate"].as_f64().unwrap(), rec.rate_hz);
    assert_eq!(v["segment_count"], 23);
    assert_eq!(v["frames"], 455);
    let sensors: Vec<&str> = Segment::EVERY.iter().map(|s| s.mvn_name()).collect();
    assert_eq!(v["sensors"], serde_json::json!(sensors));
    assert_eq!(v["segments"].as_array().unwrap().len(), 23);
    // MVN's segment order: RightUpperArm is its 9th segment
    assert_eq!(v["segments"][8], "RightUpperArm");
    // the values written, digit for digit (the twin's reader normalises them: within 1e-15)
    let q = &rec.frames[100].orientations[4];
    assert!(q.angle_to(&back.frames[100].orientations[4]) < 1e-12);
    let o = v["orientation"].as_array().unwrap();
    for (i, want) in [q.w, q.i, q.j, q.k].iter().enumerate() {
        assert_eq!(o[8 * 4 + i].as_f64().unwrap(), *want);
    }
    let p = &back.frames[100].positions[0];
    assert_eq!(v["position"][2].as_f64().unwrap(), p.z);
    assert_eq!(
        v["time_ms"][100].as_f64().unwrap(),
        (back.frames[100].time_s * 1000.0).round()
    );
}
