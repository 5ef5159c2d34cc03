//! Projective association of surfels with the points of an organised cloud
//! (thesis 4.2.3.1, after Rusinkiewicz & Levoy 2001, "Efficient variants of
//! the ICP algorithm", doi:10.1109/IM.2001.924423).

use glam::{Affine3A, Vec3};

use crate::surfel::check_pose;
use crate::{OrganisedCloud, SurfelError, SurfelModel};

/// One surfel–point match.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Match {
    /// Index of the surfel in the model.
    pub surfel: usize,
    /// Slot index of the point in the organised cloud (`v * width + u`).
    pub point: usize,
}

/// Result of [`associate`], with diagnostics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Association {
    /// Matches, in increasing surfel order; each surfel and each point
    /// appears at most once.
    pub matches: Vec<Match>,
    /// Surfels that face the camera and project inside the image.
    pub visible: usize,
    /// Per pixel (row-major), the surfel that won the z-buffer, or `None`.
    pub owner: Vec<Option<u32>>,
}

impl Association {
    /// Whether cloud slot `point` is covered by a visible surfel (matched
    /// or not).
    pub fn is_covered(&self, point: usize) -> bool {
        self.owner.get(point).is_some_and(|o| o.is_some())
    }
}

/// Projective association, O(M) in the number of surfels (plus clearing a
/// width·height z-buffer): a convenience wrapper that allocates an
/// [`Associator`] and returns the per-pixel owners too. Repeated callers
/// (ICP iterations, a tracker) should keep an [`Associator`] instead, which
/// reuses its buffers and clears only the pixels it wrote.
///
/// Each surfel is placed in the camera frame with `camera_from_model`;
/// it is visible if its normal faces the camera along its view ray
/// (`n̂_c · 𝐯_c < 0`: the ray, not the optical axis, decides, which is
/// exact for a pinhole camera) and it projects inside the image. Its
/// pixel is the nearest pixel centre. A z-buffer keeps, per pixel, the
/// visible surfel with the smallest depth (ties to the lower index); the
/// winner is matched to the cloud point of that pixel when that point is
/// valid.
///
/// # Errors
/// [`SurfelError::InvalidPose`] if `camera_from_model` is not finite.
pub fn associate(
    model: &SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
) -> Result<Association, SurfelError> {
    let mut associator = Associator::new();
    let mut matches = Vec::new();
    let visible = associator.associate(model, cloud, camera_from_model, &mut matches)?;
    let n = cloud.width() as usize * cloud.height() as usize;
    let owner = (0..n).map(|pix| associator.owner(pix)).collect();
    Ok(Association {
        matches,
        visible,
        owner,
    })
}

/// Reusable buffers for projective association (see [`associate`] for the
/// method). The z-buffer covers only the bounding rectangle of the pixels
/// the visible surfels project to (a hand-sized object at 0.7 m covers a
/// few percent of a 640x480 image), so it stays in cache; each entry packs
/// the nearest surfel's depth and index in one `u64`. After
/// [`Associator::associate`], the z-buffer stays readable through
/// [`Associator::owner`] until the next call.
///
/// Cost per call: O(M) for M surfels plus the rectangle's area, with no
/// allocation once the buffers have grown.
///
/// ```
/// # use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
/// use amb_surfel::{Associator, CloudConfig, OrganisedCloud, SurfelModel};
/// use glam::Affine3A;
/// # let k = Intrinsics { width: 64, height: 48, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 };
/// # let frame = RgbdFrame { depth: DepthImage::from_vec(64, 48, vec![1.0; 64 * 48])?,
/// #     colour: RgbImage::new(64, 48), intrinsics: k, timestamp: 0.0, sequence: 0 };
/// let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None)?;
/// let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY)?;
/// let mut associator = Associator::new();
/// let mut matches = Vec::new();
/// let visible = associator.associate(&model, &cloud, Affine3A::IDENTITY, &mut matches)?;
/// assert_eq!((visible, matches.len()), (model.len(), model.len()));
/// // Each surfel owns the pixel it came from.
/// assert_eq!(associator.owner(matches[0].point), Some(matches[0].surfel as u32));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug, Default)]
pub struct Associator {
    /// Z-buffer over the rectangle `[u0, u0 + rw) x [v0, v0 + rh)`, row-major:
    /// `(depth.to_bits() << 32) | surfel`, `u64::MAX` if empty. Depths are
    /// positive, so their bit patterns order like the values and the
    /// minimum key is the nearest surfel (ties to the lower index).
    keys: Vec<u64>,
    u0: usize,
    v0: usize,
    rw: usize,
    rh: usize,
    /// Image width of the last call, pixels.
    width: usize,
    /// Per surfel: `(v << 16) | u` of its pixel, or `u32::MAX` if not
    /// visible.
    pixel_of: Vec<u32>,
    /// Per surfel: its depth, metres (where visible).
    depth: Vec<f32>,
}

