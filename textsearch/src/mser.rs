//! Maximally Stable Extremal Regions in linear time (the character
//! candidates of thesis 7.3.1.3).
//!
//! An *extremal region* at grey level `g` is a 4-connected set of pixels all
//! `≤ g` whose outer boundary is `> g` (dark regions; bright regions are the
//! same on the inverted image). As `g` rises, regions grow and merge into a
//! tree. A region is *maximally stable* where its relative growth over `Δ`
//! levels,
//!
//! ```text
//! v(R_g) = (|R_{g+Δ}| − |R_g|) / |R_g|,
//! ```
//!
//! is a local minimum along the tree (Matas et al., "Robust wide-baseline
//! stereo from maximally stable extremal regions", BMVC 2002). Printed
//! characters are such regions: ink is uniformly darker (or lighter) than
//! its background, so a character's region hardly grows until the threshold
//! reaches the background.
//!
//! The tree is built by the flood of Nistér and Stewénius, "Linear time
//! maximally stable extremal regions" (ECCV 2008): it walks the image from
//! one pixel, always descending to a darker neighbour when it sees one,
//! with a boundary "heap" of 256 stacks (one per grey level) and a stack of
//! open components, so each pixel is pushed and popped a bounded number of
//! times and no sort or union-find is needed. Components smaller than
//! [`MserConfig::min_area`] get no tree node (they cannot be answers, and on
//! a noisy image they are most of the components), which keeps the tree
//! small. No maintained Rust crate implements MSER (OpenCV's and VLFeat's
//! are C/C++), so amb has its own.
//!
//! Stability is then read off the tree: each node's variation uses the
//! largest ancestor at most `Δ` levels above it; nodes whose variation is
//! not above their parent's and below their children's are maximally
//! stable; those within the area and variation limits are kept, and of a
//! stable region and its nearest kept ancestor that differ by less than
//! [`MserConfig::min_diversity`] in area only the more stable one stays.
//!
//! ```
//! use amb_textsearch::mser::{Mser, MserConfig, Polarity};
//! use image::GrayImage;
//! // A dark 12x20 bar on a light background.
//! let img = GrayImage::from_fn(128, 96, |x, y| {
//!     image::Luma([if (20..32).contains(&x) && (10..30).contains(&y) { 30 } else { 220 }])
//! });
//! let regions = Mser::new(MserConfig::default()).detect(&img, Polarity::DarkOnLight)?;
//! assert_eq!(regions.len(), 1);
//! assert_eq!(regions[0].area, 12 * 20);
//! assert_eq!(regions[0].bbox, [20, 10, 31, 29]);
//! # Ok::<(), amb_textsearch::TextError>(())
//! ```

use image::GrayImage;

use crate::TextError;

/// Parameters of the MSER detector. Defaults suit printed text seen by the
/// zoom camera (characters of about 8 to 300 pixels tall).
#[derive(Clone, Debug, PartialEq)]
pub struct MserConfig {
    /// Δ of the stability measure, grey levels (Matas et al. and OpenCV use 5).
    pub delta: u8,
    /// Smallest region kept, pixels.
    pub min_area: u32,
    /// Largest region kept, as a fraction of the image's pixels.
    pub max_area_fraction: f32,
    /// Largest variation `v(R)` kept (OpenCV's default is 0.25).
    pub max_variation: f32,
    /// Of a region and its nearest kept ancestor whose areas differ by less
    /// than this fraction of the ancestor's, only the more stable is kept.
    pub min_diversity: f32,
}

impl Default for MserConfig {
    fn default() -> Self {
        Self {
            delta: 5,
            min_area: 12,
            max_area_fraction: 0.05,
            max_variation: 0.5,
            min_diversity: 0.2,
        }
    }
}

impl MserConfig {
    /// Checks that every field is in range.
    ///
    /// # Errors
    /// [`TextError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), TextError> {
        let bad = |field: &str, why: &str| {
            Err(TextError::InvalidConfig {
                field: format!("MserConfig::{field}"),
                reason: why.into(),
            })
        };
        if self.delta == 0 {
            return bad("delta", "must be at least 1 grey level");
        }
        if self.min_area == 0 {
            return bad("min_area", "must be at least 1 pixel");
        }
        if !(self.max_area_fraction > 0.0 && self.max_area_fraction <= 1.0) {
            return bad("max_area_fraction", "must be in (0, 1]");
        }
        if !(self.max_variation >= 0.0) || !self.max_variation.is_finite() {
            return bad("max_variation", "must be finite and ≥ 0");
        }
        if !(0.0..1.0).contains(&self.min_diversity) {
            return bad("min_diversity", "must be in [0, 1)");
        }
        Ok(())
    }
}

