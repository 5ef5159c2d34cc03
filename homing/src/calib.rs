//! # Offset calibration (thesis 5.1.6, eq. 5.3)
//!
//! Each measurement `k` pairs the encoder readings `θₖ` with the measured
//! pose `xₖ` of the hand in the camera. The offsets are
//!
//! ```text
//! o_opt = argmin_o Σₖ error(θₖ + o, xₖ)                                   (5.3)
//! error(q, x) = |p(q) − p_x|² / σ_p² + |R(q) − R_x|²_F / (2 σ_R²)
//! ```
//!
//! with `p(q)`, `R(q)` the hand pose that the kinematic model predicts at
//! true angles `q` (forward kinematics, `amb_kinid::KinematicModel`), the
//! squared Euclidean distance of positions, and the chordal distance of
//! orientations (≈ the squared rotation angle for small errors, and smooth
//! everywhere). σ_p and σ_R make the two terms commensurable: with them set
//! to the measurement noise, the cost is a χ² with `6K` degrees of freedom.
//!
//! The cost is minimised by BFGS (argmin's, More–Thuente line search,
//! analytic gradient from the model's hand Jacobian) from random restarts
//! drawn uniformly inside the offset box `|oᵢ| ≤ αᵢ`, as in the thesis.
//! Beyond the thesis, [`calibrate`] says whether the answer can be trusted
//! ([`Trust`]): another minimum almost as good and more than
//! [`CalibConfig::distinct_rad`] away means the measurements do not tell
//! the two apart; a best cost far above its χ² expectation means they
//! contradict the model; a Gauss–Newton covariance with a 1-σ above
//! [`CalibConfig::max_std_rad`] means an offset is barely observed.
//!
//! ```
//! use amb_hw::{JointKind, JointLimits};
//! use amb_homing::calib::{calibrate, CalibConfig, HandMeasurement};
//! use amb_kinid::{ChainSide, KinematicModel, ModelJoint};
//! use glam::{DAffine3, DVec3};
//! // A 2-joint arm; the true offsets are (0.1, −0.2) rad.
//! let joint = |name: &str, axis: DVec3, point: DVec3| ModelJoint {
//!     name: name.into(), kind: JointKind::Revolute, axis, point, side: ChainSide::Hand,
//!     zero: 0.0, limits: JointLimits { lower: -2.0, upper: 2.0, max_speed: 1.0 },
//!     axis_std_rad: 0.0, point_std_m: 0.0,
//! };
//! let model = KinematicModel::new(
//!     vec![joint("a", DVec3::Y, DVec3::new(0.0, 0.0, 0.6)), joint("b", DVec3::X, DVec3::new(0.1, 0.0, 0.6))],
//!     DAffine3::from_translation(DVec3::new(0.25, 0.05, 0.6)),
//! )?;
//! let truth = [0.1, -0.2];
//! let measurements: Vec<HandMeasurement> = [[0.0, 0.0], [0.2, 0.1], [-0.1, 0.3]]
//!     .iter()
//!     .map(|e| HandMeasurement {
//!         readings: e.to_vec(),
//!         camera_from_hand: model.forward(&[e[0] + truth[0], e[1] + truth[1]]).unwrap(),
//!     })
//!     .collect();
//! let fit = calibrate(&model, &measurements, &[None, None], &[0.4, 0.4], &CalibConfig::default())?;
//! assert!(fit.trust.is_trusted());
//! assert!((fit.offsets[0] - 0.1).abs() < 1e-5 && (fit.offsets[1] + 0.2).abs() < 1e-5);
//! # Ok::<(), amb_homing::HomingError>(())
//! ```

use amb_kinid::KinematicModel;
use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::BFGS;
use glam::{DAffine3, DMat3, DVec3};
use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::HomingError;

/// One measurement of the hand: encoder readings `θₖ` (rad or m, in the
/// kinematic model's joint order) and the measured hand pose `xₖ` in the
/// camera frame (the model's hand frame).
#[derive(Clone, Debug, PartialEq)]
pub struct HandMeasurement {
    /// Encoder readings θₖ, model joint order (rad or m).
    pub readings: Vec<f64>,
    /// Measured camera_from_hand xₖ (m).
    pub camera_from_hand: DAffine3,
}

