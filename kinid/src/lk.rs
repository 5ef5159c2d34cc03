//! Affine template alignment by inverse-compositional Lucas–Kanade (Baker
//! and Matthews 2004, "Lucas-Kanade 20 years on: a unifying framework",
//! IJCV 56(3)), for the centring servo.
//!
//! Template matching by normalised cross-correlation (NCC) finds where a
//! patch best fits *unwarped*; once the hand has turned or come nearer,
//! the best-fitting translation of the old patch is not where the old
//! patch's centre went, and the servo centres the wrong point (5–6 px
//! off after a 120 px move on the simulated BERT). This module refines
//! the NCC position to an affine warp `x ↦ A x + t` of the template
//! (6 parameters), so that `t` follows the physical point under the
//! template's centre through rotation, scale and shear of its image.
//!
//! Written here because neither `imageproc` nor any other maintained
//! pure-Rust crate has a Lucas–Kanade or ECC image aligner (OpenCV's
//! `findTransformECC` would bring a system library into the default build).
//!
//! Details: the template's steepest-descent images and the warp Jacobian
//! are evaluated once at the template (the inverse-compositional
//! formulation); the image is sampled bilinearly; each iteration
//! normalises the warped image to the template's mean and standard
//! deviation (gain and bias, as lighting changes while the hand turns) and
//! weights residuals with Huber's function at 1.345 × their robust
//! scale, so that background showing through a thin hand's mask does not
//! pull the warp; the Hessian is accumulated over the pixels that land in
//! the image.
//!
//! ```
//! use amb_kinid::lk::AffineTemplate;
//! use image::{GrayImage, Luma};
//! // A smooth blob pattern, and the same pattern shifted by (3.4, -2.2) px.
//! let f = |x: f64, y: f64| 128.0 + 60.0 * ((x * 0.21).sin() * (y * 0.17).cos() + (0.13 * (x + y)).sin());
//! let image = GrayImage::from_fn(120, 100, |x, y| Luma([f(f64::from(x) - 3.4, f64::from(y) + 2.2) as u8]));
//! let source = GrayImage::from_fn(120, 100, |x, y| Luma([f(f64::from(x), f64::from(y)) as u8]));
//! let patch = image::imageops::crop_imm(&source, 40, 30, 40, 40).to_image();
//! let template = AffineTemplate::new(&patch, None, [20.0, 20.0]).unwrap();
//! // The template's centre (60, 50) in `source` is at (63.4, 47.8) in `image`.
//! let fit = template.align(&image, [[1.0, 0.0], [0.0, 1.0]], [62.0, 49.0], 50).unwrap();
//! assert!((fit.centre[0] - 63.4).abs() < 0.1 && (fit.centre[1] - 47.8).abs() < 0.1, "{:?}", fit.centre);
//! assert!(fit.ncc > 0.95);
//! ```

use image::GrayImage;
use nalgebra::{Matrix3, Matrix6, Vector6};

/// A template prepared for alignment.
#[derive(Clone, Debug)]
pub struct AffineTemplate {
    /// Template pixels used: offset from the template's centre (pixels),
    /// value, and steepest-descent row `∇T · ∂W/∂p`.
    points: Vec<([f32; 2], f32, [f32; 6])>,
    mean: f32,
    std: f32,
}

/// Result of [`AffineTemplate::align`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AffineFit {
    /// Linear part `A` of the warp (row-major), template offsets to image
    /// offsets.
    pub linear: [[f64; 2]; 2],
    /// Where the template's centre is in the image, pixels (`t`).
    pub centre: [f64; 2],
    /// Normalised cross-correlation of the template with the warped image
    /// over the pixels used, in `[-1, 1]`.
    pub ncc: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Fraction of the template's pixels that landed inside the image.
    pub coverage: f64,
}

