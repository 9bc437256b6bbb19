//! What a scenario asks of the controller, as plain data: the null-space method, the
//! activation thresholds and the solver. The controller crate implements them; they live here
//! so that the world (and the twin, which checks that a controller runs its scenario) can name
//! them without depending on the controller.

use serde::{Deserialize, Serialize};
pub use twin_types::Method;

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

/// How a guided end effector answers the operator's wrench (thesis chapter 2): admittance
/// turns it into a twist for the velocity interface (section 2.6); impedance (2.47) and the
/// helping controller (section 2.5) into joint torques for the torque interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidingScheme {
    #[default]
    Admittance,
    Impedance,
    Helping,
}

impl GuidingScheme {
    pub fn is_admittance(&self) -> bool {
        *self == GuidingScheme::Admittance
    }

    /// Whether it commands joint torques.
    pub fn uses_torque(&self) -> bool {
        !self.is_admittance()
    }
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