/// Parameters of [`calibrate`].
#[derive(Clone, Debug, PartialEq)]
pub struct CalibConfig {
    /// σ_p, position noise of a measurement (m): weighs the position term.
    pub position_sigma_m: f64,
    /// σ_R, orientation noise of a measurement (rad): weighs the
    /// orientation term.
    pub rotation_sigma_rad: f64,
    /// BFGS runs from random starts in the offset box (the first starts at
    /// zero offsets). Thesis: "random restarts".
    pub restarts: usize,
    /// BFGS iteration cap per run.
    pub max_iterations: u64,
    /// Two minima farther apart than this in any offset (rad or m) are
    /// distinct.
    pub distinct_rad: f64,
    /// A distinct minimum whose cost is within this of the best one
    /// (χ² units) makes the answer ambiguous ([`Trust::Ambiguous`]).
    pub ambiguity_margin: f64,
    /// The best cost may exceed its χ² expectation (6K minus the free
    /// offsets) by at most this factor ([`Trust::PoorFit`] beyond).
    pub max_cost_ratio: f64,
    /// Largest Gauss–Newton 1-σ of any free offset (rad or m) that is
    /// trusted ([`Trust::IllConditioned`] beyond).
    pub max_std_rad: f64,
    /// Cauchy scale c² of [`find_outliers`]'s robust cost (χ² units): a
    /// measurement's pull fades beyond a term of about c².
    pub cauchy_c2: f64,
    /// [`find_outliers`] flags a measurement whose term exceeds this
    /// (χ² units, scaled by the inliers' noise; default 22.46, the 99.9%
    /// point of a χ² with 6 degrees of freedom).
    pub outlier_chi2: f64,
    /// Seed of the restarts.
    pub seed: u64,
}

impl Default for CalibConfig {
    fn default() -> Self {
        Self {
            position_sigma_m: 0.002,
            rotation_sigma_rad: 0.5f64.to_radians(),
            restarts: 16,
            max_iterations: 200,
            distinct_rad: 1f64.to_radians(),
            ambiguity_margin: 25.0,
            max_cost_ratio: 10.0,
            max_std_rad: 0.5f64.to_radians(),
            cauchy_c2: 25.0,
            outlier_chi2: 22.46,
            seed: 0,
        }
    }
}

impl CalibConfig {
    fn validate(&self) -> Result<(), HomingError> {
        let positive = |field, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(HomingError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    reason: "must be finite and > 0",
                })
            }
        };
        positive("CalibConfig::position_sigma_m", self.position_sigma_m)?;
        positive("CalibConfig::rotation_sigma_rad", self.rotation_sigma_rad)?;
        positive("CalibConfig::distinct_rad", self.distinct_rad)?;
        positive("CalibConfig::ambiguity_margin", self.ambiguity_margin)?;
        positive("CalibConfig::max_cost_ratio", self.max_cost_ratio)?;
        positive("CalibConfig::max_std_rad", self.max_std_rad)?;
        positive("CalibConfig::cauchy_c2", self.cauchy_c2)?;
        positive("CalibConfig::outlier_chi2", self.outlier_chi2)?;
        if self.restarts == 0 || self.max_iterations == 0 {
            return Err(HomingError::InvalidConfig {
                field: "CalibConfig::restarts / max_iterations",
                value: format!("{} / {}", self.restarts, self.max_iterations),
                reason: "must be ≥ 1",
            });
        }
        Ok(())
    }
}

/// Whether a calibration can be trusted, and if not, why (with figures).
#[derive(Clone, Debug, PartialEq)]
pub enum Trust {
    /// One minimum explains the measurements as well as their noise allows,
    /// and every offset is well observed.
    Trusted,
    /// Another minimum, `distance_rad` away (largest offset difference),
    /// costs only `cost − best` more.
    Ambiguous {
        /// Cost of the competing minimum (χ² units).
        cost: f64,
        /// Largest offset difference to the best minimum (rad or m).
        distance_rad: f64,
    },
    /// The best cost is `ratio` times its χ² expectation: the measurements
    /// contradict the model (a bad measurement, or a wrong model).
    PoorFit {
        /// Best cost over its expectation.
        ratio: f64,
    },
    /// Offset `joint` (model order) has a 1-σ of `std_rad`.
    IllConditioned {
        /// Model joint index.
        joint: usize,
        /// Its Gauss–Newton 1-σ (rad or m).
        std_rad: f64,
    },
}

