//! Kinect v1 depth sensor model, applied to an ideal rendered frame.
//!
//! In order, per pixel:
//!
//! 1. **Range**: no return outside `[min_range, max_range]` (0.5–4 m).
//! 2. **Grazing angle**: no return where the surface is seen at more than
//!    `max_incidence_deg` (75°) from its normal.
//! 3. **Depth discontinuities**: the structured-light matcher fails across
//!    jumps, so both pixels of a 4-neighbour pair whose disparities differ by
//!    more than `edge_disparity_px` are invalid.
//! 4. **Axial noise**: Gaussian, added to the disparity (a constant σ in
//!    disparity is σ ∝ z² in depth).
//! 5. **Disparity quantisation**: the Kinect matches to 1/8 pixel, so depth
//!    is `f·b / d` with `d = round(8 f·b / z) / 8`, `f·b = 580 px × 0.075 m`.
//!    Quantisation steps grow as z²: 2.87 mm at 1 m.
//!
//! The noise σ is *the total*: quantisation adds variance `q²/12` (q the step),
//! so the Gaussian part is `sqrt(σ_d² − q²/12)` in disparity and the measured
//! standard deviation of a plane at depth z is `σ(z) = σ₁·z²` with
//! σ₁ = 1.5 mm at 1 m (Khoshelham & Elberink 2012, "Accuracy and resolution
//! of Kinect depth data for indoor mapping applications", doi:10.3390/s120201437).
//! In depth both terms scale as z², so the split is the same at every depth.

use amb_hw::INVALID_DEPTH;
use rand::Rng;

use crate::gauss::Ziggurat;
use crate::render::{IdealFrame, Renderer, round_bits};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Parameters of the depth sensor model; `Default` is a Kinect v1.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthNoise {
    /// Total axial noise at 1 m, metres (σ₁; σ(z) = σ₁ z²). `0` disables the
    /// Gaussian term.
    pub sigma_at_1m: f32,
    /// Disparity quantisation step, pixels (1/8 for the Kinect); `0` disables
    /// quantisation.
    pub disparity_step_px: f32,
    /// Focal length × baseline, pixel·metres (580 × 0.075).
    pub focal_baseline: f32,
    /// Minimum range, metres.
    pub min_range: f32,
    /// Maximum range, metres.
    pub max_range: f32,
    /// Largest incidence angle with a return, degrees; `90` disables.
    pub max_incidence_deg: f32,
    /// Disparity jump between neighbours that invalidates both, pixels;
    /// infinite disables.
    pub edge_disparity_px: f32,
}

impl Default for DepthNoise {
    fn default() -> Self {
        Self {
            sigma_at_1m: 0.0015,
            disparity_step_px: 0.125,
            focal_baseline: 580.0 * 0.075,
            min_range: 0.5,
            max_range: 4.0,
            max_incidence_deg: 75.0,
            edge_disparity_px: 1.0,
        }
    }
}

impl DepthNoise {
    /// Exact depth: no Gaussian noise, no quantisation, no edge or grazing
    /// dropouts; only the range limits remain.
    pub fn exact() -> Self {
        Self {
            sigma_at_1m: 0.0,
            disparity_step_px: 0.0,
            max_incidence_deg: 90.0,
            edge_disparity_px: f32::INFINITY,
            ..Self::default()
        }
    }

    /// Depth after disparity quantisation of true depth `z` (metres); `z`
    /// itself when quantisation is off.
    #[inline]
    pub fn quantise(&self, z: f32) -> f32 {
        self.depth_from_disparity(self.focal_baseline / z)
    }

    /// Depth (metres) from a measured disparity `d` (pixels), after rounding
    /// `d` to the quantisation step; [`INVALID_DEPTH`] for `d <= 0`.
    #[inline]
    fn depth_from_disparity(&self, d: f32) -> f32 {
        if !(d > 0.0) {
            return INVALID_DEPTH;
        }
        if self.disparity_step_px <= 0.0 {
            return self.focal_baseline / d;
        }
        // Truncation of a positive value + 0.5 is round-half-up, and cheaper
        // than roundf on baseline x86-64.
        let steps = (d / self.disparity_step_px + 0.5) as u32;
        if steps == 0 {
            return INVALID_DEPTH;
        }
        self.focal_baseline / (steps as f32 * self.disparity_step_px)
    }

