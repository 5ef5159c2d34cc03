//! # How well a box state explains an image (thesis 6.4.2.1–6.4.2.2)
//!
//! A box state `b = (E, θ)` (eq. 6.1: the root face's pose in the camera
//! and the hinge angles) is scored against an image by
//!
//! ```text
//! boxfit(b, I)    = (1 − λ) edgefit(b, I) + λ colourfit(b, I)              (6.5)
//! edgefit(b, I)   = 1/V Σᵢ | (1 − |dᵢ|/Dᵢ) n̂'(eᵢ)ᵀ ôᵢ |                     (6.6)
//! colourfit(b, I) = (1 − d(B, I) + η d(B, E)) / (1 + η)                     (6.7)
//! d(H₁, H₂)       = sqrt(1 − Σ_b sqrt(H₁(b) H₂(b)) / sqrt(H̄₁ H̄₂ B²))         (6.8, 6.9)
//! ```
//!
//! with λ = 0.3 and η = 1.5 as in the thesis. `edgefit` is directional
//! chamfer matching (Liu et al. 2010): each of the V edge points that
//! project into the image (pinhole, eqs. 6.2–6.4) searches along its
//! projected normal `n̂'`, up to `Dᵢ` pixels (the projection of 2.5 cm in
//! model space), for the nearest Canny edgel, at distance `dᵢ`, whose
//! gradient direction is `ôᵢ`. `colourfit` compares the hue–saturation
//! histogram `B` of the box (a [`ColourModel`]) with the histograms `I` of
//! sample points inside the projected box and `E` of sample points just
//! outside it, along the edge normals (Fig. 6.5), by the normalised
//! Hellinger distance.
//!
//! [`FrameFeatures`] holds what the image contributes (edgels, their
//! gradient directions, every pixel's histogram bin), computed once per
//! image; [`Fitness`] holds the model's sample points; scoring a state then
//! costs a few microseconds, which the tracker's global search needs.
//!
//! ```
//! use amb_boxmodel::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
//! use amb_boxmodel::model::{BoxModel, BoxModelConfig};
//! use amb_hw::Intrinsics;
//! use glam::{DAffine3, DVec2, DVec3};
//! // A 0.2 m square card, 0.6 m below a camera looking straight down.
//! let square = [DVec2::new(-0.1, -0.1), DVec2::new(0.1, -0.1), DVec2::new(0.1, 0.1), DVec2::new(-0.1, 0.1)];
//! let model = BoxModel::from_polygon(&square, &BoxModelConfig::default())?;
//! let k = Intrinsics::kinect_v1();
//! let pose = DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.6)) * DAffine3::from_rotation_x(std::f64::consts::PI);
//! // Its image: card-coloured where the square projects, table elsewhere.
//! let image = image::RgbImage::from_fn(k.width, k.height, |u, v| {
//!     let (x, y) = ((u as f64 + 0.5 - k.cx as f64) * 0.6 / k.fx as f64, (v as f64 + 0.5 - k.cy as f64) * 0.6 / k.fy as f64);
//!     if x.abs() < 0.1 && y.abs() < 0.1 { image::Rgb([210, 60, 40]) } else { image::Rgb([40, 90, 60]) }
//! });
//! let config = FitnessConfig::default();
//! let frame = FrameFeatures::new(&image, &config)?;
//! let colour = ColourModel::from_state(&frame, &model, &k, &pose, &[], &config)?;
//! let fitness = Fitness::new(&model, colour, &config)?;
//! let right = fitness.boxfit(&frame, &k, &pose, &[])?;
//! let shifted = DAffine3::from_translation(DVec3::new(0.03, 0.0, 0.0)) * pose;
//! assert!(right > 0.9 && fitness.boxfit(&frame, &k, &shifted, &[])? < right - 0.2);
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```

use amb_hw::Intrinsics;
use glam::{DAffine3, DVec2, DVec3};
use image::RgbImage;

use crate::BoxModelError;
use crate::geom::{point_in_polygon, signed_area};
use crate::model::BoxModel;

/// Parameters of the fitness functions.
#[derive(Debug, Clone, PartialEq)]
pub struct FitnessConfig {
    /// λ of eq. 6.5, the weight of `colourfit`. Thesis: 0.3.
    pub lambda: f64,
    /// η of eq. 6.7, the weight of the outside histogram. Thesis: 1.5.
    pub eta: f64,
    /// Search distance along each projected normal, in model space (m):
    /// `Dᵢ` of eq. 6.6 is its projection. Thesis: 2.5 cm.
    pub search_m: f64,
    /// Canny's low and high hysteresis thresholds (imageproc's gradient
    /// scale, at most 1140).
    pub canny: (f32, f32),
    /// Canny's Gaussian blur, standard deviation (pixels; imageproc's is
    /// 1.4).
    pub canny_sigma: f32,
    /// Edges from the colour gradient (the strongest of R, G, B at each
    /// pixel, [`crate::edges::canny_colour`]) rather than the luminance's:
    /// a printed box on a table can differ in colour much more than in
    /// brightness. Default `true`; the thesis does not say which it used.
    pub colour_edges: bool,
    /// Hue bins of the histograms (over 360°).
    pub hue_bins: usize,
    /// Saturation bins of the histograms (over [0, 1]).
    pub saturation_bins: usize,
    /// Spacing of the interior sample points in each face (m).
    pub interior_spacing_m: f64,
    /// At most this many interior sample points (the spacing grows to fit).
    pub max_interior_samples: usize,
    /// Distance of the exterior sample points outside the edge, along the
    /// edge normals (m).
    pub exterior_offset_m: f64,
    /// Every this-many-th edge point gets an exterior sample point.
    pub exterior_stride: usize,
}

impl Default for FitnessConfig {
    fn default() -> Self {
        Self {
            lambda: 0.3,
            eta: 1.5,
            search_m: 0.025,
            canny: (15.0, 40.0),
            canny_sigma: 1.4,
            colour_edges: true,
            hue_bins: 18,
            saturation_bins: 8,
            interior_spacing_m: 0.01,
            max_interior_samples: 600,
            exterior_offset_m: 0.015,
            exterior_stride: 2,
        }
    }
}

impl FitnessConfig {
    fn validate(&self) -> Result<(), BoxModelError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(BoxModelError::InvalidFitnessConfig {
                field,
                value,
                reason,
            })
        };
        if !(0.0..=1.0).contains(&self.lambda) {
            return bad("lambda", self.lambda, "must be in [0, 1]");
        }
        if !(self.eta.is_finite() && self.eta >= 0.0) {
            return bad("eta", self.eta, "must be finite and ≥ 0");
        }
        for (field, v) in [
            ("search_m", self.search_m),
            ("interior_spacing_m", self.interior_spacing_m),
            ("exterior_offset_m", self.exterior_offset_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be finite and > 0");
            }
        }
        if !(self.canny_sigma.is_finite() && self.canny_sigma > 0.0 && self.canny_sigma <= 10.0) {
            return bad("canny_sigma", self.canny_sigma as f64, "must be in (0, 10]");
        }
        if !(self.canny.0 >= 0.0 && self.canny.0 <= self.canny.1 && self.canny.1.is_finite()) {
            return bad(
                "canny",
                self.canny.0 as f64,
                "needs 0 ≤ low ≤ high, both finite",
            );
        }
        for (field, v) in [
            ("hue_bins", self.hue_bins),
            ("saturation_bins", self.saturation_bins),
            ("max_interior_samples", self.max_interior_samples),
            ("exterior_stride", self.exterior_stride),
        ] {
            if v == 0 || v > 4096 {
                return bad(field, v as f64, "must be in 1..=4096");
            }
        }
        Ok(())
    }

    fn bins(&self) -> usize {
        self.hue_bins * self.saturation_bins
    }
}

/// A rectangle of an image (pixels): columns `x..x + width`, rows
/// `y..y + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Roi {
    /// First column.
    pub x: u32,
    /// First row.
    pub y: u32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

/// What an image contributes to the fitness (computed once per image):
/// Canny edgels with their unit gradient directions `ô`, and the
/// hue–saturation bin of every pixel, inside a region of interest (the
/// whole image, or where the tracked box can be:
/// [`BoxTracker::roi`](crate::track::BoxTracker::roi)). Outside it there
/// are no edgels and no colour samples.
#[derive(Debug, Clone)]
pub struct FrameFeatures {
    width: u32,
    height: u32,
    roi: Roi,
    /// Unit gradient direction at edgels, `None` elsewhere; row-major in
    /// the region.
    edgels: Vec<Option<[f32; 2]>>,
    /// Histogram bin of each pixel, row-major in the region.
    bins: Vec<u16>,
    bin_count: usize,
}

impl FrameFeatures {
    /// Edgels (Canny on the luminance, [`crate::edges`]) with Sobel gradient
    /// directions, and hue–saturation bins (HSV, value ignored: resilient to
    /// illumination, as the thesis says), over the whole image.
    ///
    /// # Errors
    /// [`BoxModelError::EmptyImage`] for an image without pixels;
    /// [`BoxModelError::InvalidFitnessConfig`].
    pub fn new(image: &RgbImage, config: &FitnessConfig) -> Result<Self, BoxModelError> {
        Self::in_region(image, config, None)
    }

    /// As [`FrameFeatures::new`], inside `roi` only (clipped to the image;
    /// `None` is the whole image). Canny's blur and hysteresis see the
    /// region alone, so give it a few pixels of margin.
    ///
    /// # Errors
    /// As [`FrameFeatures::new`].
    pub fn in_region(
        image: &RgbImage,
        config: &FitnessConfig,
        roi: Option<Roi>,
    ) -> Result<Self, BoxModelError> {
        config.validate()?;
        let (w, h) = image.dimensions();
        if w == 0 || h == 0 {
            return Err(BoxModelError::EmptyImage {
                width: w,
                height: h,
                expected_width: w.max(1),
                expected_height: h.max(1),
            });
        }
        let roi = match roi {
            None => Roi {
                x: 0,
                y: 0,
                width: w,
                height: h,
            },
            Some(r) => {
                let x = r.x.min(w);
                let y = r.y.min(h);
                Roi {
                    x,
                    y,
                    width: r.width.min(w - x),
                    height: r.height.min(h - y),
                }
            }
        };
        let (rw, rh) = (roi.width, roi.height);
        let raw = image.as_raw();
        let stride = w as usize * 3;
        let at = |u: u32, v: u32| {
            let o = (roi.y + v) as usize * stride + (roi.x + u) as usize * 3;
            [raw[o], raw[o + 1], raw[o + 2]]
        };
        // One pass: the histogram bins, and the planes Canny runs on (the
        // three channels for colour edges, else the Rec. 601 luma in
        // integers, weights 77, 150, 29 of 256).
        let n = rw as usize * rh as usize;
        let mut bins = Vec::with_capacity(n);
        let planes_count = if config.colour_edges { 3 } else { 1 };
        let mut planes = vec![Vec::with_capacity(n); planes_count];
        for v in 0..rh {
            for u in 0..rw {
                let p = at(u, v);
                bins.push(hs_bin(p, config) as u16);
                if config.colour_edges {
                    for (plane, c) in planes.iter_mut().zip(p) {
                        plane.push(c);
                    }
                } else {
                    let y = (77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32 + 128) >> 8;
                    planes[0].push(y as u8);
                }
            }
        }
        let refs: Vec<&[u8]> = planes.iter().map(|p| p.as_slice()).collect();
        let edges = crate::edges::canny_planes(
            &refs,
            rw,
            rh,
            config.canny_sigma,
            config.canny.0,
            config.canny.1,
        );
        let edgels = edges
            .edgels()
            .iter()
            .zip(edges.gx().iter().zip(edges.gy()))
            .map(|(&e, (&x, &y))| {
                if !e {
                    return None;
                }
                let len = (x * x + y * y).sqrt();
                (len > 0.0).then(|| [x / len, y / len])
            })
            .collect();
        Ok(Self {
            width: w,
            height: h,
            roi,
            edgels,
            bins,
            bin_count: config.bins(),
        })
    }

    /// Image width (pixels).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height (pixels).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The region the features cover.
    pub fn roi(&self) -> Roi {
        self.roi
    }

    /// Number of edgels.
    pub fn edgel_count(&self) -> usize {
        self.edgels.iter().filter(|e| e.is_some()).count()
    }

    /// Whether continuous image point `p` lies in the image.
    fn in_image(&self, p: DVec2) -> bool {
        p.x >= 0.0 && p.y >= 0.0 && p.x < self.width as f64 && p.y < self.height as f64
    }

    /// Index (in the region's arrays) of the pixel containing continuous
    /// image point `p`, if inside the region.
    fn pixel(&self, p: DVec2) -> Option<usize> {
        let (x, y) = (p.x - self.roi.x as f64, p.y - self.roi.y as f64);
        (x >= 0.0 && y >= 0.0 && x < self.roi.width as f64 && y < self.roi.height as f64)
            .then(|| y as usize * self.roi.width as usize + x as usize)
    }

    /// Image coordinates of the centre of region pixel `i`.
    fn centre(&self, i: usize) -> DVec2 {
        let w = self.roi.width as usize;
        DVec2::new(
            (i % w) as f64 + self.roi.x as f64 + 0.5,
            (i / w) as f64 + self.roi.y as f64 + 0.5,
        )
    }
}

/// The hue–saturation bin of an RGB colour (HSV: hue over 360°,
/// saturation `(max − min) / max`), in integer arithmetic.
fn hs_bin(p: [u8; 3], config: &FitnessConfig) -> usize {
    let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    let (hb, sb) = (config.hue_bins as i32, config.saturation_bins as i32);
    if delta == 0 {
        return 0;
    }
    // Hue in sixths of the circle, scaled by delta: h6 ∈ [0, 6·delta).
    let h6 = if max == r {
        (g - b).rem_euclid(6 * delta)
    } else if max == g {
        b - r + 2 * delta
    } else {
        r - g + 4 * delta
    };
    let hue = ((h6 * hb) / (6 * delta)).min(hb - 1);
    let sat = ((delta * sb) / max).min(sb - 1);
    (hue * sb + sat) as usize
}

/// Normalised Hellinger distance (eqs. 6.8–6.9) of two histograms of the
/// same length; 1 when either is empty.
pub fn hellinger(h1: &[f64], h2: &[f64]) -> f64 {
    let (s1, s2): (f64, f64) = (h1.iter().sum(), h2.iter().sum());
    if !(s1 > 0.0 && s2 > 0.0) || h1.len() != h2.len() {
        return 1.0;
    }
    // sqrt(H̄₁ H̄₂ B²) = sqrt(Σ H₁ · Σ H₂).
    let bc: f64 = h1.iter().zip(h2).map(|(a, b)| (a * b).sqrt()).sum::<f64>() / (s1 * s2).sqrt();
    (1.0 - bc).max(0.0).sqrt()
}

/// `B`, the hue–saturation histogram of a box (6.4.2.2). The thesis built
/// it from frames in which the box had been marked by hand; here it is
/// built from any frame and a state known to be right (e.g. the outline
/// image with the pose it gave).
#[derive(Debug, Clone, PartialEq)]
pub struct ColourModel {
    histogram: Vec<f64>,
}

impl ColourModel {
    /// A model from a histogram (bin `h · saturation_bins + s`).
    ///
    /// # Errors
    /// [`BoxModelError::EmptyHistogram`] if it has no positive count or a
    /// negative or non-finite one.
    pub fn from_histogram(histogram: Vec<f64>) -> Result<Self, BoxModelError> {
        if histogram.iter().any(|v| !(v.is_finite() && *v >= 0.0))
            || !(histogram.iter().sum::<f64>() > 0.0)
        {
            return Err(BoxModelError::EmptyHistogram);
        }
        Ok(Self { histogram })
    }

    /// The histogram of the interior sample points of `model` in state
    /// (`camera_from_box`, `angles`) in `frame`.
    ///
    /// # Errors
    /// [`BoxModelError::EmptyHistogram`] if no sample point falls in the
    /// image; the errors of [`BoxModel::face_motions`].
    pub fn from_state(
        frame: &FrameFeatures,
        model: &BoxModel,
        intrinsics: &Intrinsics,
        camera_from_box: &DAffine3,
        angles: &[f64],
        config: &FitnessConfig,
    ) -> Result<Self, BoxModelError> {
        config.validate()?;
        let samples = Samples::new(model, config)?;
        let motions = posed_motions(model, camera_from_box, angles)?;
        let mut histogram = vec![0.0; config.bins()];
        samples.interior_histogram(frame, intrinsics, &motions, &mut histogram);
        Self::from_histogram(histogram)
    }

    /// The histogram (bin `h · saturation_bins + s`).
    pub fn histogram(&self) -> &[f64] {
        &self.histogram
    }
}

/// The model's sample points in canonical (flat) coordinates, by face.
#[derive(Debug, Clone)]
struct Samples {
    /// (face, point) inside the faces.
    interior: Vec<(usize, DVec3)>,
    /// (face, point) just outside the outline along the edge normals.
    exterior: Vec<(usize, DVec3)>,
}

impl Samples {
    fn new(model: &BoxModel, config: &FitnessConfig) -> Result<Self, BoxModelError> {
        let points = model.edge_points();
        let normals = model.normals();
        let faces: Vec<Vec<DVec2>> = model
            .faces()
            .iter()
            .map(|f| f.boundary.iter().map(|&i| points[i]).collect())
            .collect();
        let (lo, hi) = points.iter().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let area: f64 = faces.iter().map(|f| signed_area(f).abs()).sum();
        let spacing = config
            .interior_spacing_m
            .max((area / config.max_interior_samples as f64).sqrt());
        let mut interior = Vec::new();
        let mut y = lo.y + 0.5 * spacing;
        while y < hi.y {
            let mut x = lo.x + 0.5 * spacing;
            while x < hi.x {
                let p = DVec2::new(x, y);
                if let Some(f) = faces.iter().position(|f| point_in_polygon(p, f)) {
                    interior.push((f, p.extend(0.0)));
                }
                x += spacing;
            }
            y += spacing;
        }
        let exterior = (0..points.len())
            .step_by(config.exterior_stride)
            .filter_map(|i| {
                let face = model.face_of(i)?;
                Some((
                    face,
                    (points[i] + config.exterior_offset_m * normals[i]).extend(0.0),
                ))
            })
            .collect();
        Ok(Self { interior, exterior })
    }

    fn interior_histogram(
        &self,
        frame: &FrameFeatures,
        k: &Intrinsics,
        motions: &[DAffine3],
        histogram: &mut [f64],
    ) {
        accumulate(&self.interior, frame, k, motions, histogram);
    }

    fn exterior_histogram(
        &self,
        frame: &FrameFeatures,
        k: &Intrinsics,
        motions: &[DAffine3],
        histogram: &mut [f64],
    ) {
        accumulate(&self.exterior, frame, k, motions, histogram);
    }
}

fn accumulate(
    points: &[(usize, DVec3)],
    frame: &FrameFeatures,
    k: &Intrinsics,
    motions: &[DAffine3],
    histogram: &mut [f64],
) {
    for (face, p) in points {
        if let Some(px) = project(k, motions[*face].transform_point3(*p))
            && let Some(i) = frame.pixel(px)
        {
            histogram[frame.bins[i] as usize] += 1.0;
        }
    }
}

/// The nearest edgel to `at` along ±`dir`, in 1 px steps up to `d_max`
/// pixels, among those whose gradient direction `ô` has |n̂'ᵀô| ≥
/// `min_cos` (0 takes any): its region index and `ô`.
fn nearest_edgel(
    frame: &FrameFeatures,
    at: DVec2,
    dir: DVec2,
    d_max: f64,
    min_cos: f64,
) -> Option<(usize, [f32; 2])> {
    (0..=d_max.floor() as usize).find_map(|s| {
        [1.0, -1.0].iter().find_map(|&sign| {
            let idx = frame.pixel(at + sign * s as f64 * dir)?;
            let o = frame.edgels[idx]?;
            ((dir.x * o[0] as f64 + dir.y * o[1] as f64).abs() >= min_cos).then_some((idx, o))
        })
    })
}

/// Pinhole projection (eqs. 6.3–6.4) of a camera-frame point (m) to
/// continuous pixel coordinates; `None` behind or too near the camera.
pub fn project(k: &Intrinsics, p: DVec3) -> Option<DVec2> {
    (p.z > 1e-3).then(|| {
        DVec2::new(
            k.fx as f64 * p.x / p.z + k.cx as f64,
            k.fy as f64 * p.y / p.z + k.cy as f64,
        )
    })
}

/// Camera-frame motion of each face's canonical points.
fn posed_motions(
    model: &BoxModel,
    camera_from_box: &DAffine3,
    angles: &[f64],
) -> Result<Vec<DAffine3>, BoxModelError> {
    if !(camera_from_box.matrix3.is_finite() && camera_from_box.translation.is_finite()) {
        return Err(BoxModelError::NonFinitePose);
    }
    Ok(model
        .face_motions(angles)?
        .into_iter()
        .map(|m| *camera_from_box * m)
        .collect())
}

/// The fitness of box states (eqs. 6.5–6.9) for one box model.
#[derive(Debug, Clone)]
pub struct Fitness<'a> {
    model: &'a BoxModel,
    colour: ColourModel,
    samples: Samples,
    config: FitnessConfig,
}

