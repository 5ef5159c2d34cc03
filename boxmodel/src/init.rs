//! # Initialising tracking (thesis 6.4.3)
//!
//! With a box model, known hinge angles and an approximate orientation, the
//! box is found in an image by a "template matching" style exhaustive
//! search over four parameters in camera space: the position x, y, z of
//! the box and its rotation about the camera's optical axis. The search
//! runs on an image pyramid: every grid point of the top (smallest) level
//! is scored with `boxfit` (eq. 6.5), the candidates with `boxfit ≥ c_min`
//! are followed down the levels, each searched again on a finer grid
//! around it at the next higher resolution, and the best state found at
//! full resolution is refined by one round of tracking (6.4.2.3,
//! [`BoxTracker::track`] with [`Motion::Free`]).
//!
//! [`initialise`] reads like that paragraph:
//!
//! 1. *Pyramid.* Level 0 is the image; level `l + 1` halves level `l` by
//!    2 × 2 averaging; the intrinsics scale with it (`f/2`, `c/2`, in the
//!    crate's convention that pixel `i` covers `[i, i + 1)`). Each level's
//!    [`FrameFeatures`] are computed once, over the whole level (no region
//!    of interest: the box may be anywhere in the search range).
//! 2. *Top level.* A grid over the whole search box: x, y and z within
//!    [`InitConfig::xy_range_m`] / [`InitConfig::z_range_m`] of the guess
//!    at [`InitConfig::top_step_m`], the rotation within
//!    [`InitConfig::rotation_range_rad`] at [`InitConfig::top_step_rad`]
//!    (a full turn wraps around). Candidates are the grid's local maxima
//!    (over the 3⁴ neighbourhood) with `boxfit ≥ c_min`, best first, at most
//!    [`InitConfig::max_candidates`]; beyond the thesis, at least the best
//!    [`InitConfig::min_candidates`] maxima are always kept, because a
//!    downscaled image scores the right state lower than full resolution
//!    does.
//! 3. *Lower levels.* The steps halve; each candidate is moved to the best
//!    point of a grid of ±[`InitConfig::refine_span`] steps around it;
//!    candidates that meet are merged, and the same `c_min` rule and cap
//!    apply.
//! 4. *Tracking.* One tracking step from the best full-resolution state
//!    (all hinges free). If its `boxfit` is below `c_min` the box is not
//!    there: [`BoxModelError::InitNotFound`] says the best fitness found.
//!
//! The state searched is `camera_from_box = T(t₀ + (x, y, z)) · R_z(ψ) ·
//! R₀`, where `(R₀, t₀)` is the guess: ψ turns the box about the line
//! through its origin parallel to the optical axis, and x, y, z move it
//! along the camera's axes (m, rad).
//!
//! # Performance
//! The top level dominates: with the defaults (±0.2 m, ±2 cm, a full turn,
//! 2 cm and 6° steps) it has 21 × 21 × 3 × 60 = 79 380 grid points, each
//! one `boxfit` of a few microseconds on a 160 × 120 image; the work is
//! split over [`InitConfig::threads`] threads.
//!
//! # Example
//! ```
//! use amb_boxmodel::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
//! use amb_boxmodel::init::{initialise, InitConfig};
//! use amb_boxmodel::model::{BoxModel, BoxModelConfig};
//! use amb_boxmodel::track::BoxState;
//! use amb_hw::Intrinsics;
//! use glam::{DAffine3, DVec2, DVec3};
//! // A 0.2 x 0.1 m red card 0.6 m below a camera looking straight down,
//! // shifted by (4, −3) cm and turned by 30° from where it is guessed.
//! let card = [DVec2::new(-0.1, -0.05), DVec2::new(0.1, -0.05), DVec2::new(0.1, 0.05), DVec2::new(-0.1, 0.05)];
//! let model = BoxModel::from_polygon(&card, &BoxModelConfig::default())?;
//! let k = Intrinsics::kinect_v1();
//! let guess = DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.6)) * DAffine3::from_rotation_x(std::f64::consts::PI);
//! let truth = DAffine3::from_translation(DVec3::new(0.04, -0.03, 0.0))
//!     * DAffine3::from_mat3_translation(glam::DMat3::from_rotation_z(0.5) * guess.matrix3, guess.translation);
//! let box_from_camera = truth.inverse();
//! let image = image::RgbImage::from_fn(k.width, k.height, |u, v| {
//!     let ray = DVec3::new((u as f64 + 0.5 - k.cx as f64) / k.fx as f64, (v as f64 + 0.5 - k.cy as f64) / k.fy as f64, 1.0);
//!     let (o, d) = (box_from_camera.translation, box_from_camera.transform_vector3(ray));
//!     let p = o - o.z / d.z * d;
//!     if p.x.abs() < 0.1 && p.y.abs() < 0.05 { image::Rgb([210, 60, 40]) } else { image::Rgb([40, 90, 60]) }
//! });
//! let config = FitnessConfig::default();
//! let colour = ColourModel::from_state(&FrameFeatures::new(&image, &config)?, &model, &k, &truth, &[], &config)?;
//! let fitness = Fitness::new(&model, colour, &config)?;
//! let guess = BoxState { camera_from_box: guess, angles: vec![] };
//! let found = initialise(&fitness, &k, &image, &guess, &InitConfig { xy_range_m: 0.06, ..Default::default() })?;
//! let error = (found.state.camera_from_box.translation - truth.translation).length();
//! assert!(error < 0.003, "{error} m");
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```

use amb_hw::Intrinsics;
use glam::{DAffine3, DMat3, DVec3};
use image::RgbImage;

use crate::BoxModelError;
use crate::fitness::{Fitness, FrameFeatures, Scores};
use crate::track::{BoxState, BoxTracker, Motion, TrackStep, TrackerConfig};

/// Parameters of [`initialise`] (thesis 6.4.3). The thesis states no
/// figures for the search; these defaults find a box anywhere within
/// ±20 cm of the guess, at any rotation, with the table height known to
/// ±2 cm.
///
/// ```
/// use amb_boxmodel::init::InitConfig;
/// let c = InitConfig::default();
/// assert_eq!((c.xy_range_m, c.z_range_m, c.levels, c.c_min), (0.20, 0.02, 3, 0.5));
/// assert_eq!(c.rotation_range_rad, std::f64::consts::PI);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct InitConfig {
    /// Half-width of the search in camera x and y around the guess (m);
    /// rounded up to whole top-level steps. Default 0.20.
    pub xy_range_m: f64,
    /// Half-width of the search in camera z (depth) around the guess (m);
    /// 0 keeps the guess's depth. Default 0.02.
    pub z_range_m: f64,
    /// Half-width of the search in rotation about the optical axis (rad);
    /// π or more is the full turn. Default π.
    pub rotation_range_rad: f64,
    /// Pyramid levels, the full-resolution image included (1 searches the
    /// image itself only). Default 3 (the top level is 1/4 size).
    pub levels: usize,
    /// Grid step in x, y and z at the top level (m); it halves at each
    /// level below. Default 0.02 (a little under the 2.5 cm edge search
    /// distance of eq. 6.6, so the grid cannot straddle the edge basin).
    pub top_step_m: f64,
    /// Grid step in rotation at the top level (rad); halves at each level
    /// below. Default 6° (2 cm at 0.19 m from the box origin).
    pub top_step_rad: f64,
    /// Below the top, each candidate is searched on a grid of this many
    /// steps either side of it in every parameter. Default 1 (3⁴ = 81
    /// points, which cover the cell of the level above).
    pub refine_span: usize,
    /// c_min: candidates scoring `boxfit` at least this are followed down
    /// the pyramid, and the final state must reach it. Default 0.5.
    pub c_min: f64,
    /// At most this many candidates per level. Default 8.
    pub max_candidates: usize,
    /// At least this many candidates per level (the best, even below
    /// `c_min`; beyond the thesis). Default 3.
    pub min_candidates: usize,
    /// Threads for the grid evaluations; 0 uses
    /// `std::thread::available_parallelism`. Default 0.
    pub threads: usize,
    /// The tracker of the final round of tracking (6.4.2.3).
    pub tracker: TrackerConfig,
}

