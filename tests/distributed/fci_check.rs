//! `twin check` on libfranka programs and on the project's own zenoh controller: the verdict
//! on a smooth stream and on a stalling link, and the margins of what it drove.

use super::fci::{floats, libfranka_python};
use super::*;

/// `twin check --out DIR -- PROGRAM...`, the rest its defaults, for a test to add to.
fn check(out: &Path, program: &[&str]) -> CheckArgs {
    parsed(&[&["--out", out.to_str().unwrap(), "--"][..], program].concat())
}

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/fci_joint_velocity.py")
}

/// `twin check --lockstep` on libfranka's own smooth joint velocity example: no reflex, no
/// cycle lost and every margin below its bound; the same program with a 30 ms stall on the
/// link every 0.5 s (decided by message id, as every fault): `communication_constraints_violation`
/// and a non-zero exit. Lockstep sets the program's timing aside, so both verdicts are the
/// stream's and the link's alone (the real-time stall is the test above).
#[test]
fn twin_check_passes_a_smooth_program_and_catches_a_stalling_link() {
    let Some(python) = libfranka_python() else {
        return;
    };
    let example = example();
    let ex = example.to_str().unwrap();
    let dir = tmp("check-smooth");
    // the program as a user gives it after `--`, `{host}` for the twin's FCI address
    let program = [python.as_str(), ex, "{host}", "1.0"];
    let smooth = CheckArgs {
        lockstep: true,
        ..check(&dir, &program)
    };
    let out = Command::new(TWIN).args(smooth.argv()).output().unwrap();
    let stdout = succeeded(&out);
    assert!(stdout.contains("No reflex"), "{stdout}");
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("check.json")).unwrap()).unwrap();
    assert_eq!(c["reflexes"], serde_json::json!([]));
    assert_eq!(c["lost_cycles"], 0);
    assert_eq!(c["success_rate"], 1.0);
    for bound in ["velocity", "acceleration", "jerk"] {
        let m = floats(&c["margins"][bound]);
        assert!(m.iter().all(|x| *x < 1.0), "{bound}: {m:?}");
        assert!(m[3] > 0.0, "{bound}: joint 4 moved");
    }
    // joint 4 peaks at 0.5 rad/s of its 2.175
    assert!((floats(&c["margins"]["velocity"])[3] - 0.5 / 2.175).abs() < 1e-3);
    assert!(floats(&c["margins"]["position"]).iter().all(|x| *x > 0.0));
    assert!(
        c["margins"]["cycles"].as_u64().unwrap() >= 1999,
        "a 2 s motion"
    );
    assert_eq!(
        c["rate_limiter"]["changed_cycles"], 0,
        "smooth: the limiter leaves it alone"
    );
    assert!(dir.join("check.md").exists());
    assert!(
        dir.join("margins").read_dir().unwrap().count() > 0,
        "the plots"
    );

    let dir = tmp("check-stall");
    let stalling = CheckArgs {
        lockstep: true,
        delay_ms: 30.0,
        delay_every_s: 0.5,
        ..check(&dir, &program)
    };
    let out = Command::new(TWIN).args(stalling.argv()).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "a reflex: exit 1");
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("check.json")).unwrap()).unwrap();
    let reflexes = c["reflexes"].as_array().unwrap();
    assert_eq!(reflexes.len(), 1, "{reflexes:?}");
    assert_eq!(reflexes[0]["error"], "communication_constraints_violation");
    assert!(reflexes[0]["t_s"].as_f64().unwrap() > 0.0);
    assert_eq!(
        c["lost_cycles"], 21,
        "the 21st cycle without a command stops the arm"
    );
}

/// `twin check --zenoh` checks the project's own controller the same way: it gets the twin's
/// endpoint, drives the arm, and the report has its stream's margins and verdict.
#[test]
fn twin_check_takes_a_zenoh_controller() {
    let _turn = real_time_turn();
    let dir = tmp("check-zenoh");
    // the program it checks is our controller, `{endpoint}` replaced by the twin's
    let ctl: Vec<String> = controller(connect_to("{endpoint}"))
        .argv()
        .into_iter()
        .map(|a| a.into_string().unwrap())
        .collect();
    let program: Vec<&str> = std::iter::once(TWIN)
        .chain(ctl.iter().map(String::as_str))
        .collect();
    let args = CheckArgs {
        zenoh: true,
        duration_s: Some(4.0),
        ..check(&dir, &program)
    };
    let out = Command::new(TWIN).args(args.argv()).output().unwrap();
    // a reflex is a verdict (exit 1), not a failure of the check (exit 2)
    assert!(
        matches!(out.status.code(), Some(0 | 1)),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("check.json")).unwrap()).unwrap();
    // a debug build of the controller in real time may lose enough cycles in a row to be
    // stopped early (see docs/fci.md): what it drove is measured either way
    let cycles = c["margins"]["cycles"].as_u64().unwrap();
    assert!(
        cycles > 100,
        "the controller drove the arm: {cycles} cycles"
    );
    assert_eq!(
        c["twin"]["fci"],
        serde_json::Value::Null,
        "no FCI server for a zenoh check"
    );
    let reflexes = c["reflexes"].as_array().unwrap();
    assert_eq!(reflexes.is_empty(), out.status.code() == Some(0));
    assert!(reflexes
        .iter()
        .all(|r| r["error"].as_str().is_some_and(|e| !e.is_empty())));
    let v = floats(&c["margins"]["velocity"]);
    assert!(
        v[0] > 0.0 && v.iter().all(|x| x.is_finite()),
        "joint 1 moves in plane-nsbm: {v:?}"
    );
}

/// `twin check --lockstep` on a torque program (the shipped joint impedance example, libfranka
/// 0.21's torque loop): no reflex, and the margins have the torque rows: every joint's sensed
/// torque within its range, the command's rate within the robot's 1000 N m/s, joint 4's swing
/// among them.
#[test]
fn twin_check_measures_a_torque_programs_torques() {
    let Some(python) = libfranka_python() else {
        return;
    };
    let example =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/fci_joint_impedance.py");
    let dir = tmp("check-torque");
    let program = [python.as_str(), example.to_str().unwrap(), "{host}", "1.0"];
    let args = CheckArgs {
        lockstep: true,
        ..check(&dir, &program)
    };
    let out = Command::new(TWIN).args(args.argv()).output().unwrap();
    let stdout = succeeded(&out);
    assert!(stdout.contains("No reflex"), "{stdout}");
    assert!(stdout.contains("torque rate"), "{stdout}");
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("check.json")).unwrap()).unwrap();
    let t = &c["margins"]["torque"];
    assert!(
        t["cycles"].as_u64().unwrap() >= 999,
        "a 1 s torque motion: {t}"
    );
    let torque = floats(&t["torque"]);
    let rate = floats(&t["rate"]);
    assert!(torque.iter().all(|x| *x > 0.0 && *x < 1.0), "{torque:?}");
    // the arm's weight: some 5 N m of its 87 on joint 2 in the folded start pose, over 2 N m
    // of 12 on joint 6
    assert!(torque[1] > 0.03 && torque[5] > 0.15, "{torque:?}");
    assert!(rate.iter().all(|x| *x < 1.0), "{rate:?}");
    assert!(rate[3] > 0.0, "joint 4 swings: {rate:?}");
}
