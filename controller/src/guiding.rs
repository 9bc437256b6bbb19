//! Hand guiding through the torque interface (thesis sections 2.4 and 2.5): each cycle the
//! operator's wrench and the measured motion become the joint torques of impedance control or
//! of the helping controller, from the controller's own model of the arm (the URDF's rigid
//! links and the tool it knows, not the plant), kept within the robot's torque range and rate
//! so that no command breaks a bound.

use twin_model::{
    Dynamics, Kinematics, Vector6, Vector7, CYCLE_S, DTAU_MAX, FRANKA_GRAVITY, TAU_MAX,
};
use twin_world::{EeCommand, GuidingScheme, Scenario};

use crate::torque::{
    helping_torque, impedance_torque, null_space_torque, twist_of, AdmittanceMode, ImpedanceParams,
    ModelTerms, HELPING_GAIN,
};

/// The null-space posture term both torque schemes carry: (2.55) with `tau_0 = K (q_0 - q) -
/// D dq` towards the start pose, through the dynamically consistent projector. The thesis's
/// controllers had none: on its arm the drives' losses held the elbow still; the twin's plant
/// has Gaz et al.'s link friction only, and without it the elbow drifts in the null space
/// until a joint meets its bound (joint 2, 17 s into the x-y circle). Its stiffness (N m/rad)
/// and damping (N m s/rad) are this project's choice, small beside the operator's push.
pub const POSTURE_STIFFNESS: f64 = 1.0;
pub const POSTURE_DAMPING: f64 = 0.5;

/// The torque null space's distance term at full activation (N m): (2.55)'s `tau_0` is the
/// human-distance cost's descent direction scaled to this, times the scenario's activation
/// (on below `activation.on`, off above `activation.off`). The thesis's own test of the torque
/// null space used a gain of 5 on a 1 N m direction (section 2.7): the same size.
pub const NULL_TORQUE_NM: f64 = 5.0;

/// The joint-limit guard: within this distance of a position bound (rad) a joint gets a spring
/// back out of the band and damping against moving further in, in joint space (a bound is not a
/// task the null space may trade away). Its stiffness is this share of the joint's torque range
/// per radian, so that the full band's depth asks for a fifth of the range.
pub const GUARD_BAND_RAD: f64 = 0.25;
const GUARD_STIFFNESS_PER_RANGE: f64 = 0.8;
const GUARD_DAMPING_PER_RANGE: f64 = 0.1;

/// The velocity guard: above this share of a joint's velocity bound, damping of this share of
/// its torque range per rad/s brakes the joint (a torque command cannot bound the motion it
/// makes: a push that the helping controller amplifies could otherwise run a light wrist joint
/// past its bound).
pub const VELOCITY_GUARD_SHARE: f64 = 0.7;
const VELOCITY_GUARD_DAMPING_PER_RANGE: f64 = 0.5;

/// The share of the torque range and rate a command may use: the robot adds its own gravity
/// compensation (from its model, which may differ a little from the controller's) and checks
/// the sum, so the controller keeps a margin.
const RANGE_SHARE: f64 = 0.95;
const RATE_SHARE: f64 = 0.9;

/// A torque-interface guiding controller of a scenario.
#[derive(Debug, Clone)]
pub struct TorqueGuiding {
    scheme: GuidingScheme,
    impedance: ImpedanceParams,
    gain: f64,
    model: Dynamics,
    mode: AdmittanceMode,
    rest: Vector7,
    limits: twin_model::JointLimits,
    /// Without the posture term and the guards (the thesis's controllers alone).
    thesis_terms_only: bool,
    last: Vector7,
}

impl TorqueGuiding {
    /// The scenario's torque scheme, if it asks for one (`scheme = "impedance" | "helping"`):
    /// impedance with the scenario's desired dynamics over the mode's defaults, helping with its
    /// gain (default 3), the model carrying the scenario's tool.
    pub fn of(scenario: &Scenario) -> Option<Self> {
        let EeCommand::Admittance {
            mode,
            scheme,
            helping_gain,
            thesis_terms_only,
            mass_kg,
            inertia_kg_m2,
            damping_n_s_m,
            damping_nm_s,
            ..
        } = &scenario.ee_command
        else {
            return None;
        };
        if !scheme.uses_torque() {
            return None;
        }
        let mut impedance = match mode {
            AdmittanceMode::Full => ImpedanceParams::full(),
            AdmittanceMode::Translational => ImpedanceParams::translational(),
        };
        crate::admittance::desired_dynamics(
            &mut impedance.inertia,
            &mut impedance.damping,
            [*mass_kg, *inertia_kg_m2, *damping_n_s_m, *damping_nm_s],
        );
        let arm = Dynamics::panda();
        let model = match &scenario.tool {
            Some(t) => {
                let load = twin_model::Load::from_payload(&t.tool().whole);
                arm.clone().with_load(load).unwrap_or(arm)
            }
            None => arm,
        };
        Some(TorqueGuiding {
            scheme: *scheme,
            impedance,
            gain: helping_gain.unwrap_or(HELPING_GAIN),
            model,
            mode: match scheme {
                GuidingScheme::Helping => AdmittanceMode::Full,
                _ => *mode,
            },
            rest: Vector7::from(scenario.start),
            limits: scenario.limits().ok()?,
            thesis_terms_only: *thesis_terms_only,
            last: Vector7::zeros(),
        })
    }