impl Default for InitConfig {
    fn default() -> Self {
        Self {
            xy_range_m: 0.20,
            z_range_m: 0.02,
            rotation_range_rad: std::f64::consts::PI,
            levels: 3,
            top_step_m: 0.02,
            top_step_rad: 6f64.to_radians(),
            refine_span: 1,
            c_min: 0.5,
            max_candidates: 8,
            min_candidates: 3,
            threads: 0,
            tracker: TrackerConfig::default(),
        }
    }
}

impl InitConfig {
    fn validate(&self) -> Result<(), BoxModelError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(BoxModelError::InvalidInitConfig {
                field,
                value,
                reason,
            })
        };
        for (field, v) in [
            ("xy_range_m", self.xy_range_m),
            ("z_range_m", self.z_range_m),
            ("rotation_range_rad", self.rotation_range_rad),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v, "must be finite and ≥ 0");
            }
        }
        for (field, v) in [
            ("top_step_m", self.top_step_m),
            ("top_step_rad", self.top_step_rad),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be finite and > 0");
            }
        }
        if self.levels == 0 || self.levels > 8 {
            return bad("levels", self.levels as f64, "must be in 1..=8");
        }
        if !(self.c_min.is_finite() && (0.0..=1.0).contains(&self.c_min)) {
            return bad("c_min", self.c_min, "must be in [0, 1]");
        }
        if self.max_candidates == 0 {
            return bad("max_candidates", 0.0, "must be ≥ 1");
        }
        if self.min_candidates > self.max_candidates {
            return bad(
                "min_candidates",
                self.min_candidates as f64,
                "must be ≤ max_candidates",
            );
        }
        if self.refine_span > 4 {
            return bad("refine_span", self.refine_span as f64, "must be ≤ 4");
        }
        // The grid must stay of a sane size (a guard against tiny steps).
        let points = self.top_grid_points();
        if !(points <= 5e6) {
            return bad(
                "top_step_m",
                self.top_step_m,
                "makes the top-level grid larger than 5 million points",
            );
        }
        Ok(())
    }

    fn top_grid_points(&self) -> f64 {
        let xy = 2.0 * (self.xy_range_m / self.top_step_m).ceil() + 1.0;
        let z = 2.0 * (self.z_range_m / self.top_step_m).ceil() + 1.0;
        let r = yaw_axis(self.rotation_range_rad, self.top_step_rad).count as f64;
        xy * xy * z * r
    }

    fn thread_count(&self) -> usize {
        if self.threads > 0 {
            self.threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        }
    }
}

