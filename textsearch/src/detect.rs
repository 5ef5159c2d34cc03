//! Text detection (thesis 7.3.1.3): MSER character candidates grouped into
//! lines and paragraphs, each returned as a quadrilateral.
//!
//! The detector follows the scheme the thesis used (Merino-Gracia et al.,
//! "A head-mounted device for recognizing text in natural scenes", CBDAR
//! 2011; Beck 2015): first likely letters, then their grouping.
//!
//! 1. **Candidates**: the maximally stable extremal regions of the grey
//!    image ([`crate::mser`]) of both polarities (dark ink on light, light
//!    on dark), kept if their size, aspect ratio and fill ratio are those of
//!    a glyph and they do not touch the image border. A region that holds
//!    two or more other candidates is a word or a blob, not a letter, and is
//!    dropped; of nested candidates of nearly the same size the outermost is
//!    kept, and much smaller ones inside a candidate (letters over a darker
//!    band of artwork) stay as letters of their own.
//! 2. **Links**: two candidates of the same polarity are neighbours when
//!    their centres are within [`DetectConfig::link_distance`] of the
//!    larger one's size, their sizes are within
//!    [`DetectConfig::max_size_ratio`], and their grey levels within
//!    [`DetectConfig::max_grey_difference`] (a line is printed in one ink):
//!    the mean greys of their regions, or of their cores (the darkest, for
//!    light print the brightest, of each one's nested versions). The
//!    region takes in the anti-aliased border and so the background, which
//!    differs along a line printed across artwork; the core of a thin
//!    stroke under blur never reaches the ink's grey.
//!    Connected components of the links are paragraphs.
//! 3. **Direction**: a paragraph's line direction is the mean of its links'
//!    directions (doubled angles, weighted by 1/distance², so that the short
//!    links between letters of a word outweigh those between lines). Any
//!    orientation is found, up to a half turn: upside-down text is read
//!    both ways round by [`crate::read`].
//! 4. **Lines**: in the paragraph's frame each letter's exact extent is
//!    measured from its pixels; letters are gathered into lines by overlap
//!    across the direction, and lines split where a gap along it exceeds
//!    [`DetectConfig::max_gap`] line heights.
//! 5. **Quadrilaterals**: each line's rectangle in that frame, padded by
//!    [`DetectConfig::padding`] of its height, and the paragraph's rectangle
//!    around its lines. Where both polarities found the same text (the
//!    holes of letters make bright "letters" inside dark ones), the
//!    paragraph with fewer letters is dropped.
//!
//! ```
//! use amb_textsearch::detect::{DetectConfig, TextDetector};
//! use image::{GrayImage, Luma};
//! // Five dark rings in a row, like the letters "00000".
//! let img = GrayImage::from_fn(200, 100, |x, y| {
//!     let (u, v) = ((x as i32 - 40) % 22, y as i32 - 30);
//!     let in_box = (40..150).contains(&x) && (0..14).contains(&u) && (0..30).contains(&v);
//!     let in_hole = (3..11).contains(&u) && (3..27).contains(&v);
//!     Luma([if in_box && !in_hole { 20 } else { 230 }])
//! });
//! let paragraphs = TextDetector::new(DetectConfig::default())?.detect_grey(&img)?;
//! assert_eq!(paragraphs.len(), 1);
//! assert_eq!(paragraphs[0].lines.len(), 1);
//! assert_eq!(paragraphs[0].lines[0].letters, 5);
//! assert!(paragraphs[0].quad.contains([90.0, 45.0]));
//! # Ok::<(), amb_textsearch::TextError>(())
//! ```

use image::{GrayImage, RgbImage};

use crate::TextError;
use crate::mser::{Mser, MserConfig, Polarity, Region};
use crate::quad::Quad;

/// Candidates inside a larger one whose size (box long side) is under
/// this fraction of the larger's, two or more of them side by side, are
/// letters over a band of artwork, not thinner versions or fragments of
/// one letter: they are kept.
const NESTED_VERSION_SIZE: f32 = 0.35;

