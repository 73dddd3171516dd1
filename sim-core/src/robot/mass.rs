//! Rigid-body mass properties and how they combine when fixed joints are merged.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// Mass, centre of mass and inertia about the centre of mass, all expressed in one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MassProps {
    pub mass: f64,
    pub com: Vector3<f64>,
    /// Inertia tensor about `com`, axes of the owning frame.
    pub inertia: Matrix3<f64>,
}

impl MassProps {
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The same body seen from a frame in which the body's frame sits at `pose`.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        Self {
            mass: self.mass,
            com: (pose * nalgebra::Point3::from(self.com)).coords,
            inertia: r.matrix() * self.inertia * r.matrix().transpose(),
        }
    }

    /// Combines two bodies expressed in the same frame (parallel-axis theorem).
    pub fn combine(&self, other: &Self) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self::zero();
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shifted = |p: &Self| {
            let d = p.com - com;
            p.inertia + p.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
        };
        Self {
            mass,
            com,
            inertia: shifted(self) + shifted(other),
        }
    }

    /// Checks that the inertia could belong to a physical body: symmetric positive definite
    /// and obeying the triangle inequality on its principal moments.
    pub fn check_physical(&self) -> Result<(), String> {
        if self.mass < 0.0 {
            return Err(format!("negative mass {}", self.mass));
        }
        if self.mass == 0.0 {
            return Ok(());
        }
        let eig = self.inertia.symmetric_eigen().eigenvalues;
        let tol = 1e-12;
        if eig.iter().any(|&e| e <= 0.0) {
            return Err(format!(
                "inertia is not positive definite (principal moments {:.3e}, {:.3e}, {:.3e})",
                eig[0], eig[1], eig[2]
            ));
        }
        let (a, b, c) = (eig[0], eig[1], eig[2]);
        if a + b < c - tol || a + c < b - tol || b + c < a - tol {
            return Err(format!(
                "principal moments {a:.3e}, {b:.3e}, {c:.3e} violate the triangle inequality"
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn point(mass: f64, at: [f64; 3]) -> MassProps {
        MassProps {
            mass,
            com: Vector3::from(at),
            inertia: Matrix3::zeros(),
        }
    }

    #[test]
    fn two_point_masses_give_dumbbell_inertia() {
        // Hand computation: 1 kg at x = -1 and 3 kg at x = +1 -> com at x = 0.5;
        // I_yy = I_zz = 1*1.5^2 + 3*0.5^2 = 3.0, I_xx = 0.
        let c = point(1.0, [-1.0, 0.0, 0.0]).combine(&point(3.0, [1.0, 0.0, 0.0]));
        assert_eq!(c.mass, 4.0);
        assert!((c.com - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
        assert!((c.inertia[(1, 1)] - 3.0).abs() < 1e-12);
        assert!((c.inertia[(2, 2)] - 3.0).abs() < 1e-12);
        assert!(c.inertia[(0, 0)].abs() < 1e-12);
    }

    #[test]
    fn rotated_box_inertia_rotates() {
        let b = MassProps {
            mass: 2.0,
            com: Vector3::new(0.1, 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0)),
        };
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let t = b.transformed(&pose);
        assert!((t.com - Vector3::new(0.0, 0.1, 1.0)).norm() < 1e-12);
        // A quarter turn about z swaps the x and y moments.
        assert!((t.inertia[(0, 0)] - 2.0).abs() < 1e-12);
        assert!((t.inertia[(1, 1)] - 1.0).abs() < 1e-12);
        assert!((t.inertia[(2, 2)] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn non_physical_inertia_is_refused() {
        let mut p = point(1.0, [0.0; 3]);
        p.inertia = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert!(p
            .check_physical()
            .unwrap_err()
            .contains("positive definite"));
        p.inertia = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 5.0));
        assert!(p.check_physical().unwrap_err().contains("triangle"));
    }
}
