//! Block-matching optical flow (thesis 4.2.1; J. R. Jain and A. K. Jain,
//! "Displacement measurement and its application in interframe image
//! coding", IEEE Trans. Communications 29(12), 1981,
//! doi:10.1109/TCOM.1981.1094950).
//!
//! The grey image is divided into square blocks (8x8 in the thesis); for each
//! block the integer displacement within a square search window that
//! minimises the sum of absolute differences (SAD) into the next frame is
//! found by exhaustive search, then refined to sub-pixel by fitting a
//! quadric to the 3x3 SAD neighbourhood of the minimum. Blocks whose SAD surface is flat (no texture) or whose search window
//! leaves the image get flow zero and are flagged invalid.
//!
//! Written by hand: no maintained Rust crate does SAD block matching
//! (imageproc and the optical-flow crates implement dense or pyramidal
//! Lucas–Kanade methods, not the thesis's block matcher). The inner loop
//! runs over contiguous `u8` rows and allocates nothing per block.
//!
//! ```
//! use amb_kinid::flow::{FlowConfig, block_flow};
//! use image::{GrayImage, Luma};
//!
//! // A textured image and the same image moved 2 px right and 1 px down.
//! let texture = |x: i64, y: i64| Luma([((x * 37 + y * 91 + (x * y) % 23) % 251) as u8]);
//! let prev = GrayImage::from_fn(64, 48, |x, y| texture(x as i64, y as i64));
//! let next = GrayImage::from_fn(64, 48, |x, y| texture(x as i64 - 2, y as i64 - 1));
//! let flow = block_flow(&prev, &next, &FlowConfig::default())?;
//! let centre = flow.index(3, 2);
//! assert!(flow.valid[centre]);
//! assert!((flow.flow[centre][0] - 2.0).abs() < 0.2);
//! assert!((flow.flow[centre][1] - 1.0).abs() < 0.2);
//! # Ok::<(), amb_kinid::KinidError>(())
//! ```

use image::{GrayImage, RgbImage};

use crate::KinidError;

/// How the integer SAD minimum is refined to sub-pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SubPixel {
    /// Integer displacements only (the plain Jain & Jain search).
    Integer,
    /// A parabola through the SAD at the minimum and its two neighbours,
    /// separately along x and y.
    Parabola,
    /// A quadric `s(x, y)` fitted by least squares to the 3x3 SAD
    /// neighbourhood of the minimum; its vertex. Unlike the per-axis fit it
    /// follows valleys that run diagonally: on the textured test images its
    /// RMS error is about half that of [`SubPixel::Parabola`] (0.1 px
    /// against 0.2 px).
    Paraboloid,
}

/// Parameters of [`block_flow`].
///
/// ```
/// let c = amb_kinid::FlowConfig::default();
/// assert_eq!((c.block, c.search_radius), (8, 6));
/// assert_eq!(c.sub_pixel, amb_kinid::flow::SubPixel::Paraboloid);
/// assert_eq!(c.min_contrast, 2.0);
/// ```
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FlowConfig {
    /// Block side, pixels (thesis 4.2.1: 8x8 blocks).
    pub block: u32,
    /// Search window half-width, pixels: displacements `-r..=r` are tried on
    /// both axes. 6 px per frame is 180 px/s at 30 Hz, well above the image
    /// speed of a small wrist wave.
    pub search_radius: u32,
    /// Sub-pixel refinement of the integer minimum.
    pub sub_pixel: SubPixel,
    /// Texture test, grey levels per pixel: a block is valid only if the
    /// mean SAD over its search window exceeds the minimum SAD by at least
    /// this much per block pixel. A flat SAD surface (a blank wall) cannot
    /// tell displacements apart; sensor noise alone gives about 0.1.
    pub min_contrast: f32,
}

impl Default for FlowConfig {
    fn default() -> Self {
        Self {
            block: 8,
            search_radius: 6,
            sub_pixel: SubPixel::Paraboloid,
            min_contrast: 2.0,
        }
    }
}