/// What one pyramid level of the search did.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelReport {
    /// Level (0 = full resolution).
    pub level: usize,
    /// Image size at this level (pixels).
    pub width: u32,
    /// Image height at this level (pixels).
    pub height: u32,
    /// Translation step of the grid (m).
    pub step_m: f64,
    /// Rotation step of the grid (rad).
    pub step_rad: f64,
    /// `boxfit` evaluations made.
    pub evaluations: usize,
    /// Candidates kept for the level below (after the `c_min` rule and the
    /// cap).
    pub candidates: usize,
    /// Candidates that reached `c_min`.
    pub above_c_min: usize,
    /// The best `boxfit` at this level (on this level's image).
    pub best_boxfit: f64,
}

/// The result of [`initialise`].
#[derive(Debug, Clone, PartialEq)]
pub struct Initialisation {
    /// The box state after the round of tracking.
    pub state: BoxState,
    /// Its scores at full resolution.
    pub scores: Scores,
    /// The best state of the exhaustive search, before tracking.
    pub searched: BoxState,
    /// Its `boxfit` at full resolution.
    pub searched_boxfit: f64,
    /// The search's offsets of [`Initialisation::searched`] from the guess:
    /// x, y, z (m, camera frame) and rotation about the optical axis
    /// (rad).
    pub offset: [f64; 4],
    /// One report per level, top level first.
    pub levels: Vec<LevelReport>,
    /// The tracking round.
    pub track: TrackStep,
    /// All `boxfit` evaluations, tracking included.
    pub evaluations: usize,
}

/// A point of the 4-D search: offsets from the guess.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Offset {
    t: DVec3,
    yaw: f64,
}

impl Offset {
    fn pose(&self, guess: &DAffine3) -> DAffine3 {
        DAffine3::from_mat3_translation(
            DMat3::from_rotation_z(self.yaw) * guess.matrix3,
            guess.translation + self.t,
        )
    }
}

