//! ICP of a surfel model against an organised cloud with projective
//! association (thesis 4.2.3.1): point-to-plane, eq. 4.9, linearised as in
//! Low (2004, "Linear Least-Squares Optimization for Point-to-Plane ICP
//! Surface Registration", Tech. Rep. TR04-004, UNC Chapel Hill), and
//! point-to-point, eq. 5.2, on the same association.
//!
//! One iteration of [`align`], as in the thesis:
//! 1. place the model in the camera with the current `camera_from_model`
//!    and match surfels to points by projective association
//!    ([`amb_surfel::Associator`], the method of [`amb_surfel::associate`]);
//! 2. reject pairs farther apart than [`IcpConfig::max_distance`] or whose
//!    normals differ by more than [`IcpConfig::max_normal_angle`];
//! 3. weight each pair with the robust [`Kernel`] (one step of iteratively
//!    reweighted least squares);
//! 4. with the rotation linearised (`R ≈ I + [ω]×`), accumulate the 6x6
//!    normal equations `JᵀWJ x = −JᵀWr` (in `f64` row by row; in the
//!    photometric refinement phase below, in `f32` blocks of 64 rows added
//!    to `f64` totals) and solve them once (Cholesky);
//! 5. apply the step on the left of `camera_from_model` and stop when it is
//!    below the pose thresholds or shorter than
//!    [`IcpConfig::insignificant_step`] standard deviations of the
//!    estimate, or after [`IcpConfig::max_iterations`].
//!
//! Beyond the thesis, for speed: while the steps are large the iterations
//! use every [`IcpConfig::coarse_stride`]-th surfel (coarse-to-fine);
//! convergence is only declared on the full model. A pair whose surfel
//! lies well behind its point (more than 1 cm, or three times the last
//! residual RMS if that is more) is dropped as occluded, in the coarse
//! phase from its second iteration and in the others once a step has come
//! within 2 standard deviations: wherever the visible surfels leave a
//! pixel free (many at the coarse phase's quarter density, some at any
//! new pose) hidden surfels that face the camera, such as a finger behind
//! a finger in a fused hand, win the z-buffer. The association projects
//! only the surfels that can face the camera
//! ([`amb_surfel::FacingSet`], an exact back-face cull kept while the
//! camera moves less than 10 cm in the model frame and the model is
//! unchanged) and takes its matches in pixel order, so that the frame's
//! arrays are read in memory order. Keep an [`Aligner`] to reuse the
//! buffers and the cull between calls. On this machine a 19k-surfel hand
//! model converges against a 640x480 frame in 0.45 ms, 5 iterations
//! (docs/BENCHMARKS.md, 2026-12-25).
//!
//! Before each solve, the 6x6 `JᵀWJ`, taken about the matched points'
//! centroid and with its rotation block scaled by the points' RMS spread
//! (so that both blocks are in metres² per pair), is checked for
//! degeneracy: a smallest-to-largest eigenvalue ratio below
//! [`IcpConfig::degeneracy_ratio`] means some motion is not observable
//! (a plane slides in 3 directions, a cylinder along and about its axis) and
//! the run stops with [`Status::Degenerate`] instead of returning an
//! arbitrary pose. With the photometric term the colours count too: a
//! textured plane is not degenerate.
//!
//! # Photometric term
//!
//! Beyond the thesis (whose ICP uses depth alone), each point-to-plane
//! pair also contributes a brightness residual when
//! [`IcpConfig::photometric_weight`] is positive, as in the RGB-D
//! odometry of Steinbrücker et al. (2011, "Real-time visual odometry from
//! dense RGB-D images", ICCV workshops, doi:10.1109/ICCVW.2011.6130321) and
//! ElasticFusion's joint ICP + RGB tracking (Whelan et al. 2016,
//! doi:10.1177/0278364916669237), but against the model's colours:
//!
//! `r_c = I(π(p)) − ĉ`, with Jacobian `∇I · ∂π/∂p · [−[p]× | I]`,
//!
//! where `p` is the placed surfel, `π` the pinhole projection, `I` the
//! frame's grey level (BT.601 luma of its colour, 0–255) interpolated
//! bilinearly at the surfel's sub-pixel projection, with its gradient the
//! four corners' central differences interpolated alike (a per-pixel
//! linearisation from the nearest pixel cycles, and left the rotation
//! spread on the simulated hand a quarter higher; the bilinear
//! interpolant's own derivative jumps at pixel centres, where a still hand
//! seen by a model made at the same pose sits), and `ĉ` the surfel's grey
//! level *relit* for this frame: a surfel's colour was taken in one view
//! (the most head-on, 4.2.3.2) under the shading of that view, and the
//! hand has turned since. With
//! ambient-plus-Lambert light fixed relative to the camera,
//! `ĉ = gain · c · S(n̂ · m) / S(n̂_then · m)`, `S(x) = 1 + max(0, x)`,
//! where `n̂` is the surfel's normal in the camera now and `n̂_then` its
//! normal in the camera that took its colour
//! ([`SurfelModel::colour_views`]); `gain` (exposure) and `m` (the light's
//! direction times its strength relative to the ambient) are fitted to
//! the pairs every iteration by Gauss–Newton with Huber weights, from the
//! last frame's fit. Brightness constancy against the model's raw colours
//! does not hold for a turning hand: on the simulated hand their residual
//! is about 9 grey levels against 4.5 relit.
//!
//! Each brightness residual is weighted by `w · σ_d² / σ_c²` (with its
//! Huber weight at 1.345 σ_c), where σ_d is the point-to-plane residuals'
//! RMS and σ_c the brightness residuals' robust scale (1.4826 × median
//! magnitude), both from this iteration's pairs: with `w = 1` the two
//! terms are weighed by their measured variances (maximum likelihood), and
//! a colour term that does not fit (misaligned, or a model whose colours
//! are wrong) weighs little by itself. The term joins in a last,
//! refinement phase, once depth alone has come within 4 standard
//! deviations (a tenth of a pixel on the bench's hand), so the
//! convergence basin stays that of depth. In that
//! phase the point-to-plane pairs also take the frame's points and normals
//! interpolated bilinearly at each surfel's sub-pixel projection instead
//! of its pixel's (a continuous residual: the matched pixel's point jumps
//! from pixel to pixel, and the iterates cycle). Its steps move a surfel's
//! projection by well under a pixel, so after its first iteration the
//! phase keeps that iteration's matches (which surfels are visible, and
//! where) instead of associating again, and the lighting fit, carried
//! from the last iteration, takes its step from the same evaluation of
//! the residuals that the pose's rows use (the lighting one iteration
//! behind the pose). [`IcpResult::information`] includes the term, in
//! the point-to-plane units.
//!
//! On the simulated hand (docs/BENCHMARKS.md, measured 2026-12-22 after
//! the simulator's smooth shading) the refinement phase lowers the
//! rotation spread of repeated measurements of a still hand by about a
//! third (0.034–0.036° against 0.044–0.052° per axis, mean of three
//! noise seeds), and tracks a 180° turn without losing a frame, but about
//! doubles the time of an alignment (0.88 against 0.45 ms on the
//! 19k-surfel model, 2026-12-25), so it is off by default. Measuring against a
//! complete model with frames eroded by one pixel instead of two
//! (`amb_surfel::CloudConfig::erosion_radius`, whose docs say when) and
//! weight 0.5, the spread is 0.026–0.027° per axis and the error after a
//! 3° / 8 mm motion 0.047° (RMS over 30 noise seeds, model made from one
//! frame; 0.052° for the model built by a 180° turn), at 0.89 ms an
//! alignment on the 19k-surfel model (2026-12-25). Heavier weights lower the
//! still-hand spread further but grow the error after motion (the mean
//! error over the seeds, the bias, grows with them).

use amb_surfel::{Associator, FacingSet, Match, NO_VIEW, OrganisedCloud, SurfelModel};
use glam::{Affine3A, Quat, Vec2, Vec3, Vec4};
use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector6};

use crate::IcpError;

/// The error metric minimised on each iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Metric {
    /// Point-to-plane, eq. 4.9: `Σ η(i) ((𝐯(𝔰ᵢ) − 𝐯(𝔭ₘ₍ᵢ₎)) · n̂(𝔭ₘ₍ᵢ₎))²`,
    /// one residual (metres) per pair, along the point's normal.
    #[default]
    PointToPlane,
    /// Point-to-point, eq. 5.2: `Σ ‖T 𝐯(𝔭ᵢ) − 𝐯(𝔮ₘₐₜ꜀ₕ₍ᵢ₎)‖²`, three
    /// residuals (metres) per pair, with the matches of the projective
    /// association refined to the nearest point in a small pixel window
    /// ([`IcpConfig::point_search_radius`]).
    ///
    /// Its accuracy is limited by the sample spacing: matching samples to
    /// samples, it prefers poses where the two pixel lattices line up, and
    /// a large plane can lock it in place. In the crate's tests (spheres,
    /// ~3 mm pixel spacing, noise-free) it ends within about 0.3° and 1 mm,
    /// where point-to-plane ends within 0.01° and 0.02 mm. Prefer
    /// point-to-plane unless the thesis's 5.1.5 behaviour is wanted.
    PointToPoint,
}

/// Robust kernel applied by iteratively reweighted least squares: each
/// iteration weights a pair by `w(|r|)`, computed from its residual `r`
/// (metres; the length of the residual vector for
/// [`Metric::PointToPoint`]) at the current pose, and solves the weighted
/// normal equations.
///
/// A kernel assumes the initial guess is close: a pair whose residual is
/// large only because the guess is far off is down-weighted (Huber) or
/// ignored (Tukey) like an outlier. Use [`Kernel::None`] from far away.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Kernel {
    /// Plain least squares, `w = 1`.
    #[default]
    None,
    /// Huber: `w = 1` for `|r| ≤ delta`, `delta / |r|` beyond
    /// (quadratic near zero, linear in the tails).
    Huber {
        /// Threshold δ between the quadratic and linear parts, metres.
        delta: f32,
    },
    /// Tukey's biweight: `w = (1 − (r/c)²)²` for `|r| < c`, 0 beyond
    /// (pairs beyond `c` are ignored).
    Tukey {
        /// Cut-off c, metres.
        c: f32,
    },
}

