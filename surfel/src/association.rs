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
const LANES: usize = 4;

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
        self.run(model, Surfels::All, cloud, camera_from_model, matches)
    }

    /// [`Associator::associate`] of the surfels `subset` (indices into
    /// `model`, strictly increasing) only; the matches name surfels by
    /// their index in `model`, in increasing order. With the indices of
    /// a [`FacingSet`] that [covers](FacingSet::covers) the pose, the
    /// matches are exactly those of [`Associator::associate`] on the whole
    /// model, for the cost of the subset (the surfels left out cannot face
    /// the camera); with every `k`-th of them, those of
    /// [`SurfelModel::every_nth`] without copying the model.
    ///
    /// # Errors
    /// As [`Associator::associate`], and [`SurfelError::InvalidConfig`] if
    /// an index is out of range for `model` or the indices do not
    /// increase.
    pub fn associate_subset(
        &mut self,
        model: &SurfelModel,
        subset: &[u32],
        cloud: &OrganisedCloud,
        camera_from_model: Affine3A,
        matches: &mut Vec<Match>,
    ) -> Result<usize, SurfelError> {
        if let Some(&bad) = subset.iter().find(|&&i| i as usize >= model.len()) {
            return Err(SurfelError::InvalidConfig {
                parameter: "subset",
                value: f64::from(bad),
                reason: "surfel indices must be below the model's length",
            });
        }
        if let Some(pair) = subset.windows(2).find(|pair| pair[0] >= pair[1]) {
            return Err(SurfelError::InvalidConfig {
                parameter: "subset",
                value: f64::from(pair[1]),
                reason: "surfel indices must be strictly increasing",
            });
        }
        self.run(
            model,
            Surfels::Subset(subset),
            cloud,
            camera_from_model,
            matches,
        )
    }

    /// [`Associator::associate`] of the surfels of `facing` only, from
    /// its packed copy of their positions and normals: exactly the matches
    /// of [`Associator::associate`] on the whole model (or on
    /// [`SurfelModel::every_nth`] for a set thinned by
    /// [`FacingSet::every_nth`]), with surfels named by their index in
    /// `model`, but in pixel order (row-major, as the z-buffer is scanned)
    /// instead of surfel order. The fast path for ICP, where the order
    /// does not matter: it saves the gather of
    /// [`Associator::associate_subset`] on [`FacingSet::indices`] and the
    /// ordering of the matches.
    ///
    /// # Errors
    /// As [`Associator::associate`], and [`SurfelError::InvalidPose`] if
    /// `facing` does not [cover](FacingSet::covers) the pose (rebuild it).
    pub fn associate_facing(
        &mut self,
        model: &SurfelModel,
        facing: &FacingSet,
        cloud: &OrganisedCloud,
        camera_from_model: Affine3A,
        matches: &mut Vec<Match>,
    ) -> Result<usize, SurfelError> {
        check_pose(camera_from_model, "camera_from_model")?;
        if !facing.covers(model, camera_from_model) {
            return Err(SurfelError::InvalidPose {
                name: "camera_from_model",
                reason: "outside the facing set's margin, or the set is for another model: rebuild it",
            });
        }
        self.run(
            model,
            Surfels::Packed(&facing.packed),
            cloud,
            camera_from_model,
            matches,
        )
    }

    fn run(
        &mut self,
        model: &SurfelModel,
        surfels: Surfels<'_>,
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
        let m = match surfels {
            Surfels::All => model.len(),
            Surfels::Subset(subset) => subset.len(),
            Surfels::Packed(packed) => packed.indices.len(),
        };
        // Pass 1 writes every entry: no clearing.
        self.pixel_of.truncate(m);
        self.pixel_of.resize(m, HIDDEN);
        self.depth.truncate(m);
        self.depth.resize(m, 0.0);
        let mut projector = Projector::new(camera_from_model, k);
        // Pass 1: place, cull, project (sequential in the model's arrays,
        // or gathered through the subset's indices), in full chunks of
        // `LANES` with fixed-size copies (a variable-length copy per chunk
        // is a `memcpy` call) and a zero-padded tail (a zero normal never
        // faces the camera).
        let (positions, normals) = (model.positions(), model.normals());
        let mut pix_chunks = self.pixel_of.chunks_exact_mut(LANES);
        let mut depth_chunks = self.depth.chunks_exact_mut(LANES);
        let mut tail = [(Vec3::ZERO, Vec3::ZERO); LANES];
        match surfels {
            Surfels::All => {
                let mut p_chunks = positions.chunks_exact(LANES);
                let mut n_chunks = normals.chunks_exact(LANES);
                let outputs = (&mut pix_chunks).zip(&mut depth_chunks);
                for ((pc, nc), (pix_out, depth_out)) in
                    (&mut p_chunks).zip(&mut n_chunks).zip(outputs)
                {
                    let (p, n) = transpose(|j| (pc[j], nc[j]));
                    let (pix, zs) = projector.lanes(&p, &n);
                    pix_out.copy_from_slice(&pix);
                    depth_out.copy_from_slice(&zs);
                }
                let rest = p_chunks.remainder().iter().zip(n_chunks.remainder());
                for (t, (&p, &n)) in tail.iter_mut().zip(rest) {
                    *t = (p, n);
                }
            }
            Surfels::Subset(subset) => {
                let mut i_chunks = subset.chunks_exact(LANES);
                let outputs = (&mut pix_chunks).zip(&mut depth_chunks);
                for (ic, (pix_out, depth_out)) in (&mut i_chunks).zip(outputs) {
                    let (p, n) = transpose(|j| {
                        let i = ic[j] as usize;
                        (positions[i], normals[i])
                    });
                    let (pix, zs) = projector.lanes(&p, &n);
                    pix_out.copy_from_slice(&pix);
                    depth_out.copy_from_slice(&zs);
                }
                for (t, &i) in tail.iter_mut().zip(i_chunks.remainder()) {
                    *t = (positions[i as usize], normals[i as usize]);
                }
            }
            Surfels::Packed(packed) => {
                let full = m / LANES * LANES;
                let outputs = (&mut pix_chunks).zip(&mut depth_chunks);
                for (k, (pix_out, depth_out)) in outputs.enumerate() {
                    let at = k * LANES;
                    let lanes = |a: &Vec<f32>| -> [f32; LANES] {
                        a[at..at + LANES].try_into().unwrap_or([0.0; LANES])
                    };
                    let p = [
                        lanes(&packed.p[0]),
                        lanes(&packed.p[1]),
                        lanes(&packed.p[2]),
                    ];
                    let n = [
                        lanes(&packed.n[0]),
                        lanes(&packed.n[1]),
                        lanes(&packed.n[2]),
                    ];
                    let (pix, zs) = projector.lanes(&p, &n);
                    pix_out.copy_from_slice(&pix);
                    depth_out.copy_from_slice(&zs);
                }
                for (j, t) in tail.iter_mut().enumerate().take(m - full) {
                    let at = full + j;
                    let (p, n) = (&packed.p, &packed.n);
                    *t = (
                        Vec3::new(p[0][at], p[1][at], p[2][at]),
                        Vec3::new(n[0][at], n[1][at], n[2][at]),
                    );
                }
            }
        }
        let (pix_rest, depth_rest) = (pix_chunks.into_remainder(), depth_chunks.into_remainder());
        if !pix_rest.is_empty() {
            let (p, n) = transpose(|j| tail[j]);
            let (pix, zs) = projector.lanes(&p, &n);
            let len = pix_rest.len();
            pix_rest.copy_from_slice(&pix[..len]);
            depth_rest.copy_from_slice(&zs[..len]);
        }
        let visible = projector.visible();
        // Pass 2: z-buffer over the bounding rectangle.
        if visible == 0 {
            (self.u0, self.v0, self.rw, self.rh) = (0, 0, 0, 0);
            self.keys.clear();
            return Ok(0);
        }
        let (u_lo, v_lo, u_hi, v_hi) = projector.bounds();
        (self.u0, self.v0) = (u_lo, v_lo);
        (self.rw, self.rh) = (u_hi - u_lo + 1, v_hi - v_lo + 1);
        self.keys.clear();
        self.keys.resize(self.rw * self.rh, EMPTY);
        let (u0, v0, rw) = (self.u0, self.v0, self.rw);
        let keys = &mut self.keys;
        let placed = self.pixel_of.iter().zip(&self.depth);
        match surfels.indices() {
            None => {
                for (i, (&pix, &z)) in placed.enumerate() {
                    if pix == HIDDEN {
                        continue;
                    }
                    let slot = &mut keys[local(pix, u0, v0, rw)];
                    *slot = (*slot).min((u64::from(z.to_bits()) << 32) | i as u64);
                }
            }
            Some(subset) => {
                for (&i, (&pix, &z)) in subset.iter().zip(placed) {
                    if pix == HIDDEN {
                        continue;
                    }
                    let slot = &mut keys[local(pix, u0, v0, rw)];
                    *slot = (*slot).min((u64::from(z.to_bits()) << 32) | u64::from(i));
                }
            }
        }
        let valid = cloud.valid();
        if let Surfels::Packed(_) = surfels {
            // Pass 3, pixel order: each z-buffer winner meets the point at
            // its pixel, scanning the rectangle in memory order.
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
            return Ok(visible);
        }
        // Pass 3, surfel order: each surfel that won its pixel meets the
        // point there (no sort needed, as a scan of the rectangle would).
        let keys = &self.keys;
        let mut meet = |surfel: u32, pix: u32| {
            if pix != HIDDEN && keys[local(pix, u0, v0, rw)] as u32 == surfel {
                let point = (pix >> 16) as usize * w + (pix & 0xFFFF) as usize;
                if valid[point] {
                    matches.push(Match {
                        surfel: surfel as usize,
                        point,
                    });
                }
            }
        };
        match surfels.indices() {
            None => {
                for (i, &pix) in self.pixel_of.iter().enumerate() {
                    meet(i as u32, pix);
                }
            }
            Some(subset) => {
                for (&i, &pix) in subset.iter().zip(&self.pixel_of) {
                    meet(i, pix);
                }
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

/// `𝐜 = Rᵀ𝐭` of `camera_from_model`: the camera centre is `−𝐜` in the
/// model frame, and a surfel at `𝐯` with normal `n̂` faces the camera when
/// `n̂ · (𝐯 + 𝐜) < 0` (see [`associate`]).
fn camera_centre_term(camera_from_model: Affine3A) -> Vec3 {
    Vec3::from(camera_from_model.matrix3.transpose() * camera_from_model.translation)
}

/// Slack added to a [`FacingSet`]'s margin, metres: more than the
/// rounding of the facing test in `f32` (about 1e-7 of the distance to the
/// camera), so that the set's test and pass 1's agree at its boundary.
const FACING_SLACK: f32 = 1e-5;

/// `LANES` positions and normals, from `fetch(j)` for lane `j`, as x, y, z
/// rows of lanes (the layout the lane loops vectorise over).
#[inline(always)]
fn transpose(fetch: impl Fn(usize) -> (Vec3, Vec3)) -> ([[f32; LANES]; 3], [[f32; LANES]; 3]) {
    let mut p = [[0.0f32; LANES]; 3];
    let mut n = [[0.0f32; LANES]; 3];
    for j in 0..LANES {
        let (q, m) = fetch(j);
        (p[0][j], p[1][j], p[2][j]) = (q.x, q.y, q.z);
        (n[0][j], n[1][j], n[2][j]) = (m.x, m.y, m.z);
    }
    (p, n)
}

/// Which surfels of a model pass 1 of [`Associator::run`] projects.
#[derive(Clone, Copy)]
enum Surfels<'a> {
    All,
    Subset(&'a [u32]),
    Packed(&'a Packed),
}

impl Surfels<'_> {
    /// The model indices of the projected surfels, `None` for all of them.
    fn indices(&self) -> Option<&[u32]> {
        match self {
            Surfels::All => None,
            Surfels::Subset(subset) => Some(subset),
            Surfels::Packed(packed) => Some(&packed.indices),
        }
    }
}

/// Copies of some surfels' positions and normals, one array per
/// coordinate (model frame), so that pass 1 of the association loads its
/// lanes directly instead of gathering and transposing `Vec3`s.
#[derive(Clone, Debug, Default)]
struct Packed {
    indices: Vec<u32>,
    /// x, y, z of the positions, metres.
    p: [Vec<f32>; 3],
    /// x, y, z of the normals.
    n: [Vec<f32>; 3],
}

impl Packed {
    fn clear(&mut self) {
        self.indices.clear();
        self.p.iter_mut().chain(&mut self.n).for_each(Vec::clear);
    }
}

/// Pass 1 of the association for [`LANES`] surfels at a time: place, cull,
/// project, with every test evaluated and combined without branches so
/// that the compiler turns each lane loop into vector instructions.
struct Projector {
    r: glam::Mat3A,
    t: glam::Vec3A,
    /// `Rᵀ𝐭`: the facing test `n̂_c · 𝐯_c = (R n̂) · (R 𝐯 + 𝐭) = n̂ · (𝐯 + Rᵀ𝐭)`
    /// needs no rotated normal (the camera centre is `−c` in the model
    /// frame): it is `n̂ · (𝐯 + 𝐜) < 0`.
    c: Vec3,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    /// Pixel centres are at integers: `u = round(x)` is inside the image
    /// when `-0.5 <= x < w - 0.5`.
    x_max: f32,
    y_max: f32,
    u_top: f32,
    v_top: f32,
    /// Per-lane visible counts and pixel bounds, reduced at the end.
    seen: [f32; LANES],
    lo_u: [f32; LANES],
    lo_v: [f32; LANES],
    hi_u: [f32; LANES],
    hi_v: [f32; LANES],
}

impl Projector {
    fn new(camera_from_model: Affine3A, k: &amb_hw::Intrinsics) -> Self {
        let (w, h) = (k.width as f32, k.height as f32);
        Self {
            r: camera_from_model.matrix3,
            t: camera_from_model.translation,
            c: camera_centre_term(camera_from_model),
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            x_max: w - 0.5,
            y_max: h - 0.5,
            u_top: w - 1.0,
            v_top: h - 1.0,
            seen: [0.0; LANES],
            lo_u: [f32::INFINITY; LANES],
            lo_v: [f32::INFINITY; LANES],
            hi_u: [0.0; LANES],
            hi_v: [0.0; LANES],
        }
    }

    /// Projects the surfels with positions `p` and normals `n` (x, y, z
    /// rows of lanes): their packed pixels ([`HIDDEN`] if not visible) and
    /// depths.
    #[inline(always)]
    fn lanes(
        &mut self,
        p: &[[f32; LANES]; 3],
        n: &[[f32; LANES]; 3],
    ) -> ([u32; LANES], [f32; LANES]) {
        let (r, t, c) = (self.r, self.t, self.c);
        let mut pix = [HIDDEN; LANES];
        let mut zs = [0.0f32; LANES];
        // The accumulators in locals: through `self` they are reloaded and
        // stored around every lane and the loop does not vectorise.
        let (mut seen, mut lo_u, mut lo_v) = (self.seen, self.lo_u, self.lo_v);
        let (mut hi_u, mut hi_v) = (self.hi_u, self.hi_v);
        for j in 0..LANES {
            let facing =
                n[0][j] * (p[0][j] + c.x) + n[1][j] * (p[1][j] + c.y) + n[2][j] * (p[2][j] + c.z)
                    < 0.0;
            let xc = r.x_axis.x * p[0][j] + r.y_axis.x * p[1][j] + r.z_axis.x * p[2][j] + t.x;
            let yc = r.x_axis.y * p[0][j] + r.y_axis.y * p[1][j] + r.z_axis.y * p[2][j] + t.y;
            let zc = r.x_axis.z * p[0][j] + r.y_axis.z * p[1][j] + r.z_axis.z * p[2][j] + t.z;
            let inv_z = 1.0 / zc;
            let x = self.fx * xc * inv_z + self.cx;
            let y = self.fy * yc * inv_z + self.cy;
            let ok = facing
                & (zc > 0.0)
                & (x >= -0.5)
                & (y >= -0.5)
                & (x < self.x_max)
                & (y < self.y_max);
            // Round half up: x + 0.5 >= 0 where ok; clamping keeps the
            // conversion in range elsewhere.
            let (xu, yv) = (clamp(x + 0.5, self.u_top), clamp(y + 0.5, self.v_top));
            let (u, v) = (floor_small(xu), floor_small(yv));
            pix[j] = if ok { (v << 16) | u } else { HIDDEN };
            zs[j] = zc;
            seen[j] += if ok { 1.0 } else { 0.0 };
            // Bounds in f32 (vector min/max on every x86-64); the floor
            // is monotonic, so they floor alike.
            let (lu, lv) = (
                if ok { xu } else { f32::INFINITY },
                if ok { yv } else { f32::INFINITY },
            );
            let (hu, hv) = (if ok { xu } else { 0.0 }, if ok { yv } else { 0.0 });
            lo_u[j] = if lu < lo_u[j] { lu } else { lo_u[j] };
            lo_v[j] = if lv < lo_v[j] { lv } else { lo_v[j] };
            hi_u[j] = if hu > hi_u[j] { hu } else { hi_u[j] };
            hi_v[j] = if hv > hi_v[j] { hv } else { hi_v[j] };
        }
        (self.seen, self.lo_u, self.lo_v) = (seen, lo_u, lo_v);
        (self.hi_u, self.hi_v) = (hi_u, hi_v);
        (pix, zs)
    }

    /// Surfels found visible.
    fn visible(&self) -> usize {
        // Counts below 2^24 per lane are exact in f32.
        self.seen.iter().map(|&s| s as usize).sum()
    }

    /// `(u_lo, v_lo, u_hi, v_hi)` of the visible surfels' pixels
    /// (inclusive); meaningful when [`Projector::visible`] is non-zero.
    fn bounds(&self) -> (usize, usize, usize, usize) {
        let fold_min = |a: [f32; LANES]| a.iter().copied().fold(f32::INFINITY, f32::min) as usize;
        let fold_max = |a: [f32; LANES]| a.iter().copied().fold(0.0, f32::max) as usize;
        (
            fold_min(self.lo_u),
            fold_min(self.lo_v),
            fold_max(self.hi_u),
            fold_max(self.hi_v),
        )
    }
}

/// The surfels of a model that can face the camera near one pose: a
/// conservative back-face cull that stays exact while the camera moves
/// little, so that repeated associations at nearby poses (the iterations
/// of ICP) project only them.
///
/// A surfel at `𝐯` with normal `n̂` faces the camera when
/// `n̂ · (𝐯 + 𝐜) < 0`, where `−𝐜` is the camera centre in the model frame
/// (see [`associate`]). Moving the camera centre by `𝛅` changes
/// `n̂ · (𝐯 + 𝐜)` by at most `|n̂| |𝛅|`, so a surfel with
/// `n̂ · (𝐯 + 𝐜) ≥ margin · |n̂|` cannot face the camera at any pose whose
/// camera centre is within `margin` of this one. The set keeps the others;
/// [`FacingSet::covers`] tells whether a pose is within the margin, and
/// [`Associator::associate_facing`] (from the set's copy of the kept
/// surfels, one array per coordinate) or
/// [`Associator::associate_subset`] on [`FacingSet::indices`] then gives
/// exactly the matches of [`Associator::associate`]. The set copies the
/// kept surfels' positions and normals, and knows the model's
/// [`SurfelModel::revision`]: it covers no pose once the model has
/// changed. On the align bench's hand model fused from a 180° turn, a set
/// with a 5 cm margin keeps 13 064 of its 19 194 surfels.
///
/// ```
/// # use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
/// use amb_surfel::{Associator, CloudConfig, FacingSet, OrganisedCloud, SurfelModel};
/// use glam::Affine3A;
/// # let k = Intrinsics { width: 64, height: 48, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 };
/// # let frame = RgbdFrame { depth: DepthImage::from_vec(64, 48, vec![1.0; 64 * 48])?,
/// #     colour: RgbImage::new(64, 48), intrinsics: k, timestamp: 0.0, sequence: 0 };
/// let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None)?;
/// let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY)?;
/// let mut facing = FacingSet::new();
/// facing.rebuild(&model, Affine3A::IDENTITY, 0.05)?;
/// let nearby = Affine3A::from_rotation_y(1f32.to_radians());
/// assert!(facing.covers(&model, nearby));
/// let (mut associator, mut all, mut some) = (Associator::new(), Vec::new(), Vec::new());
/// associator.associate(&model, &cloud, nearby, &mut all)?;
/// associator.associate_facing(&model, &facing, &cloud, nearby, &mut some)?;
/// some.sort_unstable_by_key(|m| m.surfel); // they come in pixel order
/// assert_eq!(all, some);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug, Default)]
pub struct FacingSet {
    /// The kept surfels, increasing, with copies of their positions and
    /// normals.
    packed: Packed,
    /// `𝐜 = Rᵀ𝐭` of the pose it was built at (model frame, metres).
    centre: Vec3,
    /// Metres; negative before the first build.
    margin: f32,
    /// [`SurfelModel::revision`] of the model it was built for.
    model_revision: u64,
    /// Scratch of [`FacingSet::every_nth`].
    positions: Vec<u32>,
}

impl FacingSet {
    /// An empty set that covers no pose.
    pub fn new() -> Self {
        Self {
            margin: -1.0,
            ..Self::default()
        }
    }

    /// Keeps the surfels of `model` that can face the camera at any pose
    /// whose camera centre (in the model frame) is within `margin` metres
    /// of that of `camera_from_model`. One pass over the model.
    ///
    /// # Errors
    /// [`SurfelError::InvalidPose`] if `camera_from_model` is not finite,
    /// [`SurfelError::InvalidConfig`] if `margin` is negative or not
    /// finite, or the model has 2³² surfels or more.
    pub fn rebuild(
        &mut self,
        model: &SurfelModel,
        camera_from_model: Affine3A,
        margin: f32,
    ) -> Result<(), SurfelError> {
        check_pose(camera_from_model, "camera_from_model")?;
        if !(margin >= 0.0 && margin.is_finite()) {
            return Err(SurfelError::InvalidConfig {
                parameter: "margin",
                value: f64::from(margin),
                reason: "must be finite and >= 0 (metres)",
            });
        }
        if u32::try_from(model.len()).is_err() {
            return Err(SurfelError::InvalidConfig {
                parameter: "model",
                value: model.len() as f64,
                reason: "facing sets index models of fewer than 2^32 surfels",
            });
        }
        let c = camera_centre_term(camera_from_model);
        self.packed.clear();
        let bound = margin + FACING_SLACK;
        // Four surfels at a time: the tests vectorise, the pushes do not
        // (about two thirds of the surfels are kept).
        let chunks = model
            .positions()
            .chunks(LANES)
            .zip(model.normals().chunks(LANES));
        for (k, (pc, nc)) in chunks.enumerate() {
            let mut keep = [false; LANES];
            // The last chunk is padded with zero normals, never kept.
            let (p, n) = transpose(|j| match (pc.get(j), nc.get(j)) {
                (Some(&q), Some(&m)) => (q, m),
                _ => (Vec3::ZERO, Vec3::ZERO),
            });
            for j in 0..LANES {
                let d = n[0][j] * (p[0][j] + c.x)
                    + n[1][j] * (p[1][j] + c.y)
                    + n[2][j] * (p[2][j] + c.z);
                let len = (n[0][j] * n[0][j] + n[1][j] * n[1][j] + n[2][j] * n[2][j]).sqrt();
                keep[j] = d < bound * len;
            }
            let base = (k * LANES) as u32;
            for (j, &kept) in keep[..pc.len()].iter().enumerate() {
                if kept {
                    self.packed.indices.push(base + j as u32);
                }
            }
        }
        // Then the copies, one coordinate at a time (seven pushes per kept
        // surfel in the loop above, or a branch-free compaction writing
        // every surfel, cost more).
        let packed = &mut self.packed;
        let (positions, normals) = (model.positions(), model.normals());
        let kept = &packed.indices;
        let [px, py, pz] = &mut packed.p;
        px.extend(kept.iter().map(|&i| positions[i as usize].x));
        py.extend(kept.iter().map(|&i| positions[i as usize].y));
        pz.extend(kept.iter().map(|&i| positions[i as usize].z));
        let [nx, ny, nz] = &mut packed.n;
        nx.extend(kept.iter().map(|&i| normals[i as usize].x));
        ny.extend(kept.iter().map(|&i| normals[i as usize].y));
        nz.extend(kept.iter().map(|&i| normals[i as usize].z));
        (self.centre, self.margin, self.model_revision) = (c, margin, model.revision());
        Ok(())
    }

    /// Whether the set was built for `model` as it is now (the same
    /// [`SurfelModel::revision`]: any change to the model since, such as a
    /// fusion, voids the set) and `camera_from_model`'s camera centre is
    /// within its margin, so that every surfel that faces the camera there
    /// is in it.
    pub fn covers(&self, model: &SurfelModel, camera_from_model: Affine3A) -> bool {
        let c = camera_centre_term(camera_from_model);
        self.margin >= 0.0
            && self.model_revision == model.revision()
            && c.distance(self.centre) <= self.margin
    }

    /// The kept surfels' indices into the model, increasing.
    pub fn indices(&self) -> &[u32] {
        &self.packed.indices
    }

    /// Makes `out` this set's surfels whose index is a multiple of
    /// `stride` (at least 1): the facing set of
    /// [`SurfelModel::every_nth`]`(stride)`, with the same margin and
    /// indices into the whole model, for a coarse association with
    /// [`Associator::associate_facing`].
    pub fn every_nth(&self, stride: usize, out: &mut FacingSet) {
        let stride = stride.max(1);
        out.packed.clear();
        let kept = self.packed.indices.iter().enumerate();
        let picked = kept.filter(|&(_, &i)| (i as usize).is_multiple_of(stride));
        // Positions in this set, then one coordinate at a time (as in
        // `rebuild`).
        out.positions.clear();
        out.positions.extend(picked.map(|(k, &i)| {
            out.packed.indices.push(i);
            k as u32
        }));
        let (from, to) = (&self.packed, &mut out.packed);
        for (dst, src) in
            to.p.iter_mut()
                .chain(&mut to.n)
                .zip(from.p.iter().chain(&from.n))
        {
            dst.extend(out.positions.iter().map(|&k| src[k as usize]));
        }
        (out.centre, out.margin, out.model_revision) =
            (self.centre, self.margin, self.model_revision);
    }
}

/// `x` clamped to `[0, top]` by compare and select (one `minps` and one
/// `maxps` per four lanes; `f32::clamp` also orders NaN, which costs a
/// compare and a blend per bound and is not needed here: a NaN coordinate
/// belongs to a surfel that is not visible).
#[inline(always)]
fn clamp(x: f32, top: f32) -> f32 {
    let x = if x > 0.0 { x } else { 0.0 };
    if x < top { x } else { top }
}

/// `⌊x⌋` for `0 ≤ x < 2²³` (pixel coordinates after clamping), without
/// `as`: Rust's saturating float-to-int cast checks for NaN and range on
/// every value, which keeps pass 1 of [`Associator::associate`] from
/// vectorising (it was 80% of the association's time, scalar). Adding
/// 2²³ rounds `x` to the nearest integer in the mantissa's low bits;
/// one compare turns the rounding into the floor.
#[inline(always)]
fn floor_small(x: f32) -> u32 {
    const MAGIC: f32 = 8_388_608.0;
    let r = x + MAGIC;
    let rounded = r.to_bits() - MAGIC.to_bits();
    rounded - u32::from(r - MAGIC > x)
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
