//! Contact manifolds (surface contact patches) between two convex shapes, in closed form.
//!
//! Parry (GJK/EPA, [`crate::geometry::Narrowphase`]) gives the closest features' normal. From that
//! normal each shape offers the feature facing the other one:
//! - a planar face: a box face (rectangle) or a cylinder cap (disc),
//! - a line: a generator of a cylinder's side or a capsule's side,
//! - nothing (an edge or a rim seen at an angle): then the single parry point is the contact.
//!
//! Face against face (the disk's palm under the tray's bottom, the tray's bottom on a support's
//! top): the patch is the intersection of the two regions; an affine gap over a convex region is
//! smallest at an extreme point, so the patch is represented by its extreme points: polygon
//! vertices inside the other face, edge crossings, points on the circle arcs that bound it (a fixed
//! grid of `RIM_SAMPLES` angles attached to the body, the arc ends, and the exact deepest point of
//! the arc when the faces are tilted, i.e. the pivot on a rim). The tray can therefore rest flat
//! (support polygon = the patch) and pivot on its rim or a support's edge (deepest point).
//! Face against line (the tray's side on the wall): the line clipped to the face, two points.
//!
//! Those extreme points carry the patch's normal force (its support polygon) but would put all of
//! its friction on the boundary: twisting friction `mu N R` instead of `2/3 mu N R` for a disc
//! under uniform pressure. A face-face patch therefore also carries friction samples
//! ([`Manifold::samples`]): points spread over the contact area, each with a share `w_k`
//! (`sum w_k = 1`) of the patch's total normal impulse as its friction bound (the solver's
//! `PatchFriction` rows), i.e. a discretised pressure field `p(x)`. The smaller face is sampled:
//! - a disc: `DISC_RINGS` equal-area annuli of `DISC_SECTORS` cells, each sample at its annulus'
//!   first-moment radius `2/3 (b^3 - a^3) / (b^2 - a^2)`, so a disc lying inside the other face has
//!   twisting limit exactly `mu N 2/3 R` about its centre (cells whose sample lies outside the other
//!   face are dropped);
//! - a rectangle: rows along its long axis, each clipped to the other face and cut into
//!   `ROW_SAMPLES` equal cells sampled at their midpoints, so a row of length `L` has twisting
//!   limit exactly `mu N L/4` about its midpoint.
//!
//! The weights here are the cells' area shares (uniform pressure). The solver tilts them
//! (exponentially, the least-biased tilt) so that their centre is the centre of pressure of the
//! patch's normal impulses, and the friction acts where the normal force does. A rigid model
//! cannot tell the pressure distribution; this is the assumption. The translational limit is
//! `mu N` whatever the weights.
//!
//! Each point carries the points on both surfaces, the normal (from shape b toward shape a), the
//! gap along it (negative = penetration) and a feature id stable over time (for warm starts).

use nalgebra::{Isometry3, Vector2, Vector3};

use crate::geometry::{Narrowphase, ParryShape, Shape};

/// Points on the rim of a full disc patch (fixed angles in the body frame).
pub const RIM_SAMPLES: usize = 8;
/// Capacity of one manifold.
pub const MAX_MANIFOLD_POINTS: usize = 48;
/// Equal-area annuli of a sampled disc patch.
pub const DISC_RINGS: usize = 2;
/// Cells per annulus of a sampled disc patch.
pub const DISC_SECTORS: usize = 6;
/// Cells per row of a sampled rectangular patch.
pub const ROW_SAMPLES: usize = 4;
/// Friction samples of one patch at most (4 rows of a squat rectangle).
pub const MAX_FRICTION_SAMPLES: usize = 4 * ROW_SAMPLES;

/// A cap is a face when its normal is within this angle of the contact normal (cos).
const COS_FACE: f64 = 0.9396926207859084; // cos 20 deg
/// A cylinder or capsule side is a line when its axis is within this angle of the tangent plane.
const SIN_SIDE: f64 = 0.17364817766693033; // sin 10 deg
/// Two faces form a patch only when they are within 30 deg of anti-parallel.
const COS_ANTIPARALLEL: f64 = 0.8660254037844387;