/// An edge point matched to an edgel ([`Fitness::edge_matches`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeMatch {
    /// The edge point's index.
    pub point: usize,
    /// The edgel's signed distance along the projected normal (pixels).
    pub signed_px: f64,
    /// The projected unit normal n̂'.
    pub dir: DVec2,
}

/// The three scores of a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scores {
    /// eq. 6.6, in [0, 1].
    pub edgefit: f64,
    /// eq. 6.7, in [0, 1].
    pub colourfit: f64,
    /// eq. 6.5, in [0, 1].
    pub boxfit: f64,
    /// V, the edge points that projected into the image.
    pub projected: usize,
}

impl<'a> Fitness<'a> {
    /// The fitness of `model`'s states with colour model `colour`.
    ///
    /// # Errors
    /// [`BoxModelError::InvalidFitnessConfig`];
    /// [`BoxModelError::HistogramSize`] if `colour` has a different number
    /// of bins than `config`.
    pub fn new(
        model: &'a BoxModel,
        colour: ColourModel,
        config: &FitnessConfig,
    ) -> Result<Self, BoxModelError> {
        config.validate()?;
        if colour.histogram.len() != config.bins() {
            return Err(BoxModelError::HistogramSize {
                expected: config.bins(),
                got: colour.histogram.len(),
            });
        }
        Ok(Self {
            model,
            colour,
            samples: Samples::new(model, config)?,
            config: config.clone(),
        })
    }

