//! The workspace of the algorithms: every buffer sized once from a [`Model`].

use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

use crate::error::ModelError;
use crate::model::Model;
use crate::spatial::{Force, Inertia, Motion, Transform};

/// Workspace and results of the algorithms for one [`Model`]; make it once with
/// [`Data::new`], then every algorithm call reuses its buffers (no allocation).
///
/// Per-body arrays have `nbodies = nv + 1` entries (index 0 = fixed base). Results are read
/// through the references the algorithms return, or the accessors below.
#[derive(Clone, Debug)]
pub struct Data {
    /// `parent_X_body` at the last configuration.
    pub(crate) li_m_i: Vec<Transform>,
    /// `world_X_body`.
    pub(crate) o_m_i: Vec<Transform>,
    /// Body twists in body frames.
    pub(crate) v: Vec<Motion>,
    /// Body spatial accelerations in body frames (RNEA: with gravity as base acceleration;
    /// forward kinematics: the velocity-product bias, qdd = 0, no gravity).
    pub(crate) a: Vec<Motion>,
    /// Body forces in body frames (RNEA).
    pub(crate) f: Vec<Force>,
    /// Composite rigid-body inertias in body frames (CRBA).
    pub(crate) ycrb: Vec<Inertia>,
    /// Articulated-body inertias (ABA).
    pub(crate) ia: Vec<Matrix6<f64>>,
    /// Articulated bias forces (ABA).
    pub(crate) pa: Vec<Vector6<f64>>,
    /// `IA S` (ABA).
    pub(crate) u_col: Vec<Vector6<f64>>,
    /// Velocity-product accelerations `v x S qd` (ABA).
    pub(crate) c: Vec<Motion>,
    /// `S^T IA S + armature` (ABA).
    pub(crate) d: Vec<f64>,
    /// `tau - S^T pA` (ABA).
    pub(crate) u: Vec<f64>,
    pub(crate) tau: DVector<f64>,
    pub(crate) nle: DVector<f64>,
    pub(crate) g: DVector<f64>,
    pub(crate) qdd: DVector<f64>,
    pub(crate) m: DMatrix<f64>,
}

impl Data {
    /// Allocates every buffer the algorithms need for `model`.
    pub fn new(model: &Model) -> Data {
        let nb = model.nbodies();
        let nv = model.nv();
        Data {
            li_m_i: vec![Transform::identity(); nb],
            o_m_i: vec![Transform::identity(); nb],
            v: vec![Motion::zero(); nb],
            a: vec![Motion::zero(); nb],
            f: vec![Force::zero(); nb],
            ycrb: vec![Inertia::zero(); nb],
            ia: vec![Matrix6::zeros(); nb],
            pa: vec![Vector6::zeros(); nb],
            u_col: vec![Vector6::zeros(); nb],
            c: vec![Motion::zero(); nb],
            d: vec![0.0; nb],
            u: vec![0.0; nb],
            tau: DVector::zeros(nv),
            nle: DVector::zeros(nv),
            g: DVector::zeros(nv),
            qdd: DVector::zeros(nv),
            m: DMatrix::zeros(nv, nv),
        }
    }

    /// Errors if this workspace was made for a model with another number of bodies.
    #[inline]
    pub(crate) fn check(&self, model: &Model) -> Result<(), ModelError> {
        if self.li_m_i.len() == model.nbodies() {
            Ok(())
        } else {
            Err(ModelError::DataMismatch { expected: model.nbodies(), found: self.li_m_i.len() })
        }
    }

    /// `world_X_body` of every body (index 0 = base) from the last algorithm call.
    pub fn body_placements(&self) -> &[Transform] {
        &self.o_m_i
    }

    /// The last [`crate::rnea()`] result (nv).
    pub fn tau(&self) -> &DVector<f64> {
        &self.tau
    }

    /// The last [`crate::nonlinear_effects`] result (nv).
    pub fn nle(&self) -> &DVector<f64> {
        &self.nle
    }

    /// The last [`crate::gravity()`] result (nv).
    pub fn generalized_gravity(&self) -> &DVector<f64> {
        &self.g
    }

    /// The last [`crate::aba()`] result (nv).
    pub fn qdd(&self) -> &DVector<f64> {
        &self.qdd
    }

    /// The last [`crate::crba()`] result (nv x nv).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.m
    }
}
