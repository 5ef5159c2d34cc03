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
//! Neither end moves further than [`RefineConfig::max_end_shift_m`].
//!
//! Beyond the thesis, the search's answer is then polished by least
//! squares on the edges, as the tracker's is (Drummond & Cipolla 2002):
//! Gauss–Newton, with Tukey weights, on the signed distances of every
//! frame's projected edge points to their edgels
//! ([`Fitness::edge_matches`]), over the hinge axis's two ends (moved
//! across the hinge, up to one edge spacing, so the axis may lie between
//! edge points), one planar correction of the held root face shared by all
//! frames, and each frame's hinge angle. Boxfit changes by a few thousandths
//! when a hinge moves by one 5 mm edge spacing; the edge residuals place it
//! to a fraction of that.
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
    /// Neither end may move further than this from where it started (m):
    /// the search is local, as the thesis's BFGS from the potential hinge
    /// was. Without a bound an end can slide along a side that continues
    /// the hinge's line, where boxfit hardly changes.
    pub max_end_shift_m: f64,
    /// An end one edge point from an outline corner moves to the corner if
    /// mean boxfit there is at most this much lower (0 disables it).
    pub corner_slack: f64,
    /// Gauss–Newton iterations of the least-squares axis refinement after
    /// the search (0 skips it; beyond the thesis, see [`refine_hinge`]).
    pub axis_iterations: usize,
    /// Tukey's c for its edge residuals (pixels).
    pub axis_tukey_px: f64,
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            zeta_v: 0.45,
            first_step: 8,
            angle_window_rad: 12f64.to_radians(),
            angle_evaluations: 25,
            max_candidates: 120,
            max_end_shift_m: 0.03,
            corner_slack: 0.005,
            axis_iterations: 10,
            axis_tukey_px: 4.0,
        }
    }
}

/// The answer of [`refine_hinge`].
#[derive(Debug, Clone, PartialEq)]
pub struct RefinedHinge {
    /// The hinge (j, k), j < k, edge points of the model.
    pub hinge: (usize, usize),
    /// Its axis (canonical frame, m): through its end points, or placed
    /// between edge points by the least-squares refinement (give it to
    /// [`BoxModel::set_hinge_axis`]).
    pub axis_m: (glam::DVec2, glam::DVec2),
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
    let points = model.edge_points();
    let (home_j, home_k) = (points[j], points[k]);
    let within_reach = |a: usize, b: usize| {
        let (a, b) = (a.min(b), a.max(b));
        let direct = points[a].distance(home_j).max(points[b].distance(home_k));
        let swapped = points[a].distance(home_k).max(points[b].distance(home_j));
        direct.min(swapped) <= config.max_end_shift_m
    };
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
            if a == b || !within_reach(a, b) {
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
    // An end one edge point from an outline corner: boxfit is flat at
    // that scale (a few thousandths per edge point), and a crease that
    // ends beside a corner of the cut ends at the corner.
    if config.corner_slack > 0.0 && candidates.get() < config.max_candidates {
        let corners: Vec<usize> = (0..).map_while(|v| model.vertex_edge_point(v)).collect();
        let beside = |e: usize, c: usize| (e + 1) % n == c || (c + 1) % n == e;
        for end in 0..2 {
            let e = if end == 0 { j } else { k };
            if corners.contains(&e) {
                continue; // already at a corner
            }
            let Some(&c) = corners.iter().find(|&&c| beside(e, c)) else {
                continue;
            };
            let (a, b) = if end == 0 { (c, k) } else { (j, c) };
            if a == b || !within_reach(a, b) {
                continue;
            }
            if let Some((s, angles)) = score(a, b)?
                && s >= best - config.corner_slack
            {
                (best, best_angles) = (s, angles);
                (j, k) = (a.min(b), a.max(b));
            }
        }
    }
    let points = model.edge_points();
    let mut axis = (points[j], points[k]);
    let mut angles = best_angles;
    let mut mean_boxfit = best;
    if config.axis_iterations > 0 && !angles.is_empty() {
        let mut with = model.clone();
        let h = with.add_hinge(j, k)?;
        let (a, b, r, correction) = refine_axis(
            &with,
            h,
            colour,
            fitness_config,
            intrinsics,
            frames,
            &angles,
            config,
        )?;
        with.set_hinge_axis(h, a, b)?;
        // Keep the polish only if boxfit, the thesis's criterion, agrees
        // within a hair (it is flat at its maximum).
        let fitness = Fitness::new(&with, colour.clone(), fitness_config)?;
        let mut sum = 0.0;
        for (f, &theta) in frames.iter().zip(&r) {
            let mut a = f.angles.clone();
            a.insert(h, theta);
            sum += fitness.boxfit(
                &f.features,
                intrinsics,
                &(f.camera_from_box * correction),
                &a,
            )?;
        }
        let polished = sum / frames.len() as f64;
        if polished >= best - 0.01 {
            axis = (a, b);
            angles = r;
            mean_boxfit = polished;
        }
    }
    Ok(RefinedHinge {
        hinge: (j, k),
        axis_m: axis,
        mean_boxfit,
        angles,
        start_boxfit,
        candidates: candidates.get(),
    })
}

/// Projects `model`'s edge points for one state (pixels; `None` behind
/// the camera).
fn project_all(
    model: &BoxModel,
    k: &Intrinsics,
    camera_from_box: &DAffine3,
    angles: &[f64],
) -> Result<Vec<Option<glam::DVec2>>, BoxModelError> {
    let motions = model.face_motions(angles)?;
    Ok(model
        .edge_points()
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let face = model.face_of(i)?;
            crate::fitness::project(
                k,
                camera_from_box.transform_point3(motions[face].transform_point3(p.extend(0.0))),
            )
        })
        .collect())
}

