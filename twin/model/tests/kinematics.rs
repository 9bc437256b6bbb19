//! Invariants of the Panda model: FK against the shipped URDF, Jacobians against finite
//! differences, null-space bases, and the facts about the thesis's start pose.

use nalgebra::{Rotation3, Translation3, Vector3};
use proptest::prelude::*;
use twin_model::*;

fn random_q() -> impl Strategy<Value = Vector7> {
    let l = JointLimits::panda();
    let ranges: Vec<_> = (0..7).map(|i| l.q_min[i]..l.q_max[i]).collect();
    ranges.prop_map(Vector7::from_iterator)
}

fn task_selection() -> impl Strategy<Value = TaskSelection> {
    (prop::array::uniform6(any::<bool>()), any::<bool>()).prop_filter_map(
        "empty task",
        |(rows, tool)| {
            let t = TaskSelection {
                rows,
                frame: if tool {
                    TaskFrame::Tool
                } else {
                    TaskFrame::Base
                },
            };
            (t.dim() > 0).then_some(t)
        },
    )
}

/// Orientation difference as a rotation vector, for finite differences of rotations.
fn rot_diff(a: &Pose, b: &Pose) -> Vector3<f64> {
    // vee of the skew part: exact to second order and, unlike acos, well conditioned near I
    let m = (a.rotation * b.rotation.inverse()).into_inner();
    Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) / 2.0
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn jacobian_columns_match_central_differences(q in random_q()) {
        let panda = Panda::with_end_effector(EndEffector {
            tcp: Pose::from_parts(Translation3::new(0.01, -0.02, 0.15), Rotation3::identity()),
            ..EndEffector::none()
        });
        let jac = panda.jacobian(&q);
        let h = 1e-6;
        for j in 0..7 {
            let mut qp = q; qp[j] += h;
            let mut qm = q; qm[j] -= h;
            let kp = panda.forward_kinematics(&qp);
            let km = panda.forward_kinematics(&qm);
            let dp = (kp.tcp.translation.vector - km.tcp.translation.vector) / (2.0 * h);
            let dr = rot_diff(&kp.tcp, &km.tcp) / (2.0 * h);
            for r in 0..3 {
                prop_assert!((jac[(r, j)] - dp[r]).abs() < 1e-6, "linear row {r} col {j}");
                prop_assert!((jac[(r + 3, j)] - dr[r]).abs() < 1e-6, "angular row {r} col {j}");
            }
        }
    }

    #[test]
    fn point_jacobian_matches_central_differences(q in random_q(), link in 0usize..9, p in prop::array::uniform3(-0.2f64..0.2)) {
        let panda = Panda::default();
        let link = Link::from_index(link).unwrap();
        let p = Vector3::from(p);
        let jac = panda.forward_kinematics(&q).point_jacobian(link, &p);
        let world = |q: &Vector7| panda.forward_kinematics(q).frame(link) * nalgebra::Point3::from(p);
        let h = 1e-6;
        for j in 0..7 {
            let mut qp = q; qp[j] += h;
            let mut qm = q; qm[j] -= h;
            let d = (world(&qp) - world(&qm)) / (2.0 * h);
            for r in 0..3 {
                prop_assert!((jac[(r, j)] - d[r]).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn null_space_basis_is_orthonormal_and_annihilated(q in random_q(), task in task_selection()) {
        let kin = Panda::default().forward_kinematics(&q);
        let tj = TaskJacobian::new(&kin, &task);
        prop_assume!(tj.manipulability() > 1e-4);
        let b = tj.null_space_basis();
        prop_assert_eq!(b.dim, 7 - task.dim());
        for i in 0..b.dim {
            let bi = b.column(i);
            prop_assert!((tj.matrix * bi).norm() < 1e-10, "J b_{i} = {}", (tj.matrix * bi).norm());
            for k in 0..b.dim {
                let e = if i == k { 1.0 } else { 0.0 };
                prop_assert!((bi.dot(&b.column(k)) - e).abs() < 1e-10);
            }
        }
        // B B^T is the projector I - J+ J
        let pinv = tj.pseudo_inverse().unwrap();
        let proj = Matrix7::identity() - pinv * tj.matrix;
        prop_assert!((proj - b.projector()).norm() < 1e-8);
    }

    #[test]
    fn fk_matches_the_shipped_urdf(q in random_q()) {
        let urdf = urdf_rs::read_from_string(include_str!("../../../data/panda/panda.urdf")).unwrap();
        let kin = Panda::default().forward_kinematics(&q);
        // compose the URDF chain link0 -> link8 (the flange)
        let mut pose = Pose::identity();
        let names = ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5", "panda_joint6", "panda_joint7", "panda_joint8"];
        for (joint_index, name) in names.into_iter().enumerate() {
            let j = urdf.joints.iter().find(|j| j.name == name).unwrap();
            let o = &j.origin;
            let origin = Pose::from_parts(
                Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
            );
            pose *= origin;
            if joint_index < 7 {
                pose *= Pose::from_parts(Translation3::identity(), Rotation3::from_axis_angle(&Vector3::z_axis(), q[joint_index]));
                let ours = kin.frames[joint_index + 1];
                prop_assert!((ours.translation.vector - pose.translation.vector).norm() < 1e-9);
                prop_assert!((ours.rotation.matrix() - pose.rotation.matrix()).norm() < 1e-9);
            }
        }
        let flange = kin.frame(Link::Flange);
        prop_assert!((flange.translation.vector - pose.translation.vector).norm() < 1e-9);
    }
}

#[test]
fn five_row_welding_task_has_a_two_dimensional_null_space() {
    let kin = Panda::default().forward_kinematics(&Vector7::from(Q_START));
    let tj = TaskJacobian::new(&kin, &TaskSelection::welding());
    let b = tj.null_space_basis();
    assert_eq!((tj.dim, b.dim), (5, 2));
    for i in 0..2 {
        assert!((tj.matrix * b.column(i)).norm() < 1e-12);
    }
}

/// `docs/conventions.md` (the thesis start pose): for w = -(x4 - x_plane) the gradient at q0 is [0, -0.2818, 0, ...];
/// its projection on the 6-D task's null space vanishes at q1 = 0 and is about 1.5e-2 at q1 = 0.1,
/// so GPM cannot move from q0 whatever its gain.
#[test]
fn projected_plane_gradient_vanishes_at_q1_zero() {
    let panda = Panda::default();
    let projected = |q1: f64| {
        let mut q = Vector7::from(Q_START);
        q[0] = q1;
        let kin = panda.forward_kinematics(&q);
        let jx = kin.point_jacobian(Link::Link4, &Vector3::zeros());
        let grad: Vector7 = -jx.row(0).transpose();
        let tj = TaskJacobian::new(&kin, &TaskSelection::full());
        (grad, tj.null_space_basis().projector() * grad)
    };
    let (grad, p0) = projected(0.0);
    assert!((grad[1] + 0.2818).abs() < 5e-4);
    assert!(grad
        .iter()
        .enumerate()
        .all(|(i, g)| i == 1 || g.abs() < 1e-12));
    assert!(p0.norm() < 1e-7, "{}", p0.norm());
    let (_, p1) = projected(0.1);
    assert!((p1.norm() - 1.5e-2).abs() < 5e-3, "{}", p1.norm());
}

#[test]
fn damped_pseudo_inverse_stays_bounded_at_a_singularity() {
    // stretched arm: joints 2, 4 and 6 aligned is singular for the full task
    let mut q = Vector7::zeros();
    q[3] = -0.0698;
    let kin = Panda::default().forward_kinematics(&q);
    let tj = TaskJacobian::new(&kin, &TaskSelection::full());
    assert!(tj.manipulability() < 1e-2);
    let d = tj.damped_pseudo_inverse(0.05);
    assert!(d.iter().all(|v| v.is_finite()) && d.norm() < 100.0);
}