impl Trust {
    /// `true` for [`Trust::Trusted`].
    pub fn is_trusted(&self) -> bool {
        matches!(self, Trust::Trusted)
    }
}

/// The result of [`calibrate`].
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Offsets o (rad or m, model joint order): true = encoder + o. Known
    /// offsets are passed through.
    pub offsets: Vec<f64>,
    /// Gauss–Newton 1-σ of each offset (0 for known ones), from the
    /// inverse of JᵀJ at the optimum, scaled by the fit's residual variance
    /// when that exceeds 1.
    pub std: Vec<f64>,
    /// Cost of eq. 5.3 at the optimum (χ² units).
    pub cost: f64,
    /// Its expectation, 6K minus the number of free offsets.
    pub expected_cost: f64,
    /// RMS position residual over the measurements (m).
    pub rms_position_m: f64,
    /// RMS orientation residual over the measurements (rad).
    pub rms_rotation_rad: f64,
    /// Whether the answer can be trusted.
    pub trust: Trust,
    /// Distinct minima found by the restarts (1 for a unique answer).
    pub minima: usize,
    /// BFGS runs made.
    pub runs: usize,
}

/// The calibration problem with the free offsets as parameters (cheap to
/// clone: argmin takes it by value).
#[derive(Clone)]
struct Problem<'a> {
    model: &'a KinematicModel,
    measurements: &'a [HandMeasurement],
    /// Model index of each parameter.
    free: Vec<usize>,
    /// Offsets with the free ones at zero.
    base: Vec<f64>,
    wp: f64,
    wr: f64,
    /// Cauchy scale c² (χ² units) of [`find_outliers`]'s robust cost
    /// `Σₖ c² ln(1 + eₖ/c²)`; `None` for eq. 5.3's plain sum.
    robust_c2: Option<f64>,
}

