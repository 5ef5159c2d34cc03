//! # Proposing potential hinges automatically (beyond thesis 6.4.4.1)
//!
//! The thesis specified potential hinges by hand, naming the cues a robot
//! could use instead: "looking for lines in the internal regions of the
//! cardboard box, or looking for regions of high curvature on the outline
//! of the box, as these often correspond to the end points of hinges"
//! (6.4.4.1), and noting that hinge testing and refinement (6.4.4.2–4)
//! are robust to proposals that are not exactly on a hinge. [`propose`]
//! uses both cues on the top image the outline came from:
//!
//! 1. *Creases* ([`ProposalSource::Crease`]). Canny edgels (on luma,
//!    `imageproc`) inside the projected outline shrunk by
//!    [`ProposeConfig::margin_px`] (so the outline itself does not count)
//!    vote in a Hough transform (`imageproc::hough`); each line found is
//!    refitted by total least squares to the edgels within
//!    [`ProposeConfig::band_m`] of it whose direction agrees, in the box
//!    plane (m). The line is cut by the outline into chords, and a chord
//!    is also cut where the line grazes the outline (comes within
//!    [`ProposeConfig::graze_m`] of it, e.g. at a notch between two flaps),
//!    because a hinge cannot touch the outline between its ends. A chord
//!    whose length is covered by the line's edgels for at least
//!    [`ProposeConfig::min_coverage`] (and [`ProposeConfig::min_crease_m`])
//!    is a proposal, its ends where the line meets the outline.
//! 2. *Concave points* of the outline polygon (reflex vertices turning by
//!    at least [`ProposeConfig::min_concave_turn_rad`]): every pair whose
//!    connecting segment stays inside the outline without grazing it
//!    ([`ProposalSource::ConcavePair`]), and from each, the straight
//!    continuations of its two sides across the box to the outline
//!    ([`ProposalSource::ConcaveExtension`]): the flaps of flat-pack boxes
//!    meet the panels at such points.
//!
//! 3. *Onto the crease's centre.* A crease is a darker line a few pixels
//!    wide, whose two Canny edges bracket it, and an outline cue can lie
//!    millimetres beside its crease. Every proposal is moved onto the
//!    centre line of a crease along it if there is one: across the
//!    proposal, every millimetre, the darkest point of the luminance
//!    profile (±4 px, parabolic sub-pixel), then a total-least-squares
//!    line through them, kept if at least 60% of the samples found one and
//!    the line is within 5° and 6 mm of the proposal.
//!
//! Every proposal is snapped to its nearest edge points `(e_j, e_k)`,
//! `j < k`, and kept only if it is a valid hinge of the model as it stands
//! ([`BoxModel::add_hinge`] on a copy: inside the outline, not crossing
//! the model's confirmed hinges, not one of them). Proposals are *not*
//! checked against each other: they may cross, since most are tested and
//! rejected; after confirming one, add it to the model and propose again
//! (or filter the rest with `add_hinge`). Near-identical proposals (both
//! ends within [`ProposeConfig::merge_distance_m`], directions within
//! [`ProposeConfig::merge_angle_rad`]) are merged, keeping every source
//! and the best crease evidence. Printed lines and internal cuts look like
//! creases and are proposed too: telling them apart is what hinge testing
//! is for.
//!
//! # Example
//! ```
//! use amb_boxmodel::model::{BoxModel, BoxModelConfig};
//! use amb_boxmodel::propose::{propose, ProposalSource, ProposeConfig};
//! use amb_hw::Intrinsics;
//! use glam::{DAffine3, DVec2, DVec3};
//! // An L-shaped card (a 0.2 m square panel with a flap): its one concave
//! // corner at (0.05, 0.05) and a dark crease along x = 0.05.
//! let l = [(-0.1, -0.1), (0.1, -0.1), (0.1, 0.05), (0.05, 0.05), (0.05, 0.1), (-0.1, 0.1)];
//! let outline: Vec<DVec2> = l.iter().map(|&(x, y)| DVec2::new(x, y)).collect();
//! let model = BoxModel::from_polygon(&outline, &BoxModelConfig::default())?;
//! let k = Intrinsics::kinect_v1();
//! let camera_from_table = DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.6)) * DAffine3::from_rotation_x(std::f64::consts::PI);
//! let table_from_camera = camera_from_table.inverse();
//! let image = image::RgbImage::from_fn(k.width, k.height, |u, v| {
//!     let ray = DVec3::new((u as f64 + 0.5 - k.cx as f64) / k.fx as f64, (v as f64 + 0.5 - k.cy as f64) / k.fy as f64, 1.0);
//!     let (o, d) = (table_from_camera.translation, table_from_camera.transform_vector3(ray));
//!     let p = o - o.z / d.z * d;
//!     let inside = p.x.abs() < 0.1 && p.y.abs() < 0.1 && !(p.x > 0.05 && p.y > 0.05);
//!     if !inside { image::Rgb([40, 90, 60]) }
//!     else if (p.x - 0.05).abs() < 0.0015 { image::Rgb([150, 50, 30]) }
//!     else { image::Rgb([210, 70, 40]) }
//! });
//! let camera_from_box = camera_from_table * DAffine3::from_translation(model.centre_in_input().extend(0.0));
//! let found = propose(&model, &image, &k, &camera_from_box, &ProposeConfig::default())?;
//! let crease = found.proposals.iter().find(|p| p.sources.contains(&ProposalSource::Crease)).expect("a crease");
//! assert!(crease.sources.contains(&ProposalSource::ConcaveExtension));
//! let x = crease.start_m.x + model.centre_in_input().x;
//! assert!((x - 0.05).abs() < 0.002, "{x}");
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```

use amb_hw::Intrinsics;
use glam::{DAffine3, DVec2, DVec3};
use image::{GrayImage, Luma, RgbImage};
use imageproc::hough::{LineDetectionOptions, detect_lines};

use crate::BoxModelError;
use crate::fitness::project;
use crate::geom::{self, point_in_polygon, point_segment_distance};
use crate::model::{BoxModel, Hinge};

/// Parameters of [`propose`]. The thesis gives none (it proposed hinges by
/// hand); the defaults suit a top camera at 1–2 mm per pixel and creases
/// a few millimetres wide.
///
/// ```
/// use amb_boxmodel::propose::ProposeConfig;
/// let c = ProposeConfig::default();
/// assert_eq!((c.merge_distance_m, c.min_coverage, c.graze_m), (0.01, 0.6, 0.003));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ProposeConfig {
    /// Edgels closer than this to the projected outline are ignored (the
    /// outline's own edge; pixels). Default 4.
    pub margin_px: f64,
    /// Canny's low and high thresholds (imageproc's gradient scale).
    /// Default (5, 12): a crease darkens the card by about a quarter.
    pub canny: (f32, f32),
    /// A Hough line needs votes from this much edge length (m). Default
    /// 0.02.
    pub hough_min_m: f64,
    /// Hough non-maximum suppression radius (pixels and degrees). Default 4.
    pub hough_suppression: u32,
    /// At most this many Hough lines are examined (in the accumulator's
    /// order). Default 400.
    pub max_lines: usize,
    /// Edgels within this distance of a line support it (m). Default 0.003
    /// (Canny finds a thin dark line on both sides of its blurred valley,
    /// about 2 px from its middle).
    pub band_m: f64,
    /// Largest angle between an edgel's direction and a line it supports
    /// (rad). Default 20°.
    pub max_edgel_angle_rad: f64,
    /// Bin length of a line's coverage (m). Default 0.002.
    pub bin_m: f64,
    /// Smallest fraction of a chord covered by edgels for a crease
    /// proposal. Default 0.6.
    pub min_coverage: f64,
    /// Smallest covered length of a crease proposal (m). Default 0.02.
    pub min_crease_m: f64,
    /// A line closer than this to the outline touches it (m). Default
    /// 0.003.
    pub graze_m: f64,
    /// Shortest proposal (m). Default 0.02.
    pub min_hinge_m: f64,
    /// Smallest turn of a concave outline vertex (rad). Default 20°.
    pub min_concave_turn_rad: f64,
    /// Proposals whose ends are both within this distance are merged (m).
    /// Default 0.01.
    pub merge_distance_m: f64,
    /// ... and whose directions are within this angle (rad). Default 3°.
    pub merge_angle_rad: f64,
    /// A proposal's end within this distance of an outline vertex snaps to
    /// the vertex rather than the nearest edge point (m; hinges mostly end
    /// at corners, and the edge points are [`crate::model::BoxModelConfig::edge_spacing`]
    /// apart). Default 0.004.
    pub vertex_snap_m: f64,
}

