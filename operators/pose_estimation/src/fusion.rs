//! Tray pose from all visible tag corners: one least-squares fit over every corner.

use nalgebra::{Isometry3, Point2, Point3};

use crate::detect::{TAG_CORNERS, TagObservation};
use crate::homography::{flipped_pose, homography_dlt, pose_from_homography};
use crate::params::TagOnTray;
use crate::pnp::{Intrinsics, RefineStatus, cost, refine_pose};

/// Result of [`TrayPoseSolver::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedPose {
    /// Camera-from-tray pose.
    pub x_c_tray: Isometry3<f64>,
    /// Tags used (after outlier removal).
    pub n_tags: u32,
    /// Tags seen with an id of the layout, before outlier removal.
    pub n_tags_seen: u32,
    /// RMS reprojection error over the used corners, px.
    pub rms_px: f64,
    /// How the final refinement ended.
    pub refine: RefineStatus,
}

/// Why no pose came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveFailure {
    /// No observed tag has an id of the layout.
    NoKnownTag,
    /// Every initial guess was degenerate (points behind the camera, singular geometry).
    Degenerate,
}

/// Solver for `x_c_tray` from tag observations; workspace sized once from the tag layout.
///
/// Minimises `sum over used tags i, corners k |pi(K x_c_tray X_ik) - u_ik|^2`, with `X_ik` the
/// tray-frame corner `k` of tag `i` (known placement) and `u_ik` its detected pixel. Initial
/// guesses: the homography of all corners (the tags share the plate plane), the largest tag's
/// own homography and its mirror-ambiguous twin, and the caller's prior; the best refined one
/// wins. Then, while more than 2 tags remain, a tag whose corners miss by more than
/// `outlier_rms_px` is dropped and the fit repeated.
#[derive(Debug, Clone)]
pub struct TrayPoseSolver {
    k: Intrinsics,
    z_plate: f64,
    /// Tray-frame corners per layout tag.
    corners: Vec<[Point3<f64>; 4]>,
    /// Layout index of tag id, `usize::MAX` if unknown.
    index_of_id: Vec<usize>,
    outlier_rms_px: f64,
    max_iterations: u32,
    // workspace
    obj: Vec<Point3<f64>>,
    px: Vec<Point2<f64>>,
    plane: Vec<Point2<f64>>,
    img_n: Vec<Point2<f64>>,
    /// Per used tag: (layout index, margin), and the observation it came from.
    used: Vec<(usize, f32, usize)>,
}

impl TrayPoseSolver {
    /// Solver for the given layout and camera. Parameters are assumed validated.
    pub fn new(k: Intrinsics, tags: &[TagOnTray], z_plate: f64, outlier_rms_px: f64, max_iterations: u32) -> Self {
        let max_id = tags.iter().map(|t| t.id as usize).max().unwrap_or(0);
        let mut index_of_id = vec![usize::MAX; max_id + 1];
        for (i, t) in tags.iter().enumerate() {
            index_of_id[t.id as usize] = i;
        }
        let corners = tags.iter().map(|t| TAG_CORNERS.map(|[a, b]| t.point(a, b, z_plate))).collect();
        let n = 4 * tags.len();
        Self {
            k,
            z_plate,
            corners,
            index_of_id,
            outlier_rms_px,
            max_iterations,
            obj: Vec::with_capacity(n),
            px: Vec::with_capacity(n),
            plane: Vec::with_capacity(n),
            img_n: Vec::with_capacity(n),
            used: Vec::with_capacity(tags.len()),
        }
    }

    /// Layout index of a tag id.
    fn layout_index(&self, id: u32) -> Option<usize> {
        self.index_of_id.get(id as usize).copied().filter(|&i| i != usize::MAX)
    }

    fn fill_points(&mut self, obs: &[TagObservation]) {
        self.obj.clear();
        self.px.clear();
        for &(li, _, oi) in &self.used {
            for k in 0..4 {
                self.obj.push(self.corners[li][k]);
                self.px.push(obs[oi].corners_px[k]);
            }
        }
    }

