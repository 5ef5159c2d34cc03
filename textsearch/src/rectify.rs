//! Rectification (thesis 7.3.1.3): each text quadrilateral is mapped to a
//! horizontal rectangle for the OCR engine.
//!
//! The quadrilateral's corners go to the corners of a rectangle whose
//! height puts the line's letters at [`RectifyConfig::letter_height_px`]
//! (Tesseract reads best with letters some 20–40 px tall) by a projective
//! warp (`imageproc`), bilinear. Bright print on dark is inverted, so the
//! engine always sees dark ink on light paper.
//!
//! With the line's ink level (its letters' MSER threshold,
//! [`crate::TextLine::ink_level`]) the line is *binarised* at that level
//! and ink that touches the rectangle's border (a letter cut by the image
//! edge, the object's silhouette, a neighbouring line) is removed: the
//! letters' own threshold is immune to the shading and glare that
//! mislead a global threshold, and Tesseract reads clean ink far better.
//! The line's level is its letters' median; a letter whose own threshold
//! was lower (the paper darkening towards a can's outline, a letter
//! touching a ring of artwork) is one at that level with what it touches,
//! and that may reach the border. So inside the removed ink the threshold
//! is lowered step by step, and pieces that come free of the border and
//! are letter-tall are kept (beyond the thesis: on the example cup this
//! read "Mountain" where the line had come out as "tain Roast").
//! Without it the contrast is stretched between the line's 2nd and 98th
//! percentiles. Either way a margin of paper is put round it (Tesseract
//! misreads letters that touch the image border, and a margin of real
//! image would bring in the neighbouring lines).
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
//! let out = rectify(&img, &quad, 10.0, Polarity::DarkOnLight, None, &cfg)?;
//! // 44 x 14 px scaled by 2, plus a 10 px margin all round.
//! assert_eq!(out.dimensions(), (88 + 20, 28 + 20));
//! assert!(out.get_pixel(54, 24)[0] < 60); // ink in the middle
//! assert!(out.get_pixel(3, 3)[0] > 200);  // paper in the margin
//! # Ok::<(), amb_textsearch::TextError>(())
//! ```

use image::{GrayImage, Luma};
use imageproc::geometric_transformations::{Border, Interpolation, Projection, warp_into_with};
use imageproc::region_labelling::{Connectivity, connected_components};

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
/// ([`crate::TextLine::letter_height_px`]), `polarity` its ink, `ink_level`
/// its letters' threshold (binarise there) or `None` (stretch contrast).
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
    ink_level: Option<u8>,
    cfg: &RectifyConfig,
) -> Result<GrayImage, TextError> {
    check(grey, cfg)?;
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
    let [a, b, c, d] = quad.corners;
    let unit = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
    let projection = Projection::from_control_points(
        unit,
        [(a[0], a[1]), (b[0], b[1]), (c[0], c[1]), (d[0], d[1])],
    )
    .ok_or_else(|| TextError::InvalidInput("the quadrilateral has no projective map".into()))?;
    rectify_mapped(
        grey,
        [quad.length(), quad.height()],
        letter_height_px,
        polarity,
        ink_level,
        cfg,
        |s, t| projection * (s, t),
    )
}

/// The configuration and image checks shared by [`rectify`] and
/// [`rectify_mapped`].
fn check(grey: &GrayImage, cfg: &RectifyConfig) -> Result<(), TextError> {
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
    Ok(())
}

