//! What a scenario asks of the controller, as plain data: the null-space method, the
//! activation thresholds and the solver. The controller crate implements them; they live here
//! so that the world (and the twin, which checks that a controller runs its scenario) can name
//! them without depending on the controller.

use serde::{Deserialize, Serialize};
use twin_protocol::MethodCode;

/// Null-space redundancy resolution method.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Method {
    /// Task only, no null-space motion.
    None,
    /// GPM (3.1)-(3.2) with a fixed gain k, applied as printed: it ignores the bounds unless
    /// `enforce_bounds` clamps its command into the safe interval.
    Gpm {
        gain: f64,
        #[serde(default)]
        enforce_bounds: bool,
    },
    /// OGPM (3.22): the largest gain k under the safe and activation bounds.
    Ogpm,
    /// NSBM (3.23)-(3.27): the linearised cost minimised over the null-space basis coefficients.
    Nsbm,
}

impl Method {
    /// The method's code on the wire and in reports (`none`, `gpm`, `ogpm`, `nsbm`).
    pub fn code(&self) -> MethodCode {
        match self {
            Method::None => MethodCode::None,
            Method::Gpm { .. } => MethodCode::Gpm,
            Method::Ogpm => MethodCode::Ogpm,
            Method::Nsbm => MethodCode::Nsbm,
        }
    }

    /// Short name for reports: `none`, `gpm`, `ogpm`, `nsbm`.
    pub fn name(&self) -> &'static str {
        match self {
            Method::None => "none",
            Method::Gpm { .. } => "gpm",
            Method::Ogpm => "ogpm",
            Method::Nsbm => "nsbm",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;

    /// `none`, `gpm:K` (GPM as printed, gain K), `ogpm` or `nsbm`: the command-line form.
    fn from_str(text: &str) -> Result<Self, String> {
        let t = text.trim().to_ascii_lowercase();
        match t.as_str() {
            "none" => Ok(Method::None),
            "ogpm" => Ok(Method::Ogpm),
            "nsbm" => Ok(Method::Nsbm),
            _ => match t.strip_prefix("gpm:") {
                Some(k) => match k.trim().parse::<f64>() {
                    Ok(gain) if gain.is_finite() && gain >= 0.0 => Ok(Method::Gpm {
                        gain,
                        enforce_bounds: false,
                    }),
                    _ => Err(format!(
                        "method `{text}`: the gain after gpm: must be a number >= 0, e.g. gpm:10"
                    )),
                },
                None => Err(format!(
                    "unknown method `{text}` (use none, gpm:K, ogpm or nsbm)"
                )),
            },
        }
    }
}

impl Method {
    /// The command-line form [`std::str::FromStr`] reads (`gpm:10`).
    pub fn label(&self) -> String {
        match self {
            Method::Gpm { gain, .. } => format!("gpm:{gain}"),
            m => m.name().into(),
        }
    }
}

/// Activation factor s(w) of (3.20)-(3.21) on the cost's clearance: 1 below `on`, 0 above
/// `off`, linear between. Thesis case study: 0.15 m and 0.25 m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Activation {
    /// w_th1: clearance below which the null space is fully on (default 0.15 m).
    pub on: f64,
    /// w_th2: clearance above which it is off (default 0.25 m).
    pub off: f64,
    /// The fraction of dq_max that bounds the null-space motion at full activation: (3.20)
    /// bounds it by s dq_max (1, the default). Below 1 the null space leaves room for braking:
    /// a fast null motion whose direction turns with the pose cannot be braked inside the
    /// null space within the jerk bound, and braking outside it moves the end effector.
    #[serde(default = "one")]
    pub speed: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for Activation {
    fn default() -> Self {
        Activation {
            on: 0.15,
            off: 0.25,
            speed: 1.0,
        }
    }
}

impl Activation {
    /// s for a clearance (3.21).
    pub fn factor(&self, clearance: f64) -> f64 {
        if clearance <= self.on {
            1.0
        } else if clearance >= self.off {
            0.0
        } else {
            (self.off - clearance) / (self.off - self.on)
        }
    }
}

/// Which solvers the controller may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverChoice {
    /// Exact solvers for one and two variables, clarabel above.
    #[default]
    Auto,
    /// clarabel for every size.
    Clarabel,
}

/// Which twist components follow the wrench in admittance control (2.40).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdmittanceMode {
    /// Force and torque move the handle in all six directions.
    Full,
    /// Force moves the handle; the orientation is held at the reference.
    Translational,
}