    /// The fused pose from `obs` (ids not in the layout are ignored; if an id is seen twice,
    /// the detection with the larger decision margin is used). `prior` is an optional guess
    /// (e.g. the last accepted pose). Allocates nothing.
    pub fn solve(&mut self, obs: &[TagObservation], prior: Option<&Isometry3<f64>>) -> Result<FusedPose, SolveFailure> {
        self.used.clear();
        for (oi, o) in obs.iter().enumerate() {
            let Some(li) = self.layout_index(o.id) else { continue };
            match self.used.iter_mut().find(|u| u.0 == li) {
                Some(u) if u.1 < o.decision_margin => *u = (li, o.decision_margin, oi),
                Some(_) => {}
                None => self.used.push((li, o.decision_margin, oi)),
            }
        }
        if self.used.is_empty() {
            return Err(SolveFailure::NoKnownTag);
        }
        let n_seen = self.used.len() as u32;
        self.fill_points(obs);

        let mut best: Option<(f64, Isometry3<f64>)> = None;

        // Guess 1: homography of every corner on the plate plane.
        if let Some(x0) = self.plane_homography_pose(0..self.obj.len()) {
            self.consider(x0, &mut best);
        }
        // Guesses 2, 3: the largest tag alone and its mirror twin (matters when few tags).
        let largest =
            (0..self.used.len()).max_by(|&a, &b| self.tag_area(a).total_cmp(&self.tag_area(b))).expect("non-empty");
        if self.used.len() <= 2
            && let Some(x0) = self.plane_homography_pose(4 * largest..4 * largest + 4)
        {
            let li = self.used[largest].0;
            let c = self.corners[li];
            let center = Point3::from((c[0].coords + c[1].coords + c[2].coords + c[3].coords) * 0.25);
            self.consider(x0, &mut best);
            self.consider(flipped_pose(&x0, &center), &mut best);
        }
        if let Some(p) = prior {
            self.consider(*p, &mut best);
        }
        let Some((_, mut x)) = best else {
            return Err(SolveFailure::Degenerate);
        };

        // Outliers: drop the worst tag while it misses by too much and > 2 tags remain.
        let mut refine = refine_pose(&self.k, &self.obj, &self.px, &x, self.max_iterations);
        x = refine.x_c_obj;
        while self.used.len() > 2 {
            let (worst, worst_rms) = (0..self.used.len())
                .map(|i| (i, self.tag_rms(&x, i)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .expect("non-empty");
            if worst_rms <= self.outlier_rms_px {
                break;
            }
            self.used.remove(worst);
            self.fill_points(obs);
            refine = refine_pose(&self.k, &self.obj, &self.px, &x, self.max_iterations);
            x = refine.x_c_obj;
        }
        Ok(FusedPose {
            x_c_tray: x,
            n_tags: self.used.len() as u32,
            n_tags_seen: n_seen,
            rms_px: refine.rms_px,
            refine: refine.status,
        })
    }

    /// Refines the guess `x0` and keeps it in `best` if its cost is the lowest so far.
    fn consider(&self, x0: Isometry3<f64>, best: &mut Option<(f64, Isometry3<f64>)>) {
        let r = refine_pose(&self.k, &self.obj, &self.px, &x0, self.max_iterations);
        if r.status != RefineStatus::Degenerate
            && let Some(c) = cost(&self.k, &r.x_c_obj, &self.obj, &self.px)
            && best.is_none_or(|b| c < b.0)
        {
            *best = Some((c, r.x_c_obj));
        }
    }

    /// Image area (px^2) of used tag `i`.
    fn tag_area(&self, i: usize) -> f64 {
        let p = &self.px[4 * i..4 * i + 4];
        let mut a = 0.0;
        for k in 0..4 {
            let (q0, q1) = (p[k], p[(k + 1) % 4]);
            a += q0.x * q1.y - q1.x * q0.y;
        }
        0.5 * a.abs()
    }

    /// RMS reprojection error of used tag `i` at pose `x`, px.
    fn tag_rms(&self, x: &Isometry3<f64>, i: usize) -> f64 {
        let r = 4 * i..4 * i + 4;
        cost(&self.k, x, &self.obj[r.clone()], &self.px[r]).map_or(f64::INFINITY, |c| (c / 4.0).sqrt())
    }

    /// Pose from the homography of the points `range` (all on the plate plane).
    fn plane_homography_pose(&mut self, range: std::ops::Range<usize>) -> Option<Isometry3<f64>> {
        self.plane.clear();
        self.img_n.clear();
        for i in range {
            self.plane.push(Point2::new(self.obj[i].x, self.obj[i].y));
            self.img_n.push(self.k.normalise(&self.px[i]));
        }
        let h = homography_dlt(&self.plane, &self.img_n)?;
        pose_from_homography(&h, self.z_plate)
    }
}