/// Which extremal regions to look for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Polarity {
    /// Regions darker than their surroundings (dark ink on light paper).
    DarkOnLight,
    /// Regions lighter than their surroundings (light print on dark).
    LightOnDark,
}

/// A maximally stable extremal region, described by its moments.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    /// Which kind of region this is.
    pub polarity: Polarity,
    /// Threshold, grey level of the original image: the region is the
    /// connected set of pixels `≤ level` ([`Polarity::DarkOnLight`]) or
    /// `≥ level` ([`Polarity::LightOnDark`]) holding [`Region::seed`].
    pub level: u8,
    /// Pixels.
    pub area: u32,
    /// Inclusive bounding box `[x_min, y_min, x_max, y_max]`, pixels.
    pub bbox: [u32; 4],
    /// Mean pixel position `(x, y)`, pixels.
    pub centroid: [f32; 2],
    /// Covariance of pixel positions `[xx, xy, yy]`, pixels².
    pub covariance: [f32; 3],
    /// Mean grey level of the region's pixels in the original image.
    pub mean_grey: f32,
    /// `v(R)` above.
    pub variation: f32,
    /// Index `y * width + x` of a pixel of the region (its darkest, or for
    /// bright regions its brightest).
    pub seed: u32,
}

impl Region {
    /// Bounding box width, pixels.
    pub fn width(&self) -> u32 {
        self.bbox[2] - self.bbox[0] + 1
    }

    /// Bounding box height, pixels.
    pub fn height(&self) -> u32 {
        self.bbox[3] - self.bbox[1] + 1
    }

    /// The region's pixels as indices `y * width + x`, found again by a
    /// flood fill from the seed at the region's level in `grey` (the image
    /// it was detected in).
    ///
    /// # Errors
    /// [`TextError::InvalidInput`] if `grey` is not that image's size or the
    /// seed does not belong to the region.
    pub fn pixels(&self, grey: &GrayImage) -> Result<Vec<u32>, TextError> {
        let (w, h) = grey.dimensions();
        let n = w as usize * h as usize;
        let seed = self.seed as usize;
        let data = grey.as_raw();
        let inside = |g: u8| match self.polarity {
            Polarity::DarkOnLight => g <= self.level,
            Polarity::LightOnDark => g >= self.level,
        };
        if seed >= n || !inside(data[seed]) || self.bbox[2] >= w || self.bbox[3] >= h {
            return Err(TextError::InvalidInput(
                "the region does not belong to this image".into(),
            ));
        }
        // Flood fill inside the bounding box (the region lies in it).
        let [x0, y0, x1, y1] = self.bbox;
        let bw = (x1 - x0 + 1) as usize;
        let mut seen = vec![false; bw * (y1 - y0 + 1) as usize];
        let local = |p: usize| (p / w as usize - y0 as usize) * bw + (p % w as usize - x0 as usize);
        let mut out = Vec::with_capacity(self.area as usize);
        let mut todo = vec![seed];
        seen[local(seed)] = true;
        while let Some(p) = todo.pop() {
            out.push(p as u32);
            let (x, y) = ((p % w as usize) as u32, (p / w as usize) as u32);
            let mut visit = |q: usize| {
                if inside(data[q]) && !seen[local(q)] {
                    seen[local(q)] = true;
                    todo.push(q);
                }
            };
            if x > x0 {
                visit(p - 1);
            }
            if x < x1 {
                visit(p + 1);
            }
            if y > y0 {
                visit(p - w as usize);
            }
            if y < y1 {
                visit(p + w as usize);
            }
        }
        Ok(out)
    }
}

/// Running moments of a component.
#[derive(Clone, Copy, Debug)]
struct Stats {
    area: u32,
    x_min: u32,
    y_min: u32,
    x_max: u32,
    y_max: u32,
    sx: u64,
    sy: u64,
    sxx: u64,
    sxy: u64,
    syy: u64,
    sgrey: u64,
    seed: u32,
}

