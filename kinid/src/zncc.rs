//! Zero-mean normalised cross-correlation (ZNCC) of a masked template,
//! for the centring servo's template search.
//!
//! `imageproc`'s `CrossCorrelationNormalized` is OpenCV's `TM_CCORR_NORMED`:
//! it does not subtract the means, so any textured patch of similar
//! brightness scores above 0.9 and a hand's template can lock onto the
//! wall behind it (it did, on the simulated 7-DOF arm). `imageproc` has no
//! zero-mean method (`TM_CCOEFF_NORMED`), with or without a mask, so it is
//! written here: for each placement, over the template's masked pixels
//! only,
//!
//! `ZNCC = Σ (T − T̄)(I − Ī) / √(Σ (T − T̄)² · Σ (I − Ī)²)`,
//!
//! which is 1 for a match up to gain and bias and low for unrelated
//! texture (below 0.8 everywhere in the unit test's case). The cost is
//! (placements) × (masked pixels).
//!
//! ```
//! use amb_kinid::zncc::ZnccTemplate;
//! use image::{GrayImage, Luma};
//! let image = GrayImage::from_fn(64, 48, |x, y| Luma([((x * 7 + y * 13) % 97 + (x * y) % 31) as u8]));
//! let patch = image::imageops::crop_imm(&image, 20, 10, 12, 12).to_image();
//! let (scores, width) = ZnccTemplate::new(&patch, None).unwrap().scores(&image).unwrap();
//! let best = (0..scores.len()).max_by(|&a, &b| scores[a].total_cmp(&scores[b])).unwrap();
//! assert_eq!((best as u32 % width, best as u32 / width), (20, 10));
//! ```

use image::GrayImage;

/// A template prepared for ZNCC search.
#[derive(Clone, Debug)]
pub struct ZnccTemplate {
    /// Masked pixels: offset in the template and zero-mean value.
    points: Vec<(u32, u32, f32)>,
    /// `√Σ (T − T̄)²` over them.
    norm: f32,
    width: u32,
    height: u32,
}

impl ZnccTemplate {
    /// `mask` (same size, pixels above 127 used) restricts the template;
    /// `None` when fewer than 16 pixels are used or the template is flat.
    pub fn new(template: &GrayImage, mask: Option<&GrayImage>) -> Option<Self> {
        let (width, height) = template.dimensions();
        if mask.is_some_and(|m| m.dimensions() != (width, height)) {
            return None;
        }
        let mut points: Vec<(u32, u32, f32)> = Vec::new();
        for (x, y, p) in template.enumerate_pixels() {
            if mask.is_none_or(|m| m.get_pixel(x, y).0[0] > 127) {
                points.push((x, y, f32::from(p.0[0])));
            }
        }
        if points.len() < 16 {
            return None;
        }
        let mean = points.iter().map(|p| p.2).sum::<f32>() / points.len() as f32;
        for p in &mut points {
            p.2 -= mean;
        }
        let norm = points.iter().map(|p| p.2 * p.2).sum::<f32>().sqrt();
        (norm > 1e-3).then_some(Self {
            points,
            norm,
            width,
            height,
        })
    }