/// Parameters of the text detector.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectConfig {
    /// The MSER detector's parameters.
    pub mser: MserConfig,
    /// Smallest letter, pixels (the larger side of its box).
    pub min_letter_px: f32,
    /// Largest letter, pixels.
    pub max_letter_px: f32,
    /// Largest ratio of a letter box's long side to its short side.
    pub max_aspect: f32,
    /// Fill ratio (region area / box area) limits of a letter.
    pub fill_range: [f32; 2],
    /// Largest distance between the centres of linked letters, in sizes
    /// (box long side) of the larger.
    pub link_distance: f32,
    /// Largest ratio of linked letters' sizes.
    pub max_size_ratio: f32,
    /// Largest difference of linked letters' grey levels: of their regions'
    /// mean greys, or of their cores' (see the module's step 2).
    pub max_grey_difference: f32,
    /// Fewest letters in a line.
    pub min_letters: usize,
    /// Largest gap between consecutive letters of a line, in line heights.
    pub max_gap: f32,
    /// Padding around each quadrilateral, in line heights.
    pub padding: f32,
}

impl Default for DetectConfig {
    fn default() -> Self {
        Self {
            mser: MserConfig::default(),
            min_letter_px: 6.0,
            max_letter_px: 400.0,
            max_aspect: 8.0,
            fill_range: [0.12, 0.95],
            link_distance: 1.6,
            max_size_ratio: 2.5,
            max_grey_difference: 45.0,
            min_letters: 2,
            max_gap: 1.6,
            padding: 0.25,
        }
    }
}

impl DetectConfig {
    /// Checks that every field is in range.
    ///
    /// # Errors
    /// [`TextError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), TextError> {
        self.mser.validate()?;
        let bad = |field: &str, why: &str| {
            Err(TextError::InvalidConfig {
                field: format!("DetectConfig::{field}"),
                reason: why.into(),
            })
        };
        let pos = |v: f32| v.is_finite() && v > 0.0;
        if !pos(self.min_letter_px) || !(self.max_letter_px >= self.min_letter_px) {
            return bad("min_letter_px", "need 0 < min_letter_px ≤ max_letter_px");
        }
        if !(self.max_aspect >= 1.0) || !self.max_aspect.is_finite() {
            return bad("max_aspect", "must be finite and ≥ 1");
        }
        let [lo, hi] = self.fill_range;
        if !(lo >= 0.0 && lo <= hi && hi <= 1.0) {
            return bad("fill_range", "need 0 ≤ low ≤ high ≤ 1");
        }
        if !pos(self.link_distance) {
            return bad("link_distance", "must be > 0");
        }
        if !(self.max_size_ratio >= 1.0) || !self.max_size_ratio.is_finite() {
            return bad("max_size_ratio", "must be finite and ≥ 1");
        }
        if !(self.max_grey_difference >= 0.0) {
            return bad("max_grey_difference", "must be ≥ 0");
        }
        if self.min_letters == 0 {
            return bad("min_letters", "must be at least 1");
        }
        if !pos(self.max_gap) {
            return bad("max_gap", "must be > 0");
        }
        if !(self.padding >= 0.0) || !self.padding.is_finite() {
            return bad("padding", "must be finite and ≥ 0");
        }
        Ok(())
    }
}

/// One line of text.
#[derive(Clone, Debug, PartialEq)]
pub struct TextLine {
    /// Where it is (padded).
    pub quad: Quad,
    /// Letters found in it.
    pub letters: usize,
    /// Median extent of its letters across the line, pixels.
    pub letter_height_px: f32,
    /// Median MSER threshold of its letters, grey level: ink is `≤` it
    /// ([`Polarity::DarkOnLight`]) or `≥` it ([`Polarity::LightOnDark`]).
    pub ink_level: u8,
    /// The ink's polarity.
    pub polarity: Polarity,
}