/// One point of a contact patch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ManifoldPoint {
    /// Point on the surface of shape a [m, world].
    pub p_a: Vector3<f64>,
    /// Point on the surface of shape b [m, world].
    pub p_b: Vector3<f64>,
    /// Unit normal from b toward a [world].
    pub n: Vector3<f64>,
    /// Signed gap along `n` [m]; negative = penetration.
    pub gap: f64,
    /// Feature id, stable while the same features touch.
    pub feature: u32,
}

impl ManifoldPoint {
    const ZERO: ManifoldPoint = ManifoldPoint {
        p_a: Vector3::new(0.0, 0.0, 0.0),
        p_b: Vector3::new(0.0, 0.0, 0.0),
        n: Vector3::new(0.0, 0.0, 1.0),
        gap: 0.0,
        feature: 0,
    };
}

/// A fixed-capacity list of contact points, and the friction samples of a face-face patch.
#[derive(Clone, Debug)]
pub struct Manifold {
    points: [ManifoldPoint; MAX_MANIFOLD_POINTS],
    len: usize,
    samples: [ManifoldPoint; MAX_FRICTION_SAMPLES],
    weights: [f64; MAX_FRICTION_SAMPLES],
    n_samples: usize,
}

impl Default for Manifold {
    fn default() -> Self {
        Manifold {
            points: [ManifoldPoint::ZERO; MAX_MANIFOLD_POINTS],
            len: 0,
            samples: [ManifoldPoint::ZERO; MAX_FRICTION_SAMPLES],
            weights: [0.0; MAX_FRICTION_SAMPLES],
            n_samples: 0,
        }
    }
}

impl Manifold {
    /// The points carrying the normal force (extreme points of the patch, or a single point).
    pub fn points(&self) -> &[ManifoldPoint] {
        &self.points[..self.len]
    }
    /// Friction samples of a face-face patch and their area shares (summing to 1); empty for other contacts, whose points carry their own friction.
    pub fn samples(&self) -> (&[ManifoldPoint], &[f64]) {
        (&self.samples[..self.n_samples], &self.weights[..self.n_samples])
    }
    pub fn clear(&mut self) {
        self.len = 0;
        self.n_samples = 0;
    }
    fn push_sample(&mut self, p: ManifoldPoint, area: f64) {
        if self.n_samples < MAX_FRICTION_SAMPLES {
            self.samples[self.n_samples] = p;
            self.weights[self.n_samples] = area;
            self.n_samples += 1;
        } else {
            debug_assert!(false, "friction sample capacity exceeded");
        }
    }
    fn push(&mut self, p: ManifoldPoint) {
        if self.len < MAX_MANIFOLD_POINTS {
            self.points[self.len] = p;
            self.len += 1;
        } else {
            debug_assert!(false, "manifold capacity exceeded");
        }
    }
}

/// The feature of a shape facing a direction.
#[derive(Clone, Copy, Debug)]
enum Feature {
    Face(Face),
    Line { p0: Vector3<f64>, p1: Vector3<f64> },
    None,
}

#[derive(Clone, Copy, Debug)]
struct Face {
    /// Centre of the face.
    c: Vector3<f64>,
    /// Outward unit normal.
    n: Vector3<f64>,
    /// In-plane orthonormal axes.
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    region: Region,
}

#[derive(Clone, Copy, Debug)]
enum Region {
    Disc { r: f64 },
    Rect { h1: f64, h2: f64 },
}

impl Face {
    fn vertices(&self) -> Option<[Vector3<f64>; 4]> {
        match self.region {
            Region::Rect { h1, h2 } => {
                let (a, b) = (self.e1 * h1, self.e2 * h2);
                Some([self.c + a + b, self.c - a + b, self.c - a - b, self.c + a - b])
            }
            Region::Disc { .. } => None,
        }
    }

    /// Is `x` (projected orthogonally onto the face plane) inside the region (with tolerance)?
    fn area(&self) -> f64 {
        match self.region {
            Region::Rect { h1, h2 } => 4.0 * h1 * h2,
            Region::Disc { r } => std::f64::consts::PI * r * r,
        }
    }

    fn contains(&self, x: &Vector3<f64>, tol: f64) -> bool {
        let d = x - self.c;
        let (u, v) = (d.dot(&self.e1), d.dot(&self.e2));
        match self.region {
            Region::Rect { h1, h2 } => u.abs() <= h1 + tol && v.abs() <= h2 + tol,
            Region::Disc { r } => u * u + v * v <= (r + tol) * (r + tol),
        }
    }
}

