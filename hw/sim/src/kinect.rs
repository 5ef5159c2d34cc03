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
use rand_distr::{Distribution, StandardNormal};

use crate::render::IdealFrame;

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

    /// Writes the sensor's depth for `ideal` into `out` (metres,
    /// [`INVALID_DEPTH`] where there is no return). `scratch` holds the
    /// per-pixel disparities between calls.
    pub fn apply(
        &self,
        ideal: &IdealFrame,
        width: usize,
        rng: &mut impl Rng,
        scratch: &mut Vec<f32>,
        out: &mut [f32],
    ) {
        let n = ideal.inv_depth.len();
        let height = n / width.max(1);
        let fb = self.focal_baseline;
        // Pass 1: true disparity, negative where there is no return (range,
        // incidence, nothing hit).
        let cos_min = self.max_incidence_deg.to_radians().cos();
        let (d_min, d_max) = (fb / self.max_range, fb / self.min_range);
        scratch.clear();
        scratch.extend(ideal.inv_depth.iter().zip(&ideal.cos_incidence).map(|(&iz, &c)| {
            let d = fb * iz;
            if d >= d_min && d <= d_max && c >= cos_min { d } else { -d - 1e-9 }
        }));
        // Pass 2: the matcher fails across disparity jumps; both sides go.
        // Nothing hit is infinitely far (disparity 0). The sign carries
        // validity, so mark by negating.
        if self.edge_disparity_px.is_finite() {
            let t = self.edge_disparity_px;
            for v in 0..height {
                let row = v * width;
                for u in 0..width {
                    let i = row + u;
                    let a = scratch[i].abs();
                    if u + 1 < width && (a - scratch[i + 1].abs()).abs() > t {
                        scratch[i] = -a - 1e-9;
                        scratch[i + 1] = -scratch[i + 1].abs() - 1e-9;
                    }
                    if v + 1 < height && (a - scratch[i + width].abs()).abs() > t {
                        scratch[i] = -a - 1e-9;
                        scratch[i + width] = -scratch[i + width].abs() - 1e-9;
                    }
                }
            }
        }
        // Pass 3: Gaussian disparity noise, quantisation, back to depth.
        let sd = self.disparity_sigma_px();
        for (o, &d) in out.iter_mut().zip(scratch.iter()) {
            *o = if d <= 0.0 {
                INVALID_DEPTH
            } else if sd > 0.0 {
                let g: f32 = StandardNormal.sample(rng);
                self.depth_from_disparity(d + g * sd)
            } else {
                self.depth_from_disparity(d)
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn flat(z: f32, n: usize) -> IdealFrame {
        IdealFrame {
            inv_depth: vec![1.0 / z; n],
            cos_incidence: vec![1.0; n],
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
        ideal.cos_incidence[2] = 0.2; // 78°
        ideal.inv_depth[w + 4] = 1.0 / 0.8; // jump of 10.9 px from 1 m: it and its neighbours go
        let mut out = vec![0.0; w * 4];
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        k.apply(&ideal, w, &mut rng, &mut Vec::new(), &mut out);
        for i in [0, 1, 2, w + 4, w + 3, w + 5, 4, 2 * w + 4] {
            assert_eq!(out[i], INVALID_DEPTH, "pixel {i}");
        }
        assert!(out[3 * w] > 0.99 && out[3 * w] < 1.01);
    }
}