impl Default for ProposeConfig {
    fn default() -> Self {
        Self {
            margin_px: 4.0,
            canny: (5.0, 12.0),
            hough_min_m: 0.02,
            hough_suppression: 4,
            max_lines: 400,
            band_m: 0.003,
            max_edgel_angle_rad: 20f64.to_radians(),
            bin_m: 0.002,
            min_coverage: 0.6,
            min_crease_m: 0.02,
            graze_m: 0.003,
            min_hinge_m: 0.02,
            min_concave_turn_rad: 20f64.to_radians(),
            merge_distance_m: 0.01,
            merge_angle_rad: 3f64.to_radians(),
            vertex_snap_m: 0.004,
        }
    }
}

impl ProposeConfig {
    fn validate(&self) -> Result<(), BoxModelError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(BoxModelError::InvalidProposeConfig {
                field,
                value,
                reason,
            })
        };
        for (field, v) in [
            ("hough_min_m", self.hough_min_m),
            ("band_m", self.band_m),
            ("bin_m", self.bin_m),
            ("graze_m", self.graze_m),
            ("min_hinge_m", self.min_hinge_m),
            ("merge_distance_m", self.merge_distance_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be finite and > 0");
            }
        }
        for (field, v) in [
            ("margin_px", self.margin_px),
            ("min_crease_m", self.min_crease_m),
            ("merge_angle_rad", self.merge_angle_rad),
            ("min_concave_turn_rad", self.min_concave_turn_rad),
            ("vertex_snap_m", self.vertex_snap_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v, "must be finite and ≥ 0");
            }
        }
        if !(self.max_edgel_angle_rad > 0.0 && self.max_edgel_angle_rad < 1.5) {
            return bad(
                "max_edgel_angle_rad",
                self.max_edgel_angle_rad,
                "must be in (0, 1.5)",
            );
        }
        if !(0.0..=1.0).contains(&self.min_coverage) {
            return bad("min_coverage", self.min_coverage, "must be in [0, 1]");
        }
        if !(self.canny.0 >= 0.0 && self.canny.0 <= self.canny.1 && self.canny.1.is_finite()) {
            return bad(
                "canny",
                self.canny.0 as f64,
                "needs 0 ≤ low ≤ high, both finite",
            );
        }
        Ok(())
    }
}