fn feature_facing(shape: &Shape, x: &Isometry3<f64>, dir: &Vector3<f64>) -> Feature {
    let r = x.rotation;
    let c = x.translation.vector;
    match *shape {
        Shape::Cuboid { half_extents } => {
            let axes = [r * Vector3::x(), r * Vector3::y(), r * Vector3::z()];
            let mut best = 0;
            let mut best_dot = 0.0;
            for (i, a) in axes.iter().enumerate() {
                let d = a.dot(dir);
                if d.abs() > best_dot {
                    best_dot = d.abs();
                    best = i;
                }
            }
            let s = if axes[best].dot(dir) >= 0.0 { 1.0 } else { -1.0 };
            let (i1, i2) = ((best + 1) % 3, (best + 2) % 3);
            Feature::Face(Face {
                c: c + axes[best] * (s * half_extents[best]),
                n: axes[best] * s,
                e1: axes[i1],
                e2: axes[i2],
                region: Region::Rect { h1: half_extents[i1], h2: half_extents[i2] },
            })
        }
        Shape::Cylinder { radius, half_height } => {
            let a = r * Vector3::z();
            let d = a.dot(dir);
            if d.abs() >= COS_FACE {
                let s = d.signum();
                Feature::Face(Face {
                    c: c + a * (s * half_height),
                    n: a * s,
                    e1: r * Vector3::x(),
                    e2: r * Vector3::y(),
                    region: Region::Disc { r: radius },
                })
            } else if d.abs() <= SIN_SIDE {
                let u = (dir - a * d).normalize();
                Feature::Line { p0: c - a * half_height + u * radius, p1: c + a * half_height + u * radius }
            } else {
                Feature::None
            }
        }
        Shape::Capsule { a, b, radius } => {
            let (pa, pb) = (x * nalgebra::Point3::from(a), x * nalgebra::Point3::from(b));
            let axis = pb - pa;
            let len = axis.norm();
            if len < 1e-12 {
                return Feature::None;
            }
            let ax = axis / len;
            let d = ax.dot(dir);
            if d.abs() <= SIN_SIDE {
                let u = (dir - ax * d).normalize();
                Feature::Line { p0: pa.coords + u * radius, p1: pb.coords + u * radius }
            } else {
                Feature::None
            }
        }
    }
}

/// Builds the contact manifold of shape a (pose `x_a`) against shape b (pose `x_b`), keeping
/// points with gap below `margin` [m]. Returns without points when the shapes are farther apart.
#[allow(clippy::too_many_arguments)]
pub(crate) fn contact_manifold(
    np: &mut Narrowphase,
    shape_a: &Shape,
    parry_a: &ParryShape,
    x_a: &Isometry3<f64>,
    shape_b: &Shape,
    parry_b: &ParryShape,
    x_b: &Isometry3<f64>,
    margin: f64,
    out: &mut Manifold,
) {
    out.clear();
    let Some(mut pc) = np.contact(parry_a, x_a, parry_b, x_b, margin) else {
        return;
    };
    // EPA on exactly touching shapes (zero depth) can return the normal with the wrong sign;
    // the separating direction of two convex shapes in shallow contact points from a's centre
    // toward b's.
    let ca = x_a * nalgebra::Point3::from(shape_a.bounding_center());
    let cb = x_b * nalgebra::Point3::from(shape_b.bounding_center());
    if (cb - ca).dot(&pc.n_ab) < 0.0 {
        pc.n_ab = -pc.n_ab;
    }
    let fa = feature_facing(shape_a, x_a, &pc.n_ab);
    let fb = feature_facing(shape_b, x_b, &(-pc.n_ab));
    match (fa, fb) {
        (Feature::Face(a), Feature::Face(b)) if a.n.dot(&b.n) < -COS_ANTIPARALLEL => {
            face_face(&a, &b, margin, out);
        }
        (Feature::Line { p0, p1 }, Feature::Face(b)) => {
            line_face(&p0, &p1, &b, margin, false, out);
        }
        (Feature::Face(a), Feature::Line { p0, p1 }) => {
            line_face(&p0, &p1, &a, margin, true, out);
        }
        _ => {}
    }
    if out.len == 0 && pc.dist <= margin {
        out.push(ManifoldPoint { p_a: pc.p_a, p_b: pc.p_b, n: -pc.n_ab, gap: pc.dist, feature: 0x800 });
    }
}

