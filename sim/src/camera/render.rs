//! The ray-casting renderer.

use nalgebra::{Isometry3, Point3, Vector3};

use super::geometry::{self, Face, Hit};
use super::scene::{CameraParams, SceneParams};
use super::{CameraError, tag36h11};

/// An 8-bit grayscale image, row-major, `data[v * width + u]` is pixel (column u, row v).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MonoImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height` gray levels.
    pub data: Vec<u8>,
}

impl MonoImage {
    /// A black image of the given size.
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, data: vec![0; width as usize * height as usize] }
    }
}

/// A tag ready for texture lookups on the plate top.
#[derive(Debug, Clone)]
struct TagTexture {
    c: [f64; 2],
    eu: [f64; 2],
    ev: [f64; 2],
    /// Cells per metre (8 / size).
    inv_cell: f64,
    /// `bit row * 10 + col` set where white.
    cells: u128,
}

/// A uniform grid over the plate top `[-R, R]^2` listing, per cell, the (at most
/// [`TagGrid::SLOTS`]) tags whose bounding circle touches the cell.
#[derive(Debug, Clone)]
struct TagGrid {
    n: usize,
    half: f64,
    inv_cell: f64,
    slots: Vec<[u8; TagGrid::SLOTS]>,
}

impl TagGrid {
    const SLOTS: usize = 4;
    const NONE: u8 = u8::MAX;

    fn new(scene: &SceneParams, tags: &[TagTexture]) -> Self {
        let n = 64;
        let half = scene.tray_radius_m;
        let cell = 2.0 * half / n as f64;
        let mut slots = vec![[Self::NONE; Self::SLOTS]; n * n];
        for (k, (tag, placement)) in tags.iter().zip(&scene.tags).enumerate() {
            // Bounding circle of the whole 10 x 10 cell texture.
            let reach = placement.size_m * 1.25 * std::f64::consts::SQRT_2 * 0.5;
            for j in 0..n {
                for i in 0..n {
                    let (x0, y0) = (-half + i as f64 * cell, -half + j as f64 * cell);
                    // Distance from the tag centre to the cell (a box).
                    let dx = (tag.c[0] - tag.c[0].clamp(x0, x0 + cell)).abs();
                    let dy = (tag.c[1] - tag.c[1].clamp(y0, y0 + cell)).abs();
                    if dx.hypot(dy) <= reach {
                        let s = &mut slots[j * n + i];
                        // Tags do not overlap, so few share a cell; validation bounds the
                        // count only loosely, so drop extras (they would be overlapping tags).
                        if let Some(free) = s.iter_mut().find(|v| **v == Self::NONE) {
                            *free = k as u8;
                        }
                    }
                }
            }
        }
        Self { n, half, inv_cell: 1.0 / cell, slots }
    }

    #[inline(always)]
    fn candidates(&self, x: f64, y: f64) -> &[u8] {
        let i = ((x + self.half) * self.inv_cell) as isize;
        let j = ((y + self.half) * self.inv_cell) as isize;
        if i < 0 || j < 0 || i >= self.n as isize || j >= self.n as isize {
            return &[];
        }
        &self.slots[j as usize * self.n + i as usize]
    }
}

/// A rigid change of frame applied to camera rays: `d_obj = m d_c`, origin `o` (camera centre in
/// the object's frame).
#[derive(Debug, Clone, Copy, Default)]
struct RayFrame {
    m: [[f64; 3]; 3],
    o: [f64; 3],
}

impl RayFrame {
    /// From `x_obj_camera` (the camera's pose in the object's frame).
    fn new(x_obj_camera: &Isometry3<f64>) -> Self {
        let r = x_obj_camera.rotation.to_rotation_matrix();
        let r = r.matrix();
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = r[(i, j)];
            }
        }
        let t = x_obj_camera.translation.vector;
        Self { m, o: [t.x, t.y, t.z] }
    }

    #[inline(always)]
    fn dir(&self, a: f64, b: f64) -> [f64; 3] {
        let m = &self.m;
        [m[0][0] * a + m[0][1] * b + m[0][2], m[1][0] * a + m[1][1] * b + m[1][2], m[2][0] * a + m[2][1] * b + m[2][2]]
    }
}

