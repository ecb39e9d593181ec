//! The simple model of the LCS (paper IV-A): the EE as a point mass in 3-D translation driven by
//! a world-frame force `u` (the arm's force on the EE, gravity on), the tray as a free rigid body
//! whose COM may be off its frame origin ([`PlantModel`]: EE mass, object mass, COM offset `c`
//! and inertia `I_c` about the COM, tray frame).
//!
//! State (paper appendix X-A), `x: 19`:
//! `[p_w_ee(3), q_w_tray(4: w x y z), p_w_tray(3), v_w_ee(3), w_w_tray(3), v_w_tray(3)]`,
//! i.e. `q = x[0..10]` (nq = 10) and `v = x[10..19]` (nv = 9), all in world; `u: 3`. `p_w_tray`
//! and `v_w_tray` are the tray FRAME origin's position and velocity (what pose estimation
//! measures), not the COM's.
//!
//! With `r = R(q) c` (COM from the frame origin, world) and `I_w = R I_c R^T`, the mass matrix on
//! `[v_ee, w, v_tray]` is
//! `M = [[m_ee I, 0, 0], [0, I_w - m [r]x^2, m [r]x], [0, -m [r]x, m I]]` and its inverse
//! ([`inverse_mass`], Schur complement on the `m I` block)
//! `M^-1 = [[I/m_ee, 0, 0], [0, I_w^-1, -I_w^-1 [r]x], [0, [r]x I_w^-1, I/m - [r]x I_w^-1 [r]x]]`.
//! Continuous dynamics without contact forces, `v_dot = f(q, v, u)` (Newton-Euler about the COM:
//! the COM falls with `g`, no torque about it):
//! `v_dot_ee = u / m_ee + g`, `w_dot = -I_w^-1 (w x I_w w)`,
//! `v_dot_tray = g + r x w_dot - w x (w x r)`; and `q_dot = N(q) v` (quaternion rows:
//! `q_dot = 1/2 [0; w] (x) q`). With `c = 0` (the paper's uniform tray) this is the old
//! block-diagonal model exactly: `v_dot_tray = g`, `M^-1 = blkdiag(I/m_ee, I_w^-1, I/m)`.
//! Discrete step (semi-implicit Euler): `v+ = v + dt f(q, v, u)`, `q+ = q + dt N(q) v+`.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::plant::PlantModel;
use crate::scene::GRAVITY;

use palmflow_messages::lcs;

/// State dimension (the layout is the messages crate's, [`lcs`]: written once).
pub const NX: usize = lcs::NX;
/// Configuration dimension.
pub const NQ: usize = 10;
/// Velocity dimension.
pub const NV: usize = 9;
/// Input dimension.
pub const NU: usize = 3;
/// Index of `p_w_ee` in `x`.
pub const I_P_EE: usize = lcs::P_EE.start;
/// Index of `q_w_tray` (w x y z) in `x`.
pub const I_Q_TRAY: usize = lcs::Q_TRAY.start;
/// Index of `p_w_tray` in `x`.
pub const I_P_TRAY: usize = lcs::P_TRAY.start;
/// Index of `v_w_ee` in `x`.
pub const I_V_EE: usize = lcs::V_EE.start;
/// Index of `w_w_tray` in `x`.
pub const I_W_TRAY: usize = lcs::W_TRAY.start;
/// Index of `v_w_tray` in `x`.
pub const I_V_TRAY: usize = lcs::V_TRAY.start;

pub type StateVec = SVector<f64, NX>;
/// `d f / d [q, v, u]`: 9 x 22.
pub type AccelJacobian = SMatrix<f64, NV, 22>;

fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// `R(q) = (w^2 - |v|^2) I + 2 v v^T + 2 w [v]x`: the rotation of a unit quaternion (homogeneous
/// of degree 2, so derivatives w.r.t. the 4 components are linear in q).
pub fn rotation_homogeneous(q: &[f64]) -> Matrix3<f64> {
    let w = q[0];
    let vv = Vector3::new(q[1], q[2], q[3]);
    Matrix3::identity() * (w * w - vv.dot(&vv)) + vv * vv.transpose() * 2.0 + skew(&vv) * (2.0 * w)
}

