//! # Marker board detection (thesis 5.1.2)
//!
//! The neck is homed by finding a board of fiducial markers fixed to the
//! robot's base and bringing its centre to a recorded image position. The
//! thesis used an ArUco board; amb uses AprilTag 3 tags of the tag36h11
//! family (detected by the AprilTag 3 C library through the `apriltag`
//! crate), which are decoded more reliably at small sizes.
//!
//! [`detect_board`] finds the tags of a [`BoardLayout`] in a colour image,
//! keeps only the layout's ids (each once, with a low Hamming distance and a
//! high decision margin), fits the homography from the board plane to the
//! image to all their corners, and reports the board centre's image
//! position through it: with twelve tags it rests on 48 corners, each found
//! to a fraction of a pixel, so it is far more precise than any one tag,
//! and it still works when only some tags are visible. [`board_pose`] turns
//! a detection into the board's pose in the camera frame.
//!
//! ```
//! use amb_hw::{Actuators, DepthCamera, JointTarget};
//! use amb_homing::board::{BoardConfig, BoardLayout, board_pose, detect_board};
//! // The simulated BERT with its marker board (dev-dependency only).
//! let mut rig = amb_sim::Rig::default_rig();
//! rig.scene.marker_board = Some(amb_sim::MarkerBoard::bert());
//! let mut sim = amb_sim::Sim::new(rig, std::path::Path::new("."))?;
//! // Raise the camera by 20° (positive tilt looks down).
//! sim.command(&[JointTarget::new("neck_tilt", (-20f64).to_radians(), 1.0)])?;
//! while !sim.is_settled()? {
//!     sim.step();
//! }
//! let frame = sim.grab()?;
//! let layout = BoardLayout::bert();
//! let board = detect_board(&frame.colour, &layout, &BoardConfig::default())?
//!     .expect("the board is in view");
//! assert_eq!(board.tags.len(), 12);
//! // At this pose the board is centred in the image.
//! assert!((board.centre_px - glam::DVec2::new(319.5, 239.5)).length() < 3.0);
//! assert!(board.rms_px < 0.5);
//! let pose = board_pose(&board, &frame.intrinsics)?;
//! assert!((pose.camera_from_board.translation.length() - 0.95).abs() < 0.01);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Board frame
//!
//! Origin at the centre of the printed face; x to the right and y up as
//! seen by someone facing the board; z out of the board towards that
//! viewer (right-handed). Tags are in `rows` x `cols`, row 0 at the top,
//! column 0 at the left, and the tag at row `r`, column `c` has id
//! `first_id + r · cols + c`. This is the frame and numbering of
//! `amb_sim::MarkerBoard`.
//!
//! # Pixel coordinates
//!
//! As everywhere in amb (`amb_hw::Intrinsics`), pixel `(u, v)` has its
//! centre at integer coordinates. AprilTag 3 puts pixel centres at
//! `+0.5`; its corners are shifted by −0.5 px here.

use amb_hw::Intrinsics;
use amb_hw::image::RgbImage;
use apriltag::{Detector, DetectorBuilder, Family, Image};
use glam::{DAffine3, DMat3, DVec2, DVec3};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::HomingError;

/// Geometry of a marker board of tag36h11 tags; see the
/// [module docs](self) for its frame and numbering.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardLayout {
    /// Rows of tags.
    pub rows: u32,
    /// Columns of tags.
    pub cols: u32,
    /// Side of each tag's black square (8 of tag36h11's 10 cells), metres.
    pub tag_size_m: f64,
    /// Distance between neighbouring tag centres, metres.
    pub spacing_m: f64,
    /// Id of the top-left tag; ids increase along rows.
    pub first_id: u32,
}

impl BoardLayout {
    /// The board of the built-in BERT rig, equal in geometry to
    /// `amb_sim::MarkerBoard::bert()`: 3 x 4 tags, ids 0–11, 50 mm at 65 mm
    /// spacing.
    pub fn bert() -> Self {
        Self {
            rows: 3,
            cols: 4,
            tag_size_m: 0.050,
            spacing_m: 0.065,
            first_id: 0,
        }
    }

    /// Number of tags.
    pub fn tag_count(&self) -> u32 {
        self.rows * self.cols
    }

    /// Row and column of tag `id`, `None` if it is not on the board.
    pub fn tag_position(&self, id: u32) -> Option<(u32, u32)> {
        let k = id.checked_sub(self.first_id)?;
        (k < self.tag_count()).then(|| (k / self.cols, k % self.cols))
    }

    /// Centre of the tag at `row`, `col` in the board frame (x, y), metres.
    pub fn tag_centre(&self, row: u32, col: u32) -> DVec2 {
        DVec2::new(
            (col as f64 - 0.5 * (self.cols as f64 - 1.0)) * self.spacing_m,
            (0.5 * (self.rows as f64 - 1.0) - row as f64) * self.spacing_m,
        )
    }

    /// Corners of the black square of the tag at `row`, `col` in the board
    /// frame (x, y), metres: top-left, top-right, bottom-right, bottom-left
    /// as printed.
    pub fn tag_corners(&self, row: u32, col: u32) -> [DVec2; 4] {
        let c = self.tag_centre(row, col);
        let h = 0.5 * self.tag_size_m;
        [
            c + DVec2::new(-h, h),
            c + DVec2::new(h, h),
            c + DVec2::new(h, -h),
            c + DVec2::new(-h, -h),
        ]
    }