/// Pixel rectangle (in sample coordinates) outside which an object cannot be seen.
#[derive(Debug, Clone, Copy)]
struct Rect {
    u0: f64,
    u1: f64,
    v0: f64,
    v1: f64,
}

impl Rect {
    const EMPTY: Rect = Rect { u0: 1.0, u1: 0.0, v0: 1.0, v1: 0.0 };

    #[inline(always)]
    fn contains(&self, u: f64, v: f64) -> bool {
        u >= self.u0 && u <= self.u1 && v >= self.v0 && v <= self.v1
    }
}

/// What a sample saw: gray level in 0..1 and a surface id (face and material), equal ids
/// meaning "the same smooth surface".
type Sample = (f32, u16);

const ID_BACKGROUND: u16 = 0;
const ID_FLOOR: u16 = 1;
const ID_SUPPORT: u16 = 16; // + 8 * support + 2 * axis + sign
const ID_TRAY: u16 = 1024; // + face / material
const ID_EE: u16 = 1040;

/// Whether a surface id is the tray's plate top (plain, or a white or black tag cell).
#[inline(always)]
fn is_plate_top(id: u16) -> bool {
    (ID_TRAY..=ID_TRAY + 2).contains(&id)
}

/// Maximum number of supports the renderer's per-frame setup holds (no allocation per frame).
const MAX_BOXES: usize = 8;

/// Per-frame setup: ray frames of the moving bodies, light in their frames, screen bounds.
#[derive(Debug, Clone, Copy)]
struct FrameSetup {
    world: RayFrame,
    tray: RayFrame,
    ee: RayFrame,
    light_w: [f64; 3],
    light_tray: [f64; 3],
    light_ee: [f64; 3],
    rect_tray: Rect,
    rect_ee: Rect,
    rect_boxes: [Rect; MAX_BOXES],
}

/// The camera: parameters, precomputed scene data and the sample buffers (sized once).
#[derive(Debug, Clone)]
pub struct Camera {
    params: CameraParams,
    scene: SceneParams,
    x_w_camera: Isometry3<f64>,
    tags: Vec<TagTexture>,
    /// Tag lookup grid over the plate top: up to two candidate tags per cell.
    tag_grid: TagGrid,
    inv_fx: f64,
    inv_fy: f64,
    /// Shade of the (flat) floor.
    floor_shade: f32,
    /// Corner samples, `(width + 1) * (height + 1)`.
    corner_val: Vec<f32>,
    corner_id: Vec<u16>,
    /// Tray-frame plate-top hit point of corner samples that see the plate top.
    corner_xy: Vec<[f32; 2]>,
}

impl Camera {
    /// Validates the parameters and sizes all buffers.
    pub fn new(params: CameraParams, scene: SceneParams) -> Result<Camera, CameraError> {
        params.validate()?;
        scene.validate()?;
        if scene.supports.len() > MAX_BOXES {
            return Err(CameraError::InvalidParameter {
                field: "supports",
                rule: "at most 8 boxes",
                value: scene.supports.len().to_string(),
            });
        }
        let tags: Vec<TagTexture> = scene
            .tags
            .iter()
            .map(|t| {
                let (eu, ev) = t.axes();
                TagTexture {
                    c: t.center_m,
                    eu,
                    ev,
                    inv_cell: tag36h11::BORDER_WIDTH_CELLS as f64 / t.size_m,
                    cells: tag36h11::texture(t.id).expect("validated id"),
                }
            })
            .collect();
        let n = (params.width_px as usize + 1) * (params.height_px as usize + 1);
        let light_z = Vector3::from(scene.light_dir).normalize().z;
        Ok(Camera {
            x_w_camera: params.x_w_camera(),
            tag_grid: TagGrid::new(&scene, &tags),
            tags,
            inv_fx: 1.0 / params.fx_px,
            inv_fy: 1.0 / params.fy_px,
            floor_shade: (scene.albedo_floor * (scene.ambient + scene.diffuse * light_z.max(0.0))) as f32,
            corner_val: vec![0.0; n],
            corner_id: vec![0; n],
            corner_xy: vec![[0.0; 2]; n],
            params,
            scene,
        })
    }

    /// The camera parameters.
    pub fn params(&self) -> &CameraParams {
        &self.params
    }