/// `d R / d q_i`, i = 0 (w), 1..4 (x y z).
fn rotation_derivative(q: &[f64], i: usize) -> Matrix3<f64> {
    let w = q[0];
    let vv = Vector3::new(q[1], q[2], q[3]);
    if i == 0 {
        Matrix3::identity() * (2.0 * w) + skew(&vv) * 2.0
    } else {
        let mut e = Vector3::zeros();
        e[i - 1] = 1.0;
        Matrix3::identity() * (-2.0 * vv[i - 1])
            + (e * vv.transpose() + vv * e.transpose()) * 2.0
            + skew(&e) * (2.0 * w)
    }
}

/// World inertia of the object about its COM, `I_w = R I_c R^T` (for a unit quaternion `q`).
pub fn tray_inertia_world(model: &PlantModel, q: &[f64]) -> Matrix3<f64> {
    let r = rotation_homogeneous(q);
    r * model.object.inertia_com * r.transpose()
}

/// COM of the object from the tray frame origin, world: `r = R(q) c`.
pub fn com_offset_world(model: &PlantModel, q: &[f64]) -> Vector3<f64> {
    rotation_homogeneous(q) * model.object.p_tray_com
}

/// Continuous accelerations `f(q, v, u)` (9) of the state `x` (19) and input `u` (3).
pub fn accel(model: &PlantModel, x: &[f64], u: &[f64]) -> SVector<f64, NV> {
    debug_assert!(x.len() == NX && u.len() == NU);
    let g = Vector3::new(GRAVITY[0], GRAVITY[1], GRAVITY[2]);
    let q = &x[I_Q_TRAY..I_Q_TRAY + 4];
    let w = Vector3::new(x[I_W_TRAY], x[I_W_TRAY + 1], x[I_W_TRAY + 2]);
    let iw = tray_inertia_world(model, q);
    let iw_inv = iw.try_inverse().unwrap_or_else(Matrix3::zeros);
    let w_dot = -(iw_inv * w.cross(&(iw * w)));
    let r = com_offset_world(model, q);
    let a_tray = g + r.cross(&w_dot) - w.cross(&w.cross(&r));
    let mut f = SVector::<f64, NV>::zeros();
    for i in 0..3 {
        f[i] = u[i] / model.ee.mass + g[i];
        f[3 + i] = w_dot[i];
        f[6 + i] = a_tray[i];
    }
    f
}

/// Jacobian of [`accel`] w.r.t. `[q (10), v (9), u (3)]`, analytic.
pub fn accel_jacobian(model: &PlantModel, x: &[f64], out: &mut AccelJacobian) {
    out.fill(0.0);
    let q = &x[I_Q_TRAY..I_Q_TRAY + 4];
    let w = Vector3::new(x[I_W_TRAY], x[I_W_TRAY + 1], x[I_W_TRAY + 2]);
    let r = rotation_homogeneous(q);
    let ibm = model.object.inertia_com;
    let c = model.object.p_tray_com;
    let iw = r * ibm * r.transpose();
    let iw_inv = iw.try_inverse().unwrap_or_else(Matrix3::zeros);
    let iww = iw * w;
    let f_w = -(iw_inv * w.cross(&iww));
    let rc = r * c;
    // u columns: d v_dot_ee / d u = I / m_ee.
    for i in 0..3 {
        out[(i, NQ + NV + i)] = 1.0 / model.ee.mass;
    }
    // w columns: d/dw [-(I_w^-1 (w x I_w w))] = -I_w^-1 ([w]x I_w - [I_w w]x).
    let jw = -(iw_inv * (skew(&w) * iw - skew(&iww)));
    // v_dot_tray = g + r x w_dot - w x (w x r), with w x (w x r) = w (w.r) - r (w.w):
    // d/dw = [r]x jw - ((w.r) I + w r^T - 2 r w^T).
    let jw_tray = skew(&rc) * jw - (Matrix3::identity() * w.dot(&rc) + w * rc.transpose() - rc * w.transpose() * 2.0);
    // quaternion columns: I_w f + w x I_w w = 0 => dI f + I df + w x dI w = 0; and with
    // dr = dR c: d v_dot_tray = dr x w_dot + r x df - w x (w x dr).
    for k in 0..4 {
        let dr = rotation_derivative(q, k);
        let di = dr * ibm * r.transpose() + r * ibm * dr.transpose();
        let df = -(iw_inv * (di * f_w + w.cross(&(di * w))));
        let drc = dr * c;
        let dt_tray = drc.cross(&f_w) + rc.cross(&df) - w.cross(&w.cross(&drc));
        for i in 0..3 {
            out[(3 + i, I_Q_TRAY + k)] = df[i];
            out[(6 + i, I_Q_TRAY + k)] = dt_tray[i];
        }
    }
    for i in 0..3 {
        for j in 0..3 {
            out[(3 + i, NQ + 3 + j)] = jw[(i, j)];
            out[(6 + i, NQ + 3 + j)] = jw_tray[(i, j)];
        }
    }
}