/// A candidate and its fitness on the current level.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    at: Offset,
    boxfit: f64,
}

/// Grid of one rotation axis: `count` values `first + i · step`.
#[derive(Debug, Clone, Copy)]
struct YawAxis {
    count: usize,
    first: f64,
    step: f64,
    wraps: bool,
}

fn yaw_axis(range: f64, step: f64) -> YawAxis {
    use std::f64::consts::{PI, TAU};
    if range >= PI - 1e-9 {
        let count = ((TAU / step).ceil() as usize).max(1);
        YawAxis {
            count,
            first: -PI + TAU / count as f64,
            step: TAU / count as f64,
            wraps: true,
        }
    } else {
        let n = (range / step - 1e-9).ceil().max(0.0) as usize;
        YawAxis {
            count: 2 * n + 1,
            first: -(n as f64) * step,
            step,
            wraps: false,
        }
    }
}

/// Values `-n·step ..= n·step` covering `±range`.
fn linear_axis(range: f64, step: f64) -> Vec<f64> {
    let n = (range / step - 1e-9).ceil().max(0.0) as i64;
    (-n..=n).map(|i| i as f64 * step).collect()
}

/// One pyramid level: its image features and intrinsics.
struct Level {
    features: FrameFeatures,
    intrinsics: Intrinsics,
}

/// Halves an image by 2 × 2 averaging (odd last rows and columns dropped).
fn half_image(image: &RgbImage) -> RgbImage {
    let (w, h) = (image.width() / 2, image.height() / 2);
    let raw = image.as_raw();
    let stride = image.width() as usize * 3;
    RgbImage::from_fn(w, h, |u, v| {
        let o = 2 * v as usize * stride + 2 * u as usize * 3;
        let mut out = [0u8; 3];
        for (c, value) in out.iter_mut().enumerate() {
            let s = raw[o + c] as u32
                + raw[o + 3 + c] as u32
                + raw[o + stride + c] as u32
                + raw[o + stride + 3 + c] as u32;
            *value = ((s + 2) / 4) as u8;
        }
        image::Rgb(out)
    })
}

/// Intrinsics of an image halved `level` times (pixel `i` covers
/// `[i, i + 1)`, so every coordinate simply scales).
fn scaled_intrinsics(k: &Intrinsics, level: usize, width: u32, height: u32) -> Intrinsics {
    let s = 0.5f32.powi(level as i32);
    Intrinsics {
        width,
        height,
        fx: k.fx * s,
        fy: k.fy * s,
        cx: k.cx * s,
        cy: k.cy * s,
    }
}

