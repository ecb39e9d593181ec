//! tag36h11 detection on a mono8 image (the pure-Rust `kornia-apriltag` detector).

use kornia_apriltag::{AprilTagDecoder, DecodeTagsConfig, family::TagFamilyKind};
use kornia_image::{Image, ImageSize};
use nalgebra::Point2;

use crate::PoseError;

/// A borrowed 8-bit grayscale image, row-major: `data[v * width + u]` is pixel (u, v).
#[derive(Debug, Clone, Copy)]
pub struct MonoImageView<'a> {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height` gray levels.
    pub data: &'a [u8],
}

/// Tag coordinates of the four corners of the black border square, in the order of
/// [`TagObservation::corners_px`]: `a` along the printed image's columns, `b` along its rows.
pub const TAG_CORNERS: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];

/// The detector reports positions with pixel centres at half-integers (AprilTag's convention);
/// this crate puts them at integers, so `u_ours = u_detector - 0.5` (measured: on rendered
/// images the raw corners sit +0.5 px off the true projections in both axes).
const DETECTOR_PIXEL_ORIGIN: f64 = 0.5;

/// One detected tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagObservation {
    /// tag36h11 id.
    pub id: u32,
    /// Pixel positions of the tag corners [`TAG_CORNERS`] (sub-pixel; pixel centres at
    /// integer coordinates).
    pub corners_px: [Point2<f64>; 4],
    /// Bits corrected when decoding.
    pub hamming: u8,
    /// The detector's decision margin (confidence; larger is better).
    pub decision_margin: f32,
}

/// The detector with its buffers, sized once for one image size.
pub struct TagDetector {
    decoder: AprilTagDecoder,
    image: Image<u8, 1>,
    width: u32,
    height: u32,
}

impl std::fmt::Debug for TagDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TagDetector").field("width", &self.width).field("height", &self.height).finish()
    }
}

impl TagDetector {
    /// A tag36h11 detector for `width x height` images; `decimation` (1 or more) is the
    /// downscaling of the quad search (corners are refined at full resolution).
    pub fn new(width: u32, height: u32, decimation: u32) -> Result<Self, PoseError> {
        let detector_error = |e: kornia_apriltag::errors::AprilTagError| PoseError::Detector(e.to_string());
        let mut config = DecodeTagsConfig::new(vec![TagFamilyKind::Tag36H11]).map_err(detector_error)?;
        config.downscale_factor = decimation.max(1) as usize;
        let size = ImageSize { width: width as usize, height: height as usize };
        let decoder = AprilTagDecoder::new(config, size).map_err(detector_error)?;
        let image = Image::from_size_val(size, 0u8).map_err(|e| PoseError::Detector(e.to_string()))?;
        Ok(Self { decoder, image, width, height })
    }

    /// Detects the tags of `image` into `out` (cleared first).
    pub fn detect(&mut self, image: &MonoImageView<'_>, out: &mut Vec<TagObservation>) -> Result<(), PoseError> {
        if image.width != self.width
            || image.height != self.height
            || image.data.len() != (self.width * self.height) as usize
        {
            return Err(PoseError::ImageSize {
                expected_w: self.width,
                expected_h: self.height,
                found_w: image.width,
                found_h: image.height,
                found_len: image.data.len(),
            });
        }
        self.image.as_slice_mut().copy_from_slice(image.data);
        self.decoder.clear();
        let detections = self.decoder.decode(&self.image).map_err(|e| PoseError::Detector(e.to_string()))?;
        out.clear();
        for d in detections {
            // The decoder's homography maps tag coordinates (x along the printed columns, y
            // along the rows, the black border at +-1) to pixels, already turned by the
            // decoded rotation; the quad's own corner list is in image order.
            let corners_px = TAG_CORNERS.map(|[a, b]| {
                let p = d.quad.homography_project(a as f32, b as f32);
                Point2::new(p.x as f64 - DETECTOR_PIXEL_ORIGIN, p.y as f64 - DETECTOR_PIXEL_ORIGIN)
            });
            if corners_px.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
                out.push(TagObservation {
                    id: d.id as u32,
                    corners_px,
                    hamming: d.hamming,
                    decision_margin: d.decision_margin,
                });
            }
        }
        Ok(())
    }
}
