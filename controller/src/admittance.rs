//! Admittance control (thesis (2.40)): `Lambda_d dv/dt + D_d v = F_ext` with diagonal desired
//! inertia and damping, integrated exactly over each period, in full 6-DoF or translational
//! only (orientation held, with a proportional correction of the drift integration leaves).

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use twin_model::{Pose, Vector6};

pub use twin_world::AdmittanceMode;

/// Desired dynamics. Defaults follow the thesis's hand-guiding tests (section 2.6: 2 kg,
/// 0.1 kg m^2, 0.5 N s/m, 0.5 N m s; the translational test with 1 kg, section 2.8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdmittanceParams {
    pub mode: AdmittanceMode,
    /// Diagonal of Lambda_d: translational (kg) then rotational (kg m^2).
    pub inertia: Vector6,
    /// Diagonal of D_d: N s/m then N m s.
    pub damping: Vector6,
    /// Gain of the orientation hold in translational mode (1/s); default 5.
    pub orientation_gain: f64,
}

impl AdmittanceParams {
    /// Full 6-DoF: 2 kg, 0.1 kg m^2, 0.5 N s/m, 0.5 N m s (thesis hand-guiding test).
    pub fn full() -> Self {
        AdmittanceParams {
            mode: AdmittanceMode::Full,
            inertia: Vector6::new(2.0, 2.0, 2.0, 0.1, 0.1, 0.1),
            damping: Vector6::repeat(0.5),
            orientation_gain: 5.0,
        }
    }

    /// Translational only: 1 kg, 0.5 N s/m, orientation held.
    pub fn translational() -> Self {
        AdmittanceParams {
            mode: AdmittanceMode::Translational,
            inertia: Vector6::new(1.0, 1.0, 1.0, 0.1, 0.1, 0.1),
            damping: Vector6::repeat(0.5),
            orientation_gain: 5.0,
        }
    }
}

/// The scenario's desired dynamics (2.40) over a mode's defaults: each given figure replaces
/// the default of its three axes (translational mass and damping, rotational inertia and
/// damping); admittance and impedance read the same fields.
pub fn desired_dynamics(inertia: &mut Vector6, damping: &mut Vector6, given: [Option<f64>; 4]) {
    let [mass_kg, inertia_kg_m2, damping_n_s_m, damping_nm_s] = given;
    for i in 0..3 {
        inertia[i] = mass_kg.unwrap_or(inertia[i]);
        inertia[i + 3] = inertia_kg_m2.unwrap_or(inertia[i + 3]);
        damping[i] = damping_n_s_m.unwrap_or(damping[i]);
        damping[i + 3] = damping_nm_s.unwrap_or(damping[i + 3]);
    }
}

/// Integrator state: the admittance twist (base frame) and the held orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdmittanceState {
    pub twist: Vector6,
    pub orientation_ref: Rotation3<f64>,
}

impl AdmittanceState {
    /// At rest, holding `orientation`.
    pub fn new(orientation: Rotation3<f64>) -> Self {
        AdmittanceState {
            twist: Vector6::zeros(),
            orientation_ref: orientation,
        }
    }

    /// Anti-windup: when the controller executed only a fraction of the twist, the integrator
    /// keeps only that fraction.
    pub fn scale(&mut self, fraction: f64) {
        self.twist *= fraction.clamp(0.0, 1.0);
    }
}

/// The sensor's wrench (force, torque about the sensor origin, both in the sensor frame)
/// expressed in the base frame about the TCP.
pub fn wrench_to_base(wrench_sensor: &Vector6, sensor: &Pose, tcp: &Pose) -> Vector6 {
    let r = sensor.rotation;
    let f = r * Vector3::new(wrench_sensor[0], wrench_sensor[1], wrench_sensor[2]);
    let tau = r * Vector3::new(wrench_sensor[3], wrench_sensor[4], wrench_sensor[5]);
    let lever = sensor.translation.vector - tcp.translation.vector;
    let tau = tau + lever.cross(&f);
    Vector6::new(f.x, f.y, f.z, tau.x, tau.y, tau.z)
}

/// One period of (2.40) per axis, exact for a constant wrench over the period:
/// `v+ = e^{-D T / M} v + (1 - e^{-D T / M}) F / D` (or `v + T F / M` without damping).
/// Returns the twist to command (base frame, at the TCP).
pub fn admittance_step(
    state: &mut AdmittanceState,
    wrench_base: &Vector6,
    tcp_rotation: &Rotation3<f64>,
    params: &AdmittanceParams,
    period: f64,
) -> Vector6 {
    let axes = match params.mode {
        AdmittanceMode::Full => 6,
        AdmittanceMode::Translational => 3,
    };
    integrate(
        &mut state.twist,
        &params.inertia,
        &params.damping,
        wrench_base,
        axes,
        period,
    );
    if params.mode == AdmittanceMode::Translational {
        // the thesis sets w = 0; the hold also removes the drift that integration leaves
        let err = twin_model::rotation_error(&state.orientation_ref, tcp_rotation);
        let w = err * params.orientation_gain;
        state.twist[3] = w.x;
        state.twist[4] = w.y;
        state.twist[5] = w.z;
    }
    state.twist
}