impl Kernel {
    /// IRLS weight of a residual of magnitude `r` (metres), in `[0, 1]`.
    ///
    /// ```
    /// use amb_icp::Kernel;
    /// assert_eq!(Kernel::None.weight(1.0), 1.0);
    /// assert_eq!(Kernel::Huber { delta: 0.01 }.weight(0.02), 0.5);
    /// assert_eq!(Kernel::Tukey { c: 0.01 }.weight(0.02), 0.0);
    /// ```
    #[inline]
    pub fn weight(&self, r: f32) -> f32 {
        let r = r.abs();
        match *self {
            Kernel::None => 1.0,
            Kernel::Huber { delta } => {
                if r <= delta {
                    1.0
                } else {
                    delta / r
                }
            }
            Kernel::Tukey { c } => {
                if r < c {
                    let u = r / c;
                    (1.0 - u * u) * (1.0 - u * u)
                } else {
                    0.0
                }
            }
        }
    }
}

/// Parameters of [`align`].
///
/// The thesis (4.2.3.1) gives the method but not its parameters; the
/// defaults are this crate's choice for a hand-sized object 0.5–2 m from a
/// Kinect-like camera, moving little between frames.
///
/// ```
/// use amb_icp::{IcpConfig, Kernel, Metric};
/// let c = IcpConfig::default();
/// assert_eq!(c.metric, Metric::PointToPlane);
/// assert_eq!(c.max_iterations, 30);
/// assert_eq!(c.max_distance, 0.05);
/// assert_eq!(c.max_normal_angle, 45.0);
/// assert_eq!(c.kernel, Kernel::None);
/// assert_eq!(c.min_correspondences, 30);
/// assert_eq!(c.rotation_tolerance, 0.01);
/// assert_eq!(c.translation_tolerance, 1e-5);
/// assert_eq!(c.degeneracy_ratio, 1e-4);
/// assert_eq!(c.point_search_radius, 3);
/// assert_eq!(c.insignificant_step, 0.5);
/// assert_eq!(c.coarse_stride, 4);
/// assert_eq!(c.photometric_weight, 0.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IcpConfig {
    /// Error metric: point-to-plane (eq. 4.9) or point-to-point (eq. 5.2).
    pub metric: Metric,
    /// Most iterations (associate + solve) per call, the runtime bound.
    /// Default 30.
    pub max_iterations: u32,
    /// Pair rejection distance `d_reject`, metres: pairs whose surfel and
    /// point are farther apart are dropped. Default 0.05 m.
    pub max_distance: f32,
    /// Pair rejection angle `θ_reject`, degrees: pairs whose surfel normal
    /// (placed in the camera) and point normal differ by more are dropped.
    /// Default 45°.
    pub max_normal_angle: f32,
    /// Robust kernel (IRLS). Default [`Kernel::None`].
    pub kernel: Kernel,
    /// Fewest pairs (with non-zero weight) needed to solve, `N_min`; fewer
    /// gives [`Status::TooFewCorrespondences`]. At least 6. Default 30.
    pub min_correspondences: usize,
    /// Convergence threshold on the rotation of one step, `ε_ω`, degrees.
    /// Default 0.01°.
    ///
    /// With projective association, the matches change with the pose, so
    /// near the optimum the iterates do not settle on a point but cycle
    /// among a few poses whose spread is set by the sample spacing and the
    /// sensor noise: on a hand at 0.7 m with Kinect noise, steps of about
    /// 0.002–0.007° and 1–3 µm forever (`icp_bench`). Tolerances below that
    /// floor never trigger and every run ends at the iteration cap; the
    /// defaults sit just above it, where further iterations no longer
    /// improve the estimate.
    pub rotation_tolerance: f32,
    /// Convergence threshold on the translation of one step (of the
    /// matched points' centroid), `ε_t`, metres. Default 1e-5 m (10 µm).
    pub translation_tolerance: f32,
    /// Degeneracy threshold `ρ_min` on `λ_min / λ_max` of the normalised
    /// 6x6 `JᵀWJ` (see the module docs), dimensionless. Default 1e-4:
    /// noise-free planes and cylinders give < 1e-7, an object with a few
    /// spheres in front of a large plane about 2e-3. Sensor noise on the
    /// normals raises `λ_min` of a degenerate scene roughly by the normals'
    /// angular variance (rad²), so raise it for noisy data.
    pub degeneracy_ratio: f64,
    /// For [`Metric::PointToPoint`] only: half size `r_nn` of the pixel
    /// window, around the projective match, searched for the point nearest
    /// to the surfel in 3D (the closest point of eq. 5.2), pixels; 0 keeps
    /// the projective match. Pairs whose nearest point is on the window's
    /// outer ring or on the boundary of the cloud are rejected. Default
    /// 3 px. Point-to-plane ignores it.
    pub point_search_radius: u32,
    /// Second convergence test, dimensionless: the run has also converged
    /// when a step is shorter than this many standard deviations of the
    /// estimate (the Mahalanobis length `√(xᵀHx) / σ` of the step `x`,
    /// with `H = JᵀWJ` and σ the residual RMS). Near the optimum the
    /// iterates cycle among poses that the data cannot tell apart; this
    /// stops there even when the cycle is wider than the pose tolerances
    /// (it is, close to the camera: at 0.6 m the hand's cycle exceeds
    /// 0.01°, in steps of 0.2–0.4 standard deviations). 0 disables the
    /// test. Default 0.5: stopping there adds at most half a standard
    /// deviation to the error.
    pub insignificant_step: f64,
    /// Coarse-to-fine: while the steps are large, iterate on every
    /// `coarse_stride`-th surfel only (when that leaves at least 1000),
    /// then on all of them; convergence is decided on the full model, so
    /// the result's accuracy is the full model's. 1 disables. Default 4:
    /// on a 19k-surfel hand model, the early iterations cost a quarter.
    pub coarse_stride: usize,
    /// Weight of the photometric term (beyond the thesis), dimensionless;
    /// 0 turns it off (depth only). See the [module
    /// docs](crate::icp#photometric-term). With 1 each pair's brightness residual is
    /// weighted against its point-to-plane residual by the ratio of their
    /// variances (both estimated from the pairs each iteration), the
    /// maximum-likelihood weighting; larger trusts colour more. Used by
    /// [`Metric::PointToPlane`] only, once depth alone has nearly
    /// converged, together with interpolated point-to-plane pairs (see the
    /// module docs). Default 0 (off): on the simulated hand, 1 lowers the
    /// spread of repeated measurements by about a third and costs about
    /// twice the time per alignment of a 19k-surfel model (0.88
    /// against 0.45 ms, docs/BENCHMARKS.md);
    /// above 1 the spread falls further but the error after a motion grows
    /// (module docs).
    pub photometric_weight: f32,
}

impl Default for IcpConfig {
    fn default() -> Self {
        Self {
            metric: Metric::PointToPlane,
            max_iterations: 30,
            max_distance: 0.05,
            max_normal_angle: 45.0,
            kernel: Kernel::None,
            min_correspondences: 30,
            rotation_tolerance: 0.01,
            translation_tolerance: 1e-5,
            degeneracy_ratio: 1e-4,
            point_search_radius: 3,
            insignificant_step: 0.5,
            coarse_stride: 4,
            photometric_weight: 0.0,
        }
    }
}

fn invalid(parameter: &'static str, value: f64, reason: &'static str) -> IcpError {
    IcpError::InvalidConfig {
        parameter,
        value,
        reason,
    }
}

impl IcpConfig {
    /// Checks that every field is in its allowed range.
    ///
    /// # Errors
    /// [`IcpError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), IcpError> {
        if self.max_iterations == 0 {
            return Err(invalid("max_iterations", 0.0, "must be at least 1"));
        }
        if !(self.max_distance > 0.0) {
            let v = f64::from(self.max_distance);
            return Err(invalid("max_distance", v, "must be positive (metres)"));
        }
        if !(self.max_normal_angle > 0.0 && self.max_normal_angle <= 180.0) {
            let v = f64::from(self.max_normal_angle);
            return Err(invalid(
                "max_normal_angle",
                v,
                "must be in (0, 180] degrees",
            ));
        }
        if self.min_correspondences < 6 {
            let v = self.min_correspondences as f64;
            return Err(invalid("min_correspondences", v, "must be at least 6"));
        }
        if !(self.rotation_tolerance >= 0.0) || !self.rotation_tolerance.is_finite() {
            let v = f64::from(self.rotation_tolerance);
            return Err(invalid(
                "rotation_tolerance",
                v,
                "must be finite, >= 0 (degrees)",
            ));
        }
        if !(self.translation_tolerance >= 0.0) || !self.translation_tolerance.is_finite() {
            let v = f64::from(self.translation_tolerance);
            return Err(invalid(
                "translation_tolerance",
                v,
                "must be finite, >= 0 (metres)",
            ));
        }
        if !(self.photometric_weight >= 0.0 && self.photometric_weight.is_finite()) {
            let v = f64::from(self.photometric_weight);
            return Err(invalid(
                "photometric_weight",
                v,
                "must be finite, >= 0 (0 turns colour off)",
            ));
        }
        if self.coarse_stride == 0 {
            return Err(invalid("coarse_stride", 0.0, "must be at least 1"));
        }
        if !(self.insignificant_step >= 0.0 && self.insignificant_step.is_finite()) {
            return Err(invalid(
                "insignificant_step",
                self.insignificant_step,
                "must be finite, >= 0 (standard deviations)",
            ));
        }
        if !(self.degeneracy_ratio >= 0.0 && self.degeneracy_ratio < 1.0) {
            return Err(invalid(
                "degeneracy_ratio",
                self.degeneracy_ratio,
                "must be in [0, 1)",
            ));
        }
        match self.kernel {
            Kernel::None => {}
            Kernel::Huber { delta } if !(delta > 0.0) || !delta.is_finite() => {
                let v = f64::from(delta);
                return Err(invalid(
                    "kernel.delta",
                    v,
                    "must be finite and positive (metres)",
                ));
            }
            Kernel::Tukey { c } if !(c > 0.0) || !c.is_finite() => {
                let v = f64::from(c);
                return Err(invalid(
                    "kernel.c",
                    v,
                    "must be finite and positive (metres)",
                ));
            }
            _ => {}
        }
        Ok(())
    }
}

