//! Organised point clouds from RGB-D frames (thesis 4.2.3): optional
//! oriented-box filter, normals from the depth map treated as a height map,
//! and erosion of the validity mask at depth discontinuities.
//!
//! The cloud keeps the camera's pixel grid: index `i = v * width + u` is
//! pixel `(u, v)`, so projective association (`crate::association`) finds
//! the point of a pixel in O(1). Invalid pixels keep their slot with
//! `valid[i] == false`.

use amb_hw::{Intrinsics, RgbdFrame, is_valid_depth};
use glam::{Affine3A, Vec2, Vec3};

use crate::SurfelError;

/// Parameters of [`OrganisedCloud::from_frame`].
///
/// The thesis (4.2.3) names the steps but not their parameters; the defaults
/// below are this crate's choice for a 640x480 Kinect-like camera at 0.5–2 m.
///
/// ```
/// let c = amb_surfel::CloudConfig::default();
/// assert_eq!(c.erosion_radius, 2);
/// assert_eq!(c.depth_jump, 0.02);
/// assert_eq!(c.radius_cos_floor, 0.25);
/// assert_eq!(c.colour_smoothing, 0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CloudConfig {
    /// Radius of the square structuring element of the erosion of the
    /// validity mask, pixels (a `(2r + 1) x (2r + 1)` window; 0 disables
    /// erosion). Default 2 px.
    ///
    /// Radius 1 is the least that leaves every kept point its complete
    /// 8-neighbourhood, so that its normal (the mean of its four
    /// polygons', 4.2.3) never straddles a discontinuity, the thesis's
    /// reason for the erosion. Measuring against a model that is complete
    /// in the view, the ring of points that radius 2 also drops carries
    /// much of the silhouette's information: on `icp_bench --built
    /// --precision`, radius 1 lowers the rotation spread from 0.044 /
    /// 0.051 / 0.052° to 0.034 / 0.037 / 0.046° per axis with depth alone,
    /// and to 0.023 / 0.025 / 0.024° with the photometric term at weight 1
    /// (docs/BENCHMARKS.md). Tracking against a model whose silhouette is
    /// incomplete in the view (while a scan builds it, or a joint sweep
    /// shows the hand from a side the scan did not see), those points
    /// pair with the wrong surfels and bias the poses: with radius 1, the
    /// built hand model's single-frame error grew from 0.058° to 0.078°
    /// when its scan tracked with it, and `bootstrap` lost the tracking
    /// of a neck sweep. So the default stays 2; choose 1 for measurements
    /// against a complete model. A sensor whose edges are worse than a
    /// Kinect v1's (flying pixels of a time-of-flight camera) needs more.
    pub erosion_radius: u32,
    /// Depth step between 4-neighbours above which they are on different
    /// surfaces, metres: such a pair marks a depth discontinuity (both pixels
    /// become invalid before erosion) and is never used for a normal.
    /// Default 0.02 m. `f32::INFINITY` treats only missing returns as
    /// discontinuities.
    pub depth_jump: f32,
    /// Smallest `|n̂ · n̂_image|` used in the surfel radius of eq. 4.8,
    /// dimensionless: keeps the radius finite at grazing angles (where the
    /// radius would otherwise grow without bound). Default 0.25 (≈ 75.5°).
    pub radius_cos_floor: f32,
    /// Radius of the binomial smoothing of the colours, pixels (0 disables
    /// it). Each kept point's colour is the average of the kept points'
    /// colours within `r` pixels, weighted by the binomial kernel
    /// `C(2r, r + k) / 4^r` along each axis (a Gaussian of σ = √(r/2) px):
    /// only points that survive the erosion take part, so the background
    /// never bleeds into an object's colours. See "Colours" in the type
    /// docs of [`OrganisedCloud`] for when it helps. At most 8. Default 0:
    /// radius 1 (weights 1-2-1) trades the bias of colour-aided ICP under
    /// motion for a lower spread on a still object.
    pub colour_smoothing: u32,
}

impl Default for CloudConfig {
    fn default() -> Self {
        Self {
            erosion_radius: 2,
            depth_jump: 0.02,
            radius_cos_floor: 0.25,
            colour_smoothing: SMOOTH_DEFAULT,
        }
    }
}

impl CloudConfig {
    /// Checks that every field is in its allowed range.
    pub fn validate(&self) -> Result<(), SurfelError> {
        if !(self.depth_jump > 0.0) {
            return Err(SurfelError::InvalidConfig {
                parameter: "depth_jump",
                value: f64::from(self.depth_jump),
                reason: "must be positive (metres)",
            });
        }
        if !(self.radius_cos_floor > 0.0 && self.radius_cos_floor <= 1.0) {
            return Err(SurfelError::InvalidConfig {
                parameter: "radius_cos_floor",
                value: f64::from(self.radius_cos_floor),
                reason: "must be in (0, 1]",
            });
        }
        if self.colour_smoothing > MAX_COLOUR_SMOOTHING {
            return Err(SurfelError::InvalidConfig {
                parameter: "colour_smoothing",
                value: f64::from(self.colour_smoothing),
                reason: "must be at most 8 pixels",
            });
        }
        Ok(())
    }
}

/// An oriented 3D box that keeps only the points inside it (thesis 4.2.3,
/// Fig. 4.5: the box around the hand that moves with the tracked model).
///
/// ```
/// use amb_surfel::OrientedBox;
/// use glam::{Affine3A, Vec3};
/// let b = OrientedBox::new(Affine3A::from_translation(Vec3::new(0.0, 0.0, 1.0)), Vec3::splat(0.1))?;
/// assert!(b.contains(Vec3::new(0.05, -0.05, 1.05)));
/// assert!(!b.contains(Vec3::new(0.0, 0.0, 1.2)));
/// # Ok::<(), amb_surfel::SurfelError>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedBox {
    camera_from_box: Affine3A,
    box_from_camera: Affine3A,
    half_extents: Vec3,
}

impl OrientedBox {
    /// A box centred at the origin of frame `box`, whose pose in the camera
    /// frame is `camera_from_box` (rigid), with half side lengths
    /// `half_extents` (metres) along the box's x, y and z axes.
    pub fn new(camera_from_box: Affine3A, half_extents: Vec3) -> Result<Self, SurfelError> {
        if !half_extents.is_finite() || half_extents.min_element() < 0.0 {
            return Err(SurfelError::InvalidConfig {
                parameter: "half_extents",
                value: f64::from(half_extents.min_element()),
                reason: "half extents must be finite and non-negative (metres)",
            });
        }
        if !camera_from_box.is_finite() || camera_from_box.matrix3.determinant().abs() < 1e-12 {
            return Err(SurfelError::InvalidPose {
                name: "camera_from_box",
                reason: "not finite or not invertible",
            });
        }
        Ok(Self {
            camera_from_box,
            box_from_camera: camera_from_box.inverse(),
            half_extents,
        })
    }

