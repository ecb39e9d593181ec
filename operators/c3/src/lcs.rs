//! The discrete linear complementarity system (LCS) and its factory for the tray scenes.
//!
//! ```text
//! x+ = A x + B u + D lambda + d
//! 0 <= lambda  _|_  E x + F lambda + H u + c >= 0
//! ```
//! `x: n`, `u: p`, `lambda: m`. The factory linearises the simple model ([`crate::dynamics`]) at
//! the measured state `x*` (with `u* = 0`, exact since the model is affine in `u`) and builds the
//! contact terms with the Anitescu model and a 4-ray friction pyramid per contact
//! (`c3-dairlib-notes.md` 2.1-2.3): for edge `j` of contact `i`, `J_c,j = J_n,i + mu_i d_j^T J_i`
//! with `d_j in {t1, -t1, t2, -t2}`, and the row
//! `[phi_i + J_n,i N+ (q - q*)] / dt + J_c,j v+ >= 0` is complementary to `lambda_j`.
//! Forces are scaled (paper-era): `s = |A|_F^2 / |D|_F^2`, `lambda = s lambda_scaled`,
//! `D <- s D, E <- E/s, H <- H/s, c <- c/s` ([`Lcs::lambda_scale`] = s). The LCS's `lambda` are
//! the scaled ones.

use nalgebra::{DMatrix, DVector, SMatrix, SVector, UnitQuaternion, Vector3};

use crate::dynamics::{
    AccelJacobian, I_P_EE, I_P_TRAY, I_Q_TRAY, NQ, NU, NV, NX, discrete_linearisation, inverse_mass, qdot_to_velocity,
    velocity_to_qdot,
};
use crate::error::C3Error;
use crate::geometry::{ContactPoint, TrayGeometry};
use crate::plant::PlantModel;
use crate::scene::{ContactBody, Scene};

/// Friction-pyramid rays per contact.
pub const RAYS_PER_CONTACT: usize = 4;
/// Tolerance on `| |q_tray| - 1 |` for a state to be accepted.
pub const QUATERNION_NORM_TOL: f64 = 1.0e-3;

/// A discrete LCS (see the module doc). Matrices are dense, column-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Lcs {
    /// `n x n`.
    pub a: DMatrix<f64>,
    /// `n x p`.
    pub b: DMatrix<f64>,
    /// The paper's `D`, `n x m`.
    pub d: DMatrix<f64>,
    /// The paper's affine term `d`, `n`.
    pub d_aff: DVector<f64>,
    /// `m x n`.
    pub e: DMatrix<f64>,
    /// `m x m`.
    pub f: DMatrix<f64>,
    /// `m x p`.
    pub h: DMatrix<f64>,
    /// `m`.
    pub c: DVector<f64>,
    /// Time step, s.
    pub dt: f64,
    /// Physical force per LCS force unit (`lambda_physical = lambda_scale * lambda`).
    pub lambda_scale: f64,
}

