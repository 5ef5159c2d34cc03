//! # Frame-to-frame tracking of a box (thesis 6.4.2.3)
//!
//! From the state `b_t = (E_t, θ_t)` the tracker finds
//!
//! ```text
//! b_{t+1} = argmax boxfit(b_{t+1}, I_{t+1})                                 (6.10)
//! E_{t+1} = E_t M,   M = exp(Σᵢ αᵢ Gᵢ)                                      (6.11, 6.13, 6.14)
//! θ_{t+1} = θ_t + θ̂                                                        (6.12)
//! ```
//!
//! over the interframe motion `α ∈ R⁶` (the se(3) generators `G₁..G₃`
//! translate along the box frame's x, y, z and `G₄..G₆` turn about them)
//! and the hinge-angle changes `θ̂`, by DIRECT-L ([`crate::direct`], as the
//! thesis did with NLopt) inside a bounded search box, "limited in order to
//! prevent convergence to a distant minima". Beyond the thesis, a compass
//! search from DIRECT-L's best refines the answer: DIRECT-L's rectangles
//! are still coarse where the optimum is narrow when its budget runs out.
//!
//! [`Motion::Planar`] is the 4-parameter mode of 6.4.4.4 used while a hinge
//! is tested: the box, held down by the suction cup, can only slide and
//! turn in its own plane (`α₁, α₂, α₆`) while one hinge bends.
//!
//! A track is [`TrackStep::lost`] when the best boxfit falls below
//! [`TrackerConfig::lost_below`]; the state is still updated, so a caller
//! decides whether to re-initialise (6.4.3).

use amb_hw::Intrinsics;
use amb_screw::Twist;
use glam::DAffine3;

use crate::BoxModelError;
use crate::direct::{DirectConfig, minimise};
use crate::fitness::{Fitness, FrameFeatures, Roi, Scores};
use image::RgbImage;

/// A box state `b = (E, θ)` (eq. 6.1).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxState {
    /// E, the root face's pose in the camera frame (m).
    pub camera_from_box: DAffine3,
    /// θ, the hinge angles (rad), one per hinge of the model.
    pub angles: Vec<f64>,
}

/// Which parameters a tracking step searches.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// All six of `α` and the changes of the listed hinges (6 + L
    /// parameters in the thesis, with every hinge listed).
    Free {
        /// Indices of the hinges whose angles may change.
        hinges: Vec<usize>,
    },
    /// Sliding and turning in the box's plane, plus one hinge (6.4.4.4).
    Planar {
        /// The hinge being bent.
        hinge: usize,
    },
}

/// Parameters of [`BoxTracker`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// Half-width of the search box in translation (m). The thesis bounds
    /// the search but states no figure; the robot moves boxes slowly.
    pub translation_m: f64,
    /// Half-width of the search box in rotation (rad).
    pub rotation_rad: f64,
    /// Half-width of the search box of each hinge-angle change (rad).
    pub hinge_rad: f64,
    /// DIRECT-L evaluations of the first pass.
    pub evaluations: usize,
    /// Evaluations of the local refinement after DIRECT-L (0 skips it): a
    /// compass search from DIRECT-L's best.
    pub refine_evaluations: usize,
    /// The compass search's first steps, as a fraction of the search box's
    /// half-widths.
    pub refine_fraction: f64,
    /// The compass search stops when its steps have shrunk to this fraction
    /// of their start.
    pub refine_tolerance: f64,
    /// Gauss–Newton iterations of the least-squares edge refinement after
    /// the search (0 skips it; beyond the thesis).
    pub edge_iterations: usize,
    /// Tukey's c for the edge refinement's residuals (pixels).
    pub edge_tukey_px: f64,
    /// The edge refinement's answer is kept if its boxfit is at most this
    /// much below the search's best (the fitness is flat at its maximum).
    pub edge_fit_slack: f64,
    /// DIRECT-L's settings.
    pub direct: DirectConfig,
    /// A best boxfit below this marks the track lost.
    pub lost_below: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            translation_m: 0.01,
            rotation_rad: 3f64.to_radians(),
            hinge_rad: 6f64.to_radians(),
            evaluations: 300,
            refine_evaluations: 200,
            refine_fraction: 0.2,
            refine_tolerance: 0.01,
            edge_iterations: 8,
            edge_tukey_px: 4.0,
            edge_fit_slack: 0.02,
            direct: DirectConfig::default(),
            lost_below: 0.35,
        }
    }
}