    /// The scene parameters.
    pub fn scene(&self) -> &SceneParams {
        &self.scene
    }

    /// Pose of the camera frame (x right, y down, z forward) in world.
    pub fn x_w_camera(&self) -> &Isometry3<f64> {
        &self.x_w_camera
    }

    /// A black image of the camera's size, to render into.
    pub fn new_image(&self) -> MonoImage {
        MonoImage::new(self.params.width_px, self.params.height_px)
    }

    /// Pixel coordinates `(u, v)` of a world point, or `None` if it is behind the camera.
    pub fn project(&self, p_w: &Point3<f64>) -> Option<[f64; 2]> {
        let p_c = self.x_w_camera.inverse_transform_point(p_w);
        (p_c.z > 1e-9).then(|| {
            [
                self.params.fx_px * p_c.x / p_c.z + self.params.cx_px,
                self.params.fy_px * p_c.y / p_c.z + self.params.cy_px,
            ]
        })
    }

    /// Screen bounds of the local box `|p| <= h` of a body at `x_w_body`.
    fn rect(&self, x_w_body: &Isometry3<f64>, center: [f64; 3], h: [f64; 3]) -> Rect {
        let (w, hgt) = (self.params.width_px as f64, self.params.height_px as f64);
        let mut r = Rect { u0: f64::INFINITY, u1: f64::NEG_INFINITY, v0: f64::INFINITY, v1: f64::NEG_INFINITY };
        for k in 0..8 {
            let s = |bit: usize| if k & (1 << bit) != 0 { 1.0 } else { -1.0 };
            let p = Point3::new(center[0] + s(0) * h[0], center[1] + s(1) * h[1], center[2] + s(2) * h[2]);
            match self.project(&(x_w_body * p)) {
                Some([u, v]) if u.is_finite() && v.is_finite() => {
                    r.u0 = r.u0.min(u);
                    r.u1 = r.u1.max(u);
                    r.v0 = r.v0.min(v);
                    r.v1 = r.v1.max(v);
                }
                // A corner behind the camera: the body may be anywhere in the image.
                _ => {
                    return Rect { u0: f64::NEG_INFINITY, u1: f64::INFINITY, v0: f64::NEG_INFINITY, v1: f64::INFINITY };
                }
            }
        }
        let margin = 1.0;
        r.u0 -= margin;
        r.v0 -= margin;
        r.u1 += margin;
        r.v1 += margin;
        if r.u1 < -1.0 || r.v1 < -1.0 || r.u0 > w + 1.0 || r.v0 > hgt + 1.0 {
            return Rect::EMPTY;
        }
        r
    }

    fn setup(&self, x_w_tray: &Isometry3<f64>, x_w_ee: &Isometry3<f64>) -> FrameSetup {
        let s = &self.scene;
        let l = Vector3::from(s.light_dir).normalize();
        let to3 = |v: Vector3<f64>| [v.x, v.y, v.z];
        let mut rect_boxes = [Rect::EMPTY; MAX_BOXES];
        for (r, b) in rect_boxes.iter_mut().zip(&s.supports) {
            *r = self.rect(&Isometry3::identity(), b.center_m, b.half_extents_m);
        }
        let ht = 0.5 * s.tray_height_m;
        let he = 0.5 * s.ee_thickness_m;
        FrameSetup {
            world: RayFrame::new(&self.x_w_camera),
            tray: RayFrame::new(&(x_w_tray.inverse() * self.x_w_camera)),
            ee: RayFrame::new(&(x_w_ee.inverse() * self.x_w_camera)),
            light_w: to3(l),
            light_tray: to3(x_w_tray.rotation.inverse_transform_vector(&l)),
            light_ee: to3(x_w_ee.rotation.inverse_transform_vector(&l)),
            rect_tray: self.rect(x_w_tray, [0.0; 3], [s.tray_radius_m, s.tray_radius_m, ht]),
            rect_ee: self.rect(x_w_ee, [0.0; 3], [s.ee_radius_m, s.ee_radius_m, he]),
            rect_boxes,
        }
    }