    /// The box model.
    pub fn model(&self) -> &BoxModel {
        self.model
    }

    /// The settings.
    pub fn config(&self) -> &FitnessConfig {
        &self.config
    }

    /// eq. 6.5 for state (`camera_from_box`, `angles`) in `frame`, seen
    /// through `intrinsics`.
    ///
    /// # Errors
    /// [`BoxModelError::NonFinitePose`], the errors of
    /// [`BoxModel::face_motions`], [`BoxModelError::FrameSize`] when the
    /// frame is not the intrinsics' size, [`BoxModelError::HistogramSize`]
    /// when the frame's features were made with other histogram bins.
    pub fn boxfit(
        &self,
        frame: &FrameFeatures,
        intrinsics: &Intrinsics,
        camera_from_box: &DAffine3,
        angles: &[f64],
    ) -> Result<f64, BoxModelError> {
        Ok(self
            .scores(frame, intrinsics, camera_from_box, angles)?
            .boxfit)
    }

    /// eqs. 6.5–6.7 for a state, each term reported.
    ///
    /// # Errors
    /// As [`Fitness::boxfit`].
    pub fn scores(
        &self,
        frame: &FrameFeatures,
        intrinsics: &Intrinsics,
        camera_from_box: &DAffine3,
        angles: &[f64],
    ) -> Result<Scores, BoxModelError> {
        self.check_frame(frame, intrinsics)?;
        let motions = posed_motions(self.model, camera_from_box, angles)?;
        let (edgefit, projected) = self.edgefit_with(frame, intrinsics, &motions);
        let colourfit = self.colourfit_with(frame, intrinsics, &motions);
        let l = self.config.lambda;
        Ok(Scores {
            edgefit,
            colourfit,
            boxfit: (1.0 - l) * edgefit + l * colourfit,
            projected,
        })
    }