impl Stats {
    const EMPTY: Stats = Stats {
        area: 0,
        x_min: u32::MAX,
        y_min: u32::MAX,
        x_max: 0,
        y_max: 0,
        sx: 0,
        sy: 0,
        sxx: 0,
        sxy: 0,
        syy: 0,
        sgrey: 0,
        seed: u32::MAX,
    };

    #[inline]
    fn add(&mut self, p: u32, x: u32, y: u32, grey: u8) {
        if self.area == 0 {
            self.seed = p;
        }
        self.area += 1;
        self.x_min = self.x_min.min(x);
        self.y_min = self.y_min.min(y);
        self.x_max = self.x_max.max(x);
        self.y_max = self.y_max.max(y);
        let (x, y) = (u64::from(x), u64::from(y));
        self.sx += x;
        self.sy += y;
        self.sxx += x * x;
        self.sxy += x * y;
        self.syy += y * y;
        self.sgrey += u64::from(grey);
    }

    fn merge(&mut self, o: &Stats) {
        if o.area == 0 {
            return;
        }
        if self.area == 0 {
            self.seed = o.seed;
        }
        self.area += o.area;
        self.x_min = self.x_min.min(o.x_min);
        self.y_min = self.y_min.min(o.y_min);
        self.x_max = self.x_max.max(o.x_max);
        self.y_max = self.y_max.max(o.y_max);
        self.sx += o.sx;
        self.sy += o.sy;
        self.sxx += o.sxx;
        self.sxy += o.sxy;
        self.syy += o.syy;
        self.sgrey += o.sgrey;
    }
}

const NONE: u32 = u32::MAX;

/// A node of the component tree: a component at the levels from `level`
/// up to (not including) its parent's.
#[derive(Clone, Copy, Debug)]
struct Node {
    level: u8,
    parent: u32,
    /// Next node in the list of nodes waiting for the same parent.
    next: u32,
    stats: Stats,
}

/// An open component on the flood's stack.
#[derive(Clone, Copy, Debug)]
struct Comp {
    /// Grey level; 256 for the sentinel at the bottom of the stack.
    level: u16,
    stats: Stats,
    /// Head of the list of finished nodes whose parent is this component's
    /// next node.
    children: u32,
}

impl Comp {
    fn new(level: u16) -> Self {
        Self {
            level,
            stats: Stats::EMPTY,
            children: NONE,
        }
    }
}

/// The MSER detector, with buffers kept between images.
#[derive(Clone, Debug)]
pub struct Mser {
    config: MserConfig,
    accessible: Vec<bool>,
    boundary: Vec<Vec<u32>>,
    nodes: Vec<Node>,
    stack: Vec<Comp>,
    inverted: Vec<u8>,
}