/// As [`rectify`], for a line that does not lie on a plane: `map` takes
/// a point of the line's rectangle, `s` along it and `t` across it (each
/// 0 to 1, from the corner where the line starts), to its pixel in
/// `grey`. `size_px` is the line's length and height as if seen squarely
/// at the scale of `letter_height_px` (pixels of `grey`): the output keeps
/// its proportions. Used to unroll a line printed round a can
/// ([`crate::round::RoundSurface`]), whose letters a projective warp
/// leaves curved and squeezed towards the can's outline.
///
/// # Errors
/// As [`rectify`], for a size that is not positive and finite.
pub fn rectify_mapped(
    grey: &GrayImage,
    size_px: [f32; 2],
    letter_height_px: f32,
    polarity: Polarity,
    ink_level: Option<u8>,
    cfg: &RectifyConfig,
    map: impl Fn(f32, f32) -> (f32, f32) + Send + Sync,
) -> Result<GrayImage, TextError> {
    check(grey, cfg)?;
    let [length, height] = size_px;
    if !(length > 0.0 && height > 0.0 && length.is_finite() && height.is_finite()) {
        return Err(TextError::InvalidInput(format!(
            "line size {size_px:?} px is not positive"
        )));
    }
    if !(letter_height_px > 0.0) || !letter_height_px.is_finite() {
        return Err(TextError::InvalidInput(format!(
            "letter height {letter_height_px} px is not positive"
        )));
    }
    let mut scale = cfg.letter_height_px / letter_height_px;
    let longest = length.max(height) * scale;
    if longest > cfg.max_side_px as f32 {
        scale *= cfg.max_side_px as f32 / longest;
    }
    let margin = (cfg.margin * letter_height_px * scale).round();
    let (w, h) = (
        (length * scale).round().max(1.0),
        (height * scale).round().max(1.0),
    );
    let (ow, oh) = ((w + 2.0 * margin) as u32, (h + 2.0 * margin) as u32);
    let mut out = GrayImage::new(ow, oh);
    warp_into_with(
        grey,
        |x, y| map((x - margin) / w, (y - margin) / h),
        Interpolation::Bilinear,
        Border::Replicate,
        &mut out,
    );
    let (x0, y0) = (margin as u32, margin as u32);
    let (x1, y1) = ((x0 + w as u32).min(ow), (y0 + h as u32).min(oh));
    if let Some(level) = ink_level {
        binarise(
            &mut out,
            level,
            polarity,
            [x0, y0, x1, y1],
            cfg.letter_height_px,
        );
        return Ok(out);
    }
    if polarity == Polarity::LightOnDark {
        image::imageops::invert(&mut out);
    }
    // Stretch the line's contrast, then paint the margin with its paper.
    let mut hist = [0u32; 256];
    for y in y0..y1 {
        for x in x0..x1 {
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

/// Ink (black) where `out` is on the ink side of `level` inside `rect`
/// (`[x0, y0, x1, y1)`), paper (white) elsewhere, without the ink
/// components that touch the rectangle's border. Letters that such a
/// component swallowed at `level` (a letter where the paper darkens
/// towards an outline, or one that touches a ring of artwork: its own
/// threshold was below the line's) are taken back: inside what was
/// dropped the threshold is lowered in [`DESCENT_STEPS`] steps towards
/// its darkest ink, and pieces that come free of the border and are at
/// least [`MIN_FREED_HEIGHT`] of `letter_px` (the output letter height)
/// tall are kept.
fn binarise(out: &mut GrayImage, level: u8, polarity: Polarity, rect: [u32; 4], letter_px: f32) {
    let (w, h) = out.dimensions();
    let [x0, y0, x1, y1] = rect;
    // Ink darkness, 0 at white to 255 at black, whatever the polarity.
    let darkness = |v: u8| -> f32 {
        match polarity {
            Polarity::DarkOnLight => 255.0 - f32::from(v),
            Polarity::LightOnDark => f32::from(v),
        }
    };
    let dark: Vec<f32> = out.pixels().map(|p| darkness(p.0[0])).collect();
    let inside = |i: usize| {
        let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
        x >= x0 && x < x1 && y >= y0 && y < y1
    };
    let ink: Vec<bool> = (0..dark.len())
        .map(|i| inside(i) && dark[i] >= darkness(level))
        .collect();
    // Drop the ink that reaches the rectangle's border.
    let pieces = Pieces::of(&ink, w, h, rect);
    let mut keep: Vec<bool> = (0..ink.len())
        .map(|i| ink[i] && !pieces.at_border(i))
        .collect();
    let dropped: Vec<bool> = (0..ink.len()).map(|i| ink[i] && !keep[i]).collect();
    let deepest_dropped = (0..ink.len())
        .filter(|&i| dropped[i])
        .map(|i| dark[i])
        .fold(f32::NEG_INFINITY, f32::max);
    if deepest_dropped.is_finite() {
        let from = darkness(level);
        let min_height = (MIN_FREED_HEIGHT * letter_px).max(2.0) as u32;
        for k in 1..=DESCENT_STEPS {
            let d = from + (deepest_dropped - from) * k as f32 / (DESCENT_STEPS + 1) as f32;
            let ink_k: Vec<bool> = (0..ink.len())
                .map(|i| dropped[i] && !keep[i] && dark[i] >= d)
                .collect();
            let freed = Pieces::of(&ink_k, w, h, rect);
            for i in 0..ink.len() {
                if ink_k[i] && !freed.at_border(i) && freed.height(i) >= min_height {
                    keep[i] = true;
                }
            }
        }
    }
    // Keep the grey levels (their anti-aliasing helps the OCR engine) of
    // the kept ink and the pixels next to it, stretched from the darkest
    // ink to the paper; everything else is paper.
    let near = |i: usize| {
        let (x, y) = ((i % w as usize) as i64, (i / w as usize) as i64);
        (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                let (xx, yy) = (x + dx, y + dy);
                xx >= 0
                    && yy >= 0
                    && xx < i64::from(w)
                    && yy < i64::from(h)
                    && keep[yy as usize * w as usize + xx as usize]
            })
        })
    };
    let (mut paper, mut np, mut deepest) = (0.0f64, 0u64, 0.0f32);
    for (i, p) in out.pixels().enumerate() {
        let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
        if x >= x0 && x < x1 && y >= y0 && y < y1 {
            let d = darkness(p.0[0]);
            if keep[i] {
                deepest = deepest.max(d);
            } else if !ink[i] {
                paper += f64::from(d);
                np += 1;
            }
        }
    }
    let paper = if np > 0 {
        (paper / np as f64) as f32
    } else {
        0.0
    };
    let span = (deepest - paper).max(1.0);
    let grey: Vec<u8> = out.pixels().map(|p| p.0[0]).collect();
    for (i, p) in out.pixels_mut().enumerate() {
        p.0[0] = if near(i) {
            let t = ((darkness(grey[i]) - paper) / span).clamp(0.0, 1.0);
            (255.0 * (1.0 - t)).round() as u8
        } else {
            255
        };
    }
}