    fn validate(&self) -> Result<(), HomingError> {
        let bad = |reason: String| HomingError::InvalidInput {
            stage: "board layout",
            reason,
        };
        if self.rows == 0 || self.cols == 0 {
            return Err(bad(format!("{} x {} tags", self.rows, self.cols)));
        }
        if !(self.tag_size_m.is_finite() && self.tag_size_m > 0.0) {
            return Err(bad(format!("tag size {} m", self.tag_size_m)));
        }
        if !(self.spacing_m.is_finite() && self.spacing_m >= self.tag_size_m) {
            return Err(bad(format!(
                "spacing {} m is less than the tag size {} m",
                self.spacing_m, self.tag_size_m
            )));
        }
        Ok(())
    }
}

/// Parameters of [`detect_board`]. The thesis gives none (it used ArUco's
/// defaults); these are AprilTag 3's recommendations, tuned on the
/// simulated Kinect.
///
/// ```
/// let c = amb_homing::board::BoardConfig::default();
/// assert_eq!((c.min_tags, c.max_hamming, c.decimation), (2, 1, 2.0));
/// ```
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardConfig {
    /// Fewest tags of the layout that make a detection (at least 1; each
    /// gives 4 corners, and the homography needs 4).
    pub min_tags: usize,
    /// Largest number of bit errors corrected in a tag (0–3; tag36h11's
    /// codes are at least 11 bits apart). Tags needing more are not found.
    pub max_hamming: u32,
    /// Smallest AprilTag decision margin kept (mean difference of the
    /// sampled bits from the black/white threshold, 8-bit grey levels).
    pub min_decision_margin: f32,
    /// Decimation of the image for quad finding (1 = full resolution, 4.5x
    /// slower on the simulated Kinect; tags are decoded and refined at full
    /// resolution either way).
    pub decimation: f32,
    /// Gaussian blur before quad finding, standard deviation in pixels
    /// (0 = none).
    pub blur_sigma_px: f32,
    /// Levenberg–Marquardt iterations of each refinement of the homography
    /// (corners, then edges) after the linear fit.
    pub refine_iterations: usize,
    /// What the homography is finally fitted to.
    pub refinement: Refinement,
}

/// What [`detect_board`] fits the board's homography to, after a linear
/// fit to the tags' corners.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[non_exhaustive]
pub enum Refinement {
    /// AprilTag's corners only (their errors, up to about 0.3 px, depend on
    /// where the edges fall on the pixel grid and do not average out on a
    /// board whose edges all share one orientation).
    Corners,
    /// Then sub-pixel measurements of every tag's outer edges, taken along
    /// pixel columns and rows by integrating ink fractions: unbiased for a
    /// linear sensor, a few hundredths of a pixel on the noise-free
    /// simulator.
    #[default]
    Edges,
}

impl Default for BoardConfig {
    fn default() -> Self {
        Self {
            min_tags: 2,
            max_hamming: 1,
            min_decision_margin: 25.0,
            decimation: 2.0,
            blur_sigma_px: 0.0,
            refine_iterations: 10,
            refinement: Refinement::Edges,
        }
    }
}

impl BoardConfig {
    fn validate(&self) -> Result<(), HomingError> {
        let bad = |field, value: String, reason| HomingError::InvalidConfig {
            field,
            value,
            reason,
        };
        if self.min_tags == 0 {
            return Err(bad("BoardConfig::min_tags", "0".into(), "need >= 1"));
        }
        if self.max_hamming > 3 {
            return Err(bad(
                "BoardConfig::max_hamming",
                self.max_hamming.to_string(),
                "AprilTag corrects at most 3 bits",
            ));
        }
        if !(self.min_decision_margin.is_finite() && self.min_decision_margin >= 0.0) {
            return Err(bad(
                "BoardConfig::min_decision_margin",
                self.min_decision_margin.to_string(),
                "must be finite and >= 0",
            ));
        }
        if !(self.decimation.is_finite() && self.decimation >= 1.0) {
            return Err(bad(
                "BoardConfig::decimation",
                self.decimation.to_string(),
                "must be >= 1",
            ));
        }
        if !(self.blur_sigma_px.is_finite() && self.blur_sigma_px >= 0.0) {
            return Err(bad(
                "BoardConfig::blur_sigma_px",
                self.blur_sigma_px.to_string(),
                "must be finite and >= 0",
            ));
        }
        Ok(())
    }
}

/// One tag of the board found in the image.
#[derive(Clone, Debug, PartialEq)]
pub struct TagDetection {
    /// Tag id.
    pub id: u32,
    /// Row and column on the board.
    pub row: u32,
    /// Column on the board.
    pub col: u32,
    /// Image positions of the black square's corners (pixels): top-left,
    /// top-right, bottom-right, bottom-left as printed, matching
    /// [`BoardLayout::tag_corners`].
    pub corners_px: [DVec2; 4],
    /// Bits corrected.
    pub hamming: u32,
    /// AprilTag decision margin (grey levels); higher is surer.
    pub decision_margin: f32,
}