    /// Number of pixels of the last render that were supersampled (their corners saw different
    /// surfaces). Diagnostics for the render cost.
    pub fn edge_pixel_count(&self) -> usize {
        let (w, h) = (self.params.width_px as usize, self.params.height_px as usize);
        let stride = w + 1;
        let ids = &self.corner_id;
        (0..h)
            .flat_map(|j| (0..w).map(move |i| j * stride + i))
            .filter(|&k| {
                let id = ids[k];
                !(ids[k + 1] == id && ids[k + stride] == id && ids[k + stride + 1] == id)
            })
            .count()
    }

    /// Albedo and surface id of the plate top at tray-frame `(x, y)`.
    #[inline]
    fn plate_texture(&self, x: f64, y: f64) -> (f64, u16) {
        let s = &self.scene;
        for &k in self.tag_grid.candidates(x, y) {
            if k == TagGrid::NONE {
                break;
            }
            let tag = &self.tags[k as usize];
            let (dx, dy) = (x - tag.c[0], y - tag.c[1]);
            let a = (dx * tag.eu[0] + dy * tag.eu[1]) * tag.inv_cell + 5.0;
            if !(0.0..10.0).contains(&a) {
                continue;
            }
            let b = (dx * tag.ev[0] + dy * tag.ev[1]) * tag.inv_cell + 5.0;
            if !(0.0..10.0).contains(&b) {
                continue;
            }
            let bit = b as usize * 10 + a as usize;
            return if tag.cells & (1u128 << bit) != 0 {
                (s.albedo_tag_white, ID_TRAY + 1)
            } else {
                (s.albedo_tag_black, ID_TRAY + 2)
            };
        }
        (s.albedo_tray, ID_TRAY)
    }

    /// The floor (flat, so its shade is a constant) or nothing, for normalised ray `(a, b, 1)`.
    #[inline(always)]
    fn floor_or_background(&self, f: &FrameSetup, a: f64, b: f64) -> Sample {
        let m = &f.world.m;
        let dz = m[2][0] * a + m[2][1] * b + m[2][2];
        // The ray meets the floor ahead (t > 0) iff the floor is on the side it heads to.
        if (self.scene.floor_z_m - f.world.o[2]) * dz > 0.0 {
            (self.floor_shade, ID_FLOOR)
        } else {
            (self.scene.background as f32, ID_BACKGROUND)
        }
    }