/// How a run of [`align`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// A step fell below both pose-change thresholds, or below
    /// [`IcpConfig::insignificant_step`] standard deviations.
    Converged,
    /// [`IcpConfig::max_iterations`] ran out first; the pose is the last
    /// iterate.
    MaxIterations,
    /// The geometry does not constrain all six degrees of freedom
    /// (eigenvalue ratio below [`IcpConfig::degeneracy_ratio`]); the pose
    /// is the initial guess.
    Degenerate,
    /// Fewer than [`IcpConfig::min_correspondences`] pairs survived
    /// association and rejection; the pose is the initial guess.
    TooFewCorrespondences,
}

/// Result of [`align`], with the diagnostics a caller needs to decide
/// whether to trust it.
#[derive(Clone, Debug, PartialEq)]
pub struct IcpResult {
    /// The estimated pose of the model in the camera (maps model-frame
    /// points to the camera frame). The initial guess unless the status is
    /// [`Status::Converged`] or [`Status::MaxIterations`].
    pub camera_from_model: Affine3A,
    /// How the run ended.
    pub status: Status,
    /// Iterations (association + solve attempts) used, at most
    /// [`IcpConfig::max_iterations`].
    pub iterations: u32,
    /// Pairs with non-zero weight at the returned pose. (For a
    /// [`Status::Converged`] run, this and the fields below are evaluated
    /// at the last iterate before the final step, which is smaller than the
    /// convergence tolerances; this saves one association.)
    pub inliers: usize,
    /// Root-mean-square unweighted residual of those pairs at the returned
    /// pose, metres (point-to-plane distance, or point-to-point distance).
    pub rms_residual: f32,
    /// Information matrix `JᵀWJ` of the estimate at the returned pose
    /// (m²-based units, `f64`), for a left perturbation
    /// `camera_from_model ← exp([ω, v]) · camera_from_model` about the
    /// camera origin, **rotation first**: rows/columns 0–2 are `ω`
    /// (radians), 3–5 are `v` (metres). Not divided by a noise variance:
    /// multiply its inverse by σ² (m²) for a covariance.
    pub information: Matrix6<f64>,
    /// `λ_min / λ_max` of the normalised `JᵀWJ` (see the module docs) at
    /// the last evaluation, dimensionless: near 0 for degenerate geometry.
    pub conditioning: f64,
}

/// Margin of the back-face cull ([`amb_surfel::FacingSet`]) kept by an
/// [`Aligner`], metres of camera motion in the model frame: the surfels
/// that face away from the camera by more than this are left out of the
/// association until the iterates move the camera farther (then the set
/// is rebuilt), which changes no match. 10 cm takes a whole 3° / 8 mm
/// alignment of a hand 0.7 m away (the camera centre moves about 4.5 cm
/// in the model frame) with the one build at its start, and keeps the
/// surfels within about 8° of grazing beyond those that face the camera.
/// On the align bench's fused model, measured with the cull rebuilt every
/// call: 5 cm needed three builds a call and 0.2 m kept too many
/// surfels, both slower than 10 cm.
const FACING_MARGIN: f32 = 0.1;

/// Smallest coarse model worth a coarse phase, surfels.
const COARSE_MIN_SURFELS: usize = 1000;
/// Step length, in standard deviations of the coarse estimate, below which
/// the coarse phase ends.
const COARSE_SWITCH: f64 = 2.0;
/// Step length of the depth-only phase, in standard deviations, below
/// which the photometric term joins (when [`IcpConfig::photometric_weight`]
/// is positive). On the bench's hand a step of 4σ turns it by about 0.1°, a tenth
/// of a pixel at its rim 0.7 m away, well inside the linearisation of
/// brightness. At 2σ the depth phase there took one more iteration
/// (cycling between 3 and 5σ before stopping for want of progress) for
/// the same result: the single-frame error over 30 seeds stayed 0.046°
/// and the still-hand spread 0.025–0.027° per axis (docs/BENCHMARKS.md).
const REFINE_SWITCH: f64 = 4.0;
/// The occlusion gate: a pair whose surfel lies more than
/// `max(OCCLUDED_BEHIND, OCCLUDED_RMS · rms)` behind its point (camera
/// depth, metres; `rms` the last iteration's residual RMS) is taken for a
/// surfel hidden behind the surface the frame sees, and dropped; in the
/// coarse phase after its first iteration, elsewhere once a step has been
/// within `COARSE_SWITCH` standard deviations. Where the visible surfels
/// leave pixels free (with a quarter of the surfels, the z-buffer has many
/// holes), occluded surfels that face the camera (a finger behind a
/// finger) win them: on the fused bench model the coarse phase converged
/// 1.25° from the full model's optimum without it, and the full phase
/// needed 3 more iterations to undo it. The gate grows with the residuals
/// and waits for a close pose, so it does not bite while the pose is far
/// off (the convergence basin is unchanged), and 1 cm is less than a
/// finger's thickness.
const OCCLUDED_BEHIND: f32 = 0.01;
/// See [`OCCLUDED_BEHIND`].
const OCCLUDED_RMS: f32 = 3.0;

/// The normal equations of one iteration, about the pairs' centroid.
struct System {
    /// `JᵀWJ` for the centred step `[ω, t]`.
    h: Matrix6<f64>,
    /// `JᵀWr`.
    g: Vector6<f64>,
    /// Centroid of the matched, placed surfels, camera frame, metres.
    centroid: Vec3,
    /// RMS distance of the matched surfels from the centroid, metres.
    spread: f64,
    /// Pairs with non-zero weight.
    inliers: usize,
    /// Unweighted RMS residual of the inliers, metres.
    rms: f32,
}

impl System {
    /// `λ_min / λ_max` of `S H S` with `S = diag(1/L, 1/L, 1/L, 1, 1, 1)`.
    fn conditioning(&self) -> f64 {
        if !(self.spread > 0.0) {
            return 0.0;
        }
        let s = Vector6::new(
            1.0 / self.spread,
            1.0 / self.spread,
            1.0 / self.spread,
            1.0,
            1.0,
            1.0,
        );
        let hn = Matrix6::from_fn(|i, j| self.h[(i, j)] * s[i] * s[j]);
        let eig = SymmetricEigen::new(hn).eigenvalues;
        let max = eig.max();
        let min = eig.min();
        if max > 0.0 { (min / max).max(0.0) } else { 0.0 }
    }

    /// The information for a left perturbation about the camera origin:
    /// `Aᵀ H A` with `[ω; t] = A [ω; v]`, `A = [[I, 0], [−[c]×, I]]`.
    fn information(&self) -> Matrix6<f64> {
        let c = self.centroid.as_dvec3();
        let cx = Matrix3::new(0.0, -c.z, c.y, c.z, 0.0, -c.x, -c.y, c.x, 0.0);
        let mut a = Matrix6::<f64>::identity();
        a.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-cx));
        a.transpose() * self.h * a
    }
}

/// Rows of `JᵀWJ` and `JᵀWr` gathered in blocks of [`BLOCK_ROWS`],
/// column by column (structure of arrays), and summed block by block:
/// each of the upper triangle's `N(N+1)/2` entries and each of the `N` of
/// `JᵀWr` is a dot product of two columns in packed `f32` lanes
/// ([`Vec4`]: SIMD on x86-64 and aarch64, where the per-row update of a
/// 6x6 matrix is a chain of scalar and two-wide `f64` operations), added
/// to `f64` totals. On the bench's pair this halves the instructions of
/// the accumulation (docs/BENCHMARKS.md). A block's `f32` sums carry a
/// relative rounding error of about 1e-7 times the square root of its
/// rows per lane, far below the sampling noise of the sums (which grows
/// with the square root of the pairs), and the `f64` totals keep large
/// models to the same order.
#[derive(Clone, Debug)]
struct NormalEquations<const N: usize> {
    /// Upper triangle of `JᵀWJ` (the lower one is not written).
    h: [[f64; N]; N],
    /// `JᵀWr`.
    g: [f64; N],
    /// Rows in the current block, below [`BLOCK_ROWS`].
    len: usize,
    /// `J`, column by column.
    j: [[f32; BLOCK_ROWS]; N],
    /// The rows' weights `w`.
    w: [f32; BLOCK_ROWS],
    /// The rows' residuals `r`.
    r: [f32; BLOCK_ROWS],
}

/// Rows per block of [`NormalEquations`] (a power of two, a multiple of
/// its lanes).
const BLOCK_ROWS: usize = 64;
/// Lane vectors of four rows per column of a block.
const BLOCK_VECTORS: usize = BLOCK_ROWS / 4;

impl<const N: usize> NormalEquations<N> {
    fn new() -> Self {
        Self {
            h: [[0.0; N]; N],
            g: [0.0; N],
            len: 0,
            j: [[0.0; BLOCK_ROWS]; N],
            w: [0.0; BLOCK_ROWS],
            r: [0.0; BLOCK_ROWS],
        }
    }

    /// Adds the row `j` with residual `r` and weight `w`.
    #[inline]
    fn push(&mut self, j: [f32; N], r: f32, w: f32) {
        // `len < BLOCK_ROWS` always (a full block is flushed at once); the
        // mask tells the compiler so, and drops the bounds checks.
        let k = self.len & (BLOCK_ROWS - 1);
        for (column, ja) in self.j.iter_mut().zip(j) {
            column[k] = ja;
        }
        (self.w[k], self.r[k]) = (w, r);
        self.len = k + 1;
        if self.len == BLOCK_ROWS {
            self.flush();
        }
    }

    /// Adds the row `j` with residual `r` and weight `w` to the `f64`
    /// totals at once, in the order the rows come: the depth-only phases
    /// use this (see [`build_system`]).
    #[inline]
    fn push_exact(&mut self, j: [f32; N], r: f32, w: f32) {
        // All N² entries, though only the upper triangle is read:
        // fixed-length rows become packed `f64` multiplies and adds.
        let w = f64::from(w);
        let jd = j.map(f64::from);
        let wr = w * f64::from(r);
        for (row, &ja) in self.h.iter_mut().zip(&jd) {
            let wja = w * ja;
            for (entry, &jb) in row.iter_mut().zip(&jd) {
                *entry += wja * jb;
            }
        }
        for (ga, &ja) in self.g.iter_mut().zip(&jd) {
            *ga += ja * wr;
        }
    }

