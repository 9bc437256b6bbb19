//! `twin identify-payload`: the mass beyond the wrist sensor, its centre and the sensor's
//! biases, identified as on the real robot (thesis section 2.3.2): the twin is moved through
//! a well-spread set of static poses by jerk-limited moves on the robot's own interface (every
//! command checked against its bounds), each reading averaged once the arm has settled, and
//! the ten parameters solved by linear least squares (`twin_model::identify`).

use std::path::Path;

use serde::{Deserialize, Serialize};
use twin_model::{identify, Identified, Link, StaticReading, Vector6, Vector7, CYCLE_S};
use twin_sim::Twin;
use twin_world::{CompensationSpec, Scenario};

use crate::LabError;

/// The scenario `twin identify-payload` runs without one: the thesis's drill beyond a sensor
/// on the flange.
pub const DEFAULT_SCENARIO: &str = include_str!("../../data/scenarios/drill-flange.toml");

/// How long the arm stands before a reading, and how long the reading is averaged (s).
pub const SETTLE_S: f64 = 0.3;
pub const AVERAGE_S: f64 = 0.5;

/// A well-spread pose set: the start pose with the wrist (joints 4 to 7) turned through
/// `n` points of a low-discrepancy sequence over ranges that keep clear of the joint limits,
/// so that gravity takes every direction in the sensor frame.
pub fn spread_poses(start: &[f64; 7], n: usize) -> Vec<[f64; 7]> {
    // the radical inverses of bases 2, 3, 5, 7 (Halton): even cover for any n
    fn halton(mut i: usize, base: usize) -> f64 {
        let (mut f, mut r) = (1.0, 0.0);
        while i > 0 {
            f /= base as f64;
            r += f * (i % base) as f64;
            i /= base;
        }
        r
    }
    let ranges = [(-2.4, -1.2), (-2.2, 2.2), (0.4, 3.3), (-2.4, 2.4)];
    (1..=n)
        .map(|i| {
            let mut q = *start;
            for (k, (lo, hi)) in ranges.iter().enumerate() {
                q[3 + k] = lo + (hi - lo) * halton(i, [2, 3, 5, 7][k]);
            }
            q
        })
        .collect()
}

/// Reads a pose set file: TOML `poses = [[q1, ..., q7], ...]` (rad).
pub fn read_poses(path: &Path) -> Result<Vec<[f64; 7]>, LabError> {
    #[derive(Deserialize)]
    struct Poses {
        poses: Vec<[f64; 7]>,
    }
    let text = std::fs::read_to_string(path).map_err(|source| LabError::Io {
        path: path.to_path_buf(),
        what: "reading",
        source,
    })?;
    let p: Poses = toml::from_str(&text).map_err(|source| LabError::Poses {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(p.poses)
}

/// The file `twin identify-payload` writes: the compensation and how well it was found.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PayloadFile {
    pub mass_kg: f64,
    pub com_m: [f64; 3],
    pub force_bias_n: [f64; 3],
    pub torque_bias_nm: [f64; 3],
    pub condition_number: f64,
    pub rms_force_n: f64,
    pub rms_torque_nm: f64,
    pub poses: usize,
}

impl PayloadFile {
    pub fn of(id: &Identified, poses: usize) -> Self {
        let c = CompensationSpec::of(&id.load);
        PayloadFile {
            mass_kg: c.mass_kg,
            com_m: c.com_m,
            force_bias_n: c.force_bias_n,
            torque_bias_nm: c.torque_bias_nm,
            condition_number: id.condition_number,
            rms_force_n: id.rms_force_n,
            rms_torque_nm: id.rms_torque_nm,
            poses,
        }
    }
}

/// What an identification measured, with the twin's own truth beside it.
pub struct Identification {
    pub identified: Identified,
    pub readings: Vec<StaticReading>,
    /// What truly hangs beyond the twin's sensor, with its bias.
    pub truth: twin_model::SensorLoad,
    /// Twin time the moves and readings took (s).
    pub duration_s: f64,
}

/// Moves the twin of `scenario` through `poses` and identifies the load on its sensor.
pub fn run(scenario: &Scenario, poses: &[[f64; 7]]) -> Result<Identification, LabError> {
    if scenario.sensor.is_none() {
        return Err(LabError::NoSensor {
            scenario: scenario.name.clone(),
        });
    }
    let mut twin = Twin::new(scenario, true, None)?;
    let limits = scenario.limits()?;
    let mut readings = Vec::with_capacity(poses.len());
    let mut t = 0.0;
    for (k, target) in poses.iter().enumerate() {
        let target = Vector7::from(*target);
        for i in 0..7 {
            if !(limits.q_min[i] + 0.05..=limits.q_max[i] - 0.05).contains(&target[i]) {
                return Err(LabError::PoseOutsideLimits {
                    pose: k,
                    joint: i + 1,
                    q: target[i],
                    min: limits.q_min[i],
                    max: limits.q_max[i],
                });
            }
        }
        let from = twin.robot().state().q;
        let d = (target - from).abs();
        // a quintic move: peak speed 1.875 d/T, acceleration 5.77 d/T^2, jerk 60 d/T^3, each
        // kept to half its bound
        let mut duration: f64 = 0.2;
        for i in 0..7 {
            duration = duration
                .max(1.875 * d[i] / (0.5 * limits.dq_max[i]))
                .max((5.7735 * d[i] / (0.5 * limits.ddq_max[i])).sqrt())
                .max((60.0 * d[i] / (0.5 * limits.dddq_max[i])).cbrt());
        }
        let steps = (duration / CYCLE_S).ceil() as usize;
        let total = steps as f64 * CYCLE_S;
        for s in 1..=steps {
            // the velocity that lands on the profile's position at the end of this cycle
            let x = |tau: f64| {
                let u = (tau / total).clamp(0.0, 1.0);
                u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
            };
            let dx = (x(s as f64 * CYCLE_S) - x((s - 1) as f64 * CYCLE_S)) / CYCLE_S;
            let dq = (target - from) * dx;
            twin.step(Some(&dq), None, 0.0);
            check(&twin, k)?;
        }
        let zero = Vector7::zeros();
        for _ in 0..(SETTLE_S / CYCLE_S) as usize {
            twin.step(Some(&zero), None, 0.0);
            check(&twin, k)?;
        }
        let n = (AVERAGE_S / CYCLE_S) as usize;
        let mut sum = Vector6::zeros();
        for _ in 0..n {
            twin.step(Some(&zero), None, 0.0);
            sum += twin.world().wrench.unwrap_or_else(Vector6::zeros);
        }
        let flange = twin.kinematics().frame(Link::Flange);
        readings.push(StaticReading {
            base_r_sensor: *flange.rotation.matrix(),
            wrench: sum / n as f64,
        });
        t = twin.time_s();
    }
    let truth = twin.sensor_load().ok_or(LabError::NoSensorLoad)?;
    let identified = identify(&readings)?;
    Ok(Identification {
        identified,
        readings,
        truth,
        duration_s: t,
    })
}

fn check(twin: &Twin, pose: usize) -> Result<(), LabError> {
    if twin.robot().mode() == twin_protocol::RobotMode::Reflex {
        return Err(LabError::Reflex {
            pose,
            reflex: twin.robot().error().name(),
        });
    }
    Ok(())
}
