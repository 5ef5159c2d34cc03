//! Test images of printed text: lines rendered from a TrueType font
//! (DejaVu Sans, vendored in hw/sim/assets/fonts) with ab_glyph, rotated,
//! over a coloured background, with seeded sensor noise. Independent of the
//! simulator, so these tests pin the detector alone.
#![allow(dead_code)]

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use image::{GrayImage, RgbImage};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

pub const SANS: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../hw/sim/assets/fonts/DejaVuSans.ttf"
));

/// One line of text to draw.
#[derive(Clone, Debug)]
pub struct Line {
    pub text: &'static str,
    /// Font size (em), pixels.
    pub size_px: f32,
    /// Centre of the line's box, pixels.
    pub centre: [f32; 2],
    /// Reading direction, degrees from +x towards +y (image down).
    pub angle_deg: f32,
    pub ink: [u8; 3],
}

/// Where a drawn line's ink box is: centre, direction, length and height
/// (pixels, degrees).
#[derive(Clone, Debug)]
pub struct Truth {
    pub centre: [f32; 2],
    pub angle_deg: f32,
    pub length: f32,
    pub height: f32,
}

/// Coverage (0..1) of a horizontal line of text, and its size.
fn rasterise(text: &str, size_px: f32) -> (Vec<f32>, usize, usize) {
    let font = FontRef::try_from_slice(SANS).expect("the vendored font parses");
    let scaled = font.as_scaled(PxScale::from(size_px));
    let ascent = scaled.ascent();
    let height = (scaled.ascent() - scaled.descent()).ceil() as usize + 2;
    let mut glyphs = Vec::new();
    let mut x = 1.0f32;
    let mut last = None;
    for ch in text.chars() {
        let id = font.glyph_id(ch);
        if let Some(prev) = last {
            x += scaled.kern(prev, id);
        }
        glyphs.push(id.with_scale_and_position(PxScale::from(size_px), point(x, ascent + 1.0)));
        x += scaled.h_advance(id);
        last = Some(id);
    }
    let width = x.ceil() as usize + 2;
    let mut cov = vec![0.0f32; width * height];
    for g in glyphs {
        if let Some(outlined) = font.outline_glyph(g) {
            let b = outlined.px_bounds();
            outlined.draw(|gx, gy, c| {
                let (px, py) = (b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32);
                if px >= 0 && py >= 0 && (px as usize) < width && (py as usize) < height {
                    let v = &mut cov[py as usize * width + px as usize];
                    *v = (*v + c).min(1.0);
                }
            });
        }
    }
    (cov, width, height)
}

/// Draws `lines` over `background` (w x h) and adds Gaussian-like noise of
/// standard deviation `noise` levels. Returns the image and each line's
/// ink box.
pub fn page(
    w: u32,
    h: u32,
    background: impl Fn(u32, u32) -> [u8; 3],
    lines: &[Line],
    noise: f32,
    seed: u64,
) -> (RgbImage, Vec<Truth>) {
    let mut img = RgbImage::from_fn(w, h, |x, y| image::Rgb(background(x, y)));
    let mut truths = Vec::new();
    for line in lines {
        let (cov, lw, lh) = rasterise(line.text, line.size_px);
        // Ink bounds in the line's own raster.
        let (mut x0, mut y0, mut x1, mut y1) = (lw, lh, 0, 0);
        for y in 0..lh {
            for x in 0..lw {
                if cov[y * lw + x] > 0.5 {
                    (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                }
            }
        }
        let (icx, icy) = (0.5 * (x0 + x1 + 1) as f32, 0.5 * (y0 + y1 + 1) as f32);
        let a = line.angle_deg.to_radians();
        let (ca, sa) = (a.cos(), a.sin());
        // Image point → raster point: rotate back about the centre.
        let reach = (lw.max(lh) as f32) * 0.75 + 2.0;
        let [cx, cy] = line.centre;
        for y in (cy - reach).max(0.0) as u32..((cy + reach) as u32).min(h) {
            for x in (cx - reach).max(0.0) as u32..((cx + reach) as u32).min(w) {
                let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                let (u, v) = (
                    dx * ca + dy * sa + icx - 0.5,
                    -dx * sa + dy * ca + icy - 0.5,
                );
                let (u0, v0) = (u.floor(), v.floor());
                if u0 < 0.0 || v0 < 0.0 || u0 as usize + 1 >= lw || v0 as usize + 1 >= lh {
                    continue;
                }
                let (fu, fv) = (u - u0, v - v0);
                let at = |i: usize, j: usize| cov[j * lw + i];
                let (i, j) = (u0 as usize, v0 as usize);
                let c = at(i, j) * (1.0 - fu) * (1.0 - fv)
                    + at(i + 1, j) * fu * (1.0 - fv)
                    + at(i, j + 1) * (1.0 - fu) * fv
                    + at(i + 1, j + 1) * fu * fv;
                if c > 0.0 {
                    let p = img.get_pixel_mut(x, y);
                    for k in 0..3 {
                        p[k] = (p[k] as f32 * (1.0 - c) + line.ink[k] as f32 * c).round() as u8;
                    }
                }
            }
        }
        truths.push(Truth {
            centre: line.centre,
            angle_deg: line.angle_deg,
            length: (x1 - x0 + 1) as f32,
            height: (y1 - y0 + 1) as f32,
        });
    }
    if noise > 0.0 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        for p in img.pixels_mut() {
            for k in 0..3 {
                // Sum of 4 uniforms: near-Gaussian, σ = noise.
                let u: f32 = (0..4)
                    .map(|_| rng.next_u32() as f32 / u32::MAX as f32 - 0.5)
                    .sum::<f32>();
                p[k] = (p[k] as f32 + u * noise * 3.0f32.sqrt())
                    .round()
                    .clamp(0.0, 255.0) as u8;
            }
        }
    }
    (img, truths)
}

pub fn grey(img: &RgbImage) -> GrayImage {
    image::imageops::grayscale(img)
}