    /// Sums the current block into the totals.
    fn flush(&mut self) {
        if self.len == 0 {
            return;
        }
        // A partial block: the rows past its end count for nothing (zero
        // weight, and zero entries, which are finite).
        for column in self.j.iter_mut() {
            column[self.len..].fill(0.0);
        }
        self.w[self.len..].fill(0.0);
        self.r[self.len..].fill(0.0);
        let lanes = |column: &[f32; BLOCK_ROWS]| -> [Vec4; BLOCK_VECTORS] {
            std::array::from_fn(|i| Vec4::from_slice(&column[4 * i..4 * i + 4]))
        };
        let (w, r) = (lanes(&self.w), lanes(&self.r));
        let j: [[Vec4; BLOCK_VECTORS]; N] = std::array::from_fn(|a| lanes(&self.j[a]));
        for (a, (row, ja)) in self.h.iter_mut().zip(&j).enumerate() {
            let wj: [Vec4; BLOCK_VECTORS] = std::array::from_fn(|i| w[i] * ja[i]);
            for (entry, jb) in row.iter_mut().zip(&j).skip(a) {
                *entry += dot(&wj, jb);
            }
            self.g[a] += dot(&wj, &r);
        }
        self.len = 0;
    }

    /// The totals, `(JᵀWJ, JᵀWr)`, with `JᵀWJ` filled in both triangles.
    fn finish(mut self) -> ([[f64; N]; N], [f64; N]) {
        self.flush();
        let upper = self.h;
        let h = std::array::from_fn(|a| {
            std::array::from_fn(|b| if a <= b { upper[a][b] } else { upper[b][a] })
        });
        (h, self.g)
    }
}

/// `Σ x_k y_k` over a block, in two accumulators of four `f32` lanes,
/// summed in `f64`.
#[inline]
fn dot(x: &[Vec4; BLOCK_VECTORS], y: &[Vec4; BLOCK_VECTORS]) -> f64 {
    let (mut even, mut odd) = (Vec4::ZERO, Vec4::ZERO);
    for (xs, ys) in x.chunks_exact(2).zip(y.chunks_exact(2)) {
        even += xs[0] * ys[0];
        odd += xs[1] * ys[1];
    }
    let lanes = (even.as_dvec4() + odd.as_dvec4()).to_array();
    lanes.iter().sum()
}

/// The valid cloud slot nearest to `p` (camera frame) in the
/// `(2r + 1)²` pixel window around slot `centre`, or `None` if it lies on
/// the window's outer ring (the closest point may be outside the window)
/// or on the boundary of the cloud (image border or an invalid
/// 4-neighbour): such pairs pull the model towards the edge of what was
/// seen (boundary rejection, Turk & Levoy 1994, "Zippered polygon meshes
/// from range images", doi:10.1145/192161.192241).
fn nearest_in_window(cloud: &OrganisedCloud, centre: usize, p: Vec3, r: u32) -> Option<usize> {
    let (u0, v0) = cloud.pixel(centre);
    let (w, h) = (cloud.width(), cloud.height());
    let (points, valid) = (cloud.points(), cloud.valid());
    let mut best = (u0, v0, points[centre].distance_squared(p));
    for v in v0.saturating_sub(r)..=(v0 + r).min(h - 1) {
        for u in u0.saturating_sub(r)..=(u0 + r).min(w - 1) {
            if let Some(i) = cloud.index(u, v)
                && valid[i]
            {
                let d2 = points[i].distance_squared(p);
                if d2 < best.2 {
                    best = (u, v, d2);
                }
            }
        }
    }
    let (u, v, _) = best;
    let on_ring = r > 0 && (u.abs_diff(u0) == r || v.abs_diff(v0) == r);
    let on_border = u == 0 || v == 0 || u + 1 == w || v + 1 == h;
    if on_ring || on_border {
        return None;
    }
    let ok = |u: u32, v: u32| cloud.index(u, v).is_some_and(|i| valid[i]);
    let interior = ok(u - 1, v) && ok(u + 1, v) && ok(u, v - 1) && ok(u, v + 1);
    if interior { cloud.index(u, v) } else { None }
}

/// One surviving pair: placed surfel `p`, point `q`, point normal `n_q`
/// (camera frame) and IRLS weight.
#[derive(Clone, Copy, Debug)]
struct Pair {
    p: Vec3,
    q: Vec3,
    n_q: Vec3,
    w: f32,
}

/// The brightness of one pair for the photometric term: the frame's grey
/// level `i` at the surfel's projection, its derivative `di_dp` with
/// respect to the placed surfel's position (grey levels per metre), the
/// surfel's grey level `c`, its placed normal `n` (camera frame) and its
/// normal `n_then` in the camera that took its colour (zero if unknown).
#[derive(Clone, Copy, Debug)]
struct Shade {
    /// Index of the pair in [`Aligner::pairs`].
    pair: u32,
    i: f32,
    c: f32,
    di_dp: Vec3,
    n: Vec3,
    n_then: Vec3,
}

/// The lighting of the photometric term: the frame's grey level at a
/// surfel is predicted as `gain · c · S(n̂ · m) / S(n̂_then · m)` with
/// `S(x) = 1 + max(0, x)`, i.e. ambient plus Lambertian light from
/// direction `m / |m|` (camera frame) whose strength relative to the
/// ambient is `|m|`, seen now with normal `n̂` and when the colour was
/// taken with `n̂_then`; `gain` takes exposure changes.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Lighting {
    gain: f32,
    m: Vec3,
}

impl Lighting {
    /// The predicted grey level of `s` and its derivatives with respect to
    /// `gain` and `m`.
    #[inline]
    fn predict(&self, s: &Shade) -> (f32, f32, Vec3) {
        let (x_now, x_then) = (s.n.dot(self.m), s.n_then.dot(self.m));
        let (now, then) = (1.0 + x_now.max(0.0), 1.0 + x_then.max(0.0));
        let ratio = now / then;
        let f = self.gain * s.c * ratio;
        // ∂(now/then)/∂m = (1[x_now > 0] n̂ · then − now · 1[x_then > 0] n̂_then) / then².
        let mut d = Vec3::ZERO;
        if x_now > 0.0 {
            d += s.n / then;
        }
        if x_then > 0.0 {
            d -= s.n_then * (ratio / then);
        }
        (f, s.c * ratio, d * (self.gain * s.c))
    }
}

/// Gauss–Newton steps of the lighting fit in the first iteration that
/// uses it; later iterations (and later calls with the same [`Aligner`])
/// take one, from the last fit.
const LIGHTING_STEPS: usize = 3;

/// Grey level of an RGB colour (ITU-R BT.601 luma weights), 0–255.
#[inline]
fn grey([r, g, b]: [u8; 3]) -> f32 {
    0.299 * f32::from(r) + 0.587 * f32::from(g) + 0.114 * f32::from(b)
}

/// Fewest pairs with a brightness sample for the photometric term.
const MIN_SHADED_PAIRS: usize = 100;
/// Floor of the photometric residuals' scale, grey levels (about the
/// 8-bit quantisation's standard deviation, 1/√12, rounded up): keeps the
/// weight finite when the residuals vanish (an untextured, unlit frame).
const MIN_GREY_SIGMA: f32 = 0.5;
/// Largest depth span of a pixel cell whose points are interpolated in the
/// refinement phase, metres; wider cells straddle a depth jump.
const MAX_CELL_DEPTH_SPAN: f32 = 0.01;
/// Smallest fraction of a Gauss–Newton step taken in the refinement phase
/// (see [`align`]'s loop: steps are halved while they grow).
const MIN_DAMPING: f64 = 0.125;
/// Floor of the point-to-plane residuals' scale for the photometric
/// weight, metres: with exact depth the residuals vanish and would give
/// colour no weight at all, also where depth sees nothing (a plane sliding
/// in itself). A tenth of a millimetre is below any depth camera's noise.
const MIN_DEPTH_SIGMA: f64 = 1e-4;
/// Huber threshold of the photometric residuals, in robust standard
/// deviations (the 95%-efficiency value for Gaussian residuals).
const GREY_HUBER: f32 = 1.345;

/// Reusable buffers for [`align`]: the association's z-buffer, the
/// matches and the pairs of an iteration, and the model's back-face cull
/// ([`amb_surfel::FacingSet`]). Keep one per tracked stream (as
/// [`crate::Tracker`] does) so that repeated alignments allocate nothing,
/// clear only the pixels they wrote, and reuse the cull while the model is
/// unchanged ([`SurfelModel::revision`]) and the camera has moved less
/// than its margin (a model fused into every frame is culled anew each
/// call, about 0.1 ms for 19k surfels); [`align`] makes a fresh one per
/// call.
///
/// ```
/// # use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
/// use amb_icp::{Aligner, IcpConfig, Status};
/// use amb_surfel::{CloudConfig, OrganisedCloud, SurfelModel};
/// use glam::Affine3A;
/// # let k = Intrinsics { width: 64, height: 48, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 };
/// # let depth: Vec<f32> = (0..48 * 64).map(|i| {
/// #     let (x, y) = (((i % 64) as f32 - 31.5) / 50.0, ((i / 64) as f32 - 23.5) / 50.0);
/// #     1.0 - 0.8 * x * x - 1.6 * y * y + 0.3 * x * y + 0.1 * x }).collect();
/// # let frame = RgbdFrame { depth: DepthImage::from_vec(64, 48, depth)?,
/// #     colour: RgbImage::new(64, 48), intrinsics: k, timestamp: 0.0, sequence: 0 };
/// let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None)?;
/// let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY)?;
/// let mut aligner = Aligner::new();
/// for _ in 0..3 {
///     let guess = Affine3A::from_rotation_y(1f32.to_radians());
///     let r = aligner.align(&model, &cloud, guess, &IcpConfig::default())?;
///     assert_eq!(r.status, Status::Converged);
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug, Default)]
pub struct Aligner {
    associator: Associator,
    /// The model's surfels that can face the camera near the current
    /// iterate (rebuilt when the iterates leave its margin or the model
    /// changes; kept across calls otherwise).
    facing: FacingSet,
    /// Every `coarse_stride`-th surfel of `facing`, for the coarse phase
    /// (made when needed after each rebuild of `facing`).
    coarse: FacingSet,
    /// The stride `coarse` was thinned with from the current `facing`; 0
    /// when it is stale.
    coarse_stride: usize,
    matches: Vec<Match>,
    pairs: Vec<Pair>,
    shades: Vec<Shade>,
    scratch: Vec<f32>,
    /// Per shade, its brightness residual and derivatives at the lighting
    /// of the moment (see `add_photometric`).
    evaluated: Vec<[f32; 5]>,
    /// The last lighting fit (the next one starts from it).
    lighting: Option<Lighting>,
    /// The frame's grey levels and gradients around the model, for the
    /// refinement phase (built once per call, on its first use).
    grey: GreyPatch,
}