    /// Casts the ray of sample position `(u, v)` (pixel coordinates). If the ray hits the
    /// plate top, `plate_xy` receives the tray-frame hit point.
    #[inline]
    fn sample(&self, f: &FrameSetup, u: f64, v: f64, plate_xy: &mut [f32; 2]) -> Sample {
        let p = &self.params;
        let s = &self.scene;
        let a = (u - p.cx_px) * self.inv_fx;
        let b = (v - p.cy_px) * self.inv_fy;
        let shade = |albedo: f64, ndotl: f64| (albedo * (s.ambient + s.diffuse * ndotl.max(0.0))) as f32;

        let in_tray = f.rect_tray.contains(u, v);
        let in_ee = f.rect_ee.contains(u, v);
        let in_box = f.rect_boxes[..s.supports.len()].iter().any(|r| r.contains(u, v));
        let ow = &f.world.o;
        if !(in_tray || in_ee || in_box) {
            return self.floor_or_background(f, a, b);
        }

        // (t, what): what = 0 floor, 1 + i box i, 100 tray, 200 ee. The bodies first, the
        // floor last (its test needs no division when a body is hit in front of it).
        let dw = f.world.dir(a, b);
        let mut best_t = f64::INFINITY;
        let mut best: Option<(u16, Hit)> = None;
        if in_tray {
            let d = f.tray.dir(a, b);
            let z0 = -0.5 * s.tray_height_m;
            if let Some(h) = geometry::tray(
                &f.tray.o,
                &d,
                s.tray_radius_m,
                s.tray_radius_m - s.tray_rim_thickness_m,
                z0,
                z0 + s.tray_plate_thickness_m,
                -z0,
            ) {
                best_t = h.t;
                best = Some((100, h));
            }
        }
        if in_ee {
            let d = f.ee.dir(a, b);
            let he = 0.5 * s.ee_thickness_m;
            if let Some(h) = geometry::cylinder(&f.ee.o, &d, s.ee_radius_m, -he, he)
                && h.t < best_t
            {
                best_t = h.t;
                best = Some((200, h));
            }
        }
        for (i, (bx, r)) in s.supports.iter().zip(&f.rect_boxes).enumerate() {
            if r.contains(u, v)
                && let Some(h) = geometry::aabb(ow, &dw, &bx.center_m, &bx.half_extents_m)
                && h.t < best_t
            {
                best_t = h.t;
                best = Some((1 + i as u16, h));
            }
        }
        // Floor ahead (t = num / dz > 0) and nearer than best_t: (num - best_t dz) / dz < 0.
        let num = s.floor_z_m - ow[2];
        if num * dw[2] > 0.0 && (num - best_t * dw[2]) * dw[2] < 0.0 {
            best = Some((0, Hit { t: num / dw[2], face: Face::Top, x: 0.0, y: 0.0 }));
        }
        let Some((what, h)) = best else {
            return (s.background as f32, ID_BACKGROUND);
        };
        match what {
            0 => (self.floor_shade, ID_FLOOR),
            100 | 200 => {
                let (l, radius, id0) = if what == 100 {
                    (&f.light_tray, s.tray_radius_m, ID_TRAY)
                } else {
                    (&f.light_ee, s.ee_radius_m, ID_EE)
                };
                match h.face {
                    Face::Top if what == 100 => {
                        *plate_xy = [h.x as f32, h.y as f32];
                        let (albedo, id) = self.plate_texture(h.x, h.y);
                        (shade(albedo, l[2]), id)
                    }
                    Face::Top => (shade(s.albedo_ee, l[2]), id0),
                    Face::RimTop => (shade(s.albedo_tray, l[2]), id0 + 3),
                    Face::Bottom => (shade(if what == 100 { s.albedo_tray } else { s.albedo_ee }, -l[2]), id0 + 4),
                    Face::OuterWall | Face::InnerWall => {
                        let sign = if h.face == Face::OuterWall { 1.0 } else { -1.0 };
                        let r = if h.face == Face::OuterWall { radius } else { radius - s.tray_rim_thickness_m };
                        let ndotl = sign * (h.x * l[0] + h.y * l[1]) / r;
                        let albedo = if what == 100 { s.albedo_tray } else { s.albedo_ee };
                        (shade(albedo, ndotl), id0 + if h.face == Face::OuterWall { 5 } else { 6 })
                    }
                    Face::BoxSide(..) => unreachable!("cylinders have no box faces"),
                }
            }
            i => {
                let Face::BoxSide(axis, positive) = h.face else { unreachable!("boxes have box faces only") };
                let sign = if positive { 1.0 } else { -1.0 };
                let id = ID_SUPPORT + 8 * (i - 1) + 2 * axis as u16 + positive as u16;
                (shade(s.albedo_support, sign * f.light_w[axis as usize]), id)
            }
        }
    }

