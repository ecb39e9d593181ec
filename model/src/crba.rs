//! Composite rigid-body algorithm: the joint-space mass matrix `M(q)`.

use nalgebra::DMatrix;

use crate::data::Data;
use crate::error::ModelError;
use crate::model::Model;

/// The joint-space mass matrix `M(q)` (nv x nv, symmetric, both triangles filled), armature
/// added to the diagonal, for `q` (nq). No allocation.
pub fn crba<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> Result<&'a DMatrix<f64>, ModelError> {
    data.check(model)?;
    model.check_len("q (nq)", q, model.nq())?;
    let nb = model.nbodies();
    let Data { li_m_i, ycrb, m, .. } = data;
    for k in 1..nb {
        li_m_i[k] = model.motions[k].placement(&model.origins[k], q[k - 1]);
        ycrb[k] = model.inertias[k];
    }
    m.fill(0.0);
    for k in (1..nb).rev() {
        let s = model.motions[k].subspace();
        let mut fk = ycrb[k].mul_motion(&s);
        m[(k - 1, k - 1)] = s.dot(&fk) + model.armature[k - 1];
        let mut j = k;
        while model.parents[j] != 0 {
            fk = li_m_i[j].act_force(&fk);
            j = model.parents[j];
            let mjk = model.motions[j].subspace().dot(&fk);
            m[(j - 1, k - 1)] = mjk;
            m[(k - 1, j - 1)] = mjk;
        }
        let par = model.parents[k];
        if par != 0 {
            ycrb[par] = ycrb[par].combined(&ycrb[k].transformed(&li_m_i[k]));
        }
    }
    Ok(&data.m)
}