/// The first `axes` axes of (2.40) over `dt`, the wrench held.
fn integrate(
    twist: &mut Vector6,
    inertia: &Vector6,
    damping: &Vector6,
    wrench: &Vector6,
    axes: usize,
    dt: f64,
) {
    for i in 0..axes {
        twist[i] = first_order(twist[i], inertia[i], damping[i], wrench[i], dt);
    }
}

/// One axis of (2.40), `m dv/dt + d v = f`, over `dt` with `f` held: exact.
fn first_order(v: f64, m: f64, d: f64, f: f64, dt: f64) -> f64 {
    if d > 0.0 {
        let decay = (-d * dt / m).exp();
        decay * v + (1.0 - decay) * f / d
    } else {
        v + dt * f / m
    }
}

/// The motion the desired dynamics (2.40) promise for the wrench the controller acts on: the
/// thesis's "expected" velocities (Figures 2.7-2.10, 2.15-2.31), integrated from the measured
/// wrench, to set against the measured motion. The translational mode promises no rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpectedMotion {
    pub mode: AdmittanceMode,
    /// Diagonals of Lambda_d and D_d (kg, kg m^2; N s/m, N m s).
    pub inertia: Vector6,
    pub damping: Vector6,
    /// The promised twist (base frame, at the TCP).
    pub twist: Vector6,
}

impl ExpectedMotion {
    /// At rest.
    pub fn new(mode: AdmittanceMode, inertia: Vector6, damping: Vector6) -> Self {
        ExpectedMotion {
            mode,
            inertia,
            damping,
            twist: Vector6::zeros(),
        }
    }

    /// The twist after `dt` under `wrench` (base frame, about the TCP).
    pub fn step(&mut self, wrench: &Vector6, dt: f64) -> Vector6 {
        let axes = match self.mode {
            AdmittanceMode::Full => 6,
            AdmittanceMode::Translational => 3,
        };
        integrate(
            &mut self.twist,
            &self.inertia,
            &self.damping,
            wrench,
            axes,
            dt,
        );
        self.twist
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_force_reaches_force_over_damping() {
        let p = AdmittanceParams::full();
        let mut s = AdmittanceState::new(Rotation3::identity());
        let w = Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        // time constant M/D = 4 s: after 40 s within e^-10 of F/D = 2 m/s
        for _ in 0..40_000 {
            admittance_step(&mut s, &w, &Rotation3::identity(), &p, 1e-3);
        }
        assert!((s.twist[0] - 2.0).abs() < 1e-3);
        // after one time constant, 1 - 1/e of it
        let mut s = AdmittanceState::new(Rotation3::identity());
        for _ in 0..4000 {
            admittance_step(&mut s, &w, &Rotation3::identity(), &p, 1e-3);
        }
        assert!((s.twist[0] - 2.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-9);
    }

    #[test]
    fn the_expected_motion_is_the_admittance_s_own_before_any_limit() {
        let p = AdmittanceParams::full();
        let mut s = AdmittanceState::new(Rotation3::identity());
        let mut e = ExpectedMotion::new(p.mode, p.inertia, p.damping);
        let w = Vector6::new(1.0, -2.0, 0.5, 0.1, 0.0, -0.2);
        for _ in 0..500 {
            let a = admittance_step(&mut s, &w, &Rotation3::identity(), &p, 1e-3);
            assert_eq!(e.step(&w, 1e-3), a);
        }
        // translational: no rotation promised, whatever the torque
        let mut e = ExpectedMotion::new(AdmittanceMode::Translational, p.inertia, p.damping);
        let t = e.step(&w, 1e-3);
        assert_eq!([t[3], t[4], t[5]], [0.0; 3]);
        assert!(t[0] > 0.0);
    }

    #[test]
    fn translational_mode_ignores_torque_and_turns_back_to_the_reference() {
        let p = AdmittanceParams::translational();
        let mut s = AdmittanceState::new(Rotation3::identity());
        let w = Vector6::new(0.0, 0.0, 0.0, 5.0, 5.0, 5.0);
        let drifted = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.1);
        let t = admittance_step(&mut s, &w, &drifted, &p, 1e-3);
        assert!((t[5] + 0.5).abs() < 1e-9, "{t}");
        assert!(t[3].abs() < 1e-12 && t[4].abs() < 1e-12);
    }

    #[test]
    fn wrench_at_an_offset_sensor_gains_the_lever_moment() {
        let sensor = Pose::translation(0.0, 0.0, 0.1);
        let w = wrench_to_base(
            &Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            &sensor,
            &Pose::identity(),
        );
        // r = (0, 0, 0.1), f = (1, 0, 0): r x f = (0, 0.1, 0)
        assert!((w[4] - 0.1).abs() < 1e-12);
    }
}