/// Point of the patch on a's surface: gap along b's normal.
fn point_on_a(x_a: Vector3<f64>, b: &Face, feature: u32) -> ManifoldPoint {
    let gap = (x_a - b.c).dot(&b.n);
    ManifoldPoint { p_a: x_a, p_b: x_a - b.n * gap, n: b.n, gap, feature }
}

/// Point of the patch on b's surface: gap along a's normal (the face it touches).
fn point_on_b(x_b: Vector3<f64>, a: &Face, feature: u32) -> ManifoldPoint {
    let gap = (x_b - a.c).dot(&a.n);
    ManifoldPoint { p_a: x_b - a.n * gap, p_b: x_b, n: -a.n, gap, feature }
}

fn push_if_close(out: &mut Manifold, p: ManifoldPoint, margin: f64) {
    if p.gap <= margin {
        out.push(p);
    }
}

/// Face a against face b (normals roughly opposite).
fn face_face(a: &Face, b: &Face, margin: f64, out: &mut Manifold) {
    const TOL: f64 = 1e-9;
    // (i) vertices of b inside a, (ii) vertices of a inside b.
    if let Some(vb) = b.vertices() {
        for (i, x) in vb.iter().enumerate() {
            if a.contains(x, TOL) {
                push_if_close(out, point_on_b(*x, a, 0x10 + i as u32), margin);
            }
        }
    }
    if let Some(va) = a.vertices() {
        for (i, x) in va.iter().enumerate() {
            if b.contains(x, TOL) {
                push_if_close(out, point_on_a(*x, b, 0x20 + i as u32), margin);
            }
        }
        // (iii) edge crossings of two rectangles, in b's plane.
        if let Some(vb) = b.vertices() {
            let to2 = |x: &Vector3<f64>| {
                let d = x - b.c;
                Vector2::new(d.dot(&b.e1), d.dot(&b.e2))
            };
            for i in 0..4 {
                let (p, q) = (to2(&va[i]), to2(&va[(i + 1) % 4]));
                for j in 0..4 {
                    let (r, s) = (to2(&vb[j]), to2(&vb[(j + 1) % 4]));
                    if let Some(t) = segment_intersection(&p, &q, &r, &s) {
                        let x_a = va[i] + (va[(i + 1) % 4] - va[i]) * t;
                        push_if_close(out, point_on_a(x_a, b, 0x40 + (i * 4 + j) as u32), margin);
                    }
                }
            }
        }
    }
    // (iv) arcs of disc boundaries inside the other region.
    if let Region::Disc { r } = a.region {
        disc_arcs(a, r, b, true, margin, out);
    }
    if let Region::Disc { r } = b.region {
        disc_arcs(b, r, a, false, margin, out);
    }
    if out.len > 0 {
        friction_samples(a, b, margin, out);
    }
}

