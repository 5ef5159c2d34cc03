//! # Testing a potential hinge by sight, and moving it (thesis 6.4.4.4)
//!
//! While the test motion bends the card, the front camera's frames are
//! tracked in the planar mode ([`Motion::Planar`](crate::track::Motion)).
//! The thesis takes boxfit over the motion as the visual test: if it falls
//! below ζ_v = 0.45, the haptic test may say a hinge is there, but the
//! potential hinge is not where it is. Then the hinge is moved to
//!
//! ```text
//! h_opt = argmax_{h = (e_j, e_k)} Σ_t boxfit(b_t, I_t)                      (6.15)
//! ```
//!
//! over the recorded frames. The thesis optimised the two end points along
//! the outline by BFGS; [`refine_hinge`] searches the end points' edge-point
//! indices by coordinate ascent with shrinking steps (boxfit is piecewise
//! constant in them: no gradient), and for each candidate hinge finds each
//! frame's hinge angle by a 1-D DIRECT-L search around the previous
//! frame's, the box pose staying as tracked (the cup holds the root face).
//!
//! ```
//! use amb_boxmodel::refine::visual_test;
//! assert!(visual_test(&[0.8, 0.7, 0.75], 0.45));
//! assert!(!visual_test(&[0.8, 0.3, 0.4], 0.45));
//! ```

use amb_hw::Intrinsics;
use glam::DAffine3;

use crate::BoxModelError;
use crate::direct::{DirectConfig, minimise};
use crate::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
use crate::model::BoxModel;

/// The visual test (6.4.4.4): `true` (the potential hinge explains the
/// motion) when boxfit stayed at or above `zeta_v` on every frame (thesis:
/// ζ_v = 0.45). An empty run fails it.
pub fn visual_test(boxfit: &[f64], zeta_v: f64) -> bool {
    !boxfit.is_empty() && boxfit.iter().all(|f| *f >= zeta_v)
}

/// One frame of a hinge test for [`refine_hinge`].
#[derive(Debug, Clone)]
pub struct TestFrame {
    /// The frame's features.
    pub features: FrameFeatures,
    /// The root face's pose in the camera, as tracked (m).
    pub camera_from_box: DAffine3,
    /// The angles of the model's other hinges (rad), as tracked.
    pub angles: Vec<f64>,
}

/// Parameters of [`refine_hinge`].
#[derive(Debug, Clone, PartialEq)]
pub struct RefineConfig {
    /// ζ_v of the visual test. Thesis: 0.45.
    pub zeta_v: f64,
    /// First step of the end points' coordinate ascent (edge points).
    pub first_step: usize,
    /// Half-width of each frame's hinge-angle search around the previous
    /// frame's angle (rad; the first frame searches around 0).
    pub angle_window_rad: f64,
    /// DIRECT-L evaluations of each frame's hinge-angle search.
    pub angle_evaluations: usize,
    /// Most candidate hinges scored.
    pub max_candidates: usize,
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            zeta_v: 0.45,
            first_step: 8,
            angle_window_rad: 12f64.to_radians(),
            angle_evaluations: 25,
            max_candidates: 120,
        }
    }
}

/// The answer of [`refine_hinge`].
#[derive(Debug, Clone, PartialEq)]
pub struct RefinedHinge {
    /// The hinge (j, k), j < k, edge points of the model.
    pub hinge: (usize, usize),
    /// Mean boxfit over the frames with it (eq. 6.15 divided by T).
    pub mean_boxfit: f64,
    /// Its angle on each frame (rad).
    pub angles: Vec<f64>,
    /// Mean boxfit of the starting hinge.
    pub start_boxfit: f64,
    /// Candidate hinges scored.
    pub candidates: usize,
}

/// Eq. 6.15: the hinge of `model` (which must not have it yet) that best
/// explains `frames`, searched from `start` = (j, k) (see the module docs).
///
/// # Errors
/// [`BoxModelError::NoTestFrames`]; [`BoxModelError::HingeAngleCount`]
/// for frames with the wrong number of angles; the errors of [`BoxModel::add_hinge`]
/// for an invalid `start`; [`Fitness::new`]'s.
pub fn refine_hinge(
    model: &BoxModel,
    colour: &ColourModel,
    fitness_config: &FitnessConfig,
    intrinsics: &Intrinsics,
    frames: &[TestFrame],
    start: (usize, usize),
    config: &RefineConfig,
) -> Result<RefinedHinge, BoxModelError> {
    if frames.is_empty() {
        return Err(BoxModelError::NoTestFrames);
    }
    if let Some(f) = frames
        .iter()
        .find(|f| f.angles.len() != model.hinges().len())
    {
        return Err(BoxModelError::HingeAngleCount {
            expected: model.hinges().len(),
            got: f.angles.len(),
        });
    }
    let n = model.len();
    let candidates = std::cell::Cell::new(0usize);
    // Score of a hinge (j, k): mean over frames of the best boxfit, each
    // frame's angle searched around the previous one's.
    let score = |j: usize, k: usize| -> Result<Option<(f64, Vec<f64>)>, BoxModelError> {
        let (j, k) = (j.min(k), j.max(k));
        let mut with = model.clone();
        let Ok(h) = with.add_hinge(j, k) else {
            return Ok(None);
        };
        candidates.set(candidates.get() + 1);
        let fitness = Fitness::new(&with, colour.clone(), fitness_config)?;
        let mut prev = 0.0;
        let mut sum = 0.0;
        let mut angles = Vec::with_capacity(frames.len());
        for f in frames {
            let mut a = f.angles.clone();
            a.insert(h, 0.0);
            let lo = [prev - config.angle_window_rad];
            let hi = [prev + config.angle_window_rad];
            let r = minimise(
                |x: &[f64]| {
                    a[h] = x[0];
                    fitness
                        .boxfit(&f.features, intrinsics, &f.camera_from_box, &a)
                        .map_or(f64::NAN, |v| -v)
                },
                &lo,
                &hi,
                config.angle_evaluations,
                &DirectConfig::default(),
            )?;
            prev = r.x_best[0];
            angles.push(prev);
            sum += -r.f_best;
        }
        Ok(Some((sum / frames.len() as f64, angles)))
    };
    let (mut j, mut k) = (start.0.min(start.1), start.0.max(start.1));
    // An invalid start is the caller's error, reported as add_hinge says.
    model.clone().add_hinge(j, k)?;
    let (mut best, mut best_angles) = score(j, k)?.unwrap_or((f64::NEG_INFINITY, Vec::new()));
    let start_boxfit = best;
    let mut step = config.first_step.max(1);
    loop {
        let mut moved = false;
        let tries = [
            ((j + n - step) % n, k),
            ((j + step) % n, k),
            (j, (k + n - step) % n),
            (j, (k + step) % n),
        ];
        for (a, b) in tries {
            if candidates.get() >= config.max_candidates {
                break;
            }
            if a == b {
                continue;
            }
            if let Some((s, angles)) = score(a, b)?
                && s > best
            {
                (best, best_angles) = (s, angles);
                (j, k) = (a.min(b), a.max(b));
                moved = true;
                break;
            }
        }
        if candidates.get() >= config.max_candidates {
            break;
        }
        if !moved {
            if step == 1 {
                break;
            }
            step /= 2;
        }
    }
    Ok(RefinedHinge {
        hinge: (j, k),
        mean_boxfit: best,
        angles: best_angles,
        start_boxfit,
        candidates: candidates.get(),
    })
}