impl Lcs {
    /// A zero LCS of the given dimensions.
    pub fn zeros(n: usize, m: usize, p: usize, dt: f64) -> Lcs {
        Lcs {
            a: DMatrix::zeros(n, n),
            b: DMatrix::zeros(n, p),
            d: DMatrix::zeros(n, m),
            d_aff: DVector::zeros(n),
            e: DMatrix::zeros(m, n),
            f: DMatrix::zeros(m, m),
            h: DMatrix::zeros(m, p),
            c: DVector::zeros(m),
            dt,
            lambda_scale: 1.0,
        }
    }
    /// State dimension n.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }
    /// Force dimension m.
    pub fn m(&self) -> usize {
        self.f.nrows()
    }
    /// Input dimension p.
    pub fn p(&self) -> usize {
        self.b.ncols()
    }
    /// Checks that all dimensions agree and all entries are finite.
    pub fn validate(&self) -> Result<(), C3Error> {
        let (n, m, p) = (self.n(), self.m(), self.p());
        let dims = [
            ("A", self.a.shape(), (n, n)),
            ("B", self.b.shape(), (n, p)),
            ("D", self.d.shape(), (n, m)),
            ("d", self.d_aff.shape(), (n, 1)),
            ("E", self.e.shape(), (m, n)),
            ("F", self.f.shape(), (m, m)),
            ("H", self.h.shape(), (m, p)),
            ("c", self.c.shape(), (m, 1)),
        ];
        for (what, found, expected) in dims {
            if found != expected {
                return Err(C3Error::LcsShape { what, expected, found });
            }
        }
        let finite = self
            .a
            .iter()
            .chain(self.b.iter())
            .chain(self.d.iter())
            .chain(self.d_aff.iter())
            .chain(self.e.iter())
            .chain(self.f.iter())
            .chain(self.h.iter())
            .chain(self.c.iter())
            .all(|v| v.is_finite());
        if !finite || !self.dt.is_finite() || !self.lambda_scale.is_finite() {
            return Err(C3Error::NonFinite { what: "LCS matrices" });
        }
        Ok(())
    }
    /// `x+ = A x + B u + D lambda + d` into `out`.
    pub fn next_state(&self, x: &DVector<f64>, u: &DVector<f64>, lambda: &DVector<f64>, out: &mut DVector<f64>) {
        out.copy_from(&self.d_aff);
        out.gemv(1.0, &self.a, x, 1.0);
        out.gemv(1.0, &self.b, u, 1.0);
        out.gemv(1.0, &self.d, lambda, 1.0);
    }
    /// `E x + F lambda + H u + c` into `out`.
    pub fn gap(&self, x: &DVector<f64>, u: &DVector<f64>, lambda: &DVector<f64>, out: &mut DVector<f64>) {
        out.copy_from(&self.c);
        out.gemv(1.0, &self.e, x, 1.0);
        out.gemv(1.0, &self.f, lambda, 1.0);
        out.gemv(1.0, &self.h, u, 1.0);
    }
}

/// Checks a simple-model state: length 19, finite, unit tray quaternion within
/// [`QUATERNION_NORM_TOL`].
pub fn check_state(x: &[f64]) -> Result<(), C3Error> {
    if x.len() != NX {
        return Err(C3Error::Dimension { what: "state x", expected: NX, found: x.len() });
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(C3Error::NonFiniteState { index: i, value: x[i] });
    }
    let qn = x[I_Q_TRAY..I_Q_TRAY + 4].iter().map(|a| a * a).sum::<f64>().sqrt();
    if (qn - 1.0).abs() > QUATERNION_NORM_TOL {
        return Err(C3Error::QuaternionNorm { norm: qn, tol: QUATERNION_NORM_TOL });
    }
    Ok(())
}

/// The contact terms of one contact at the linearisation point, world, `J: 3 x nv` of the
/// relative velocity of A w.r.t. the tray at the witness points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactJacobian {
    pub point: ContactPoint,
    /// `J_rel = J_A - J_B`, 3 x 9.
    pub j_rel: SMatrix<f64, 3, NV>,
    /// Tangents: `t1, t2` with `(n, t1, t2)` right-handed.
    pub t1: Vector3<f64>,
    pub t2: Vector3<f64>,
}

/// A unit vector basis `(t1, t2)` orthogonal to `n`: `t1` from the world axis least aligned with
/// `n` (lowest index on ties), `t2 = n x t1`.
pub fn tangent_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let mut k = 0;
    for i in 1..3 {
        if n[i].abs() < n[k].abs() - 1e-12 {
            k = i;
        }
    }
    let mut a = Vector3::zeros();
    a[k] = 1.0;
    let t1 = (a - n * n.dot(&a)).normalize();
    (t1, n.cross(&t1))
}

/// Builds the tray LCS for a scene and a [`PlantModel`]; owns all buffers (no allocation in
/// [`LcsFactory::build`]).
#[derive(Clone, Debug)]
pub struct LcsFactory {
    model: PlantModel,
    scene: Scene,
    mu: Vec<f64>,
    dt: f64,
    geometry: TrayGeometry,
    contacts: Vec<ContactJacobian>,
    jc: DMatrix<f64>, // m x 9
    dv: DMatrix<f64>, // 9 x m (v rows of D)
    jf: AccelJacobian,
}

impl LcsFactory {
    /// [`LcsFactory::with_model`] with the paper's EE and tray ([`PlantModel::default`]).
    pub fn new(scene: &Scene, mu: &[f64], dt: f64) -> Result<LcsFactory, C3Error> {
        LcsFactory::with_model(&PlantModel::default(), scene, mu, dt)
    }