/// The least-squares polish of [`refine_hinge`] (see the module docs):
/// hinge `h` of `with`, the frames' angles starting at `angles`. Returns
/// the axis ends and the angles.
#[allow(clippy::too_many_arguments)]
fn refine_axis(
    with: &BoxModel,
    h: usize,
    colour: &ColourModel,
    fitness_config: &FitnessConfig,
    k: &Intrinsics,
    frames: &[TestFrame],
    angles: &[f64],
    config: &RefineConfig,
) -> Result<(glam::DVec2, glam::DVec2, Vec<f64>, DAffine3), BoxModelError> {
    use glam::{DQuat, DVec3};
    use nalgebra::{DMatrix, DVector};
    const GLOBAL: usize = 5; // axis offsets a, b; root dx, dy, dyaw
    let (a0, b0) = with.hinge_axis(h)?;
    let across = (b0 - a0).normalize_or_zero().perp();
    let limit = 0.95 * with.config().edge_spacing;
    let t = frames.len();
    let n = GLOBAL + t;
    // Each parameter's finite-difference step and bound.
    let step = |_: usize| 1e-5; // m or rad
    let bound = |p: usize| match p {
        0 | 1 => limit,
        2 | 3 => 0.005,
        4 => 1f64.to_radians(),
        _ => f64::INFINITY,
    };
    let mut x = vec![0.0; n];
    x[GLOBAL..].copy_from_slice(angles);
    let model_at = |x: &[f64]| -> Result<BoxModel, BoxModelError> {
        let mut m = with.clone();
        m.set_hinge_axis(h, a0 + x[0] * across, b0 + x[1] * across)?;
        Ok(m)
    };
    let root_at = |f: &TestFrame, x: &[f64]| {
        f.camera_from_box
            * DAffine3::from_rotation_translation(
                DQuat::from_rotation_z(x[4]),
                DVec3::new(x[2], x[3], 0.0),
            )
    };
    let angles_at = |f: &TestFrame, x: &[f64], i: usize| {
        let mut a = f.angles.clone();
        a.insert(h, x[GLOBAL + i]);
        a
    };
    for _ in 0..config.axis_iterations {
        let model = model_at(&x)?;
        let fitness = Fitness::new(&model, colour.clone(), fitness_config)?;
        let mut jtj = DMatrix::<f64>::zeros(n, n);
        let mut jtr = DVector::<f64>::zeros(n);
        let mut used = 0usize;
        // Global columns need every frame projected with each perturbed
        // global parameter.
        let perturbed: Vec<BoxModel> = (0..2)
            .map(|p| {
                let mut y = x.clone();
                y[p] += step(p);
                model_at(&y)
            })
            .collect::<Result<_, _>>()?;
        for (i, f) in frames.iter().enumerate() {
            let root = root_at(f, &x);
            let a = angles_at(f, &x, i);
            let matches = fitness.edge_matches(&f.features, k, &root, &a, 0.8)?;
            let base = project_all(&model, k, &root, &a)?;
            let mut cols: Vec<(usize, Vec<Option<glam::DVec2>>)> = Vec::with_capacity(GLOBAL + 1);
            for (p, m) in perturbed.iter().enumerate() {
                cols.push((p, project_all(m, k, &root, &a)?));
            }
            for p in 2..GLOBAL {
                let mut y = x.clone();
                y[p] += step(p);
                cols.push((p, project_all(&model, k, &root_at(f, &y), &a)?));
            }
            {
                let mut y = x.clone();
                y[GLOBAL + i] += step(GLOBAL + i);
                cols.push((
                    GLOBAL + i,
                    project_all(&model, k, &root, &angles_at(f, &y, i))?,
                ));
            }
            for m in &matches {
                let Some(at) = base[m.point] else { continue };
                let r = m.signed_px;
                let u = r / config.axis_tukey_px;
                if u.abs() >= 1.0 {
                    continue;
                }
                let w = (1.0 - u * u).powi(2);
                let row: Vec<(usize, f64)> = cols
                    .iter()
                    .filter_map(|(p, proj)| {
                        proj[m.point].map(|q| (*p, -(q - at).dot(m.dir) / step(*p)))
                    })
                    .collect();
                for &(pa, ja) in &row {
                    jtr[pa] += w * ja * r;
                    for &(pb, jb) in &row {
                        jtj[(pa, pb)] += w * ja * jb;
                    }
                }
                used += 1;
            }
        }
        if used < 3 * n {
            break;
        }
        for p in 0..n {
            jtj[(p, p)] *= 1.0 + 1e-3;
            jtj[(p, p)] += 1e-9;
        }
        let Some(delta) = jtj.cholesky().map(|c| c.solve(&(-jtr))) else {
            break;
        };
        if !delta.iter().all(|d| d.is_finite()) {
            break;
        }
        let mut small = true;
        for p in 0..n {
            let b = bound(p);
            x[p] = (x[p] + delta[p]).clamp(-b, b);
            if delta[p].abs() > 1e-6 {
                small = false;
            }
        }
        if small {
            break;
        }
    }
    let correction = DAffine3::from_rotation_translation(
        DQuat::from_rotation_z(x[4]),
        DVec3::new(x[2], x[3], 0.0),
    );
    Ok((
        a0 + x[0] * across,
        b0 + x[1] * across,
        x[GLOBAL..].to_vec(),
        correction,
    ))
}