impl Problem<'_> {
    fn offsets(&self, x: &[f64]) -> Vec<f64> {
        let mut o = self.base.clone();
        for (&i, &v) in self.free.iter().zip(x) {
            o[i] = v;
        }
        o
    }

    fn shifted(&self, m: &HandMeasurement, o: &[f64]) -> Vec<f64> {
        m.readings.iter().zip(o).map(|(e, o)| e + o).collect()
    }

    /// Cost and gradient (with respect to the free offsets).
    fn evaluate(&self, x: &[f64], want_grad: bool) -> Result<(f64, Vec<f64>), HomingError> {
        let o = self.offsets(x);
        let mut cost = 0.0;
        let mut grad = vec![0.0; self.free.len()];
        for m in self.measurements {
            let q = self.shifted(m, &o);
            let pose = self.model.forward(&q)?;
            let dp = pose.translation - m.camera_from_hand.translation;
            let r_hat = pose.matrix3;
            let r_meas = m.camera_from_hand.matrix3;
            let dr = r_hat - r_meas;
            let e = self.wp * dp.length_squared() + 0.5 * self.wr * frobenius2(dr);
            // Cauchy: ρ(e) = c² ln(1 + e/c²), ρ'(e) = 1 / (1 + e/c²).
            let (rho, weight) = match self.robust_c2 {
                Some(c2) => (c2 * (e / c2).ln_1p(), 1.0 / (1.0 + e / c2)),
                None => (e, 1.0),
            };
            cost += rho;
            if want_grad {
                let j = self.model.hand_jacobian(&q)?;
                for (g, &i) in grad.iter_mut().zip(&self.free) {
                    let omega = DVec3::new(j[(0, i)], j[(1, i)], j[(2, i)]);
                    let lin = DVec3::new(j[(3, i)], j[(4, i)], j[(5, i)]);
                    // d|p̂ − p|² = 2 (p̂ − p)·ṗ;  d|R̂ − R|² = −2 ⟨R, [ω]× R̂⟩.
                    let d_rot = skew(omega) * r_hat;
                    *g += weight * (2.0 * self.wp * dp.dot(lin) - self.wr * inner(r_meas, d_rot));
                }
            }
        }
        Ok((cost, grad))
    }

    /// Eq. 5.3's term of each measurement at `x` (χ² units).
    fn terms(&self, x: &[f64]) -> Result<Vec<f64>, HomingError> {
        let o = self.offsets(x);
        self.measurements
            .iter()
            .map(|m| {
                let pose = self.model.forward(&self.shifted(m, &o))?;
                let dp = pose.translation - m.camera_from_hand.translation;
                let dr = pose.matrix3 - m.camera_from_hand.matrix3;
                Ok(self.wp * dp.length_squared() + 0.5 * self.wr * frobenius2(dr))
            })
            .collect()
    }

    /// Stacked whitened residuals (position 3, rotation 3 per measurement)
    /// and their Jacobian with respect to the free offsets, for the
    /// Gauss–Newton covariance.
    fn residuals(&self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), HomingError> {
        let o = self.offsets(x);
        let n = self.measurements.len();
        let mut r = DVector::zeros(6 * n);
        let mut jac = DMatrix::zeros(6 * n, self.free.len());
        let (sp, sr) = (self.wp.sqrt(), self.wr.sqrt());
        for (k, m) in self.measurements.iter().enumerate() {
            let q = self.shifted(m, &o);
            let pose = self.model.forward(&q)?;
            let dp = pose.translation - m.camera_from_hand.translation;
            let rot = rotation_vector(pose.matrix3 * m.camera_from_hand.matrix3.transpose());
            let j = self.model.hand_jacobian(&q)?;
            for a in 0..3 {
                r[6 * k + a] = sp * dp[a];
                r[6 * k + 3 + a] = sr * rot[a];
                for (c, &i) in self.free.iter().enumerate() {
                    jac[(6 * k + a, c)] = sp * j[(3 + a, i)];
                    jac[(6 * k + 3 + a, c)] = sr * j[(a, i)];
                }
            }
        }
        Ok((r, jac))
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> Result<f64, argmin::core::Error> {
        Ok(self.evaluate(x, false)?.0)
    }
}

impl Gradient for Problem<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, x: &Self::Param) -> Result<Vec<f64>, argmin::core::Error> {
        Ok(self.evaluate(x, true)?.1)
    }
}