impl Aligner {
    /// Empty buffers; they grow on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// [`align`] with these buffers.
    ///
    /// # Errors
    /// As [`align`].
    pub fn align(
        &mut self,
        model: &SurfelModel,
        cloud: &OrganisedCloud,
        camera_from_model: Affine3A,
        config: &IcpConfig,
    ) -> Result<IcpResult, IcpError> {
        align_with(self, model, cloud, camera_from_model, config)
    }
}

/// Central differences of the grey level at slot `q` (grey levels per
/// pixel, along u and v), or `None` at the image border or next to an
/// invalid slot.
#[inline]
fn central_difference(
    colours: &[[u8; 3]],
    valid: &[bool],
    w: usize,
    h: usize,
    q: usize,
) -> Option<Vec2> {
    let (u, v) = (q % w, q / w);
    if u < 1 || v < 1 || u + 1 >= w || v + 1 >= h {
        return None;
    }
    if !(valid[q - 1] && valid[q + 1] && valid[q - w] && valid[q + w]) {
        return None;
    }
    Some(Vec2::new(
        0.5 * (grey(colours[q + 1]) - grey(colours[q - 1])),
        0.5 * (grey(colours[q + w]) - grey(colours[q - w])),
    ))
}

/// The frame's grey level at a surfel's sub-pixel projection, bilinear
/// between the four pixel centres of `cell` with `weights`, and its
/// gradient (grey levels per pixel along u and v): the four corners'
/// central differences interpolated like the value, so that it is
/// continuous everywhere (the interpolant's own derivative jumps at every
/// pixel centre, where a still hand seen by a model made at the same pose
/// sits); the cell's own differences where a corner's neighbours are not
/// all valid. [`GreyPatch::sample`] gives the same from a table.
fn sample_grey(
    colours: &[[u8; 3]],
    valid: &[bool],
    w: usize,
    h: usize,
    cell: &[usize; 4],
    weights: [f32; 4],
) -> (f32, f32, f32) {
    let [v00, v10, v01, v11] = cell.map(|c| grey(colours[c]));
    let i: f32 = [v00, v10, v01, v11]
        .iter()
        .zip(weights)
        .map(|(v, w)| v * w)
        .sum();
    let mut sum = Vec2::ZERO;
    for (&q, w_q) in cell.iter().zip(weights) {
        match central_difference(colours, valid, w, h, q) {
            Some(g) => sum += g * w_q,
            None => {
                let (gu, gv) = cell_differences([v00, v10, v01, v11], weights);
                return (i, gu, gv);
            }
        }
    }
    (i, sum.x, sum.y)
}

/// The gradient of the bilinear interpolant of a cell's corner values
/// `[v00, v10, v01, v11]` at the point with bilinear `weights` (grey
/// levels per pixel along u and v).
#[inline]
fn cell_differences([v00, v10, v01, v11]: [f32; 4], weights: [f32; 4]) -> (f32, f32) {
    // Fractional offsets of the point within the cell.
    let (ax, ay) = (weights[1] + weights[3], weights[2] + weights[3]);
    (
        (1.0 - ay) * (v10 - v00) + ay * (v11 - v01),
        (1.0 - ax) * (v01 - v00) + ax * (v11 - v10),
    )
}

/// Per pixel of a rectangle of the frame around the matched points, its
/// grey level and central differences (NaN where [`central_difference`]
/// has none), so that the refinement phase reads four table entries per
/// surfel instead of converting twenty colours and checking sixteen
/// validity flags. Built once per [`align`] call, on the first iteration
/// with the photometric term, over the matched points' bounding rectangle
/// grown by [`GREY_PATCH_MARGIN`] pixels; surfels that project outside it
/// later are sampled from the frame directly ([`sample_grey`]), with the
/// same result.
#[derive(Clone, Debug, Default)]
struct GreyPatch {
    u0: usize,
    v0: usize,
    width: usize,
    height: usize,
    /// `[grey, d/du, d/dv, 0]` per pixel, row-major.
    texels: Vec<[f32; 4]>,
    /// Scratch: grey levels of the patch and a ring of one pixel.
    greys: Vec<f32>,
    /// Width of the frame, pixels, and its reciprocal.
    image_width: usize,
    inv_image_width: f64,
}

/// Pixels added on each side of the matched points' rectangle by
/// [`GreyPatch::build`]: the refinement phase's steps move a projection by
/// well under a pixel.
const GREY_PATCH_MARGIN: usize = 4;

impl GreyPatch {
    fn clear(&mut self) {
        self.texels.clear();
        (self.width, self.height) = (0, 0);
    }

    /// `(u, v)` of slot `q` of the frame, by a multiplication with the
    /// reciprocal of the image width and a correction of one, instead of
    /// an integer division per surfel and iteration. The conversions go
    /// through `i64` (one instruction each way on x86-64, where `usize` ↔
    /// `f64` takes a branchy sequence); slots are below 2³² (images of at
    /// most 65535 x 65535 pixels, as the association requires).
    #[inline]
    fn pixel(&self, q: usize) -> (usize, usize) {
        let w = self.image_width.max(1);
        let mut v = (q as i64 as f64 * self.inv_image_width) as i64 as usize;
        if v * w > q {
            v -= 1;
        } else if (v + 1) * w <= q {
            v += 1;
        }
        (q - v * w, v)
    }

    fn is_empty(&self) -> bool {
        self.texels.is_empty()
    }

    fn build(&mut self, cloud: &OrganisedCloud, matches: &[Match]) {
        self.clear();
        let (w, h) = (cloud.width() as usize, cloud.height() as usize);
        (self.image_width, self.inv_image_width) = (w, 1.0 / w.max(1) as f64);
        let Some(first) = matches.first() else {
            return;
        };
        let (mut lo, mut hi) = (self.pixel(first.point), (0, 0));
        for m in matches {
            let (u, v) = self.pixel(m.point);
            lo = (lo.0.min(u), lo.1.min(v));
            hi = (hi.0.max(u), hi.1.max(v));
        }
        self.u0 = lo.0.saturating_sub(GREY_PATCH_MARGIN);
        self.v0 = lo.1.saturating_sub(GREY_PATCH_MARGIN);
        let u1 = (hi.0 + GREY_PATCH_MARGIN).min(w - 1);
        let v1 = (hi.1 + GREY_PATCH_MARGIN).min(h - 1);
        (self.width, self.height) = (u1 - self.u0 + 1, v1 - self.v0 + 1);
        let (colours, valid) = (cloud.colours(), cloud.valid());
        // The grey levels first, over the patch and a ring of one pixel
        // (clipped to the image), then the differences from them: one
        // conversion per pixel instead of five.
        let (gu0, gv0) = (self.u0.saturating_sub(1), self.v0.saturating_sub(1));
        let (gu1, gv1) = ((u1 + 1).min(w - 1), (v1 + 1).min(h - 1));
        let gw = gu1 - gu0 + 1;
        let greys = &mut self.greys;
        greys.clear();
        for v in gv0..=gv1 {
            greys.extend(colours[v * w + gu0..=v * w + gu1].iter().map(|&c| grey(c)));
        }
        self.texels.reserve(self.width * self.height);
        // As `central_difference`: NaN at the image border or next to an
        // invalid slot. The four neighbours' flags are combined with `&`,
        // not `&&`: at the hand's rim short-circuit branches mispredict.
        for v in self.v0..=v1 {
            let row = (v - gv0) * gw;
            if v == 0 || v + 1 >= h {
                self.texels.extend(
                    (self.u0..=u1).map(|u| [greys[row + u - gu0], f32::NAN, f32::NAN, 0.0]),
                );
                continue;
            }
            let (up, mid, down) = (
                &valid[(v - 1) * w..v * w],
                &valid[v * w..(v + 1) * w],
                &valid[(v + 1) * w..(v + 2) * w],
            );
            for u in self.u0..=u1 {
                let g = row + (u - gu0);
                let ok = u >= 1 && u + 1 < w && mid[u - 1] & mid[u + 1] & up[u] & down[u];
                let (du, dv) = if ok {
                    (
                        0.5 * (greys[g + 1] - greys[g - 1]),
                        0.5 * (greys[g + gw] - greys[g - gw]),
                    )
                } else {
                    (f32::NAN, f32::NAN)
                };
                self.texels.push([greys[g], du, dv, 0.0]);
            }
        }
    }

    /// [`sample_grey`] from the table, or `None` if a corner of `cell` is
    /// outside it.
    #[inline]
    fn sample(&self, cell: &[usize; 4], weights: [f32; 4]) -> Option<(f32, f32, f32)> {
        // The cell is 2x2 pixels: its top-left corner and the one below
        // the bottom-right must both be inside.
        let (u, v) = self.pixel(cell[0]);
        if u < self.u0
            || v < self.v0
            || u + 1 >= self.u0 + self.width
            || v + 1 >= self.v0 + self.height
        {
            return None;
        }
        let t00 = (v - self.v0) * self.width + (u - self.u0);
        let t = [
            self.texels[t00],
            self.texels[t00 + 1],
            self.texels[t00 + self.width],
            self.texels[t00 + self.width + 1],
        ];
        let i: f32 = t.iter().zip(weights).map(|(t, w)| t[0] * w).sum();
        if t.iter().any(|t| t[1].is_nan()) {
            let (gu, gv) = cell_differences(t.map(|t| t[0]), weights);
            return Some((i, gu, gv));
        }
        let mut sum = Vec2::ZERO;
        for (t, w_q) in t.iter().zip(weights) {
            sum += Vec2::new(t[1], t[2]) * w_q;
        }
        Some((i, sum.x, sum.y))
    }
}

