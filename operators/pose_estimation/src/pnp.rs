//! Pose from point correspondences: Levenberg-Marquardt on the reprojection error.
//!
//! Minimises `sum_i |pi(K (R X_i + t)) - u_i|^2` over `x_c_obj = (R, t)` with the left
//! perturbation `P' = exp(w) P + v` of the camera-frame points `P = R X + t`, whose Jacobian is
//! `d pi / dP [I, -[P]x]` (`pi` the pinhole projection, `v` first, `w` second).

use nalgebra::{Isometry3, Matrix6, Point2, Point3, Translation3, UnitQuaternion, Vector3, Vector6};

/// Pinhole intrinsics, pixels (pixel centres at integer coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length x, px.
    pub fx: f64,
    /// Focal length y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

impl Intrinsics {
    /// Pixel of a camera-frame point (`p.z > 0`).
    #[inline]
    pub fn project(&self, p: &Point3<f64>) -> Point2<f64> {
        Point2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// Normalised image point `K^-1 [u v 1]` (its x, y).
    #[inline]
    pub fn normalise(&self, u: &Point2<f64>) -> Point2<f64> {
        Point2::new((u.x - self.cx) / self.fx, (u.y - self.cy) / self.fy)
    }
}

/// How a refinement ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefineStatus {
    /// The step or the cost change fell below tolerance.
    Converged,
    /// The iteration limit was reached first (the pose is the best found).
    MaxIterations,
    /// A point reached the camera plane or the normal equations were singular.
    Degenerate,
}

/// Result of [`refine_pose`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// Camera-from-object pose.
    pub x_c_obj: Isometry3<f64>,
    /// Root-mean-square reprojection error, px (over all points, per coordinate pair).
    pub rms_px: f64,
    /// Iterations done.
    pub iterations: u32,
    /// How it ended.
    pub status: RefineStatus,
}

/// Sum of squared reprojection errors, or `None` if a point is not in front of the camera.
pub fn cost(k: &Intrinsics, x_c_obj: &Isometry3<f64>, obj: &[Point3<f64>], px: &[Point2<f64>]) -> Option<f64> {
    let mut c = 0.0;
    for (x, u) in obj.iter().zip(px) {
        let p = x_c_obj * x;
        if p.z <= 1e-9 {
            return None;
        }
        c += (k.project(&p) - u).norm_squared();
    }
    Some(c)
}

fn rms(cost: f64, n: usize) -> f64 {
    if n == 0 { 0.0 } else { (cost / n as f64).sqrt() }
}

/// Refines `x_init` by Levenberg-Marquardt, at most `max_iterations` iterations.
/// Needs `obj.len() == px.len() >= 3`. Allocates nothing.
pub fn refine_pose(
    k: &Intrinsics,
    obj: &[Point3<f64>],
    px: &[Point2<f64>],
    x_init: &Isometry3<f64>,
    max_iterations: u32,
) -> Refined {
    debug_assert_eq!(obj.len(), px.len());
    let n = obj.len().min(px.len());
    let (obj, px) = (&obj[..n], &px[..n]);
    let mut x = *x_init;
    let Some(mut c) = cost(k, &x, obj, px) else {
        return Refined { x_c_obj: x, rms_px: f64::INFINITY, iterations: 0, status: RefineStatus::Degenerate };
    };
    if n < 3 {
        return Refined { x_c_obj: x, rms_px: rms(c, n), iterations: 0, status: RefineStatus::Degenerate };
    }
    let mut mu = -1.0;
    let mut status = RefineStatus::MaxIterations;
    let mut it = 0;
    while it < max_iterations {
        it += 1;
        let mut jtj = Matrix6::<f64>::zeros();
        let mut jtr = Vector6::<f64>::zeros();
        for (xo, u) in obj.iter().zip(px) {
            let p = x * xo;
            let iz = 1.0 / p.z;
            let (pu, pv) = (k.fx * p.x * iz + k.cx, k.fy * p.y * iz + k.cy);
            let r = [pu - u.x, pv - u.y];
            // d pi / dP, rows for u and v.
            let du = [k.fx * iz, 0.0, -k.fx * p.x * iz * iz];
            let dv = [0.0, k.fy * iz, -k.fy * p.y * iz * iz];
            // dP/d[v, w] = [I, -[P]x]; row a of J = da [I, -[P]x] = [da, P x da].
            let jrow = |d: [f64; 3]| {
                let dv3 = Vector3::from(d);
                let w = p.coords.cross(&dv3);
                Vector6::new(d[0], d[1], d[2], w.x, w.y, w.z)
            };
            for (jr, ri) in [(jrow(du), r[0]), (jrow(dv), r[1])] {
                jtj += jr * jr.transpose();
                jtr += jr * ri;
            }
        }
        if mu < 0.0 {
            mu = 1e-6 * (0..6).map(|i| jtj[(i, i)]).fold(0.0, f64::max);
        }
        // Try steps with growing damping until the cost drops.
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj;
            for i in 0..6 {
                a[(i, i)] += mu * (1.0 + jtj[(i, i)]);
            }
            let Some(chol) = a.cholesky() else {
                mu *= 10.0;
                continue;
            };
            let delta = -chol.solve(&jtr);
            let v = Vector3::new(delta[0], delta[1], delta[2]);
            let w = Vector3::new(delta[3], delta[4], delta[5]);
            let rot = UnitQuaternion::from_scaled_axis(w);
            let cand = Isometry3::from_parts(Translation3::from(rot * x.translation.vector + v), rot * x.rotation);
            match cost(k, &cand, obj, px) {
                Some(c_new) if c_new <= c => {
                    let small_step = delta.norm() < 1e-12 * (1.0 + x.translation.vector.norm());
                    let small_change = c - c_new <= 1e-15 * c.max(1e-30) || c_new < 1e-24;
                    x = cand;
                    c = c_new;
                    mu = (mu / 3.0).max(1e-20);
                    improved = true;
                    if small_step || small_change {
                        status = RefineStatus::Converged;
                    }
                    break;
                }
                _ => mu *= 4.0,
            }
        }
        if !improved {
            // No damped step lowers the cost: at a minimum to machine precision.
            status = RefineStatus::Converged;
            break;
        }
        if status == RefineStatus::Converged {
            break;
        }
    }
    Refined { x_c_obj: x, rms_px: rms(c, n), iterations: it, status }
}
