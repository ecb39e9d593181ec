//! Spatial algebra (Featherstone, "Rigid Body Dynamics Algorithms", ch. 2), **linear part first**.
//!
//! Every spatial vector has a named `linear` and `angular` part; when packed into a
//! [`Vector6`] (or a 6 x 6 matrix) rows 0..3 are linear and 3..6 angular, as in the rest of
//! palmflow. A [`Motion`] (twist or spatial acceleration) expressed in a frame is taken at that
//! frame's origin: `linear` is the velocity of the point coinciding with the origin, `angular`
//! the angular velocity, both in that frame's axes. A [`Force`] (wrench) likewise: `linear` is
//! the force, `angular` the moment about the origin.
//!
//! All types are small `Copy` values of fixed-size nalgebra types: nothing here allocates.

use nalgebra::{Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6};

/// `skew(v) * x == v.cross(&x)`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation of URDF `rpy` (fixed axes roll about x, then pitch about y, then yaw about z):
/// `R = Rz(yaw) * Ry(pitch) * Rx(roll)`.
pub fn rotation_from_rpy(rpy: &[f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Rotation by `angle` (rad) about the unit axis `axis` (Rodrigues).
#[inline]
pub fn rotation_about_axis(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    Matrix3::new(
        c + t * x * x,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        c + t * y * y,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        c + t * z * z,
    )
}

/// Rigid transform `a_X_b`: the placement of frame `b` in frame `a`, so that a point maps as
/// `p_a = rot * p_b + trans` (`rot` has the axes of `b` as columns, in `a` coordinates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// `R_a_b`, 3 x 3 rotation.
    pub rot: Matrix3<f64>,
    /// `p_a_b`, position of `b`'s origin in `a` \[m\].
    pub trans: Vector3<f64>,
}

impl Default for Transform {
    fn default() -> Self {
        Self::identity()
    }
}

impl Transform {
    /// The identity transform.
    pub fn identity() -> Self {
        Self { rot: Matrix3::identity(), trans: Vector3::zeros() }
    }

    /// A transform from a rotation and a translation.
    pub fn new(rot: Matrix3<f64>, trans: Vector3<f64>) -> Self {
        Self { rot, trans }
    }

    /// A URDF `<origin xyz rpy>`.
    pub fn from_xyz_rpy(xyz: &[f64; 3], rpy: &[f64; 3]) -> Self {
        Self { rot: rotation_from_rpy(rpy), trans: Vector3::new(xyz[0], xyz[1], xyz[2]) }
    }

    /// `a_X_b * b_X_c = a_X_c`.
    #[inline]
    pub fn compose(&self, other: &Transform) -> Transform {
        Transform { rot: self.rot * other.rot, trans: self.rot * other.trans + self.trans }
    }

    /// `b_X_a` from `a_X_b`.
    #[inline]
    pub fn inverse(&self) -> Transform {
        let rt = self.rot.transpose();
        Transform { rot: rt, trans: -(rt * self.trans) }
    }

    /// `p_a = R p_b + t`.
    #[inline]
    pub fn transform_point(&self, p_b: &Vector3<f64>) -> Vector3<f64> {
        self.rot * p_b + self.trans
    }

    /// A motion expressed in `b` (at `b`'s origin), re-expressed in `a` (at `a`'s origin).
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let angular = self.rot * m.angular;
        Motion { linear: self.rot * m.linear + self.trans.cross(&angular), angular }
    }

    /// A motion expressed in `a`, re-expressed in `b` (inverse of [`Self::act_motion`]).
    #[inline]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        let rt = self.rot.transpose();
        Motion { linear: rt * (m.linear - self.trans.cross(&m.angular)), angular: rt * m.angular }
    }

    /// A force expressed in `b`, re-expressed in `a`.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let linear = self.rot * f.linear;
        Force { angular: self.rot * f.angular + self.trans.cross(&linear), linear }
    }

    /// A force expressed in `a`, re-expressed in `b` (inverse of [`Self::act_force`]).
    #[inline]
    pub fn act_inv_force(&self, f: &Force) -> Force {
        let rt = self.rot.transpose();
        Force { linear: rt * f.linear, angular: rt * (f.angular - self.trans.cross(&f.linear)) }
    }

    /// The 6 x 6 matrix `b_X_a` mapping motions in `a` to motions in `b` (linear first),
    /// i.e. the matrix of [`Self::act_inv_motion`]. Its transpose maps forces in `b` to `a`.
    pub fn inv_motion_matrix(&self) -> Matrix6<f64> {
        let rt = self.rot.transpose();
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-(rt * skew(&self.trans))));
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
        x
    }

    /// As an nalgebra isometry (rotation converted to a unit quaternion).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let r = Rotation3::from_matrix_unchecked(self.rot);
        Isometry3::from_parts(Translation3::from(self.trans), UnitQuaternion::from_rotation_matrix(&r))
    }
}