/// Projective association of every `stride`-th surfel of `model` that can
/// face the camera (exact: the [`FacingSet`] is rebuilt unless it covers
/// the pose) into `work.matches`.
fn associate(
    work: &mut Aligner,
    model: &SurfelModel,
    stride: usize,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
) -> Result<(), IcpError> {
    if !work.facing.covers(model, camera_from_model) {
        work.facing
            .rebuild(model, camera_from_model, FACING_MARGIN)
            .map_err(|source| IcpError::Surfel {
                stage: "back-face culling",
                source,
            })?;
        work.coarse_stride = 0;
    }
    let set = if stride > 1 {
        if work.coarse_stride != stride {
            work.facing.every_nth(stride, &mut work.coarse);
            work.coarse_stride = stride;
        }
        &work.coarse
    } else {
        &work.facing
    };
    work.associator
        .associate_facing(model, set, cloud, camera_from_model, &mut work.matches)
        .map_err(|source| IcpError::Surfel {
            stage: "association",
            source,
        })?;
    Ok(())
}

/// The normal equations of one iteration at `camera_from_model`: the
/// association (unless `reassociate` is false and the last iteration's
/// matches are kept, as the refinement phase does after its first
/// iteration), the pairs that pass the rejection tests and
/// `occlusion_gate` (metres), and with `photometric` the brightness rows
/// and interpolated point-to-plane pairs of the refinement phase.
#[allow(clippy::too_many_arguments)]
fn build_system(
    work: &mut Aligner,
    model: &SurfelModel,
    stride: usize,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
    config: &IcpConfig,
    photometric: bool,
    occlusion_gate: f32,
    reassociate: bool,
) -> Result<System, IcpError> {
    let photometric =
        photometric && config.photometric_weight > 0.0 && config.metric == Metric::PointToPlane;
    if reassociate {
        associate(work, model, stride, cloud, camera_from_model)?;
    }
    if photometric && work.grey.is_empty() {
        work.grey.build(cloud, &work.matches);
    }
    let grey_patch = &work.grey;
    let cos_reject = config.max_normal_angle.to_radians().cos();
    let max_d2 = config.max_distance * config.max_distance;
    let (points, normals) = (cloud.points(), cloud.normals());
    let (positions, surfel_normals) = (model.positions(), model.normals());
    let (colours, surfel_colours, valid) = (cloud.colours(), model.colours(), cloud.valid());
    let surfel_views = model.colour_views();
    let k = *cloud.intrinsics();
    let (w_img, h_img) = (cloud.width() as usize, cloud.height() as usize);
    // Pass 1: place, reject, weight; with the photometric term, sample the
    // frame's brightness at each pair's surfel.
    let pairs = &mut work.pairs;
    pairs.clear();
    let shades = &mut work.shades;
    shades.clear();
    for m in &work.matches {
        let p = camera_from_model.transform_point3(positions[m.surfel]);
        let n_s = camera_from_model.transform_vector3(surfel_normals[m.surfel]);
        let point = match config.metric {
            Metric::PointToPlane => m.point,
            Metric::PointToPoint => {
                match nearest_in_window(cloud, m.point, p, config.point_search_radius) {
                    Some(i) => i,
                    None => continue,
                }
            }
        };
        let (mut q, mut n_q) = (points[point], normals[point]);
        // The refinement phase interpolates the frame at the surfel's
        // sub-pixel projection: its surface here, its brightness below.
        let cell = if photometric {
            cloud.bilinear_cell(p)
        } else {
            None
        };
        if let Some((cell, weights)) = cell {
            // The refinement phase matches the surfel with the frame's
            // surface interpolated at its sub-pixel projection (unless the
            // cell spans a depth jump): continuous in the pose, where the
            // matched pixel's point jumps from pixel to pixel.
            let (lo, hi) = cell.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), &c| {
                (lo.min(points[c].z), hi.max(points[c].z))
            });
            if hi - lo < MAX_CELL_DEPTH_SPAN {
                q = cell.iter().zip(weights).map(|(&c, w)| points[c] * w).sum();
                n_q = cell
                    .iter()
                    .zip(weights)
                    .map(|(&c, w)| normals[c] * w)
                    .sum::<Vec3>()
                    .normalize_or(n_q);
            }
        }
        let d = p - q;
        if d.length_squared() > max_d2 || n_s.dot(n_q) < cos_reject || d.z > occlusion_gate {
            continue;
        }
        let r = match config.metric {
            Metric::PointToPlane => d.dot(n_q),
            Metric::PointToPoint => d.length(),
        };
        let w = config.kernel.weight(r);
        if w <= 0.0 {
            continue;
        }
        if photometric {
            let c = grey(surfel_colours[m.surfel]);
            // The frame's grey level at the surfel's sub-pixel projection,
            // bilinear between the four pixel centres around it:
            // continuous in the pose, so Gauss–Newton settles instead of
            // cycling as a per-pixel linearisation does.
            if c >= 1.0
                && let Some((cell, weights)) = cell
            {
                let inv_z = 1.0 / p.z;
                let (i, gu, gv) = match grey_patch.sample(&cell, weights) {
                    Some(sample) => sample,
                    None => sample_grey(colours, valid, w_img, h_img, &cell, weights),
                };
                // ∇I · ∂π/∂p.
                let di_dp = Vec3::new(
                    gu * k.fx * inv_z,
                    gv * k.fy * inv_z,
                    -(gu * k.fx * p.x + gv * k.fy * p.y) * inv_z * inv_z,
                );
                let view = surfel_views[m.surfel];
                let n_then = if view == NO_VIEW {
                    Vec3::ZERO
                } else {
                    view * surfel_normals[m.surfel]
                };
                shades.push(Shade {
                    pair: pairs.len() as u32,
                    i,
                    c,
                    di_dp,
                    n: n_s,
                    n_then,
                });
            }
        }
        pairs.push(Pair { p, q, n_q, w });
    }
    let n = pairs.len();
    let centroid = if n > 0 {
        let sum: glam::DVec3 = pairs.iter().map(|pair| pair.p.as_dvec3()).sum();
        (sum / n as f64).as_vec3()
    } else {
        Vec3::ZERO
    };
    // Pass 2: accumulate about the centroid (step p' = p + ω×(p − c) + t).
    // The refinement phase sums its rows in `f32` blocks (half the
    // instructions; it starts within a few standard deviations, where
    // their rounding is ~1e-7 of the noise). The depth-only phases, which
    // decide the convergence basin, sum every row in `f64` in order: from
    // 10° and 3 cm about the optical axis (the hand test's basin case)
    // the first run slides for 30 iterations and ends suspect only for
    // running out of them, and block sums ended it one iteration early,
    // "converged" at a wrong pose, which the tracker then kept.
    let mut normal = NormalEquations::<6>::new();
    let (mut sum_r2, mut sum_a2) = (0.0f64, 0.0f64);
    for &Pair { p, q, n_q, w } in pairs.iter() {
        let a = p - centroid;
        let d = p - q;
        sum_a2 += f64::from(a.length_squared());
        match config.metric {
            Metric::PointToPlane => {
                let r = d.dot(n_q);
                let axn = a.cross(n_q);
                let j = [axn.x, axn.y, axn.z, n_q.x, n_q.y, n_q.z];
                if photometric {
                    normal.push(j, r, w);
                } else {
                    normal.push_exact(j, r, w);
                }
                sum_r2 += f64::from(r * r);
            }
            Metric::PointToPoint => {
                // Rows of J = [−[a]×, I]: ∂(ω × a)/∂ω = −[a]×.
                normal.push_exact([0.0, a.z, -a.y, 1.0, 0.0, 0.0], d.x, w);
                normal.push_exact([-a.z, 0.0, a.x, 0.0, 1.0, 0.0], d.y, w);
                normal.push_exact([a.y, -a.x, 0.0, 0.0, 0.0, 1.0], d.z, w);
                sum_r2 += f64::from(d.length_squared());
            }
        }
    }
    if photometric && n > 0 {
        let sigma_d2 = (sum_r2 / n as f64).max(MIN_DEPTH_SIGMA * MIN_DEPTH_SIGMA);
        add_photometric(
            &mut normal,
            &work.shades,
            pairs,
            centroid,
            sigma_d2 * f64::from(config.photometric_weight),
            &mut work.scratch,
            &mut work.evaluated,
            &mut work.lighting,
        );
    }
    let (h, g) = normal.finish();
    let h = Matrix6::from_fn(|i, j| h[i][j]);
    let (spread, rms) = if n > 0 {
        (
            (sum_a2 / n as f64).sqrt(),
            (sum_r2 / n as f64).sqrt() as f32,
        )
    } else {
        (0.0, 0.0)
    };
    Ok(System {
        h,
        g: Vector6::from_row_slice(&g),
        centroid,
        spread,
        inliers: n,
        rms,
    })
}