/// Quaternion rows of `N`: `q_dot = L(q) w`, 4 x 3, `L = 1/2 [-v^T; w I - [v]x]`.
pub fn quat_rate_map(q: &[f64]) -> SMatrix<f64, 4, 3> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    0.5 * SMatrix::<f64, 4, 3>::new(-x, -y, -z, w, z, -y, -z, w, x, y, -x, w)
}

/// `N(q)` (10 x 9) with `q_dot = N v`.
pub fn velocity_to_qdot(x: &[f64]) -> SMatrix<f64, NQ, NV> {
    let mut n = SMatrix::<f64, NQ, NV>::zeros();
    let l = quat_rate_map(&x[I_Q_TRAY..I_Q_TRAY + 4]);
    for i in 0..3 {
        n[(i, i)] = 1.0;
        n[(7 + i, 6 + i)] = 1.0;
    }
    n.fixed_view_mut::<4, 3>(3, 3).copy_from(&l);
    n
}

/// `N+(q)` (9 x 10), the left inverse of `N` (`N+ N = I` for any non-zero quaternion).
pub fn qdot_to_velocity(x: &[f64]) -> SMatrix<f64, NV, NQ> {
    let q = &x[I_Q_TRAY..I_Q_TRAY + 4];
    let nq2: f64 = q.iter().map(|a| a * a).sum();
    let l = quat_rate_map(q);
    let mut np = SMatrix::<f64, NV, NQ>::zeros();
    for i in 0..3 {
        np[(i, i)] = 1.0;
        np[(6 + i, 7 + i)] = 1.0;
    }
    np.fixed_view_mut::<3, 4>(3, 3).copy_from(&(l.transpose() * (4.0 / nq2)));
    np
}

/// The discrete simple-model step without contact forces (semi-implicit Euler, `N` at the
/// current `q`): returns `x+`.
pub fn discrete_step(model: &PlantModel, x: &[f64], u: &[f64], dt: f64) -> StateVec {
    let f = accel(model, x, u);
    let n = velocity_to_qdot(x);
    let mut v_next = SVector::<f64, NV>::zeros();
    for i in 0..NV {
        v_next[i] = x[NQ + i] + dt * f[i];
    }
    let qd = n * v_next;
    let mut out = StateVec::zeros();
    for i in 0..NQ {
        out[i] = x[i] + dt * qd[i];
    }
    for i in 0..NV {
        out[NQ + i] = v_next[i];
    }
    out
}