/// Empty z-buffer entry.
const EMPTY: u64 = u64::MAX;
/// Not-visible marker in [`Associator::pixel_of`].
const HIDDEN: u32 = u32::MAX;

impl Associator {
    /// Empty buffers; they grow on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Projective association of `model`, placed with `camera_from_model`,
    /// with `cloud` (the method of [`associate`]). Clears `matches` and
    /// fills it with the matches in increasing surfel order; returns the
    /// number of visible surfels.
    ///
    /// # Errors
    /// [`SurfelError::InvalidPose`] if `camera_from_model` is not finite,
    /// [`SurfelError::InvalidConfig`] for an image wider or taller than
    /// 65 535 pixels.
    pub fn associate(
        &mut self,
        model: &SurfelModel,
        cloud: &OrganisedCloud,
        camera_from_model: Affine3A,
        matches: &mut Vec<Match>,
    ) -> Result<usize, SurfelError> {
        check_pose(camera_from_model, "camera_from_model")?;
        matches.clear();
        let k = cloud.intrinsics();
        let (w, h) = (k.width as usize, k.height as usize);
        if w > 0xFFFF || h > 0xFFFF {
            return Err(SurfelError::InvalidConfig {
                parameter: "intrinsics",
                value: w.max(h) as f64,
                reason: "association supports images up to 65535 pixels wide and high",
            });
        }
        self.width = w;
        let m = model.len();
        self.pixel_of.clear();
        self.pixel_of.resize(m, HIDDEN);
        self.depth.clear();
        self.depth.resize(m, 0.0);
        let (fx, fy, cx, cy) = (k.fx, k.fy, k.cx, k.cy);
        // Pixel centres are at integers: u = round(x) is inside the image
        // when -0.5 <= x < w - 0.5.
        let (x_max, y_max) = (w as f32 - 0.5, h as f32 - 0.5);
        let (mut u_lo, mut u_hi, mut v_lo, mut v_hi) = (usize::MAX, 0, usize::MAX, 0);
        let mut visible = 0;
        // Pass 1: place, cull, project (sequential in the model's arrays).
        // The facing test n̂_c · 𝐯_c = (R n̂) · (R 𝐯 + 𝐭) = n̂ · (𝐯 + Rᵀ𝐭) needs
        // no rotated normal: with 𝐜 = Rᵀ𝐭 (the camera centre is −𝐜 in the
        // model frame) it is n̂ · (𝐯 + 𝐜) < 0.
        let c = camera_from_model.matrix3.transpose() * camera_from_model.translation;
        let c = Vec3::from(c);
        let surfels = model.positions().iter().zip(model.normals());
        let out = self.pixel_of.iter_mut().zip(self.depth.iter_mut());
        for ((&p, &n), (pixel, depth)) in surfels.zip(out) {
            if !(n.dot(p + c) < 0.0) {
                continue;
            }
            let p_c = camera_from_model.transform_point3(p);
            if !(p_c.z > 0.0) {
                continue;
            }
            let inv_z = 1.0 / p_c.z;
            let x = fx * p_c.x * inv_z + cx;
            let y = fy * p_c.y * inv_z + cy;
            if !(x >= -0.5 && y >= -0.5 && x < x_max && y < y_max) {
                continue;
            }
            // x + 0.5 >= 0, so truncation is floor: round half up.
            let (u, v) = ((x + 0.5) as usize, (y + 0.5) as usize);
            if u >= w || v >= h {
                continue;
            }
            visible += 1;
            *pixel = ((v as u32) << 16) | u as u32;
            *depth = p_c.z;
            u_lo = u_lo.min(u);
            u_hi = u_hi.max(u);
            v_lo = v_lo.min(v);
            v_hi = v_hi.max(v);
        }
        // Pass 2: z-buffer over the bounding rectangle.
        if visible == 0 {
            (self.u0, self.v0, self.rw, self.rh) = (0, 0, 0, 0);
            self.keys.clear();
            return Ok(0);
        }
        (self.u0, self.v0) = (u_lo, v_lo);
        (self.rw, self.rh) = (u_hi - u_lo + 1, v_hi - v_lo + 1);
        self.keys.clear();
        self.keys.resize(self.rw * self.rh, EMPTY);
        for (i, (&pix, &z)) in self.pixel_of.iter().zip(&self.depth).enumerate() {
            if pix == HIDDEN {
                continue;
            }
            let slot = &mut self.keys[local(pix, self.u0, self.v0, self.rw)];
            let key = (u64::from(z.to_bits()) << 32) | i as u64;
            *slot = (*slot).min(key);
        }
        // Pass 3: each z-buffer winner meets the point at its pixel.
        let valid = cloud.valid();
        for (i, &pix) in self.pixel_of.iter().enumerate() {
            if pix == HIDDEN || self.keys[local(pix, self.u0, self.v0, self.rw)] as u32 != i as u32
            {
                continue;
            }
            let point = (pix >> 16) as usize * w + (pix & 0xFFFF) as usize;
            if valid[point] {
                matches.push(Match { surfel: i, point });
            }
        }
        Ok(visible)
    }