impl TrackerConfig {
    fn validate(&self) -> Result<(), BoxModelError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(BoxModelError::InvalidTrackerConfig {
                field,
                value,
                reason,
            })
        };
        for (field, v) in [
            ("translation_m", self.translation_m),
            ("rotation_rad", self.rotation_rad),
            ("hinge_rad", self.hinge_rad),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be finite and > 0");
            }
        }
        if !(self.refine_fraction > 0.0 && self.refine_fraction < 1.0) {
            return bad("refine_fraction", self.refine_fraction, "must be in (0, 1)");
        }
        if !(self.refine_tolerance > 0.0 && self.refine_tolerance < 1.0) {
            return bad(
                "refine_tolerance",
                self.refine_tolerance,
                "must be in (0, 1)",
            );
        }
        if !(self.edge_tukey_px.is_finite() && self.edge_tukey_px > 0.0) {
            return bad(
                "edge_tukey_px",
                self.edge_tukey_px,
                "must be finite and > 0",
            );
        }
        if !(self.edge_fit_slack.is_finite() && self.edge_fit_slack >= 0.0) {
            return bad(
                "edge_fit_slack",
                self.edge_fit_slack,
                "must be finite and ≥ 0",
            );
        }
        if self.evaluations == 0 {
            return bad("evaluations", 0.0, "must be ≥ 1");
        }
        if !(self.lost_below.is_finite()) {
            return bad("lost_below", self.lost_below, "must be finite");
        }
        Ok(())
    }
}

/// One tracking step's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackStep {
    /// The new state.
    pub state: BoxState,
    /// Its scores.
    pub scores: Scores,
    /// Fitness evaluations made.
    pub evaluations: usize,
    /// The best boxfit was below [`TrackerConfig::lost_below`].
    pub lost: bool,
}

/// Tracks one box from frame to frame (see the module docs).
#[derive(Debug, Clone)]
pub struct BoxTracker<'a> {
    fitness: Fitness<'a>,
    intrinsics: Intrinsics,
    state: BoxState,
    config: TrackerConfig,
}

impl<'a> BoxTracker<'a> {
    /// A tracker starting at `initial`.
    ///
    /// # Errors
    /// [`BoxModelError::InvalidTrackerConfig`];
    /// [`BoxModelError::HingeAngleCount`] if `initial` has the wrong number
    /// of angles; [`BoxModelError::NonFinitePose`].
    pub fn new(
        fitness: Fitness<'a>,
        intrinsics: Intrinsics,
        initial: BoxState,
        config: TrackerConfig,
    ) -> Result<Self, BoxModelError> {
        config.validate()?;
        check_state(&fitness, &initial)?;
        Ok(Self {
            fitness,
            intrinsics,
            state: initial,
            config,
        })
    }

    /// The current state.
    pub fn state(&self) -> &BoxState {
        &self.state
    }

    /// Replaces the current state (e.g. after re-initialising).
    ///
    /// # Errors
    /// As [`BoxTracker::new`].
    pub fn reset(&mut self, state: BoxState) -> Result<(), BoxModelError> {
        check_state(&self.fitness, &state)?;
        self.state = state;
        Ok(())
    }

