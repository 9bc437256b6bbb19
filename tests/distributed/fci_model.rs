//! libfranka 0.9's model on the twin: `Robot::loadModel()` asks for a model library
//! (`LoadModelLibrary`, robot server version 5), and `twin sim --fci` answers with its own
//! (crate `twin-fci-models`, built with the twin and carried in its binary) whose functions are
//! twin-model's.
//! The official libfranka 0.9.2 (panda-python 1.1.1's) loads it, and every pose, Jacobian,
//! mass matrix, Coriolis and gravity vector it computes is twin-model's to 1e-9; the pose of
//! the end effector is the state's `O_T_EE`. Told to serve a library file that is missing, the
//! twin refuses the request with a log line naming it.

use super::*;
use franka_fci::service::{Architecture, System};
use franka_fci::{Request, Status, Version};
use nalgebra::{Matrix3, Matrix4, Translation3, Vector3};
use twin_fci_server::{model_library, FciClient};
use twin_model::{Dynamics, Kinematics, Link, Load, Matrix6x7, Panda, Pose, FRANKA_GRAVITY};

/// The interpreter of CI's venv when it has panda-python (libfranka 0.9.2), or `None` after
/// saying SKIPPED and why.
fn panda_py_python() -> Option<String> {
    let python = python_or_skip("panda-python")?;
    let ok = Command::new(&python)
        .args(["-c", "import panda_py.libfranka"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        reference_missing(&format!(
            "{python} has no panda-python (.ci/run installs it)"
        ));
        return None;
    }
    Some(python)
}

/// `twin sim --fci HOST --lockstep` on a free loopback address, its standard error into
/// `log`, `env` set for it; returns the process and the FCI address once the twin streams.
fn fci_sim(name: &str, env: &[(&str, &OsStr)]) -> (Proc, std::net::SocketAddr, PathBuf) {
    fci_sim_of(Path::new(TWIN), name, env)
}

/// [`fci_sim`] of the twin binary `exe`.
fn fci_sim_of(
    exe: &Path,
    name: &str,
    env: &[(&str, &OsStr)],
) -> (Proc, std::net::SocketAddr, PathBuf) {
    let fci = twin_fci_server::free_loopback_address().unwrap();
    let ep = free_loopback_endpoint().unwrap();
    let sim = SimArgs {
        fci: Some(fci),
        lockstep: true,
        ..real_time_sim(&ep, &tmp(&format!("{name}.json")))
    };
    let log = tmp(&format!("{name}.log"));
    let mut cmd = Command::new(exe);
    cmd.args(sim.argv())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut p = Proc(cmd.spawn().expect("twin binary"));
    let (_s, mut states) = observer(&ep);
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        match states.recv_timeout(Duration::from_millis(200)) {
            Received::Message(_) => break,
            Received::Invalid(e) => panic!("invalid robot state: {e}"),
            Received::Timeout => {}
        }
        if let Some(status) = p.0.try_wait().unwrap() {
            let log = std::fs::read_to_string(&log).unwrap_or_default();
            panic!("twin sim --fci ended before it streamed ({status}):\n{log}");
        }
        assert!(
            Instant::now() < until,
            "twin sim --fci did not stream in 60 s"
        );
    }
    (p, fci, log)
}

/// The architecture and system codes of this machine's libfranka (the target cargo built for).
fn this_target() -> Option<(u8, u8)> {
    match model_library::built_for() {
        (Some(a), Some(s)) => Some((a.code(), s.code())),
        _ => None,
    }
}

/// The Rust client asks as libfranka 0.9 does: the bytes are the library built with the twin
/// (embedded in it); a client of another architecture is refused; a twin told to serve a file
/// that is missing refuses and says where it looked.
#[test]
fn the_twin_serves_its_model_library_to_version_5_clients() {
    let Some((arch, system)) = this_target() else {
        println!("SKIPPED: libfranka has no model library for this target");
        return;
    };
    let t = Duration::from_secs(10);

    let (mut sim, fci, log) = fci_sim("fci-model-served", &[]);
    let mut c = FciClient::connect(fci, Version::V5, t).unwrap();
    let (status, bytes) = c
        .request(&Request::LoadModelLibrary {
            architecture: arch,
            system,
        })
        .unwrap();
    assert_eq!(status, Status::Success);
    assert!(
        bytes == model_library::EMBEDDED,
        "the library built with the twin"
    );
    let other = Architecture::ALL
        .into_iter()
        .find(|a| a.code() != arch)
        .unwrap();
    let (status, bytes) = c
        .request(&Request::LoadModelLibrary {
            architecture: other.code(),
            system,
        })
        .unwrap();
    assert_eq!((status, bytes.len()), (Status::Error, 0));
    drop(c);
    interrupt(&mut sim);
    let log = std::fs::read_to_string(log).unwrap();
    assert!(log.contains("serving the twin's model library"), "{log}");
    let asked = format!(
        "for {} {}",
        other.name(),
        System::from_code(system).unwrap().name()
    );
    assert!(log.contains(&asked), "{log}");

    let missing = tmp("no-such-model-library.so");
    let (mut sim, fci, log) = fci_sim(
        "fci-model-missing",
        &[(model_library::ENV, missing.as_os_str())],
    );
    let mut c = FciClient::connect(fci, Version::V5, t).unwrap();
    let (status, _) = c
        .request(&Request::LoadModelLibrary {
            architecture: arch,
            system,
        })
        .unwrap();
    assert_eq!(status, Status::Error);
    drop(c);
    interrupt(&mut sim);
    let log = std::fs::read_to_string(log).unwrap();
    assert!(
        log.contains("refused LoadModelLibrary") && log.contains(&missing.display().to_string()),
        "{log}"
    );
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn array<const N: usize>(v: &serde_json::Value) -> [f64; N] {
    floats(v).try_into().unwrap()
}

fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol,
            "{what}[{i}]: {x} vs {y} (tolerance {tol})"
        );
    }
}