impl AffineTemplate {
    /// Prepares `template`; `centre` is the point followed, in template
    /// pixel coordinates (`[w / 2, h / 2]` for the middle; pixel `(x, y)`
    /// covers `[x, x + 1) × [y, y + 1)`); `mask`, if given, is the same
    /// size and non-zero on the pixels to use.
    ///
    /// Returns `None` for a template smaller than 5×5, a mask of another
    /// size, or fewer than 30 usable pixels (with a gradient: a flat patch
    /// cannot be aligned).
    pub fn new(template: &GrayImage, mask: Option<&GrayImage>, centre: [f64; 2]) -> Option<Self> {
        let (w, h) = template.dimensions();
        if w < 5 || h < 5 || mask.is_some_and(|m| m.dimensions() != (w, h)) {
            return None;
        }
        let [cx, cy] = centre;
        let at = |x: u32, y: u32| f32::from(template.get_pixel(x, y).0[0]);
        let mut points = Vec::new();
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                if mask.is_some_and(|m| m.get_pixel(x, y).0[0] == 0) {
                    continue;
                }
                let gx = 0.5 * (at(x + 1, y) - at(x - 1, y));
                let gy = 0.5 * (at(x, y + 1) - at(x, y - 1));
                if gx == 0.0 && gy == 0.0 {
                    continue;
                }
                // Pixel centres: pixel (x, y) covers [x, x + 1).
                let ox = (f64::from(x) + 0.5 - cx) as f32;
                let oy = (f64::from(y) + 0.5 - cy) as f32;
                points.push((
                    [ox, oy],
                    at(x, y),
                    [gx * ox, gy * ox, gx * oy, gy * oy, gx, gy],
                ));
            }
        }
        if points.len() < 30 {
            return None;
        }
        let n = points.len() as f32;
        let mean = points.iter().map(|p| p.1).sum::<f32>() / n;
        let var = points.iter().map(|p| (p.1 - mean).powi(2)).sum::<f32>() / n;
        Some(Self {
            points,
            mean,
            std: var.sqrt().max(1e-3),
        })
    }

    /// Aligns the template to `image` from the warp (`linear`, `centre`):
    /// Gauss–Newton with inverse-compositional updates until the centre
    /// moves less than 0.005 px or `max_iterations`.
    ///
    /// Returns `None` when fewer than a third of the template's pixels land
    /// in the image, or the warp degenerates (a linear part far from a
    /// similarity: scale outside 0.5–2 or a singular matrix).
    pub fn align(
        &self,
        image: &GrayImage,
        linear: [[f64; 2]; 2],
        centre: [f64; 2],
        max_iterations: usize,
    ) -> Option<AffineFit> {
        let mut warp = Matrix3::new(
            linear[0][0],
            linear[0][1],
            centre[0],
            linear[1][0],
            linear[1][1],
            centre[1],
            0.0,
            0.0,
            1.0,
        );
        let mut iterations = 0;
        let mut last = self.residuals(image, &warp)?;
        for _ in 0..max_iterations {
            iterations += 1;
            let (h, b) = self.normal_equations(&last);
            let dp = h.cholesky()?.solve(&b);
            let step = Matrix3::new(
                1.0 + dp[0],
                dp[2],
                dp[4],
                dp[1],
                1.0 + dp[3],
                dp[5],
                0.0,
                0.0,
                1.0,
            );
            warp *= step.try_inverse()?;
            let det = warp[(0, 0)] * warp[(1, 1)] - warp[(0, 1)] * warp[(1, 0)];
            if !(0.25..=4.0).contains(&det) {
                return None;
            }
            last = self.residuals(image, &warp)?;
            // Motion of the centre and of the template's corners.
            if dp[4].abs().max(dp[5].abs()) < 0.005 && dp.fixed_rows::<4>(0).amax() < 1e-4 {
                break;
            }
        }
        Some(AffineFit {
            linear: [[warp[(0, 0)], warp[(0, 1)]], [warp[(1, 0)], warp[(1, 1)]]],
            centre: [warp[(0, 2)], warp[(1, 2)]],
            ncc: last.ncc,
            iterations,
            coverage: last.used.len() as f64 / self.points.len() as f64,
        })
    }

    /// Normal equations `H Δp = b` of the robustly weighted residuals.
    fn normal_equations(&self, r: &Residuals) -> (Matrix6<f64>, Vector6<f64>) {
        // Huber at 1.345 × the robust scale (1.4826 × median |e|).
        let mut abs: Vec<f32> = r.e.iter().map(|e| e.abs()).collect();
        let mid = abs.len() / 2;
        let (_, median, _) = abs.select_nth_unstable_by(mid, f32::total_cmp);
        let k = (1.345 * 1.4826 * *median).max(0.5);
        let mut h = Matrix6::<f64>::zeros();
        let mut b = Vector6::<f64>::zeros();
        for (&i, &e) in r.used.iter().zip(&r.e) {
            let w = if e.abs() <= k { 1.0 } else { k / e.abs() };
            let sd = Vector6::from_iterator(self.points[i].2.iter().map(|v| f64::from(*v)));
            h += sd * sd.transpose() * f64::from(w);
            b += sd * f64::from(w * e);
        }
        (h, b)
    }

    /// Warped-image residuals `I(W(x)) − T(x)` after matching gain and bias.
    fn residuals(&self, image: &GrayImage, warp: &Matrix3<f64>) -> Option<Residuals> {
        let (w, h) = image.dimensions();
        let mut used = Vec::with_capacity(self.points.len());
        let mut values = Vec::with_capacity(self.points.len());
        for (i, (o, _, _)) in self.points.iter().enumerate() {
            let (ox, oy) = (f64::from(o[0]), f64::from(o[1]));
            // Image coordinates of the pixel centre, then to the sampling
            // grid (pixel (u, v) has its centre at u + 0.5).
            let x = warp[(0, 0)] * ox + warp[(0, 1)] * oy + warp[(0, 2)] - 0.5;
            let y = warp[(1, 0)] * ox + warp[(1, 1)] * oy + warp[(1, 2)] - 0.5;
            if !(x >= 0.0 && y >= 0.0 && x < f64::from(w - 1) && y < f64::from(h - 1)) {
                continue;
            }
            let (x0, y0) = (x.floor() as u32, y.floor() as u32);
            let (fx, fy) = ((x - f64::from(x0)) as f32, (y - f64::from(y0)) as f32);
            let p = |u: u32, v: u32| f32::from(image.get_pixel(u, v).0[0]);
            let top = p(x0, y0) * (1.0 - fx) + p(x0 + 1, y0) * fx;
            let bottom = p(x0, y0 + 1) * (1.0 - fx) + p(x0 + 1, y0 + 1) * fx;
            used.push(i);
            values.push(top * (1.0 - fy) + bottom * fy);
        }
        if used.len() * 3 < self.points.len() {
            return None;
        }
        let n = values.len() as f32;
        let mean = values.iter().sum::<f32>() / n;
        let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n)
            .sqrt()
            .max(1e-3);
        let gain = self.std / std;
        let mut e = Vec::with_capacity(values.len());
        let mut ncc = 0.0f64;
        for (&i, v) in used.iter().zip(&values) {
            let t = self.points[i].1;
            let vn = (v - mean) * gain + self.mean;
            e.push(vn - t);
            ncc += f64::from((v - mean) / std) * f64::from((t - self.mean) / self.std);
        }
        Some(Residuals {
            used,
            e,
            ncc: ncc / f64::from(n),
        })
    }
}

