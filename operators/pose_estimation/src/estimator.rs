//! The estimator: image (or motion-capture pose) in, flagged world tray pose out.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::PoseError;
use crate::detect::{MonoImageView, TagDetector, TagObservation};
use crate::fusion::{SolveFailure, TrayPoseSolver};
use crate::params::PoseEstimatorParams;

/// What a [`TrayPoseEstimate`] is worth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PoseStatus {
    /// A fresh measurement, accepted.
    Ok,
    /// The frame showed no tag of the layout; `p`, `q_wxyz` hold the last accepted pose.
    NoDetection,
    /// No frame arrived for this stamp; `p`, `q_wxyz` hold the last accepted pose.
    MissingFrame,
    /// A fresh measurement farther than `max_jump_m` / `max_jump_rad` from the last accepted
    /// pose: `p`, `q_wxyz` are the measurement, not accepted (unless confirmed by
    /// `jump_confirm_frames` consistent frames, which then report `Ok`).
    PoseJump,
    /// A fresh measurement whose reprojection RMS exceeds `max_reprojection_rms_px`: `p`,
    /// `q_wxyz` are the measurement, not accepted.
    HighReprojectionError,
    /// Tags were seen but no pose could be computed (degenerate geometry); `p`, `q_wxyz` hold
    /// the last accepted pose.
    SolverFailed,
}

impl PoseStatus {
    /// Whether `p`, `q_wxyz` come from this stamp's data and were accepted.
    pub fn is_accepted(self) -> bool {
        self == PoseStatus::Ok
    }
}

/// Where a measurement came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PoseSource {
    /// AprilTags on a camera image.
    Camera,
    /// A motion-capture system.
    Mocap,
}

/// The tray pose in world at the capture time `stamp_ns`. Every field is finite, whatever the
/// status (before any accepted measurement, the held pose is the world origin, identity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrayPoseEstimate {
    /// Capture time of the image (or mocap sample), ns.
    pub stamp_ns: u64,
    /// Tray origin in world, `p_w_tray`, m.
    pub p: [f64; 3],
    /// Tray orientation in world, unit quaternion `[w, x, y, z]`, sign kept continuous with
    /// the previous output.
    pub q_wxyz: [f64; 4],
    /// Tags used by the fit (0 for mocap and for held poses).
    pub n_tags: u32,
    /// RMS reprojection error over the used tag corners, px (0 for mocap and held poses).
    pub reprojection_rms_px: f64,
    /// What the numbers are worth.
    pub status: PoseStatus,
    /// Camera or mocap.
    pub source: PoseSource,
}

/// A pose from a motion-capture system (the paper's hardware path), in world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapPose {
    /// Capture time, ns.
    pub stamp_ns: u64,
    /// Tray origin in world, m.
    pub p: [f64; 3],
    /// Tray orientation in world `[w, x, y, z]` (normalised on input; norm within 1e-3 of 1).
    pub q_wxyz: [f64; 4],
}

/// Tray pose from camera images of its tags (or from mocap), with gating.
///
/// `estimate` runs detection (the `kornia-apriltag` library, which allocates its result list
/// and may use its rayon pool), then the allocation-free fusion ([`TrayPoseSolver`]) and the
/// gates: reprojection RMS, then the jump test against the last accepted pose.
#[derive(Debug)]
pub struct PoseEstimator {
    params: PoseEstimatorParams,
    x_w_camera: Isometry3<f64>,
    detector: TagDetector,
    solver: TrayPoseSolver,
    observations: Vec<TagObservation>,
    /// Last accepted pose.
    accepted: Option<Isometry3<f64>>,
    /// Consecutive consistent jumped measurements: (last of them, count).
    pending_jump: Option<(Isometry3<f64>, u32)>,
    /// Last output quaternion, for sign continuity.
    last_q: Option<UnitQuaternion<f64>>,
}