/// Finds the box in `image` by the pyramid search of thesis 6.4.3 (see the
/// module docs), then refines it by one round of tracking.
///
/// # Arguments
/// - `fitness`: the box model and its colour model (eq. 6.5).
/// - `intrinsics`: the camera of `image` (full resolution).
/// - `image`: the rectified colour image, `intrinsics`' size.
/// - `guess`: the approximate state: its rotation roughly right (the box's
///   plane and which side faces the camera) and its hinge angles known;
///   its position is where the search is centred (m).
/// - `config`: search ranges, steps, levels, `c_min`.
///
/// # Errors
/// [`BoxModelError::InvalidInitConfig`]; [`BoxModelError::FrameSize`] if
/// the image is not the intrinsics' size; [`BoxModelError::InvalidInitConfig`]
/// (field `levels`) if the top level would be smaller than 8 × 8 pixels;
/// [`BoxModelError::HingeAngleCount`], [`BoxModelError::NonFiniteAngle`],
/// [`BoxModelError::NonFinitePose`] for a bad guess; the errors of
/// [`FrameFeatures::new`]; [`BoxModelError::InitNotFound`] when no state
/// reaches `c_min`.
pub fn initialise(
    fitness: &Fitness<'_>,
    intrinsics: &Intrinsics,
    image: &RgbImage,
    guess: &BoxState,
    config: &InitConfig,
) -> Result<Initialisation, BoxModelError> {
    config.validate()?;
    if image.width() != intrinsics.width || image.height() != intrinsics.height {
        return Err(BoxModelError::FrameSize {
            width: image.width(),
            height: image.height(),
            expected_width: intrinsics.width,
            expected_height: intrinsics.height,
        });
    }
    let top = config.levels - 1;
    if (image.width() >> top) < 8 || (image.height() >> top) < 8 {
        return Err(BoxModelError::InvalidInitConfig {
            field: "levels",
            value: config.levels as f64,
            reason: "the top level must be at least 8 x 8 pixels",
        });
    }
    let guess_pose = guess.camera_from_box;
    let angles = &guess.angles;
    // Checks the guess (angle count, finite values) once.
    BoxTracker::new(
        fitness.clone(),
        *intrinsics,
        guess.clone(),
        config.tracker.clone(),
    )?;
    // 1. The pyramid.
    let mut images = vec![image.clone()];
    for _ in 0..top {
        let next = half_image(images.last().unwrap_or(image));
        images.push(next);
    }
    let levels: Vec<Level> = images
        .iter()
        .enumerate()
        .map(|(l, im)| {
            Ok(Level {
                features: FrameFeatures::new(im, fitness.config())?,
                intrinsics: scaled_intrinsics(intrinsics, l, im.width(), im.height()),
            })
        })
        .collect::<Result<_, BoxModelError>>()?;
    let threads = config.thread_count();
    let score = |level: &Level, at: &Offset| -> f64 {
        fitness
            .boxfit(
                &level.features,
                &level.intrinsics,
                &at.pose(&guess_pose),
                angles,
            )
            .unwrap_or(f64::NEG_INFINITY)
    };
    let mut reports = Vec::with_capacity(config.levels);
    let mut evaluations = 0;
    // 2. The top level: the whole grid.
    let mut step_m = config.top_step_m;
    let mut step_rad = config.top_step_rad;
    let xs = linear_axis(config.xy_range_m, step_m);
    let zs = linear_axis(config.z_range_m, step_m);
    let yaw = yaw_axis(config.rotation_range_rad, step_rad);
    let dims = [xs.len(), xs.len(), zs.len(), yaw.count];
    let total: usize = dims.iter().product();
    let offset_of = |i: usize| {
        let (ix, rest) = (i % dims[0], i / dims[0]);
        let (iy, rest) = (rest % dims[1], rest / dims[1]);
        let (iz, ir) = (rest % dims[2], rest / dims[2]);
        Offset {
            t: DVec3::new(xs[ix], xs[iy], zs[iz]),
            yaw: yaw.first + ir as f64 * yaw.step,
        }
    };
    let top_level = &levels[top];
    let values = parallel_map(total, threads, |i| score(top_level, &offset_of(i)));
    evaluations += total;
    let maxima = local_maxima(&values, dims, yaw.wraps);
    let mut candidates: Vec<Candidate> = maxima
        .into_iter()
        .map(|i| Candidate {
            at: offset_of(i),
            boxfit: values[i],
        })
        .collect();
    let (kept, above) = select(&mut candidates, config);
    reports.push(LevelReport {
        level: top,
        width: top_level.intrinsics.width,
        height: top_level.intrinsics.height,
        step_m,
        step_rad,
        evaluations: total,
        candidates: kept,
        above_c_min: above,
        best_boxfit: candidates.first().map_or(f64::NEG_INFINITY, |c| c.boxfit),
    });
    // 3. The levels below: a finer grid around each candidate.
    let span = config.refine_span as i64;
    for l in (0..top).rev() {
        step_m *= 0.5;
        step_rad *= 0.5;
        let level = &levels[l];
        let axis = |on: bool| -> Vec<i64> {
            if on {
                (-span..=span).collect()
            } else {
                vec![0]
            }
        };
        let (ax, az, ar) = (
            axis(config.xy_range_m > 0.0),
            axis(config.z_range_m > 0.0),
            axis(config.rotation_range_rad > 0.0),
        );
        let mut moves = Vec::new();
        for &dx in &ax {
            for &dy in &ax {
                for &dz in &az {
                    for &dr in &ar {
                        moves.push(Offset {
                            t: DVec3::new(dx as f64, dy as f64, dz as f64) * step_m,
                            yaw: dr as f64 * step_rad,
                        });
                    }
                }
            }
        }
        let jobs: Vec<Offset> = candidates
            .iter()
            .flat_map(|c| {
                moves.iter().map(move |m| Offset {
                    t: c.at.t + m.t,
                    yaw: c.at.yaw + m.yaw,
                })
            })
            .collect();
        let values = parallel_map(jobs.len(), threads, |i| score(level, &jobs[i]));
        evaluations += jobs.len();
        let mut refined: Vec<Candidate> = values
            .chunks(moves.len().max(1))
            .zip(jobs.chunks(moves.len().max(1)))
            .filter_map(|(v, j)| {
                let (best, f) = v
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map(|(i, f)| (i, *f))?;
                Some(Candidate {
                    at: j[best],
                    boxfit: f,
                })
            })
            .collect();
        // Candidates that met are one.
        refined.sort_by(|a, b| b.boxfit.total_cmp(&a.boxfit));
        let mut merged: Vec<Candidate> = Vec::with_capacity(refined.len());
        for c in refined {
            let same = merged.iter().any(|m| {
                let d = m.at.t - c.at.t;
                d.abs().max_element() < 0.75 * step_m
                    && angle_difference(m.at.yaw, c.at.yaw).abs() < 0.75 * step_rad
            });
            if !same {
                merged.push(c);
            }
        }
        candidates = merged;
        let (kept, above) = select(&mut candidates, config);
        reports.push(LevelReport {
            level: l,
            width: level.intrinsics.width,
            height: level.intrinsics.height,
            step_m,
            step_rad,
            evaluations: jobs.len(),
            candidates: kept,
            above_c_min: above,
            best_boxfit: candidates.first().map_or(f64::NEG_INFINITY, |c| c.boxfit),
        });
    }
    let best_searched = reports
        .iter()
        .map(|r| r.best_boxfit)
        .fold(f64::NEG_INFINITY, f64::max);
    let Some(best) = candidates.first().copied() else {
        return Err(BoxModelError::InitNotFound {
            best_boxfit: best_searched.max(0.0),
            c_min: config.c_min,
        });
    };
    // The full-resolution level's score of the best (it is level 0's when
    // there is more than one level, and the top grid's otherwise).
    let searched = BoxState {
        camera_from_box: best.at.pose(&guess_pose),
        angles: angles.clone(),
    };
    // 4. One round of tracking (6.4.2.3).
    let mut tracker = BoxTracker::new(
        fitness.clone(),
        *intrinsics,
        searched.clone(),
        config.tracker.clone(),
    )?;
    let full = &levels[0].features;
    let track = tracker.track(
        full,
        &Motion::Free {
            hinges: (0..angles.len()).collect(),
        },
    )?;
    evaluations += track.evaluations;
    if !(track.scores.boxfit >= config.c_min) {
        return Err(BoxModelError::InitNotFound {
            best_boxfit: track.scores.boxfit.max(best.boxfit).max(0.0),
            c_min: config.c_min,
        });
    }
    Ok(Initialisation {
        state: track.state.clone(),
        scores: track.scores,
        searched,
        searched_boxfit: best.boxfit,
        offset: [best.at.t.x, best.at.t.y, best.at.t.z, best.at.yaw],
        levels: reports,
        track,
        evaluations,
    })
}

