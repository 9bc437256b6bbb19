//! The thesis's torque-interface controllers (chapter 2), pure and allocation-free: impedance
//! control by (2.41)-(2.47) as the robot is sent it, (2.53) without the gravity the robot adds
//! itself, full or translational-only; the "helping" controller of section 2.5; and the torque
//! null space (2.55) with the dynamically consistent projector. Every model term is the
//! controller's own model of the arm ([`ModelTerms`]), which is not the plant: friction and
//! the transmission are not in it, as on the real robot.

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3};
use serde::{Deserialize, Serialize};
use twin_model::{Dynamics, Kinematics, Matrix6x7, Matrix7, Vector6, Vector7};

pub use twin_world::AdmittanceMode;

/// The desired end-effector dynamics of (2.40) for impedance control: diagonal inertia and
/// damping, translational rows first.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImpedanceParams {
    pub mode: AdmittanceMode,
    /// Diagonal of Lambda_d: kg, then kg m^2.
    pub inertia: Vector6,
    /// Diagonal of D_d: N s/m, then N m s.
    pub damping: Vector6,
}

impl ImpedanceParams {
    /// Full impedance as the thesis first tried it (section 2.4.1): 5 kg, 0.5 kg m^2, 0.5 N s/m,
    /// 0.5 N m s.
    pub fn full() -> Self {
        ImpedanceParams {
            mode: AdmittanceMode::Full,
            inertia: Vector6::new(5.0, 5.0, 5.0, 0.5, 0.5, 0.5),
            damping: Vector6::repeat(0.5),
        }
    }

    /// Translational impedance as Figures 2.24-2.31 and 2.65-2.67 run it: 5 kg, 0.5 N s/m (the
    /// rotational entries unused).
    pub fn translational() -> Self {
        ImpedanceParams {
            mode: AdmittanceMode::Translational,
            inertia: Vector6::new(5.0, 5.0, 5.0, 0.5, 0.5, 0.5),
            damping: Vector6::repeat(0.5),
        }
    }
}

/// The "helping" controller's gain: 3 for every joint, "the highest value, decreasing as much as
/// possible the effort of the operator without making the controller unstable" (section 2.5).
pub const HELPING_GAIN: f64 = 3.0;

/// The controller's model of the arm at one state: the inertia matrix B, the Coriolis and
/// centrifugal torques c, the TCP's Jacobian J and its bias acceleration dJ/dt dq.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelTerms {
    pub mass: Matrix7,
    pub coriolis: Vector7,
    pub jacobian: Matrix6x7,
    pub jdot_dq: Vector6,
    /// B^-1 (B is symmetric positive definite for the arm's inertials).
    pub mass_inv: Matrix7,
}

impl ModelTerms {
    /// The terms at (q, dq) from `model` (the controller's dynamics, its load the tool it knows)
    /// and the kinematics at q. `None` if B is not invertible (never for a physical arm).
    pub fn at(model: &Dynamics, kin: &Kinematics, q: &Vector7, dq: &Vector7) -> Option<Self> {
        let mass = model.mass_matrix(q);
        let mass_inv = mass.cholesky()?.inverse();
        Some(ModelTerms {
            mass,
            coriolis: model.coriolis(q, dq),
            jacobian: kin.jacobian(),
            jdot_dq: jacobian_bias(kin, dq),
            mass_inv,
        })
    }
}

/// dJ/dt dq of the TCP's geometric Jacobian (base frame, linear rows first): the end effector's
/// acceleration at zero joint acceleration. Column j of J is `[z_j x (p - o_j); z_j]`; its rate
/// is `[dz_j x (p - o_j) + z_j x (dp - do_j); dz_j]` with `dz_j = w_j x z_j`, `w_j` the angular
/// velocity of frame j and `do_j`, `dp` the velocities of o_j and of the TCP.
pub fn jacobian_bias(kin: &Kinematics, dq: &Vector7) -> Vector6 {
    let p = kin.tcp.translation.vector;
    let mut z = [Vector3::zeros(); 7];
    let mut o = [Vector3::zeros(); 7];
    for j in 0..7 {
        z[j] = kin.joint_axis(j + 1);
        o[j] = kin.joint_origin(j + 1);
    }
    // velocities: of each frame's origin and of the TCP, and each frame's angular velocity
    let mut w = Vector3::zeros();
    let mut omega = [Vector3::zeros(); 7];
    let mut v_o = [Vector3::zeros(); 7];
    for j in 0..7 {
        for k in 0..j {
            v_o[j] += dq[k] * z[k].cross(&(o[j] - o[k]));
        }
        w += dq[j] * z[j];
        omega[j] = w;
    }
    let mut v_p = Vector3::zeros();
    for k in 0..7 {
        v_p += dq[k] * z[k].cross(&(p - o[k]));
    }
    let mut bias = Vector6::zeros();
    for j in 0..7 {
        let dz = omega[j].cross(&z[j]);
        let lin = dz.cross(&(p - o[j])) + z[j].cross(&(v_p - v_o[j]));
        for r in 0..3 {
            bias[r] += dq[j] * lin[r];
            bias[r + 3] += dq[j] * dz[r];
        }
    }
    bias
}