    /// The quantisation step at depth `z`, metres (`z² · step / f·b`).
    pub fn quantisation_step(&self, z: f32) -> f32 {
        z * z * self.disparity_step_px / self.focal_baseline
    }

    /// Standard deviation of the Gaussian disparity noise, pixels. Axial
    /// noise σ₁z² in depth is a constant σ₁·f·b in disparity (dz = z²/fb · dd),
    /// which is how the Kinect's error arises; quantisation's own variance
    /// `step²/12` is taken out so that the total is σ₁z².
    pub fn disparity_sigma_px(&self) -> f32 {
        let total = self.sigma_at_1m * self.focal_baseline;
        let q = self.disparity_step_px.max(0.0);
        (total * total - q * q / 12.0).max(0.0).sqrt()
    }

    /// First pass over one row: true disparity `f·b/z` (0 where nothing was
    /// hit) and whether the pixel can return at all (range, incidence).
    pub fn prepare_row(
        &self,
        inv_depth: &[f32],
        cos2: &[f32],
        disparity: &mut [f32],
        ok: &mut [u8],
    ) {
        let fb = self.focal_baseline;
        let cos_min = self.max_incidence_deg.to_radians().cos();
        let cos2_min = if self.max_incidence_deg >= 90.0 {
            f32::MIN
        } else {
            cos_min * cos_min
        };
        let (d_min, d_max) = (fb / self.max_range, fb / self.min_range);
        for (((d, o), &iz), &c2) in disparity
            .iter_mut()
            .zip(ok.iter_mut())
            .zip(inv_depth)
            .zip(cos2)
        {
            *d = fb * iz;
            *o = (*d >= d_min && *d <= d_max && c2 >= cos2_min) as u8;
        }
    }

    /// Second pass over one row: drops pixels whose disparity jumps by more
    /// than `edge_disparity_px` to a 4-neighbour, then adds Gaussian
    /// disparity noise, quantises and converts to depth (metres) in `out`.
    pub fn finish_row(
        &self,
        row: RowWindow<'_>,
        rng: &mut impl Rng,
        scratch: &mut KinectScratch,
        out: &mut [f32],
    ) {
        let RowWindow {
            above,
            cur,
            below,
            ok,
        } = row;
        let width = cur.len();
        let t = self.edge_disparity_px;
        if t.is_finite() && width > 2 {
            // One branch-free pass that the compiler vectorises: each pixel
            // against its left, right, upper and lower neighbours (a missing
            // row is replaced by the row itself, which always agrees).
            let agrees = |a: f32, b: f32| ((a - b).abs() <= t) as u8;
            let (up, down) = (above.unwrap_or(cur), below.unwrap_or(cur));
            let inner = ok[1..width - 1]
                .iter_mut()
                .zip(
                    cur[1..width - 1]
                        .iter()
                        .zip(&cur[..width - 2])
                        .zip(&cur[2..]),
                )
                .zip(up[1..width - 1].iter().zip(&down[1..width - 1]));
            for ((o, ((&c, &l), &r)), (&a, &b)) in inner {
                *o &= agrees(c, l) & agrees(c, r) & agrees(c, a) & agrees(c, b);
            }
            for (u, nb) in [(0, 1), (width - 1, width - 2)] {
                ok[u] &= agrees(cur[u], cur[nb]) & agrees(cur[u], up[u]) & agrees(cur[u], down[u]);
            }
        }
        let sd = self.disparity_sigma_px();
        let step = self.disparity_step_px;
        let fb = self.focal_baseline;
        // Disparity counts up to the nearest range plus 8 σ of noise.
        let max_count = if step > 0.0 {
            (((fb / self.min_range + 8.0 * sd) / step) as usize).saturating_add(2)
        } else {
            usize::MAX
        };
        if step > 0.0 && max_count <= MAX_TABLE {
            // Depth from a table indexed by the integer disparity count, as in
            // the sensor itself: no division per pixel.
            let inv_step = 1.0 / step;
            let table = &mut scratch.depth_table;
            if table.len() != max_count + 1 || table.get(1) != Some(&(fb / step)) {
                table.clear();
                table.push(INVALID_DEPTH);
                table.extend((1..=max_count).map(|m| fb / (m as f32 * step)));
            }
            let last = table.len() as i32 - 1;
            // Gaussians for the row's valid pixels in one tight loop.
            let valid_count = ok.iter().map(|&v| v as usize).sum::<usize>();
            let noise = &mut scratch.noise;
            // No clear: `fill` overwrites every element.
            noise.resize(if sd > 0.0 { valid_count } else { 0 }, 0.0);
            scratch.gauss.fill(rng, noise);
            let mut next = noise.iter();
            let table = &scratch.depth_table;
            for ((o, &d), &valid) in out.iter_mut().zip(cur).zip(ok.iter()) {
                *o = if valid == 0 {
                    INVALID_DEPTH
                } else {
                    let noisy = d + next.next().copied().unwrap_or(0.0) * sd;
                    // Negative disparities clamp to count 0 (no return).
                    table[round_bits(noisy * inv_step).clamp(0, last) as usize]
                };
            }
        } else {
            for ((o, &d), &valid) in out.iter_mut().zip(cur).zip(ok.iter()) {
                *o = if valid == 0 {
                    INVALID_DEPTH
                } else if sd > 0.0 {
                    self.depth_from_disparity(d + scratch.gauss.sample(rng) * sd)
                } else {
                    self.depth_from_disparity(d)
                };
            }
        }
    }

