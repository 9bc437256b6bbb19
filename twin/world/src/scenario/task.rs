//! What the end effector is asked to do: the task's rows and the command.

use serde::{Deserialize, Serialize};
use twin_model::{TaskFrame, TaskSelection};

use crate::control::{AdmittanceMode, GuidingScheme};

/// The named task presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskPreset {
    /// The full 6-D twist (the end effector holds position and orientation).
    Full,
    /// 5-D: the welding tip may spin about the tool's y (thesis case study 2).
    Welding,
}

/// Task rows: a preset or explicit rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged, try_from = "RawTask")]
pub enum TaskSpec {
    /// `"full"` or `"welding"`.
    Preset(TaskPreset),
    /// Explicit rows (vx, vy, vz, wx, wy, wz) and frame.
    Rows {
        rows: [bool; 6],
        #[serde(default)]
        frame: TaskFrame,
    },
}

/// A task as written, before its preset name is checked (so an unknown name gets a message
/// that lists the known ones, not serde's "did not match any variant").
#[derive(Deserialize)]
#[serde(untagged)]
enum RawTask {
    Name(String),
    Rows {
        rows: [bool; 6],
        #[serde(default)]
        frame: TaskFrame,
    },
}

impl TryFrom<RawTask> for TaskSpec {
    type Error = String;
    fn try_from(raw: RawTask) -> Result<Self, String> {
        match raw {
            RawTask::Name(n) => match n.as_str() {
                "full" => Ok(TaskSpec::Preset(TaskPreset::Full)),
                "welding" => Ok(TaskSpec::Preset(TaskPreset::Welding)),
                other => Err(format!(
                    "unknown task preset `{other}` (use \"full\", \"welding\" or {{ rows = [...], frame = ... }})"
                )),
            },
            RawTask::Rows { rows, frame } => Ok(TaskSpec::Rows { rows, frame }),
        }
    }
}

impl TaskSpec {
    /// The task rows this names.
    pub fn selection(&self) -> TaskSelection {
        match self {
            TaskSpec::Preset(TaskPreset::Full) => TaskSelection::full(),
            TaskSpec::Preset(TaskPreset::Welding) => TaskSelection::welding(),
            TaskSpec::Rows { rows, frame } => TaskSelection {
                rows: *rows,
                frame: *frame,
            },
        }
    }
}

/// What the end effector is asked to do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EeCommand {
    /// Hold position and orientation (the case studies).
    Hold,
    /// A constant base-frame twist (m/s, rad/s) from `from_s` to `to_s`.
    Twist {
        twist: [f64; 6],
        #[serde(default)]
        from_s: f64,
        #[serde(default = "infinity")]
        to_s: f64,
    },
    /// A circle through the start position at `speed` m/s (reached over `ramp_s` with a
    /// half-cosine ramp, so the task's acceleration stays finite), in the plane normal to
    /// `normal` (base frame; default x, the y-z plane), from `from_s` to `to_s`; orientation held.
    Circle {
        radius: f64,
        speed: f64,
        #[serde(default = "default_normal")]
        normal: [f64; 3],
        #[serde(default = "default_ramp")]
        ramp_s: f64,
        #[serde(default)]
        from_s: f64,
        #[serde(default = "infinity")]
        to_s: f64,
    },
    /// Guiding on the sensor's reading (admittance, or with `scheme` impedance or helping):
    /// the scenario's constant wrench (sensor frame) from `from_s` to `to_s`, and with a
    /// `[sensor]` what the operator and the tool put on it.
    Admittance {
        mode: AdmittanceMode,
        /// Admittance (default), or one of the torque-interface schemes with the same desired
        /// dynamics (impedance) or the helping gain.
        #[serde(default, skip_serializing_if = "GuidingScheme::is_admittance")]
        scheme: GuidingScheme,
        /// The helping controller's gain (default 3, section 2.5).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        helping_gain: Option<f64>,
        /// The torque schemes as the thesis wrote them: without the null-space posture term and
        /// the joint-limit and velocity guards this project adds (default false: with them; off,
        /// the elbow may drift in the null space until a joint meets its bound).
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        thesis_terms_only: bool,
        #[serde(default)]
        wrench: [f64; 6],
        /// The desired dynamics (2.40), in place of the mode's defaults: translational mass
        /// (kg), rotational inertia (kg m^2), translational (N s/m) and rotational (N m s)
        /// damping.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        mass_kg: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        inertia_kg_m2: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        damping_n_s_m: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        damping_nm_s: Option<f64>,
        #[serde(default)]
        from_s: f64,
        #[serde(default = "infinity")]
        to_s: f64,
    },
}

fn infinity() -> f64 {
    f64::INFINITY
}

fn default_normal() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}

fn default_ramp() -> f64 {
    0.5
}