/// A paragraph: lines of one ink, linked letter to letter.
#[derive(Clone, Debug, PartialEq)]
pub struct Paragraph {
    /// The rectangle around its lines (padded).
    pub quad: Quad,
    /// Its lines, top to bottom in the paragraph's frame.
    pub lines: Vec<TextLine>,
}

impl Paragraph {
    /// Letters in all lines.
    pub fn letters(&self) -> usize {
        self.lines.iter().map(|l| l.letters).sum()
    }
}

/// The text detector, with buffers kept between images.
#[derive(Clone, Debug)]
pub struct TextDetector {
    config: DetectConfig,
    mser: Mser,
}

/// A letter candidate.
#[derive(Clone, Debug)]
struct Letter {
    region: Region,
    /// Long side of its box, pixels.
    size: f32,
    /// Grey level of its core: the mean grey of its darkest nested version
    /// (brightest for light ink). The outermost version's mean takes in the
    /// anti-aliased border, and so the background: black letters over red
    /// and over yellow differ by 60 grey levels there, by 10 in their
    /// cores.
    ink_grey: f32,
}

impl TextDetector {
    /// A detector with this configuration.
    ///
    /// # Errors
    /// [`TextError::InvalidConfig`] for a bad configuration.
    pub fn new(config: DetectConfig) -> Result<Self, TextError> {
        config.validate()?;
        Ok(Self {
            mser: Mser::new(config.mser.clone()),
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DetectConfig {
        &self.config
    }

    /// The paragraphs of text in a colour image (converted to grey by
    /// Rec. 601 luma).
    ///
    /// # Errors
    /// [`TextError::InvalidInput`] for an empty image.
    pub fn detect(&mut self, image: &RgbImage) -> Result<Vec<Paragraph>, TextError> {
        self.detect_grey(&image::imageops::grayscale(image))
    }

    /// The paragraphs of text in a grey image.
    ///
    /// # Errors
    /// [`TextError::InvalidInput`] for an empty image.
    pub fn detect_grey(&mut self, grey: &GrayImage) -> Result<Vec<Paragraph>, TextError> {
        let mut paragraphs = Vec::new();
        for polarity in [Polarity::DarkOnLight, Polarity::LightOnDark] {
            let regions = self.mser.detect(grey, polarity)?;
            let letters = self.letters(regions, grey.dimensions());
            let mut drafts = Vec::new();
            for group in self.link(&letters) {
                drafts.extend(self.lines_of(grey, &letters, &group)?);
            }
            paragraphs.extend(self.paragraphs(drafts));
        }
        Ok(dedupe(paragraphs))
    }

    /// Step 1: regions that look like letters.
    fn letters(&self, regions: Vec<Region>, (w, h): (u32, u32)) -> Vec<Letter> {
        let c = &self.config;
        let mut letters: Vec<Letter> = regions
            .into_iter()
            .filter(|r| r.bbox[0] > 0 && r.bbox[1] > 0 && r.bbox[2] + 1 < w && r.bbox[3] + 1 < h)
            .filter_map(|r| {
                let (bw, bh) = (r.width() as f32, r.height() as f32);
                let size = bw.max(bh);
                let fill = r.area as f32 / (bw * bh);
                let ok = size >= c.min_letter_px
                    && size <= c.max_letter_px
                    && size / bw.min(bh) <= c.max_aspect
                    && fill >= c.fill_range[0]
                    && fill <= c.fill_range[1];
                ok.then_some(Letter {
                    ink_grey: r.mean_grey,
                    region: r,
                    size,
                })
            })
            .collect();
        // Nesting. Largest first: a candidate whose largest disjoint
        // contained candidates are two or more and cover most of it is a
        // group of letters (dropped, its letters stay); otherwise what it
        // contains of nearly its size are thinner versions or fragments of
        // the same letter (anti-aliasing and blur make a letter stable at
        // several thresholds), and only the outermost stays. But two or
        // more disjoint contained candidates under `NESTED_VERSION_SIZE` of
        // its size stay: letters printed over a band of darker artwork (a
        // red stripe under black ink) merge with the band into one larger
        // region that covers them only thinly, and dropping them lost the
        // words there.
        letters.sort_by_key(|l| std::cmp::Reverse(l.region.area));
        let grid = Grid::new(&letters, 64.0);
        let mut keep = vec![true; letters.len()];
        for i in 0..letters.len() {
            if !keep[i] {
                continue;
            }
            let b = letters[i].region.bbox;
            let mut inside: Vec<usize> = grid
                .within_box([b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32])
                .filter(|&j| j != i && keep[j] && letters[j].region.area < letters[i].region.area)
                .filter(|&j| {
                    let o = letters[j].region.bbox;
                    o[0] >= b[0] && o[1] >= b[1] && o[2] <= b[2] && o[3] <= b[3]
                })
                .collect();
            inside.sort_unstable();
            let mut disjoint: Vec<usize> = Vec::new();
            for &j in &inside {
                let o = letters[j].region.bbox;
                let overlaps = disjoint.iter().any(|&k| {
                    let q = letters[k].region.bbox;
                    o[0] <= q[2] && q[0] <= o[2] && o[1] <= q[3] && q[1] <= o[3]
                });
                if !overlaps {
                    disjoint.push(j);
                }
            }
            let covered: u32 = disjoint.iter().map(|&j| letters[j].region.area).sum();
            if disjoint.len() >= 2 && covered as f32 >= 0.45 * letters[i].region.area as f32 {
                keep[i] = false;
            } else {
                // Two or more much smaller disjoint candidates: letters over
                // a band of artwork, not fragments of this one.
                let small = |j: usize| letters[j].size < NESTED_VERSION_SIZE * letters[i].size;
                let letters_over_band = disjoint.iter().filter(|&&j| small(j)).count() >= 2;
                let mut ink = letters[i].ink_grey;
                for j in inside {
                    if !(letters_over_band && small(j)) {
                        keep[j] = false;
                        let g = letters[j].region.mean_grey;
                        ink = match letters[i].region.polarity {
                            Polarity::DarkOnLight => ink.min(g),
                            Polarity::LightOnDark => ink.max(g),
                        };
                    }
                }
                letters[i].ink_grey = ink;
            }
        }
        letters
            .into_iter()
            .zip(keep)
            .filter(|(_, k)| *k)
            .map(|(l, _)| l)
            .collect()
    }

    /// Step 2: connected groups of linked letters (indices), each with at
    /// least `min_letters` members.
    fn link(&self, letters: &[Letter]) -> Vec<Vec<usize>> {
        let c = &self.config;
        let max_size = letters.iter().map(|l| l.size).fold(0.0f32, f32::max);
        let grid = Grid::new(letters, (c.link_distance * max_size).max(16.0));
        let mut parent: Vec<usize> = (0..letters.len()).collect();
        for (i, a) in letters.iter().enumerate() {
            let [x, y] = a.region.centroid;
            let r = c.link_distance * a.size * c.max_size_ratio;
            for j in grid.within_box([x - r, y - r, x + r, y + r]) {
                if j <= i || !linked(c, a, &letters[j]) {
                    continue;
                }
                let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                parent[ri] = rj;
            }
        }
        let mut groups: std::collections::HashMap<usize, Vec<usize>> = Default::default();
        for i in 0..letters.len() {
            let r = root(&mut parent, i);
            groups.entry(r).or_default().push(i);
        }
        let mut out: Vec<Vec<usize>> = groups
            .into_values()
            .filter(|g| g.len() >= c.min_letters)
            .collect();
        out.sort();
        out
    }

    /// Steps 3 and 4 for one group: its lines.
    fn lines_of(
        &self,
        grey: &GrayImage,
        letters: &[Letter],
        group: &[usize],
    ) -> Result<Vec<Draft>, TextError> {
        let c = &self.config;
        // Step 3: the direction under which most links run along a line:
        // each link scores exp(−(offset across / (0.2 size))²), summed over
        // the group's links, for directions 0°..179° in 1° steps.
        let mut links = Vec::new();
        for (k, &i) in group.iter().enumerate() {
            for &j in &group[k + 1..] {
                let (a, b) = (&letters[i], &letters[j]);
                if linked(c, a, b) {
                    let d = [
                        b.region.centroid[0] - a.region.centroid[0],
                        b.region.centroid[1] - a.region.centroid[1],
                    ];
                    links.push((d, 0.2 * a.size.max(b.size)));
                }
            }
        }
        let score = |deg: f32| -> f32 {
            let (sn, cs) = deg.to_radians().sin_cos();
            links
                .iter()
                .map(|(d, sigma)| (-((-d[0] * sn + d[1] * cs) / sigma).powi(2)).exp())
                .sum()
        };
        let best = (0..180)
            .map(|d| d as f32)
            .max_by(|&x, &y| score(x).total_cmp(&score(y)))
            .unwrap_or(0.0);
        // Step 4: the letters' pixels, gathered into lines across the
        // direction, each line's direction refined.
        let w = grey.width();
        let mut pixels = Vec::with_capacity(group.len());
        for &i in group {
            let px = letters[i].region.pixels(grey)?;
            pixels.push(
                px.into_iter()
                    .map(|p| [(p % w) as f32 + 0.5, (p / w) as f32 + 0.5])
                    .collect::<Vec<_>>(),
            );
        }
        let mut drafts = Vec::new();
        let polarity = letters[group[0]].region.polarity;
        for row in rows(&pixels, best) {
            // Refine: the direction within ±2° that makes the row thinnest.
            let members: Vec<&[[f32; 2]]> = row.iter().map(|&k| pixels[k].as_slice()).collect();
            let thickness = |deg: f32| {
                let p = span(&members, deg).1;
                p[1] - p[0]
            };
            let fine = (-20..=20)
                .map(|k| best + 0.1 * k as f32)
                .min_by(|&x, &y| thickness(x).total_cmp(&thickness(y)))
                .unwrap_or(best);
            // Letters along the row in order, split at wide gaps.
            let mut spans: Vec<([f32; 2], [f32; 2], u8)> = members
                .iter()
                .zip(&row)
                .map(|(m, &k)| {
                    let (a, p) = span(std::slice::from_ref(m), fine);
                    (a, p, letters[group[k]].region.level)
                })
                .collect();
            spans.sort_by(|l, r| l.0[0].total_cmp(&r.0[0]));
            let mut heights: Vec<f32> = spans.iter().map(|s| s.1[1] - s.1[0]).collect();
            heights.sort_by(f32::total_cmp);
            let line_h = heights[heights.len() / 2];
            let mut start = 0;
            for end in 1..=spans.len() {
                let split = end == spans.len() || {
                    let reach = spans[start..end]
                        .iter()
                        .map(|s| s.0[1])
                        .fold(f32::NEG_INFINITY, f32::max);
                    spans[end].0[0] - reach > c.max_gap * line_h
                };
                if !split {
                    continue;
                }
                let part = &spans[start..end];
                start = end;
                if part.len() < c.min_letters {
                    continue;
                }
                let mut a = [f32::INFINITY, f32::NEG_INFINITY];
                let mut p = [f32::INFINITY, f32::NEG_INFINITY];
                let mut hs = Vec::with_capacity(part.len());
                let mut levels = Vec::with_capacity(part.len());
                for s in part {
                    a = [a[0].min(s.0[0]), a[1].max(s.0[1])];
                    p = [p[0].min(s.1[0]), p[1].max(s.1[1])];
                    hs.push(s.1[1] - s.1[0]);
                    levels.push(s.2);
                }
                hs.sort_by(f32::total_cmp);
                levels.sort_unstable();
                drafts.push(Draft {
                    deg: fine,
                    a,
                    p,
                    letters: part.len(),
                    letter_h: hs[hs.len() / 2],
                    ink_level: levels[levels.len() / 2],
                    polarity,
                });
            }
        }
        Ok(drafts)
    }

    /// Step 5: lines of one ink, direction and size that sit one under
    /// another become paragraphs.
    fn paragraphs(&self, drafts: Vec<Draft>) -> Vec<Paragraph> {
        let pad = self.config.padding;
        let n = drafts.len();
        let mut parent: Vec<usize> = (0..n).collect();
        for i in 0..n {
            for j in i + 1..n {
                if same_paragraph(&drafts[i], &drafts[j]) {
                    let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                    parent[ri] = rj;
                }
            }
        }
        let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
        for i in 0..n {
            let r = root(&mut parent, i);
            groups.entry(r).or_default().push(i);
        }
        groups
            .into_values()
            .map(|members| {
                // The paragraph's frame: its longest line's direction.
                let longest = *members
                    .iter()
                    .max_by(|&&x, &&y| {
                        (drafts[x].a[1] - drafts[x].a[0])
                            .total_cmp(&(drafts[y].a[1] - drafts[y].a[0]))
                    })
                    .expect("a group has a member");
                let deg = drafts[longest].deg;
                let mut a = [f32::INFINITY, f32::NEG_INFINITY];
                let mut p = [f32::INFINITY, f32::NEG_INFINITY];
                let mut max_pad = 0.0f32;
                let mut lines: Vec<(f32, TextLine)> = Vec::with_capacity(members.len());
                for &m in &members {
                    let d = &drafts[m];
                    let corners = d.quad(0.0).corners;
                    let (sn, cs) = deg.to_radians().sin_cos();
                    for q in corners {
                        let (u, v) = (q[0] * cs + q[1] * sn, -q[0] * sn + q[1] * cs);
                        a = [a[0].min(u), a[1].max(u)];
                        p = [p[0].min(v), p[1].max(v)];
                    }
                    let line_pad = pad * (d.p[1] - d.p[0]);
                    max_pad = max_pad.max(line_pad);
                    let c = d.quad(0.0).centre();
                    lines.push((
                        -c[0] * sn + c[1] * cs,
                        TextLine {
                            quad: d.quad(line_pad),
                            letters: d.letters,
                            letter_height_px: d.letter_h,
                            ink_level: d.ink_level,
                            polarity: d.polarity,
                        },
                    ));
                }
                lines.sort_by(|x, y| x.0.total_cmp(&y.0));
                Paragraph {
                    quad: frame_quad(deg, a, p, max_pad),
                    lines: lines.into_iter().map(|(_, l)| l).collect(),
                }
            })
            .collect()
    }
}

/// A line before it is a [`TextLine`]: its extents along (`a`) and across
/// (`p`) the direction `deg` (degrees), pixels.
#[derive(Clone, Debug)]
struct Draft {
    deg: f32,
    a: [f32; 2],
    p: [f32; 2],
    letters: usize,
    letter_h: f32,
    ink_level: u8,
    polarity: Polarity,
}

impl Draft {
    fn quad(&self, pad: f32) -> Quad {
        frame_quad(self.deg, self.a, self.p, pad)
    }
}

/// The rectangle `a × p` of the frame turned `deg` degrees, padded by `pad`.
fn frame_quad(deg: f32, a: [f32; 2], p: [f32; 2], pad: f32) -> Quad {
    let (sn, cs) = deg.to_radians().sin_cos();
    let (ca, cp) = (0.5 * (a[0] + a[1]), 0.5 * (p[0] + p[1]));
    let centre = [ca * cs - cp * sn, ca * sn + cp * cs];
    Quad::from_frame(
        centre,
        [cs, sn],
        a[1] - a[0] + 2.0 * pad,
        p[1] - p[0] + 2.0 * pad,
    )
}

/// Extents along and across the direction `deg` (degrees) of pixel centres,
/// each pixel counted as its whole square.
fn span(sets: &[&[[f32; 2]]], deg: f32) -> ([f32; 2], [f32; 2]) {
    let (sn, cs) = deg.to_radians().sin_cos();
    let half = 0.5 * (sn.abs() + cs.abs());
    let mut a = [f32::INFINITY, f32::NEG_INFINITY];
    let mut p = [f32::INFINITY, f32::NEG_INFINITY];
    for set in sets {
        for q in *set {
            let (u, v) = (q[0] * cs + q[1] * sn, -q[0] * sn + q[1] * cs);
            a = [a[0].min(u - half), a[1].max(u + half)];
            p = [p[0].min(v - half), p[1].max(v + half)];
        }
    }
    (a, p)
}

/// Letters (indices into `pixels`) gathered into rows across the direction
/// `deg`: sorted by their middle across it, a letter joins the current row
/// when it overlaps the row by half the smaller height.
fn rows(pixels: &[Vec<[f32; 2]>], deg: f32) -> Vec<Vec<usize>> {
    let mut spans: Vec<(usize, [f32; 2])> = pixels
        .iter()
        .enumerate()
        .map(|(k, px)| (k, span(&[px.as_slice()], deg).1))
        .collect();
    spans.sort_by(|l, r| (l.1[0] + l.1[1]).total_cmp(&(r.1[0] + r.1[1])));
    let mut rows: Vec<(Vec<usize>, [f32; 2])> = Vec::new();
    for (k, p) in spans {
        let h = p[1] - p[0];
        match rows.last_mut() {
            Some((members, r)) if p[1].min(r[1]) - p[0].max(r[0]) >= 0.5 * h.min(r[1] - r[0]) => {
                members.push(k);
                *r = [r[0].min(p[0]), r[1].max(p[1])];
            }
            _ => rows.push((vec![k], p)),
        }
    }
    rows.into_iter().map(|(m, _)| m).collect()
}

/// Whether two lines are neighbours in a paragraph: same ink, direction
/// within 4°, letter heights within 1.6×, overlapping along the direction,
/// and at most 2.2 letter heights apart across it.
fn same_paragraph(x: &Draft, y: &Draft) -> bool {
    if x.polarity != y.polarity {
        return false;
    }
    let dd = (x.deg - y.deg).rem_euclid(180.0);
    if dd.min(180.0 - dd) > 4.0 {
        return false;
    }
    let (hx, hy) = (x.letter_h, y.letter_h);
    if hx.max(hy) > 1.6 * hx.min(hy) {
        return false;
    }
    // Compare in x's frame.
    let yq = y.quad(0.0);
    let (sn, cs) = x.deg.to_radians().sin_cos();
    let mut a = [f32::INFINITY, f32::NEG_INFINITY];
    let mut p = [f32::INFINITY, f32::NEG_INFINITY];
    for q in yq.corners {
        let (u, v) = (q[0] * cs + q[1] * sn, -q[0] * sn + q[1] * cs);
        a = [a[0].min(u), a[1].max(u)];
        p = [p[0].min(v), p[1].max(v)];
    }
    let overlap_along = a[1].min(x.a[1]) - a[0].max(x.a[0]);
    let gap_across = (p[0] - x.p[1]).max(x.p[0] - p[1]);
    overlap_along > 0.0 && gap_across < 2.2 * hx.max(hy) - hx.max(hy)
}

/// The root of `i` in the union-find forest `p` (path halving).
fn root(p: &mut [usize], mut i: usize) -> usize {
    while p[i] != i {
        p[i] = p[p[i]];
        i = p[i];
    }
    i
}

/// Whether two letters may be neighbours in a line.
fn linked(c: &DetectConfig, a: &Letter, b: &Letter) -> bool {
    let (big, small) = if a.size >= b.size {
        (a.size, b.size)
    } else {
        (b.size, a.size)
    };
    if big > c.max_size_ratio * small {
        return false;
    }
    let d = c.max_grey_difference;
    if (a.region.mean_grey - b.region.mean_grey).abs() > d && (a.ink_grey - b.ink_grey).abs() > d {
        return false;
    }
    let dx = a.region.centroid[0] - b.region.centroid[0];
    let dy = a.region.centroid[1] - b.region.centroid[1];
    dx * dx + dy * dy <= (c.link_distance * big).powi(2)
}

/// Drops paragraphs whose centre lies in a paragraph with more letters of
/// the other polarity (letter holes read as bright letters), and exact
/// duplicates.
fn dedupe(mut paragraphs: Vec<Paragraph>) -> Vec<Paragraph> {
    paragraphs.sort_by_key(|p| std::cmp::Reverse(p.letters()));
    let mut kept: Vec<Paragraph> = Vec::with_capacity(paragraphs.len());
    for p in paragraphs {
        let pol = p.lines[0].polarity;
        let c = p.quad.centre();
        let covered = kept
            .iter()
            .any(|k| k.lines[0].polarity != pol && k.quad.contains(c));
        if !covered {
            kept.push(p);
        }
    }
    kept
}

/// A uniform grid of letter centroids for neighbour queries.
struct Grid {
    cell: f32,
    cols: usize,
    rows: usize,
    x0: f32,
    y0: f32,
    cells: Vec<Vec<usize>>,
    /// Centroids, for the exact test in `within_box`.
    points: Vec<[f32; 2]>,
}

impl Grid {
    fn new(letters: &[Letter], cell: f32) -> Self {
        let points: Vec<[f32; 2]> = letters.iter().map(|l| l.region.centroid).collect();
        let (mut x0, mut y0, mut x1, mut y1) = (f32::INFINITY, f32::INFINITY, 0.0f32, 0.0f32);
        for p in &points {
            x0 = x0.min(p[0]);
            y0 = y0.min(p[1]);
            x1 = x1.max(p[0]);
            y1 = y1.max(p[1]);
        }
        if points.is_empty() {
            (x0, y0) = (0.0, 0.0);
        }
        let cols = ((x1 - x0) / cell) as usize + 1;
        let rows = ((y1 - y0) / cell) as usize + 1;
        let mut cells = vec![Vec::new(); cols * rows];
        for (i, p) in points.iter().enumerate() {
            let (cx, cy) = (((p[0] - x0) / cell) as usize, ((p[1] - y0) / cell) as usize);
            cells[cy.min(rows - 1) * cols + cx.min(cols - 1)].push(i);
        }
        Self {
            cell,
            cols,
            rows,
            x0,
            y0,
            cells,
            points,
        }
    }

    /// Indices of points inside `[x_min, y_min, x_max, y_max]`.
    fn within_box(&self, b: [f32; 4]) -> impl Iterator<Item = usize> + '_ {
        let cx =
            |x: f32| (((x - self.x0) / self.cell).floor().max(0.0) as usize).min(self.cols - 1);
        let cy =
            |y: f32| (((y - self.y0) / self.cell).floor().max(0.0) as usize).min(self.rows - 1);
        let (c0, c1, r0, r1) = (cx(b[0]), cx(b[2]), cy(b[1]), cy(b[3]));
        (r0..=r1)
            .flat_map(move |r| (c0..=c1).map(move |c| r * self.cols + c))
            .flat_map(move |cell| self.cells[cell].iter().copied())
            .filter(move |&i| {
                let p = self.points[i];
                p[0] >= b[0] && p[0] <= b[2] && p[1] >= b[1] && p[1] <= b[3]
            })
    }
}