/// Spreads the friction of the patch of faces a and b over its area (see the module doc).
fn friction_samples(a: &Face, b: &Face, margin: f64, out: &mut Manifold) {
    use std::f64::consts::TAU;
    let s_is_a = a.area() <= b.area();
    let (s, o) = if s_is_a { (a, b) } else { (b, a) };
    let make = |x: Vector3<f64>, k: usize| {
        let feature = 0x1000 + k as u32;
        if s_is_a { point_on_a(x, o, feature) } else { point_on_b(x, o, feature) }
    };
    let mut k = 0usize;
    match s.region {
        Region::Disc { r } => {
            let cell = std::f64::consts::PI * r * r / (DISC_RINGS * DISC_SECTORS) as f64;
            for ring in 0..DISC_RINGS {
                let (ri, ro) =
                    (r * (ring as f64 / DISC_RINGS as f64).sqrt(), r * ((ring + 1) as f64 / DISC_RINGS as f64).sqrt());
                let rho = 2.0 / 3.0 * (ro * ro * ro - ri * ri * ri) / (ro * ro - ri * ri);
                for sector in 0..DISC_SECTORS {
                    let ang = TAU * (sector as f64 + 0.5 * (ring % 2) as f64) / DISC_SECTORS as f64;
                    let x = s.c + (s.e1 * ang.cos() + s.e2 * ang.sin()) * rho;
                    if o.contains(&x, 1e-9) {
                        let p = make(x, k);
                        if p.gap <= margin {
                            out.push_sample(p, cell);
                        }
                    }
                    k += 1;
                }
            }
        }
        Region::Rect { h1, h2 } => {
            let (e_long, hl, e_short, hs) = if h1 >= h2 { (s.e1, h1, s.e2, h2) } else { (s.e2, h2, s.e1, h1) };
            let rows = if 4.0 * hs <= hl { 2 } else { 4 };
            for row in 0..rows {
                let v = -hs + (row as f64 + 0.5) * 2.0 * hs / rows as f64;
                let (p0, p1) = (s.c - e_long * hl + e_short * v, s.c + e_long * hl + e_short * v);
                if let Some((t0, t1)) = clip_segment(&p0, &p1, o) {
                    let cell = (t1 - t0) * 2.0 * hl * (2.0 * hs / rows as f64) / ROW_SAMPLES as f64;
                    for col in 0..ROW_SAMPLES {
                        let t = t0 + (col as f64 + 0.5) * (t1 - t0) / ROW_SAMPLES as f64;
                        let p = make(p0 + (p1 - p0) * t, k + col);
                        if p.gap <= margin && cell > 0.0 {
                            out.push_sample(p, cell);
                        }
                    }
                }
                k += ROW_SAMPLES;
            }
        }
    }
    let kept = out.n_samples;
    let total: f64 = out.weights[..kept].iter().sum();
    for w in out.weights[..kept].iter_mut() {
        *w /= total;
    }
}

/// Parameter t in [0, 1] along p-q where it crosses segment r-s, if it does.
fn segment_intersection(p: &Vector2<f64>, q: &Vector2<f64>, r: &Vector2<f64>, s: &Vector2<f64>) -> Option<f64> {
    let d1 = q - p;
    let d2 = s - r;
    let den = d1.x * d2.y - d1.y * d2.x;
    if den.abs() < 1e-14 {
        return None;
    }
    let w = r - p;
    let t = (w.x * d2.y - w.y * d2.x) / den;
    let u = (w.x * d1.y - w.y * d1.x) / den;
    if (0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u) { Some(t) } else { None }
}