    /// The 3D box of thesis 4.2.3 around an object found as a 2D box in
    /// the image (e.g. by waving the hand, 4.2.1): pixels `u0..u1` (right
    /// exclusive) by `v0..v1`. Its depth starts at the nearest return in the
    /// rectangle (depth-camera artefacts at edges lie between the object and
    /// what is behind it, not in front) and extends by the rectangle's
    /// diagonal at that depth ("the depth of the hand will not be greater
    /// than the diagonal of the 2D bounding box"); across, it covers the
    /// rectangle's viewing frustum over that depth range. Axis-aligned in
    /// the camera frame; metres.
    ///
    /// ```
    /// use amb_hw::{DepthImage, Intrinsics};
    /// use amb_surfel::OrientedBox;
    /// use glam::Vec3;
    /// let k = Intrinsics { width: 64, height: 48, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 };
    /// // A wall at 2 m with a 20x20-pixel object at 1 m in the middle.
    /// let depth: Vec<f32> = (0..64 * 48)
    ///     .map(|i| if (22..42).contains(&(i % 64)) && (14..34).contains(&(i / 64)) { 1.0 } else { 2.0 })
    ///     .collect();
    /// let depth = DepthImage::from_vec(64, 48, depth)?;
    /// let b = OrientedBox::from_image_box(&depth, &k, [22, 14, 42, 34])?;
    /// assert!(b.contains(k.unproject(glam::Vec2::new(30.0, 20.0), 1.0)));
    /// assert!(!b.contains(k.unproject(glam::Vec2::new(30.0, 20.0), 2.0))); // the wall
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// [`SurfelError::InvalidConfig`] for an empty rectangle or one that
    /// leaves the image, [`SurfelError::SizeMismatch`] if `depth` and
    /// `intrinsics` disagree, [`SurfelError::NoValidDepth`] if no pixel of
    /// the rectangle has a return.
    pub fn from_image_box(
        depth: &amb_hw::DepthImage,
        intrinsics: &Intrinsics,
        rect: [u32; 4],
    ) -> Result<Self, SurfelError> {
        let [u0, v0, u1, v1] = rect;
        let (w, h) = (depth.width(), depth.height());
        if (intrinsics.width, intrinsics.height) != (w, h) {
            return Err(SurfelError::SizeMismatch {
                what: "intrinsics",
                expected_width: w,
                expected_height: h,
                found_width: intrinsics.width,
                found_height: intrinsics.height,
            });
        }
        if !(u0 < u1 && v0 < v1 && u1 <= w && v1 <= h) {
            return Err(SurfelError::InvalidConfig {
                parameter: "rect",
                value: f64::from(u1.saturating_sub(u0).min(v1.saturating_sub(v0))),
                reason: "must be a non-empty [u0, v0, u1, v1] inside the image (pixels)",
            });
        }
        let z = depth.as_slice();
        let z_near = (v0..v1)
            .flat_map(|v| (u0..u1).map(move |u| z[(v * w + u) as usize]))
            .filter(|&d| is_valid_depth(d))
            .fold(f32::INFINITY, f32::min);
        if !z_near.is_finite() {
            return Err(SurfelError::NoValidDepth {
                width: u1 - u0,
                height: v1 - v0,
            });
        }
        // 0.1% nearer, so that the nearest return itself is inside after
        // rounding.
        let z_near = z_near * 0.999;
        let l = (intrinsics.fx * intrinsics.fy).sqrt();
        let diag_px = (((u1 - u0) as f32).powi(2) + ((v1 - v0) as f32).powi(2)).sqrt();
        let z_far = z_near + diag_px * z_near / l;
        Self::frustum(intrinsics, rect, z_near, z_far)
    }

    /// [`OrientedBox::from_image_box`] with the depth range extended to
    /// everything connected in depth to the nearest return: the returns in
    /// the rectangle, sorted by depth, are followed from the nearest while
    /// consecutive depths differ by less than `max_gap` (metres); the box
    /// reaches `max_gap / 2` beyond the last one, and never less far than
    /// the thesis's diagonal rule. An object seen end-on (a hand pointing
    /// away from the camera) is deeper than its image is wide; the
    /// background behind it is a gap away.
    ///
    /// ```
    /// use amb_hw::{DepthImage, Intrinsics};
    /// use amb_surfel::OrientedBox;
    /// let k = Intrinsics { width: 64, height: 48, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 };
    /// // A 4x4-pixel rod pointing away from the camera from 1.0 to 1.5 m
    /// // (depth rising along the image rows), a wall at 3 m.
    /// let depth: Vec<f32> = (0..64 * 48)
    ///     .map(|i| {
    ///         let (u, v) = (i % 64, i / 64);
    ///         if (30..34).contains(&u) && (14..34).contains(&v) { 1.0 + 0.025 * (v - 14) as f32 } else { 3.0 }
    ///     })
    ///     .collect();
    /// let depth = DepthImage::from_vec(64, 48, depth)?;
    /// let b = OrientedBox::from_image_box_connected(&depth, &k, [28, 12, 36, 36], 0.05)?;
    /// assert!(b.contains(k.unproject(glam::Vec2::new(31.0, 33.0), 1.475)));
    /// assert!(!b.contains(k.unproject(glam::Vec2::new(29.0, 20.0), 3.0)));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`OrientedBox::from_image_box`]; [`SurfelError::InvalidConfig`]
    /// for a `max_gap` that is not finite and positive.
    pub fn from_image_box_connected(
        depth: &amb_hw::DepthImage,
        intrinsics: &Intrinsics,
        rect: [u32; 4],
        max_gap: f32,
    ) -> Result<Self, SurfelError> {
        if !(max_gap.is_finite() && max_gap > 0.0) {
            return Err(SurfelError::InvalidConfig {
                parameter: "max_gap",
                value: f64::from(max_gap),
                reason: "must be finite and positive (metres)",
            });
        }
        let thesis = Self::from_image_box(depth, intrinsics, rect)?;
        let [u0, v0, u1, v1] = rect;
        let w = depth.width();
        let z = depth.as_slice();
        let zs: Vec<f32> = (v0..v1)
            .flat_map(|v| (u0..u1).map(move |u| z[(v * w + u) as usize]))
            .filter(|&d| is_valid_depth(d))
            .collect();
        let end = connected_depth_end(zs, max_gap).unwrap_or(f32::NEG_INFINITY);
        let c = thesis.camera_from_box.translation.z;
        let (near, far) = (
            c - thesis.half_extents.z,
            (c + thesis.half_extents.z).max(end + 0.5 * max_gap),
        );
        Self::frustum(intrinsics, rect, near, far)
    }

