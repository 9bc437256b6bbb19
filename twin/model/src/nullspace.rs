//! Task Jacobians of 1..6 rows, their pseudo-inverses and an orthonormal null-space basis.
//!
//! A task of m rows is stored padded to six rows (the used rows first, the rest zero) so that
//! every size shares one fixed-size code path and nothing allocates.

use std::f64::consts::PI;

use nalgebra::{Cholesky, Matrix6, Rotation3, SMatrix, Vector3, U6};
use serde::{Deserialize, Serialize};

use crate::{
    rotation_error, Kinematics, Matrix6x7, Matrix7, Matrix7x6, ModelError, Vector6, Vector7,
};

type Vec3Rows = [bool; 3];

/// Frame in which the task's angular rows are expressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TaskFrame {
    /// Base-aligned rows (the usual hand-guiding task).
    #[default]
    Base,
    /// Rows in the tool frame, so a rotation about a tool axis can be left free
    /// (the thesis's welding case frees the rotation about y_e, section 3.3).
    Tool,
}

/// Which of the six twist rows (vx, vy, vz, wx, wy, wz) the task constrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TaskSelection {
    /// Selected rows, linear first.
    pub rows: [bool; 6],
    /// Frame of the rows.
    pub frame: TaskFrame,
}

impl Default for TaskSelection {
    fn default() -> Self {
        Self::full()
    }
}

impl TaskSelection {
    /// All six rows, base frame: the end effector holds or follows a full twist.
    pub const fn full() -> Self {
        TaskSelection {
            rows: [true; 6],
            frame: TaskFrame::Base,
        }
    }

    /// The welding task of thesis section 3.3: five rows, rotation about the tool's y free.
    pub const fn welding() -> Self {
        TaskSelection {
            rows: [true, true, true, true, false, true],
            frame: TaskFrame::Tool,
        }
    }

    /// The rotation (base frame, axis times angle) from `current` to `reference` as far as the
    /// task constrains it. With exactly one tool axis's rotation free (the drill's spin, the
    /// welding tip's y), only that axis's tilt counts: the full error would carry the free spin,
    /// and the spin skews the tilt's direction by half its angle.
    pub fn orientation_error(
        &self,
        current: &Rotation3<f64>,
        reference: &Rotation3<f64>,
    ) -> Vector3<f64> {
        let free: Vec3Rows = [!self.rows[3], !self.rows[4], !self.rows[5]];
        match (self.frame, free) {
            (TaskFrame::Tool, [true, false, false])
            | (TaskFrame::Tool, [false, true, false])
            | (TaskFrame::Tool, [false, false, true]) => {
                let k = free.iter().position(|f| *f).unwrap_or(2);
                let axis = Vector3::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
                let a = current * axis;
                let b = reference * axis;
                let c = a.cross(&b);
                let sin = c.norm();
                if sin > 1e-12 {
                    c * (sin.atan2(a.dot(&b)) / sin)
                } else if a.dot(&b) < 0.0 {
                    // upside down: any axis normal to `a` turns it back
                    current * Vector3::from_fn(|i, _| if i == (k + 1) % 3 { PI } else { 0.0 })
                } else {
                    Vector3::zeros()
                }
            }
            _ => rotation_error(reference, current),
        }
    }

    /// Number of selected rows m; the null space has dimension 7 - m.
    pub fn dim(&self) -> usize {
        self.rows.iter().filter(|r| **r).count()
    }

    /// Checks that between 1 and 6 rows are selected.
    pub fn validate(&self) -> Result<(), ModelError> {
        match self.dim() {
            0 => Err(ModelError::TaskDimension(0)),
            _ => Ok(()),
        }
    }

    /// The task twist (padded to six, selected rows first) from a full base-frame twist.
    pub fn select_twist(&self, kin: &Kinematics, twist_base: &Vector6) -> Vector6 {
        let t = self.in_frame(kin, twist_base);
        let mut out = Vector6::zeros();
        let mut k = 0;
        for (i, used) in self.rows.iter().enumerate() {
            if *used {
                out[k] = t[i];
                k += 1;
            }
        }
        out
    }

