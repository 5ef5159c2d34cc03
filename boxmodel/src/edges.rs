//! # Canny edges fast enough to track at 30 Hz (thesis 6.4.2.2)
//!
//! `edgefit` (eq. 6.6) matches the model's edge points with the edgels of a
//! Canny filter and their gradient directions. `imageproc::edges::canny`
//! is the reference implementation and [`crate::outline`] uses it, but on
//! one core it takes about 23 ms for a 640x480 image (and its Sobel filters
//! another 6 ms each, for the directions it does not return), which leaves
//! nothing of a 33 ms frame for the tracker's search. This module is the
//! same algorithm written for speed: a separable Gaussian blur in integer
//! arithmetic, one Sobel pass that keeps both gradients (returned, so the
//! edgel directions cost nothing more), non-maximum suppression along the
//! gradient quantised to 4 directions, and hysteresis by a stack. The
//! thresholds are on imageproc's scale (the Sobel magnitude of the blurred
//! image), so a configuration means the same with either;
//! `tests/edges.rs` checks the two agree on the edgels, and `benches/track.rs`
//! times them side by side.
//!
//! ```
//! use amb_boxmodel::edges::canny;
//! use image::{GrayImage, Luma};
//! // A vertical step from 60 to 160 at column 20.
//! let img = GrayImage::from_fn(40, 30, |u, _| Luma([if u < 20 { 60 } else { 160 }]));
//! let e = canny(&img, 1.4, 15.0, 40.0);
//! let row: Vec<u32> = (0..40).filter(|&u| e.is_edge(u, 15)).collect();
//! assert!(row == vec![19] || row == vec![20], "{row:?}");
//! ```

use image::{GrayImage, RgbImage};

/// The result of [`canny`]: edgels and the Sobel gradients of the blurred
/// image (imageproc's scale), row-major.
#[derive(Debug, Clone)]
pub struct Edges {
    width: u32,
    height: u32,
    edge: Vec<bool>,
    gx: Vec<f32>,
    gy: Vec<f32>,
}

impl Edges {
    /// Image width (pixels).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height (pixels).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Whether pixel (u, v) is an edgel (`false` outside the image).
    pub fn is_edge(&self, u: u32, v: u32) -> bool {
        u < self.width && v < self.height && self.edge[(v * self.width + u) as usize]
    }

    /// The Sobel gradient (x, y) of the blurred image at (u, v).
    pub fn gradient(&self, u: u32, v: u32) -> Option<(f32, f32)> {
        (u < self.width && v < self.height).then(|| {
            let i = (v * self.width + u) as usize;
            (self.gx[i], self.gy[i])
        })
    }

    /// Edgel flags, row-major.
    pub fn edgels(&self) -> &[bool] {
        &self.edge
    }

    /// The x gradients, row-major.
    pub fn gx(&self) -> &[f32] {
        &self.gx
    }

    /// The y gradients, row-major.
    pub fn gy(&self) -> &[f32] {
        &self.gy
    }
}

/// Canny edge detection (Canny 1986): Gaussian blur of standard deviation
/// `sigma` (pixels; imageproc uses 1.4), Sobel gradients, non-maximum
/// suppression, hysteresis between `low` and `high` (Sobel magnitude,
/// imageproc's scale, at most about 1140). Pixels within 1 of the border
/// are never edgels. An image smaller than 3x3 has none.
pub fn canny(image: &GrayImage, sigma: f32, low: f32, high: f32) -> Edges {
    let (w, h) = image.dimensions();
    canny_planes(&[image.as_raw()], w, h, sigma, low, high)
}

/// [`canny`] on a colour image: at each pixel the gradient of the channel
/// (R, G or B) where it is strongest. A dark blue card on a dark green
/// table differs little in luminance but much in colour; this finds its
/// edges where the luminance's Canny misses them.
pub fn canny_colour(image: &RgbImage, sigma: f32, low: f32, high: f32) -> Edges {
    let (w, h) = image.dimensions();
    let raw = image.as_raw();
    let channels: Vec<Vec<u8>> = (0..3)
        .map(|c| raw.iter().skip(c).step_by(3).copied().collect())
        .collect();
    let refs: Vec<&[u8]> = channels.iter().map(|c| c.as_slice()).collect();
    canny_planes(&refs, w, h, sigma, low, high)
}