    /// The axis-aligned box around the viewing frustum of `rect` between
    /// depths `z_near` and `z_far`.
    fn frustum(
        intrinsics: &Intrinsics,
        rect: [u32; 4],
        z_near: f32,
        z_far: f32,
    ) -> Result<Self, SurfelError> {
        let [u0, v0, u1, v1] = rect;
        // Pixel edges are half a pixel beyond the centres.
        let (x_lo, x_hi) = (
            (u0 as f32 - 0.5 - intrinsics.cx) / intrinsics.fx,
            (u1 as f32 - 0.5 - intrinsics.cx) / intrinsics.fx,
        );
        let (y_lo, y_hi) = (
            (v0 as f32 - 0.5 - intrinsics.cy) / intrinsics.fy,
            (v1 as f32 - 0.5 - intrinsics.cy) / intrinsics.fy,
        );
        let span = |lo: f32, hi: f32| {
            let ends = [lo * z_near, lo * z_far, hi * z_near, hi * z_far];
            let a = ends.iter().copied().fold(f32::INFINITY, f32::min);
            let b = ends.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            (a, b)
        };
        let ((xa, xb), (ya, yb)) = (span(x_lo, x_hi), span(y_lo, y_hi));
        let centre = Vec3::new(0.5 * (xa + xb), 0.5 * (ya + yb), 0.5 * (z_near + z_far));
        let half = Vec3::new(0.5 * (xb - xa), 0.5 * (yb - ya), 0.5 * (z_far - z_near));
        Self::new(Affine3A::from_translation(centre), half)
    }

    /// Pose of the box in the camera frame.
    pub fn camera_from_box(&self) -> Affine3A {
        self.camera_from_box
    }

    /// Half side lengths, metres.
    pub fn half_extents(&self) -> Vec3 {
        self.half_extents
    }

    /// Whether a point given in the camera frame (metres) lies inside the
    /// box (boundary included).
    #[inline]
    pub fn contains(&self, point_in_camera: Vec3) -> bool {
        let q = self.box_from_camera.transform_point3(point_in_camera);
        q.abs().cmple(self.half_extents).all()
    }
}

/// Surfel radius of eq. 4.8, metres:
/// `r = v_z / (√2 · l · max(|n̂ · n̂_image|, cos_floor))`,
/// with `v_z` the depth (m), `l = √(fx·fy)` the focal length (px),
/// `n̂_image = (0, 0, 1)` the image-plane normal, and `normal_in_camera`
/// the unit normal in the camera frame. It makes a surfel cover about one
/// pixel (half the pixel diagonal, widened by the tilt) when observed.
#[inline]
pub fn surfel_radius(
    depth: f32,
    normal_in_camera: Vec3,
    intrinsics: &Intrinsics,
    cos_floor: f32,
) -> f32 {
    let l = (intrinsics.fx * intrinsics.fy).sqrt();
    let cos = normal_in_camera.z.abs().max(cos_floor);
    depth / (std::f32::consts::SQRT_2 * l * cos)
}

/// An organised point cloud in the camera frame: one slot per pixel.
///
/// Invariants: all arrays have `width * height` entries; where `valid[i]`
/// is true, `points[i]` is finite with `z > 0` (metres), `normals[i]` is a
/// unit vector facing the camera (`normals[i] · points[i] < 0`) and
/// `radii[i]` is the finite, positive radius of eq. 4.8 (metres). Where
/// `valid[i]` is false the slot holds zeros.
///
/// # Colours
///
/// A valid slot's colour is the camera's RGB at that pixel, as the thesis
/// keeps it. Optionally ([`CloudConfig::colour_smoothing`], off by
/// default) it is smoothed over the valid slots within a few pixels, for
/// the photometric term of ICP (`amb-icp`), which reads a frame's colours
/// bilinearly at each surfel's sub-pixel projection and differentiates
/// them: bilinear interpolation of an aliased image (texture edges one
/// texel wide, as cameras without an optical low-pass filter and our
/// simulator produce) has gradients that jump at pixel borders. Only valid
/// slots take part, so the background and the pixels beyond a depth edge
/// never bleed into an object's colours.
///
/// Measured on the simulated hand (`docs/BENCHMARKS.md`), radius 1 is a
/// trade: it lowers the spread of repeated measurements of a still hand
/// (0.032° to 0.028° per axis with photometric weight 4 and a 1 mm Huber
/// kernel) but raises the bias of colour-aided ICP after a 3° / 8 mm
/// motion (at weight 1, RMS error over ten noise seeds 0.055° to 0.070°),
/// so it is off by default. It costs about 2 ms on a full 640x480 frame
/// and 0.6–0.8 ms on a hand-sized crop.
#[derive(Clone, Debug)]
pub struct OrganisedCloud {
    intrinsics: Intrinsics,
    points: Vec<Vec3>,
    normals: Vec<Vec3>,
    colours: Vec<[u8; 3]>,
    radii: Vec<f32>,
    valid: Vec<bool>,
    valid_count: usize,
    /// The pixels written by the last build; every slot outside is invalid
    /// and zero.
    roi: Roi,
    scratch: Scratch,
}

/// Two clouds are equal when their camera and every slot are (work buffers
/// are ignored).
impl PartialEq for OrganisedCloud {
    fn eq(&self, other: &Self) -> bool {
        self.intrinsics == other.intrinsics
            && self.valid == other.valid
            && self.points == other.points
            && self.normals == other.normals
            && self.colours == other.colours
            && self.radii == other.radii
    }
}

/// Work buffers of [`OrganisedCloud::update`], kept between frames.
#[derive(Clone, Debug, Default)]
struct Scratch {
    valid: Vec<bool>,
    keep: Vec<bool>,
    counts: Vec<u32>,
    rows: Vec<bool>,
    /// Pixels for the general normal rule.
    general: Vec<usize>,
    /// (u − cx)/fx per column.
    xf: Vec<f32>,
    /// Per column of a row: needs the general rule.
    flags: Vec<bool>,
    /// Colour smoothing: one row of colours premultiplied by validity, as
    /// planes (r, g, b, validity), padded by the radius on each side.
    smooth_row: Vec<f32>,
    /// Colour smoothing: planes of horizontal sums for a ring of `2r + 1`
    /// rows, then those of the vertical sums.
    smooth_ring: Vec<f32>,
}

/// Default of [`CloudConfig::colour_smoothing`], pixels.
const SMOOTH_DEFAULT: u32 = 0;

