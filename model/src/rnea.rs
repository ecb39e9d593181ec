//! Recursive Newton-Euler inverse dynamics: `tau = M(q) qdd + C(q, v) v + g(q)`.

use nalgebra::DVector;

use crate::data::Data;
use crate::error::ModelError;
use crate::kinematics::scaled;
use crate::model::Model;
use crate::spatial::Motion;

/// Which output buffer of [`Data`] a pass writes.
#[derive(Clone, Copy)]
enum Output {
    Tau,
    Nle,
    Gravity,
}

/// Inverse dynamics: `tau = M(q) a + C(q, v) v + g(q)` (nv), armature included (`+ armature *
/// a`), for `q` (nq), `v` (nv), `a` (nv). No external forces. No allocation.
pub fn rnea<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Result<&'a DVector<f64>, ModelError> {
    data.check(model)?;
    model.check_len("q (nq)", q, model.nq())?;
    model.check_len("v (nv)", v, model.nv())?;
    model.check_len("a (nv)", a, model.nv())?;
    pass(model, data, q, Some(v), Some(a), Output::Tau);
    Ok(&data.tau)
}

/// Nonlinear effects `C(q, v) v + g(q) = rnea(q, v, 0)` (nv). No allocation.
pub fn nonlinear_effects<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<&'a DVector<f64>, ModelError> {
    data.check(model)?;
    model.check_len("q (nq)", q, model.nq())?;
    model.check_len("v (nv)", v, model.nv())?;
    pass(model, data, q, Some(v), None, Output::Nle);
    Ok(&data.nle)
}

/// Generalised gravity `g(q) = rnea(q, 0, 0)` (nv). No allocation.
pub fn gravity<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> Result<&'a DVector<f64>, ModelError> {
    data.check(model)?;
    model.check_len("q (nq)", q, model.nq())?;
    pass(model, data, q, None, None, Output::Gravity);
    Ok(&data.g)
}

/// One RNEA sweep; `v`/`a` of `None` mean zero (and skip their terms).
fn pass(model: &Model, data: &mut Data, q: &[f64], v: Option<&[f64]>, a: Option<&[f64]>, output: Output) {
    let nb = model.nbodies();
    let Data { li_m_i, v: vel, a: acc, f, tau, nle, g, .. } = data;
    vel[0] = Motion::zero();
    // Gravity enters as an upward acceleration of the base.
    acc[0] = Motion::new(-model.gravity, nalgebra::Vector3::zeros());
    for k in 1..nb {
        let par = model.parents[k];
        let motion = &model.motions[k];
        let s = motion.subspace();
        let x = motion.placement(&model.origins[k], q[k - 1]);
        li_m_i[k] = x;
        let mut ak = x.act_inv_motion(&acc[par]);
        if let Some(a) = a {
            ak = ak.add_scaled(&s, a[k - 1]);
        }
        let inertia = &model.inertias[k];
        match v {
            Some(v) => {
                let vj = scaled(&s, v[k - 1]);
                let vk = x.act_inv_motion(&vel[par]) + vj;
                ak = ak + vk.cross_motion(&vj);
                vel[k] = vk;
                acc[k] = ak;
                f[k] = inertia.mul_motion(&ak) + vk.cross_force(&inertia.mul_motion(&vk));
            }
            None => {
                vel[k] = Motion::zero();
                acc[k] = ak;
                f[k] = inertia.mul_motion(&ak);
            }
        }
    }
    let out = match output {
        Output::Tau => tau,
        Output::Nle => nle,
        Output::Gravity => g,
    };
    for k in (1..nb).rev() {
        let fk = f[k];
        let mut t = model.motions[k].subspace().dot(&fk);
        if let Some(a) = a {
            t += model.armature[k - 1] * a[k - 1];
        }
        out[k - 1] = t;
        let par = model.parents[k];
        if par != 0 {
            f[par] += li_m_i[k].act_force(&fk);
        }
    }
}
