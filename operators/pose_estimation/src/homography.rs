//! Plane-to-image homography (normalised DLT) and its decomposition into a camera pose.
//!
//! For points `(X, Y, z_plane)` of an object plane and their normalised image points
//! `m = K^-1 [u v 1]^T`, a pinhole camera gives `m ~ H [X Y 1]^T` with `H = [r1 r2 t']`,
//! `t' = t + z_plane r3` (`R = [r1 r2 r3]`, `t` the object origin in the camera frame).

use nalgebra::{
    Isometry3, Matrix3, Point2, Point3, Rotation3, SMatrix, SymmetricEigen, Translation3, UnitQuaternion, Vector3,
};

/// Similarity `T` (translate to the centroid, scale to mean distance sqrt 2) of Hartley's
/// normalisation, as `(cx, cy, s)`: `T p = s (p - c)`.
fn normaliser(points: impl Iterator<Item = (f64, f64)> + Clone) -> (f64, f64, f64) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    for (x, y) in points.clone() {
        sx += x;
        sy += y;
        n += 1;
    }
    let (cx, cy) = (sx / n as f64, sy / n as f64);
    let mean_d = points.map(|(x, y)| (x - cx).hypot(y - cy)).sum::<f64>() / n as f64;
    let s = if mean_d > 0.0 { std::f64::consts::SQRT_2 / mean_d } else { 1.0 };
    (cx, cy, s)
}

/// The homography `H` (normalised so that `||H||_F = 1`) with `img_i ~ H plane_i` from `n >= 4`
/// correspondences, by the normalised DLT; `None` if the points are degenerate (fewer than
/// 4, or collinear). Allocates nothing.
pub fn homography_dlt(plane: &[Point2<f64>], img: &[Point2<f64>]) -> Option<Matrix3<f64>> {
    debug_assert_eq!(plane.len(), img.len());
    if plane.len() < 4 || plane.len() != img.len() {
        return None;
    }
    let (pcx, pcy, ps) = normaliser(plane.iter().map(|p| (p.x, p.y)));
    let (icx, icy, is) = normaliser(img.iter().map(|p| (p.x, p.y)));
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (p, q) in plane.iter().zip(img) {
        let (x, y) = (ps * (p.x - pcx), ps * (p.y - pcy));
        let (u, v) = (is * (q.x - icx), is * (q.y - icy));
        let r1 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r2 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for i in 0..9 {
            for j in 0..9 {
                ata[(i, j)] += r1[i] * r1[j] + r2[i] * r2[j];
            }
        }
    }
    let eig = SymmetricEigen::new(ata);
    let (mut kmin, mut emin, mut esecond) = (0, f64::INFINITY, f64::INFINITY);
    for k in 0..9 {
        let e = eig.eigenvalues[k];
        if e < emin {
            esecond = emin;
            emin = e;
            kmin = k;
        } else if e < esecond {
            esecond = e;
        }
    }
    // A unique null vector needs a clear gap to the next eigenvalue (degenerate layouts have
    // a 2-D null space).
    if !esecond.is_finite() || esecond <= 1e-12 * eig.eigenvalues.amax() {
        return None;
    }
    let h = eig.eigenvectors.column(kmin);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    // Undo the normalisations: H = T_img^-1 Hn T_plane.
    let t_plane = Matrix3::new(ps, 0.0, -ps * pcx, 0.0, ps, -ps * pcy, 0.0, 0.0, 1.0);
    let t_img_inv = Matrix3::new(1.0 / is, 0.0, icx, 0.0, 1.0 / is, icy, 0.0, 0.0, 1.0);
    let hm = t_img_inv * hn * t_plane;
    let norm = hm.norm();
    (norm.is_finite() && norm > 0.0).then(|| hm / norm)
}

/// The nearest rotation (Frobenius norm) to `m`, via SVD with the determinant fixed to +1.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let mut d = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    Rotation3::from_matrix_unchecked(u * d * v_t)
}

/// Camera-from-object pose `x_c_obj` from a homography between the object plane
/// `z = z_plane` (object frame, coordinates X, Y) and NORMALISED image points, with the object
/// in front of the camera. `None` if `H` is degenerate.
pub fn pose_from_homography(h: &Matrix3<f64>, z_plane: f64) -> Option<Isometry3<f64>> {
    let h1: Vector3<f64> = h.column(0).into();
    let h2: Vector3<f64> = h.column(1).into();
    let h3: Vector3<f64> = h.column(2).into();
    let scale = 0.5 * (h1.norm() + h2.norm());
    if !scale.is_finite() || scale <= 0.0 {
        return None;
    }
    // The plane origin must be in front of the camera: t'.z > 0.
    let lambda = if h3.z >= 0.0 { 1.0 / scale } else { -1.0 / scale };
    let r1 = h1 * lambda;
    let r2 = h2 * lambda;
    let r = nearest_rotation(&Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]));
    let t_plane = h3 * lambda;
    let t = t_plane - r * Vector3::new(0.0, 0.0, z_plane);
    Some(Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_rotation_matrix(&r)))
}

/// The other pose a small planar target may be mistaken for: the plane's normal mirrored about
/// the line of sight to `center_obj` (a point of the target, object frame), turning about that
/// point. With near-orthographic views both poses explain the image almost equally well;
/// refining both and keeping the better one resolves the ambiguity.
pub fn flipped_pose(x_c_obj: &Isometry3<f64>, center_obj: &Point3<f64>) -> Isometry3<f64> {
    let c = x_c_obj * center_obj;
    let los = c.coords.normalize();
    let n = x_c_obj.rotation * Vector3::z();
    let n_flip = los * (2.0 * n.dot(&los)) - n;
    let turn = UnitQuaternion::rotation_between(&n, &n_flip).unwrap_or_else(UnitQuaternion::identity);
    // Rotate about the target point c: p -> turn (p - c) + c.
    let rot = turn * x_c_obj.rotation;
    let t = turn * (x_c_obj.translation.vector - c.coords) + c.coords;
    Isometry3::from_parts(Translation3::from(t), rot)
}