/// Solves eq. 5.3 (see the module docs). `known[i]` fixes the offset of
/// model joint `i` (e.g. the neck, homed on the marker board first); the
/// others are estimated inside `|oᵢ| ≤ alpha[i]` (restarts are drawn there;
/// a minimum outside the box by more than `distinct_rad` is discarded as
/// physically impossible).
///
/// # Errors
/// [`HomingError::InvalidInput`] for no measurements, mismatched lengths,
/// non-finite values or no free offset; [`HomingError::InvalidConfig`];
/// model errors. A calibration that is not trustworthy is not an error:
/// see [`Calibration::trust`].
pub fn calibrate(
    model: &KinematicModel,
    measurements: &[HandMeasurement],
    known: &[Option<f64>],
    alpha: &[f64],
    config: &CalibConfig,
) -> Result<Calibration, HomingError> {
    let problem = checked_problem(model, measurements, known, alpha, config, None)?;
    let free = problem.free.clone();
    let n = model.len();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(config.seed);
    let mut minima: Vec<(f64, Vec<f64>)> = Vec::new();
    let mut runs = 0;
    for run in 0..config.restarts {
        let start: Vec<f64> = free
            .iter()
            .map(|&i| {
                if run == 0 || alpha[i] == 0.0 {
                    0.0
                } else {
                    rng.random_range(-alpha[i]..=alpha[i])
                }
            })
            .collect();
        runs += 1;
        let Some((cost, x)) = bfgs(&problem, start, config.max_iterations) else {
            continue;
        };
        // Outside the box: the joint cannot have been powered on there.
        if free
            .iter()
            .zip(&x)
            .any(|(&i, v)| v.abs() > alpha[i] + config.distinct_rad)
        {
            continue;
        }
        match minima
            .iter_mut()
            .find(|(_, y)| max_abs_diff(y, &x) <= config.distinct_rad)
        {
            Some(m) if cost < m.0 => *m = (cost, x),
            Some(_) => {}
            None => minima.push((cost, x)),
        }
    }
    minima.sort_by(|a, b| a.0.total_cmp(&b.0));
    let Some((best_cost, best)) = minima.first().cloned() else {
        return Err(HomingError::NotUnique {
            reason: format!("none of {runs} BFGS runs converged inside the offset box"),
        });
    };

    let (r, jac) = problem.residuals(&best)?;
    let expected = (6 * measurements.len()).saturating_sub(free.len()).max(1) as f64;
    let variance = (best_cost / expected).max(1.0);
    let info = jac.transpose() * &jac;
    let cov = info.clone().try_inverse();
    let mut std = vec![0.0; n];
    let mut ill = None;
    match &cov {
        Some(c) => {
            for (col, &i) in free.iter().enumerate() {
                let s = (c[(col, col)].max(0.0) * variance).sqrt();
                std[i] = s;
                if !(s <= config.max_std_rad) && ill.is_none() {
                    ill = Some((i, s));
                }
            }
        }
        None => ill = Some((free[0], f64::INFINITY)),
    }
    let (mut sp2, mut sr2) = (0.0, 0.0);
    let m = measurements.len();
    for k in 0..m {
        for a in 0..3 {
            sp2 += (r[6 * k + a] * config.position_sigma_m).powi(2);
            sr2 += (r[6 * k + 3 + a] * config.rotation_sigma_rad).powi(2);
        }
    }
    let runner_up = minima
        .iter()
        .skip(1)
        .find(|(c, _)| *c <= best_cost + config.ambiguity_margin);
    let ratio = best_cost / expected;
    let trust = if let Some((cost, x)) = runner_up {
        Trust::Ambiguous {
            cost: *cost,
            distance_rad: max_abs_diff(x, &best),
        }
    } else if ratio > config.max_cost_ratio {
        Trust::PoorFit { ratio }
    } else if let Some((joint, std_rad)) = ill {
        Trust::IllConditioned { joint, std_rad }
    } else {
        Trust::Trusted
    };
    Ok(Calibration {
        offsets: problem.offsets(&best),
        std,
        cost: best_cost,
        expected_cost: expected,
        rms_position_m: (sp2 / m as f64).sqrt(),
        rms_rotation_rad: (sr2 / m as f64).sqrt(),
        trust,
        minima: minima.len(),
        runs,
    })
}

/// Checks the inputs of [`calibrate`] and [`find_outliers`] and builds the
/// problem.
fn checked_problem<'a>(
    model: &'a KinematicModel,
    measurements: &'a [HandMeasurement],
    known: &[Option<f64>],
    alpha: &[f64],
    config: &CalibConfig,
    robust_c2: Option<f64>,
) -> Result<Problem<'a>, HomingError> {
    config.validate()?;
    let n = model.len();
    let bad = |reason: String| HomingError::InvalidInput {
        stage: "offset calibration",
        reason,
    };
    if measurements.is_empty() {
        return Err(bad("no measurements".into()));
    }
    if known.len() != n || alpha.len() != n {
        return Err(bad(format!(
            "{} known offsets and {} α for {n} model joints",
            known.len(),
            alpha.len()
        )));
    }
    if alpha.iter().any(|a| !(a.is_finite() && *a >= 0.0)) {
        return Err(bad("every α must be finite and ≥ 0".into()));
    }
    for (k, m) in measurements.iter().enumerate() {
        if m.readings.len() != n || m.readings.iter().any(|v| !v.is_finite()) {
            return Err(bad(format!(
                "measurement {k}: {} readings (all finite) for {n} joints",
                m.readings.len()
            )));
        }
        if !(m.camera_from_hand.matrix3.is_finite() && m.camera_from_hand.translation.is_finite()) {
            return Err(bad(format!("measurement {k}: pose is not finite")));
        }
    }
    let free: Vec<usize> = (0..n).filter(|&i| known[i].is_none()).collect();
    if free.is_empty() {
        return Err(bad("every offset is known: nothing to calibrate".into()));
    }
    let base: Vec<f64> = known.iter().map(|k| k.unwrap_or(0.0)).collect();
    if base.iter().any(|v| !v.is_finite()) {
        return Err(bad("a known offset is not finite".into()));
    }
    Ok(Problem {
        model,
        measurements,
        free,
        base,
        wp: config.position_sigma_m.powi(-2),
        wr: config.rotation_sigma_rad.powi(-2),
        robust_c2,
    })
}