/// Sorts candidates best first and keeps those reaching `c_min` (at least
/// `min_candidates`, at most `max_candidates`). Returns (kept, how many
/// reached `c_min`).
fn select(candidates: &mut Vec<Candidate>, config: &InitConfig) -> (usize, usize) {
    candidates.retain(|c| c.boxfit.is_finite());
    candidates.sort_by(|a, b| b.boxfit.total_cmp(&a.boxfit));
    let above = candidates
        .iter()
        .filter(|c| c.boxfit >= config.c_min)
        .count();
    let keep = above
        .max(config.min_candidates)
        .min(config.max_candidates)
        .min(candidates.len());
    candidates.truncate(keep);
    (keep, above)
}

/// `a − b` wrapped into (−π, π] (rad).
fn angle_difference(a: f64, b: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let d = (a - b).rem_euclid(TAU);
    if d > PI { d - TAU } else { d }
}

/// `f(0), …, f(n − 1)` computed on up to `threads` scoped threads.
fn parallel_map(n: usize, threads: usize, f: impl Fn(usize) -> f64 + Sync) -> Vec<f64> {
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        return (0..n).map(f).collect();
    }
    let chunk = n.div_ceil(threads);
    let mut out = vec![0.0; n];
    std::thread::scope(|s| {
        for (c, slot) in out.chunks_mut(chunk).enumerate() {
            let f = &f;
            s.spawn(move || {
                for (i, v) in slot.iter_mut().enumerate() {
                    *v = f(c * chunk + i);
                }
            });
        }
    });
    out
}