    /// The surfel that won pixel `pixel` (row-major slot index) in the last
    /// call, or `None` if no visible surfel projects there (or `pixel` is
    /// outside the image).
    #[inline]
    pub fn owner(&self, pixel: usize) -> Option<u32> {
        if self.width == 0 {
            return None;
        }
        let (u, v) = (pixel % self.width, pixel / self.width);
        if u < self.u0 || v < self.v0 || u >= self.u0 + self.rw || v >= self.v0 + self.rh {
            return None;
        }
        match self.keys[(v - self.v0) * self.rw + (u - self.u0)] {
            EMPTY => None,
            key => Some(key as u32),
        }
    }

    /// Whether a visible surfel covered pixel `pixel` in the last call.
    #[inline]
    pub fn is_covered(&self, pixel: usize) -> bool {
        self.owner(pixel).is_some()
    }
}

/// Index in the rectangle's z-buffer of a packed `(v << 16) | u` pixel.
#[inline(always)]
fn local(pix: u32, u0: usize, v0: usize, rw: usize) -> usize {
    ((pix >> 16) as usize - v0) * rw + ((pix & 0xFFFF) as usize - u0)
}

/// Brute-force reference: for each surfel facing the camera (same test as
/// [`associate`]), the valid cloud point nearest to it in 3D, O(N·M).
/// For tests and benchmarks of [`associate`].
pub fn nearest_neighbours(
    model: &SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
) -> Result<Vec<Match>, SurfelError> {
    check_pose(camera_from_model, "camera_from_model")?;
    let valid: Vec<usize> = cloud.valid_indices().collect();
    let mut out = Vec::new();
    for (i, (&p, &n)) in model.positions().iter().zip(model.normals()).enumerate() {
        let p_c = camera_from_model.transform_point3(p);
        let n_c = camera_from_model.transform_vector3(n);
        if !(n_c.dot(p_c) < 0.0) {
            continue;
        }
        let best = valid.iter().copied().min_by(|&a, &b| {
            let da = cloud.points()[a].distance_squared(p_c);
            let db = cloud.points()[b].distance_squared(p_c);
            da.total_cmp(&db)
        });
        if let Some(point) = best {
            out.push(Match { surfel: i, point });
        }
    }
    Ok(out)
}

/// The view-ray direction (unit, camera frame) through a point, for signed
/// distances along the ray.
#[inline]
pub(crate) fn ray_direction(point_in_camera: Vec3) -> Vec3 {
    point_in_camera.try_normalize().unwrap_or(Vec3::Z)
}