/// Largest accepted [`CloudConfig::colour_smoothing`], pixels.
const MAX_COLOUR_SMOOTHING: u32 = 8;

/// The masked binomial smoothing of [`CloudConfig::colour_smoothing`], in
/// place: each valid slot of `roi` becomes the kernel-weighted mean of the
/// valid slots' colours within `r` pixels of it. Separable: each row's
/// horizontal sums of `(r, g, b, 1)` premultiplied by validity go into a
/// ring of `2r + 1` rows, and row `v` is written once rows up to `v + r`
/// are summed (so it is never read again). Invalid slots are neither read
/// nor written. `r` must be at most [`MAX_COLOUR_SMOOTHING`]; 0 leaves
/// the colours as they are.
fn smooth_colours(
    colours: &mut [[u8; 3]],
    valid: &[bool],
    w: usize,
    roi: Roi,
    r: usize,
    row: &mut Vec<f32>,
    ring: &mut Vec<f32>,
) {
    // One copy per radius, so that the taps are unrolled.
    let smooth = match r {
        0 => return,
        1 => smooth_taps::<3>,
        2 => smooth_taps::<5>,
        3 => smooth_taps::<7>,
        4 => smooth_taps::<9>,
        5 => smooth_taps::<11>,
        6 => smooth_taps::<13>,
        7 => smooth_taps::<15>,
        _ => smooth_taps::<17>,
    };
    smooth(colours, valid, w, roi, row, ring);
}

/// [`smooth_colours`] with `T = 2r + 1` taps. The planes (red, green,
/// blue, validity) are kept apart so that every loop over a row is a
/// plain multiply-add over contiguous `f32`s, which the compiler
/// vectorises.
fn smooth_taps<const T: usize>(
    colours: &mut [[u8; 3]],
    valid: &[bool],
    w: usize,
    roi: Roi,
    row: &mut Vec<f32>,
    ring: &mut Vec<f32>,
) {
    let r = T / 2;
    // Binomial weights C(2r, j), j = 0..=2r (exact in f32 for r <= 8).
    let mut kernel = [1.0f32; T];
    for j in 1..T {
        kernel[j] = kernel[j - 1] * (T - j) as f32 / j as f32;
    }
    let rw = roi.u1 - roi.u0;
    // `row`: 4 planes of one padded row (r zeros each side); `ring`: 4
    // planes of horizontal sums for each of T rows, then 4 planes of the
    // vertical sums of the output row.
    let pw = rw + 2 * r;
    row.clear();
    row.resize(4 * pw, 0.0);
    ring.clear();
    ring.resize((T + 1) * 4 * rw, 0.0);
    // Horizontal sums of padded row `t` (image row `t - r`, zero outside
    // the region) into its ring slot.
    let sum_row = |t: usize, colours: &[[u8; 3]], row: &mut [f32], ring: &mut [f32]| {
        let slot = &mut ring[(t % T) * 4 * rw..(t % T + 1) * 4 * rw];
        if t < roi.v0 + r || t >= roi.v1 + r {
            slot.fill(0.0);
            return;
        }
        let a = (t - r) * w + roi.u0;
        let (red, rest) = row.split_at_mut(pw);
        let (green, rest) = rest.split_at_mut(pw);
        let (blue, mask) = rest.split_at_mut(pw);
        for (j, (c, &ok)) in colours[a..a + rw].iter().zip(&valid[a..a + rw]).enumerate() {
            let m = f32::from(u8::from(ok));
            red[r + j] = m * f32::from(c[0]);
            green[r + j] = m * f32::from(c[1]);
            blue[r + j] = m * f32::from(c[2]);
            mask[r + j] = m;
        }
        for (input, out) in row.chunks_exact(pw).zip(slot.chunks_exact_mut(rw)) {
            out.fill(0.0);
            for (d, k) in kernel.iter().enumerate() {
                for (o, x) in out.iter_mut().zip(&input[d..d + rw]) {
                    *o += k * x;
                }
            }
        }
    };
    // Row `v` needs padded rows `v..=v + 2r`.
    for t in roi.v0..roi.v0 + 2 * r {
        sum_row(t, colours, row, ring);
    }
    for v in roi.v0..roi.v1 {
        sum_row(v + 2 * r, colours, row, ring);
        let (rows, sums) = ring.split_at_mut(T * 4 * rw);
        sums.fill(0.0);
        for (d, k) in kernel.iter().enumerate() {
            let slot = ((v + d) % T) * 4 * rw;
            for (o, x) in sums.iter_mut().zip(&rows[slot..slot + 4 * rw]) {
                *o += k * x;
            }
        }
        let (red, rest) = sums.split_at_mut(rw);
        let (green, rest) = rest.split_at_mut(rw);
        let (blue, weight) = rest.split_at_mut(rw);
        let a = v * w + roi.u0;
        // Branch-free: 1 / weight at valid slots (where the slot itself
        // weighs > 0), 0 elsewhere, so invalid slots get the zero colour
        // they must hold.
        for (q, &ok) in weight.iter_mut().zip(&valid[a..a + rw]) {
            *q = f32::from(u8::from(ok)) / q.max(1.0);
        }
        // The means are in [0, 255], so adding 0.5 and truncating rounds
        // them (`f32::round` is a libm call without SSE4.1).
        for ((c, q), ((x, y), z)) in colours[a..a + rw]
            .iter_mut()
            .zip(weight.iter())
            .zip(red.iter().zip(green.iter()).zip(blue.iter()))
        {
            *c = [
                (x * q + 0.5) as u8,
                (y * q + 0.5) as u8,
                (z * q + 0.5) as u8,
            ];
        }
    }
}

/// A pixel rectangle `[u0, u1) x [v0, v1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Roi {
    u0: usize,
    u1: usize,
    v0: usize,
    v1: usize,
}

impl Roi {
    const EMPTY: Roi = Roi {
        u0: 0,
        u1: 0,
        v0: 0,
        v1: 0,
    };

    /// Whether `other` lies inside (an empty rectangle lies in any).
    fn contains(&self, other: &Roi) -> bool {
        other.u0 >= other.u1
            || other.v0 >= other.v1
            || (other.u0 >= self.u0
                && other.u1 <= self.u1
                && other.v0 >= self.v0
                && other.v1 <= self.v1)
    }

    fn full(w: usize, h: usize) -> Roi {
        Roi {
            u0: 0,
            u1: w,
            v0: 0,
            v1: h,
        }
    }

