//! Ray intersections with the scene's analytic solids, in each solid's own frame.
//!
//! A ray is `o + t d` with `t > 0`; `d` need not be unit length (the renderer passes camera rays
//! with `d_c.z = 1`, so `t` is the depth along the optical axis in every frame).

/// The first surface a ray meets: its parameter `t`, the face, and the local hit point x, y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Hit {
    pub t: f64,
    pub face: Face,
    pub x: f64,
    pub y: f64,
}

/// Which face of a solid was hit; the renderer derives normal and material from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Face {
    /// +z cap (plate top of the tray, palm of the disk).
    Top,
    /// -z cap.
    Bottom,
    /// Outer cylinder wall (normal radial outwards).
    OuterWall,
    /// Tray rim's top annulus (+z).
    RimTop,
    /// Tray rim's inner wall (normal radial inwards).
    InnerWall,
    /// Box face with outward normal along +-axis (axis 0..3, sign).
    BoxSide(u8, bool),
}

#[inline]
fn nearer(best: &mut Option<Hit>, t: f64, face: Face, x: f64, y: f64) {
    if t > 1e-9 && best.is_none_or(|b| t < b.t) {
        *best = Some(Hit { t, face, x, y });
    }
}

/// Ray against the plane `z = z0` restricted to `r_in^2 <= x^2 + y^2 <= r_out^2`.
#[inline]
fn annulus(best: &mut Option<Hit>, o: &[f64; 3], d: &[f64; 3], z0: f64, r_in2: f64, r_out2: f64, face: Face) {
    if d[2] == 0.0 {
        return;
    }
    let t = (z0 - o[2]) / d[2];
    let x = o[0] + t * d[0];
    let y = o[1] + t * d[1];
    let r2 = x * x + y * y;
    if r2 <= r_out2 && r2 >= r_in2 {
        nearer(best, t, face, x, y);
    }
}

/// Both roots `t0 <= t1` of `|o.xy + t d.xy|^2 = r^2`, if real.
#[inline]
fn cylinder_roots(o: &[f64; 3], d: &[f64; 3], r: f64) -> Option<(f64, f64)> {
    let a = d[0] * d[0] + d[1] * d[1];
    if a == 0.0 {
        return None;
    }
    let b = o[0] * d[0] + o[1] * d[1];
    let c = o[0] * o[0] + o[1] * o[1] - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-b - s) / a, (-b + s) / a))
}

/// The solid cylinder `x^2 + y^2 <= r^2, z0 <= z <= z1`, ray origin outside it.
pub(super) fn cylinder(o: &[f64; 3], d: &[f64; 3], r: f64, z0: f64, z1: f64) -> Option<Hit> {
    let mut best = None;
    let r2 = r * r;
    annulus(&mut best, o, d, z1, -1.0, r2, Face::Top);
    annulus(&mut best, o, d, z0, -1.0, r2, Face::Bottom);
    if let Some((t0, _)) = cylinder_roots(o, d, r) {
        let z = o[2] + t0 * d[2];
        if (z0..=z1).contains(&z) {
            nearer(&mut best, t0, Face::OuterWall, o[0] + t0 * d[0], o[1] + t0 * d[1]);
        }
    }
    best
}

/// The tray: solid cylinder of radius `r`, `z0 <= z <= z1`, minus the cavity
/// `x^2 + y^2 < r_in^2, z > z_plate`. Ray origin outside the solid.
///
/// The first boundary point along the ray is the hit; for a ray from outside, the only
/// reachable crossings are the outer wall entering, the rim top, the plate top, the inner wall
/// leaving the axis (from inside the cavity) and the bottom.
pub(super) fn tray(o: &[f64; 3], d: &[f64; 3], r: f64, r_in: f64, z0: f64, z_plate: f64, z1: f64) -> Option<Hit> {
    let (r2, r_in2) = (r * r, r_in * r_in);
    // Fast path: the ray crosses the rim-top plane and the plate plane both inside the cavity
    // radius, going down; the cavity is convex, so the plate is the first hit.
    if d[2] < 0.0 && o[2] > z1 {
        let inv_dz = 1.0 / d[2];
        let t1 = (z1 - o[2]) * inv_dz;
        let (x1, y1) = (o[0] + t1 * d[0], o[1] + t1 * d[1]);
        if x1 * x1 + y1 * y1 < r_in2 {
            let tp = (z_plate - o[2]) * inv_dz;
            let (xp, yp) = (o[0] + tp * d[0], o[1] + tp * d[1]);
            if xp * xp + yp * yp < r_in2 {
                return Some(Hit { t: tp, face: Face::Top, x: xp, y: yp });
            }
        }
    }
    let mut best = None;
    annulus(&mut best, o, d, z1, r_in2, r2, Face::RimTop);
    annulus(&mut best, o, d, z_plate, -1.0, r_in2, Face::Top);
    annulus(&mut best, o, d, z0, -1.0, r2, Face::Bottom);
    if let Some((t0, _)) = cylinder_roots(o, d, r) {
        let z = o[2] + t0 * d[2];
        if (z0..=z1).contains(&z) {
            nearer(&mut best, t0, Face::OuterWall, o[0] + t0 * d[0], o[1] + t0 * d[1]);
        }
    }
    if let Some((_, t1)) = cylinder_roots(o, d, r_in) {
        let z = o[2] + t1 * d[2];
        if (z_plate..=z1).contains(&z) {
            nearer(&mut best, t1, Face::InnerWall, o[0] + t1 * d[0], o[1] + t1 * d[1]);
        }
    }
    best
}