/// Exact linearisation of [`discrete_step`] at `(x*, u* = 0)`:
/// `x+ ~= A x + B u + d`; also returns `v+ (x*, 0)`.
/// The quaternion rows include `d(N(q) v+)/dq = 1/2 dt Omega(w+)`, which the authors' code
/// drops (they freeze N at q*); both agree at w+ = 0.
pub fn discrete_linearisation(
    model: &PlantModel,
    x: &[f64],
    dt: f64,
    a: &mut SMatrix<f64, NX, NX>,
    b: &mut SMatrix<f64, NX, NU>,
    d: &mut StateVec,
    jf: &mut AccelJacobian,
) {
    accel_jacobian(model, x, jf);
    let zero_u = [0.0; NU];
    let f = accel(model, x, &zero_u);
    let n = velocity_to_qdot(x);
    // v rows.
    let mut av = SMatrix::<f64, NV, NX>::zeros();
    for i in 0..NV {
        for j in 0..NX {
            av[(i, j)] = dt * jf[(i, j)];
        }
        av[(i, NQ + i)] += 1.0;
    }
    let mut bv = SMatrix::<f64, NV, NU>::zeros();
    for i in 0..NV {
        for j in 0..NU {
            bv[(i, j)] = dt * jf[(i, NX + j)];
        }
    }
    let mut v_next = SVector::<f64, NV>::zeros();
    for i in 0..NV {
        v_next[i] = x[NQ + i] + dt * f[i];
    }
    // q rows: q+ = q + dt N(q) v+.
    let aq = n * av * dt;
    let bq = n * bv * dt;
    a.fill(0.0);
    for i in 0..NQ {
        for j in 0..NX {
            a[(i, j)] = aq[(i, j)];
        }
        a[(i, i)] += 1.0;
    }
    // d(N(q) w+)/dq for the quaternion: 1/2 [[0, -w^T], [w, [w]x]].
    let w = Vector3::new(v_next[3], v_next[4], v_next[5]);
    let sw = skew(&w);
    for i in 0..3 {
        a[(I_Q_TRAY, I_Q_TRAY + 1 + i)] += -0.5 * dt * w[i];
        a[(I_Q_TRAY + 1 + i, I_Q_TRAY)] += 0.5 * dt * w[i];
        for j in 0..3 {
            a[(I_Q_TRAY + 1 + i, I_Q_TRAY + 1 + j)] += 0.5 * dt * sw[(i, j)];
        }
    }
    for i in 0..NV {
        for j in 0..NX {
            a[(NQ + i, j)] = av[(i, j)];
        }
    }
    for i in 0..NQ {
        for j in 0..NU {
            b[(i, j)] = bq[(i, j)];
        }
    }
    for i in 0..NV {
        for j in 0..NU {
            b[(NQ + i, j)] = bv[(i, j)];
        }
    }
    let x_next = discrete_step(model, x, &zero_u, dt);
    let xs = StateVec::from_column_slice(x);
    *d = x_next - *a * xs;
}

/// Inverse mass matrix `M^-1` (9 x 9; see the module doc) at `x`.
pub fn inverse_mass(model: &PlantModel, x: &[f64]) -> SMatrix<f64, NV, NV> {
    let q = &x[I_Q_TRAY..I_Q_TRAY + 4];
    let iw = tray_inertia_world(model, q);
    let iw_inv = iw.try_inverse().unwrap_or_else(Matrix3::zeros);
    let sr = skew(&com_offset_world(model, q));
    let wv = -(iw_inv * sr);
    let vv = -(sr * iw_inv * sr);
    let mut m = SMatrix::<f64, NV, NV>::zeros();
    for i in 0..3 {
        m[(i, i)] = 1.0 / model.ee.mass;
        for j in 0..3 {
            m[(3 + i, 3 + j)] = iw_inv[(i, j)];
            m[(3 + i, 6 + j)] = wv[(i, j)];
            m[(6 + i, 3 + j)] = wv[(j, i)];
            m[(6 + i, 6 + j)] = vv[(i, j)];
        }
        m[(6 + i, 6 + i)] += 1.0 / model.object.mass;
    }
    m
}