/// Counts of tag detections that [`detect_board`] did not use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rejections {
    /// Tags whose id is not on the board.
    pub foreign_id: usize,
    /// Ids seen more than once (all copies are dropped: one must be wrong).
    pub duplicate: usize,
    /// Tags with too many corrected bits or too low a decision margin.
    pub weak: usize,
}

/// The board found in an image: its tags and the homography through all
/// their corners.
#[derive(Clone, Debug, PartialEq)]
pub struct BoardDetection {
    /// The layout the board was found with.
    pub layout: BoardLayout,
    /// The tags used, by increasing id.
    pub tags: Vec<TagDetection>,
    /// Homography from the board plane (x, y in metres, board frame) to
    /// pixels: `(u, v, 1) ∝ H (x, y, 1)`, scaled so that `H[(2, 2)] = 1`.
    pub image_from_board: Matrix3<f64>,
    /// Image position of the board centre (the board frame's origin),
    /// pixels, sub-pixel (through [`BoardDetection::image_from_board`]).
    pub centre_px: DVec2,
    /// Root-mean-square residual of the final fit, pixels: of the edge
    /// points (distance along the pixel row or column they were measured
    /// on) when `edge_points > 0`, else of the tags' corners (distance
    /// between detected and projected corner).
    pub rms_px: f64,
    /// Sub-pixel edge measurements the homography was refined on (0 when it
    /// rests on the corners alone: [`Refinement::Corners`], or tags under
    /// 16 px).
    pub edge_points: usize,
    /// Levenberg–Marquardt iterations taken (corner and edge fits).
    pub iterations: usize,
    /// Detections that were not used.
    pub rejected: Rejections,
}

impl BoardDetection {
    /// Image position (pixels) of a board-plane point (x, y in metres).
    pub fn project(&self, point_on_board: DVec2) -> DVec2 {
        apply(&self.image_from_board, point_on_board)
    }

    /// Pairs of (board-plane point in metres, detected pixel) for every
    /// corner used, in tag order.
    pub fn correspondences(&self) -> impl Iterator<Item = (DVec2, DVec2)> + '_ {
        self.tags.iter().flat_map(|t| {
            let board = self.layout.tag_corners(t.row, t.col);
            board.into_iter().zip(t.corners_px)
        })
    }
}

/// A reusable detector for one board (keeps the AprilTag detector and its
/// image buffer between frames). Not `Send`: the AprilTag library's state
/// stays on the thread that made it.
pub struct BoardDetector {
    layout: BoardLayout,
    config: BoardConfig,
    detector: Detector,
    grey: Option<Image>,
}

impl std::fmt::Debug for BoardDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BoardDetector")
            .field("layout", &self.layout)
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl BoardDetector {
    /// A detector for `layout` with `config`.
    ///
    /// # Errors
    /// [`HomingError::InvalidConfig`] or [`HomingError::InvalidInput`] for
    /// an unusable config or layout; [`HomingError::InvalidInput`] (stage
    /// `"tag detector"`) if the AprilTag library cannot be set up.
    pub fn new(layout: &BoardLayout, config: &BoardConfig) -> Result<Self, HomingError> {
        layout.validate()?;
        config.validate()?;
        let mut detector = DetectorBuilder::new()
            .add_family_bits(Family::tag_36h11(), config.max_hamming as usize)
            .build()
            .map_err(|e| HomingError::InvalidInput {
                stage: "tag detector",
                reason: e.to_string(),
            })?;
        detector.set_decimation(config.decimation);
        detector.set_sigma(config.blur_sigma_px);
        detector.set_refine_edges(true);
        detector.set_thread_number(1);
        Ok(Self {
            layout: layout.clone(),
            config: config.clone(),
            detector,
            grey: None,
        })
    }

    /// Finds the board in `image`: `Ok(None)` when fewer than
    /// `config.min_tags` of its tags are found.
    ///
    /// # Errors
    /// [`HomingError::InvalidInput`] for an empty image, or when the tags'
    /// corners do not determine a homography (they cannot, for tags that
    /// the detector accepted, unless the image is degenerate).
    ///
    /// # Performance
    /// About 9 ms for a 640x480 frame of the simulated BERT showing 12 tags
    /// (release build, one core, default config), nearly all of it
    /// AprilTag's quad search; the edge refinement adds about 1 ms
    /// (`cargo bench -p amb-homing --bench board`).
    pub fn detect(&mut self, image: &RgbImage) -> Result<Option<BoardDetection>, HomingError> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        if w == 0 || h == 0 {
            return Err(HomingError::InvalidInput {
                stage: "board detection",
                reason: format!("empty {w}x{h} image"),
            });
        }
        let grey = match &mut self.grey {
            Some(g) if g.width() == w && g.height() == h => g,
            slot => slot.insert(
                Image::zeros_with_alignment(w, h, apriltag::image_buf::DEFAULT_ALIGNMENT_U8)
                    .map_err(|e| HomingError::InvalidInput {
                        stage: "tag detector",
                        reason: e.to_string(),
                    })?,
            ),
        };
        let stride = grey.stride();
        for (row, rgb) in grey
            .as_slice_mut()
            .chunks_exact_mut(stride)
            .zip(image.as_raw().chunks_exact(3 * w))
        {
            for (g, p) in row[..w].iter_mut().zip(rgb.chunks_exact(3)) {
                // BT.601 luma in 8-bit fixed point.
                *g = ((77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32 + 128) >> 8) as u8;
            }
        }
        let found = self.detector.detect(grey);
        let (tags, rejected) = select(&self.layout, &self.config, &found);
        if tags.len() < self.config.min_tags {
            return Ok(None);
        }
        let grey = (grey.as_slice(), stride, (w, h));
        fit_board(&self.layout, tags, rejected, &self.config, grey).map(Some)
    }
}