impl FlowConfig {
    /// Checks that the block and window are usable.
    pub fn validate(&self) -> Result<(), KinidError> {
        if !(2..=64).contains(&self.block) {
            return Err(KinidError::InvalidConfig {
                field: "FlowConfig::block",
                value: self.block.to_string(),
                reason: "must be in 2..=64 pixels",
            });
        }
        if !(1..=32).contains(&self.search_radius) {
            return Err(KinidError::InvalidConfig {
                field: "FlowConfig::search_radius",
                value: self.search_radius.to_string(),
                reason: "must be in 1..=32 pixels",
            });
        }
        if !(self.min_contrast.is_finite() && self.min_contrast >= 0.0) {
            return Err(KinidError::InvalidConfig {
                field: "FlowConfig::min_contrast",
                value: self.min_contrast.to_string(),
                reason: "must be finite and non-negative",
            });
        }
        Ok(())
    }
}

/// The flow of one frame pair on the block grid.
///
/// Block `(bx, by)` covers pixels `bx*block .. (bx+1)*block` by
/// `by*block .. (by+1)*block`; the blocks are stored row-major
/// ([`BlockFlow::index`]). Pixels right of and below the last whole block
/// are not covered.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockFlow {
    /// Blocks per row.
    pub blocks_x: u32,
    /// Block rows.
    pub blocks_y: u32,
    /// Block side, pixels.
    pub block: u32,
    /// Displacement of each block's content from the first frame to the
    /// second, pixels per frame, x right and y down; `[0, 0]` where invalid.
    pub flow: Vec<[f32; 2]>,
    /// Whether the block had texture and its whole search window lay inside
    /// the image.
    pub valid: Vec<bool>,
}

impl BlockFlow {
    /// Row-major index of block `(bx, by)`.
    #[inline]
    pub fn index(&self, bx: u32, by: u32) -> usize {
        by as usize * self.blocks_x as usize + bx as usize
    }

    /// Number of blocks, `blocks_x * blocks_y`.
    pub fn len(&self) -> usize {
        self.flow.len()
    }

    /// Whether the grid has no blocks (never true for a [`block_flow`]
    /// result).
    pub fn is_empty(&self) -> bool {
        self.flow.is_empty()
    }

    /// Number of valid blocks.
    pub fn valid_count(&self) -> usize {
        self.valid.iter().filter(|&&v| v).count()
    }
}

/// Grey level of a colour image: integer BT.601 luma
/// `(77 R + 150 G + 29 B) / 256`.
pub fn luma(image: &RgbImage) -> GrayImage {
    let (w, h) = image.dimensions();
    let data = image
        .as_raw()
        .chunks_exact(3)
        .map(|p| ((77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32) >> 8) as u8)
        .collect();
    // The buffer has exactly w*h pixels by construction.
    GrayImage::from_raw(w, h, data).unwrap_or_else(|| GrayImage::new(w, h))
}

/// Adds to `acc[j]` the SAD between the `j`-th `block`-pixel pieces of rows
/// `a` and `b`.
#[inline]
fn add_row_sads(a: &[u8], b: &[u8], block: usize, acc: &mut [u32]) {
    #[inline(always)]
    fn piece_sad(x: &[u8], y: &[u8]) -> u32 {
        x.iter()
            .zip(y)
            .map(|(&p, &q)| (p as i32 - q as i32).abs())
            .sum::<i32>() as u32
    }
    /// Fixed-width pieces, which the compiler turns into one SAD
    /// instruction each.
    #[inline(always)]
    fn fixed<const B: usize>(a: &[u8], b: &[u8], acc: &mut [u32]) {
        let (a, b) = (a.as_chunks::<B>().0, b.as_chunks::<B>().0);
        for ((acc, x), y) in acc.iter_mut().zip(a).zip(b) {
            *acc += piece_sad(x, y);
        }
    }
    match block {
        8 => fixed::<8>(a, b, acc),
        16 => fixed::<16>(a, b, acc),
        _ => {
            let pieces = a.chunks_exact(block).zip(b.chunks_exact(block));
            for (acc, (x, y)) in acc.iter_mut().zip(pieces) {
                *acc += piece_sad(x, y);
            }
        }
    }
}