/// `image` turned a half turn (to read a line that was upside down).
pub fn turned(image: &GrayImage) -> GrayImage {
    let mut out = image.clone();
    image::imageops::rotate180_in_place(&mut out);
    out
}

/// Steps of the threshold's descent in [`binarise`].
const DESCENT_STEPS: usize = 6;

/// Shortest piece [`binarise`] takes back from ink that touched the
/// border, in output letter heights: a letter, not a speck of shading.
const MIN_FREED_HEIGHT: f32 = 0.4;

/// The 4-connected pieces of a pixel set (`set`, row-major, `w` × `h`;
/// `imageproc`'s labelling): which reach the border of `rect`
/// (`[x0, y0, x1, y1)`), and how many rows each spans.
struct Pieces {
    labels: Vec<u32>,
    at_border: Vec<bool>,
    rows: Vec<(u32, u32)>,
}

impl Pieces {
    fn of(set: &[bool], w: u32, h: u32, rect: [u32; 4]) -> Self {
        let mask = GrayImage::from_fn(w, h, |x, y| {
            Luma([if set[y as usize * w as usize + x as usize] {
                255
            } else {
                0
            }])
        });
        let labels: Vec<u32> = connected_components(&mask, Connectivity::Four, Luma([0u8]))
            .pixels()
            .map(|p| p[0])
            .collect();
        let n = labels.iter().copied().max().unwrap_or(0) as usize + 1;
        let (mut at_border, mut rows) = (vec![false; n], vec![(u32::MAX, 0u32); n]);
        let [x0, y0, x1, y1] = rect;
        for (i, &l) in labels.iter().enumerate() {
            if l == 0 {
                continue;
            }
            let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
            let l = l as usize;
            at_border[l] |= x == x0 || y == y0 || x + 1 == x1 || y + 1 == y1;
            rows[l] = (rows[l].0.min(y), rows[l].1.max(y));
        }
        Self {
            labels,
            at_border,
            rows,
        }
    }

    /// Whether pixel `i` is in a piece that reaches the border.
    fn at_border(&self, i: usize) -> bool {
        let l = self.labels[i] as usize;
        l > 0 && self.at_border[l]
    }