impl PoseEstimator {
    /// Validates the parameters and sizes every buffer.
    pub fn new(params: PoseEstimatorParams) -> Result<Self, PoseError> {
        params.validate().map_err(PoseError::Param)?;
        let c = &params.camera;
        let detector = TagDetector::new(c.width_px, c.height_px, params.decimation)?;
        let solver = TrayPoseSolver::new(
            c.intrinsics(),
            &params.tags,
            params.z_plate_top_m,
            params.outlier_tag_rms_px,
            params.max_iterations,
        );
        Ok(Self {
            x_w_camera: c.x_w_camera(),
            detector,
            solver,
            observations: Vec::with_capacity(4 * params.tags.len() + 8),
            accepted: None,
            pending_jump: None,
            last_q: None,
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &PoseEstimatorParams {
        &self.params
    }

    /// The tags found in the last image (detector output, tag-corner order).
    pub fn observations(&self) -> &[TagObservation] {
        &self.observations
    }

    /// Last accepted world pose of the tray, if any.
    pub fn last_accepted(&self) -> Option<&Isometry3<f64>> {
        self.accepted.as_ref()
    }

    /// The tray pose from a camera image captured at `stamp_ns`.
    /// `Err` only for an image of the wrong size or a detector failure; every outcome of the
    /// estimation itself is a [`PoseStatus`].
    pub fn estimate(&mut self, image: &MonoImageView<'_>, stamp_ns: u64) -> Result<TrayPoseEstimate, PoseError> {
        self.detector.detect(image, &mut self.observations)?;
        let prior = self.accepted.map(|x_w_tray| self.x_w_camera.inverse() * x_w_tray);
        let fused = match self.solver.solve(&self.observations, prior.as_ref()) {
            Ok(f) => f,
            Err(SolveFailure::NoKnownTag) => {
                return Ok(self.held(stamp_ns, PoseStatus::NoDetection, PoseSource::Camera));
            }
            Err(SolveFailure::Degenerate) => {
                return Ok(self.held(stamp_ns, PoseStatus::SolverFailed, PoseSource::Camera));
            }
        };
        let x_w_tray = self.x_w_camera * fused.x_c_tray;
        let t = x_w_tray.translation.vector;
        let q = x_w_tray.rotation;
        if !(t.iter().all(|v| v.is_finite()) && q.coords.iter().all(|v| v.is_finite()) && fused.rms_px.is_finite()) {
            return Ok(self.held(stamp_ns, PoseStatus::SolverFailed, PoseSource::Camera));
        }
        let status = if fused.rms_px > self.params.max_reprojection_rms_px {
            PoseStatus::HighReprojectionError
        } else {
            self.gate(&x_w_tray)
        };
        Ok(self.output(stamp_ns, &x_w_tray, fused.n_tags, fused.rms_px, status, PoseSource::Camera))
    }

    /// A frame expected at `stamp_ns` did not arrive: the last accepted pose, flagged.
    pub fn missing_frame(&mut self, stamp_ns: u64) -> TrayPoseEstimate {
        self.held(stamp_ns, PoseStatus::MissingFrame, PoseSource::Camera)
    }

    /// A motion-capture pose through the same gates and output type.
    /// `Err` if it is not finite or its quaternion is not (nearly) unit.
    pub fn accept_mocap(&mut self, m: &MocapPose) -> Result<TrayPoseEstimate, PoseError> {
        let finite = m.p.iter().chain(&m.q_wxyz).all(|v| v.is_finite());
        let qn = m.q_wxyz.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !finite || (qn - 1.0).abs() > 1e-3 {
            return Err(PoseError::Mocap { p: m.p, q_wxyz: m.q_wxyz });
        }
        let [w, x, y, z] = m.q_wxyz;
        let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let x_w_tray = Isometry3::from_parts(Translation3::from(Vector3::from(m.p)), q);
        let status = self.gate(&x_w_tray);
        Ok(self.output(m.stamp_ns, &x_w_tray, 0, 0.0, status, PoseSource::Mocap))
    }

    /// Jump gate; accepts the measurement unless it jumps (and is not confirmed).
    fn gate(&mut self, x_w_tray: &Isometry3<f64>) -> PoseStatus {
        let close = |a: &Isometry3<f64>, b: &Isometry3<f64>| {
            (a.translation.vector - b.translation.vector).norm() <= self.params.max_jump_m
                && a.rotation.angle_to(&b.rotation) <= self.params.max_jump_rad
        };
        let Some(last) = self.accepted else {
            self.accepted = Some(*x_w_tray);
            return PoseStatus::Ok;
        };
        if close(&last, x_w_tray) {
            self.accepted = Some(*x_w_tray);
            self.pending_jump = None;
            return PoseStatus::Ok;
        }
        let count = match self.pending_jump {
            Some((prev, n)) if close(&prev, x_w_tray) => n + 1,
            _ => 1,
        };
        if count >= self.params.jump_confirm_frames {
            self.accepted = Some(*x_w_tray);
            self.pending_jump = None;
            PoseStatus::Ok
        } else {
            self.pending_jump = Some((*x_w_tray, count));
            PoseStatus::PoseJump
        }
    }

    fn held(&mut self, stamp_ns: u64, status: PoseStatus, source: PoseSource) -> TrayPoseEstimate {
        let x = self.accepted.unwrap_or_else(Isometry3::identity);
        self.output(stamp_ns, &x, 0, 0.0, status, source)
    }

    fn output(
        &mut self,
        stamp_ns: u64,
        x_w_tray: &Isometry3<f64>,
        n_tags: u32,
        rms_px: f64,
        status: PoseStatus,
        source: PoseSource,
    ) -> TrayPoseEstimate {
        let mut q = x_w_tray.rotation;
        let flip = match self.last_q {
            Some(last) => q.coords.dot(&last.coords) < 0.0,
            None => q.w < 0.0,
        };
        if flip {
            q = UnitQuaternion::new_unchecked(-q.into_inner());
        }
        self.last_q = Some(q);
        let t = x_w_tray.translation.vector;
        TrayPoseEstimate {
            stamp_ns,
            p: [t.x, t.y, t.z],
            q_wxyz: [q.w, q.i, q.j, q.k],
            n_tags,
            reprojection_rms_px: rms_px,
            status,
            source,
        }
    }
}
