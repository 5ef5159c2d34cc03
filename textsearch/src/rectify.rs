//! Rectification (thesis 7.3.1.3): each text quadrilateral is mapped to a
//! horizontal rectangle for the OCR engine.
//!
//! The quadrilateral's corners go to the corners of a rectangle whose
//! height puts the line's letters at [`RectifyConfig::letter_height_px`]
//! (Tesseract reads best with letters some 20–40 px tall) by a projective
//! warp (`imageproc`), bilinear. Bright print on dark is inverted, so the
//! engine always sees dark ink on light paper; the contrast is stretched
//! between the line's 2nd and 98th percentiles, and a margin of the
//! paper's grey is put round it (Tesseract misreads letters that touch
//! the image border, and a margin of real image would bring in the
//! neighbouring lines).
//!
//! ```
//! use amb_textsearch::{Quad, rectify::{RectifyConfig, rectify}, mser::Polarity};
//! use image::{GrayImage, Luma};
//! // A dark bar, 40 px long and 10 px tall, at 90° (running down the image).
//! let img = GrayImage::from_fn(100, 100, |x, y| {
//!     Luma([if (45..55).contains(&x) && (30..70).contains(&y) { 10 } else { 240 }])
//! });
//! let quad = Quad::from_frame([50.0, 50.0], [0.0, 1.0], 44.0, 14.0);
//! let cfg = RectifyConfig { letter_height_px: 20.0, margin: 0.5, ..RectifyConfig::default() };
//! let out = rectify(&img, &quad, 10.0, Polarity::DarkOnLight, &cfg)?;
//! // 44 x 14 px scaled by 2, plus a 10 px margin all round.
//! assert_eq!(out.dimensions(), (88 + 20, 28 + 20));
//! assert!(out.get_pixel(54, 24)[0] < 60); // ink in the middle
//! assert!(out.get_pixel(3, 3)[0] > 200);  // paper in the margin
//! # Ok::<(), amb_textsearch::TextError>(())
//! ```

use image::GrayImage;
use imageproc::geometric_transformations::{Border, Interpolation, Projection, warp_into};

use crate::TextError;
use crate::mser::Polarity;
use crate::quad::Quad;

/// Parameters of rectification.
#[derive(Clone, Debug, PartialEq)]
pub struct RectifyConfig {
    /// Height the line's letters get in the output, pixels.
    pub letter_height_px: f32,
    /// Margin of paper round the line, in output letter heights.
    pub margin: f32,
    /// Longest output side, pixels; longer lines are scaled down to fit.
    pub max_side_px: u32,
}

impl Default for RectifyConfig {
    fn default() -> Self {
        Self {
            letter_height_px: 32.0,
            margin: 0.5,
            max_side_px: 4000,
        }
    }
}

/// The line in `quad` of `grey` as a horizontal, dark-on-light image.
/// `letter_height_px` is the line's letter height in `grey`
/// ([`crate::TextLine::letter_height_px`]), `polarity` its ink.
///
/// # Errors
/// [`TextError::InvalidInput`] for a degenerate or non-finite quadrilateral,
/// a non-positive letter height, or an empty image;
/// [`TextError::InvalidConfig`] for a bad configuration.
pub fn rectify(
    grey: &GrayImage,
    quad: &Quad,
    letter_height_px: f32,
    polarity: Polarity,
    cfg: &RectifyConfig,
) -> Result<GrayImage, TextError> {
    if !(cfg.letter_height_px >= 4.0) || !cfg.letter_height_px.is_finite() {
        return Err(TextError::InvalidConfig {
            field: "RectifyConfig::letter_height_px".into(),
            reason: "must be finite and ≥ 4 px".into(),
        });
    }
    if !(cfg.margin >= 0.0) || !cfg.margin.is_finite() || cfg.max_side_px < 16 {
        return Err(TextError::InvalidConfig {
            field: "RectifyConfig::margin / max_side_px".into(),
            reason: "margin must be finite and ≥ 0, max_side_px ≥ 16".into(),
        });
    }
    if grey.width() == 0 || grey.height() == 0 {
        return Err(TextError::InvalidInput("the image is empty".into()));
    }
    if !quad.is_finite() || !(quad.area() > 1.0) {
        return Err(TextError::InvalidInput(format!(
            "degenerate quadrilateral {:?}",
            quad.corners
        )));
    }
    if !(letter_height_px > 0.0) || !letter_height_px.is_finite() {
        return Err(TextError::InvalidInput(format!(
            "letter height {letter_height_px} px is not positive"
        )));
    }
    let mut scale = cfg.letter_height_px / letter_height_px;
    let longest = quad.length().max(quad.height()) * scale;
    if longest > cfg.max_side_px as f32 {
        scale *= cfg.max_side_px as f32 / longest;
    }
    let margin = (cfg.margin * letter_height_px * scale).round();
    let (w, h) = (
        (quad.length() * scale).round().max(1.0),
        (quad.height() * scale).round().max(1.0),
    );
    let (ow, oh) = ((w + 2.0 * margin) as u32, (h + 2.0 * margin) as u32);
    let [a, b, c, d] = quad.corners;
    let to = [
        (margin, margin),
        (margin + w, margin),
        (margin + w, margin + h),
        (margin, margin + h),
    ];
    let projection = Projection::from_control_points(
        [(a[0], a[1]), (b[0], b[1]), (c[0], c[1]), (d[0], d[1])],
        to,
    )
    .ok_or_else(|| TextError::InvalidInput("the quadrilateral has no projective map".into()))?;
    let mut out = GrayImage::new(ow, oh);
    warp_into(
        grey,
        projection,
        Interpolation::Bilinear,
        Border::Replicate,
        &mut out,
    );
    if polarity == Polarity::LightOnDark {
        image::imageops::invert(&mut out);
    }
    // Stretch the line's contrast, then paint the margin with its paper.
    let (x0, y0, x1, y1) = (
        margin as u32,
        margin as u32,
        margin as u32 + w as u32,
        margin as u32 + h as u32,
    );
    let mut hist = [0u32; 256];
    for y in y0..y1.min(oh) {
        for x in x0..x1.min(ow) {
            hist[out.get_pixel(x, y)[0] as usize] += 1;
        }
    }
    let total: u32 = hist.iter().sum();
    let percentile = |q: f32| {
        let target = (q * total as f32) as u32;
        let mut acc = 0;
        for (v, &n) in hist.iter().enumerate() {
            acc += n;
            if acc > target {
                return v as f32;
            }
        }
        255.0
    };
    let (lo, hi) = (percentile(0.02), percentile(0.98));
    let span = (hi - lo).max(1.0);
    for (x, y, p) in out.enumerate_pixels_mut() {
        let inside = x >= x0 && x < x1 && y >= y0 && y < y1;
        p.0[0] = if inside {
            ((f32::from(p.0[0]) - lo) / span * 255.0)
                .round()
                .clamp(0.0, 255.0) as u8
        } else {
            255
        };
    }
    Ok(out)
}

/// `image` turned a half turn (to read a line that was upside down).
pub fn turned(image: &GrayImage) -> GrayImage {
    let mut out = image.clone();
    image::imageops::rotate180_in_place(&mut out);
    out
}