    /// `model`: EE and object (mass properties, contact cylinder); `mu`: one friction
    /// coefficient per contact of `scene`; `dt` the LCS step, s.
    pub fn with_model(model: &PlantModel, scene: &Scene, mu: &[f64], dt: f64) -> Result<LcsFactory, C3Error> {
        model.validate()?;
        if mu.len() != scene.num_contacts() {
            return Err(C3Error::Dimension {
                what: "mu (one per contact)",
                expected: scene.num_contacts(),
                found: mu.len(),
            });
        }
        let m = RAYS_PER_CONTACT * scene.num_contacts();
        let empty = ContactJacobian {
            point: ContactPoint { phi: 0.0, p_w_a: Vector3::zeros(), p_w_b: Vector3::zeros(), n_w_ba: Vector3::z() },
            j_rel: SMatrix::zeros(),
            t1: Vector3::x(),
            t2: Vector3::y(),
        };
        Ok(LcsFactory {
            model: *model,
            scene: scene.clone(),
            mu: mu.to_vec(),
            dt,
            geometry: TrayGeometry::new(&model.object),
            contacts: vec![empty; scene.num_contacts()],
            jc: DMatrix::zeros(m, NV),
            dv: DMatrix::zeros(NV, m),
            jf: AccelJacobian::zeros(),
        })
    }

    /// The EE and object model.
    pub fn model(&self) -> &PlantModel {
        &self.model
    }

    /// Number of forces m.
    pub fn m(&self) -> usize {
        RAYS_PER_CONTACT * self.scene.num_contacts()
    }

    /// A zero LCS of this factory's dimensions.
    pub fn empty_lcs(&self) -> Lcs {
        Lcs::zeros(NX, self.m(), NU, self.dt)
    }

    /// The contacts of the last [`LcsFactory::build`].
    pub fn contacts(&self) -> &[ContactJacobian] {
        &self.contacts
    }