/// Impedance control's torque command (2.47) less the gravity the robot adds (as (2.53) sends
/// it through Franka's interface): `J^T (mu - Lambda Lambda_d^-1 D_d v + (Lambda Lambda_d^-1 -
/// I) F_ext)`, with `Lambda = (J B^-1 J^T)^-1` (2.43) and `mu = Lambda J B^-1 c - Lambda dJ dq`
/// (2.44). `v` is the end effector's twist, `f_ext` the operator's wrench (base frame, about
/// the TCP). Translational: the same with the three linear rows only (section 2.2). `None`
/// where Lambda is singular (a singular arm).
pub fn impedance_torque(
    p: &ImpedanceParams,
    m: &ModelTerms,
    v: &Vector6,
    f_ext: &Vector6,
) -> Option<Vector7> {
    match p.mode {
        AdmittanceMode::Full => {
            let j = &m.jacobian;
            let lambda = (j * m.mass_inv * j.transpose()).try_inverse()?;
            let mu = lambda * (j * m.mass_inv * m.coriolis) - lambda * m.jdot_dq;
            let ratio = lambda * Matrix6::from_diagonal(&p.inertia.map(|x| 1.0 / x));
            let f = mu - ratio * Matrix6::from_diagonal(&p.damping) * v
                + (ratio - Matrix6::identity()) * f_ext;
            Some(j.transpose() * f)
        }
        AdmittanceMode::Translational => {
            let j: SMatrix<f64, 3, 7> = m.jacobian.fixed_rows::<3>(0).into_owned();
            let lambda = (j * m.mass_inv * j.transpose()).try_inverse()?;
            let jdot: Vector3<f64> = m.jdot_dq.fixed_rows::<3>(0).into_owned();
            let mu = lambda * (j * m.mass_inv * m.coriolis) - lambda * jdot;
            let inv_inertia =
                Vector3::new(1.0 / p.inertia[0], 1.0 / p.inertia[1], 1.0 / p.inertia[2]);
            let ratio = lambda * Matrix3::from_diagonal(&inv_inertia);
            let damping = Matrix3::from_diagonal(&p.damping.fixed_rows::<3>(0).into_owned());
            let (v, f): (Vector3<f64>, Vector3<f64>) = (
                v.fixed_rows::<3>(0).into_owned(),
                f_ext.fixed_rows::<3>(0).into_owned(),
            );
            let force = mu - ratio * damping * v + (ratio - Matrix3::identity()) * f;
            Some(j.transpose() * force)
        }
    }
}

/// The helping controller (section 2.5): `gain J^T F_ext`, the joint torques the operator's
/// wrench makes, amplified.
pub fn helping_torque(gain: f64, jacobian: &Matrix6x7, f_ext: &Vector6) -> Vector7 {
    gain * jacobian.transpose() * f_ext
}

/// The torque null space (2.55) with the dynamically consistent projector:
/// `k (I - J^T J#^T) tau_0`, `J# = B^-1 J^T Lambda`. The torque it gives makes no end-effector
/// acceleration on the controller's model (`J B^-1 tau_null = 0`); on the plant, whatever the
/// model lacks does. Translational tasks project with the linear rows only. `None` where
/// Lambda is singular.
pub fn null_space_torque(
    mode: AdmittanceMode,
    gain: f64,
    m: &ModelTerms,
    tau_0: &Vector7,
) -> Option<Vector7> {
    match mode {
        AdmittanceMode::Full => {
            let j = &m.jacobian;
            let lambda = (j * m.mass_inv * j.transpose()).try_inverse()?;
            let j_sharp = m.mass_inv * j.transpose() * lambda;
            Some(gain * (tau_0 - j.transpose() * (j_sharp.transpose() * tau_0)))
        }
        AdmittanceMode::Translational => {
            let j: SMatrix<f64, 3, 7> = m.jacobian.fixed_rows::<3>(0).into_owned();
            let lambda = (j * m.mass_inv * j.transpose()).try_inverse()?;
            let j_sharp = m.mass_inv * j.transpose() * lambda;
            Some(gain * (tau_0 - j.transpose() * (j_sharp.transpose() * tau_0)))
        }
    }
}

/// The twist the model says the end effector has: `J dq`.
pub fn twist_of(jacobian: &Matrix6x7, dq: &Vector7) -> Vector6 {
    jacobian * dq
}