    fn in_frame(&self, kin: &Kinematics, v: &Vector6) -> Vector6 {
        match self.frame {
            TaskFrame::Base => *v,
            TaskFrame::Tool => to_tool_frame(kin, v),
        }
    }
}

/// Rotates the linear and the angular row blocks of a base-frame twist or Jacobian into the
/// TCP frame.
fn to_tool_frame<const C: usize>(kin: &Kinematics, m: &SMatrix<f64, 6, C>) -> SMatrix<f64, 6, C> {
    let rt = kin.tcp.rotation.matrix().transpose();
    let mut out = SMatrix::<f64, 6, C>::zeros();
    out.fixed_rows_mut::<3>(0)
        .copy_from(&(rt * m.fixed_rows::<3>(0)));
    out.fixed_rows_mut::<3>(3)
        .copy_from(&(rt * m.fixed_rows::<3>(3)));
    out
}

/// The Jacobian of a task with `dim` rows, padded to six (thesis: J in R^{m x n}).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskJacobian {
    /// Selected rows first, then zero rows.
    pub matrix: Matrix6x7,
    /// Number of rows m (1..=6).
    pub dim: usize,
}

/// Orthonormal basis B of the null space of a task Jacobian, `J B = 0`, `B^T B = I`
/// (thesis (3.23)): its first `dim` columns, the rest zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NullSpaceBasis {
    pub columns: Matrix7,
    /// Null-space dimension r = 7 - m.
    pub dim: usize,
}

impl NullSpaceBasis {
    /// Column `i` (i < dim).
    #[inline]
    pub fn column(&self, i: usize) -> Vector7 {
        self.columns.column(i).into_owned()
    }

    /// B^T x, padded with zeros past `dim`.
    pub fn coefficients_of(&self, x: &Vector7) -> Vector7 {
        let mut out = self.columns.tr_mul(x);
        for i in self.dim..7 {
            out[i] = 0.0;
        }
        out
    }

    /// Projector onto the null space, B B^T = I - J+ J for a full-rank J.
    pub fn projector(&self) -> Matrix7 {
        let mut p = Matrix7::zeros();
        for i in 0..self.dim {
            let c = self.columns.column(i);
            p += c * c.transpose();
        }
        p
    }
}

impl TaskJacobian {
    /// Selects the task rows of the TCP Jacobian of `kin`.
    pub fn new(kin: &Kinematics, task: &TaskSelection) -> Self {
        Self::from_full(kin, &kin.jacobian(), task)
    }

    /// Selects the task rows of an already computed base-aligned TCP Jacobian.
    pub fn from_full(kin: &Kinematics, full: &Matrix6x7, task: &TaskSelection) -> Self {
        let j = match task.frame {
            TaskFrame::Base => *full,
            TaskFrame::Tool => to_tool_frame(kin, full),
        };
        let mut matrix = Matrix6x7::zeros();
        let mut k = 0;
        for (i, used) in task.rows.iter().enumerate() {
            if *used {
                matrix.set_row(k, &j.row(i));
                k += 1;
            }
        }
        TaskJacobian { matrix, dim: k }
    }

    /// `J J^T + lambda^2 I` on the used block, identity on the padding, so one 6x6 Cholesky
    /// serves every task size.
    fn gram(&self, lambda: f64) -> Matrix6<f64> {
        let mut g = self.matrix * self.matrix.transpose();
        for i in 0..6 {
            if i < self.dim {
                g[(i, i)] += lambda * lambda;
            } else {
                g[(i, i)] = 1.0;
            }
        }
        g
    }