    /// eq. 6.6 and V.
    fn edgefit_with(
        &self,
        frame: &FrameFeatures,
        k: &Intrinsics,
        motions: &[DAffine3],
    ) -> (f64, usize) {
        let mut sum = 0.0;
        let mut v = 0;
        for (_, at, line) in self.search_lines(frame, k, motions) {
            v += 1;
            let Some((dir, d_max)) = line else {
                continue; // seen edge-on: no search line
            };
            if let Some((i, o)) = nearest_edgel(frame, at, dir, d_max, 0.0) {
                // dᵢ: the edgel's centre's distance along n̂' (continuous,
                // so that the fitness varies smoothly with the state).
                let d = (frame.centre(i) - at).dot(dir).abs().min(d_max);
                let dot = dir.x * o[0] as f64 + dir.y * o[1] as f64;
                sum += ((1.0 - d / d_max) * dot).abs();
            }
        }
        (if v > 0 { sum / v as f64 } else { 0.0 }, v)
    }

    /// The frame is the camera's size and was made with these bins.
    fn check_frame(
        &self,
        frame: &FrameFeatures,
        intrinsics: &Intrinsics,
    ) -> Result<(), BoxModelError> {
        if frame.width != intrinsics.width || frame.height != intrinsics.height {
            return Err(BoxModelError::FrameSize {
                width: frame.width,
                height: frame.height,
                expected_width: intrinsics.width,
                expected_height: intrinsics.height,
            });
        }
        if frame.bin_count != self.config.bins() {
            return Err(BoxModelError::HistogramSize {
                expected: self.config.bins(),
                got: frame.bin_count,
            });
        }
        Ok(())
    }