    /// The scheme's desired dynamics (impedance), or `None` (helping renders none).
    pub fn impedance(&self) -> Option<&ImpedanceParams> {
        (self.scheme == GuidingScheme::Impedance).then_some(&self.impedance)
    }

    pub fn scheme(&self) -> GuidingScheme {
        self.scheme
    }

    /// The load the controller's model carries (the robot is told the same).
    pub fn load(&self) -> &twin_model::Load {
        self.model.load()
    }

    /// One cycle's torque command (without gravity) at the measured (q, dq) and kinematics of
    /// q, for the operator's wrench `f_ext` (base frame, about the TCP): within the range with
    /// the model's gravity added, and within the rate from the last command.
    ///
    /// `away` is the null space's own direction (N m; the distance term, zero without people),
    /// projected with the posture term.
    pub fn command(
        &mut self,
        kin: &Kinematics,
        q: &Vector7,
        dq: &Vector7,
        f_ext: &Vector6,
        away: &Vector7,
    ) -> Vector7 {
        let raw = ModelTerms::at(&self.model, kin, q, dq).and_then(|m| {
            let task = match self.scheme {
                GuidingScheme::Helping => Some(helping_torque(self.gain, &m.jacobian, f_ext)),
                _ => impedance_torque(&self.impedance, &m, &twist_of(&m.jacobian, dq), f_ext),
            }?;
            if self.thesis_terms_only {
                return Some(task + null_space_torque(self.mode, 1.0, &m, away)?);
            }
            let posture = POSTURE_STIFFNESS * (self.rest - q) - POSTURE_DAMPING * dq + away;
            Some(task + null_space_torque(self.mode, 1.0, &m, &posture)? + self.guard(q, dq))
        });
        // a singular model or a non-finite input commands what the last cycle did
        let raw = raw
            .filter(|t| t.iter().all(|v| v.is_finite()))
            .unwrap_or(self.last);
        let g = self.model.gravity(q, &FRANKA_GRAVITY);
        let step = RATE_SHARE * DTAU_MAX * CYCLE_S;
        let tau = Vector7::from_fn(|i, _| {
            let limit = RANGE_SHARE * TAU_MAX[i];
            let in_range = raw[i].clamp(-limit - g[i], limit - g[i]);
            in_range.clamp(self.last[i] - step, self.last[i] + step)
        });
        self.last = tau;
        tau
    }

    /// The guards' torque at (q, dq): the joint-limit bands' springs and damping and the
    /// velocity guard's braking; zero away from every bound.
    pub fn guard(&self, q: &Vector7, dq: &Vector7) -> Vector7 {
        let l = &self.limits;
        Vector7::from_fn(|i, _| {
            let k = GUARD_STIFFNESS_PER_RANGE * TAU_MAX[i];
            let d = GUARD_DAMPING_PER_RANGE * TAU_MAX[i];
            let low = l.q_min[i] + GUARD_BAND_RAD - q[i];
            let high = q[i] - (l.q_max[i] - GUARD_BAND_RAD);
            let position = if low > 0.0 {
                k * low - d * dq[i].min(0.0)
            } else if high > 0.0 {
                -k * high - d * dq[i].max(0.0)
            } else {
                0.0
            };
            let over = dq[i].abs() - VELOCITY_GUARD_SHARE * l.dq_max[i];
            let velocity = if over > 0.0 {
                -VELOCITY_GUARD_DAMPING_PER_RANGE * TAU_MAX[i] * over * dq[i].signum()
            } else {
                0.0
            };
            position + velocity
        })
    }

    /// The motion starts from rest with a zero command.
    pub fn reset(&mut self) {
        self.last = Vector7::zeros();
    }
}