/// A spatial motion vector (twist or spatial acceleration); see the module doc.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Motion {
    /// Linear part \[m/s or m/s^2\].
    pub linear: Vector3<f64>,
    /// Angular part \[rad/s or rad/s^2\].
    pub angular: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    #[inline]
    pub fn zero() -> Self {
        Self { linear: Vector3::zeros(), angular: Vector3::zeros() }
    }

    /// From its parts.
    #[inline]
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// Motion cross product `self x m` (Featherstone's `crm`).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// Force cross product `self x* f` (Featherstone's `crf`).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    /// Power pairing `f . m`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.linear.dot(&f.linear) + self.angular.dot(&f.angular)
    }

    /// Packed, linear first.
    #[inline]
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(self.linear.x, self.linear.y, self.linear.z, self.angular.x, self.angular.y, self.angular.z)
    }

    /// From a packed vector, linear first.
    #[inline]
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self { linear: Vector3::new(v[0], v[1], v[2]), angular: Vector3::new(v[3], v[4], v[5]) }
    }

    /// `self + s * other`.
    #[inline]
    pub fn add_scaled(&self, other: &Motion, s: f64) -> Motion {
        Motion { linear: self.linear + other.linear * s, angular: self.angular + other.angular * s }
    }
}

impl std::ops::Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion { linear: self.linear + o.linear, angular: self.angular + o.angular }
    }
}

/// A spatial force vector (wrench); see the module doc.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Force {
    /// Force \[N\].
    pub linear: Vector3<f64>,
    /// Moment about the frame origin \[N m\].
    pub angular: Vector3<f64>,
}

impl Force {
    /// The zero force.
    #[inline]
    pub fn zero() -> Self {
        Self { linear: Vector3::zeros(), angular: Vector3::zeros() }
    }

    /// Packed, linear first.
    #[inline]
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(self.linear.x, self.linear.y, self.linear.z, self.angular.x, self.angular.y, self.angular.z)
    }

    /// From a packed vector, linear first.
    #[inline]
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self { linear: Vector3::new(v[0], v[1], v[2]), angular: Vector3::new(v[3], v[4], v[5]) }
    }
}

impl std::ops::Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force { linear: self.linear + o.linear, angular: self.angular + o.angular }
    }
}

impl std::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