/// Keeps the layout's tags that are unique, corrected by few bits and
/// decided with a clear margin.
fn select(
    layout: &BoardLayout,
    config: &BoardConfig,
    found: &[apriltag::Detection],
) -> (Vec<TagDetection>, Rejections) {
    let mut rejected = Rejections::default();
    let mut tags: Vec<TagDetection> = Vec::new();
    for d in found {
        let Some((row, col)) = u32::try_from(d.id())
            .ok()
            .and_then(|id| layout.tag_position(id))
        else {
            rejected.foreign_id += 1;
            continue;
        };
        if d.hamming() > config.max_hamming as usize
            || !(d.decision_margin() >= config.min_decision_margin)
        {
            rejected.weak += 1;
            continue;
        }
        // AprilTag's corners, in its tag frame (x right, y down as
        // printed, ±1 at the black square's edges): (−1, 1), (1, 1),
        // (1, −1), (−1, −1), i.e. bottom-left, bottom-right, top-right,
        // top-left; its pixel centres are at +0.5.
        let p = d.corners();
        let px = |i: usize| DVec2::new(p[i][0] - 0.5, p[i][1] - 0.5);
        tags.push(TagDetection {
            id: d.id() as u32,
            row,
            col,
            corners_px: [px(3), px(2), px(1), px(0)],
            hamming: d.hamming() as u32,
            decision_margin: d.decision_margin(),
        });
    }
    tags.sort_by_key(|t| t.id);
    let mut unique: Vec<TagDetection> = Vec::with_capacity(tags.len());
    let mut i = 0;
    while i < tags.len() {
        let j = i + tags[i..].iter().take_while(|t| t.id == tags[i].id).count();
        if j - i == 1 {
            unique.push(tags[i].clone());
        } else {
            rejected.duplicate += j - i;
        }
        i = j;
    }
    (unique, rejected)
}

/// Finds the board of `layout` in `image` (one call; see [`BoardDetector`]
/// to reuse the detector between frames): the tags of the layout, the
/// homography from the board plane to the image fitted to all their
/// corners, and the board centre's image position through it.
///
/// Returns `Ok(None)` when fewer than `config.min_tags` tags are found.
///
/// # Errors
/// As [`BoardDetector::new`] and [`BoardDetector::detect`].
pub fn detect_board(
    image: &RgbImage,
    layout: &BoardLayout,
    config: &BoardConfig,
) -> Result<Option<BoardDetection>, HomingError> {
    BoardDetector::new(layout, config)?.detect(image)
}

/// Fits the homography: normalised DLT on the tags' corners, refined on
/// the corners' reprojection error, then (with [`Refinement::Edges`]) on
/// the sub-pixel edge points of [`measure_edges`].
fn fit_board(
    layout: &BoardLayout,
    tags: Vec<TagDetection>,
    rejected: Rejections,
    config: &BoardConfig,
    grey: (&[u8], usize, (usize, usize)),
) -> Result<BoardDetection, HomingError> {
    let pairs: Vec<(DVec2, DVec2)> = tags
        .iter()
        .flat_map(|t| {
            layout
                .tag_corners(t.row, t.col)
                .into_iter()
                .zip(t.corners_px)
        })
        .collect();
    let degenerate = |reason: &str| HomingError::InvalidInput {
        stage: "board homography",
        reason: format!("{reason} ({} corners of {} tags)", pairs.len(), tags.len()),
    };
    let h0 = homography_dlt(&pairs).ok_or_else(|| degenerate("no linear fit"))?;
    let corner_residuals = |h: &Matrix3<f64>, r: &mut Vec<f64>| {
        for &(b, x) in &pairs {
            let d = apply(h, b) - x;
            r.extend([d.x, d.y]);
        }
    };
    let (mut h, mut iterations, mut ss) =
        refine_homography(h0, corner_residuals, config.refine_iterations);
    let mut count = 2 * pairs.len();
    let mut edge_points = 0;
    if config.refinement == Refinement::Edges {
        let (buf, stride, size) = grey;
        let edges = measure_edges(layout, &tags, &h, buf, stride, size);
        // Enough to pin the homography down: a few per edge of two tags.
        if edges.len() >= 8 * 4 {
            let edge_residuals = |h: &Matrix3<f64>, r: &mut Vec<f64>| {
                r.extend(edges.iter().map(|e| edge_residual(h, e)));
            };
            let (he, it, sse) = refine_homography(h, edge_residuals, config.refine_iterations);
            (h, iterations, ss, count, edge_points) =
                (he, iterations + it, sse, edges.len(), edges.len());
        }
    }
    let centre = apply(&h, DVec2::ZERO);
    if !(centre.is_finite() && h.iter().all(|v| v.is_finite())) {
        return Err(degenerate("the board centre maps to infinity"));
    }
    let rms_px = if edge_points > 0 {
        (ss / count as f64).sqrt()
    } else {
        // Point distances, not per-coordinate residuals.
        (2.0 * ss / count as f64).sqrt()
    };
    Ok(BoardDetection {
        layout: layout.clone(),
        tags,
        image_from_board: h,
        centre_px: centre,
        rms_px,
        edge_points,
        iterations,
        rejected,
    })
}