fn pose_of(m: &Matrix4<f64>) -> Pose {
    Pose::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        nalgebra::Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned()),
    )
}

/// libfranka's frames in its enum's order, as the helper names them.
const FRAMES: [&str; 10] = [
    "kJoint1",
    "kJoint2",
    "kJoint3",
    "kJoint4",
    "kJoint5",
    "kJoint6",
    "kJoint7",
    "kFlange",
    "kEndEffector",
    "kStiffness",
];

/// twin-model's pose and zero Jacobian of each libfranka frame at q, for an end effector
/// `f_t_ee` and a stiffness frame `ee_t_k`: the joint frames and the flange are twin-model's
/// frames (their Jacobians the joints that move them: positional Jacobian of the frame's
/// origin over the joint axes); the end effector and K are twin-model's TCP (`Panda` with the
/// tool) and its Jacobian.
fn twin_model_frames(
    q: &[f64; 7],
    f_t_ee: &Matrix4<f64>,
    ee_t_k: &Matrix4<f64>,
) -> Vec<(Matrix4<f64>, Matrix6x7)> {
    let q = Vector7::from(*q);
    let kin = Panda::default().forward_kinematics(&q);
    let mut out = Vec::new();
    for link in &Link::ALL[1..] {
        let origin = kin.origin(*link);
        let mut j = Matrix6x7::zeros();
        j.fixed_rows_mut::<3>(0)
            .copy_from(&kin.point_jacobian_world(*link, &origin));
        for k in 1..=link.moving_joints() {
            j.fixed_view_mut::<3, 1>(3, k - 1)
                .copy_from(&kin.joint_axis(k));
        }
        out.push((kin.frame(*link).to_homogeneous(), j));
    }
    for tcp in [*f_t_ee, f_t_ee * ee_t_k] {
        let tool: Kinematics = Panda {
            end_effector: twin_model::EndEffector {
                tcp: pose_of(&tcp),
                ..twin_model::EndEffector::none()
            },
            ..Panda::default()
        }
        .forward_kinematics(&q);
        let pose = kin.frame(Link::Flange).to_homogeneous() * tcp;
        out.push((pose, tool.jacobian()));
    }
    out
}

/// The body Jacobian: both halves of the zero Jacobian expressed in the frame.
fn in_frame(pose: &Matrix4<f64>, j: &Matrix6x7) -> Matrix6x7 {
    let rt: Matrix3<f64> = pose.fixed_view::<3, 3>(0, 0).transpose();
    let mut b = *j;
    b.fixed_rows_mut::<3>(0)
        .copy_from(&(rt * j.fixed_rows::<3>(0)));
    b.fixed_rows_mut::<3>(3)
        .copy_from(&(rt * j.fixed_rows::<3>(3)));
    b
}

/// Every frame's pose, zero and body Jacobian libfranka computed (`got`) against twin-model's.
fn assert_frames(
    what: &str,
    got: &serde_json::Value,
    q: &[f64; 7],
    f_t_ee: &[f64; 16],
    ee_t_k: &[f64; 16],
) {
    let f_t_ee = Matrix4::from_column_slice(f_t_ee);
    let ee_t_k = Matrix4::from_column_slice(ee_t_k);
    for (name, (pose, j)) in FRAMES.iter().zip(twin_model_frames(q, &f_t_ee, &ee_t_k)) {
        assert_close(
            &format!("{what} pose({name})"),
            &floats(&got["pose"][name]),
            pose.as_slice(),
            1e-9,
        );
        assert_close(
            &format!("{what} zero_jacobian({name})"),
            &floats(&got["zero_jacobian"][name]),
            j.as_slice(),
            1e-9,
        );
        assert_close(
            &format!("{what} body_jacobian({name})"),
            &floats(&got["body_jacobian"][name]),
            in_frame(&pose, &j).as_slice(),
            1e-9,
        );
    }
}