/// Where a proposal came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ProposalSource {
    /// A straight line of edgels inside the outline, extended to it.
    Crease,
    /// Two concave outline vertices joined.
    ConcavePair,
    /// A side of the outline continued past a concave vertex to the
    /// opposite outline.
    ConcaveExtension,
}

/// A potential hinge (6.4.4.1), to be tested (6.4.4.2).
#[derive(Debug, Clone, PartialEq)]
pub struct HingeProposal {
    /// The hinge `(e_j, e_k)`, `j < k`, valid for the model it was
    /// proposed for.
    pub hinge: Hinge,
    /// The proposal's end near `e_j`, canonical box frame (m), before
    /// snapping to the edge point.
    pub start_m: DVec2,
    /// The end near `e_k` (m).
    pub end_m: DVec2,
    /// Every cue that proposed it (sorted, no repeats).
    pub sources: Vec<ProposalSource>,
    /// Fraction of its length (between the ends, less
    /// [`ProposeConfig::graze_m`] at each) covered by edgels along it, in
    /// [0, 1]: the crease evidence.
    pub crease_coverage: f64,
    /// The covered length (m).
    pub crease_length_m: f64,
    /// Ranking score: `crease_coverage`, plus 0.5 when the outline's
    /// concave points propose it too.
    pub score: f64,
}

/// The result of [`propose`].
#[derive(Debug, Clone, PartialEq)]
pub struct Proposals {
    /// The proposals, best score first.
    pub proposals: Vec<HingeProposal>,
    /// Edgels inside the shrunk outline.
    pub edgels: usize,
    /// Hough lines examined.
    pub lines: usize,
    /// Concave outline vertices, as edge-point indices.
    pub concave_points: Vec<usize>,
}

/// An edgel in the box plane: position and unit direction along the edge
/// (m, canonical frame).
#[derive(Debug, Clone, Copy)]
struct Edgel {
    at: DVec2,
    along: DVec2,
}

/// A raw proposal before snapping and merging.
#[derive(Debug, Clone, Copy)]
struct Raw {
    a: DVec2,
    b: DVec2,
    source: ProposalSource,
}

