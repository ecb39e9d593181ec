//! The torque-controlled arm: joint state, dynamics from `palmflow_model`, inverse kinematics for
//! the initial configuration.
//!
//! Per step (h): `M(q) (v_free - v) = h (tau - b(q, v))` with `M` from [`crba`] (armature included)
//! and `b = C v + g` from [`nonlinear_effects`]; contact and joint-limit impulses then add
//! `M^-1 J^T lambda`, and `q += h v` (semi-implicit Euler).

use nalgebra::{Cholesky, Const, Isometry3, Matrix6xX, SMatrix, UnitQuaternion, Vector3, Vector6};
use palmflow_model::{Data, FrameId, Model, ReferenceFrame, crba, forward_kinematics, nonlinear_effects};

use crate::solver::{ArmVec, NV};

pub(crate) type ArmMat = SMatrix<f64, NV, NV>;

pub(crate) struct Arm {
    pub model: Model,
    pub data: Data,
    pub q: ArmVec,
    pub v: ArmVec,
    /// Torque applied in the last step [N m] (what the joint torque sensors read).
    pub tau: ArmVec,
    pub lower: ArmVec,
    pub upper: ArmVec,
    /// Frames that carry collision geometry (index = `Owner::Link` index).
    pub geom_frames: Vec<FrameId>,
    /// World pose of each geom frame at the start of the current step.
    pub frame_poses: Vec<Isometry3<f64>>,
    /// Frame Jacobian (6 x 7, LocalWorldAligned, linear rows first) of each geom frame.
    pub frame_jacs: Vec<SMatrix<f64, 6, NV>>,
    /// The EE frame (`ee_disk`).
    pub ee_frame: FrameId,
    pub chol: Option<Cholesky<f64, Const<NV>>>,
    pub jac: Matrix6xX<f64>,
    /// Joint acceleration of the last step, (v_next - v) / h [rad/s^2].
    pub qdd: ArmVec,
}

impl Arm {
    pub fn new(model: Model, q: ArmVec, geom_frames: Vec<FrameId>, ee_frame: FrameId) -> Arm {
        let data = Data::new(&model);
        let lim = model.limits();
        let lower = ArmVec::from_column_slice(&lim.lower);
        let upper = ArmVec::from_column_slice(&lim.upper);
        let n = geom_frames.len();
        Arm {
            data,
            q,
            v: ArmVec::zeros(),
            tau: ArmVec::zeros(),
            lower,
            upper,
            geom_frames,
            frame_poses: vec![Isometry3::identity(); n],
            frame_jacs: vec![SMatrix::zeros(); n],
            ee_frame,
            chol: None,
            jac: Matrix6xX::zeros(model.nv()),
            qdd: ArmVec::zeros(),
            model,
        }
    }

    /// Contact-free velocity `v + h M^-1 (tau - b)`; also refreshes the geom frame poses and the
    /// Cholesky factor of `M` used for `M^-1 J^T`.
    pub fn free_velocity(&mut self, h: f64, tau: &ArmVec) -> ArmVec {
        let q = self.q;
        let v = self.v;
        let m = crba(&self.model, &mut self.data, q.as_slice()).expect("dimensions checked at setup");
        let m = ArmMat::from_fn(|i, j| m[(i, j)]);
        let b = nonlinear_effects(&self.model, &mut self.data, q.as_slice(), v.as_slice())
            .expect("dimensions checked at setup");
        let b = ArmVec::from_fn(|i, _| b[i]);
        let chol = Cholesky::new(m).expect("mass matrix is positive definite");
        let acc = chol.solve(&(tau - b));
        self.chol = Some(chol);
        let mut kin = forward_kinematics(&self.model, &mut self.data, q.as_slice(), v.as_slice())
            .expect("dimensions checked at setup");
        for (i, f) in self.geom_frames.iter().enumerate() {
            self.frame_poses[i] = kin.frame_pose(*f);
            kin.frame_jacobian(*f, ReferenceFrame::LocalWorldAligned, &mut self.jac);
            self.frame_jacs[i] = SMatrix::<f64, 6, NV>::from_fn(|r, c| self.jac[(r, c)]);
        }
        self.tau = *tau;
        v + acc * h
    }

    /// Linear Jacobian (3 x 7, world axes) of the world point `p_w` rigidly attached to geom frame
    /// `i`, at the state of the current step.
    /// `v_p = v_f + w x (p - o_f)`, so `J_p = J_v - [p - o_f]x J_w`.
    pub fn point_jacobian(&self, i: usize, p_w: &Vector3<f64>) -> SMatrix<f64, 3, NV> {
        let r = p_w - self.frame_poses[i].translation.vector;
        let j = &self.frame_jacs[i];
        let jv = j.fixed_rows::<3>(0);
        let jw = j.fixed_rows::<3>(3);
        jv - r.cross_matrix() * jw
    }

    pub fn minv(&self, jt: &SMatrix<f64, NV, 3>) -> SMatrix<f64, NV, 3> {
        self.chol.as_ref().expect("free_velocity called first").solve(jt)
    }

    pub fn ee_pose(&mut self) -> Isometry3<f64> {
        let (q, v) = (self.q, self.v);
        let kin = forward_kinematics(&self.model, &mut self.data, q.as_slice(), v.as_slice())
            .expect("dimensions checked at setup");
        kin.frame_pose(self.ee_frame)
    }
}

/// Outcome of [`solve_ik`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct IkResult {
    pub q: ArmVec,
    pub residual: f64,
    pub iterations: usize,
}

/// Damped least squares for `frame` at `target` (position and orientation), staying near `q0`
/// (a weak pull in the null space), within the joint limits.
pub(crate) fn solve_ik(model: &Model, frame: FrameId, target: &Isometry3<f64>, q0: &ArmVec) -> IkResult {
    let mut data = Data::new(model);
    let lim = model.limits();
    let lower = ArmVec::from_column_slice(&lim.lower);
    let upper = ArmVec::from_column_slice(&lim.upper);
    let mut q = *q0;
    let mut jac = Matrix6xX::zeros(model.nv());
    let zero = [0.0; NV];
    let mut residual = f64::INFINITY;
    for it in 0..500 {
        let mut kin = forward_kinematics(model, &mut data, q.as_slice(), &zero).expect("nv = 7");
        let x = kin.frame_pose(frame);
        let dp = target.translation.vector - x.translation.vector;
        let dr: UnitQuaternion<f64> = target.rotation * x.rotation.inverse();
        let dw = dr.scaled_axis();
        let err = Vector6::new(dp.x, dp.y, dp.z, dw.x, dw.y, dw.z);
        residual = err.norm();
        if residual < 1e-12 {
            return IkResult { q, residual, iterations: it };
        }
        kin.frame_jacobian(frame, ReferenceFrame::LocalWorldAligned, &mut jac);
        let j = SMatrix::<f64, 6, NV>::from_fn(|r, c| jac[(r, c)]);
        // Pull toward q0 in the null space first, then polish the task alone.
        let (lambda2, pull) = if it < 200 { (1e-6, 0.1) } else { (1e-12, 0.0) };
        let jjt = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * lambda2;
        let Some(inv) = jjt.try_inverse() else { break };
        let pinv = j.transpose() * inv;
        let null = ArmMat::identity() - pinv * j;
        let dq = pinv * err + null * ((q0 - q) * pull);
        q += dq;
        q = q.zip_zip_map(&lower, &upper, |x, lo, hi| x.clamp(lo, hi));
    }
    IkResult { q, residual, iterations: 500 }
}