    /// Contact geometry and relative-velocity Jacobians at `x` (19).
    pub fn compute_contacts(&mut self, x: &[f64]) -> Result<(), C3Error> {
        check_state(x)?;
        let p_ee = Vector3::new(x[I_P_EE], x[I_P_EE + 1], x[I_P_EE + 2]);
        let p_tray = Vector3::new(x[I_P_TRAY], x[I_P_TRAY + 1], x[I_P_TRAY + 2]);
        let q = &x[I_Q_TRAY..I_Q_TRAY + 4];
        let q_tray = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        for (i, spec) in self.scene.contacts.iter().enumerate() {
            let point =
                self.geometry.contact(spec, &p_ee, &q_tray, &p_tray).ok_or(C3Error::Geometry { contact: spec.name })?;
            let r = point.p_w_b - p_tray;
            let mut j = SMatrix::<f64, 3, NV>::zeros();
            if spec.body == ContactBody::EndEffector {
                for k in 0..3 {
                    j[(k, k)] = 1.0;
                }
            }
            // v_B = v_tray + w x r  =>  -J_B = [0, [r]x, -I].
            let sr = nalgebra::Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0);
            for a in 0..3 {
                for b in 0..3 {
                    j[(a, 3 + b)] = sr[(a, b)];
                }
                j[(a, 6 + a)] = -1.0;
            }
            let (t1, t2) = tangent_basis(&point.n_w_ba);
            self.contacts[i] = ContactJacobian { point, j_rel: j, t1, t2 };
        }
        Ok(())
    }

    /// Builds the LCS at the measured state `x` (19) into `out` (dimensions of [`Self::empty_lcs`]).
    pub fn build(&mut self, x: &[f64], out: &mut Lcs) -> Result<(), C3Error> {
        self.compute_contacts(x)?;
        let dt = self.dt;
        let m = self.m();
        if out.a.shape() != (NX, NX) || out.m() != m || out.p() != NU {
            return Err(C3Error::LcsShape { what: "output LCS", expected: (NX, m), found: (out.n(), out.m()) });
        }
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SMatrix::<f64, NX, NU>::zeros();
        let mut d = SVector::<f64, NX>::zeros();
        discrete_linearisation(&self.model, x, dt, &mut a, &mut b, &mut d, &mut self.jf);
        let n_map = velocity_to_qdot(x);
        let n_pinv = qdot_to_velocity(x);
        let minv = inverse_mass(&self.model, x);
        let mut qs = SVector::<f64, NQ>::zeros();
        for i in 0..NQ {
            qs[i] = x[i];
        }

        // Edge Jacobians J_c (m x 9).
        for (i, cj) in self.contacts.iter().enumerate() {
            let n = cj.point.n_w_ba;
            let jn = n.transpose() * cj.j_rel;
            let dirs = [cj.t1, -cj.t1, cj.t2, -cj.t2];
            for (k, dj) in dirs.iter().enumerate() {
                let row = jn + (dj.transpose() * cj.j_rel) * self.mu[i];
                for c in 0..NV {
                    self.jc[(RAYS_PER_CONTACT * i + k, c)] = row[c];
                }
            }
        }
        // D_v = dt M^-1 J_c^T (9 x m).
        for r in 0..NV {
            for c in 0..m {
                let mut s = 0.0;
                for k in 0..NV {
                    s += minv[(r, k)] * self.jc[(c, k)];
                }
                self.dv[(r, c)] = dt * s;
            }
        }
        // A, B, d.
        for r in 0..NX {
            for c in 0..NX {
                out.a[(r, c)] = a[(r, c)];
            }
            for c in 0..NU {
                out.b[(r, c)] = b[(r, c)];
            }
            out.d_aff[r] = d[r];
        }
        // D: q rows dt N D_v, v rows D_v.
        for c in 0..m {
            for r in 0..NQ {
                let mut s = 0.0;
                for k in 0..NV {
                    s += n_map[(r, k)] * self.dv[(k, c)];
                }
                out.d[(r, c)] = dt * s;
            }
            for r in 0..NV {
                out.d[(NQ + r, c)] = self.dv[(r, c)];
            }
        }
        // E = [J_n N+ / dt, 0] + J_c A_v ; F = J_c D_v ; H = J_c B_v ; c = (phi - J_n N+ q*)/dt + J_c d_v.
        out.e.fill(0.0);
        for (i, cj) in self.contacts.iter().enumerate() {
            let jn = cj.point.n_w_ba.transpose() * cj.j_rel;
            let jnp = jn * n_pinv; // 1 x 10
            let gap0 = (cj.point.phi - (jnp * qs)[0]) / dt;
            for k in 0..RAYS_PER_CONTACT {
                let row = RAYS_PER_CONTACT * i + k;
                for c in 0..NQ {
                    out.e[(row, c)] = jnp[c] / dt;
                }
                out.c[row] = gap0;
            }
        }
        for row in 0..m {
            for c in 0..NX {
                let mut s = 0.0;
                for k in 0..NV {
                    s += self.jc[(row, k)] * a[(NQ + k, c)];
                }
                out.e[(row, c)] += s;
            }
            for c in 0..NU {
                let mut s = 0.0;
                for k in 0..NV {
                    s += self.jc[(row, k)] * b[(NQ + k, c)];
                }
                out.h[(row, c)] = s;
            }
            let mut s = 0.0;
            for k in 0..NV {
                s += self.jc[(row, k)] * d[NQ + k];
            }
            out.c[row] += s;
        }
        crate::linalg::gemm_nn(&mut out.f, 1.0, &self.jc, &self.dv, 0.0);
        // Symmetrise F (exactly symmetric in exact arithmetic).
        for r in 0..m {
            for c in (r + 1)..m {
                let v = 0.5 * (out.f[(r, c)] + out.f[(c, r)]);
                out.f[(r, c)] = v;
                out.f[(c, r)] = v;
            }
        }
        // Scaling.
        let na = out.a.norm_squared();
        let nd = out.d.norm_squared();
        let s = if nd > 0.0 { na / nd } else { 1.0 };
        out.d.scale_mut(s);
        out.e.scale_mut(1.0 / s);
        out.h.scale_mut(1.0 / s);
        out.c.scale_mut(1.0 / s);
        out.dt = dt;
        out.lambda_scale = s;
        out.validate()
    }
}