/// Proposes potential hinges of `model` from the image it was built from
/// (see the module docs).
///
/// # Arguments
/// - `model`: the box model (its confirmed hinges, if any, are respected).
/// - `image`: the rectified colour image of the flat box, `intrinsics`'
///   size.
/// - `camera_from_box`: the pose of the model's canonical frame in the
///   camera (m); for a model from [`crate::outline::extract_outline`],
///   `camera_from_table · T(centre_in_input)`.
/// - `config`: detection settings.
///
/// # Errors
/// [`BoxModelError::InvalidProposeConfig`]; [`BoxModelError::FrameSize`]
/// when the image is not the intrinsics' size;
/// [`BoxModelError::NonFinitePose`];
/// [`BoxModelError::OutlineOutsideImage`] when an edge point does not
/// project into the image.
pub fn propose(
    model: &BoxModel,
    image: &RgbImage,
    intrinsics: &Intrinsics,
    camera_from_box: &DAffine3,
    config: &ProposeConfig,
) -> Result<Proposals, BoxModelError> {
    config.validate()?;
    let (w, h) = image.dimensions();
    if w != intrinsics.width || h != intrinsics.height || w < 3 || h < 3 {
        return Err(BoxModelError::FrameSize {
            width: w,
            height: h,
            expected_width: intrinsics.width,
            expected_height: intrinsics.height,
        });
    }
    if !(camera_from_box.matrix3.is_finite() && camera_from_box.translation.is_finite()) {
        return Err(BoxModelError::NonFinitePose);
    }
    let points = model.edge_points();
    // The outline in the image.
    let mut outline_px = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        match project(intrinsics, camera_from_box.transform_point3(p.extend(0.0))) {
            Some(q) if q.x >= 0.0 && q.y >= 0.0 && q.x < w as f64 && q.y < h as f64 => {
                outline_px.push(q)
            }
            q => {
                let q = q.unwrap_or(DVec2::splat(f64::NAN));
                return Err(BoxModelError::OutlineOutsideImage {
                    point: i,
                    u: q.x,
                    v: q.y,
                });
            }
        }
    }
    let n = points.len();
    let px_per_m = (0..n)
        .map(|i| {
            let j = (i + 1) % n;
            outline_px[i].distance(outline_px[j]) / points[i].distance(points[j]).max(1e-12)
        })
        .sum::<f64>()
        / n as f64;
    let box_from_camera = camera_from_box.inverse();
    let unproject = |q: DVec2| -> Option<DVec2> {
        let ray = DVec3::new(
            (q.x - intrinsics.cx as f64) / intrinsics.fx as f64,
            (q.y - intrinsics.cy as f64) / intrinsics.fy as f64,
            1.0,
        );
        let o = box_from_camera.translation;
        let d = box_from_camera.transform_vector3(ray);
        let t = -o.z / d.z;
        (t.is_finite() && t > 0.0).then(|| (o + t * d).truncate())
    };
    // Luminance at a continuous image point (bilinear; pixel centres at
    // +0.5).
    let raw_rgb = image.as_raw();
    let luma = |q: DVec2| -> Option<f64> {
        let (x, y) = (q.x - 0.5, q.y - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= w as f64 || y0 + 1.0 >= h as f64 {
            return None;
        }
        let g = |u: f64, v: f64| {
            let o = (v as usize * w as usize + u as usize) * 3;
            0.299 * raw_rgb[o] as f64
                + 0.587 * raw_rgb[o + 1] as f64
                + 0.114 * raw_rgb[o + 2] as f64
        };
        let (fx, fy) = (x - x0, y - y0);
        Some(
            (1.0 - fy) * ((1.0 - fx) * g(x0, y0) + fx * g(x0 + 1.0, y0))
                + fy * ((1.0 - fx) * g(x0, y0 + 1.0) + fx * g(x0 + 1.0, y0 + 1.0)),
        )
    };
    let vertices = outline_vertices(model);
    // A crease segment a–b (box plane) moved onto the centre line of the
    // crease: across it, every millimetre, the darkest point of the
    // luminance profile (±4 px, parabolic sub-pixel), then a
    // total-least-squares line through them, cut by the outline again.
    // A crease is a darker line a few pixels wide, so its two Canny edges
    // bracket it and a fit to edgels can lean towards one of them.
    let on_ridge = |a: DVec2, b: DVec2| -> Option<(DVec2, DVec2)> {
        let d = (b - a).try_normalize()?;
        let n = d.perp();
        let length = a.distance(b);
        let mut centres = Vec::new();
        let mut s = config.graze_m + 0.002;
        while s <= length - config.graze_m - 0.002 {
            let p = a + s * d;
            s += 0.001;
            let q = project(intrinsics, camera_from_box.transform_point3(p.extend(0.0)))?;
            let q1 = project(
                intrinsics,
                camera_from_box.transform_point3((p + 0.001 * n).extend(0.0)),
            )?;
            let Some(u) = (q1 - q).try_normalize() else {
                continue;
            };
            let profile: Option<Vec<f64>> =
                (-8..=8).map(|i| luma(q + 0.5 * i as f64 * u)).collect();
            let Some(profile) = profile else { continue };
            let (imin, &vmin) = profile
                .iter()
                .enumerate()
                .min_by(|x, y| x.1.total_cmp(y.1))?;
            let ends = 0.5 * (profile[0] + profile[16]);
            if imin == 0 || imin == 16 || ends - vmin < 6.0 {
                continue;
            }
            let (l, c, r) = (profile[imin - 1], vmin, profile[imin + 1]);
            let curv = l - 2.0 * c + r;
            let frac = if curv > 1e-9 {
                0.5 * (l - r) / curv
            } else {
                0.0
            };
            let t = 0.5 * (imin as f64 - 8.0 + frac.clamp(-0.5, 0.5));
            if let Some(centre) = unproject(q + t * u) {
                centres.push(centre);
            }
        }
        let usable = length - 2.0 * (config.graze_m + 0.002);
        if (centres.len() as f64) < (0.6 * usable / 0.001).max(10.0) {
            return None;
        }
        let (mean, dir) = geom::fit_line(&centres, d)?;
        // It must stay the same crease (the profile reaches ±4 px, about
        // ±6 mm from above; an outline cue may be that far from its crease).
        if dir.dot(d) < 5f64.to_radians().cos() || (mean - a).perp_dot(d).abs() > 0.006 {
            return None;
        }
        let middle = (0.5 * (a + b) - mean).dot(dir);
        chords(mean, dir, &vertices, config)
            .into_iter()
            .find(|&(t0, t1)| t0 <= middle && middle <= t1)
            .map(|(t0, t1)| (mean + t0 * dir, mean + t1 * dir))
    };
    // 1. Edgels inside the shrunk outline, in a region around it.
    let (lo, hi) = outline_px.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let x0 = (lo.x - 4.0).floor().max(0.0) as u32;
    let y0 = (lo.y - 4.0).floor().max(0.0) as u32;
    let x1 = ((hi.x + 4.0).ceil() as u32).min(w);
    let y1 = ((hi.y + 4.0).ceil() as u32).min(h);
    let (rw, rh) = (x1 - x0, y1 - y0);
    let raw = image.as_raw();
    let grey = GrayImage::from_fn(rw, rh, |u, v| {
        let o = ((y0 + v) as usize * w as usize + (x0 + u) as usize) * 3;
        let y = (77 * raw[o] as u32 + 150 * raw[o + 1] as u32 + 29 * raw[o + 2] as u32 + 128) >> 8;
        Luma([y as u8])
    });
    let edges = imageproc::edges::canny(&grey, config.canny.0, config.canny.1);
    let gx = imageproc::gradients::horizontal_sobel(&grey);
    let gy = imageproc::gradients::vertical_sobel(&grey);
    let mut votes = GrayImage::new(rw, rh);
    let mut edgels = Vec::new();
    for v in 0..rh {
        for u in 0..rw {
            if edges.get_pixel(u, v).0[0] == 0 {
                continue;
            }
            let q = DVec2::new((x0 + u) as f64 + 0.5, (y0 + v) as f64 + 0.5);
            if !point_in_polygon(q, &outline_px)
                || polygon_distance(q, &outline_px) < config.margin_px
            {
                continue;
            }
            let g = DVec2::new(
                gx.get_pixel(u, v).0[0] as f64,
                gy.get_pixel(u, v).0[0] as f64,
            );
            let Some(t_px) = DVec2::new(-g.y, g.x).try_normalize() else {
                continue;
            };
            let (Some(at), Some(ahead)) = (unproject(q), unproject(q + t_px)) else {
                continue;
            };
            let Some(along) = (ahead - at).try_normalize() else {
                continue;
            };
            votes.put_pixel(u, v, Luma([255]));
            edgels.push(Edgel { at, along });
        }
    }
    let mut raws: Vec<Raw> = Vec::new();
    // 2. Creases: Hough lines, refitted and cut into chords.
    let mut lines = detect_lines(
        &votes,
        LineDetectionOptions {
            vote_threshold: ((config.hough_min_m * px_per_m).round() as u32).max(5),
            suppression_radius: config.hough_suppression,
        },
    );
    lines.truncate(config.max_lines);
    let cos_max = config.max_edgel_angle_rad.cos();
    let mut fitted: Vec<(DVec2, DVec2)> = Vec::new();
    for line in &lines {
        let theta = (line.angle_in_degrees as f64).to_radians();
        let normal = DVec2::new(theta.cos(), theta.sin());
        let dir = DVec2::new(-theta.sin(), theta.cos());
        let base = normal * line.r as f64 + DVec2::new(x0 as f64 + 0.5, y0 as f64 + 0.5);
        let (Some(a), Some(b)) = (unproject(base - 40.0 * dir), unproject(base + 40.0 * dir))
        else {
            continue;
        };
        let Some(mut d) = (b - a).try_normalize() else {
            continue;
        };
        let mut c = a;
        let mut ok = true;
        for band in [3.0 * config.band_m, 2.0 * config.band_m, config.band_m] {
            match fit_line(
                &edgels,
                c,
                d,
                band,
                cos_max,
                (f64::NEG_INFINITY, f64::INFINITY),
            ) {
                Some((c2, d2)) => (c, d) = (c2, d2),
                None => {
                    ok = false;
                    break;
                }
            }
        }
        if !ok {
            continue;
        }
        // The same line found twice (the two sides of one crease).
        if fitted.iter().any(|(c2, d2)| {
            d.dot(*d2).abs() > (0.5f64).to_radians().cos()
                && (c - *c2).perp_dot(*d2).abs() < 0.5 * config.band_m
        }) {
            continue;
        }
        fitted.push((c, d));
        let covered = coverage_bins(&edgels, c, d, config.band_m, cos_max, config.bin_m);
        for (s0, s1) in chords(c, d, &vertices, config) {
            let (frac, _) = coverage(&covered, s0, s1, config);
            let length = (s1 - s0 - 2.0 * config.graze_m).max(0.0) * frac;
            if frac >= config.min_coverage && length >= config.min_crease_m {
                let (a, b) = (c + s0 * d, c + s1 * d);
                let (a, b) = refine_on_crease(&edgels, a, b, &vertices, config).unwrap_or((a, b));
                let (a, b) = on_ridge(a, b).unwrap_or((a, b));
                raws.push(Raw {
                    a,
                    b,
                    source: ProposalSource::Crease,
                });
            }
        }
    }
    // 3. Concave points: pairs and side extensions.
    let concave = concave_vertices(&vertices, config.min_concave_turn_rad);
    let near = config.graze_m + 0.002;
    for (i, &va) in concave.iter().enumerate() {
        let a = vertices[va];
        for &vb in &concave[i + 1..] {
            let b = vertices[vb];
            let Some(d) = (b - a).try_normalize() else {
                continue;
            };
            let length = a.distance(b);
            if chords(a, d, &vertices, config)
                .iter()
                .any(|&(s0, s1)| s0.abs() <= near && (s1 - length).abs() <= near)
            {
                raws.push(Raw {
                    a,
                    b,
                    source: ProposalSource::ConcavePair,
                });
            }
        }
        let m = vertices.len();
        for neighbour in [vertices[(va + m - 1) % m], vertices[(va + 1) % m]] {
            let Some(d) = (a - neighbour).try_normalize() else {
                continue;
            };
            if let Some(&(_, s1)) = chords(a, d, &vertices, config)
                .iter()
                .find(|&&(s0, s1)| s0.abs() <= near && s1 > 0.0)
            {
                raws.push(Raw {
                    a,
                    b: a + s1 * d,
                    source: ProposalSource::ConcaveExtension,
                });
            }
        }
    }
    // 4. Crease evidence of every proposal (outline cues moved onto a
    // crease along them, if there is one), snapping, validity, merging.
    for r in raws
        .iter_mut()
        .filter(|r| r.source != ProposalSource::Crease)
    {
        let refined = refine_on_crease(&edgels, r.a, r.b, &vertices, config)
            .map(|(a, b)| on_ridge(a, b).unwrap_or((a, b)))
            .or_else(|| on_ridge(r.a, r.b));
        if let Some((a, b)) = refined {
            let moved = a
                .distance(r.a)
                .min(a.distance(r.b))
                .max(b.distance(r.a).min(b.distance(r.b)));
            if moved <= config.merge_distance_m {
                (r.a, r.b) = (a, b);
            }
        }
    }
    let vertex_points: Vec<usize> = (0..).map_while(|v| model.vertex_edge_point(v)).collect();
    let mut scored: Vec<HingeProposal> = Vec::new();
    for r in &raws {
        let Some(d) = (r.b - r.a).try_normalize() else {
            continue;
        };
        let length = r.a.distance(r.b);
        if length < config.min_hinge_m {
            continue;
        }
        let covered = coverage_bins(&edgels, r.a, d, config.band_m, cos_max, config.bin_m);
        let (frac, _) = coverage(&covered, 0.0, length, config);
        let crease_length_m = (length - 2.0 * config.graze_m).max(0.0) * frac;
        let snap = |p: DVec2| {
            vertex_points
                .iter()
                .map(|&i| (model.edge_points()[i].distance(p), i))
                .filter(|&(d, _)| d <= config.vertex_snap_m)
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map_or_else(|| model.nearest_edge_point(p), |(_, i)| i)
        };
        let (j, k) = (snap(r.a), snap(r.b));
        if j == k {
            continue;
        }
        let (hinge, start_m, end_m) = if j < k {
            (Hinge { start: j, end: k }, r.a, r.b)
        } else {
            (Hinge { start: k, end: j }, r.b, r.a)
        };
        scored.push(HingeProposal {
            hinge,
            start_m,
            end_m,
            sources: vec![r.source],
            crease_coverage: frac,
            crease_length_m,
            score: 0.0,
        });
    }
    // Crease geometry first: it is measured along the crease itself.
    scored.sort_by(|a, b| {
        let key = |p: &HingeProposal| (p.sources[0] != ProposalSource::Crease, -p.crease_coverage);
        key(a)
            .partial_cmp(&key(b))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let cos_merge = config.merge_angle_rad.cos();
    let mut merged: Vec<HingeProposal> = Vec::new();
    for p in scored {
        let same = merged.iter_mut().find(|q| {
            let ends = (p.start_m.distance(q.start_m) <= config.merge_distance_m
                && p.end_m.distance(q.end_m) <= config.merge_distance_m)
                || (p.start_m.distance(q.end_m) <= config.merge_distance_m
                    && p.end_m.distance(q.start_m) <= config.merge_distance_m);
            let (dp, dq) = (
                (p.end_m - p.start_m).normalize_or_zero(),
                (q.end_m - q.start_m).normalize_or_zero(),
            );
            ends && dp.dot(dq).abs() >= cos_merge
        });
        match same {
            Some(q) => {
                q.sources.extend(&p.sources);
                q.sources.sort();
                q.sources.dedup();
                if p.crease_coverage > q.crease_coverage {
                    q.crease_coverage = p.crease_coverage;
                    q.crease_length_m = p.crease_length_m;
                }
            }
            None => {
                if p.hinge.start != p.hinge.end
                    && model.clone().add_hinge(p.hinge.start, p.hinge.end).is_ok()
                {
                    merged.push(p);
                }
            }
        }
    }
    for p in &mut merged {
        let outline = p.sources.iter().any(|s| *s != ProposalSource::Crease);
        p.score = p.crease_coverage + if outline { 0.5 } else { 0.0 };
    }
    merged.sort_by(|a, b| b.score.total_cmp(&a.score));
    Ok(Proposals {
        proposals: merged,
        edgels: edgels.len(),
        lines: lines.len(),
        concave_points: concave
            .iter()
            .filter_map(|&v| model.vertex_edge_point(v))
            .collect(),
    })
}

/// The model's outline polygon: its input vertices (canonical, m), in
/// edge-point (clockwise) order.
fn outline_vertices(model: &BoxModel) -> Vec<DVec2> {
    let mut indices: Vec<usize> = (0..).map_while(|v| model.vertex_edge_point(v)).collect();
    indices.sort_unstable();
    indices.dedup();
    indices.iter().map(|&i| model.edge_points()[i]).collect()
}

/// Indices of the reflex vertices of a clockwise polygon that turn by at
/// least `min_turn` (rad).
fn concave_vertices(poly: &[DVec2], min_turn: f64) -> Vec<usize> {
    let m = poly.len();
    (0..m)
        .filter(|&i| {
            let (a, b, c) = (poly[(i + m - 1) % m], poly[i], poly[(i + 1) % m]);
            let (u, v) = (b - a, c - b);
            let turn = u.perp_dot(v).atan2(u.dot(v));
            // Clockwise: the interior is on the right; a left turn is reflex.
            turn >= min_turn.max(1e-9)
        })
        .collect()
}

/// Total-least-squares line through the edgels within `band` (m) of the
/// line (c, d) whose direction is within acos(`cos_max`) of d.
fn fit_line(
    edgels: &[Edgel],
    c: DVec2,
    d: DVec2,
    band: f64,
    cos_max: f64,
    extent: (f64, f64),
) -> Option<(DVec2, DVec2)> {
    let near: Vec<DVec2> = edgels
        .iter()
        .filter(|e| {
            let s = (e.at - c).dot(d);
            (e.at - c).perp_dot(d).abs() <= band
                && e.along.dot(d).abs() >= cos_max
                && s >= extent.0
                && s <= extent.1
        })
        .map(|e| e.at)
        .collect();
    if near.len() < 5 {
        return None;
    }
    geom::fit_line(&near, d)
}

/// The segment `a`–`b` moved onto the crease along it: the line refitted
/// four times to the edgels between its ends within 3, 2, 1 and 1 times
/// [`ProposeConfig::band_m`] of it, then cut by the outline again, the chord that holds
/// the segment's middle. `None` when the edgels along it cover less than
/// [`ProposeConfig::min_coverage`] of it.
fn refine_on_crease(
    edgels: &[Edgel],
    a: DVec2,
    b: DVec2,
    poly: &[DVec2],
    config: &ProposeConfig,
) -> Option<(DVec2, DVec2)> {
    let cos_max = config.max_edgel_angle_rad.cos();
    let length = a.distance(b);
    let mut d = (b - a).try_normalize()?;
    let mut c = a;
    let (mut s0, mut s1) = (0.0, length);
    for band in [3.0, 2.0, 1.0, 1.0].map(|f| f * config.band_m) {
        let (c2, d2) = fit_line(
            edgels,
            c,
            d,
            band,
            cos_max,
            (s0 + config.graze_m, s1 - config.graze_m),
        )?;
        // Keep the ends' parameters on the new line.
        let (pa, pb) = (c + s0 * d, c + s1 * d);
        (c, d) = (c2, d2);
        (s0, s1) = ((pa - c).dot(d), (pb - c).dot(d));
    }
    let covered = coverage_bins(edgels, c, d, config.band_m, cos_max, config.bin_m);
    if coverage(&covered, s0, s1, config).0 < config.min_coverage {
        return None;
    }
    let middle = 0.5 * (s0 + s1);
    chords(c, d, poly, config)
        .into_iter()
        .find(|&(t0, t1)| t0 <= middle && middle <= t1)
        .map(|(t0, t1)| (c + t0 * d, c + t1 * d))
}

/// Coverage bins (index ⌊s / bin⌋ along the line from c) holding an edgel
/// that supports the line (c, d).
fn coverage_bins(
    edgels: &[Edgel],
    c: DVec2,
    d: DVec2,
    band: f64,
    cos_max: f64,
    bin: f64,
) -> std::collections::BTreeSet<i64> {
    edgels
        .iter()
        .filter(|e| (e.at - c).perp_dot(d).abs() <= band && e.along.dot(d).abs() >= cos_max)
        .map(|e| ((e.at - c).dot(d) / bin).floor() as i64)
        .collect()
}

/// Fraction of the bins of `[s0 + graze, s1 − graze]` that are covered,
/// and how many bins that range has.
fn coverage(
    covered: &std::collections::BTreeSet<i64>,
    s0: f64,
    s1: f64,
    config: &ProposeConfig,
) -> (f64, usize) {
    let (a, b) = (s0 + config.graze_m, s1 - config.graze_m);
    if b <= a {
        return (0.0, 0);
    }
    let first = (a / config.bin_m).floor() as i64;
    let last = (b / config.bin_m).ceil() as i64 - 1;
    let total = (last - first + 1).max(1) as usize;
    let hit = covered.range(first..=last).count();
    (hit as f64 / total as f64, total)
}

/// The pieces of the line `c + s d` inside the polygon that do not come
/// within `graze_m` of it, as `(s0, s1)` with both ends moved onto the
/// outline (to the point nearest to it within `graze_m` beyond the free
/// piece); pieces shorter than `min_hinge_m` are dropped.
fn chords(c: DVec2, d: DVec2, poly: &[DVec2], config: &ProposeConfig) -> Vec<(f64, f64)> {
    let step = 0.0005;
    let reach = poly.iter().map(|p| p.distance(c)).fold(0.0, f64::max) + 0.01;
    let count = (2.0 * reach / step).ceil() as usize + 1;
    let samples: Vec<(f64, f64, bool)> = (0..count)
        .map(|i| {
            let s = -reach + i as f64 * step;
            let p = c + s * d;
            let dist = polygon_distance(p, poly);
            (s, dist, point_in_polygon(p, poly) && dist > config.graze_m)
        })
        .collect();
    let window = (config.graze_m / step).ceil() as usize + 1;
    let mut out = Vec::new();
    let mut i = 0;
    while i < samples.len() {
        if !samples[i].2 {
            i += 1;
            continue;
        }
        let start = i;
        while i < samples.len() && samples[i].2 {
            i += 1;
        }
        let end = i - 1;
        if start == 0 || i >= samples.len() {
            continue; // cannot happen: the ends lie beyond the polygon
        }
        // The nearest-to-the-outline sample within the window beyond each
        // end (ties towards the free piece).
        let before = (start.saturating_sub(window)..start)
            .rev()
            .min_by(|&a, &b| samples[a].1.total_cmp(&samples[b].1))
            .unwrap_or(start - 1);
        let after = (i..(i + window).min(samples.len()))
            .min_by(|&a, &b| samples[a].1.total_cmp(&samples[b].1))
            .unwrap_or(end + 1);
        let (s0, s1) = (samples[before].0, samples[after].0);
        if s1 - s0 >= config.min_hinge_m {
            out.push((s0, s1));
        }
    }
    out
}

/// Distance from `p` to the closed polygon's boundary.
fn polygon_distance(p: DVec2, poly: &[DVec2]) -> f64 {
    let m = poly.len();
    (0..m)
        .map(|i| point_segment_distance(p, poly[i], poly[(i + 1) % m]))
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An L (clockwise): a 0.2 m square less its top-right 0.05 m corner.
    fn ell() -> Vec<DVec2> {
        [
            (-0.1, -0.1),
            (-0.1, 0.1),
            (0.05, 0.1),
            (0.05, 0.05),
            (0.1, 0.05),
            (0.1, -0.1),
        ]
        .iter()
        .map(|&(x, y)| DVec2::new(x, y))
        .collect()
    }

    #[test]
    fn the_l_has_one_concave_vertex() {
        assert_eq!(concave_vertices(&ell(), 0.3), vec![3]);
    }

    #[test]
    fn chords_end_on_the_outline_and_split_where_the_line_grazes_it() {
        let c = ProposeConfig::default();
        // Across the square at y = 0: one chord from x = −0.1 to 0.1.
        let ch = chords(DVec2::ZERO, DVec2::X, &ell(), &c);
        assert_eq!(ch.len(), 1);
        assert!(
            (ch[0].0 + 0.1).abs() < 1e-3 && (ch[0].1 - 0.1).abs() < 1e-3,
            "{ch:?}"
        );
        // Along y = 0.05 the line runs into the notch's side at x = 0.05
        // and then along the outline: one chord, ending at the vertex.
        let ch = chords(DVec2::new(0.0, 0.05), DVec2::X, &ell(), &c);
        assert_eq!(ch.len(), 1, "{ch:?}");
        assert!(
            (ch[0].0 + 0.1).abs() < 1e-3 && (ch[0].1 - 0.05).abs() < 1e-3,
            "{ch:?}"
        );
    }
}
