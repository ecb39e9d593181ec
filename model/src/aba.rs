//! Articulated-body algorithm: forward dynamics `qdd = M(q)^-1 (tau - C(q, v) v - g(q))`.

use nalgebra::{DVector, Vector6};

use crate::data::Data;
use crate::error::ModelError;
use crate::kinematics::scaled;
use crate::model::Model;
use crate::spatial::{Force, Motion};

/// Forward dynamics: joint accelerations `qdd = M(q)^-1 (tau - C(q, v) v - g(q))` (nv) for
/// `q` (nq), `v` (nv), joint torques `tau` (nv); armature included. No allocation.
pub fn aba<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
) -> Result<&'a DVector<f64>, ModelError> {
    data.check(model)?;
    model.check_len("q (nq)", q, model.nq())?;
    model.check_len("v (nv)", v, model.nv())?;
    model.check_len("tau (nv)", tau, model.nv())?;
    let nb = model.nbodies();
    let Data { li_m_i, v: vel, a: acc, ia, pa, u_col, c, d, u, qdd, .. } = data;
    // Pass 1: kinematics, velocity-product accelerations, rigid-body inertias and bias forces.
    vel[0] = Motion::zero();
    for k in 1..nb {
        let par = model.parents[k];
        let motion = &model.motions[k];
        let x = motion.placement(&model.origins[k], q[k - 1]);
        li_m_i[k] = x;
        let vj = scaled(&motion.subspace(), v[k - 1]);
        let vk = x.act_inv_motion(&vel[par]) + vj;
        vel[k] = vk;
        c[k] = vk.cross_motion(&vj);
        let inertia = &model.inertias[k];
        ia[k] = model.inertia_matrices[k];
        pa[k] = vk.cross_force(&inertia.mul_motion(&vk)).to_vector();
    }
    // Pass 2: articulated inertias, leaves to root.
    for k in (1..nb).rev() {
        let s = model.motions[k].subspace().to_vector();
        let uk: Vector6<f64> = ia[k] * s;
        let dk = s.dot(&uk) + model.armature[k - 1];
        let ukk = tau[k - 1] - s.dot(&pa[k]);
        u_col[k] = uk;
        d[k] = dk;
        u[k] = ukk;
        let par = model.parents[k];
        if par != 0 {
            let ia_art = ia[k] - uk * (uk.transpose() / dk);
            let pa_art = pa[k] + ia_art * c[k].to_vector() + uk * (ukk / dk);
            let x = li_m_i[k].inv_motion_matrix();
            ia[par] += x.transpose() * ia_art * x;
            let fpar = li_m_i[k].act_force(&Force::from_vector(&pa_art));
            pa[par] += fpar.to_vector();
        }
    }
    // Pass 3: accelerations, root to leaves.
    acc[0] = Motion::new(-model.gravity, nalgebra::Vector3::zeros());
    for k in 1..nb {
        let par = model.parents[k];
        let ap = li_m_i[k].act_inv_motion(&acc[par]) + c[k];
        let qddk = (u[k] - u_col[k].dot(&ap.to_vector())) / d[k];
        qdd[k - 1] = qddk;
        acc[k] = ap.add_scaled(&model.motions[k].subspace(), qddk);
    }
    Ok(&data.qdd)
}