    /// Writes the sensor's depth for a whole ideal frame into `out` (metres,
    /// [`INVALID_DEPTH`] where there is no return): [`DepthNoise::prepare_row`]
    /// and [`DepthNoise::finish_row`] over every row.
    pub fn apply(
        &self,
        ideal: &IdealFrame,
        width: usize,
        rng: &mut impl Rng,
        scratch: &mut KinectScratch,
        out: &mut [f32],
    ) {
        let height = ideal.inv_depth.len() / width.max(1);
        let mut rows = RowRing::new(width);
        let prep = |v: usize, rows: &mut RowRing| {
            let r = v * width..(v + 1) * width;
            let (d, ok) = rows.slot(v);
            self.prepare_row(&ideal.inv_depth[r.clone()], &ideal.cos2_incidence[r], d, ok);
        };
        if height > 0 {
            prep(0, &mut rows);
        }
        for v in 0..height {
            if v + 1 < height {
                prep(v + 1, &mut rows);
            }
            let row = rows.window(v, height);
            self.finish_row(row, rng, scratch, &mut out[v * width..(v + 1) * width]);
        }
    }
}

/// Three rows of disparity and validity, so that the edge test can see each
/// row's neighbours while the frame streams through row by row.
#[derive(Clone, Debug, Default)]
pub struct RowRing {
    d: [Vec<f32>; 3],
    ok: [Vec<u8>; 3],
}

impl RowRing {
    /// A ring for rows of `width` pixels.
    pub fn new(width: usize) -> Self {
        Self {
            d: std::array::from_fn(|_| vec![0.0; width]),
            ok: std::array::from_fn(|_| vec![0; width]),
        }
    }

    /// The buffers that hold row `v` (to be filled by `prepare_row`).
    pub fn slot(&mut self, v: usize) -> (&mut [f32], &mut [u8]) {
        (&mut self.d[v % 3], &mut self.ok[v % 3])
    }

    /// Rows `v − 1`, `v`, `v + 1` of an image `height` rows high.
    pub fn window(&mut self, v: usize, height: usize) -> RowWindow<'_> {
        let [d0, d1, d2] = &self.d;
        let by_slot = [d0.as_slice(), d1.as_slice(), d2.as_slice()];
        RowWindow {
            above: (v > 0).then(|| by_slot[(v + 2) % 3]),
            cur: by_slot[v % 3],
            below: (v + 1 < height).then(|| by_slot[(v + 1) % 3]),
            ok: &mut self.ok[v % 3],
        }
    }
}

