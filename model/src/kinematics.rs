//! Forward kinematics, frame poses and velocities, point Jacobians and their time variation.

use nalgebra::{Isometry3, Matrix3, Matrix6xX, Vector3, Vector6};

use crate::data::Data;
use crate::error::ModelError;
use crate::model::{FrameId, JointMotion, Model};
use crate::spatial::{Motion, Transform};

/// In which frame a velocity, acceleration or Jacobian is given. Each variant is defined by a
/// point (where the linear part is taken) and a basis (the axes of both parts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReferenceFrame {
    /// Point: the frame (or point) itself; basis: the frame's own axes. The body twist.
    Local,
    /// Point: the world origin; basis: world axes. The spatial twist in Featherstone's sense
    /// (the same for every point of a body).
    World,
    /// Point: the frame (or point) itself; basis: world axes. `linear` is the velocity of the
    /// point in world coordinates, `angular` the angular velocity in world coordinates.
    LocalWorldAligned,
}

/// The result of [`forward_kinematics`]: a borrow of the filled workspace, through which frame
/// quantities are asked (so a Jacobian can only come from filled kinematics).
pub struct Kinematics<'a> {
    model: &'a Model,
    data: &'a mut Data,
}

/// Forward kinematics at configuration `q` (nq) with joint velocities `v` (nv): fills every
/// body's placement `world_X_body`, twist and velocity-product (bias) acceleration, and returns
/// the [`Kinematics`] borrow through which frames are queried. No allocation.
pub fn forward_kinematics<'a>(
    model: &'a Model,
    data: &'a mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<Kinematics<'a>, ModelError> {
    data.check(model)?;
    model.check_len("q (nq)", q, model.nq())?;
    model.check_len("v (nv)", v, model.nv())?;
    data.o_m_i[0] = Transform::identity();
    data.v[0] = Motion::zero();
    data.a[0] = Motion::zero();
    for k in 1..model.nbodies() {
        let par = model.parents[k];
        let motion = &model.motions[k];
        let x = motion.placement(&model.origins[k], q[k - 1]);
        data.li_m_i[k] = x;
        data.o_m_i[k] = data.o_m_i[par].compose(&x);
        let vj = scaled(&motion.subspace(), v[k - 1]);
        let vk = x.act_inv_motion(&data.v[par]) + vj;
        data.v[k] = vk;
        data.a[k] = x.act_inv_motion(&data.a[par]) + vk.cross_motion(&vj);
    }
    Ok(Kinematics { model, data })
}

#[inline]
pub(crate) fn scaled(m: &Motion, s: f64) -> Motion {
    Motion::new(m.linear * s, m.angular * s)
}