/// Axis-aligned box `|p - c| <= h` (slab method), ray origin outside it.
pub(super) fn aabb(o: &[f64; 3], d: &[f64; 3], c: &[f64; 3], h: &[f64; 3]) -> Option<Hit> {
    let mut t_near = f64::NEG_INFINITY;
    let mut t_far = f64::INFINITY;
    let mut face = Face::BoxSide(0, false);
    for k in 0..3 {
        let lo = c[k] - h[k] - o[k];
        let hi = c[k] + h[k] - o[k];
        if d[k] == 0.0 {
            if lo > 0.0 || hi < 0.0 {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[k];
        let (ta, tb) = (lo * inv, hi * inv);
        // Entering through the low face means the outward normal is -axis.
        let (t_in, positive_face) = if ta < tb { (ta, false) } else { (tb, true) };
        let t_out = ta.max(tb);
        if t_in > t_near {
            t_near = t_in;
            face = Face::BoxSide(k as u8, positive_face);
        }
        t_far = t_far.min(t_out);
    }
    if t_near > t_far || t_near <= 1e-9 {
        return None;
    }
    Some(Hit { t: t_near, face, x: 0.0, y: 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_hit_from_above_and_side() {
        let h = cylinder(&[0.0, 0.0, 2.0], &[0.0, 0.0, -1.0], 1.0, -0.5, 0.5).unwrap();
        assert_eq!(h.face, Face::Top);
        assert!((h.t - 1.5).abs() < 1e-12);
        let h = cylinder(&[3.0, 0.0, 0.0], &[-1.0, 0.0, 0.0], 1.0, -0.5, 0.5).unwrap();
        assert_eq!(h.face, Face::OuterWall);
        assert!((h.t - 2.0).abs() < 1e-12);
        assert!(cylinder(&[3.0, 0.0, 1.0], &[-1.0, 0.0, 0.0], 1.0, -0.5, 0.5).is_none());
    }

    #[test]
    fn tray_faces() {
        let (r, ri, z0, zp, z1) = (1.0, 0.9, -0.1, -0.05, 0.1);
        // Straight down in the cavity: plate top at zp.
        let h = tray(&[0.0, 0.0, 1.0], &[0.0, 0.0, -1.0], r, ri, z0, zp, z1).unwrap();
        assert_eq!(h.face, Face::Top);
        assert!((h.t - 1.05).abs() < 1e-12);
        // Straight down on the rim.
        let h = tray(&[0.95, 0.0, 1.0], &[0.0, 0.0, -1.0], r, ri, z0, zp, z1).unwrap();
        assert_eq!(h.face, Face::RimTop);
        // Horizontal ray inside the cavity height, from far outside: outer wall first.
        let h = tray(&[5.0, 0.0, 0.0], &[-1.0, 0.0, 0.0], r, ri, z0, zp, z1).unwrap();
        assert_eq!(h.face, Face::OuterWall);
        // Steep ray entering the cavity near its edge and hitting the far inner wall.
        let h = tray(&[0.0, 0.0, 0.2], &[1.0, 0.0, -0.2], r, ri, z0, zp, z1).unwrap();
        assert_eq!(h.face, Face::InnerWall);
        assert!((h.t - 0.9).abs() < 1e-12);
    }

    #[test]
    fn box_faces() {
        let h = aabb(&[0.0, 0.0, 5.0], &[0.0, 0.0, -1.0], &[0.0; 3], &[1.0; 3]).unwrap();
        assert_eq!(h.face, Face::BoxSide(2, true));
        assert!((h.t - 4.0).abs() < 1e-12);
        let h = aabb(&[-5.0, 0.5, 0.0], &[1.0, 0.0, 0.0], &[0.0; 3], &[1.0; 3]).unwrap();
        assert_eq!(h.face, Face::BoxSide(0, false));
        assert!(aabb(&[-5.0, 2.0, 0.0], &[1.0, 0.0, 0.0], &[0.0; 3], &[1.0; 3]).is_none());
    }
}