    /// The pixels that can see a point of `b`: the bounding rectangle of
    /// its 8 corners' projections (a box is convex, so its projection lies
    /// in their hull), widened by `margin` pixels and clipped to the image;
    /// the whole image if a corner is not in front of the camera.
    fn of_box(b: &OrientedBox, k: &Intrinsics, margin: usize) -> Roi {
        let (w, h) = (k.width as usize, k.height as usize);
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for c in 0..8 {
            let s = Vec3::new(
                if c & 1 == 0 { -1.0 } else { 1.0 },
                if c & 2 == 0 { -1.0 } else { 1.0 },
                if c & 4 == 0 { -1.0 } else { 1.0 },
            );
            let corner = b.camera_from_box.transform_point3(s * b.half_extents);
            let Some(px) = k.project(corner) else {
                return Roi::full(w, h);
            };
            lo = lo.min(px);
            hi = hi.max(px);
        }
        let m = margin as f32;
        let clip = |x: f32, n: usize| x.clamp(0.0, n as f32) as usize;
        let roi = Roi {
            u0: clip((lo.x - m).floor(), w),
            u1: clip((hi.x + m).ceil() + 1.0, w),
            v0: clip((lo.y - m).floor(), h),
            v1: clip((hi.y + m).ceil() + 1.0, h),
        };
        if roi.u0 >= roi.u1 || roi.v0 >= roi.v1 {
            Roi::EMPTY
        } else {
            roi
        }
    }
}

/// Normal of pixel `(u, v)` (slot `i`) from the up to four triangles it
/// forms with its usable right, down, left and up neighbours (4.2.3), or
/// `None` at a discontinuity (a valid neighbour more than `jump` away in
/// depth) or with no usable triangle. `h` may be `usize::MAX` when the
/// pixel is known not to be on the bottom row.
#[allow(clippy::too_many_arguments)]
fn height_map_normal(
    points: &[Vec3],
    valid: &[bool],
    i: usize,
    u: usize,
    v: usize,
    w: usize,
    h: usize,
    jump: f32,
) -> Option<Vec3> {
    let p = points[i];
    let nb = [
        (u + 1 < w).then(|| i + 1),
        (v + 1 < h).then(|| i + w),
        (u > 0).then(|| i - 1),
        (v > 0).then(|| i - w),
    ];
    let mut edges = [None; 4];
    for (e, j) in edges.iter_mut().zip(nb) {
        if let Some(j) = j
            && valid[j]
        {
            if (points[j].z - p.z).abs() > jump {
                return None;
            }
            *e = Some(points[j] - p);
        }
    }
    // Triangles (right, down), (down, left), (left, up), (up, right): each
    // cross product points away from the camera for a surface facing it,
    // with length twice the triangle's area.
    let mut sum = Vec3::ZERO;
    for t in 0..4 {
        if let (Some(a), Some(b)) = (edges[t], edges[(t + 1) % 4]) {
            sum += a.cross(b);
        }
    }
    let n = unit(-sum)?;
    // Facing test; along the view ray p/z where n·p overflows.
    let d = n.dot(p);
    let d = if d.is_finite() { d } else { n.dot(p / p.z) };
    Some(if d > 0.0 { -n } else { n })
}

/// `v / |v|`, or `None` for a zero or non-finite `v`. Scaled by its largest
/// component first, so that vectors whose squared length would underflow
/// or overflow `f32` (extreme depths) still give unit vectors.
fn unit(v: Vec3) -> Option<Vec3> {
    let m = v.abs().max_element();
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    (v / m).try_normalize()
}

/// Erodes `mask` inside `roi` with a `(2r + 1)²` square (see
/// [`erode_mask`]), treating pixels outside `roi` as outside the image.
/// Row-major throughout: a horizontal pass with a running count per row,
/// then a vertical pass that slides a window of rows over per-column
/// counts, so both passes stream memory in order.
fn erode_region(
    mask: &mut [bool],
    counts: &mut Vec<u32>,
    rows: &mut Vec<bool>,
    w: usize,
    roi: Roi,
    r: usize,
) {
    if r == 0 || roi.u0 >= roi.u1 {
        return;
    }
    let Roi { u0, u1, v0, v1 } = roi;
    let rw = u1 - u0;
    // Horizontal pass into `rows` (region-sized, row-major).
    rows.clear();
    rows.resize(rw * (v1 - v0), false);
    let mut prefix = vec![0u32; rw + 1];
    for v in v0..v1 {
        let src = &mask[v * w + u0..v * w + u1];
        for (x, &m) in src.iter().enumerate() {
            prefix[x + 1] = prefix[x] + u32::from(!m);
        }
        let dst = &mut rows[(v - v0) * rw..(v - v0 + 1) * rw];
        for (x, d) in dst.iter_mut().enumerate() {
            let lo = x.saturating_sub(r);
            let hi = (x + r + 1).min(rw);
            *d = prefix[hi] == prefix[lo];
        }
    }
    // Vertical pass: counts[x] = unset pixels of column x in rows
    // [y − r, y + r] of the region.
    let rh = v1 - v0;
    counts.clear();
    counts.resize(rw, 0);
    let add = |counts: &mut [u32], row: &[bool]| {
        for (c, &m) in counts.iter_mut().zip(row) {
            *c += u32::from(!m);
        }
    };
    for y in 0..r.min(rh) {
        add(counts, &rows[y * rw..(y + 1) * rw]);
    }
    for y in 0..rh {
        if y + r < rh {
            add(counts, &rows[(y + r) * rw..(y + r + 1) * rw]);
        }
        let dst = &mut mask[(v0 + y) * w + u0..(v0 + y) * w + u1];
        for (d, &c) in dst.iter_mut().zip(counts.iter()) {
            *d = c == 0;
        }
        if y >= r {
            for (c, &m) in counts.iter_mut().zip(&rows[(y - r) * rw..(y - r + 1) * rw]) {
                *c -= u32::from(!m);
            }
        }
    }
}