/// Flat indices of the grid points whose value is at least that of every
/// neighbour in the 3⁴ neighbourhood (strictly more than the neighbours
/// before it, so a plateau gives one maximum); the last axis wraps when
/// `wraps`. Grid index: `x + nx (y + ny (z + nz r))`.
fn local_maxima(values: &[f64], dims: [usize; 4], wraps: bool) -> Vec<usize> {
    let mut out = Vec::new();
    let strides = [1, dims[0], dims[0] * dims[1], dims[0] * dims[1] * dims[2]];
    for (i, &v) in values.iter().enumerate() {
        if !v.is_finite() {
            continue;
        }
        let coords = [
            i % dims[0],
            (i / strides[1]) % dims[1],
            (i / strides[2]) % dims[2],
            i / strides[3],
        ];
        let mut is_max = true;
        'n: for code in 0..81usize {
            if code == 40 {
                continue; // the point itself
            }
            let mut j = 0usize;
            let mut c = code;
            for a in 0..4 {
                let d = (c % 3) as i64 - 1;
                c /= 3;
                let mut q = coords[a] as i64 + d;
                let n = dims[a] as i64;
                if q < 0 || q >= n {
                    if a == 3 && wraps && n > 2 {
                        q = q.rem_euclid(n);
                    } else {
                        continue 'n;
                    }
                }
                j += q as usize * strides[a];
            }
            if j == i {
                continue;
            }
            let w = values[j];
            if w > v || (w == v && j < i) {
                is_max = false;
                break;
            }
        }
        if is_max {
            out.push(i);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_maxima_match_a_brute_force_reference_and_wrap_in_rotation() {
        // Two bumps in a 5 x 4 x 1 x 6 grid, one across the rotation seam.
        let dims = [5, 4, 1, 6];
        let n: usize = dims.iter().product();
        let value = |i: usize| {
            let (x, y, r) = (i % 5, (i / 5) % 4, i / 20);
            let bump = |cx: f64, cy: f64, cr: f64, h: f64| {
                let dr = (r as f64 - cr)
                    .rem_euclid(6.0)
                    .min((cr - r as f64).rem_euclid(6.0));
                h - (x as f64 - cx).powi(2) - (y as f64 - cy).powi(2) - dr * dr
            };
            bump(1.0, 1.0, 0.0, 10.0).max(bump(3.0, 2.0, 3.0, 8.0))
        };
        let values: Vec<f64> = (0..n).map(value).collect();
        let found = local_maxima(&values, dims, true);
        assert_eq!(found, vec![5 + 1, 3 * 20 + 2 * 5 + 3], "{found:?}");
        // Without wrapping, rotation index 5 (next to 0 across the seam) is
        // a maximum at the grid's end only if nothing beside it is higher.
        assert!(local_maxima(&values, dims, false).contains(&6));
    }

    #[test]
    fn the_rotation_grid_wraps_for_a_full_turn_and_is_symmetric_otherwise() {
        let full = yaw_axis(std::f64::consts::PI, 6f64.to_radians());
        assert_eq!(full.count, 60);
        assert!(full.wraps);
        let part = yaw_axis(0.5, 0.2);
        assert_eq!((part.count, part.wraps), (7, false));
        assert!((part.first + 0.6).abs() < 1e-12);
        assert_eq!(linear_axis(0.2, 0.02).len(), 21);
        assert_eq!(linear_axis(0.0, 0.02), vec![0.0]);
    }

    #[test]
    fn halving_averages_2x2_blocks() {
        let im = RgbImage::from_fn(4, 2, |u, _| image::Rgb([(u * 10) as u8, 0, 255]));
        let h = half_image(&im);
        assert_eq!(h.dimensions(), (2, 1));
        assert_eq!(h.get_pixel(0, 0).0, [5, 0, 255]);
        assert_eq!(h.get_pixel(1, 0).0, [25, 0, 255]);
    }
}