/// One row's disparities with its neighbours', as [`DepthNoise::finish_row`]
/// needs them.
#[derive(Debug)]
pub struct RowWindow<'a> {
    /// Disparities of the row above (`None` on the first row), pixels.
    pub above: Option<&'a [f32]>,
    /// Disparities of this row, pixels.
    pub cur: &'a [f32],
    /// Disparities of the row below (`None` on the last row), pixels.
    pub below: Option<&'a [f32]>,
    /// Whether each pixel of this row can return (updated in place).
    pub ok: &'a mut [u8],
}

/// Longest depth-per-count table (a Kinect needs about 700 entries); finer
/// quantisation falls back to a division per pixel.
const MAX_TABLE: usize = 1 << 16;

/// Buffers reused by the depth model from frame to frame.
#[derive(Clone, Debug, Default)]
pub struct KinectScratch {
    gauss: Ziggurat,
    noise: Vec<f32>,
    /// Depth (metres) of each integer disparity count.
    depth_table: Vec<f32>,
}

/// The simulated Kinect: rendered rows go through the depth model and the
/// colour noise while they are still in cache (one pass over the frame
/// instead of one per stage: the stages are memory-bound at 640x480).
#[derive(Clone, Debug)]
pub struct KinectSensor {
    /// Depth model.
    pub depth: DepthNoise,
    /// Colour noise per channel, standard deviation in 8-bit levels.
    pub colour_sigma: f32,
    scratch: KinectScratch,
    rows: RowRing,
    row_iz: Vec<f32>,
    row_c2: Vec<f32>,
    row_depth: Vec<f32>,
    row_rgb: [Vec<u8>; 2],
    noise_bytes: Vec<u8>,
    rng_depth: Xoshiro256PlusPlus,
    rng_colour: Xoshiro256PlusPlus,
}

impl KinectSensor {
    /// A sensor with its own random streams derived from `seed`.
    pub fn new(depth: DepthNoise, colour_sigma: f32, seed: u64) -> Self {
        Self {
            depth,
            colour_sigma,
            scratch: KinectScratch::default(),
            rows: RowRing::default(),
            row_iz: Vec::new(),
            row_c2: Vec::new(),
            row_depth: Vec::new(),
            row_rgb: [Vec::new(), Vec::new()],
            noise_bytes: Vec::new(),
            rng_depth: Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xde97_0001),
            rng_colour: Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xc010_0002),
        }
    }

    /// Reads out a frame that `renderer` has rasterised: depth (metres,
    /// row-major) and RGB8 colour. Each row is shaded, noised and appended
    /// while it is in cache; nothing is written twice.
    pub fn capture(&mut self, renderer: &Renderer) -> (Vec<f32>, Vec<u8>) {
        let k = renderer.intrinsics();
        let (w, h) = (k.width as usize, k.height as usize);
        if self.rows.d[0].len() != w {
            self.rows = RowRing::new(w);
        }
        self.row_iz.resize(w, 0.0);
        self.row_c2.resize(w, 0.0);
        self.row_depth.resize(w, 0.0);
        // Row v's colour is in slot v % 2 while row v + 1 is shaded ahead.
        for rgb in &mut self.row_rgb {
            rgb.resize(3 * w, 0);
        }
        let mut depth = Vec::with_capacity(w * h);
        let mut colour = Vec::with_capacity(3 * w * h);
        let shade = |s: &mut Self, v: usize| {
            renderer.shade_row(v, &mut s.row_iz, &mut s.row_c2, &mut s.row_rgb[v % 2]);
            let (d, ok) = s.rows.slot(v);
            s.depth.prepare_row(&s.row_iz, &s.row_c2, d, ok);
        };
        if h > 0 {
            shade(self, 0);
        }
        for v in 0..h {
            if v + 1 < h {
                shade(self, v + 1);
            }
            let row = self.rows.window(v, h);
            self.depth.finish_row(
                row,
                &mut self.rng_depth,
                &mut self.scratch,
                &mut self.row_depth,
            );
            depth.extend_from_slice(&self.row_depth);
            let rgb = &mut self.row_rgb[v % 2];
            add_colour_noise(
                self.colour_sigma,
                &mut self.rng_colour,
                &mut self.noise_bytes,
                rgb,
            );
            colour.extend_from_slice(rgb);
        }
        (depth, colour)
    }
}

