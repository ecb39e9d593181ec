//! Free rigid bodies (the tray): state, mass properties and the contact-free velocity update.
//!
//! State: COM position `p_w_com`, orientation `r_w_b` (unit quaternion, world from body),
//! COM velocity `v_w_com` and body-frame angular momentum `pi_b = I_b omega_b`.
//! The rotation is integrated with the Lie-group midpoint scheme of Simo and Wong (1991):
//! `pi_b(k+1) = exp(-h [Omega]) pi_b(k)`, `R(k+1) = R(k) exp(h [Omega])` with
//! `Omega = I_b^-1 (pi_b(k) + pi_b(k+1)) / 2`, which conserves the kinetic energy and the world
//! angular momentum `R pi_b` of a torque-free body exactly (up to the fixed-point tolerance).

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// Mass properties of a rigid body in its own (link) frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProperties {
    /// Mass [kg], > 0.
    pub mass: f64,
    /// Centre of mass in the body frame [m].
    pub p_b_com: Vector3<f64>,
    /// Rotational inertia about the COM, body axes [kg m^2], symmetric positive definite.
    pub inertia_com_b: Matrix3<f64>,
}

impl MassProperties {
    /// Uniform solid cylinder (axis z) centred on the origin.
    pub fn solid_cylinder(mass: f64, radius: f64, height: f64) -> MassProperties {
        let ixx = mass * (3.0 * radius * radius + height * height) / 12.0;
        MassProperties {
            mass,
            p_b_com: Vector3::zeros(),
            inertia_com_b: Matrix3::from_diagonal(&Vector3::new(ixx, ixx, 0.5 * mass * radius * radius)),
        }
    }

    /// Uniform solid box with full extents `size` centred on the origin.
    pub fn solid_box(mass: f64, size: Vector3<f64>) -> MassProperties {
        let (x2, y2, z2) = (size.x * size.x, size.y * size.y, size.z * size.z);
        MassProperties {
            mass,
            p_b_com: Vector3::zeros(),
            inertia_com_b: Matrix3::from_diagonal(&Vector3::new(
                mass * (y2 + z2) / 12.0,
                mass * (x2 + z2) / 12.0,
                mass * (x2 + y2) / 12.0,
            )),
        }
    }

    /// Composite of `self` and a point mass `m` at `p_b` (body frame).
    pub fn with_point_mass(&self, m: f64, p_b: &Vector3<f64>) -> MassProperties {
        self.combine(&MassProperties { mass: m, p_b_com: *p_b, inertia_com_b: Matrix3::zeros() })
    }

    /// Composite rigid body of two mass distributions expressed in the same frame.
    pub fn combine(&self, o: &MassProperties) -> MassProperties {
        let mass = self.mass + o.mass;
        let com = (self.p_b_com * self.mass + o.p_b_com * o.mass) / mass;
        let shift = |m: f64, d: Vector3<f64>| (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * m;
        MassProperties {
            mass,
            p_b_com: com,
            inertia_com_b: self.inertia_com_b
                + shift(self.mass, self.p_b_com - com)
                + o.inertia_com_b
                + shift(o.mass, o.p_b_com - com),
        }
    }
}

/// A free-floating rigid body and its per-step scratch.
#[derive(Clone, Debug)]
pub(crate) struct FreeBody {
    pub props: MassProperties,
    pub inv_mass: f64,
    pub inv_inertia_b: Matrix3<f64>,
    pub p_w_com: Vector3<f64>,
    pub r_w_b: UnitQuaternion<f64>,
    pub v_w_com: Vector3<f64>,
    pub pi_b: Vector3<f64>,
    // Scratch of the current step.
    /// World inverse inertia at the start of the step.
    pub inv_inertia_w: Matrix3<f64>,
    /// Angular momentum after the contact-free update (body frame).
    pub pi_b_free: Vector3<f64>,
}

impl FreeBody {
    pub fn new(
        props: MassProperties,
        x_w_b: &Isometry3<f64>,
        v_w_origin: &Vector3<f64>,
        w_w: &Vector3<f64>,
    ) -> FreeBody {
        let r_w_b = x_w_b.rotation;
        let p_w_com = x_w_b * nalgebra::Point3::from(props.p_b_com);
        let inv_inertia_b = props.inertia_com_b.try_inverse().expect("inertia validated positive definite");
        let w_b = r_w_b.inverse() * w_w;
        let v_w_com = v_w_origin + w_w.cross(&(p_w_com.coords - x_w_b.translation.vector));
        FreeBody {
            props,
            inv_mass: 1.0 / props.mass,
            inv_inertia_b,
            p_w_com: p_w_com.coords,
            r_w_b,
            v_w_com,
            pi_b: props.inertia_com_b * w_b,
            inv_inertia_w: Matrix3::identity(),
            pi_b_free: Vector3::zeros(),
        }
    }