impl Kinematics<'_> {
    /// The model the kinematics were computed for.
    pub fn model(&self) -> &Model {
        self.model
    }

    /// `world_X_frame` as a transform (rotation matrix and translation).
    pub fn frame_placement(&self, f: FrameId) -> Transform {
        let frame = &self.model.frames[f.0];
        self.data.o_m_i[frame.body].compose(&frame.placement)
    }

    /// `world_T_frame`: the frame's pose in the world.
    pub fn frame_pose(&self, f: FrameId) -> Isometry3<f64> {
        self.frame_placement(f).to_isometry()
    }

    /// `p_w_frame`: position of the frame origin in world \[m\].
    pub fn frame_position(&self, f: FrameId) -> Vector3<f64> {
        self.frame_placement(f).trans
    }

    /// `R_w_frame`: rotation whose columns are the frame axes in world coordinates.
    pub fn frame_rotation(&self, f: FrameId) -> Matrix3<f64> {
        self.frame_placement(f).rot
    }

    /// Position in world of the point `p_f_point` (expressed in frame `f`) \[m\].
    pub fn point_position(&self, f: FrameId, p_f_point: &Vector3<f64>) -> Vector3<f64> {
        self.frame_placement(f).transform_point(p_f_point)
    }

    /// `body_X_point`: the point frame (origin at the point, axes of `f`) in its body frame.
    fn point_in_body(&self, f: FrameId, p_f_point: &Vector3<f64>) -> (usize, Transform) {
        let frame = &self.model.frames[f.0];
        let p = &frame.placement;
        (frame.body, Transform::new(p.rot, p.transform_point(p_f_point)))
    }

    /// Jacobian (6 x nv, linear rows first) of the point `p_f_point` (expressed in frame `f`)
    /// rigidly attached to frame `f`: `J v` is the point frame's velocity in `rf`. Columns of
    /// joints that do not move the frame are zero. `out` is resized to 6 x nv if it has another
    /// number of columns (that allocates once); otherwise nothing is allocated.
    pub fn point_jacobian(
        &mut self,
        f: FrameId,
        p_f_point: &Vector3<f64>,
        rf: ReferenceFrame,
        out: &mut Matrix6xX<f64>,
    ) {
        let nv = self.model.nv();
        if out.ncols() != nv {
            *out = Matrix6xX::zeros(nv);
        } else {
            out.fill(0.0);
        }
        let frame = &self.model.frames[f.0];
        let o_m_f = self.data.o_m_i[frame.body].compose(&frame.placement);
        let p_w = o_m_f.transform_point(p_f_point);
        let r_f_w = o_m_f.rot.transpose();
        let mut k = frame.body;
        while k != 0 {
            let o = &self.data.o_m_i[k];
            let (lin, ang) = match &self.model.motions[k] {
                JointMotion::Revolute(a) => {
                    let aw = o.rot * a;
                    (aw.cross(&(p_w - o.trans)), aw)
                }
                JointMotion::Prismatic(a) => (o.rot * a, Vector3::zeros()),
            };
            let (lin, ang) = match rf {
                ReferenceFrame::LocalWorldAligned => (lin, ang),
                ReferenceFrame::World => (lin + p_w.cross(&ang), ang),
                ReferenceFrame::Local => (r_f_w * lin, r_f_w * ang),
            };
            let mut col = out.column_mut(k - 1);
            col.fixed_rows_mut::<3>(0).copy_from(&lin);
            col.fixed_rows_mut::<3>(3).copy_from(&ang);
            k = self.model.parents[k];
        }
    }

    /// Jacobian of the frame origin; see [`Self::point_jacobian`].
    pub fn frame_jacobian(&mut self, f: FrameId, rf: ReferenceFrame, out: &mut Matrix6xX<f64>) {
        self.point_jacobian(f, &Vector3::zeros(), rf, out)
    }

    /// Velocity of the point `p_f_point` of frame `f` (linear first) in `rf`: equals
    /// `point_jacobian(f, p, rf) * v`.
    pub fn point_velocity(&self, f: FrameId, p_f_point: &Vector3<f64>, rf: ReferenceFrame) -> Vector6<f64> {
        let (body, b_m_p) = self.point_in_body(f, p_f_point);
        let v_b = &self.data.v[body];
        let o_m_b = &self.data.o_m_i[body];
        match rf {
            ReferenceFrame::Local => b_m_p.act_inv_motion(v_b).to_vector(),
            ReferenceFrame::LocalWorldAligned => {
                let vp = b_m_p.act_inv_motion(v_b);
                let r = o_m_b.rot * b_m_p.rot;
                Motion::new(r * vp.linear, r * vp.angular).to_vector()
            }
            ReferenceFrame::World => o_m_b.act_motion(v_b).to_vector(),
        }
    }

    /// Velocity of frame `f` (its origin) in `rf`, linear first: equals `J_f(rf) v`.
    pub fn frame_velocity(&self, f: FrameId, rf: ReferenceFrame) -> Vector6<f64> {
        self.point_velocity(f, &Vector3::zeros(), rf)
    }

    /// Acceleration bias `Jdot(q, v) v` of the point `p_f_point` of frame `f` (linear first):
    /// the time derivative of `J(q) v` along the motion, i.e. the point's acceleration when
    /// `qdd = 0`, so that the acceleration is `J qdd + Jdot v`. In `LocalWorldAligned` this is
    /// the classical acceleration of the point (linear) and the angular acceleration, in world
    /// axes — what the OSC needs for `ydd = J qdd + Jdot v`. In `Local` and `World` it is the
    /// derivative of the corresponding twist coordinates (Featherstone's spatial acceleration
    /// at the point in frame axes, resp. at the world origin in world axes).
    pub fn point_jdot_v(&self, f: FrameId, p_f_point: &Vector3<f64>, rf: ReferenceFrame) -> Vector6<f64> {
        let (body, b_m_p) = self.point_in_body(f, p_f_point);
        let a_b = &self.data.a[body];
        let o_m_b = &self.data.o_m_i[body];
        match rf {
            ReferenceFrame::Local => b_m_p.act_inv_motion(a_b).to_vector(),
            ReferenceFrame::LocalWorldAligned => {
                let vp = b_m_p.act_inv_motion(&self.data.v[body]);
                let ap = b_m_p.act_inv_motion(a_b);
                let classical = ap.linear + vp.angular.cross(&vp.linear);
                let r = o_m_b.rot * b_m_p.rot;
                Motion::new(r * classical, r * ap.angular).to_vector()
            }
            ReferenceFrame::World => o_m_b.act_motion(a_b).to_vector(),
        }
    }

    /// Twist of body `k` (0 = base) in its body frame.
    pub fn body_velocity(&self, body: usize) -> Motion {
        self.data.v[body]
    }

    /// `world_X_body` of body `k` (0 = base).
    pub fn body_placement(&self, body: usize) -> Transform {
        self.data.o_m_i[body]
    }
}