/// Points on the boundary circle of disc face `d` (radius `r`) that lie inside face `o`.
/// `d_is_a`: the disc belongs to shape a (its points are measured along o's normal).
fn disc_arcs(d: &Face, r: f64, o: &Face, d_is_a: bool, margin: f64, out: &mut Manifold) {
    use std::f64::consts::TAU;
    // Project the other face into d's plane along the reference normal (b's normal).
    let n_ref = if d_is_a { o.n } else { d.n };
    let den = n_ref.dot(&d.n);
    if den.abs() < 1e-6 {
        return;
    }
    let to2 = |x: &Vector3<f64>| {
        let xp = x - n_ref * ((x - d.c).dot(&d.n) / den);
        let w = xp - d.c;
        Vector2::new(w.dot(&d.e1), w.dot(&d.e2))
    };
    // Arcs as (start, end) angles with end > start, at most 4.
    let mut arcs = [(0.0f64, 0.0f64); 4];
    let mut n_arcs = 0usize;
    let mut full = false;
    match o.region {
        Region::Disc { r: ro } => {
            let c2 = to2(&o.c);
            let dist = c2.norm();
            if dist + r <= ro {
                full = true;
            } else if dist < r + ro && dist + ro > r {
                let cos_a = ((dist * dist + r * r - ro * ro) / (2.0 * dist * r)).clamp(-1.0, 1.0);
                let alpha = cos_a.acos();
                let phi = c2.y.atan2(c2.x);
                arcs[0] = (phi - alpha, phi + alpha);
                n_arcs = 1;
            }
        }
        Region::Rect { .. } => {
            let v3 = o.vertices().expect("rect");
            let poly = [to2(&v3[0]), to2(&v3[1]), to2(&v3[2]), to2(&v3[3])];
            let mut angles = [0.0f64; 8];
            let mut n_ang = 0;
            for i in 0..4 {
                let (p, q) = (poly[i], poly[(i + 1) % 4]);
                let e = q - p;
                // |p + t e|^2 = r^2
                let (qa, qb, qc) = (e.dot(&e), 2.0 * p.dot(&e), p.dot(&p) - r * r);
                let disc = qb * qb - 4.0 * qa * qc;
                if qa < 1e-18 || disc <= 0.0 {
                    continue;
                }
                let sq = disc.sqrt();
                for t in [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)] {
                    if (0.0..=1.0).contains(&t) && n_ang < 8 {
                        let x = p + e * t;
                        angles[n_ang] = x.y.atan2(x.x);
                        n_ang += 1;
                    }
                }
            }
            let inside = |ang: f64| convex_contains(&poly, &Vector2::new(r * ang.cos(), r * ang.sin()));
            if n_ang == 0 {
                full = inside(0.0);
            } else {
                let angles = &mut angles[..n_ang];
                angles.sort_by(|x, y| x.total_cmp(y));
                for k in 0..n_ang {
                    let start = angles[k];
                    let end = if k + 1 < n_ang { angles[k + 1] } else { angles[0] + TAU };
                    if end - start > 1e-12 && inside(0.5 * (start + end)) && n_arcs < 4 {
                        arcs[n_arcs] = (start, end);
                        n_arcs += 1;
                    }
                }
            }
        }
    }
    if full {
        arcs[0] = (0.0, TAU);
        n_arcs = 1;
    }
    if n_arcs == 0 {
        return;
    }
    let side = if d_is_a { 0x100 } else { 0x200 };
    let at = |ang: f64| d.c + (d.e1 * ang.cos() + d.e2 * ang.sin()) * r;
    let make = |ang: f64, feature: u32| {
        if d_is_a { point_on_a(at(ang), o, feature) } else { point_on_b(at(ang), o, feature) }
    };
    // Deepest point of the circle: gap(ang) affine in (cos, sin).
    // The gap of a point of d is measured along o's normal in both cases.
    let (g1, g2) = (d.e1.dot(&o.n), d.e2.dot(&o.n));
    let amplitude = r * (g1 * g1 + g2 * g2).sqrt();
    let deepest = (-g2).atan2(-g1);
    for (ai, &(start, end)) in arcs[..n_arcs].iter().enumerate() {
        let is_full = end - start >= TAU - 1e-12;
        if !is_full {
            push_if_close(out, make(start, side + 0x40 + 2 * ai as u32), margin);
            push_if_close(out, make(end, side + 0x41 + 2 * ai as u32), margin);
        }
        for k in 0..RIM_SAMPLES {
            let ang = TAU * k as f64 / RIM_SAMPLES as f64;
            // Shift into [start, start + TAU).
            let ang = start + (ang - start).rem_euclid(TAU);
            if is_full || (ang > start && ang < end) {
                push_if_close(out, make(ang, side + k as u32), margin);
            }
        }
        if amplitude > 1e-7 {
            let ang = start + (deepest - start).rem_euclid(TAU);
            if is_full || ang < end {
                push_if_close(out, make(ang, side + 0x80), margin);
            }
        }
    }
}

fn convex_contains(poly: &[Vector2<f64>; 4], x: &Vector2<f64>) -> bool {
    let mut sign = 0.0f64;
    for i in 0..4 {
        let (p, q) = (poly[i], poly[(i + 1) % 4]);
        let e = q - p;
        let w = x - p;
        let cr = e.x * w.y - e.y * w.x;
        if cr.abs() < 1e-15 {
            continue;
        }
        if sign == 0.0 {
            sign = cr.signum();
        } else if cr.signum() != sign {
            return false;
        }
    }
    true
}