/// Adds the photometric term to the normal equations (see the module
/// docs): fits the [`Lighting`] of the surfels' grey levels (Gauss–Newton
/// with Huber weights, from `lighting`'s last fit), takes the robust scale
/// σ_c of the residuals `r = I(π(p)) − ĉ` (1.4826 × their median
/// magnitude), and accumulates each residual with Jacobian
/// `[(p − c̄) × ∂r/∂p, ∂r/∂p]`, a Huber weight and the weight
/// `scale / σ_c²` that puts it in the point-to-plane residuals' units
/// (`scale` = their variance, m²).
#[allow(clippy::too_many_arguments)]
fn add_photometric(
    normal: &mut NormalEquations<6>,
    shades: &[Shade],
    pairs: &[Pair],
    centroid: Vec3,
    scale: f64,
    scratch: &mut Vec<f32>,
    evaluated: &mut Vec<[f32; 5]>,
    lighting: &mut Option<Lighting>,
) {
    if shades.len() < MIN_SHADED_PAIRS {
        return;
    }
    // Per shade, `[r, ∂f/∂gain, ∂f/∂m]` at `light`: one prediction per
    // shade serves both the robust scale and the fit (or the accumulation)
    // that follows it.
    let evaluate = |light: &Lighting, evaluated: &mut Vec<[f32; 5]>| {
        evaluated.clear();
        evaluated.extend(shades.iter().map(|s| {
            let (f, d_gain, d_m) = light.predict(s);
            [s.i - f, d_gain, d_m.x, d_m.y, d_m.z]
        }));
    };
    let robust_sigma = |evaluated: &[[f32; 5]], scratch: &mut Vec<f32>| {
        scratch.clear();
        scratch.extend(evaluated.iter().map(|e| e[0].abs()));
        let mid = scratch.len() / 2;
        let (_, median, _) = scratch.select_nth_unstable_by(mid, f32::total_cmp);
        (1.4826 * *median).max(MIN_GREY_SIGMA)
    };
    // A fresh fit takes `LIGHTING_STEPS` steps before the pose's rows use
    // it; a fit carried over from the last iteration (or call) is used as
    // it is, and takes its one step from the same evaluation after the
    // rows are added, for the next iteration: one prediction per shade
    // and iteration instead of two, the lighting one iteration behind the
    // pose (it changes by far less than its noise between iterations).
    let (mut light, carried) = match *lighting {
        Some(l) if l.gain.is_finite() && l.m.is_finite() => (l, true),
        _ => {
            let (ci, cc) = shades.iter().fold((0.0f64, 0.0f64), |(ci, cc), s| {
                (ci + f64::from(s.c * s.i), cc + f64::from(s.c * s.c))
            });
            // Start with a light of the ambient's strength from behind the
            // camera (the kink of max(0, ·) at m = 0 would hold the fit
            // there).
            let initial = Lighting {
                gain: (ci / cc.max(f64::MIN_POSITIVE)) as f32,
                m: Vec3::NEG_Z,
            };
            (initial, false)
        }
    };
    if !carried {
        for _ in 0..LIGHTING_STEPS {
            evaluate(&light, evaluated);
            let sigma = robust_sigma(evaluated, scratch);
            match lighting_step(light, evaluated, sigma) {
                Some(next) => light = next,
                None => break,
            }
        }
    }
    evaluate(&light, evaluated);
    let sigma = robust_sigma(evaluated, scratch);
    *lighting = Some(light);
    if !sigma.is_finite() {
        return;
    }
    let huber = Kernel::Huber {
        delta: GREY_HUBER * sigma,
    };
    let lambda = (scale / f64::from(sigma * sigma)) as f32;
    for (s, e) in shades.iter().zip(evaluated.iter()) {
        let pair = &pairs[s.pair as usize];
        let r = e[0];
        let arm = pair.p - centroid;
        let axd = arm.cross(s.di_dp);
        let d = s.di_dp;
        normal.push(
            [axd.x, axd.y, axd.z, d.x, d.y, d.z],
            r,
            lambda * pair.w * huber.weight(r),
        );
    }
    if carried && let Some(next) = lighting_step(light, evaluated, sigma) {
        *lighting = Some(next);
    }
}

/// One Gauss–Newton step of the [`Lighting`] fit from `light`, with Huber
/// weights at [`GREY_HUBER`] `sigma`, given each shade's
/// `[r, ∂f/∂gain, ∂f/∂m]` at `light` (`evaluated`); `None` if the normal
/// equations are singular or the step is not finite.
fn lighting_step(light: Lighting, evaluated: &[[f32; 5]], sigma: f32) -> Option<Lighting> {
    let huber = Kernel::Huber {
        delta: GREY_HUBER * sigma,
    };
    let mut fit = NormalEquations::<4>::new();
    for &[e, d_gain, dmx, dmy, dmz] in evaluated {
        fit.push([d_gain, dmx, dmy, dmz], e, huber.weight(e));
    }
    let (ata, atb) = fit.finish();
    let mut a = nalgebra::Matrix4::from_fn(|r, c| ata[r][c]);
    let b = nalgebra::Vector4::from_row_slice(&atb);
    // Levenberg–Marquardt damping: directions of `m` the data do not see
    // (every surfel lit now as it was then) stay where they are.
    let damping = 1e-6 * a.trace().max(f64::MIN_POSITIVE);
    for k in 0..4 {
        a[(k, k)] += damping;
    }
    let step = a.cholesky()?.solve(&b);
    let next = Lighting {
        gain: light.gain + step[0] as f32,
        m: light.m + Vec3::new(step[1] as f32, step[2] as f32, step[3] as f32),
    };
    (next.gain.is_finite() && next.m.is_finite()).then_some(next)
}

/// Aligns `model` with `cloud` by ICP with projective association
/// (thesis 4.2.3.1), starting from `camera_from_model`.
///
/// Point-to-plane (eq. 4.9) or point-to-point (eq. 5.2) according to
/// [`IcpConfig::metric`]; the steps are listed in the [module
/// docs](self). The step of each iteration is solved about the centroid
/// `c` of the matched surfels: `p' = c + R(ω)(p − c) + t`, where `R(ω)`
/// is the exact rotation of the solved, linearised angles `ω` (Low 2004).
///
/// # Arguments
/// - `model`: surfels in the model frame (positions in metres);
/// - `cloud`: the observed organised cloud, camera frame;
/// - `camera_from_model`: initial guess (e.g. the last frame's pose);
/// - `config`: parameters, see [`IcpConfig`].
///
/// # Returns
/// An [`IcpResult`]; degenerate geometry and too few correspondences are
/// ordinary outcomes reported in [`IcpResult::status`], with the initial
/// guess as the pose.
///
/// # Errors
/// [`IcpError::EmptyModel`], [`IcpError::InvalidConfig`], and
/// [`IcpError::Surfel`] if the pose is not finite.
///
/// # Performance
/// O(M) per iteration for M surfels (association and accumulation, plus
/// the area of the model's bounding rectangle in the image), at most
/// `max_iterations` iterations, plus one evaluation of the result unless
/// the run converged.
pub fn align(
    model: &SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
    config: &IcpConfig,
) -> Result<IcpResult, IcpError> {
    align_with(&mut Aligner::new(), model, cloud, camera_from_model, config)
}

fn align_with(
    work: &mut Aligner,
    model: &SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
    config: &IcpConfig,
) -> Result<IcpResult, IcpError> {
    config.validate()?;
    if model.is_empty() {
        return Err(IcpError::EmptyModel);
    }
    let initial = camera_from_model;
    let mut pose = initial;
    let mut status = Status::MaxIterations;
    let mut iterations = 0;
    let rot_tol = config.rotation_tolerance.to_radians();
    let mut last = None;
    // Coarse-to-fine: the first iterations use every `coarse_stride`-th
    // surfel, until a step is within `COARSE_SWITCH` standard deviations
    // (of the coarse estimate) or fails; convergence is only declared on
    // the full model.
    let mut last_sigmas = f64::INFINITY;
    // The last step of the coarse or depth-only phase, and whether it
    // reversed the one before (see the phase switch below).
    let mut last_step: Option<Vector6<f64>> = None;
    let mut last_reversed = false;
    // The residual RMS of the last iteration, metres (for the occlusion
    // gate; none before the first).
    let mut last_rms = f32::INFINITY;
    // Whether a step has come within `COARSE_SWITCH` standard deviations.
    let mut close = false;
    let mut coarse =
        config.coarse_stride > 1 && model.len() / config.coarse_stride >= COARSE_MIN_SURFELS;
    // The back-face cull is kept from the last call while it covers the
    // pose and the model is unchanged (`associate` rebuilds it otherwise);
    // the brightness table is the frame's.
    work.grey.clear();
    // The photometric term joins once depth alone has come within
    // `REFINE_SWITCH` standard deviations (or stops making progress, or
    // cannot see every motion): brightness is linearised about the pixel a
    // surfel falls in, so from farther away it would pull against depth.
    let colour_wanted = config.photometric_weight > 0.0 && config.metric == Metric::PointToPlane;
    let mut colour = false;
    // Whether a refinement iteration has run: the later ones keep its
    // matches (see `build_system`'s `reassociate`).
    let mut refined = false;
    let mut damping = 1.0f64;
    while iterations < config.max_iterations {
        iterations += 1;
        // The occlusion gate: always in the coarse phase, and in the
        // others once a step has been within `COARSE_SWITCH` standard
        // deviations (before that, pairs far behind may be misaligned
        // rather than hidden).
        let occlusion_gate = if coarse || close {
            OCCLUDED_BEHIND.max(OCCLUDED_RMS * last_rms)
        } else {
            f32::INFINITY
        };
        let stride = if coarse { config.coarse_stride } else { 1 };
        let sys = build_system(
            work,
            model,
            stride,
            cloud,
            pose,
            config,
            !coarse && colour,
            occlusion_gate,
            !refined,
        )?;
        refined |= colour && !coarse;
        last_rms = sys.rms;
        // One 6x6 eigendecomposition per iteration.
        let conditioning = sys.conditioning();
        if coarse
            && (sys.inliers < config.min_correspondences || conditioning < config.degeneracy_ratio)
        {
            // Too little for the coarse model: go on with every surfel.
            coarse = false;
            (last_step, last_reversed) = (None, false);
            iterations -= 1;
            continue;
        }
        if colour_wanted
            && !colour
            && sys.inliers >= config.min_correspondences
            && conditioning < config.degeneracy_ratio
        {
            // Depth alone does not see every motion: try with the colours.
            colour = true;
            last_sigmas = f64::INFINITY;
            iterations -= 1;
            continue;
        }
        let failed = if sys.inliers < config.min_correspondences {
            Some(Status::TooFewCorrespondences)
        } else if conditioning < config.degeneracy_ratio {
            Some(Status::Degenerate)
        } else {
            None
        };
        let step = match failed {
            None => sys.h.cholesky().map(|ch| -ch.solve(&sys.g)),
            Some(_) => None,
        };
        let Some(x) = step else {
            return Ok(IcpResult {
                camera_from_model: initial,
                status: failed.unwrap_or(Status::Degenerate),
                iterations,
                inliers: sys.inliers,
                rms_residual: sys.rms,
                information: sys.information(),
                conditioning,
            });
        };
        // The step's length in standard deviations of the estimate: with
        // H = JᵀWJ and the residual RMS σ, the covariance is σ²H⁻¹, so the
        // Mahalanobis length of the step x is √(xᵀHx) / σ.
        let sigmas = if sys.rms > 0.0 {
            (x.dot(&(sys.h * x))).max(0.0).sqrt() / f64::from(sys.rms)
        } else {
            f64::INFINITY
        };
        // In the refinement phase a step longer than the last one means the
        // iterates overshoot (the pairs and the lighting move with the
        // pose, and can hold them in a two-cycle): halve the steps from
        // then on.
        close |= sigmas <= COARSE_SWITCH;
        let in_refinement = colour && !coarse;
        if in_refinement && sigmas > last_sigmas {
            damping = (damping * 0.5).max(MIN_DAMPING);
        }
        let scale = if in_refinement { damping } else { 1.0 };
        let omega = Vec3::new(x[0] as f32, x[1] as f32, x[2] as f32) * scale as f32;
        let t = Vec3::new(x[3] as f32, x[4] as f32, x[5] as f32) * scale as f32;
        let c = sys.centroid;
        let delta = Affine3A::from_translation(c + t)
            * Affine3A::from_quat(Quat::from_scaled_axis(omega))
            * Affine3A::from_translation(-c);
        // Re-orthonormalised each iteration: f32 products drift from a
        // rotation by ~1e-7 per step, which a tracker would accumulate
        // over thousands of frames.
        pose = rigid(delta * pose);
        // On the step taken: once damped steps move the pose by less than
        // the tolerances, the iterates have settled.
        let small = omega.length() <= rot_tol && t.length() <= config.translation_tolerance;
        if coarse || (colour_wanted && !colour) {
            // End the coarse phase, then the depth-only one before the
            // refinement, when close or when it stops making progress
            // (sparse surfels can cycle with steps of a few standard
            // deviations). In the depth-only phase a step that reverses
            // the last one (`xᵀ H x_last < 0`) is the correction of an
            // overshoot, which is progress, unless the last step reversed
            // too (a cycle): on frames eroded by one pixel the first step
            // from a 3° offset can overshoot twofold, and ending the phase
            // there left the refinement 17σ to go, four of its costlier
            // iterations instead of two.
            let switch = if coarse { COARSE_SWITCH } else { REFINE_SWITCH };
            let reversed = last_step.is_some_and(|last| x.dot(&(sys.h * last)) < 0.0);
            let stalled = if coarse {
                sigmas >= last_sigmas
            } else if reversed {
                last_reversed
            } else {
                sigmas >= last_sigmas
            };
            (last_step, last_reversed) = (Some(x), reversed);
            if small || sigmas <= switch || stalled {
                (last_step, last_reversed) = (None, false);
                if coarse {
                    coarse = false;
                } else {
                    colour = true;
                }
                last_sigmas = f64::INFINITY;
            } else {
                last_sigmas = sigmas;
            }
            continue;
        }
        last_sigmas = sigmas;
        if small || sigmas <= config.insignificant_step {
            status = Status::Converged;
            last = Some(sys);
            break;
        }
    }
    // A converged run reports the system of its last iterate (the final
    // step is below the tolerances); otherwise one more evaluation at the
    // returned pose.
    let fin = match last {
        Some(sys) => sys,
        None => build_system(
            work,
            model,
            1,
            cloud,
            pose,
            config,
            true,
            f32::INFINITY,
            !refined,
        )?,
    };
    Ok(IcpResult {
        camera_from_model: pose,
        status,
        iterations,
        inliers: fin.inliers,
        rms_residual: fin.rms,
        information: fin.information(),
        conditioning: fin.conditioning(),
    })
}