/// Residuals at one warp.
struct Residuals {
    /// Template point indices that landed in the image.
    used: Vec<usize>,
    /// Their residuals (gain- and bias-matched image − template).
    e: Vec<f32>,
    /// NCC over them.
    ncc: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    fn pattern(x: f64, y: f64) -> f64 {
        128.0 + 50.0 * ((x * 0.23).sin() * (y * 0.19).cos()) + 30.0 * (0.11 * (x - 2.0 * y)).sin()
    }

    /// `image(x) = pattern(M⁻¹ x)`: the pattern moved by the similarity `M`
    /// (rotation `angle` and scale `scale` about `c`, then `shift`).
    fn moved(angle: f64, scale: f64, c: [f64; 2], shift: [f64; 2]) -> GrayImage {
        let (s, co) = angle.sin_cos();
        GrayImage::from_fn(200, 160, |u, v| {
            let (x, y) = (
                f64::from(u) + 0.5 - c[0] - shift[0],
                f64::from(v) + 0.5 - c[1] - shift[1],
            );
            // Inverse similarity.
            let xr = (co * x + s * y) / scale + c[0];
            let yr = (-s * x + co * y) / scale + c[1];
            Luma([pattern(xr, yr).round().clamp(0.0, 255.0) as u8])
        })
    }