/// [`canny`] on several planes of one image (row-major, `w` × `h` bytes
/// each, e.g. the channels of a colour image): at each pixel the gradient
/// of the plane where it is strongest. No plane, or a plane of another
/// size, gives no edgels.
pub fn canny_planes(channels: &[&[u8]], w: u32, h: u32, sigma: f32, low: f32, high: f32) -> Edges {
    let n = w as usize * h as usize;
    let mut out = Edges {
        width: w,
        height: h,
        edge: vec![false; n],
        gx: vec![0.0; n],
        gy: vec![0.0; n],
    };
    if w < 3 || h < 3 || channels.is_empty() || channels.iter().any(|c| c.len() != n) {
        return out;
    }
    let (w, h) = (w as usize, h as usize);
    let mut mag = vec![0.0f32; n];
    for channel in channels {
        let blurred = blur(channel, w, h, sigma);
        for y in 1..h - 1 {
            let (r0, r1, r2) = ((y - 1) * w, y * w, (y + 1) * w);
            for x in 1..w - 1 {
                let p = |r: usize, dx: usize| blurred[r + x + dx - 1];
                let gx =
                    (p(r0, 2) + 2.0 * p(r1, 2) + p(r2, 2)) - (p(r0, 0) + 2.0 * p(r1, 0) + p(r2, 0));
                let gy =
                    (p(r2, 0) + 2.0 * p(r2, 1) + p(r2, 2)) - (p(r0, 0) + 2.0 * p(r0, 1) + p(r0, 2));
                let i = r1 + x;
                let m = (gx * gx + gy * gy).sqrt();
                if m > mag[i] {
                    out.gx[i] = gx;
                    out.gy[i] = gy;
                    mag[i] = m;
                }
            }
        }
    }
    // Non-maximum suppression across the edge, the gradient direction
    // quantised to 0°, 45°, 90°, 135°.
    let tan22 = 0.414_213_57f32;
    let mut strong = Vec::new();
    let mut candidate = vec![false; n];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = y * w + x;
            let m = mag[i];
            if m < low {
                continue;
            }
            let (gx, gy) = (out.gx[i], out.gy[i]);
            let (ax, ay) = (gx.abs(), gy.abs());
            let (a, b) = if ay <= tan22 * ax {
                (mag[i - 1], mag[i + 1])
            } else if ax <= tan22 * ay {
                (mag[i - w], mag[i + w])
            } else if (gx > 0.0) == (gy > 0.0) {
                (mag[i - w - 1], mag[i + w + 1])
            } else {
                (mag[i - w + 1], mag[i + w - 1])
            };
            if m >= a && m >= b {
                candidate[i] = true;
                if m >= high {
                    strong.push(i);
                }
            }
        }
    }
    // Hysteresis: grow from the strong edgels through 8-connected
    // candidates.
    while let Some(i) = strong.pop() {
        if out.edge[i] {
            continue;
        }
        out.edge[i] = true;
        let (x, y) = (i % w, i / w);
        for dy in [-1isize, 0, 1] {
            for dx in [-1isize, 0, 1] {
                let (nx, ny) = (x as isize + dx, y as isize + dy);
                if nx < 1 || ny < 1 || nx >= w as isize - 1 || ny >= h as isize - 1 {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if candidate[j] && !out.edge[j] {
                    strong.push(j);
                }
            }
        }
    }
    out
}

/// Separable Gaussian blur (kernel radius ⌈3σ⌉, borders clamped), in f32.
fn blur(src: &[u8], w: usize, h: usize, sigma: f32) -> Vec<f32> {
    let sigma = if sigma.is_finite() && sigma > 0.0 {
        sigma
    } else {
        1e-3
    };
    let r = (3.0 * sigma).ceil().max(1.0) as usize;
    let mut k: Vec<f32> = (0..=2 * r)
        .map(|i| {
            let d = i as f32 - r as f32;
            (-d * d / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    let s: f32 = k.iter().sum();
    for v in &mut k {
        *v /= s;
    }
    // Rows.
    let mut tmp = vec![0.0f32; w * h];
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        let out = &mut tmp[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            let mut acc = 0.0;
            if x >= r && x + r < w {
                for (j, kv) in k.iter().enumerate() {
                    acc += kv * row[x + j - r] as f32;
                }
            } else {
                for (j, kv) in k.iter().enumerate() {
                    let xx = (x + j).saturating_sub(r).min(w - 1);
                    acc += kv * row[xx] as f32;
                }
            }
            *o = acc;
        }
    }
    // Columns, a row at a time (cache friendly).
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        let o = &mut out[y * w..(y + 1) * w];
        for (j, kv) in k.iter().enumerate() {
            let yy = (y + j).saturating_sub(r).min(h - 1);
            let src_row = &tmp[yy * w..(yy + 1) * w];
            for (ov, sv) in o.iter_mut().zip(src_row) {
                *ov += kv * sv;
            }
        }
    }
    out
}