/// `H (p, 1)` dehomogenised.
fn apply(h: &Matrix3<f64>, p: DVec2) -> DVec2 {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    DVec2::new(q.x / q.z, q.y / q.z)
}

/// Hartley's normalisation: a similarity taking `points` to centroid 0 and
/// mean distance √2.
fn normaliser(points: impl Iterator<Item = DVec2> + Clone) -> Option<Matrix3<f64>> {
    let n = points.clone().count() as f64;
    let mean = points.clone().fold(DVec2::ZERO, |a, p| a + p) / n;
    let spread = points.map(|p| (p - mean).length()).sum::<f64>() / n;
    if !(spread > 0.0 && spread.is_finite()) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / spread;
    Some(Matrix3::new(
        s,
        0.0,
        -s * mean.x,
        0.0,
        s,
        -s * mean.y,
        0.0,
        0.0,
        1.0,
    ))
}

/// The direct linear transform on normalised points (Hartley & Zisserman,
/// "Multiple View Geometry", 2nd ed., alg. 4.2), scaled to `H[(2, 2)] = 1`.
fn homography_dlt(pairs: &[(DVec2, DVec2)]) -> Option<Matrix3<f64>> {
    if pairs.len() < 4 {
        return None;
    }
    let tb = normaliser(pairs.iter().map(|p| p.0))?;
    let ti = normaliser(pairs.iter().map(|p| p.1))?;
    // AᵀA accumulated row by row (9 x 9), its null vector by eigen-
    // decomposition (A can have fewer rows than 9 columns' worth of rank).
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for &(b, x) in pairs {
        let b = apply(&tb, b);
        let x = apply(&ti, x);
        let rows = [
            SVector::<f64, 9>::from_column_slice(&[
                b.x,
                b.y,
                1.0,
                0.0,
                0.0,
                0.0,
                -x.x * b.x,
                -x.x * b.y,
                -x.x,
            ]),
            SVector::<f64, 9>::from_column_slice(&[
                0.0,
                0.0,
                0.0,
                b.x,
                b.y,
                1.0,
                -x.y * b.x,
                -x.y * b.y,
                -x.y,
            ]),
        ];
        for r in rows {
            ata += r * r.transpose();
        }
    }
    let eig = ata.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let v = eig.eigenvectors.column(k);
    let hn = Matrix3::new(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8]);
    let h = ti.try_inverse()? * hn * tb;
    let h = h / h[(2, 2)];
    h.iter().all(|v| v.is_finite()).then_some(h)
}