impl OrganisedCloud {
    /// Builds the cloud of a registered RGB-D frame (thesis 4.2.3).
    ///
    /// Steps, in the thesis's order:
    /// 1. back-project every valid depth pixel (`z > 0` and finite; 0,
    ///    negative and infinite depths mean "no return");
    /// 2. keep only points inside `crop`, if given;
    /// 3. mark 4-neighbours whose depths differ by more than
    ///    [`CloudConfig::depth_jump`] as discontinuities;
    /// 4. estimate normals by treating the depth map as a height map: the
    ///    normal of a point is the normalised, area-weighted average of the
    ///    normals of the (up to) 4 triangles it forms with its right, down,
    ///    left and up neighbours, turned to face the camera;
    /// 5. erode the validity mask with a square window of radius
    ///    [`CloudConfig::erosion_radius`], removing points near depth
    ///    discontinuities, missing returns and the box's edges, where the
    ///    normals of step 4 are unreliable.
    ///
    /// # Errors
    /// [`SurfelError::EmptyFrame`] for a 0-pixel frame,
    /// [`SurfelError::SizeMismatch`] if colour or intrinsics disagree with
    /// the depth size, [`SurfelError::InvalidIntrinsics`],
    /// [`SurfelError::NanDepth`] for any NaN pixel,
    /// [`SurfelError::NoValidDepth`] if no pixel has a return, and
    /// [`SurfelError::NoPointsLeft`] if a later step removes every point.
    ///
    /// # Performance
    /// O(width · height), independent of the erosion radius.
    pub fn from_frame(
        frame: &RgbdFrame,
        config: &CloudConfig,
        crop: Option<&OrientedBox>,
    ) -> Result<Self, SurfelError> {
        let mut cloud = Self {
            intrinsics: frame.intrinsics,
            points: Vec::new(),
            normals: Vec::new(),
            colours: Vec::new(),
            radii: Vec::new(),
            valid: Vec::new(),
            valid_count: 0,
            roi: Roi::EMPTY,
            scratch: Scratch::default(),
        };
        cloud.update(frame, config, crop)?;
        Ok(cloud)
    }

    /// Rebuilds the cloud from a new frame in place, reusing its buffers:
    /// the same steps and errors as [`OrganisedCloud::from_frame`], without
    /// allocating when the image size is unchanged. With a `crop`, only
    /// the pixels inside the box's projection (plus a margin for the
    /// erosion) are processed, so a tracker's per-frame cost follows the
    /// size of the tracked object in the image, not the image.
    ///
    /// On error the cloud is left with no valid point (never half-built).
    ///
    /// # Errors
    /// As [`OrganisedCloud::from_frame`].
    pub fn update(
        &mut self,
        frame: &RgbdFrame,
        config: &CloudConfig,
        crop: Option<&OrientedBox>,
    ) -> Result<(), SurfelError> {
        let result = self.build(frame, config, crop);
        if result.is_err() {
            self.clear_roi();
        }
        result
    }

    /// Zeroes the slots of the last region of interest and marks them
    /// invalid, leaving every slot invalid.
    fn clear_roi(&mut self) {
        let w = self.intrinsics.width as usize;
        let Roi { u0, u1, v0, v1 } = self.roi;
        for v in v0..v1 {
            let row = v * w + u0..v * w + u1;
            self.points[row.clone()].fill(Vec3::ZERO);
            self.normals[row.clone()].fill(Vec3::ZERO);
            self.colours[row.clone()].fill([0; 3]);
            self.radii[row.clone()].fill(0.0);
            self.valid[row].fill(false);
        }
        self.roi = Roi::EMPTY;
        self.valid_count = 0;
    }