    /// The fitness the tracker maximises.
    pub fn fitness(&self) -> &Fitness<'a> {
        &self.fitness
    }

    /// Where the box can be seen in the next frame: the bounding box of the
    /// current state's projected edge points, widened by what the search
    /// box can move them plus the fitness's reach (search distance,
    /// exterior samples) and 4 px for Canny's blur, at the nearest edge
    /// point's depth (pixels, not clipped to the image).
    pub fn roi(&self) -> Roi {
        let k = &self.intrinsics;
        let full = Roi {
            x: 0,
            y: 0,
            width: k.width,
            height: k.height,
        };
        let model = self.fitness.model();
        let Ok(motions) = model.face_motions(&self.state.angles) else {
            return full;
        };
        let (mut lo, mut hi) = (
            glam::DVec2::splat(f64::INFINITY),
            glam::DVec2::splat(f64::NEG_INFINITY),
        );
        let mut z_min = f64::INFINITY;
        let mut reach: f64 = 0.0;
        for (i, p) in model.edge_points().iter().enumerate() {
            let Some(face) = model.face_of(i) else {
                continue;
            };
            let q = self
                .state
                .camera_from_box
                .transform_point3(motions[face].transform_point3(p.extend(0.0)));
            reach = reach.max(p.length());
            let Some(px) = crate::fitness::project(k, q) else {
                return full; // behind the camera: anything goes
            };
            lo = lo.min(px);
            hi = hi.max(px);
            z_min = z_min.min(q.z);
        }
        if !(z_min.is_finite() && lo.is_finite() && hi.is_finite()) {
            return full;
        }
        let c = &self.config;
        let f = self.fitness.config();
        let metres = c.translation_m
            + reach * (c.rotation_rad + c.hinge_rad)
            + f.search_m
            + f.exterior_offset_m;
        let pad = k.fx.max(k.fy) as f64 * metres / z_min + 4.0;
        let x0 = (lo.x - pad).floor().max(0.0);
        let y0 = (lo.y - pad).floor().max(0.0);
        let x1 = (hi.x + pad).ceil().clamp(0.0, k.width as f64);
        let y1 = (hi.y + pad).ceil().clamp(0.0, k.height as f64);
        Roi {
            x: x0.min(k.width as f64) as u32,
            y: y0.min(k.height as f64) as u32,
            width: (x1 - x0).max(0.0) as u32,
            height: (y1 - y0).max(0.0) as u32,
        }
    }

    /// The features of `image` in [`BoxTracker::roi`]: what
    /// [`BoxTracker::track`] needs, at a fraction of the cost of the whole
    /// image.
    ///
    /// # Errors
    /// As [`FrameFeatures::in_region`].
    pub fn features(&self, image: &RgbImage) -> Result<FrameFeatures, BoxModelError> {
        FrameFeatures::in_region(image, self.fitness.config(), Some(self.roi()))
    }

    /// One step of eq. 6.10 on `frame`.
    ///
    /// # Errors
    /// [`BoxModelError::NoSuchHinge`] for a hinge the model does
    /// not have; the errors of [`Fitness::scores`] (a frame of the wrong
    /// size).
    pub fn track(
        &mut self,
        frame: &FrameFeatures,
        motion: &Motion,
    ) -> Result<TrackStep, BoxModelError> {
        let hinges = match motion {
            Motion::Free { hinges } => hinges.clone(),
            Motion::Planar { hinge } => vec![*hinge],
        };
        let count = self.state.angles.len();
        if let Some(&h) = hinges.iter().find(|&&h| h >= count) {
            return Err(BoxModelError::NoSuchHinge {
                index: h,
                hinges: count,
            });
        }
        // Parameter layout: the free se(3) coordinates, then the hinges.
        let axes: Vec<usize> = match motion {
            Motion::Free { .. } => (0..6).collect(),
            Motion::Planar { .. } => vec![0, 1, 5],
        };
        let c = &self.config;
        let half: Vec<f64> = axes
            .iter()
            .map(|&a| {
                if a < 3 {
                    c.translation_m
                } else {
                    c.rotation_rad
                }
            })
            .chain(hinges.iter().map(|_| c.hinge_rad))
            .collect();
        // Fails early (frame size, bins) rather than inside the search.
        self.fitness.scores(
            frame,
            &self.intrinsics,
            &self.state.camera_from_box,
            &self.state.angles,
        )?;
        let start = self.state.clone();
        let apply = |x: &[f64]| -> Option<BoxState> {
            let mut a = [0.0; 6];
            for (&axis, v) in axes.iter().zip(x) {
                a[axis] = *v;
            }
            // G₁..G₃ translate, G₄..G₆ rotate (eq. 6.13); Twist is
            // rotation first.
            let m = Twist::from_array([a[3], a[4], a[5], a[0], a[1], a[2]])
                .exp()
                .ok()?;
            let mut angles = start.angles.clone();
            for (&h, v) in hinges.iter().zip(&x[axes.len()..]) {
                angles[h] += v;
            }
            Some(BoxState {
                camera_from_box: start.camera_from_box * m.to_affine(),
                angles,
            })
        };
        let fitness = &self.fitness;
        let k = &self.intrinsics;
        let cost = |x: &[f64]| -> f64 {
            apply(x)
                .and_then(|s| fitness.boxfit(frame, k, &s.camera_from_box, &s.angles).ok())
                .map_or(f64::NAN, |f| -f)
        };
        let lower: Vec<f64> = half.iter().map(|h| -h).collect();
        let first = minimise(cost, &lower, &half, c.evaluations, &c.direct)?;
        let mut best = (first.f_best, first.x_best.clone());
        let mut evaluations = first.evaluations;
        if c.refine_evaluations > 0 {
            let steps: Vec<f64> = half.iter().map(|h| c.refine_fraction * h).collect();
            let (f, x, used) = compass_search(
                cost,
                best.1.clone(),
                best.0,
                steps,
                c.refine_tolerance,
                c.refine_evaluations,
            );
            evaluations += used;
            best = (f, x);
        }
        if c.edge_iterations > 0 {
            let (x, used) = self.refine_edges(frame, &apply, best.1.clone(), &half)?;
            evaluations += used;
            let f = cost(&x);
            if f <= best.0 + c.edge_fit_slack {
                best = (f, x);
            }
        }
        let state = apply(&best.1).ok_or(BoxModelError::NonFinitePose)?;
        let scores = self.fitness.scores(
            frame,
            &self.intrinsics,
            &state.camera_from_box,
            &state.angles,
        )?;
        self.state = state.clone();
        Ok(TrackStep {
            lost: scores.boxfit < self.config.lost_below,
            state,
            scores,
            evaluations,
        })
    }
}

