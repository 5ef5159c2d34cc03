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
    let w = cloud.width() as usize;
    let mut owner = vec![None; w * cloud.height() as usize];
    let a = &associator;
    for (row, keys) in a.keys.chunks_exact(a.rw.max(1)).enumerate() {
        let base = (a.v0 + row) * w + a.u0;
        for (x, &key) in keys.iter().enumerate() {
            if key != EMPTY {
                owner[base + x] = Some(key as u32);
            }
        }
    }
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
/// Surfels projected together in pass 1 of [`Associator::associate`].
const LANES: usize = 8;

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
        // Per-lane visible counts and pixel bounds, reduced after the loop.
        let mut seen = [0.0f32; LANES];
        let (mut lo_u, mut lo_v) = ([f32::INFINITY; LANES], [f32::INFINITY; LANES]);
        let (mut hi_u, mut hi_v) = ([0.0f32; LANES], [0.0f32; LANES]);
        // Pass 1: place, cull, project (sequential in the model's arrays).
        // The facing test n̂_c · 𝐯_c = (R n̂) · (R 𝐯 + 𝐭) = n̂ · (𝐯 + Rᵀ𝐭) needs
        // no rotated normal: with 𝐜 = Rᵀ𝐭 (the camera centre is −𝐜 in the
        // model frame) it is n̂ · (𝐯 + 𝐜) < 0.
        let c = camera_from_model.matrix3.transpose() * camera_from_model.translation;
        let c = Vec3::from(c);
        // Eight surfels at a time in fixed-size lanes, every test evaluated
        // and combined without branches: the compiler turns each lane loop
        // into vector instructions (AVX2 where available).
        let r = camera_from_model.matrix3;
        let t = camera_from_model.translation;
        let (u_top, v_top) = ((w - 1) as f32, (h - 1) as f32);
        let chunks = model
            .positions()
            .chunks(LANES)
            .zip(model.normals().chunks(LANES))
            .zip(
                self.pixel_of
                    .chunks_mut(LANES)
                    .zip(self.depth.chunks_mut(LANES)),
            );
        for ((pc, nc), (pix_out, depth_out)) in chunks {
            let mut p = [[0.0f32; LANES]; 3];
            let mut n = [[0.0f32; LANES]; 3];
            for (j, (q, m)) in pc.iter().zip(nc).enumerate() {
                (p[0][j], p[1][j], p[2][j]) = (q.x, q.y, q.z);
                (n[0][j], n[1][j], n[2][j]) = (m.x, m.y, m.z);
            }
            let mut pix = [HIDDEN; LANES];
            let mut zs = [0.0f32; LANES];
            for j in 0..LANES {
                let facing = n[0][j] * (p[0][j] + c.x)
                    + n[1][j] * (p[1][j] + c.y)
                    + n[2][j] * (p[2][j] + c.z)
                    < 0.0;
                let xc = r.x_axis.x * p[0][j] + r.y_axis.x * p[1][j] + r.z_axis.x * p[2][j] + t.x;
                let yc = r.x_axis.y * p[0][j] + r.y_axis.y * p[1][j] + r.z_axis.y * p[2][j] + t.y;
                let zc = r.x_axis.z * p[0][j] + r.y_axis.z * p[1][j] + r.z_axis.z * p[2][j] + t.z;
                let inv_z = 1.0 / zc;
                let x = fx * xc * inv_z + cx;
                let y = fy * yc * inv_z + cy;
                let ok =
                    facing & (zc > 0.0) & (x >= -0.5) & (y >= -0.5) & (x < x_max) & (y < y_max);
                // Round half up: x + 0.5 >= 0 where ok; clamping keeps the
                // conversion in range elsewhere.
                let (xu, yv) = ((x + 0.5).clamp(0.0, u_top), (y + 0.5).clamp(0.0, v_top));
                let (u, v) = (xu as i32 as u32, yv as i32 as u32);
                pix[j] = if ok { (v << 16) | u } else { HIDDEN };
                zs[j] = zc;
                seen[j] += if ok { 1.0 } else { 0.0 };
                // Bounds in f32 (vector min/max on every x86-64); the
                // truncation above is monotonic, so they truncate alike.
                lo_u[j] = lo_u[j].min(if ok { xu } else { f32::INFINITY });
                lo_v[j] = lo_v[j].min(if ok { yv } else { f32::INFINITY });
                hi_u[j] = hi_u[j].max(if ok { xu } else { 0.0 });
                hi_v[j] = hi_v[j].max(if ok { yv } else { 0.0 });
            }
            let len = pix_out.len();
            pix_out.copy_from_slice(&pix[..len]);
            depth_out.copy_from_slice(&zs[..len]);
        }
        // Counts below 2^24 per lane are exact in f32.
        let visible = seen.iter().map(|&s| s as usize).sum::<usize>();
        let fold_min = |a: [f32; LANES]| a.iter().copied().fold(f32::INFINITY, f32::min) as usize;
        let fold_max = |a: [f32; LANES]| a.iter().copied().fold(0.0, f32::max) as usize;
        let (u_lo, v_lo) = (fold_min(lo_u), fold_min(lo_v));
        let (u_hi, v_hi) = (fold_max(hi_u), fold_max(hi_v));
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
        // Pass 3: each z-buffer winner meets the point at its pixel,
        // scanning the rectangle in memory order, then sorted by surfel.
        let valid = cloud.valid();
        for (row, keys) in self.keys.chunks_exact(self.rw).enumerate() {
            let base = (self.v0 + row) * w + self.u0;
            for (x, &key) in keys.iter().enumerate() {
                let point = base + x;
                if key != EMPTY && valid[point] {
                    matches.push(Match {
                        surfel: key as u32 as usize,
                        point,
                    });
                }
            }
        }
        matches.sort_unstable_by_key(|m| m.surfel);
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