    fn build(
        &mut self,
        frame: &RgbdFrame,
        config: &CloudConfig,
        crop: Option<&OrientedBox>,
    ) -> Result<(), SurfelError> {
        config.validate()?;
        let depth = &frame.depth;
        let (w, h) = (depth.width(), depth.height());
        if w == 0 || h == 0 {
            return Err(SurfelError::EmptyFrame {
                width: w,
                height: h,
            });
        }
        let k = frame.intrinsics;
        if (k.width, k.height) != (w, h) {
            return Err(SurfelError::SizeMismatch {
                what: "intrinsics",
                expected_width: w,
                expected_height: h,
                found_width: k.width,
                found_height: k.height,
            });
        }
        if frame.colour.dimensions() != (w, h) {
            let (cw, ch) = frame.colour.dimensions();
            return Err(SurfelError::SizeMismatch {
                what: "colour image",
                expected_width: w,
                expected_height: h,
                found_width: cw,
                found_height: ch,
            });
        }
        k.validate().map_err(|e| SurfelError::InvalidIntrinsics {
            reason: e.to_string(),
        })?;
        let z = depth.as_slice();
        if z.iter().any(|d| d.is_nan()) {
            let i = z.iter().position(|d| d.is_nan()).unwrap_or(0);
            return Err(SurfelError::NanDepth {
                u: (i % w as usize) as u32,
                v: (i / w as usize) as u32,
            });
        }
        if !z.iter().any(|&d| is_valid_depth(d)) {
            return Err(SurfelError::NoValidDepth {
                width: w,
                height: h,
            });
        }
        let (wu, hu) = (w as usize, h as usize);
        let n = wu * hu;
        if self.intrinsics != k || self.points.len() != n {
            self.intrinsics = k;
            self.points = vec![Vec3::ZERO; n];
            self.normals = vec![Vec3::ZERO; n];
            self.colours = vec![[0; 3]; n];
            self.radii = vec![0.0; n];
            self.valid = vec![false; n];
        }
        // Every valid pixel of a crop lies at least `margin - 1` pixels
        // inside the region, so its neighbours and its erosion window are
        // inside too, and nothing outside the region is ever read.
        let margin = config.erosion_radius as usize + 2;
        let roi = crop.map_or(Roi::full(wu, hu), |b| Roi::of_box(b, &k, margin));
        if !roi.contains(&self.roi) {
            self.clear_roi();
        }
        self.roi = roi;
        let scratch = &mut self.scratch;
        if scratch.valid.len() != n {
            scratch.valid = vec![false; n];
            scratch.keep = vec![false; n];
            scratch.flags = vec![false; wu];
        }

        // 1 + 2. Back-projection and box filter; every slot of the region
        // is written.
        let (inv_fx, inv_fy) = (1.0 / k.fx, 1.0 / k.fy);
        // Column factors (u − cx)/fx, shared with the normals below, which
        // rely on xf[u]·z being exactly points[i].x.
        scratch.xf.clear();
        scratch
            .xf
            .extend((0..wu).map(|u| (u as f32 - k.cx) * inv_fx));
        let mut any_point = false;
        for v in roi.v0..roi.v1 {
            let yf = (v as f32 - k.cy) * inv_fy;
            let row = v * wu + roi.u0..v * wu + roi.u1;
            let (z_row, p_row) = (&z[row.clone()], &mut self.points[row.clone()]);
            for (x, ((&d, p), ok)) in z_row
                .iter()
                .zip(p_row)
                .zip(&mut scratch.valid[row])
                .enumerate()
            {
                let q = Vec3::new(scratch.xf[roi.u0 + x] * d, yf * d, d);
                let keep = is_valid_depth(d) && q.is_finite() && crop.is_none_or(|b| b.contains(q));
                *p = if keep { q } else { Vec3::ZERO };
                *ok = keep;
                any_point |= keep;
            }
        }
        if !any_point {
            return Err(SurfelError::NoPointsLeft {
                stage: if crop.is_some() {
                    "box filter"
                } else {
                    "back-projection"
                },
            });
        }

        // 3 + 4. Discontinuities and height-map normals: a branch-free pass
        // for pixels with four valid neighbours, the general 4-triangle
        // rule for the rest (next to holes and on the image border).
        let jump = config.depth_jump;
        let points = &self.points;
        let valid = &scratch.valid;
        let keep = &mut scratch.keep;
        let normals = &mut self.normals;
        let general = &mut scratch.general;
        general.clear();
        let xf = &scratch.xf;
        for v in roi.v0..roi.v1 {
            let row = v * wu;
            let interior_row = v > 0 && v + 1 < hu;
            // Interior columns of the region in this row.
            let (ua, ub) = if interior_row {
                (roi.u0.max(1), roi.u1.min(wu - 1).max(roi.u0.max(1)))
            } else {
                (roi.u0, roi.u0)
            };
            for u in (roi.u0..ua).chain(ub..roi.u1) {
                let i = row + u;
                keep[i] = false;
                normals[i] = Vec3::ZERO;
                if valid[i] {
                    general.push(i);
                }
            }
            if ua >= ub {
                continue;
            }
            let n = ub - ua;
            // Depths of this row and its neighbours, and their validity,
            // as slices of one length: the loop below has no bounds
            // checks and no branches, so it vectorises.
            let (yu, yc, yd) = (
                (v as f32 - 1.0 - k.cy) * inv_fy,
                (v as f32 - k.cy) * inv_fy,
                (v as f32 + 1.0 - k.cy) * inv_fy,
            );
            let zc = &z[row + ua..row + ub];
            let zl = &z[row + ua - 1..row + ub - 1];
            let zr = &z[row + ua + 1..row + ub + 1];
            let zu = &z[row - wu + ua..row - wu + ub];
            let zd = &z[row + wu + ua..row + wu + ub];
            let vc = &valid[row + ua..row + ub];
            let vl = &valid[row + ua - 1..row + ub - 1];
            let vr = &valid[row + ua + 1..row + ub + 1];
            let vu = &valid[row - wu + ua..row - wu + ub];
            let vd = &valid[row + wu + ua..row + wu + ub];
            let (xc, xl, xr) = (&xf[ua..ub], &xf[ua - 1..ub - 1], &xf[ua + 1..ub + 1]);
            let out_n = &mut normals[row + ua..row + ub];
            let out_k = &mut keep[row + ua..row + ub];
            let flag = &mut scratch.flags[..n];
            for j in 0..n {
                let z0 = zc[j];
                let far = |q: f32| (q - z0).abs() > jump;
                let disc = (vr[j] & far(zr[j]))
                    | (vd[j] & far(zd[j]))
                    | (vl[j] & far(zl[j]))
                    | (vu[j] & far(zu[j]));
                let all4 = vr[j] & vd[j] & vl[j] & vu[j];
                // (p_r − p_l) × (p_d − p_u) = Σₜ eₜ × eₜ₊₁ of the 4 triangles.
                let a = Vec3::new(
                    xr[j] * zr[j] - xl[j] * zl[j],
                    yc * (zr[j] - zl[j]),
                    zr[j] - zl[j],
                );
                let b = Vec3::new(
                    xc[j] * (zd[j] - zu[j]),
                    yd * zd[j] - yu * zu[j],
                    zd[j] - zu[j],
                );
                let sum = a.cross(b);
                let p = Vec3::new(xc[j] * z0, yc * z0, z0);
                let len2 = sum.length_squared();
                // −sum normalised, turned towards the camera (the facing
                // test along the view ray p/z where sum·p overflows).
                let d = sum.dot(p);
                let d = if d.is_finite() {
                    d
                } else {
                    sum.dot(Vec3::new(xc[j], yc, 1.0))
                };
                let sign = if d >= 0.0 { -1.0 } else { 1.0 };
                let nrm = sum * (sign / len2.sqrt());
                // Extreme depths overflow or underflow the squared length;
                // those pixels take the general rule's careful normalisation.
                let good = (len2 >= f32::MIN_POSITIVE) & len2.is_finite() & nrm.is_finite();
                let fast = vc[j] & all4 & !disc & good;
                out_k[j] = fast;
                out_n[j] = if fast { nrm } else { Vec3::ZERO };
                flag[j] = vc[j] & !disc & !(all4 & good);
            }
            for (j, &f) in flag.iter().enumerate() {
                if f {
                    general.push(row + ua + j);
                }
            }
        }
        for &i in general.iter() {
            let (u, v) = (i % wu, i / wu);
            if let Some(nrm) = height_map_normal(points, valid, i, u, v, wu, hu, jump) {
                normals[i] = nrm;
                keep[i] = true;
            }
        }
        if !keep[..].iter().any(|&b| b) {
            return Err(SurfelError::NoPointsLeft {
                stage: "normal estimation",
            });
        }

        // 5. Erosion of the validity mask, inside the region (its margin
        // holds no kept pixel, so the region's edges act like the image's).
        erode_region(
            &mut scratch.keep,
            &mut scratch.counts,
            &mut scratch.rows,
            wu,
            roi,
            config.erosion_radius as usize,
        );

        // Radii (eq. 4.8, as `surfel_radius`), colours and the final mask;
        // every slot of the region is written.
        let colour = frame.colour.as_raw();
        let scale = std::f32::consts::SQRT_2 * (k.fx * k.fy).sqrt();
        let floor = config.radius_cos_floor;
        let mut valid_count = 0;
        for v in roi.v0..roi.v1 {
            // Row slices of one length, every slot written with selects.
            let (a, b) = (v * wu + roi.u0, v * wu + roi.u1);
            let keep = &scratch.keep[a..b];
            let rgb = &colour[3 * a..3 * b];
            let points = &mut self.points[a..b];
            let normals = &mut self.normals[a..b];
            let radii = &mut self.radii[a..b];
            let colours = &mut self.colours[a..b];
            let valid = &mut self.valid[a..b];
            for j in 0..keep.len() {
                let r = points[j].z / (scale * normals[j].z.abs().max(floor));
                let ok = keep[j] & r.is_finite() & (r > 0.0);
                valid[j] = ok;
                valid_count += usize::from(ok);
                radii[j] = if ok { r } else { 0.0 };
                colours[j] = if ok {
                    [rgb[3 * j], rgb[3 * j + 1], rgb[3 * j + 2]]
                } else {
                    [0; 3]
                };
                points[j] = if ok { points[j] } else { Vec3::ZERO };
                normals[j] = if ok { normals[j] } else { Vec3::ZERO };
            }
        }
        if valid_count == 0 {
            return Err(SurfelError::NoPointsLeft { stage: "erosion" });
        }
        smooth_colours(
            &mut self.colours,
            &self.valid,
            wu,
            roi,
            config.colour_smoothing as usize,
            &mut scratch.smooth_row,
            &mut scratch.smooth_ring,
        );
        self.valid_count = valid_count;
        Ok(())
    }