    #[test]
    fn the_centre_is_followed_through_rotation_scale_and_shift() {
        let source = moved(0.0, 1.0, [100.0, 80.0], [0.0, 0.0]);
        let patch = image::imageops::crop_imm(&source, 70, 50, 60, 60).to_image();
        let template = AffineTemplate::new(&patch, None, [30.0, 30.0]).unwrap();
        // Template centre (100, 80) goes to (100, 80) + shift.
        let image = moved(12f64.to_radians(), 1.1, [100.0, 80.0], [4.3, -3.1]);
        let fit = template
            .align(&image, [[1.0, 0.0], [0.0, 1.0]], [102.0, 78.0], 60)
            .unwrap();
        assert!((fit.centre[0] - 104.3).abs() < 0.1, "{fit:?}");
        assert!((fit.centre[1] - 76.9).abs() < 0.1, "{fit:?}");
        let angle = fit.linear[1][0].atan2(fit.linear[0][0]).to_degrees();
        assert!((angle - 12.0).abs() < 0.3, "{angle}");
        assert!(fit.ncc > 0.95, "{}", fit.ncc);
        assert!(fit.coverage > 0.99);
    }

    #[test]
    fn a_masked_template_ignores_the_background_behind_it() {
        // Only a disc of the pattern moves; the background is replaced by
        // a different pattern in the second image.
        let source = moved(0.0, 1.0, [100.0, 80.0], [0.0, 0.0]);
        let patch = image::imageops::crop_imm(&source, 70, 50, 60, 60).to_image();
        let mask = GrayImage::from_fn(60, 60, |x, y| {
            let (dx, dy) = (f64::from(x) - 29.5, f64::from(y) - 29.5);
            Luma([if dx * dx + dy * dy < 22.0 * 22.0 {
                255
            } else {
                0
            }])
        });
        let template = AffineTemplate::new(&patch, Some(&mask), [30.0, 30.0]).unwrap();
        let fg = moved(0.0, 1.0, [100.0, 80.0], [2.6, 1.7]);
        let image = GrayImage::from_fn(200, 160, |u, v| {
            let (dx, dy) = (f64::from(u) + 0.5 - 102.6, f64::from(v) + 0.5 - 81.7);
            if dx * dx + dy * dy < 24.0 * 24.0 {
                *fg.get_pixel(u, v)
            } else {
                Luma([(60.0 + 40.0 * (f64::from(u) * 0.5).sin()) as u8])
            }
        });
        let fit = template
            .align(&image, [[1.0, 0.0], [0.0, 1.0]], [101.0, 80.0], 60)
            .unwrap();
        assert!((fit.centre[0] - 102.6).abs() < 0.1, "{fit:?}");
        assert!((fit.centre[1] - 81.7).abs() < 0.1, "{fit:?}");
    }

    #[test]
    fn degenerate_input_is_none_not_a_panic() {
        let flat = GrayImage::from_pixel(40, 40, Luma([100]));
        assert!(AffineTemplate::new(&flat, None, [20.0, 20.0]).is_none());
        assert!(AffineTemplate::new(&GrayImage::new(3, 3), None, [1.5, 1.5]).is_none());
        let source = moved(0.0, 1.0, [100.0, 80.0], [0.0, 0.0]);
        let patch = image::imageops::crop_imm(&source, 70, 50, 60, 60).to_image();
        let wrong_mask = GrayImage::new(10, 10);
        assert!(AffineTemplate::new(&patch, Some(&wrong_mask), [30.0, 30.0]).is_none());
        let template = AffineTemplate::new(&patch, None, [30.0, 30.0]).unwrap();
        // Entirely outside the image.
        assert!(
            template
                .align(&source, [[1.0, 0.0], [0.0, 1.0]], [-500.0, 80.0], 10)
                .is_none()
        );
    }
}