/// The rigid transform nearest `a` (its rotation block re-orthonormalised
/// through a unit quaternion).
fn rigid(a: Affine3A) -> Affine3A {
    let q = Quat::from_mat3a(&a.matrix3).normalize();
    Affine3A::from_rotation_translation(q, a.translation.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_patch_pixels_are_the_division() {
        for w in [1usize, 7, 640, 641, 1920, 65_535] {
            let patch = GreyPatch {
                image_width: w,
                inv_image_width: 1.0 / w as f64,
                ..GreyPatch::default()
            };
            let h = 65_535usize;
            // Every multiple of the width and its neighbours, through the
            // whole image.
            for v in (0..h).step_by(97).chain([h - 1]) {
                for q in [v * w, v * w + w / 2, v * w + w - 1] {
                    assert_eq!(patch.pixel(q), (q % w, q / w), "w {w}, q {q}");
                }
            }
        }
    }

    #[test]
    fn grey_patch_samples_like_the_frame() {
        use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::Rgb, image::RgbImage};
        let k = Intrinsics {
            width: 64,
            height: 48,
            fx: 50.0,
            fy: 50.0,
            cx: 31.5,
            cy: 23.5,
        };
        // A wall with a hole (invalid depth) and pseudo-random colours.
        let depth: Vec<f32> = (0..64 * 48)
            .map(|i| {
                let (u, v) = (i % 64, i / 64);
                if (20..26).contains(&u) && (10..30).contains(&v) {
                    0.0
                } else {
                    1.0 + 0.001 * (u as f32)
                }
            })
            .collect();
        let colour = RgbImage::from_fn(64, 48, |u, v| {
            let h = (u.wrapping_mul(2_654_435_761) ^ v.wrapping_mul(40_503)) >> 3;
            Rgb([h as u8, (h >> 8) as u8, (h >> 16) as u8])
        });
        let frame = RgbdFrame {
            depth: DepthImage::from_vec(64, 48, depth).unwrap(),
            colour,
            intrinsics: k,
            timestamp: 0.0,
            sequence: 0,
        };
        let config = amb_surfel::CloudConfig {
            erosion_radius: 0,
            ..Default::default()
        };
        let cloud = OrganisedCloud::from_frame(&frame, &config, None).unwrap();
        // Matches over columns 10..40, rows 5..40: the patch covers them
        // and 4 more pixels around, clipped to the image.
        let matches: Vec<Match> = (5..40)
            .flat_map(|v| (10..40).map(move |u| v * 64 + u))
            .filter(|&q| cloud.valid()[q])
            .enumerate()
            .map(|(surfel, point)| Match { surfel, point })
            .collect();
        let mut patch = GreyPatch::default();
        patch.build(&cloud, &matches);
        assert!(!patch.is_empty());
        let (mut inside, mut outside) = (0, 0);
        for v in 0..47 {
            for u in 0..63 {
                let q = v * 64 + u;
                let cell = [q, q + 1, q + 64, q + 65];
                if !cell.iter().all(|&c| cloud.valid()[c]) {
                    continue;
                }
                let weights = [0.12, 0.28, 0.18, 0.42];
                let direct = sample_grey(cloud.colours(), cloud.valid(), 64, 48, &cell, weights);
                match patch.sample(&cell, weights) {
                    Some(table) => {
                        assert_eq!(table, direct, "cell at ({u}, {v})");
                        inside += 1;
                    }
                    None => {
                        assert!(!(6..=42).contains(&u) || !(1..=42).contains(&v));
                        outside += 1;
                    }
                }
            }
        }
        assert!(
            inside > 900 && outside > 500,
            "{inside} inside, {outside} outside"
        );
    }

    #[test]
    fn block_sums_match_the_exact_row_sums() {
        // 150 rows: two full blocks and a partial one, entries of mixed
        // scale (arms ~0.05 m, normals ~1) as in the pose's rows, spread
        // over [-1, 1] by an irrational rotation of the phase.
        let mut k = 0u32;
        let mut next = || {
            k += 1;
            (k as f32 * 2.399_963).sin()
        };
        let (mut blocks, mut exact) = (NormalEquations::<6>::new(), NormalEquations::<6>::new());
        for _ in 0..150 {
            let j = [
                0.05 * next(),
                0.05 * next(),
                0.05 * next(),
                next(),
                next(),
                next(),
            ];
            let (r, w) = (0.003 * next(), 0.5 + 0.5 * next());
            blocks.push(j, r, w);
            exact.push_exact(j, r, w);
        }
        let ((hb, gb), (he, ge)) = (blocks.finish(), exact.finish());
        let scale = he.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, (row_b, row_e)) in hb.iter().zip(&he).enumerate() {
            for (b, (x, y)) in row_b.iter().zip(row_e).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-6 * scale,
                    "H[{a}][{b}]: {x} against {y}"
                );
            }
        }
        let g_scale = ge.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in gb.iter().zip(&ge) {
            assert!((x - y).abs() <= 1e-6 * g_scale, "g: {x} against {y}");
        }
        // Both triangles filled alike; an empty one sums to zero.
        for (a, row) in hb.iter().enumerate() {
            for (b, &x) in row.iter().enumerate() {
                assert_eq!(x, hb[b][a]);
            }
        }
        let (empty, g) = NormalEquations::<4>::new().finish();
        assert!(empty.iter().flatten().chain(&g).all(|&v| v == 0.0));
    }

    #[test]
    fn kernel_weights_are_continuous_and_bounded() {
        let huber = Kernel::Huber { delta: 0.01 };
        let tukey = Kernel::Tukey { c: 0.01 };
        for i in 0..200 {
            let r = i as f32 * 1e-4;
            for k in [Kernel::None, huber, tukey] {
                let w = k.weight(r);
                assert!((0.0..=1.0).contains(&w), "{k:?} {r} {w}");
                assert_eq!(w, k.weight(-r), "weights are even");
                // Continuity: no jump between neighbouring residuals.
                assert!((w - k.weight(r + 1e-6)).abs() < 1e-3, "{k:?} jumps at {r}");
            }
        }
        assert_eq!(huber.weight(0.01), 1.0);
        assert!((huber.weight(0.04) - 0.25).abs() < 1e-6);
        assert_eq!(tukey.weight(0.0), 1.0);
        assert!((tukey.weight(0.005) - 0.5625).abs() < 1e-6);
        assert_eq!(tukey.weight(0.0101), 0.0);
    }

    #[test]
    fn validate_names_the_bad_field() {
        let ok = IcpConfig::default();
        assert_eq!(ok.validate(), Ok(()));
        let cases: [(IcpConfig, &str); 6] = [
            (
                IcpConfig {
                    max_iterations: 0,
                    ..ok
                },
                "max_iterations",
            ),
            (
                IcpConfig {
                    max_normal_angle: f32::NAN,
                    ..ok
                },
                "max_normal_angle",
            ),
            (
                IcpConfig {
                    min_correspondences: 5,
                    ..ok
                },
                "min_correspondences",
            ),
            (
                IcpConfig {
                    degeneracy_ratio: 1.0,
                    ..ok
                },
                "degeneracy_ratio",
            ),
            (
                IcpConfig {
                    kernel: Kernel::Huber { delta: -1.0 },
                    ..ok
                },
                "kernel.delta",
            ),
            (
                IcpConfig {
                    photometric_weight: -0.5,
                    ..ok
                },
                "photometric_weight",
            ),
        ];
        for (c, name) in cases {
            match c.validate() {
                Err(IcpError::InvalidConfig { parameter, .. }) => assert_eq!(parameter, name),
                other => panic!("{name}: {other:?}"),
            }
        }
    }
}