/// Levenberg–Marquardt (Marquardt's diagonal scaling, numerical
/// Jacobian) on the squared residuals that `residuals` writes for a
/// homography, over its 8 free entries (`H[(2, 2)] = 1`). Returns the
/// refined homography, the iterations taken and the final residuals' sum
/// of squares.
fn refine_homography(
    mut h: Matrix3<f64>,
    residuals: impl Fn(&Matrix3<f64>, &mut Vec<f64>),
    iterations: usize,
) -> (Matrix3<f64>, usize, f64) {
    let mut r = Vec::new();
    let mut r_plus = Vec::new();
    let mut r_minus = Vec::new();
    let cost = |h: &Matrix3<f64>, r: &mut Vec<f64>| {
        r.clear();
        residuals(h, r);
        r.iter().map(|v| v * v).sum::<f64>()
    };
    let mut current = cost(&h, &mut r);
    let mut lambda = 1e-4;
    let mut jac: Vec<SVector<f64, 8>> = Vec::new();
    for it in 0..iterations {
        // Central differences, each entry with a step relative to its size.
        jac.clear();
        jac.resize(r.len(), SVector::zeros());
        for i in 0..8 {
            let (row, col) = (i / 3, i % 3);
            let step = 1e-6 * h[(row, col)].abs().max(1e-6 * h.norm());
            let mut hp = h;
            hp[(row, col)] += step;
            let mut hm = h;
            hm[(row, col)] -= step;
            cost(&hp, &mut r_plus);
            cost(&hm, &mut r_minus);
            for (j, (p, m)) in jac.iter_mut().zip(r_plus.iter().zip(&r_minus)) {
                j[i] = (p - m) / (2.0 * step);
            }
        }
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jtr = SVector::<f64, 8>::zeros();
        for (j, res) in jac.iter().zip(&r) {
            jtj += j * j.transpose();
            jtr += j * *res;
        }
        let mut accepted = false;
        while lambda < 1e8 {
            let mut a = jtj;
            for i in 0..8 {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-30);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let mut next = h;
            for (i, d) in step.iter().enumerate() {
                next[(i / 3, i % 3)] += d;
            }
            let c = cost(&next, &mut r_plus);
            if c <= current {
                let converged = current - c <= 1e-10 * current;
                h = next;
                current = c;
                std::mem::swap(&mut r, &mut r_plus);
                lambda = (lambda * 0.1).max(1e-12);
                accepted = true;
                if converged {
                    return (h, it + 1, current);
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            return (h, it, current);
        }
    }
    (h, iterations, current)
}

/// Distance (pixels) from `point` to the image of the board-frame segment
/// line through `a`, `b` under `h`, measured along image rows (`vertical`
/// = false: a near-vertical line, x differences) or columns (true: a
/// near-horizontal line, y differences), as the edge was measured.
fn edge_residual(h: &Matrix3<f64>, e: &EdgePoint) -> f64 {
    let (a, b) = (apply(h, e.board_a), apply(h, e.board_b));
    if e.along_column {
        let y = a.y + (b.y - a.y) * (e.px.x - a.x) / (b.x - a.x);
        e.px.y - y
    } else {
        let x = a.x + (b.x - a.x) * (e.px.y - a.y) / (b.y - a.y);
        e.px.x - x
    }
}

/// One sub-pixel measurement of a tag's outer edge: where the black square
/// ends along one pixel column (or row).
#[derive(Clone, Copy, Debug)]
struct EdgePoint {
    /// The edge's ends in the board frame, metres.
    board_a: DVec2,
    board_b: DVec2,
    /// The measured edge point, pixels: `px.x` is the column's centre and
    /// `px.y` the edge (or, for a row, the other way round).
    px: DVec2,
    /// Whether the edge was measured along a column (a near-horizontal
    /// edge) rather than a row.
    along_column: bool,
}

/// Smallest tag cell, pixels, whose edges are measured (below it the
/// black border is too thin to hold the integration window).
const MIN_EDGE_CELL_PX: f64 = 2.0;

/// Measures the outer edges of every tag to sub-pixel precision in the
/// grey image (`stride` bytes a row), near the homography `h`.
///
/// Along each pixel column crossing the middle of a near-horizontal edge
/// (rows for a near-vertical one) the pixels from inside the black border
/// to inside the white one are summed as ink fractions `(white − g) /
/// (white − black)`, with the edge's own black and white levels: for a
/// straight edge imaged by a linear sensor with any symmetric blur, that
/// sum is exactly the distance from the window's end to the edge, so the
/// edge is found without the half-pixel bias of thresholds or of gradient
/// peaks on a pixel grid.
fn measure_edges(
    layout: &BoardLayout,
    tags: &[TagDetection],
    h: &Matrix3<f64>,
    grey: &[u8],
    stride: usize,
    (w, ht): (usize, usize),
) -> Vec<EdgePoint> {
    let at = |u: i64, v: i64| -> Option<f64> {
        (u >= 0 && v >= 0 && (u as usize) < w && (v as usize) < ht)
            .then(|| grey[v as usize * stride + u as usize] as f64)
    };
    let mut points = Vec::new();
    for tag in tags {
        let corners = layout.tag_corners(tag.row, tag.col);
        let centre = apply(h, layout.tag_centre(tag.row, tag.col));
        for e in 0..4 {
            let (ba, bb) = (corners[e], corners[(e + 1) % 4]);
            let (a, b) = (apply(h, ba), apply(h, bb));
            let d = b - a;
            let cell_px = d.length() / 8.0;
            if !(cell_px >= MIN_EDGE_CELL_PX) {
                continue;
            }
            let along_column = d.x.abs() >= d.y.abs();
            // Swap axes so that the scan runs along "y" of (p, q).
            let (pa, pb, pc) = if along_column {
                (a, b, centre)
            } else {
                (
                    DVec2::new(a.y, a.x),
                    DVec2::new(b.y, b.x),
                    DVec2::new(centre.y, centre.x),
                )
            };
            let get = |p: i64, q: i64| if along_column { at(p, q) } else { at(q, p) };
            let (lo, hi) = (pa.x.min(pb.x), pa.x.max(pb.x));
            // Keep 1.5 cells from each end, clear of the other edges.
            let skip = 1.5 * cell_px * (pb.x - pa.x).abs() / d.length();
            let half_window = (0.6 * cell_px).clamp(1.2, 3.0);
            let mut samples = Vec::new();
            let mut p = (lo + skip).ceil();
            while p <= hi - skip {
                let q_edge = pa.y + (pb.y - pa.y) * (p - pa.x) / (pb.x - pa.x);
                let inward = (pc.y - q_edge).signum();
                let (q0, q1) = (
                    (q_edge - half_window).ceil() as i64,
                    (q_edge + half_window).floor() as i64,
                );
                let black = get(p as i64, (q_edge + inward * 0.5 * cell_px).round() as i64);
                let white = get(p as i64, (q_edge - inward * 0.5 * cell_px).round() as i64);
                let run: Option<Vec<f64>> = (q0..=q1).map(|q| get(p as i64, q)).collect();
                if let (Some(black), Some(white), Some(run)) = (black, white, run) {
                    samples.push((p, q0, q1, inward, black, white, run));
                }
                p += 1.0;
            }
            if samples.is_empty() {
                continue;
            }
            // The edge's own levels, averaged along it.
            let n = samples.len() as f64;
            let black = samples.iter().map(|s| s.4).sum::<f64>() / n;
            let white = samples.iter().map(|s| s.5).sum::<f64>() / n;
            if !(white - black > 20.0) {
                continue;
            }
            for (p, q0, q1, inward, _, _, run) in samples {
                let ink: f64 = run.iter().map(|g| (white - g) / (white - black)).sum();
                // Ink fills [edge, q1 + ½] (inward +) or [q0 − ½, edge].
                let q = if inward > 0.0 {
                    q1 as f64 + 0.5 - ink
                } else {
                    q0 as f64 - 0.5 + ink
                };
                let px = if along_column {
                    DVec2::new(p, q)
                } else {
                    DVec2::new(q, p)
                };
                points.push(EdgePoint {
                    board_a: ba,
                    board_b: bb,
                    px,
                    along_column,
                });
            }
        }
    }
    points
}

/// The board's pose in the camera frame, from a [`BoardDetection`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoardPose {
    /// Maps board-frame points (metres) to camera-frame points (metres).
    pub camera_from_board: DAffine3,
    /// Root-mean-square distance between the tags' corners projected
    /// through the pose and through the detection's homography, pixels.
    pub rms_px: f64,
    /// Gauss–Newton iterations taken.
    pub iterations: usize,
}

/// The board's pose in the camera frame (intrinsics `k`): decomposition of
/// the homography (`K⁻¹ H ∝ [r₁ r₂ t]`, made a rotation by its polar
/// part), then Gauss–Newton over the six pose parameters (rotation
/// increments first, applied on the left) on the distance between the
/// tags' corners projected by the pose and by the homography. Its
/// `rms_px` is thus how far the homography is from any rigid pose seen
/// through `k`: near zero when the intrinsics are right.
///
/// # Errors
/// [`HomingError::InvalidInput`] for unusable intrinsics or a homography
/// that does not put the board in front of the camera.
pub fn board_pose(detection: &BoardDetection, k: &Intrinsics) -> Result<BoardPose, HomingError> {
    let bad = |reason: String| HomingError::InvalidInput {
        stage: "board pose",
        reason,
    };
    k.validate().map_err(|e| bad(e.to_string()))?;
    let (fx, fy, cx, cy) = (k.fx as f64, k.fy as f64, k.cx as f64, k.cy as f64);
    let k_inv = Matrix3::new(
        1.0 / fx,
        0.0,
        -cx / fx,
        0.0,
        1.0 / fy,
        -cy / fy,
        0.0,
        0.0,
        1.0,
    );
    let m = k_inv * detection.image_from_board;
    let (m1, m2, m3) = (m.column(0), m.column(1), m.column(2));
    let scale = 2.0 / (m1.norm() + m2.norm());
    // The board origin is in front of the camera: t.z > 0.
    let scale = if m3[2] < 0.0 { -scale } else { scale };
    let (r1, r2) = (m1 * scale, m2 * scale);
    let r = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = r.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(bad("homography has no rotation part".into()));
    };
    let mut rot = u * v_t;
    if rot.determinant() < 0.0 {
        rot = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)) * v_t;
    }
    let mut t = m3 * scale;
    if !(t.z > 0.0 && t.iter().all(|v| v.is_finite())) {
        return Err(bad(format!("board origin at depth {} m", t.z)));
    }
    // Gauss–Newton over (δω, δt): R ← exp([δω]×) R, t ← exp([δω]×) t + δt.
    // The tags' corners as the (refined) homography places them.
    let pairs: Vec<(Vector3<f64>, DVec2)> = detection
        .correspondences()
        .map(|(b, _)| (Vector3::new(b.x, b.y, 0.0), detection.project(b)))
        .collect();
    let residuals = |rot: &Matrix3<f64>, t: &Vector3<f64>| {
        pairs
            .iter()
            .map(|(p, x)| {
                let q = rot * p + t;
                DVec2::new(fx * q.x / q.z + cx, fy * q.y / q.z + cy) - *x
            })
            .map(|r| r.length_squared())
            .sum::<f64>()
    };
    let mut current = residuals(&rot, &t);
    let mut iterations = 0;
    for _ in 0..20 {
        let mut jtj = SMatrix::<f64, 6, 6>::zeros();
        let mut jtr = SVector::<f64, 6>::zeros();
        for (p, x) in &pairs {
            let q = rot * p + t;
            let iz = 1.0 / q.z;
            let (u, v) = (fx * q.x * iz + cx, fy * q.y * iz + cy);
            // d(u, v)/dq, then dq/d(δω, δt) = [−[q]× | I].
            let du = Vector3::new(fx * iz, 0.0, -fx * q.x * iz * iz);
            let dv = Vector3::new(0.0, fy * iz, -fy * q.y * iz * iz);
            let row = |d: Vector3<f64>| {
                let w = q.cross(&d); // dᵀ(−[q]×) = (q × d)ᵀ
                SVector::<f64, 6>::from_column_slice(&[w.x, w.y, w.z, d.x, d.y, d.z])
            };
            let (ju, jv) = (row(du), row(dv));
            jtj += ju * ju.transpose() + jv * jv.transpose();
            jtr += ju * (u - x.x) + jv * (v - x.y);
        }
        let Some(step) = jtj.cholesky().map(|c| c.solve(&(-jtr))) else {
            break;
        };
        let omega = Vector3::new(step[0], step[1], step[2]);
        let d_rot = nalgebra::Rotation3::new(omega).into_inner();
        let next_rot = d_rot * rot;
        let next_t = d_rot * t + Vector3::new(step[3], step[4], step[5]);
        let c = residuals(&next_rot, &next_t);
        if !(c <= current) {
            break;
        }
        iterations += 1;
        let converged = current - c <= 1e-12 * current.max(1e-300);
        rot = next_rot;
        t = next_t;
        current = c;
        if converged {
            break;
        }
    }
    let m3x3 = DMat3::from_cols_array(&[
        rot[(0, 0)],
        rot[(1, 0)],
        rot[(2, 0)],
        rot[(0, 1)],
        rot[(1, 1)],
        rot[(2, 1)],
        rot[(0, 2)],
        rot[(1, 2)],
        rot[(2, 2)],
    ]);
    Ok(BoardPose {
        camera_from_board: DAffine3::from_mat3_translation(m3x3, DVec3::new(t.x, t.y, t.z)),
        rms_px: (current / pairs.len().max(1) as f64).sqrt(),
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A board-to-image homography of a board 0.9 m away, turned a little.
    fn camera_pose() -> DAffine3 {
        DAffine3::from_rotation_translation(
            glam::DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.2, 0.1),
            DVec3::new(0.05, -0.03, 0.9),
        )
    }

    fn homography_of(k: &Intrinsics, pose: &DAffine3) -> Matrix3<f64> {
        let km = Matrix3::new(
            k.fx as f64,
            0.0,
            k.cx as f64,
            0.0,
            k.fy as f64,
            k.cy as f64,
            0.0,
            0.0,
            1.0,
        );
        let (r1, r2, t) = (pose.matrix3.x_axis, pose.matrix3.y_axis, pose.translation);
        let rt = Matrix3::new(r1.x, r2.x, t.x, r1.y, r2.y, t.y, r1.z, r2.z, t.z);
        let h = km * rt;
        h / h[(2, 2)]
    }

    fn detection_of(h: Matrix3<f64>) -> BoardDetection {
        let layout = BoardLayout::bert();
        let tags = (0..layout.tag_count())
            .map(|id| {
                let (row, col) = layout.tag_position(id).unwrap();
                TagDetection {
                    id,
                    row,
                    col,
                    corners_px: layout.tag_corners(row, col).map(|p| apply(&h, p)),
                    hamming: 0,
                    decision_margin: 100.0,
                }
            })
            .collect();
        BoardDetection {
            layout,
            tags,
            image_from_board: h,
            centre_px: apply(&h, DVec2::ZERO),
            rms_px: 0.0,
            edge_points: 0,
            iterations: 0,
            rejected: Rejections::default(),
        }
    }

    #[test]
    fn tag_positions_and_ids_agree() {
        let l = BoardLayout {
            first_id: 5,
            ..BoardLayout::bert()
        };
        assert_eq!(l.tag_position(4), None);
        assert_eq!(l.tag_position(5), Some((0, 0)));
        assert_eq!(l.tag_position(12), Some((1, 3)));
        assert_eq!(l.tag_position(17), None);
        // The board centre is the centre of the tag lattice.
        let sum: DVec2 = (0..3)
            .flat_map(|r| (0..4).map(move |c| (r, c)))
            .map(|(r, c)| l.tag_centre(r, c))
            .sum();
        assert!(sum.length() < 1e-12);
    }

    #[test]
    fn the_linear_fit_and_refinement_recover_an_exact_homography() {
        let k = Intrinsics::kinect_v1();
        let h = homography_of(&k, &camera_pose());
        let det = detection_of(h);
        let pairs: Vec<_> = det.correspondences().collect();
        let h0 = homography_dlt(&pairs).unwrap();
        for (b, x) in &pairs {
            assert!((apply(&h0, *b) - *x).length() < 1e-8);
        }
        // From a perturbed start, the refinement returns to it.
        let mut start = h0;
        start[(0, 2)] += 2.0;
        start[(2, 0)] += 0.01;
        let residuals = |h: &Matrix3<f64>, r: &mut Vec<f64>| {
            for &(b, x) in &pairs {
                let d = apply(h, b) - x;
                r.extend([d.x, d.y]);
            }
        };
        let (refined, iterations, ss) = refine_homography(start, residuals, 20);
        assert!(ss < 1e-12 && iterations > 0, "ss {ss} after {iterations}");
        assert!((apply(&refined, DVec2::ZERO) - apply(&h, DVec2::ZERO)).length() < 1e-6);
    }

    #[test]
    fn the_pose_of_an_exact_homography_is_exact() {
        let k = Intrinsics::kinect_v1();
        let truth = camera_pose();
        let pose = board_pose(&detection_of(homography_of(&k, &truth)), &k).unwrap();
        let c = pose.camera_from_board;
        assert!((c.translation - truth.translation).length() < 1e-6);
        assert!(
            (c.matrix3 - truth.matrix3)
                .to_cols_array()
                .iter()
                .all(|v| v.abs() < 1e-6)
        );
        assert!(pose.rms_px < 1e-6);
    }
}
