//! Null-space costs w(q) (thesis (3.1)): a value to minimise, its gradient, and the clearance
//! on which the activation factor s of (3.21) is computed.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use twin_model::{Kinematics, Link, Panda, TaskJacobian, TaskSelection, Vector7};
use twin_types::Plane;

mod human;
pub use human::{
    BodyPart, ClosestPair, HumanDistance, PersonNotHeld, MAX_PEOPLE, MAX_TRACKED_CAPSULES,
};

/// A cost evaluated at one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostEval {
    /// w(q), to be minimised.
    pub value: f64,
    /// dw/dq.
    pub gradient: Vector7,
    /// The quantity the activation thresholds apply to (a distance in m for distance costs):
    /// null-space motion is fully on below `w_th1`, off above `w_th2`.
    pub clearance: f64,
}

/// A null-space cost ([`HumanDistance`] keeps the arm away from tracked people).
pub trait Cost {
    /// Evaluates w at `q`, whose kinematics `kin` the controller has already computed.
    fn evaluate(&self, panda: &Panda, kin: &Kinematics, q: &Vector7) -> CostEval;
}

/// No cost: the null space stays idle.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoCost;

impl Cost for NoCost {
    fn evaluate(&self, _: &Panda, _: &Kinematics, _: &Vector7) -> CostEval {
        CostEval {
            value: 0.0,
            gradient: Vector7::zeros(),
            clearance: f64::INFINITY,
        }
    }
}

/// w = -(signed distance of a point fixed to a link from a plane), the thesis's case study
/// cost (section 3.3: the origin of frame 4 and a plane parallel to y-z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaneDistance {
    /// Link the point is fixed to; default link 4 (the elbow).
    pub link: Link,
    /// The point in that link's frame (m); default its origin.
    pub point: Vector3<f64>,
    /// The plane, its unit normal pointing to the side the robot must stay on.
    pub plane: Plane,
}

impl PlaneDistance {
    /// The thesis's plane parallel to y-z at `x` (m), the robot on its +x side, and the
    /// origin of frame 4.
    pub fn thesis(x: f64) -> Self {
        PlaneDistance {
            link: Link::Link4,
            point: Vector3::zeros(),
            plane: Plane {
                normal: [1.0, 0.0, 0.0],
                offset: x,
            },
        }
    }
}

impl Cost for PlaneDistance {
    fn evaluate(&self, _: &Panda, kin: &Kinematics, _: &Vector7) -> CostEval {
        let p = kin.frame(self.link) * nalgebra::Point3::from(self.point);
        let distance = self.plane.distance(&p.coords.into());
        let jac = kin.point_jacobian_world(self.link, &p.coords);
        CostEval {
            value: -distance,
            gradient: -(jac.transpose() * Vector3::from(self.plane.normal)),
            clearance: distance,
        }
    }
}

/// Joint-limit avoidance (Liegeois): w = sum(((q - q_mid) / (q_max - q_min))^2) / 14; the
/// clearance is the smallest distance of any joint to a bound (rad).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct JointLimitDistance;

impl Cost for JointLimitDistance {
    fn evaluate(&self, panda: &Panda, _: &Kinematics, q: &Vector7) -> CostEval {
        let l = &panda.limits;
        let mut value = 0.0;
        let mut gradient = Vector7::zeros();
        let mut clearance = f64::INFINITY;
        for i in 0..7 {
            let range = l.q_max[i] - l.q_min[i];
            let mid = 0.5 * (l.q_max[i] + l.q_min[i]);
            let x = (q[i] - mid) / range;
            value += x * x / 14.0;
            gradient[i] = 2.0 * x / (14.0 * range);
            clearance = clearance.min(q[i] - l.q_min[i]).min(l.q_max[i] - q[i]);
        }
        CostEval {
            value,
            gradient,
            clearance,
        }
    }
}

/// Singularity avoidance: w = -manipulability of the full 6-D TCP Jacobian, gradient by
/// central differences (14 extra kinematics evaluations); the clearance is the manipulability.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Manipulability;

impl Cost for Manipulability {
    fn evaluate(&self, panda: &Panda, kin: &Kinematics, q: &Vector7) -> CostEval {
        let task = TaskSelection::full();
        let m =
            |q: &Vector7| TaskJacobian::new(&panda.forward_kinematics(q), &task).manipulability();
        let value = TaskJacobian::new(kin, &task).manipulability();
        let h = 1e-6;
        let gradient = Vector7::from_fn(|i, _| {
            let (mut qp, mut qm) = (*q, *q);
            qp[i] += h;
            qm[i] -= h;
            -(m(&qp) - m(&qm)) / (2.0 * h)
        });
        CostEval {
            value: -value,
            gradient,
            clearance: value,
        }
    }
}
