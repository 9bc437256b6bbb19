//! `twin plot` through the binary on each of its inputs: a run report, a recording and a
//! `twin compare` output, as PNG (checked by its header) and SVG (by its text); bad input
//! named in the error.

use super::*;

fn twin(args: impl IntoIterator<Item = impl AsRef<OsStr>>) -> std::process::Output {
    Command::new(TWIN).args(args).output().unwrap()
}

/// `twin plot INPUT --out DIR`.
fn plot(input: &Path, out: &Path) -> std::process::Output {
    let plot = PlotArgs {
        input: input.into(),
        out: out.into(),
    };
    twin(plot.argv())
}

fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

fn scenario(name: &str) -> String {
    format!("{}/../../data/scenarios/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn a_report_a_recording_and_a_comparison_are_drawn() {
    let report = tmp("plot-report.json");
    let mcap = tmp("plot-run.mcap");
    let run = RunArgs {
        quiet: true,
        report: Some(report.clone()),
        record: Some(mcap.clone()),
        ..lockstep_run(&scenario("plane-ogpm.toml"))
    };
    let o = twin(run.argv());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    for (input, dir) in [(&report, "plots-report"), (&mcap, "plots-mcap")] {
        let out = tmp(dir);
        let o = plot(input, &out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(png_size(&out.join("joints.png")), (1600, 2000));
        assert_eq!(png_size(&out.join("overview.png")), (1400, 1200));
        let svg = std::fs::read_to_string(out.join("joints.svg")).unwrap();
        // every joint's four panels, captioned, with their bounds dashed
        for j in 1..=7 {
            for d in ["q", "dq", "ddq", "dddq"] {
                assert!(svg.contains(&format!("\n{d}{j} (rad")), "{d}{j}");
            }
        }
        // a series in each of the 28 panels
        assert!(svg.matches("<polyline").count() >= 28);
        let overview = std::fs::read_to_string(out.join("overview.svg")).unwrap();
        assert!(overview.contains("null-space activation s"));
        assert!(overview.contains("OGPM gain k"));
    }

    let cmp = tmp("plot-compare");
    let compare = CompareArgs {
        cycles: Some(1500),
        methods: "none,ogpm,nsbm".into(),
        quiet: true,
        out: cmp.clone(),
        ..defaults()
    };
    let o = twin(compare.argv());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = tmp("plots-compare");
    let o = plot(&cmp.join("compare.json"), &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(png_size(&out.join("compare.png")), (1500, 900));
    let svg = std::fs::read_to_string(out.join("compare.svg")).unwrap();
    assert!(svg.contains("\nminimum robot-human distance (cm)\n"));
    // each method named over its bar with its figure
    for method in ["none", "ogpm", "nsbm"] {
        assert!(svg.contains(&format!("\n{method} ")), "{method}");
    }
}

#[test]
fn input_that_is_neither_a_report_nor_a_recording_is_named() {
    let bad = tmp("not-a-report.json");
    std::fs::write(&bad, "{\"hello\": 1}").unwrap();
    let o = plot(&bad, &tmp("nothing"));
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not-a-report.json"), "{err}");
    assert!(err.contains("not a run report nor a compare.json"), "{err}");
}

/// `twin compare-guiding` on a fresh checkout: the table, its JSON and a chart per path.
#[test]
fn compare_guiding_writes_its_table_and_charts() {
    let dir = tmp("compare-guiding");
    // no scenarios: its default three
    let guiding = CompareGuidingArgs {
        scenarios: vec![],
        out: dir.clone(),
        quiet: true,
        no_null_space: true,
    };
    let o = twin(guiding.argv());
    let stdout = succeeded(&o);
    assert!(
        stdout.contains("| guide-triangle-xy | translational admittance |"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("compare-guiding.json")).unwrap())
            .unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 12, "three paths, four controllers");
    for key in [
        "scenario",
        "controller",
        "mean_force_n",
        "mean_speed_m_s",
        "mean_plane_distance_m",
        "mean_roll_error_deg",
        "mean_pitch_error_deg",
        "mean_yaw_error_deg",
        "lap_time_s",
    ] {
        assert!(rows[0].get(key).is_some(), "{key}");
    }
    // every controller ran, the torque-interface ones too
    for c in [
        "translational_admittance",
        "full_admittance",
        "translational_impedance",
        "helping",
    ] {
        let run: Vec<_> = rows.iter().filter(|r| r["controller"] == c).collect();
        assert_eq!(run.len(), 3, "{c}");
        assert!(
            run.iter().all(|r| r["mean_force_n"].as_f64().is_some()),
            "{c}"
        );
        assert!(run.iter().all(|r| r["limit_violations"] == 0), "{c}");
        // the torque schemes also ran as the thesis wrote them (no posture term, no guards),
        // over some seconds at least before any reflex, the others did not
        let torque = c == "translational_impedance" || c == "helping";
        for r in &run {
            let x = &r["thesis_terms"];
            assert_eq!(x.is_object(), torque, "{c}: {r}");
            if torque {
                assert!(x["measured_s"].as_f64().unwrap() > 2.0, "{c}: {x}");
                assert!(x["mean_force_n"].as_f64().is_some(), "{c}: {x}");
            }
        }
    }
    // the order by mean force of each path, with the torque schemes' terms and without
    for stem in ["guide-triangle-xy", "guide-circle-xy", "guide-circle-yz"] {
        assert!(
            stdout.contains(&format!("{stem}, by mean force: "))
                && stdout.contains("(the torque schemes without)"),
            "{stdout}"
        );
    }
    for stem in ["guide-triangle-xy", "guide-circle-xy", "guide-circle-yz"] {
        for ext in ["png", "svg"] {
            let f = dir.join(format!("{stem}.{ext}"));
            assert!(
                std::fs::metadata(&f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
    }
    assert!(dir.join("compare-guiding.md").exists());
}

/// `twin expected-motion` on the shipped full-impedance twist, in the tool's frame: the table,
/// its JSON (the promise and the measurement at 100 Hz: every cycle made 10 MB for 27 s) and
/// the chart.
#[test]
fn expected_motion_writes_the_promise_beside_the_measurement() {
    let dir = tmp("expected-motion");
    let args = ExpectedMotionArgs {
        scenario: scenario("twist-z-impedance.toml").into(),
        out: dir.clone(),
        frame: FrameArg::Tool,
        series_every: twin_lab::expected::SERIES_EVERY,
        quiet: true,
    };
    let stdout = succeeded(&twin(args.argv()));
    assert!(stdout.contains("| rz (rad/s) |"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected-motion.json")).unwrap())
            .unwrap();
    assert_eq!(v["frame"], "tool");
    let n = v["t"].as_array().unwrap().len();
    assert_eq!(n, 250, "2.5 s at 100 Hz");
    assert_eq!(v["series_period_s"], 0.01);
    let dt = v["t"][1].as_f64().unwrap() - v["t"][0].as_f64().unwrap();
    assert!((dt - 0.01).abs() < 1e-9, "{dt}");
    for key in ["wrench", "expected", "measured"] {
        assert_eq!(v[key].as_array().unwrap().len(), n, "{key}");
    }
    // the twist is about the tool's z: the promise turns about it only (to the little the
    // tool itself turns)
    let rz = v["axes"][5]["peak_expected"].as_f64().unwrap();
    assert!(rz > 0.15, "{rz}");
    for axis in [3, 4] {
        let other = v["axes"][axis]["peak_expected"].as_f64().unwrap();
        assert!(other < 1e-3 * rz, "axis {axis}: {other}");
    }
    let png = dir.join("expected-motion.png");
    assert_eq!(png_size(&png), (1560, 1860));
    assert!(std::fs::read_to_string(dir.join("expected-motion.svg"))
        .unwrap()
        .contains("velocity rz (rad/s)"));
    // a scenario that is not there is named
    let missing = ExpectedMotionArgs {
        scenario: dir.join("nowhere.toml"),
        ..args
    };
    let o = twin(missing.argv());
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("nowhere.toml"), "{stderr}");
}