/// What [`find_outliers`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Outliers {
    /// The robust fit's offsets (rad or m, model joint order).
    pub offsets: Vec<f64>,
    /// Eq. 5.3's term of each measurement at those offsets (χ² units;
    /// about 6 for a measurement as noisy as σ_p, σ_R say).
    pub terms: Vec<f64>,
    /// The threshold the terms were held to (χ² units):
    /// [`CalibConfig::outlier_chi2`] times the inliers' noise scale
    /// `max(1, median term / 5.35)` (5.35 is the median of a χ² with 6
    /// degrees of freedom).
    pub threshold: f64,
    /// Indices of the measurements whose term exceeds it, ascending.
    pub outliers: Vec<usize>,
}

/// Beyond the thesis: the measurements that contradict the others, found by
/// a robust version of eq. 5.3, `Σₖ c² ln(1 + eₖ/c²)` (Cauchy's loss on
/// each measurement's term eₖ, c² = [`CalibConfig::cauchy_c2`]), minimised
/// by BFGS from the same random restarts as [`calibrate`]. A tracker that
/// slipped during a move (a hand pose off by centimetres and degrees) pulls
/// a least-squares fit far from the truth, and with two such measurements
/// no leave-one-out fit is good either; the robust fit ignores them, and
/// their terms at its optimum stand out. Calibrate again without them.
///
/// # Errors
/// As [`calibrate`]; [`HomingError::NotUnique`] when no run converges
/// inside the offset box.
pub fn find_outliers(
    model: &KinematicModel,
    measurements: &[HandMeasurement],
    known: &[Option<f64>],
    alpha: &[f64],
    config: &CalibConfig,
) -> Result<Outliers, HomingError> {
    let problem = checked_problem(
        model,
        measurements,
        known,
        alpha,
        config,
        Some(config.cauchy_c2),
    )?;
    let free = problem.free.clone();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(config.seed);
    let mut best: Option<(f64, Vec<f64>)> = None;
    for run in 0..config.restarts {
        let start: Vec<f64> = free
            .iter()
            .map(|&i| {
                if run == 0 || alpha[i] == 0.0 {
                    0.0
                } else {
                    rng.random_range(-alpha[i]..=alpha[i])
                }
            })
            .collect();
        let Some((cost, x)) = bfgs(&problem, start, config.max_iterations) else {
            continue;
        };
        let inside = free
            .iter()
            .zip(&x)
            .all(|(&i, v)| v.abs() <= alpha[i] + config.distinct_rad);
        if inside && best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, x));
        }
    }
    let Some((_, x)) = best else {
        return Err(HomingError::NotUnique {
            reason: format!(
                "none of {} robust BFGS runs converged inside the offset box",
                config.restarts
            ),
        });
    };
    let terms = problem.terms(&x)?;
    let mut sorted = terms.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let threshold = config.outlier_chi2 * (median / CHI2_6_MEDIAN).max(1.0);
    let outliers = (0..terms.len()).filter(|&k| terms[k] > threshold).collect();
    Ok(Outliers {
        offsets: problem.offsets(&x),
        terms,
        threshold,
        outliers,
    })
}

/// Median of a χ² distribution with 6 degrees of freedom.
const CHI2_6_MEDIAN: f64 = 5.348;