    /// Renders the scene with the tray at `x_w_tray` and the EE disk at `x_w_ee` into `out`.
    /// `frame_index` seeds the pixel noise (with [`CameraParams::seed`]). Allocates nothing.
    pub fn render(
        &mut self,
        x_w_tray: &Isometry3<f64>,
        x_w_ee: &Isometry3<f64>,
        frame_index: u64,
        out: &mut MonoImage,
    ) -> Result<(), CameraError> {
        let (w, h) = (self.params.width_px, self.params.height_px);
        if out.width != w || out.height != h || out.data.len() != w as usize * h as usize {
            return Err(CameraError::ImageSize {
                expected_w: w,
                expected_h: h,
                found_w: out.width,
                found_h: out.height,
            });
        }
        let f = self.setup(x_w_tray, x_w_ee);
        let (w, h) = (w as usize, h as usize);
        let stride = w + 1;

        // Pass 1: the pixel-corner grid.
        let mut vals = std::mem::take(&mut self.corner_val);
        let mut ids = std::mem::take(&mut self.corner_id);
        let mut xys = std::mem::take(&mut self.corner_xy);
        let n_boxes = self.scene.supports.len();
        for j in 0..=h {
            let v = j as f64 - 0.5;
            let b = (v - self.params.cy_px) * self.inv_fy;
            // Columns where some object may be seen on this row; the rest is floor or sky.
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for r in [&f.rect_tray, &f.rect_ee].into_iter().chain(&f.rect_boxes[..n_boxes]) {
                if v >= r.v0 && v <= r.v1 {
                    lo = lo.min(r.u0);
                    hi = hi.max(r.u1);
                }
            }
            for i in 0..=w {
                let u = i as f64 - 0.5;
                let (val, id) = if u >= lo && u <= hi {
                    self.sample(&f, u, v, &mut xys[j * stride + i])
                } else {
                    self.floor_or_background(&f, (u - self.params.cx_px) * self.inv_fx, b)
                };
                vals[j * stride + i] = val;
                ids[j * stride + i] = id;
            }
        }

        // Pass 2: pixels, supersampling where the corners disagree; then noise.
        let n = self.params.aa_samples_per_axis as usize;
        let inv_n = 1.0 / n as f64;
        let inv_nn = 1.0 / (n * n) as f32;
        let sigma = self.params.noise_std as f32;
        let mut scratch_xy = [0.0f32; 2];
        let plate_light = (self.scene.ambient + self.scene.diffuse * f.light_tray[2].max(0.0)) as f32;
        let mut rng = SplitMix64::new(self.params.seed ^ frame_index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        for j in 0..h {
            for i in 0..w {
                let k = j * stride + i;
                let id = ids[k];
                let corners = [k, k + 1, k + stride, k + stride + 1];
                let mean = if ids[k + 1] == id && ids[k + stride] == id && ids[k + stride + 1] == id {
                    0.25 * (vals[k] + vals[k + 1] + vals[k + stride] + vals[k + stride + 1])
                } else if corners.iter().all(|&c| is_plate_top(ids[c])) {
                    // All four corners on the (flat) plate top, across tag cell edges: the
                    // plate point of a sub-sample is the bilinear blend of the corners' points
                    // (the exact map is projective; over one pixel the difference is ~1e-6 of
                    // a pixel), and only the texture varies.
                    let [p00, p10, p01, p11] = corners.map(|c| xys[c]);
                    let mut acc = 0.0f32;
                    for sj in 0..n {
                        let fy = ((sj as f64 + 0.5) * inv_n) as f32;
                        for si in 0..n {
                            let fx = ((si as f64 + 0.5) * inv_n) as f32;
                            let lerp = |d: usize| {
                                let top = p00[d] + fx * (p10[d] - p00[d]);
                                let bottom = p01[d] + fx * (p11[d] - p01[d]);
                                top + fy * (bottom - top)
                            };
                            acc += self.plate_texture(lerp(0) as f64, lerp(1) as f64).0 as f32;
                        }
                    }
                    acc * inv_nn * plate_light
                } else {
                    let mut acc = 0.0f32;
                    for sj in 0..n {
                        let v = j as f64 - 0.5 + (sj as f64 + 0.5) * inv_n;
                        for si in 0..n {
                            let u = i as f64 - 0.5 + (si as f64 + 0.5) * inv_n;
                            acc += self.sample(&f, u, v, &mut scratch_xy).0;
                        }
                    }
                    acc * inv_nn
                };
                let noise = if sigma > 0.0 { sigma * rng.gaussian() } else { 0.0 };
                // Round half up; `as u8` saturates below 0 and above 255.
                out.data[j * w + i] = (mean * 255.0 + noise + 0.5) as u8;
            }
        }
        self.corner_val = vals;
        self.corner_id = ids;
        self.corner_xy = xys;
        Ok(())
    }
}

/// Renders the scene (tray at `x_w_tray`, EE disk at `x_w_ee`) as `camera` sees it into the
/// preallocated `out` (size `width_px x height_px`, see [`Camera::new_image`]). Allocates nothing.
pub fn render_scene(
    camera: &mut Camera,
    x_w_tray: &Isometry3<f64>,
    x_w_ee: &Isometry3<f64>,
    frame_index: u64,
    out: &mut MonoImage,
) -> Result<(), CameraError> {
    camera.render(x_w_tray, x_w_ee, frame_index, out)
}

/// SplitMix64 (Steele, Lea, Flood 2014): a small seeded generator for the pixel noise.
struct SplitMix64(u64);

impl SplitMix64 {
    fn new(seed: u64) -> Self {
        Self(seed)
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Approximately standard normal: the Irwin-Hall sum of four 16-bit uniforms, centred and
    /// scaled to unit variance (tails end at +-3.46).
    fn gaussian(&mut self) -> f32 {
        let r = self.next();
        let sum: u32 = (0..4).map(|k| ((r >> (16 * k)) & 0xFFFF) as u32).sum();
        let u = sum as f32 / 65536.0; // sum of 4 uniforms in [0, 1)
        (u - 2.0) * 3.0f32.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera looking (nearly) straight down from `height` m above the floor at x = 0.5,
    /// light from straight above, nothing in the scene but the floor and a thin EE disk.
    fn top_down(aa: u32, noise_std: f64) -> Camera {
        let params = CameraParams {
            position_m: [0.5, 0.0, 1.5],
            look_at_m: [0.5 + 1e-4, 0.0, 0.0],
            noise_std,
            aa_samples_per_axis: aa,
            ..Default::default()
        };
        let scene = SceneParams {
            tags: vec![],
            supports: vec![],
            ee_thickness_m: 1e-5,
            light_dir: [0.0, 0.0, 1.0],
            ..Default::default()
        };
        Camera::new(params, scene).unwrap()
    }

    /// Area anti-aliasing: the disk's coverage summed over pixels equals its projected area,
    /// `pi (f r / Z)^2` (a disk parallel to the image plane projects to a circle anywhere in the
    /// image), here off-centre so the screen-rectangle culling is exercised too.
    #[test]
    fn disk_coverage_equals_projected_area() {
        let away = Isometry3::translation(50.0, 0.0, -10.0);
        for (aa, tol) in [(4, 2e-3), (1, 2e-2)] {
            let mut cam = top_down(aa, 0.0);
            let mut img = cam.new_image();
            let z_disk = 0.5;
            let x_w_ee = Isometry3::translation(0.5 + 0.25, 0.1, z_disk);
            cam.render(&away, &x_w_ee, 0, &mut img).unwrap();
            let floor = img.data[0] as f64;
            let p = cam.project(&Point3::new(0.75, 0.1, z_disk)).unwrap();
            let disk = img.data[p[1] as usize * img.width as usize + p[0] as usize] as f64;
            assert!(disk - floor > 50.0, "disk {disk} vs floor {floor}");
            let coverage: f64 = img.data.iter().map(|&v| (v as f64 - floor) / (disk - floor)).sum();
            let depth = 1.5 - z_disk - 0.5e-5;
            let expected = std::f64::consts::PI * (600.0 * 0.0725 / depth).powi(2);
            let rel = (coverage - expected).abs() / expected;
            assert!(rel < tol, "aa {aa}: coverage {coverage} px^2 vs {expected}, rel {rel}");
        }
    }

    /// Noise: seeded (same frame, same image; next frame, new noise), zero mean, the set std.
    #[test]
    fn pixel_noise_is_seeded_with_the_set_std() {
        let away = Isometry3::translation(50.0, 0.0, -10.0);
        let mut cam = top_down(1, 4.0);
        let (mut a, mut b, mut c) = (cam.new_image(), cam.new_image(), cam.new_image());
        cam.render(&away, &away, 3, &mut a).unwrap();
        cam.render(&away, &away, 3, &mut b).unwrap();
        cam.render(&away, &away, 4, &mut c).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        // Every pixel sees the floor: gray level 255 * floor_shade before noise.
        let level = 255.0 * cam.floor_shade as f64;
        let n = a.data.len() as f64;
        let mean = a.data.iter().map(|&x| x as f64).sum::<f64>() / n;
        let std = (a.data.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!((mean - level).abs() < 0.05, "noise mean {mean} vs level {level}");
        assert!((std - (16.0f64 + 1.0 / 12.0).sqrt()).abs() < 0.1, "noise std {std}");
    }

    #[test]
    fn wrong_image_size_is_an_error() {
        let mut cam = top_down(1, 0.0);
        let mut img = MonoImage::new(10, 10);
        let x = Isometry3::identity();
        assert!(matches!(cam.render(&x, &x, 0, &mut img), Err(CameraError::ImageSize { .. })));
    }
}