/// Adds noise of standard deviation `sigma` (8-bit levels) to every channel:
/// per channel the difference of the two 4-bit halves of a random byte
/// (triangular on −15..15, zero mean, σ = √(2·(16² − 1)/12) = 4.61 before
/// scaling; fixed point with 8 fractional bits). Bytes are drawn in bulk so
/// that the loop vectorises.
pub(crate) fn add_colour_noise(
    sigma: f32,
    rng: &mut impl Rng,
    bytes: &mut Vec<u8>,
    colour: &mut [u8],
) {
    if !(sigma > 0.0) {
        return;
    }
    // 16-bit lanes (8 per SSE2 register): |n| ≤ 15 · 2000 fits in i16, and
    // σ beyond 36 levels would be no camera at all.
    let scale = (sigma / 4.610 * 256.0).round().min(2000.0) as i16;
    bytes.resize(colour.len(), 0);
    rng.fill_bytes(bytes);
    for (c, &r) in colour.iter_mut().zip(bytes.iter()) {
        let n = ((r & 15) as i16 - (r >> 4) as i16) * scale;
        *c = (*c as i16 + ((n + 128) >> 8)).clamp(0, 255) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(z: f32, n: usize) -> IdealFrame {
        IdealFrame {
            inv_depth: vec![1.0 / z; n],
            cos2_incidence: vec![1.0; n],
            colour: vec![0; 3 * n],
        }
    }

    #[test]
    fn quantisation_step_at_one_metre_is_2_87_mm() {
        let k = DepthNoise::default();
        assert!((k.quantisation_step(1.0) - 0.002873).abs() < 1e-5);
        // Quantised values are exactly f·b / (m / 8) for integer m.
        let z = k.quantise(1.0);
        let m = k.focal_baseline / z * 8.0;
        assert!((m - m.round()).abs() < 1e-3);
    }

    #[test]
    fn range_grazing_and_edges_invalidate() {
        let k = DepthNoise::default();
        let w = 8;
        let mut ideal = flat(1.0, w * 4);
        ideal.inv_depth[0] = 1.0 / 0.4; // too near
        ideal.inv_depth[1] = 1.0 / 4.5; // too far
        ideal.cos2_incidence[2] = 0.04; // 78°
        ideal.inv_depth[w + 4] = 1.0 / 0.8; // jump of 10.9 px from 1 m: it and its neighbours go
        let mut out = vec![0.0; w * 4];
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        k.apply(&ideal, w, &mut rng, &mut KinectScratch::default(), &mut out);
        for i in [0, 1, 2, w + 4, w + 3, w + 5, 4, 2 * w + 4] {
            assert_eq!(out[i], INVALID_DEPTH, "pixel {i}");
        }
        assert!(out[3 * w] > 0.99 && out[3 * w] < 1.01);
    }

    #[test]
    fn very_fine_quantisation_divides_instead_of_building_a_huge_table() {
        let k = DepthNoise {
            disparity_step_px: 1e-5,
            sigma_at_1m: 0.0,
            ..DepthNoise::default()
        };
        let ideal = flat(1.0, 64);
        let mut out = vec![0.0; 64];
        let mut scratch = KinectScratch::default();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        k.apply(&ideal, 8, &mut rng, &mut scratch, &mut out);
        assert!(scratch.depth_table.len() <= MAX_TABLE + 1);
        for z in out {
            assert!((z - 1.0).abs() < 1e-4, "{z}");
        }
    }
}