/// The parameter interval `[t0, t1]` of segment `p0 + t (p1 - p0)`, `t` in [0, 1], whose orthogonal
/// projection onto face `f`'s plane lies in its region; `None` if it misses it.
fn clip_segment(p0: &Vector3<f64>, p1: &Vector3<f64>, f: &Face) -> Option<(f64, f64)> {
    let to2 = |x: &Vector3<f64>| {
        let w = x - f.c;
        Vector2::new(w.dot(&f.e1), w.dot(&f.e2))
    };
    let (y0, y1) = (to2(p0), to2(p1));
    let dy = y1 - y0;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    match f.region {
        Region::Rect { h1, h2 } => {
            for (k, h) in [(0usize, h1), (1usize, h2)] {
                let (s, ds) = (y0[k], dy[k]);
                if ds.abs() < 1e-15 {
                    if s.abs() > h {
                        return None;
                    }
                } else {
                    let (ta, tb) = ((-h - s) / ds, (h - s) / ds);
                    t0 = t0.max(ta.min(tb));
                    t1 = t1.min(ta.max(tb));
                }
            }
        }
        Region::Disc { r } => {
            let (qa, qb, qc) = (dy.dot(&dy), 2.0 * y0.dot(&dy), y0.dot(&y0) - r * r);
            if qa < 1e-18 {
                if qc > 0.0 {
                    return None;
                }
            } else {
                let disc = qb * qb - 4.0 * qa * qc;
                if disc < 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                t0 = t0.max((-qb - sq) / (2.0 * qa));
                t1 = t1.min((-qb + sq) / (2.0 * qa));
            }
        }
    }
    if t0 > t1 { None } else { Some((t0, t1)) }
}