/// Vertex offset of the parabola through `(-1, m)`, `(0, c)`, `(1, p)`;
/// zero where the three points are not convex.
#[inline]
fn parabola_offset(m: f32, c: f32, p: f32) -> f32 {
    let curvature = m - 2.0 * c + p;
    if curvature <= 0.0 {
        return 0.0;
    }
    0.5 * (m - p) / curvature
}

/// Sub-pixel offset of the SAD minimum at `(ix, iy)` of the `side` x `side`
/// surface, each axis clamped to ±0.5 px; zero where the minimum lies on the
/// window's edge or the fit is not convex.
fn refine(surface: &[u32], side: usize, ix: usize, iy: usize, mode: SubPixel) -> [f32; 2] {
    if mode == SubPixel::Integer || ix == 0 || iy == 0 || ix + 1 == side || iy + 1 == side {
        return [0.0, 0.0];
    }
    let at = |dx: usize, dy: usize| surface[(iy + dy - 1) * side + ix + dx - 1] as f32;
    let offset = match mode {
        SubPixel::Integer => [0.0, 0.0],
        SubPixel::Parabola => [
            parabola_offset(at(0, 1), at(1, 1), at(2, 1)),
            parabola_offset(at(1, 0), at(1, 1), at(1, 2)),
        ],
        SubPixel::Paraboloid => {
            // Least squares on the 3x3 grid x, y ∈ {-1, 0, 1}:
            // s ≈ a + gx x + gy y + hxx x²/2 + hxy x y + hyy y²/2.
            let (mut gx, mut gy, mut hxx, mut hyy) = (0.0, 0.0, 0.0, 0.0);
            for k in 0..3 {
                gx += at(2, k) - at(0, k);
                gy += at(k, 2) - at(k, 0);
                hxx += at(2, k) + at(0, k) - 2.0 * at(1, k);
                hyy += at(k, 2) + at(k, 0) - 2.0 * at(k, 1);
            }
            let hxy = (at(2, 2) + at(0, 0) - at(2, 0) - at(0, 2)) / 4.0;
            let (gx, gy, hxx, hyy) = (gx / 6.0, gy / 6.0, hxx / 3.0, hyy / 3.0);
            // Vertex: H [x y]ᵀ = −g, with H positive definite.
            let det = hxx * hyy - hxy * hxy;
            if hxx <= 0.0 || det <= 0.0 {
                return [0.0, 0.0];
            }
            [(-hyy * gx + hxy * gy) / det, (hxy * gx - hxx * gy) / det]
        }
    };
    offset.map(|o| o.clamp(-0.5, 0.5))
}

