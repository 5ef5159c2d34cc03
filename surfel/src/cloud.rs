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
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CloudConfig {
    /// Radius of the square structuring element of the erosion of the
    /// validity mask, pixels (a `(2r + 1) x (2r + 1)` window; 0 disables
    /// erosion). Default 2 px.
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
}

impl Default for CloudConfig {
    fn default() -> Self {
        Self {
            erosion_radius: 2,
            depth_jump: 0.02,
            radius_cos_floor: 0.25,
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
#[derive(Clone, Debug, PartialEq)]
pub struct OrganisedCloud {
    intrinsics: Intrinsics,
    points: Vec<Vec3>,
    normals: Vec<Vec3>,
    colours: Vec<[u8; 3]>,
    radii: Vec<f32>,
    valid: Vec<bool>,
    valid_count: usize,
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
        if let Some(i) = z.iter().position(|d| d.is_nan()) {
            return Err(SurfelError::NanDepth {
                u: (i % w as usize) as u32,
                v: (i / w as usize) as u32,
            });
        }
        let (wu, hu) = (w as usize, h as usize);
        let n = wu * hu;

        // 1. Back-projection.
        let mut points = vec![Vec3::ZERO; n];
        let mut valid = vec![false; n];
        let mut any_depth = false;
        for v in 0..hu {
            for u in 0..wu {
                let i = v * wu + u;
                let d = z[i];
                if !is_valid_depth(d) {
                    continue;
                }
                any_depth = true;
                let p = k.unproject(Vec2::new(u as f32, v as f32), d);
                if p.is_finite() {
                    points[i] = p;
                    valid[i] = true;
                }
            }
        }
        if !any_depth {
            return Err(SurfelError::NoValidDepth {
                width: w,
                height: h,
            });
        }
        if !valid.iter().any(|&b| b) {
            return Err(SurfelError::NoPointsLeft {
                stage: "back-projection",
            });
        }

        // 2. Box filter.
        if let Some(b) = crop {
            for (ok, p) in valid.iter_mut().zip(&points) {
                *ok = *ok && b.contains(*p);
            }
            if !valid.iter().any(|&b| b) {
                return Err(SurfelError::NoPointsLeft {
                    stage: "box filter",
                });
            }
        }

        // 3 + 4. Discontinuities and height-map normals.
        let jump = config.depth_jump;
        let usable = |i: usize, j: usize| valid[j] && (points[j].z - points[i].z).abs() <= jump;
        let mut normals = vec![Vec3::ZERO; n];
        let mut keep = vec![false; n];
        for v in 0..hu {
            for u in 0..wu {
                let i = v * wu + u;
                if !valid[i] {
                    continue;
                }
                let p = points[i];
                // Neighbours right, down, left, up (None when unusable).
                let nb = [
                    (u + 1 < wu).then(|| i + 1),
                    (v + 1 < hu).then(|| i + wu),
                    (u > 0).then(|| i - 1),
                    (v > 0).then(|| i - wu),
                ];
                let mut edges = [None; 4];
                let mut discontinuity = false;
                for (e, j) in edges.iter_mut().zip(nb) {
                    if let Some(j) = j {
                        if usable(i, j) {
                            *e = Some(points[j] - p);
                        } else if valid[j] {
                            discontinuity = true;
                        }
                    }
                }
                if discontinuity {
                    continue;
                }
                // Triangles (right, down), (down, left), (left, up), (up, right):
                // each cross product points away from the camera for a surface
                // facing it, with length twice the triangle's area.
                let mut sum = Vec3::ZERO;
                for t in 0..4 {
                    if let (Some(a), Some(b)) = (edges[t], edges[(t + 1) % 4]) {
                        sum += a.cross(b);
                    }
                }
                let Some(mut normal) = (-sum).try_normalize() else {
                    continue;
                };
                if normal.dot(p) > 0.0 {
                    normal = -normal;
                }
                normals[i] = normal;
                keep[i] = true;
            }
        }
        if !keep.iter().any(|&b| b) {
            return Err(SurfelError::NoPointsLeft {
                stage: "normal estimation",
            });
        }

        // 5. Erosion of the validity mask.
        let keep = erode_mask(&keep, wu, hu, config.erosion_radius as usize);

        let mut colours = vec![[0u8; 3]; n];
        let mut radii = vec![0.0f32; n];
        let mut valid_count = 0;
        for i in 0..n {
            if keep[i] {
                let r = surfel_radius(points[i].z, normals[i], &k, config.radius_cos_floor);
                if r.is_finite() && r > 0.0 {
                    let px = frame.colour.get_pixel((i % wu) as u32, (i / wu) as u32);
                    colours[i] = px.0;
                    radii[i] = r;
                    valid_count += 1;
                    continue;
                }
            }
            points[i] = Vec3::ZERO;
            normals[i] = Vec3::ZERO;
            valid[i] = false;
        }
        if valid_count == 0 {
            return Err(SurfelError::NoPointsLeft { stage: "erosion" });
        }
        Ok(Self {
            intrinsics: k,
            points,
            normals,
            colours,
            radii,
            valid,
            valid_count,
        })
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

    /// RGB colour of each point.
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