    /// Rows spanned by pixel `i`'s piece (0 off the set).
    fn height(&self, i: usize) -> u32 {
        match self.labels[i] as usize {
            0 => 0,
            l => self.rows[l].1 + 1 - self.rows[l].0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    #[test]
    fn a_letter_in_shading_that_reaches_the_border_is_kept() {
        // Two letters (bars of ink 30) on paper 230; towards the right end
        // the paper darkens to 120, below the line's ink level 150, and
        // runs into the border: at 150 the right letter is one with the
        // shading, which touches the border. Lowering the threshold inside
        // the shading frees it; the shading itself stays paper.
        let img = GrayImage::from_fn(200, 60, |x, y| {
            let bar = (15..45).contains(&y) && ((40..50).contains(&x) || (160..170).contains(&x));
            Luma([if bar {
                30
            } else if x >= 140 {
                120
            } else {
                230
            }])
        });
        let cfg = RectifyConfig {
            letter_height_px: 30.0,
            margin: 0.0,
            ..RectifyConfig::default()
        };
        let quad = Quad::from_frame([100.0, 30.0], [1.0, 0.0], 200.0, 60.0);
        let out =
            rectify(&img, &quad, 30.0, Polarity::DarkOnLight, Some(150), &cfg).expect("rectified");
        assert_eq!(out.dimensions(), (200, 60));
        let v = |x: u32, y: u32| out.get_pixel(x, y)[0];
        assert!(v(45, 30) < 60, "left letter {}", v(45, 30));
        assert!(v(165, 30) < 60, "right letter {}", v(165, 30));
        assert_eq!(v(150, 30), 255, "shading");
        assert_eq!(v(190, 5), 255, "shading at the border");
        assert_eq!(v(100, 30), 255, "paper");
    }

    #[test]
    fn a_mapped_line_follows_its_curve() {
        // A dark band 8 px thick along a parabola, as a line round a can
        // looks from above its middle.
        let curve = |x: f32| 60.0 + 0.01 * (x - 100.0).powi(2);
        let img = GrayImage::from_fn(200, 120, |x, y| {
            let on = (40..160).contains(&x) && (y as f32 - curve(x as f32)).abs() < 4.0;
            Luma([if on { 20 } else { 230 }])
        });
        let cfg = RectifyConfig {
            letter_height_px: 16.0,
            margin: 0.0,
            ..RectifyConfig::default()
        };
        let map = |s: f32, t: f32| {
            let x = 40.0 + 120.0 * s;
            (x, curve(x) + (t - 0.5) * 16.0)
        };
        let out = rectify_mapped(
            &img,
            [120.0, 16.0],
            16.0,
            Polarity::DarkOnLight,
            None,
            &cfg,
            map,
        )
        .expect("rectified");
        assert_eq!(out.dimensions(), (120, 16));
        // Straightened: the middle rows are ink from end to end, the
        // outer rows paper.
        let mean = |y: u32| {
            (5..115)
                .map(|x| f32::from(out.get_pixel(x, y)[0]))
                .sum::<f32>()
                / 110.0
        };
        assert!(mean(8) < 60.0, "middle {}", mean(8));
        assert!(
            mean(1) > 180.0 && mean(14) > 180.0,
            "edges {} {}",
            mean(1),
            mean(14)
        );
        // The projective warp of the band's bounding box leaves it curved:
        // no row is ink from end to end.
        let quad = Quad {
            corners: [[40.0, 52.0], [160.0, 52.0], [160.0, 100.0], [40.0, 100.0]],
        };
        let flat = rectify(&img, &quad, 16.0, Polarity::DarkOnLight, None, &cfg).expect("warped");
        let full = |im: &GrayImage| {
            (0..im.height())
                .filter(|&y| (5..115).all(|x| im.get_pixel(x, y)[0] < 128))
                .count()
        };
        assert_eq!(full(&flat), 0);
        assert!(full(&out) >= 4, "mapped rows of ink {}", full(&out));
        // Bad sizes are typed errors.
        assert!(
            rectify_mapped(
                &img,
                [0.0, 16.0],
                16.0,
                Polarity::DarkOnLight,
                None,
                &cfg,
                map
            )
            .is_err()
        );
        assert!(
            rectify_mapped(
                &img,
                [f32::NAN, 16.0],
                16.0,
                Polarity::DarkOnLight,
                None,
                &cfg,
                map
            )
            .is_err()
        );
    }
}