    /// Manipulability `sqrt(det(J J^T))` (Yoshikawa), zero at a singularity.
    pub fn manipulability(&self) -> f64 {
        match Cholesky::<f64, U6>::new(self.gram(0.0)) {
            Some(ch) => ch
                .l_dirty()
                .diagonal()
                .iter()
                .take(self.dim)
                .product::<f64>()
                .abs(),
            None => 0.0,
        }
    }

    /// Right pseudo-inverse `J+ = J^T (J J^T)^-1` (7x6, padding columns zero).
    /// Errs near a singularity, where [`Self::damped_pseudo_inverse`] is the tool.
    pub fn pseudo_inverse(&self) -> Result<Matrix7x6, ModelError> {
        let m = self.manipulability();
        if m < 1e-9 {
            return Err(ModelError::Singular { manipulability: m });
        }
        Ok(self.damped_pseudo_inverse(0.0))
    }

    /// Damped least-squares inverse `J^T (J J^T + lambda^2 I)^-1`: bounded joint velocities
    /// near singular poses at the price of a task error of order lambda^2.
    pub fn damped_pseudo_inverse(&self, lambda: f64) -> Matrix7x6 {
        let g = self.gram(lambda);
        match Cholesky::<f64, U6>::new(g) {
            Some(ch) => {
                // (G^-1 J)^T = J^T G^-1 because G is symmetric
                let x = ch.solve(&self.matrix);
                x.transpose()
            }
            None => Matrix7x6::zeros(),
        }
    }

    /// Orthonormal basis of the null space (thesis (3.23)), from a Householder QR of the padded
    /// `J^T`: Q's columns past the first m span the orthogonal complement of J's rows.
    pub fn null_space_basis(&self) -> NullSpaceBasis {
        let mut jt = Matrix7::zeros();
        jt.fixed_view_mut::<7, 6>(0, 0)
            .copy_from(&self.matrix.transpose());
        let q = jt.qr().q();
        let r = 7 - self.dim;
        let mut columns = Matrix7::zeros();
        for i in 0..r {
            columns.set_column(i, &q.column(self.dim + i));
        }
        NullSpaceBasis { columns, dim: r }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Panda, Q_READY};

    #[test]
    fn a_free_tool_axis_spin_is_no_orientation_error_and_its_tilt_is() {
        let drill = TaskSelection {
            rows: [true, true, true, true, true, false],
            frame: TaskFrame::Tool,
        };
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        // spun about its own z by 2 rad: nothing to correct
        let spun = r * Rotation3::from_axis_angle(&Vector3::z_axis(), 2.0);
        assert!(drill.orientation_error(&spun, &r).norm() < 1e-12);
        // and tilted by 0.1 rad about its x: exactly that tilt, whatever the spin
        let tilted = spun * Rotation3::from_axis_angle(&Vector3::x_axis(), 0.1);
        let e = drill.orientation_error(&tilted, &r);
        assert!((e.norm() - 0.1).abs() < 1e-12, "{e}");
        // the error turns the current tool axis onto the reference's
        let z = tilted * Vector3::z();
        let turned = Rotation3::new(e) * z;
        assert!((turned - r * Vector3::z()).norm() < 1e-12);
        // a full task sees the spin
        let full = TaskSelection::full();
        assert!((full.orientation_error(&spun, &r).norm() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn pseudo_inverse_is_a_right_inverse() {
        let panda = Panda::default();
        let kin = panda.forward_kinematics(&Vector7::from(Q_READY));
        for task in [TaskSelection::full(), TaskSelection::welding()] {
            let tj = TaskJacobian::new(&kin, &task);
            let pinv = tj.pseudo_inverse().unwrap();
            let jj = tj.matrix * pinv;
            for i in 0..tj.dim {
                for k in 0..tj.dim {
                    let e = if i == k { 1.0 } else { 0.0 };
                    assert!((jj[(i, k)] - e).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn empty_task_is_rejected() {
        let t = TaskSelection {
            rows: [false; 6],
            frame: TaskFrame::Base,
        };
        assert_eq!(t.validate(), Err(ModelError::TaskDimension(0)));
    }
}