    /// Scores at every placement of the template's top-left corner in
    /// `image`: `(image.w − w + 1) × (image.h − h + 1)`, row-major, with
    /// its width; `None` if the image is smaller than the template.
    pub fn scores(&self, image: &GrayImage) -> Option<(Vec<f32>, u32)> {
        let (w, h) = image.dimensions();
        if w < self.width || h < self.height {
            return None;
        }
        let (sw, sh) = (w - self.width + 1, h - self.height + 1);
        let raw = image.as_raw();
        let n = self.points.len() as f32;
        let mut out = Vec::with_capacity((sw * sh) as usize);
        // Offsets of the masked pixels in the image's row-major buffer.
        let offsets: Vec<(usize, f32)> = self
            .points
            .iter()
            .map(|&(x, y, t)| ((y * w + x) as usize, t))
            .collect();
        for y in 0..sh {
            for x in 0..sw {
                let base = (y * w + x) as usize;
                let (mut s1, mut s2, mut st) = (0.0f32, 0.0f32, 0.0f32);
                for &(o, t) in &offsets {
                    let i = f32::from(raw[base + o]);
                    s1 += i;
                    s2 += i * i;
                    st += t * i;
                }
                let var = s2 - s1 * s1 / n;
                out.push(if var > 1e-3 {
                    st / (self.norm * var.sqrt())
                } else {
                    0.0
                });
            }
        }
        Some((out, sw))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    fn texture(x: u32, y: u32) -> u8 {
        let (x, y) = (f64::from(x), f64::from(y));
        (128.0 + 60.0 * (0.37 * x).sin() * (0.29 * y).cos() + 40.0 * (0.11 * (x + 2.0 * y)).sin())
            as u8
    }

    #[test]
    fn the_match_is_found_up_to_gain_and_bias_and_unrelated_texture_scores_low() {
        let image = GrayImage::from_fn(80, 60, |x, y| Luma([texture(x, y)]));
        let patch = image::imageops::crop_imm(&image, 30, 20, 16, 12).to_image();
        // Darker and lower-contrast copy: ZNCC ignores gain and bias.
        let dim = GrayImage::from_fn(16, 12, |x, y| {
            Luma([(0.5 * f32::from(patch.get_pixel(x, y).0[0]) + 20.0) as u8])
        });
        let t = ZnccTemplate::new(&dim, None).unwrap();
        let (s, sw) = t.scores(&image).unwrap();
        let (best, at) =
            s.iter().enumerate().fold(
                (f32::MIN, 0),
                |b, (i, v)| if *v > b.0 { (*v, i) } else { b },
            );
        assert_eq!((at as u32 % sw, at as u32 / sw), (30, 20));
        assert!(best > 0.99, "{best}");
        // Another texture entirely: low everywhere.
        let other = GrayImage::from_fn(80, 60, |x, y| Luma([texture(y * 3 + 7, x * 2 + 1)]));
        let (s, _) = t.scores(&other).unwrap();
        assert!(
            s.iter().all(|v| *v < 0.8),
            "{}",
            s.iter().fold(f32::MIN, |a, b| a.max(*b))
        );
    }

    #[test]
    fn masked_pixels_outside_the_mask_do_not_count() {
        let image = GrayImage::from_fn(80, 60, |x, y| Luma([texture(x, y)]));
        let mut patch = image::imageops::crop_imm(&image, 30, 20, 16, 12).to_image();
        // The right half of the template is garbage but masked out.
        let mask = GrayImage::from_fn(16, 12, |x, _| Luma([if x < 8 { 255 } else { 0 }]));
        for y in 0..12 {
            for x in 8..16 {
                patch.put_pixel(x, y, Luma([((x * 97 + y * 31) % 256) as u8]));
            }
        }
        let t = ZnccTemplate::new(&patch, Some(&mask)).unwrap();
        let (s, sw) = t.scores(&image).unwrap();
        let at = s
            .iter()
            .enumerate()
            .fold(
                (f32::MIN, 0),
                |b, (i, v)| if *v > b.0 { (*v, i) } else { b },
            )
            .1 as u32;
        assert_eq!((at % sw, at / sw), (30, 20));
    }

    #[test]
    fn flat_or_mismatched_input_is_none() {
        assert!(ZnccTemplate::new(&GrayImage::from_pixel(10, 10, Luma([9])), None).is_none());
        let t = GrayImage::from_fn(10, 10, |x, y| Luma([texture(x, y)]));
        assert!(ZnccTemplate::new(&t, Some(&GrayImage::new(5, 5))).is_none());
        let z = ZnccTemplate::new(&t, None).unwrap();
        assert!(z.scores(&GrayImage::new(5, 5)).is_none());
    }
}