/// Mass matrix, Coriolis and gravity libfranka computed (`got`) against twin-model's dynamics
/// with the load libfranka passed.
#[allow(clippy::too_many_arguments)]
fn assert_dynamics(
    what: &str,
    got: &serde_json::Value,
    q: &[f64; 7],
    dq: &[f64; 7],
    i_total: [f64; 9],
    m_total: f64,
    f_x_ctotal: [f64; 3],
    g_earth: &Vector3<f64>,
) {
    let (q, dq) = (Vector7::from(*q), Vector7::from(*dq));
    let d = Dynamics::panda()
        .with_load(Load::from_franka(m_total, f_x_ctotal, i_total))
        .unwrap();
    assert_close(
        &format!("{what} mass"),
        &floats(&got["mass"]),
        d.mass_matrix(&q).as_slice(),
        1e-9,
    );
    assert_close(
        &format!("{what} coriolis"),
        &floats(&got["coriolis"]),
        d.coriolis(&q, &dq).as_slice(),
        1e-9,
    );
    // libfranka's gravity takes no inertia: the load's mass and centre alone
    let d = Dynamics::panda()
        .with_load(Load::point_mass(m_total, f_x_ctotal.into()))
        .unwrap();
    assert_close(
        &format!("{what} gravity"),
        &floats(&got["gravity"]),
        d.gravity(&q, g_earth).as_slice(),
        1e-9,
    );
}

/// `cargo install` copies the twin's binary alone into `~/.cargo/bin`: a twin so installed
/// answered libfranka 0.9's `loadModel()` with an error until its user found and set
/// `TWIN_FCI_MODEL_LIBRARY` (the library was a file beside cargo's build). The library is now
/// in the binary's own bytes; the binary here runs from a directory of its own, nothing beside
/// it, as `cargo install` leaves it.
#[test]
fn libfranka_0_9_loads_the_twins_model_and_computes_twin_models_numbers() {
    let Some(python) = panda_py_python() else {
        return;
    };
    let installed = tmp("installed/bin");
    std::fs::create_dir_all(&installed).unwrap();
    let exe = installed.join("twin");
    // a link where the file system allows it: the same bytes, without copying the binary
    std::fs::hard_link(TWIN, &exe)
        .or_else(|_| std::fs::copy(TWIN, &exe).map(drop))
        .unwrap();
    assert_eq!(std::fs::read_dir(&installed).unwrap().count(), 1);
    let (mut sim, fci, log) = fci_sim_of(&exe, "fci-model-libfranka", &[]);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/fci_model.py");
    let out = Command::new(&python)
        .arg(script)
        .arg(fci.ip().to_string())
        .output()
        .unwrap();
    let stdout = succeeded(&out);
    let r: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("{e}: {stdout}"));
    interrupt(&mut sim);
    let log = std::fs::read_to_string(log).unwrap();
    assert!(r.get("error").is_none(), "{}\n{log}", r["error"]);
    assert!(
        log.contains("serving the twin's model library, built with this binary"),
        "{log}"
    );

    // at the twin's state, as a program calls the model with it
    let s = &r["state"];
    let (q, dq) = (array::<7>(&s["q"]), array::<7>(&s["dq"]));
    let (f_t_ee, ee_t_k) = (array::<16>(&s["F_T_EE"]), array::<16>(&s["EE_T_K"]));
    assert_close(
        "F_T_EE (set_ee: NE_T_EE, no hand)",
        &f_t_ee[12..15],
        &[0.0, 0.0, 0.1034],
        0.0,
    );
    let m_total = s["m_total"].as_f64().unwrap();
    assert_eq!(m_total, 0.8, "the load set, no end effector mass");
    let at = &r["at_state"];
    assert_close(
        "pose(kEndEffector) is the state's O_T_EE",
        &floats(&at["pose"]["kEndEffector"]),
        &floats(&s["O_T_EE"]),
        1e-9,
    );
    assert_frames("at the state:", at, &q, &f_t_ee, &ee_t_k);
    assert_dynamics(
        "at the state:",
        at,
        &q,
        &dq,
        array(&s["I_total"]),
        m_total,
        array(&s["F_x_Ctotal"]),
        &FRANKA_GRAVITY,
    );

    // at arguments of the program's own: another q, a velocity, another load, tilted gravity
    let a = &r["at_arguments"];
    let identity: [f64; 16] = Matrix4::<f64>::identity().as_slice().try_into().unwrap();
    assert_frames(
        "at arguments:",
        a,
        &array(&a["q"]),
        &array(&a["F_T_EE"]),
        &identity,
    );
    let c = floats(&a["coriolis"]);
    assert!(c.iter().any(|x| x.abs() > 1e-3), "a velocity: {c:?}");
    assert_dynamics(
        "at arguments:",
        a,
        &array(&a["q"]),
        &array(&a["dq"]),
        array(&a["I_total"]),
        a["m_total"].as_f64().unwrap(),
        array(&a["F_x_Ctotal"]),
        &Vector3::from(array::<3>(&a["g_earth"])),
    );
}