/// log det of the information `JᵀJ` (whitened as in [`calibrate`]) that
/// measurements at encoder readings `readings` (model order) would give
/// about the free offsets (`known[i]` `None`), evaluated at offsets
/// `offsets`: the D-optimality score used to choose where to measure next
/// (larger is better; `-inf` when some offset is not observed).
///
/// # Errors
/// [`HomingError::InvalidInput`] for mismatched lengths; model errors.
pub fn log_det_information(
    model: &KinematicModel,
    readings: &[Vec<f64>],
    offsets: &[f64],
    known: &[Option<f64>],
    config: &CalibConfig,
) -> Result<f64, HomingError> {
    let n = model.len();
    if offsets.len() != n || known.len() != n || readings.iter().any(|r| r.len() != n) {
        return Err(HomingError::InvalidInput {
            stage: "pose design",
            reason: format!("offsets, known and every reading need {n} entries"),
        });
    }
    let measurements: Vec<HandMeasurement> = readings
        .iter()
        .map(|r| HandMeasurement {
            readings: r.clone(),
            camera_from_hand: DAffine3::IDENTITY,
        })
        .collect();
    let free: Vec<usize> = (0..n).filter(|&i| known[i].is_none()).collect();
    let problem = Problem {
        model,
        measurements: &measurements,
        free: free.clone(),
        base: offsets.to_vec(),
        wp: config.position_sigma_m.powi(-2),
        wr: config.rotation_sigma_rad.powi(-2),
        robust_c2: None,
    };
    let x: Vec<f64> = free.iter().map(|&i| offsets[i]).collect();
    let (_, jac) = problem.residuals(&x)?;
    let info = jac.transpose() * jac;
    Ok(match info.cholesky() {
        Some(c) => 2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>(),
        None => f64::NEG_INFINITY,
    })
}

/// One BFGS run from `start`: the final cost and parameters, or `None` if
/// the run failed or ended on a non-finite cost.
fn bfgs(problem: &Problem<'_>, start: Vec<f64>, max_iterations: u64) -> Option<(f64, Vec<f64>)> {
    let dim = start.len();
    let identity: Vec<Vec<f64>> = (0..dim)
        .map(|r| (0..dim).map(|c| if r == c { 1e-4 } else { 0.0 }).collect())
        .collect();
    let solver = BFGS::new(MoreThuenteLineSearch::new())
        .with_tolerance_grad(1e-8)
        .ok()?
        .with_tolerance_cost(1e-12)
        .ok()?;
    let result = Executor::new(problem.clone(), solver)
        .configure(|state| {
            state
                .param(start)
                .inv_hessian(identity)
                .max_iters(max_iterations)
        })
        .run()
        .ok()?;
    let state = result.state();
    let cost = state.get_best_cost();
    let x = state.get_best_param()?.clone();
    cost.is_finite().then_some((cost, x))
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn frobenius2(m: DMat3) -> f64 {
    m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()
}

fn inner(a: DMat3, b: DMat3) -> f64 {
    a.x_axis.dot(b.x_axis) + a.y_axis.dot(b.y_axis) + a.z_axis.dot(b.z_axis)
}

fn skew(w: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, w.z, -w.y),
        DVec3::new(-w.z, 0.0, w.x),
        DVec3::new(w.y, -w.x, 0.0),
    )
}

/// The rotation vector (axis × angle, rad) of a rotation matrix.
pub(crate) fn rotation_vector(r: DMat3) -> DVec3 {
    let q = glam::DQuat::from_mat3(&r).normalize();
    let (axis, angle) = q.to_axis_angle();
    let angle = if angle > std::f64::consts::PI {
        angle - std::f64::consts::TAU
    } else {
        angle
    };
    if angle.abs() < 1e-15 {
        DVec3::ZERO
    } else {
        axis * angle
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skew_is_the_cross_product() {
        let w = DVec3::new(0.3, -1.2, 0.7);
        let v = DVec3::new(-0.4, 0.5, 2.0);
        assert!((skew(w) * v - w.cross(v)).length() < 1e-15);
    }

    #[test]
    fn rotation_vector_inverts_axis_angle() {
        let v = DVec3::new(0.2, -0.5, 0.9);
        let r = DMat3::from_axis_angle(v.normalize(), v.length());
        assert!((rotation_vector(r) - v).length() < 1e-12);
        assert_eq!(rotation_vector(DMat3::IDENTITY), DVec3::ZERO);
    }
}