/// Block-matching optical flow from `prev` to `next` (thesis 4.2.1).
///
/// For each whole block of `prev`, every integer displacement in
/// `-r..=r` x `-r..=r` is scored by its SAD into `next` and the smallest
/// wins (ties go to the smaller displacement, so a static scene gives
/// exactly zero); [`FlowConfig::sub_pixel`] then refines it unless the
/// match is exact.
///
/// # Returns
/// A [`BlockFlow`] on the grid of whole blocks. Blocks whose search window
/// leaves the image, or whose SAD surface is flat (see
/// [`FlowConfig::min_contrast`]), have flow `[0, 0]` and `valid = false`.
///
/// # Errors
/// [`KinidError::InvalidConfig`] for a bad configuration,
/// [`KinidError::InvalidInput`] when the images differ in size or are
/// smaller than one block.
///
/// # Performance
/// `(2r+1)²·block²` absolute differences per block: about 52 M for a
/// 640x480 frame with the defaults. The search runs one displacement at a
/// time over a whole block row, one SAD instruction per 8-pixel piece:
/// about 11 ms per frame in release on one core of the 2-core build
/// machine (the block-by-block search took 25 ms); see the `flow_speed`
/// test, run with `--release -- --ignored`.
pub fn block_flow(
    prev: &GrayImage,
    next: &GrayImage,
    config: &FlowConfig,
) -> Result<BlockFlow, KinidError> {
    config.validate()?;
    if prev.dimensions() != next.dimensions() {
        return Err(KinidError::InvalidInput {
            stage: "block flow",
            reason: format!(
                "frame sizes differ: {:?} then {:?}",
                prev.dimensions(),
                next.dimensions()
            ),
        });
    }
    let (w, h) = prev.dimensions();
    let block = config.block;
    if w < block || h < block {
        return Err(KinidError::InvalidInput {
            stage: "block flow",
            reason: format!("{w}x{h} image is smaller than one {block}x{block} block"),
        });
    }
    let (blocks_x, blocks_y) = (w / block, h / block);
    let n = blocks_x as usize * blocks_y as usize;
    let mut flow = vec![[0.0f32; 2]; n];
    let mut valid = vec![false; n];

    let r = config.search_radius as usize;
    let bs = block as usize;
    // Blocks whose whole search window lies inside the image:
    // bx·block ≥ r and bx·block + block + r ≤ width (same for y).
    let first = r.div_ceil(bs);
    let last = |extent: u32| (extent as usize).checked_sub(r + bs).map(|m| m / bs);
    let (Some(last_x), Some(last_y)) = (last(w), last(h)) else {
        return Ok(BlockFlow {
            blocks_x,
            blocks_y,
            block,
            flow,
            valid,
        });
    };
    if first > last_x || first > last_y {
        return Ok(BlockFlow {
            blocks_x,
            blocks_y,
            block,
            flow,
            valid,
        });
    }
    let (cols, x_lo) = (last_x - first + 1, first * bs);
    let span = cols * bs;
    let side = 2 * r + 1;
    let stride = w as usize;
    let (pa, pb) = (prev.as_raw().as_slice(), next.as_raw().as_slice());
    let min_gap = config.min_contrast * (bs * bs) as f32;
    // Reused for every block row: the SAD of every block of the row at
    // every displacement, displacement-major (`sums[k * cols + j]`), and the
    // surface of one block.
    // Block rows are independent: two threads (the machines amb targets
    // have at least two cores) take half of them each, with their own
    // buffers, writing disjoint rows of the result.
    let row_len = blocks_x as usize;
    let rows = |range: std::ops::Range<usize>, flow: &mut [[f32; 2]], valid: &mut [bool]| {
        let mut sums = vec![0u32; side * side * cols];
        let mut surface = vec![0u32; side * side];
        let base = range.start;
        for by in range {
            let y0 = by * bs;
            // One displacement at a time over the whole block row: contiguous
            // rows, each block's piece summed in one instruction (`psadbw` on
            // x86). Measured 2x faster than searching block by block.
            for dy in 0..side {
                for dx in 0..side {
                    let k = dy * side + dx;
                    let acc = &mut sums[k * cols..(k + 1) * cols];
                    acc.fill(0);
                    for row in 0..bs {
                        let a0 = (y0 + row) * stride + x_lo;
                        let b0 = (y0 + row + dy - r) * stride + x_lo + dx - r;
                        add_row_sads(&pa[a0..a0 + span], &pb[b0..b0 + span], bs, acc);
                    }
                }
            }
            for j in 0..cols {
                for (k, s) in surface.iter_mut().enumerate() {
                    *s = sums[k * cols + j];
                }
                let surface = surface.as_slice();
                // Smallest SAD; ties go to the smaller displacement.
                let mut best = (u32::MAX, 0usize, usize::MAX);
                let mut total = 0u64;
                for (k, &s) in surface.iter().enumerate() {
                    total += s as u64;
                    let (ix, iy) = (k % side, k / side);
                    let d2 = ix.abs_diff(r).pow(2) + iy.abs_diff(r).pow(2);
                    if s < best.0 || (s == best.0 && d2 < best.2) {
                        best = (s, k, d2);
                    }
                }
                let mean = total as f32 / surface.len() as f32;
                if mean - (best.0 as f32) < min_gap {
                    continue;
                }
                let (ix, iy) = (best.1 % side, best.1 / side);
                let mut f = [ix as f32 - r as f32, iy as f32 - r as f32];
                if best.0 > 0 {
                    // (An exact match is an integer displacement.)
                    let [ox, oy] = refine(surface, side, ix, iy, config.sub_pixel);
                    f = [f[0] + ox, f[1] + oy];
                }
                let i = (by - base) * row_len + first + j;
                flow[i] = f;
                valid[i] = true;
            }
        }
    };
    let mid = first + (last_y + 1 - first) / 2;
    let (flow_a, flow_b) = flow.split_at_mut(mid * row_len);
    let (valid_a, valid_b) = valid.split_at_mut(mid * row_len);
    std::thread::scope(|scope| {
        scope.spawn(|| rows(mid..last_y + 1, flow_b, valid_b));
        rows(
            first..mid,
            &mut flow_a[first * row_len..],
            &mut valid_a[first * row_len..],
        );
    });
    Ok(BlockFlow {
        blocks_x,
        blocks_y,
        block,
        flow,
        valid,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A smooth random texture (sum of random sinusoids, periods 6–40 px),
    /// evaluated at real coordinates so that it can be shifted by fractions
    /// of a pixel.
    pub(super) struct Texture(Vec<[f32; 4]>);

    impl Texture {
        /// 24 sinusoids of random direction and phase with periods of
        /// 5–14 px: structure in both directions inside every 8x8 block
        /// (a smoother texture is locally linear, and block matching
        /// cannot tell shifts along its iso-lines apart).
        pub(super) fn new(seed: u64) -> Self {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            Self(
                (0..24)
                    .map(|_| {
                        let period = rng.random_range(5.0f32..14.0);
                        let angle = rng.random_range(0.0f32..std::f32::consts::TAU);
                        let k = std::f32::consts::TAU / period;
                        let phase = rng.random_range(0.0..std::f32::consts::TAU);
                        [k * angle.cos(), k * angle.sin(), phase, 1.0]
                    })
                    .collect(),
            )
        }

        pub(super) fn at(&self, x: f32, y: f32) -> u8 {
            let s: f32 = self
                .0
                .iter()
                .map(|c| c[3] * (c[0] * x + c[1] * y + c[2]).sin())
                .sum();
            (128.0 + 25.0 * s).round().clamp(0.0, 255.0) as u8
        }

        /// The texture moved by `(dx, dy)` px.
        pub(super) fn image(&self, w: u32, h: u32, dx: f32, dy: f32) -> GrayImage {
            GrayImage::from_fn(w, h, |x, y| Luma([self.at(x as f32 - dx, y as f32 - dy)]))
        }
    }

    /// Number of valid blocks, and the RMS, median and largest per-axis
    /// error of their flow against `truth`.
    fn errors(flow: &BlockFlow, truth: [f32; 2]) -> (usize, f32, f32, f32) {
        let mut e: Vec<f32> = flow
            .flow
            .iter()
            .zip(&flow.valid)
            .filter(|(_, v)| **v)
            .flat_map(|(f, _)| [(f[0] - truth[0]).abs(), (f[1] - truth[1]).abs()])
            .collect();
        e.sort_by(f32::total_cmp);
        let rms = (e.iter().map(|x| x * x).sum::<f32>() / e.len() as f32).sqrt();
        (e.len() / 2, rms, e[e.len() / 2], e[e.len() - 1])
    }

    /// The obvious per-block search, as a reference for the row-wise one.
    fn reference_flow(prev: &GrayImage, next: &GrayImage, config: &FlowConfig) -> BlockFlow {
        let (w, h) = prev.dimensions();
        let (b, r) = (config.block as i64, config.search_radius as i64);
        let (bx_n, by_n) = (w / config.block, h / config.block);
        let side = (2 * r + 1) as usize;
        let mut out = BlockFlow {
            blocks_x: bx_n,
            blocks_y: by_n,
            block: config.block,
            flow: vec![[0.0; 2]; (bx_n * by_n) as usize],
            valid: vec![false; (bx_n * by_n) as usize],
        };
        let px = |img: &GrayImage, x: i64, y: i64| img.get_pixel(x as u32, y as u32)[0];
        for by in 0..by_n as i64 {
            for bx in 0..bx_n as i64 {
                let (x0, y0) = (bx * b, by * b);
                if x0 < r || y0 < r || x0 + b + r > w as i64 || y0 + b + r > h as i64 {
                    continue;
                }
                let mut surface = vec![0u32; side * side];
                for dy in -r..=r {
                    for dx in -r..=r {
                        let mut s = 0u32;
                        for y in y0..y0 + b {
                            for x in x0..x0 + b {
                                s += px(prev, x, y).abs_diff(px(next, x + dx, y + dy)) as u32;
                            }
                        }
                        surface[((dy + r) * (2 * r + 1) + dx + r) as usize] = s;
                    }
                }
                let best = (0..surface.len())
                    .min_by_key(|&k| {
                        let (dx, dy) = ((k % side) as i64 - r, (k / side) as i64 - r);
                        (surface[k], dx * dx + dy * dy)
                    })
                    .unwrap();
                let mean = surface.iter().map(|&s| s as f64).sum::<f64>() / surface.len() as f64;
                if (mean - surface[best] as f64) < (config.min_contrast * (b * b) as f32) as f64 {
                    continue;
                }
                let (ix, iy) = (best % side, best / side);
                let o = if surface[best] > 0 {
                    refine(&surface, side, ix, iy, config.sub_pixel)
                } else {
                    [0.0, 0.0]
                };
                let i = (by * bx_n as i64 + bx) as usize;
                out.flow[i] = [ix as f32 - r as f32 + o[0], iy as f32 - r as f32 + o[1]];
                out.valid[i] = true;
            }
        }
        out
    }

    #[test]
    fn row_wise_search_matches_the_per_block_reference() {
        let tex = Texture::new(9);
        let prev = tex.image(83, 61, 0.0, 0.0);
        for (dx, dy, radius, block) in [(1.4, -0.6, 6, 8), (-3.2, 2.5, 4, 8), (0.3, 0.9, 3, 5)] {
            let next = tex.image(83, 61, dx, dy);
            let config = FlowConfig {
                block,
                search_radius: radius,
                ..FlowConfig::default()
            };
            let fast = block_flow(&prev, &next, &config).unwrap();
            let slow = reference_flow(&prev, &next, &config);
            assert!(fast.valid_count() > 10);
            assert_eq!(
                fast, slow,
                "shift ({dx}, {dy}), radius {radius}, block {block}"
            );
        }
    }

    fn with(sub_pixel: SubPixel) -> FlowConfig {
        FlowConfig {
            sub_pixel,
            ..FlowConfig::default()
        }
    }

    #[test]
    fn recovers_integer_shifts_exactly() {
        let tex = Texture::new(1);
        let prev = tex.image(96, 80, 0.0, 0.0);
        for (dx, dy) in [(3.0, -2.0), (-6.0, 6.0), (0.0, 1.0), (5.0, 0.0)] {
            let next = tex.image(96, 80, dx, dy);
            for mode in [SubPixel::Integer, SubPixel::Parabola, SubPixel::Paraboloid] {
                let flow = block_flow(&prev, &next, &with(mode)).unwrap();
                let (count, _, _, worst) = errors(&flow, [dx, dy]);
                // 12x10 blocks; the outer ring's windows leave the image.
                assert_eq!(count, 80, "every interior block is textured");
                // An exact match is not refined.
                assert_eq!(worst, 0.0, "shift ({dx}, {dy}), {mode:?}");
            }
        }
    }

    #[test]
    fn recovers_sub_pixel_shifts() {
        for seed in [2, 7] {
            let tex = Texture::new(seed);
            let prev = tex.image(96, 80, 0.0, 0.0);
            for (dx, dy) in [
                (0.5, -0.25),
                (1.3, 0.7),
                (-2.6, 0.4),
                (0.2, -3.45),
                (0.0, 0.3),
            ] {
                let next = tex.image(96, 80, dx, dy);
                let (count, rms, median, _) = errors(
                    &block_flow(&prev, &next, &with(SubPixel::Paraboloid)).unwrap(),
                    [dx, dy],
                );
                assert_eq!(count, 80);
                assert!(
                    rms < 0.15 && median < 0.1,
                    "seed {seed}, ({dx}, {dy}): RMS {rms}, median {median} px"
                );
                // The refinement is what gets there: the integer search is
                // off by up to half a pixel, the per-axis parabola in
                // between.
                let (_, rms_axis, _, _) = errors(
                    &block_flow(&prev, &next, &with(SubPixel::Parabola)).unwrap(),
                    [dx, dy],
                );
                let (_, rms_int, _, _) = errors(
                    &block_flow(&prev, &next, &with(SubPixel::Integer)).unwrap(),
                    [dx, dy],
                );
                assert!(
                    rms < rms_axis && rms_axis < rms_int,
                    "seed {seed}, ({dx}, {dy}): {rms} / {rms_axis} / {rms_int}"
                );
            }
        }
    }

    #[test]
    fn identical_images_give_zero_flow() {
        let img = Texture::new(3).image(64, 64, 0.0, 0.0);
        let flow = block_flow(&img, &img, &FlowConfig::default()).unwrap();
        assert_eq!((flow.blocks_x, flow.blocks_y), (8, 8));
        assert_eq!(flow.valid_count(), 36);
        assert!(flow.flow.iter().all(|f| *f == [0.0, 0.0]));
    }

    #[test]
    fn flat_blocks_and_border_blocks_are_invalid() {
        // Left half textured, right half a blank wall.
        let tex = Texture::new(4);
        let prev = GrayImage::from_fn(64, 32, |x, y| {
            Luma([if x < 32 {
                tex.at(x as f32, y as f32)
            } else {
                90
            }])
        });
        let next = GrayImage::from_fn(64, 32, |x, y| {
            Luma([if x < 32 {
                tex.at(x as f32 - 1.0, y as f32)
            } else {
                90
            }])
        });
        let flow = block_flow(&prev, &next, &FlowConfig::default()).unwrap();
        for by in 0..flow.blocks_y {
            for bx in 0..flow.blocks_x {
                let i = flow.index(bx, by);
                let border = bx == 0 || by == 0 || bx == 7 || by == 3;
                // Blocks 1..=3 hold texture. Block 4 is blank but its window
                // reaches the texture, so its SAD surface is not flat: it
                // matches the wall at zero displacement (ties go to the
                // smallest). The windows of blocks 5 and 6 see only wall.
                let expect = !border && bx <= 4;
                assert_eq!(flow.valid[i], expect, "block ({bx}, {by})");
                if !flow.valid[i] || bx == 4 {
                    assert_eq!(flow.flow[i], [0.0, 0.0], "block ({bx}, {by})");
                }
                if expect && bx <= 2 {
                    let [fx, fy] = flow.flow[i];
                    assert!(
                        (fx - 1.0).abs() < 0.2 && fy.abs() < 0.2,
                        "block ({bx}, {by}): {fx}, {fy}"
                    );
                }
            }
        }
    }

    #[test]
    fn bad_sizes_are_errors() {
        let a = GrayImage::new(64, 48);
        let b = GrayImage::new(64, 40);
        assert!(matches!(
            block_flow(&a, &b, &FlowConfig::default()),
            Err(KinidError::InvalidInput { .. })
        ));
        let tiny = GrayImage::new(4, 4);
        assert!(matches!(
            block_flow(&tiny, &tiny, &FlowConfig::default()),
            Err(KinidError::InvalidInput { .. })
        ));
        let bad = FlowConfig {
            block: 0,
            ..FlowConfig::default()
        };
        assert!(matches!(
            block_flow(&a, &a, &bad),
            Err(KinidError::InvalidConfig { .. })
        ));
    }

    #[test]
    fn luma_weights_sum_to_one() {
        let img = RgbImage::from_fn(3, 1, |x, _| match x {
            0 => image::Rgb([255, 255, 255]),
            1 => image::Rgb([255, 0, 0]),
            _ => image::Rgb([0, 0, 255]),
        });
        let g = luma(&img);
        assert_eq!(g.as_raw(), &vec![255, 76, 28]);
    }

    /// Timing of a full 640x480 frame: `cargo test --release -p amb-kinid
    /// flow_speed -- --ignored --nocapture`.
    #[test]
    #[ignore = "timing, run with --release"]
    fn flow_speed() {
        let tex = Texture::new(5);
        let prev = tex.image(640, 480, 0.0, 0.0);
        let next = tex.image(640, 480, 1.3, -0.6);
        let config = FlowConfig::default();
        let runs = 20;
        let start = std::time::Instant::now();
        let mut valid = 0;
        for _ in 0..runs {
            valid += block_flow(&prev, &next, &config).unwrap().valid_count();
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / runs as f64;
        println!(
            "block_flow 640x480: {ms:.2} ms per frame ({} valid blocks)",
            valid / runs
        );
    }
}