    /// Each edge point that projects into the image: its index, its
    /// projection `v'` and, unless it is seen edge-on (`Dᵢ` < 1 px), the
    /// unit projected normal `n̂'` and `Dᵢ` (pixels) of eq. 6.6.
    fn search_lines<'s>(
        &'s self,
        frame: &'s FrameFeatures,
        k: &'s Intrinsics,
        motions: &'s [DAffine3],
    ) -> impl Iterator<Item = (usize, DVec2, Option<(DVec2, f64)>)> + 's {
        let model = self.model;
        model
            .edge_points()
            .iter()
            .zip(model.normals())
            .enumerate()
            .filter_map(move |(i, (p, n))| {
                let m = &motions[model.face_of(i)?];
                let p3 = m.transform_point3(p.extend(0.0));
                let n3 = m.transform_vector3(n.extend(0.0));
                let at = project(k, p3)?;
                let reach = project(k, p3 + self.config.search_m * n3)?;
                if !frame.in_image(at) {
                    return None;
                }
                let offset = reach - at;
                let d_max = offset.length();
                Some((i, at, (d_max >= 1.0).then(|| (offset / d_max, d_max))))
            })
    }

    /// The edge points of a state projected into the image (pixels;
    /// `None` behind the camera), for the tracker's least-squares edge
    /// refinement.
    ///
    /// # Errors
    /// [`BoxModelError::NonFinitePose`], the errors of
    /// [`BoxModel::face_motions`].
    pub fn project_edge_points(
        &self,
        k: &Intrinsics,
        camera_from_box: &DAffine3,
        angles: &[f64],
    ) -> Result<Vec<Option<DVec2>>, BoxModelError> {
        let motions = posed_motions(self.model, camera_from_box, angles)?;
        Ok(self
            .model
            .edge_points()
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let face = self.model.face_of(i)?;
                project(k, motions[face].transform_point3(p.extend(0.0)))
            })
            .collect())
    }

    /// Beyond the thesis: each projected edge point's nearest edgel along
    /// its projected normal (within `Dᵢ`, as in eq. 6.6) among those whose
    /// gradient direction is within `acos(min_cos)` of the normal, as a
    /// signed distance along the normal (pixels, edgel centre minus the
    /// projection). The tracker's least-squares edge refinement (in the
    /// manner of Drummond & Cipolla 2002) drives these to zero.
    ///
    /// # Errors
    /// As [`Fitness::boxfit`].
    pub fn edge_matches(
        &self,
        frame: &FrameFeatures,
        k: &Intrinsics,
        camera_from_box: &DAffine3,
        angles: &[f64],
        min_cos: f64,
    ) -> Result<Vec<EdgeMatch>, BoxModelError> {
        self.check_frame(frame, k)?;
        let motions = posed_motions(self.model, camera_from_box, angles)?;
        Ok(self
            .search_lines(frame, k, &motions)
            .filter_map(|(point, at, line)| {
                let (dir, d_max) = line?;
                let (idx, _) = nearest_edgel(frame, at, dir, d_max, min_cos)?;
                Some(EdgeMatch {
                    point,
                    signed_px: (frame.centre(idx) - at).dot(dir),
                    dir,
                })
            })
            .collect())
    }

    /// eq. 6.7: 0 when no interior sample point is in the image; `d(B, E)`
    /// counts as 0 when no exterior one is.
    fn colourfit_with(&self, frame: &FrameFeatures, k: &Intrinsics, motions: &[DAffine3]) -> f64 {
        let bins = self.config.bins();
        let mut inside = vec![0.0; bins];
        let mut outside = vec![0.0; bins];
        self.samples
            .interior_histogram(frame, k, motions, &mut inside);
        self.samples
            .exterior_histogram(frame, k, motions, &mut outside);
        if inside.iter().sum::<f64>() == 0.0 {
            return 0.0;
        }
        let d_in = hellinger(&self.colour.histogram, &inside);
        let d_out = if outside.iter().sum::<f64>() > 0.0 {
            hellinger(&self.colour.histogram, &outside)
        } else {
            0.0
        };
        let eta = self.config.eta;
        (1.0 - d_in + eta * d_out) / (1.0 + eta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hellinger_is_zero_for_proportional_histograms_and_one_for_disjoint_ones() {
        assert!(hellinger(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).abs() < 1e-12);
        assert!((hellinger(&[1.0, 0.0], &[0.0, 5.0]) - 1.0).abs() < 1e-12);
        assert_eq!(hellinger(&[0.0, 0.0], &[1.0, 1.0]), 1.0);
        let d = hellinger(&[1.0, 1.0], &[1.0, 0.0]);
        assert!(d > 0.0 && d < 1.0);
    }

    #[test]
    fn hue_and_saturation_bins_follow_hsv() {
        let c = FitnessConfig::default();
        // Pure red: hue 0, saturation 1 → bin 0 · 8 + 7.
        assert_eq!(hs_bin([255, 0, 0], &c), 7);
        // Grey: saturation 0, hue 0.
        assert_eq!(hs_bin([128, 128, 128], &c), 0);
        // Pure blue: hue 240° → bin 12 of 18.
        assert_eq!(hs_bin([0, 0, 255], &c), 12 * 8 + 7);
    }
}