/// Spatial inertia of a rigid body expressed in some frame: mass, centre of mass and rotational
/// inertia about the centre of mass (in that frame's axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass \[kg\].
    pub mass: f64,
    /// Centre of mass in the frame \[m\].
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in the frame's axes \[kg m^2\].
    pub inertia_com: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// The inertia of nothing.
    #[inline]
    pub fn zero() -> Self {
        Self { mass: 0.0, com: Vector3::zeros(), inertia_com: Matrix3::zeros() }
    }

    /// From its parts.
    pub fn new(mass: f64, com: Vector3<f64>, inertia_com: Matrix3<f64>) -> Self {
        Self { mass, com, inertia_com }
    }

    /// `I * m`: the momentum of a body with this inertia moving with twist `m`.
    #[inline]
    pub fn mul_motion(&self, m: &Motion) -> Force {
        let v_com = m.linear + m.angular.cross(&self.com);
        let linear = v_com * self.mass;
        Force { angular: self.inertia_com * m.angular + self.com.cross(&linear), linear }
    }

    /// The same body expressed in frame `a`, given `a_X_b` and this inertia expressed in `b`.
    #[inline]
    pub fn transformed(&self, a_x_b: &Transform) -> Inertia {
        Inertia {
            mass: self.mass,
            com: a_x_b.transform_point(&self.com),
            inertia_com: a_x_b.rot * self.inertia_com * a_x_b.rot.transpose(),
        }
    }

    /// Inertia of the union of two bodies expressed in the same frame (parallel-axis theorem).
    #[inline]
    pub fn combined(&self, other: &Inertia) -> Inertia {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertia { mass: 0.0, com: Vector3::zeros(), inertia_com: self.inertia_com + other.inertia_com };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        // I = I1 + I2 + m1 m2 / m * (|d|^2 E - d d^T), d = c1 - c2.
        let d = self.com - other.com;
        let k = self.mass * other.mass / mass;
        let parallel = (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * k;
        Inertia { mass, com, inertia_com: self.inertia_com + other.inertia_com + parallel }
    }

    /// Rotational inertia about the frame origin (not the centre of mass).
    pub fn inertia_about_origin(&self) -> Matrix3<f64> {
        let c = self.com;
        self.inertia_com + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * self.mass
    }

    /// The 6 x 6 spatial inertia matrix (linear first): `[f; n] = M [v; w]`.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let m = self.mass;
        let cx = skew(&self.com);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * m));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-cx * m));
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(cx * m));
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&(self.inertia_com - cx * cx * m));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_transform() -> Transform {
        Transform::from_xyz_rpy(&[0.3, -0.2, 0.5], &[0.4, -1.1, 2.0])
    }

    #[test]
    fn rpy_is_rz_ry_rx() {
        let rpy = [0.4, -1.1, 2.0];
        let r = rotation_from_rpy(&rpy);
        let expected = rotation_about_axis(&Vector3::z(), rpy[2])
            * rotation_about_axis(&Vector3::y(), rpy[1])
            * rotation_about_axis(&Vector3::x(), rpy[0]);
        assert!((r - expected).norm() < 1e-14);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
    }

    #[test]
    fn motion_and_force_transforms_are_inverse_and_dual() {
        let x = sample_transform();
        let m = Motion::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(-0.5, 0.2, 0.9));
        let f = Force { linear: Vector3::new(0.3, -1.0, 2.0), angular: Vector3::new(0.1, 0.7, -0.4) };
        let back = x.act_inv_motion(&x.act_motion(&m));
        assert!((back.to_vector() - m.to_vector()).norm() < 1e-14);
        let backf = x.act_inv_force(&x.act_force(&f));
        assert!((backf.to_vector() - f.to_vector()).norm() < 1e-14);
        // Power is frame independent.
        let p_b = m.dot(&f);
        let p_a = x.act_motion(&m).dot(&x.act_force(&f));
        assert!((p_a - p_b).abs() < 1e-13);
        // Matrix form agrees with the function.
        let xm = x.inv_motion_matrix();
        let ma = x.act_motion(&m);
        assert!((xm * ma.to_vector() - m.to_vector()).norm() < 1e-14);
        assert!((xm.transpose() * f.to_vector() - x.act_force(&f).to_vector()).norm() < 1e-14);
    }

    #[test]
    fn inertia_matrix_matches_mul_and_transform() {
        let inertia = Inertia::new(
            2.5,
            Vector3::new(0.1, -0.05, 0.2),
            Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2),
        );
        let m = Motion::new(Vector3::new(0.4, -0.3, 0.8), Vector3::new(1.0, 0.5, -0.7));
        let f = inertia.mul_motion(&m);
        assert!((inertia.to_matrix() * m.to_vector() - f.to_vector()).norm() < 1e-14);
        // Transforming the inertia commutes with transforming motion and force.
        let x = sample_transform();
        let ia = inertia.transformed(&x);
        let fa = ia.mul_motion(&x.act_motion(&m));
        assert!((fa.to_vector() - x.act_force(&f).to_vector()).norm() < 1e-13);
        // Combining with nothing changes nothing; combining two halves gives the whole.
        let half = Inertia::new(1.25, inertia.com, inertia.inertia_com * 0.5);
        let whole = half.combined(&half);
        assert!((whole.to_matrix() - inertia.to_matrix()).norm() < 1e-14);
        let z = inertia.combined(&Inertia::zero());
        assert!((z.to_matrix() - inertia.to_matrix()).norm() < 1e-14);
    }

    #[test]
    fn combined_inertia_equals_sum_of_matrices() {
        let a = Inertia::new(1.0, Vector3::new(0.2, 0.0, 0.1), Matrix3::from_diagonal(&Vector3::new(0.1, 0.2, 0.3)));
        let b =
            Inertia::new(3.0, Vector3::new(-0.1, 0.4, 0.0), Matrix3::from_diagonal(&Vector3::new(0.05, 0.02, 0.04)));
        let c = a.combined(&b);
        assert!((c.to_matrix() - (a.to_matrix() + b.to_matrix())).norm() < 1e-14);
    }
}