    /// Intrinsics of the camera whose pixel grid the cloud keeps.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Width of the grid, pixels.
    pub fn width(&self) -> u32 {
        self.intrinsics.width
    }

    /// Height of the grid, pixels.
    pub fn height(&self) -> u32 {
        self.intrinsics.height
    }

    /// Slot index of pixel `(u, v)`, or `None` outside the grid.
    #[inline]
    pub fn index(&self, u: u32, v: u32) -> Option<usize> {
        (u < self.width() && v < self.height())
            .then(|| v as usize * self.width() as usize + u as usize)
    }

    /// Pixel `(u, v)` of slot `index`.
    #[inline]
    pub fn pixel(&self, index: usize) -> (u32, u32) {
        let w = self.width() as usize;
        ((index % w) as u32, (index / w) as u32)
    }

    /// Points in the camera frame, metres (zero where invalid).
    pub fn points(&self) -> &[Vec3] {
        &self.points
    }

    /// Unit normals in the camera frame, facing the camera (zero where
    /// invalid).
    pub fn normals(&self) -> &[Vec3] {
        &self.normals
    }

    /// RGB colour of each point, 0–255 per channel, smoothed as described
    /// under "Colours" in the type docs (zero where invalid).
    pub fn colours(&self) -> &[[u8; 3]] {
        &self.colours
    }

    /// Surfel radius each point suggests (eq. 4.8), metres.
    pub fn radii(&self) -> &[f32] {
        &self.radii
    }

    /// Validity mask.
    pub fn valid(&self) -> &[bool] {
        &self.valid
    }

    /// Number of valid points.
    pub fn valid_count(&self) -> usize {
        self.valid_count
    }

    /// The four pixel slots around the projection of `p` (camera frame,
    /// metres) and their bilinear weights, for interpolating the cloud at
    /// a sub-pixel position; `None` if `p` is not in front of the camera,
    /// projects outside the image's pixel centres, or one of the four is
    /// invalid.
    ///
    /// The slots are `(u0, v0)`, `(u0 + 1, v0)`, `(u0, v0 + 1)`,
    /// `(u0 + 1, v0 + 1)` with `(u0, v0)` the pixel centre at or left of
    /// and above the projection (pixel centres are at integers); the
    /// weights sum to 1, and `weights[1] + weights[3]` and
    /// `weights[2] + weights[3]` are the fractional offsets along u and v.
    #[inline]
    pub fn bilinear_cell(&self, p: Vec3) -> Option<([usize; 4], [f32; 4])> {
        let px = self.intrinsics.project(p)?;
        let (w, h) = (self.width() as usize, self.height() as usize);
        if !(px.x >= 0.0 && px.y >= 0.0 && px.x < w as f32 && px.y < h as f32) {
            return None;
        }
        // Truncation is the floor here (non-negative), and a conversion
        // instruction where `f32::floor` is a libm call on baseline x86-64.
        let (x0, y0) = ((px.x as u32) as f32, (px.y as u32) as f32);
        if !(x0 + 1.0 < w as f32 && y0 + 1.0 < h as f32) {
            return None;
        }
        let q00 = y0 as usize * w + x0 as usize;
        let cell = [q00, q00 + 1, q00 + w, q00 + w + 1];
        if !cell.iter().all(|&c| self.valid[c]) {
            return None;
        }
        let (ax, ay) = (px.x - x0, px.y - y0);
        Some((
            cell,
            [
                (1.0 - ax) * (1.0 - ay),
                ax * (1.0 - ay),
                (1.0 - ax) * ay,
                ax * ay,
            ],
        ))
    }

    /// Slot indices of the valid points, in pixel order.
    pub fn valid_indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.valid
            .iter()
            .enumerate()
            .filter_map(|(i, &ok)| ok.then_some(i))
    }
}

/// Morphological erosion of a binary mask (row-major, `width x height`) with
/// a square `(2r + 1) x (2r + 1)` structuring element: a pixel stays set only
/// if every pixel of its window that lies inside the image is set (the image
/// border itself does not erode).
///
/// Written here rather than taken from `imageproc::morphology::erode`
/// because that works on `u8` images (a conversion each way) and would add
/// imageproc's dependency tree (nalgebra, rand, num) to this crate for one
/// function. A square element is separable, so the erosion is a horizontal
/// then a vertical 1D min-filter; each pass counts unset pixels with a
/// prefix sum, so the cost is O(width · height) for any `r`.
pub fn erode_mask(mask: &[bool], width: usize, height: usize, r: usize) -> Vec<bool> {
    debug_assert_eq!(mask.len(), width * height);
    if r == 0 {
        return mask.to_vec();
    }
    let pass =
        |src: &[bool], dst: &mut [bool], len: usize, count: usize, stride: usize, step: usize| {
            // `count` lines of `len` pixels; line l starts at l * stride and
            // advances by `step`.
            let mut prefix = vec![0u32; len + 1];
            for l in 0..count {
                let base = l * stride;
                for x in 0..len {
                    prefix[x + 1] = prefix[x] + u32::from(!src[base + x * step]);
                }
                for x in 0..len {
                    let lo = x.saturating_sub(r);
                    let hi = (x + r + 1).min(len);
                    dst[base + x * step] = prefix[hi] == prefix[lo];
                }
            }
        };
    let mut rows = vec![false; mask.len()];
    pass(mask, &mut rows, width, height, width, 1);
    let mut out = vec![false; mask.len()];
    pass(&rows, &mut out, height, width, 1, width);
    out
}

/// The far end of the run of depths connected to the nearest one: `depths`
/// sorted, followed from the smallest while consecutive values differ by
/// less than `max_gap` (metres); `None` for no depths. What
/// [`OrientedBox::from_image_box_connected`] uses to find how deep an
/// object in front of its background reaches.
///
/// ```
/// // A hand from 0.60 to 0.66 m, the wall at 1.9 m.
/// let end = amb_surfel::connected_depth_end(vec![1.9, 0.60, 0.62, 0.64, 0.66, 1.9], 0.03);
/// assert_eq!(end, Some(0.66));
/// assert_eq!(amb_surfel::connected_depth_end(vec![], 0.03), None);
/// ```
pub fn connected_depth_end(mut depths: Vec<f32>, max_gap: f32) -> Option<f32> {
    depths.sort_by(f32::total_cmp);
    let mut end = *depths.first()?;
    for &d in &depths[1..] {
        if d - end >= max_gap {
            break;
        }
        end = d;
    }
    Some(end)
}