/// A line on one shape's surface against a face of the other. `line_on_b`: the line belongs to
/// shape b and the face to shape a.
fn line_face(p0: &Vector3<f64>, p1: &Vector3<f64>, f: &Face, margin: f64, line_on_b: bool, out: &mut Manifold) {
    let Some((t0, t1)) = clip_segment(p0, p1, f) else {
        return;
    };
    for (i, t) in [t0, t1].into_iter().enumerate() {
        if i == 1 && t1 - t0 < 1e-9 {
            break;
        }
        let x = p0 + (p1 - p0) * t;
        let mut p = point_on_a(x, f, 0x400 + i as u32);
        if line_on_b {
            // The face is on a: swap roles.
            std::mem::swap(&mut p.p_a, &mut p.p_b);
            p.n = -p.n;
        }
        push_if_close(out, p, margin);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn run(sa: Shape, xa: Isometry3<f64>, sb: Shape, xb: Isometry3<f64>) -> Manifold {
        let mut np = Narrowphase::new();
        let mut m = Manifold::default();
        contact_manifold(&mut np, &sa, &ParryShape::new(&sa), &xa, &sb, &ParryShape::new(&sb), &xb, 0.005, &mut m);
        m
    }

    const TRAY: Shape = Shape::Cylinder { radius: 0.228, half_height: 0.011 };

    #[test]
    fn tray_flat_on_support_strip() {
        // Support top face at z = 0.474, x in [0.6, 1.0], y in [0.14, 0.16].
        let sup = Shape::Cuboid { half_extents: Vector3::new(0.2, 0.01, 0.024) };
        let x_sup = Isometry3::translation(0.8, 0.15, 0.45);
        let x_tray = Isometry3::translation(0.7, 0.0, 0.485);
        let m = run(TRAY, x_tray, sup, x_sup);
        // Two support corners at x = 0.6 and two circle crossings at the far end.
        assert_eq!(m.points().len(), 4, "{:#?}", m.points());
        for p in m.points() {
            assert!(p.gap.abs() < 1e-12);
            assert!((p.n - Vector3::z()).norm() < 1e-12);
            assert!((p.p_a.z - 0.474).abs() < 1e-12);
            let dx = p.p_a.x - 0.7;
            let dy = p.p_a.y;
            assert!(dx * dx + dy * dy <= 0.228f64.powi(2) + 1e-9);
        }
        let max_x = m.points().iter().map(|p| p.p_a.x).fold(0.0, f64::max);
        assert!((max_x - (0.7 + (0.228f64.powi(2) - 0.14f64.powi(2)).sqrt())).abs() < 1e-9);
    }

    #[test]
    fn disk_under_tray_full_rim_and_tilted_pivot() {
        let disk = Shape::Cylinder { radius: 0.0725, half_height: 0.005 };
        let x_tray = Isometry3::translation(0.7, 0.0, 0.485);
        // Palm top at 0.474 - 0.001 (1 mm gap).
        let x_disk = Isometry3::translation(0.6, 0.0, 0.468);
        let m = run(TRAY, x_tray, disk, x_disk);
        assert_eq!(m.points().len(), RIM_SAMPLES);
        for p in m.points() {
            assert!((p.gap - 0.001).abs() < 1e-12);
        }
        // Tilt the disk by 5 deg about y: the deepest point is the rim point toward +x.
        let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 5f64.to_radians());
        let x_disk = Isometry3::from_parts(Vector3::new(0.6, 0.0, 0.466).into(), rot);
        let m = run(TRAY, x_tray, disk, x_disk);
        let deepest = m.points().iter().min_by(|a, b| a.gap.total_cmp(&b.gap)).unwrap();
        // Rim point of the disk top at angle 180 deg in disk frame (x -> -x tilt lifts -x side).
        let rim = x_disk * nalgebra::Point3::new(-0.0725, 0.0, 0.005);
        let top = x_disk * nalgebra::Point3::new(0.0725, 0.0, 0.005);
        let expect = rim.z.max(top.z);
        assert!((deepest.gap - (0.474 - expect)).abs() < 1e-9, "{deepest:?}");
    }

    #[test]
    fn disc_patch_samples_have_the_twisting_moment_of_uniform_pressure() {
        // The palm (radius 0.0725) flat under the tray: shares sum to 1, centroid at the palm's
        // centre, mean distance from it exactly 2/3 R (uniform pressure on a disc).
        let disk = Shape::Cylinder { radius: 0.0725, half_height: 0.005 };
        let x_tray = Isometry3::translation(0.6, 0.0, 0.485);
        let x_disk = Isometry3::translation(0.6, 0.0, 0.469);
        let m = run(TRAY, x_tray, disk, x_disk);
        let (samples, w) = m.samples();
        assert_eq!(samples.len(), DISC_RINGS * DISC_SECTORS);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let c = Vector3::new(0.6, 0.0, 0.474);
        let centroid: Vector3<f64> = samples.iter().zip(w).map(|(p, w)| p.p_b * *w).sum();
        assert!((centroid - c).norm() < 1e-12, "{centroid:?}");
        let mean_r: f64 = samples.iter().zip(w).map(|(p, w)| (p.p_b - c).norm() * w).sum();
        assert!((mean_r - 2.0 / 3.0 * 0.0725).abs() < 1e-12, "{mean_r}");
    }

    #[test]
    fn strip_patch_samples_have_the_twisting_moment_of_a_uniform_line() {
        // A strip 0.4 x 0.02 wholly under a large box: each row is the full length L = 0.4, and
        // the mean distance along it from the strip's centre is L/4 (mu N L/4 for a line).
        let strip = Shape::Cuboid { half_extents: Vector3::new(0.2, 0.01, 0.024) };
        let slab = Shape::Cuboid { half_extents: Vector3::new(0.5, 0.5, 0.01) };
        let m = run(slab, Isometry3::translation(0.8, 0.15, 0.484), strip, Isometry3::translation(0.8, 0.15, 0.45));
        let (samples, w) = m.samples();
        assert_eq!(samples.len(), 2 * ROW_SAMPLES);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let mean_u: f64 = samples.iter().zip(w).map(|(p, w)| (p.p_b.x - 0.8).abs() * w).sum();
        assert!((mean_u - 0.4 / 4.0).abs() < 1e-12, "{mean_u}");
        // Rows at the quarter widths.
        assert!(samples.iter().all(|p| ((p.p_b.y - 0.15).abs() - 0.005).abs() < 1e-12));
    }

    #[test]
    fn tray_side_against_wall_gives_a_line() {
        let wall = Shape::Cuboid { half_extents: Vector3::new(0.5, 0.01, 0.1) };
        // Wall face at y = -0.2 facing +y.. tray touching it with 1 mm penetration.
        let x_wall = Isometry3::translation(0.55, -0.21, 0.48);
        let x_tray = Isometry3::translation(0.55, 0.227, 0.48);
        let x_tray = Isometry3::translation(0.55, -0.2 + 0.228 - 0.001, x_tray.translation.z);
        let m = run(TRAY, x_tray, wall, x_wall);
        assert_eq!(m.points().len(), 2, "{:#?}", m.points());
        for p in m.points() {
            assert!((p.gap + 0.001).abs() < 1e-9);
            assert!((p.n - Vector3::y()).norm() < 1e-9);
        }
    }
}