    /// World pose of the body (link) frame.
    pub fn pose(&self) -> Isometry3<f64> {
        let p = self.p_w_com - self.r_w_b * self.props.p_b_com;
        Isometry3::from_parts(Translation3::from(p), self.r_w_b)
    }

    /// Angular velocity [rad/s, world].
    pub fn omega_w(&self) -> Vector3<f64> {
        self.r_w_b * (self.inv_inertia_b * self.pi_b)
    }

    /// Velocity of the body-frame origin [m/s, world].
    pub fn v_w_origin(&self) -> Vector3<f64> {
        let w = self.omega_w();
        let p_o = self.pose().translation.vector;
        self.v_w_com + w.cross(&(p_o - self.p_w_com))
    }

    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.props.mass * self.v_w_com.norm_squared() + 0.5 * self.pi_b.dot(&(self.inv_inertia_b * self.pi_b))
    }

    /// Angular momentum about the COM [world].
    pub fn angular_momentum_w(&self) -> Vector3<f64> {
        self.r_w_b * self.pi_b
    }

    /// Contact-free update over `h` with gravity `g` and an external wrench (force at the COM,
    /// torque about it, world). Returns the COM velocity and the world angular velocity that
    /// advance the pose over the step (before contact impulses).
    pub fn free_velocity(
        &mut self,
        h: f64,
        g: &Vector3<f64>,
        f_w: &Vector3<f64>,
        tau_w: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let r = self.r_w_b.to_rotation_matrix();
        self.inv_inertia_w = r * self.inv_inertia_b * r.transpose();
        let v = self.v_w_com + (g + f_w * self.inv_mass) * h;
        let pi0 = self.pi_b + r.transpose() * tau_w * h;
        let mut pi1 = pi0;
        let mut omega = self.inv_inertia_b * pi0;
        for _ in 0..50 {
            omega = self.inv_inertia_b * ((pi0 + pi1) * 0.5);
            // exp(-h [omega]) pi0: rotate pi0 by -h |omega| about omega.
            let next = UnitQuaternion::from_scaled_axis(-omega * h) * pi0;
            let done = (next - pi1).norm() <= 1e-15 * (1.0 + pi0.norm());
            pi1 = next;
            if done {
                break;
            }
        }
        self.pi_b_free = pi1;
        (v, r * omega)
    }

    /// Advances the pose with the post-contact velocities and adds the contact angular impulse
    /// `dl_w` (world, about the COM) to the momentum.
    pub fn integrate(&mut self, h: f64, v_w: &Vector3<f64>, w_adv_w: &Vector3<f64>, dl_w: &Vector3<f64>) {
        self.v_w_com = *v_w;
        self.p_w_com += v_w * h;
        self.r_w_b = UnitQuaternion::from_scaled_axis(w_adv_w * h) * self.r_w_b;
        self.r_w_b.renormalize();
        let l_w = self.r_w_b * self.pi_b_free + dl_w;
        self.pi_b = self.r_w_b.inverse() * l_w;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composite_inertia_matches_parallel_axis() {
        let a = MassProperties::solid_box(2.0, Vector3::new(0.1, 0.2, 0.3));
        let c = a.with_point_mass(1.0, &Vector3::new(0.3, 0.0, 0.0));
        assert!((c.p_b_com.x - 0.1).abs() < 1e-15);
        // Izz about the new COM: box Izz + 2*0.1^2 + 1*0.2^2.
        let izz = 2.0 * (0.01 + 0.04) / 12.0 + 2.0 * 0.01 + 0.04;
        assert!((c.inertia_com_b[(2, 2)] - izz).abs() < 1e-14);
    }
}