impl BoxTracker<'_> {
    /// Beyond the thesis: Gauss–Newton on the edge points' signed distances
    /// to their edgels along the projected normals
    /// ([`Fitness::edge_matches`]), with Tukey weights (c =
    /// [`TrackerConfig::edge_tukey_px`]) and a numeric Jacobian, from `x`
    /// (the search's parameters). Directional chamfer matching scores a
    /// 1-pixel misalignment only `1/Dᵢ` (about 4%) lower, so its maximum is
    /// flat; least squares on the same correspondences places the edges to
    /// a fraction of a pixel. Returns the parameters (kept inside twice the
    /// search box) and the number of state evaluations.
    fn refine_edges(
        &self,
        frame: &FrameFeatures,
        apply: &dyn Fn(&[f64]) -> Option<BoxState>,
        mut x: Vec<f64>,
        half: &[f64],
    ) -> Result<(Vec<f64>, usize), BoxModelError> {
        let c = &self.config;
        let k = &self.intrinsics;
        let n = x.len();
        let mut used = 0;
        for _ in 0..c.edge_iterations {
            let Some(state) = apply(&x) else { break };
            let matches =
                self.fitness
                    .edge_matches(frame, k, &state.camera_from_box, &state.angles, 0.8)?;
            used += 1;
            if matches.len() < 3 * n {
                break;
            }
            let base =
                self.fitness
                    .project_edge_points(k, &state.camera_from_box, &state.angles)?;
            // Columns of the Jacobian: how each projection moves per unit
            // of each parameter.
            let mut shifted = Vec::with_capacity(n);
            for j in 0..n {
                let h =
                    1e-4 * half[j].max(1e-9) / half.iter().cloned().fold(0.0, f64::max).max(1e-9);
                let h = h.max(1e-7);
                let mut y = x.clone();
                y[j] += h;
                let Some(s) = apply(&y) else {
                    return Ok((x, used));
                };
                shifted.push((
                    h,
                    self.fitness
                        .project_edge_points(k, &s.camera_from_box, &s.angles)?,
                ));
                used += 1;
            }
            let mut jtj = nalgebra::DMatrix::<f64>::zeros(n, n);
            let mut jtr = nalgebra::DVector::<f64>::zeros(n);
            for m in &matches {
                let Some(at) = base[m.point] else { continue };
                let r = m.signed_px;
                let t = r / c.edge_tukey_px;
                if t.abs() >= 1.0 {
                    continue;
                }
                let w = (1.0 - t * t).powi(2);
                // d = (edgel − v'(x))·n̂'  ⇒  ∂d/∂xⱼ = −(∂v'/∂xⱼ)·n̂'.
                let mut row = vec![0.0; n];
                for (j, (h, proj)) in shifted.iter().enumerate() {
                    if let Some(p) = proj[m.point] {
                        row[j] = -(p - at).dot(m.dir) / h;
                    }
                }
                for a in 0..n {
                    jtr[a] += w * row[a] * r;
                    for b in 0..n {
                        jtj[(a, b)] += w * row[a] * row[b];
                    }
                }
            }
            // Levenberg–Marquardt damping keeps poorly observed directions
            // (a hinge seen edge-on) where the search put them.
            for a in 0..n {
                jtj[(a, a)] *= 1.0 + 1e-3;
                jtj[(a, a)] += 1e-9;
            }
            let Some(delta) = jtj.cholesky().map(|ch| ch.solve(&(-jtr))) else {
                break;
            };
            let mut small = true;
            for j in 0..n {
                let step = delta[j];
                if !step.is_finite() {
                    return Ok((x, used));
                }
                x[j] = (x[j] + step).clamp(-2.0 * half[j], 2.0 * half[j]);
                if step.abs() > 1e-4 * half[j] {
                    small = false;
                }
            }
            if small {
                break;
            }
        }
        Ok((x, used))
    }
}