impl Mser {
    /// A detector with this configuration.
    pub fn new(config: MserConfig) -> Self {
        Self {
            config,
            accessible: Vec::new(),
            boundary: vec![Vec::new(); 256],
            nodes: Vec::new(),
            stack: Vec::new(),
            inverted: Vec::new(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &MserConfig {
        &self.config
    }

    /// The maximally stable regions of `image` of one polarity, in no
    /// particular order.
    ///
    /// # Errors
    /// [`TextError::InvalidConfig`] for a bad configuration,
    /// [`TextError::InvalidInput`] for an empty image or one of more than
    /// 2²⁸ pixels.
    ///
    /// # Performance
    /// Linear in the number of pixels; docs/BENCHMARKS.md has the time for
    /// a 2048x1536 page of text on one core (`cargo bench -p amb-textsearch
    /// --bench detect`).
    pub fn detect(
        &mut self,
        image: &GrayImage,
        polarity: Polarity,
    ) -> Result<Vec<Region>, TextError> {
        self.config.validate()?;
        let (w, h) = image.dimensions();
        let n = w as usize * h as usize;
        if n == 0 {
            return Err(TextError::InvalidInput("the image is empty".into()));
        }
        if n >= 1 << 28 {
            return Err(TextError::InvalidInput(format!(
                "the image has {n} pixels, more than 2^28"
            )));
        }
        let mut inverted = std::mem::take(&mut self.inverted);
        let grey: &[u8] = match polarity {
            Polarity::DarkOnLight => image.as_raw(),
            Polarity::LightOnDark => {
                inverted.clear();
                inverted.extend(image.as_raw().iter().map(|&g| 255 - g));
                &inverted
            }
        };
        self.flood(grey, w, h);
        let regions = self.select(n, polarity);
        self.inverted = inverted;
        Ok(regions)
    }

    /// Builds the component tree of `grey` (dark regions) into `self.nodes`.
    fn flood(&mut self, grey: &[u8], w: u32, h: u32) {
        let n = grey.len();
        let w_us = w as usize;
        self.accessible.clear();
        self.accessible.resize(n, false);
        for b in &mut self.boundary {
            b.clear();
        }
        self.nodes.clear();
        self.stack.clear();
        let min_area = self.config.min_area;
        // Bit l of `occupied` is set while boundary[l] is not empty.
        let mut occupied = [0u64; 4];

        self.stack.push(Comp::new(256));
        let mut cur: usize = 0;
        let mut edge: u32 = 0;
        let mut level = grey[0];
        self.accessible[0] = true;
        self.stack.push(Comp::new(u16::from(level)));
        loop {
            // Explore the remaining edges of `cur`, descending at once to
            // any darker neighbour.
            while edge < 4 {
                let (x, y) = (cur % w_us, cur / w_us);
                let nb = match edge {
                    0 if x + 1 < w_us => Some(cur + 1),
                    1 if y + 1 < h as usize => Some(cur + w_us),
                    2 if x > 0 => Some(cur - 1),
                    3 if y > 0 => Some(cur - w_us),
                    _ => None,
                };
                edge += 1;
                let Some(nb) = nb else { continue };
                if self.accessible[nb] {
                    continue;
                }
                self.accessible[nb] = true;
                let nl = grey[nb];
                if nl >= level {
                    self.boundary[nl as usize].push((nb as u32) << 3);
                    occupied[nl as usize >> 6] |= 1 << (nl & 63);
                } else {
                    self.boundary[level as usize].push((cur as u32) << 3 | edge);
                    occupied[level as usize >> 6] |= 1 << (level & 63);
                    cur = nb;
                    edge = 0;
                    level = nl;
                    self.stack.push(Comp::new(u16::from(nl)));
                }
            }
            // Every edge of `cur` is explored: it belongs to the top component.
            let top = self.stack.last_mut().expect("the stack holds a component");
            top.stats.add(
                cur as u32,
                (cur % w_us) as u32,
                (cur / w_us) as u32,
                grey[cur],
            );

            // The next boundary pixel, lowest level first.
            let Some(next_level) = occupied
                .iter()
                .enumerate()
                .find(|(_, b)| **b != 0)
                .map(|(i, b)| (i * 64) as u32 + b.trailing_zeros())
            else {
                break;
            };
            let entry = self.boundary[next_level as usize]
                .pop()
                .expect("an occupied level has an entry");
            if self.boundary[next_level as usize].is_empty() {
                occupied[next_level as usize >> 6] &= !(1 << (next_level & 63));
            }
            let next_level = next_level as u8;
            if next_level != level {
                self.process_stack(u16::from(next_level), min_area);
            }
            cur = (entry >> 3) as usize;
            edge = entry & 7;
            level = next_level;
        }
        // The root: everything is one component now.
        while self.stack.len() > 2 {
            // Cannot happen after a full flood; merge defensively.
            let top = self.stack.pop().expect("len > 2");
            let node = self.finish(top, min_area);
            let second = self.stack.last_mut().expect("len > 1");
            second.stats.merge(&top.stats);
            self.adopt(node);
        }
        if let Some(root) = self.stack.pop() {
            self.finish(root, min_area);
        }
    }

    /// Makes `node` (if any) wait for the next node of the top component.
    fn adopt(&mut self, node: u32) {
        if node == NONE {
            return;
        }
        let top = self.stack.last_mut().expect("a component to adopt into");
        self.nodes[node as usize].next = top.children;
        top.children = node;
    }

    /// Closes the current level of `comp`: a node for it (if it is large
    /// enough) that becomes the parent of the nodes waiting for it.
    fn finish(&mut self, comp: Comp, min_area: u32) -> u32 {
        if comp.stats.area < min_area || comp.level > 255 {
            return NONE;
        }
        let id = self.nodes.len() as u32;
        self.nodes.push(Node {
            level: comp.level as u8,
            parent: NONE,
            next: NONE,
            stats: comp.stats,
        });
        let mut child = comp.children;
        while child != NONE {
            let c = &mut self.nodes[child as usize];
            c.parent = id;
            child = c.next;
            c.next = NONE;
        }
        id
    }

    /// Raises the open components to `new_level`, merging those it reaches
    /// (Nistér and Stewénius's `ProcessStack`).
    fn process_stack(&mut self, new_level: u16, min_area: u32) {
        loop {
            let mut top = self.stack.pop().expect("a component above the sentinel");
            let second_level = self.stack.last().expect("the sentinel").level;
            if new_level < second_level {
                let node = self.finish(top, min_area);
                top.children = NONE;
                top.level = new_level;
                self.stack.push(top);
                self.adopt(node);
                return;
            }
            let node = self.finish(top, min_area);
            let second = self.stack.last_mut().expect("second component");
            second.stats.merge(&top.stats);
            self.adopt(node);
            if new_level <= second_level {
                return;
            }
        }
    }

    /// The maximally stable nodes within the limits, as regions.
    fn select(&self, pixels: usize, polarity: Polarity) -> Vec<Region> {
        let cfg = &self.config;
        let nodes = &self.nodes;
        let delta = u16::from(cfg.delta);
        // Variation of each node against its largest ancestor ≤ level + Δ.
        let variation: Vec<f32> = nodes
            .iter()
            .map(|node| {
                let top = u16::from(node.level) + delta;
                let mut a = node;
                while a.parent != NONE && u16::from(nodes[a.parent as usize].level) <= top {
                    a = &nodes[a.parent as usize];
                }
                (a.stats.area - node.stats.area) as f32 / node.stats.area as f32
            })
            .collect();
        // Local minima along the tree.
        let mut stable = vec![true; nodes.len()];
        for (i, node) in nodes.iter().enumerate() {
            if node.parent == NONE {
                continue;
            }
            let p = node.parent as usize;
            // Ties (a flat stretch of the tree) leave both stable.
            if variation[i] < variation[p] {
                stable[p] = false;
            } else if variation[i] > variation[p] {
                stable[i] = false;
            }
        }
        let max_area = (cfg.max_area_fraction as f64 * pixels as f64) as u32;
        let mut keep: Vec<bool> = (0..nodes.len())
            .map(|i| {
                stable[i]
                    && variation[i] <= cfg.max_variation
                    && nodes[i].stats.area >= cfg.min_area
                    && nodes[i].stats.area <= max_area
            })
            .collect();
        // Diversity: of a kept node and its nearest kept ancestor of similar
        // area, drop the less stable. Children come before parents in
        // `nodes`, so a parent dropped here is not compared again.
        for i in 0..nodes.len() {
            if !keep[i] {
                continue;
            }
            let mut a = nodes[i].parent;
            while a != NONE && !keep[a as usize] {
                a = nodes[a as usize].parent;
            }
            if a == NONE {
                continue;
            }
            let (ai, aa) = (
                nodes[i].stats.area as f32,
                nodes[a as usize].stats.area as f32,
            );
            if (aa - ai) / aa < cfg.min_diversity {
                if variation[i] <= variation[a as usize] {
                    keep[a as usize] = false;
                } else {
                    keep[i] = false;
                }
            }
        }
        nodes
            .iter()
            .zip(&variation)
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|((node, v), _)| region(node, *v, polarity))
            .collect()
    }
}

fn region(node: &Node, variation: f32, polarity: Polarity) -> Region {
    let s = &node.stats;
    let a = f64::from(s.area);
    let (mx, my) = (s.sx as f64 / a, s.sy as f64 / a);
    let cxx = s.sxx as f64 / a - mx * mx;
    let cxy = s.sxy as f64 / a - mx * my;
    let cyy = s.syy as f64 / a - my * my;
    let mean = s.sgrey as f64 / a;
    let (level, mean_grey) = match polarity {
        Polarity::DarkOnLight => (node.level, mean),
        Polarity::LightOnDark => (255 - node.level, 255.0 - mean),
    };
    Region {
        polarity,
        level,
        area: s.area,
        bbox: [s.x_min, s.y_min, s.x_max, s.y_max],
        centroid: [mx as f32, my as f32],
        covariance: [cxx as f32, cxy as f32, cyy as f32],
        mean_grey: mean_grey as f32,
        variation,
        seed: s.seed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    fn detect(img: &GrayImage, polarity: Polarity) -> Vec<Region> {
        Mser::new(MserConfig::default())
            .detect(img, polarity)
            .unwrap()
    }

    #[test]
    fn a_dark_square_is_one_region_with_exact_moments() {
        let img = GrayImage::from_fn(100, 80, |x, y| {
            Luma([if (5..15).contains(&x) && (8..18).contains(&y) {
                40
            } else {
                200
            }])
        });
        let r = detect(&img, Polarity::DarkOnLight);
        assert_eq!(r.len(), 1, "{r:?}");
        let r = &r[0];
        assert_eq!((r.area, r.bbox, r.level), (100, [5, 8, 14, 17], 40));
        assert!((r.centroid[0] - 9.5).abs() < 1e-4 && (r.centroid[1] - 12.5).abs() < 1e-4);
        // Variance of 10 consecutive integers: (10² − 1) / 12.
        assert!((r.covariance[0] - 8.25).abs() < 1e-3 && r.covariance[1].abs() < 1e-3);
        assert_eq!(r.mean_grey, 40.0);
        assert_eq!(r.pixels(&img).unwrap().len(), 100);
        // The bright polarity sees only the background, far too large.
        assert!(detect(&img, Polarity::LightOnDark).is_empty());
    }

    #[test]
    fn bright_regions_report_original_levels() {
        let img = GrayImage::from_fn(100, 100, |x, y| {
            Luma([if (10..20).contains(&x) && (10..40).contains(&y) {
                230
            } else {
                20
            }])
        });
        let r = detect(&img, Polarity::LightOnDark);
        assert_eq!(r.len(), 1);
        assert_eq!((r[0].level, r[0].area, r[0].mean_grey), (230, 300, 230.0));
        assert_eq!(r[0].pixels(&img).unwrap().len(), 300);
    }

    #[test]
    fn sensor_noise_alone_is_not_stable_but_a_blob_in_it_is() {
        // Flat grey with ±8 levels of white noise: the noise's extremal
        // regions grow fast with the threshold and are swallowed by the
        // background, so none is stable; a 6x10 dark blob in it stays.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut noise = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 17) as i32 - 8
        };
        let img = GrayImage::from_fn(160, 120, |x, y| {
            let base = if (50..56).contains(&x) && (40..50).contains(&y) {
                60
            } else {
                150
            };
            Luma([(base + noise()) as u8])
        });
        let r = detect(&img, Polarity::DarkOnLight);
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!(r[0].bbox, [50, 40, 55, 49]);
        assert!(detect(&img, Polarity::LightOnDark).is_empty());
    }

    #[test]
    fn nested_regions_of_different_area_are_both_found() {
        // A dark square (level 30) inside a mid-grey frame (level 120) on white.
        let img = GrayImage::from_fn(200, 200, |x, y| {
            let inner = (25..35).contains(&x) && (25..35).contains(&y);
            let outer = (15..45).contains(&x) && (15..45).contains(&y);
            Luma([if inner {
                30
            } else if outer {
                120
            } else {
                240
            }])
        });
        let mut r = detect(&img, Polarity::DarkOnLight);
        r.sort_by_key(|r| r.area);
        assert_eq!(r.iter().map(|r| r.area).collect::<Vec<_>>(), vec![100, 900]);
    }

    #[test]
    fn bad_input_and_config_are_typed_errors() {
        let mut m = Mser::new(MserConfig::default());
        assert!(matches!(
            m.detect(&GrayImage::new(0, 0), Polarity::DarkOnLight),
            Err(TextError::InvalidInput(_))
        ));
        let mut m = Mser::new(MserConfig {
            delta: 0,
            ..MserConfig::default()
        });
        assert!(matches!(
            m.detect(&GrayImage::new(4, 4), Polarity::DarkOnLight),
            Err(TextError::InvalidConfig { .. })
        ));
    }

    /// Brute force: label the components of every threshold and test
    /// stability directly.
    #[allow(clippy::needless_range_loop)] // indexing by level and pixel reads plainest here
    fn brute_force(img: &GrayImage, delta: u16, min_area: u32) -> Vec<(u8, u32, [u32; 4])> {
        let (w, h) = img.dimensions();
        let (w, h) = (w as usize, h as usize);
        let g = img.as_raw();
        // labels[level][pixel]: component id (or MAX) of pixels <= level.
        let mut comps: Vec<(u16, Vec<usize>)> = Vec::new(); // (level, sorted pixels)
        let mut label = vec![vec![usize::MAX; w * h]; 256];
        for level in 0..256usize {
            for start in 0..w * h {
                if g[start] as usize > level || label[level][start] != usize::MAX {
                    continue;
                }
                let id = comps.len();
                let mut px = vec![start];
                label[level][start] = id;
                let mut k = 0;
                while k < px.len() {
                    let p = px[k];
                    k += 1;
                    let (x, y) = (p % w, p / w);
                    let mut nbs = Vec::new();
                    if x + 1 < w {
                        nbs.push(p + 1)
                    }
                    if x > 0 {
                        nbs.push(p - 1)
                    }
                    if y + 1 < h {
                        nbs.push(p + w)
                    }
                    if y > 0 {
                        nbs.push(p - w)
                    }
                    for q in nbs {
                        if g[q] as usize <= level && label[level][q] == usize::MAX {
                            label[level][q] = id;
                            px.push(q);
                        }
                    }
                }
                px.sort_unstable();
                comps.push((level as u16, px));
            }
        }
        // Distinct components: the lowest level at which a pixel set appears.
        let mut first: std::collections::HashMap<Vec<usize>, u16> = Default::default();
        for (l, px) in &comps {
            first.entry(px.clone()).or_insert(*l);
        }
        let area_at = |px: &Vec<usize>, level: u16| -> u32 {
            let l = level.min(255) as usize;
            let id = label[l][px[0]];
            comps[id].1.len() as u32
        };
        let var = |px: &Vec<usize>, l: u16| -> f32 {
            let a = px.len() as f32;
            (area_at(px, l + delta) as f32 - a) / a
        };
        // Parent: the component containing this one at the next level where
        // it differs.
        let parent = |px: &Vec<usize>, l: u16| -> Option<(Vec<usize>, u16)> {
            for m in l + 1..256 {
                let id = label[m as usize][px[0]];
                if comps[id].1.len() != px.len() {
                    let q = comps[id].1.clone();
                    return Some((q.clone(), first[&q]));
                }
            }
            None
        };
        let mut stable: std::collections::HashMap<Vec<usize>, bool> = Default::default();
        for (px, &l) in &first {
            if (px.len() as u32) < min_area {
                continue;
            }
            stable.entry(px.clone()).or_insert(true);
            if let Some((q, ql)) = parent(px, l) {
                let (vi, vp) = (var(px, l), var(&q, ql));
                if vi < vp {
                    stable.insert(q, false);
                } else if vi > vp {
                    stable.insert(px.clone(), false);
                } else {
                    stable.entry(q).or_insert(true);
                }
            }
        }
        let mut out: Vec<_> = stable
            .into_iter()
            .filter(|(_, s)| *s)
            .map(|(px, _)| {
                let l = first[&px];
                let xs = px.iter().map(|p| (p % w) as u32);
                let ys = px.iter().map(|p| (p / w) as u32);
                let bbox = [
                    xs.clone().min().unwrap(),
                    ys.clone().min().unwrap(),
                    xs.max().unwrap(),
                    ys.max().unwrap(),
                ];
                (l as u8, px.len() as u32, bbox)
            })
            .collect();
        out.sort_unstable();
        out
    }

    #[test]
    fn the_tree_matches_brute_force_on_random_images() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for trial in 0..40 {
            let (w, h) = (3 + next() % 10, 3 + next() % 8);
            let levels = 2 + next() % 12;
            let img = GrayImage::from_fn(w as u32, h as u32, |_, _| {
                Luma([((next() % levels) * (250 / levels)) as u8])
            });
            let cfg = MserConfig {
                delta: 1 + (next() % 30) as u8,
                min_area: 1 + (next() % 4) as u32,
                max_area_fraction: 1.0,
                max_variation: 1e9,
                min_diversity: 0.0,
            };
            let mut got: Vec<_> = Mser::new(cfg.clone())
                .detect(&img, Polarity::DarkOnLight)
                .unwrap()
                .into_iter()
                .map(|r| (r.level, r.area, r.bbox))
                .collect();
            got.sort_unstable();
            let want = brute_force(&img, u16::from(cfg.delta), cfg.min_area);
            assert_eq!(got, want, "trial {trial}: {w}x{h}, {cfg:?}");
        }
    }
}