/// Compass (pattern) search from `x` with value `fx`: tries ±step along
/// each coordinate, moves to the first improvement, halves every step when
/// none improves, and stops when every step is below `tolerance` times its
/// start or after `budget` evaluations. Returns the best value, point and
/// evaluations used. (Kolda, Lewis & Torczon 2003; derivative-free, as the
/// fitness is only piecewise smooth.)
fn compass_search(
    mut f: impl FnMut(&[f64]) -> f64,
    mut x: Vec<f64>,
    mut fx: f64,
    mut steps: Vec<f64>,
    tolerance: f64,
    budget: usize,
) -> (f64, Vec<f64>, usize) {
    let start = steps.clone();
    let mut used = 0;
    'search: while used < budget {
        let mut improved = false;
        for i in 0..x.len() {
            for sign in [1.0, -1.0] {
                if used >= budget {
                    break 'search;
                }
                let mut y = x.clone();
                y[i] += sign * steps[i];
                let fy = f(&y);
                used += 1;
                if fy < fx {
                    (x, fx) = (y, fy);
                    improved = true;
                    break;
                }
            }
        }
        if !improved {
            for s in &mut steps {
                *s *= 0.5;
            }
            if steps.iter().zip(&start).all(|(s, s0)| *s < tolerance * s0) {
                break;
            }
        }
    }
    (fx, x, used)
}

fn check_state(fitness: &Fitness<'_>, state: &BoxState) -> Result<(), BoxModelError> {
    let expected = fitness.model().hinges().len();
    if state.angles.len() != expected {
        return Err(BoxModelError::HingeAngleCount {
            expected,
            got: state.angles.len(),
        });
    }
    if !(state.camera_from_box.matrix3.is_finite() && state.camera_from_box.translation.is_finite())
    {
        return Err(BoxModelError::NonFinitePose);
    }
    if let Some((index, &value)) = state
        .angles
        .iter()
        .enumerate()
        .find(|(_, a)| !a.is_finite())
    {
        return Err(BoxModelError::NonFiniteAngle { index, value });
    }
    Ok(())
}
