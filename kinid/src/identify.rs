//! Identifying a joint's axis from the tracked motion of the hand (thesis
//! 4.2.4, eq. 4.13–4.19, and beyond it).
//!
//! The thesis screw-decomposes one transform per joint: the motion of the
//! hand from where it is first seen to where tracking is lost. Here every
//! tracked pose of a sweep is used. Each sample k pairs the encoder change
//! `Δ_k` (known gear ratio: radians or metres) with the tracked pose
//! `P_k = camera_from_hand_k`; a revolute joint predicts
//! `P_k = exp(ξ Δ_k) · P_ref` with the unit twist `ξ = [ω, −ω × q]` of its
//! axis (direction `ω`, point `q`), a prismatic one `ξ = [0, d]`, and
//! `P_ref` the pose at Δ = 0. No sample is special: the reference pose is
//! estimated with the axis, so the noise of the first frame does not bias
//! every motion.
//!
//! 1. A linear fit of the twist to the motions from the sample nearest
//!    Δ = 0, `ξ̂ = Σ log(P_k P_0⁻¹) Δ_k / Σ Δ_k²`, with no constraint, gives
//!    the screw of the whole sweep: its rotation per encoder unit `|ω̂|`
//!    (≈ 1 for a revolute joint with the right gear ratio, ≈ 0 for a
//!    prismatic one) classifies the joint (eq. 4.13–4.17 in least-squares
//!    form); its pitch is reported ([`AxisFit::pitch`]), not tested.
//! 2. Gauss–Newton on `Σ_k ‖log(exp(−ξ Δ_k) P_k P_ref⁻¹)‖²_W` over the
//!    constrained twist (2 parameters of direction, 2 of position) and the
//!    reference pose (6), with `W` the inverse residual variances of
//!    rotation and translation estimated from the residuals themselves,
//!    refines the axis and gives its covariance, the axis block of
//!    `(JᵀWJ)⁻¹`. With the tracker's information matrix of every pose
//!    ([`fit_axis_weighted`], what the bootstrap uses), `W_k` is that
//!    matrix times one scale estimated from the whitened residuals, so
//!    that the directions the view barely constrains (rotation about the
//!    line of sight of a hand seen face-on) do not tilt the axis: on the
//!    simulated 7-DOF arm, seed 0, joint2 went from 0.195° to 0.114° and
//!    joint4 from 0.201° to 0.114°.
//!
//! Motions are expressed about the hand's centre (conjugated by a
//! translation) so that the rotation and translation errors of the
//! tracker, which are small and nearly independent about the hand, stay
//! so in the fit.
//!
//! ```
//! use amb_kinid::identify::{fit_axis, FitConfig};
//! use amb_hw::JointKind;
//! use amb_screw::Screw;
//! use glam::DVec3;
//! // A revolute joint about y through (0.1, 0, 0.6), swept by ±20°, with
//! // the hand at the identity pose at Δ = 0.
//! let (axis, point) = (DVec3::Y, DVec3::new(0.1, 0.0, 0.6));
//! let samples: Vec<(f64, glam::DAffine3)> = (-20..=20)
//!     .map(|d| {
//!         let delta = (d as f64).to_radians();
//!         let m = Screw::new(axis, point, delta, 0.0).unwrap().to_transform().to_affine();
//!         (delta, m)
//!     })
//!     .collect();
//! let fit = fit_axis("elbow", JointKind::Revolute, &samples, DVec3::new(0.0, 0.0, 0.7), &FitConfig::default())?;
//! assert!(fit.axis.angle_between(axis) < 1e-9);
//! assert!((fit.point - point).length() < 1e-9);
//! # Ok::<(), amb_kinid::KinidError>(())
//! ```

use amb_hw::JointKind;
use amb_screw::{RigidTransform, Twist};
use glam::{DAffine3, DVec3};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, SymmetricEigen, Vector6};

use crate::KinidError;

/// Parameters of [`fit_axis`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Smallest encoder span `max Δ − min Δ` of a sweep (rad for revolute,
    /// m for prismatic) that determines an axis. Default 5° (thesis: the
    /// range over which the hand stays visible).
    pub min_span_rad: f64,
    /// Same for prismatic joints, metres. Default 0.02 m.
    pub min_span_m: f64,
    /// Fewest samples. Default 5.
    pub min_samples: usize,
    /// Largest relative deviation of the linear fit's rotation per encoder
    /// unit from 1 for a revolute joint (a wrong gear ratio, slipping
    /// tracking, or not a revolute joint). Default 0.1.
    pub max_scale_error: f64,
    /// Largest 1-σ direction uncertainty for a usable axis, radians.
    /// Default 0.5°.
    pub max_axis_std_rad: f64,
    /// Largest 1-σ position uncertainty for a usable axis, metres. Default
    /// 3 mm.
    pub max_point_std_m: f64,
    /// Gauss–Newton iterations. Default 8.
    pub iterations: usize,
    /// A sample whose rotation or translation residual exceeds this many
    /// times the median of the samples fitted so far is an outlier (a
    /// tracking glitch) and is left out of the next fit. Default 4.
    pub outlier_factor: f64,
    /// The first fit uses the samples with `|Δ|` up to this fraction of
    /// the sweep's largest `|Δ|` (nearest the zero reference, where the
    /// hand model was built); the others join when they agree with it.
    /// `1` fits everything at once. Default 0.4.
    pub core_fraction: f64,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            min_span_rad: 5f64.to_radians(),
            min_span_m: 0.02,
            min_samples: 5,
            max_scale_error: 0.1,
            max_axis_std_rad: 0.5f64.to_radians(),
            max_point_std_m: 0.003,
            iterations: 8,
            outlier_factor: 4.0,
            core_fraction: 0.4,
        }
    }
}

/// A joint axis fitted to a sweep, in the camera frame.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisFit {
    /// The joint.
    pub joint: String,
    /// Revolute or prismatic, from the screw (it must agree with the
    /// declared kind).
    pub kind: JointKind,
    /// Unit direction: the observed hand motion for a positive encoder
    /// change is a right-handed rotation about it (revolute) or a
    /// translation along it (prismatic).
    pub axis: DVec3,
    /// Point of the axis closest to the camera origin, metres (zero for a
    /// prismatic joint).
    pub point: DVec3,
    /// 1-σ uncertainty of the direction (largest over the two directions
    /// perpendicular to it), radians. Assumes independent residuals.
    pub axis_std_rad: f64,
    /// 1-σ uncertainty of the axis position perpendicular to it, at the
    /// hand's centre (largest over the two directions), metres.
    pub point_std_m: f64,
    /// Rotation (revolute, rad per rad) or translation (prismatic, m per
    /// m) per encoder unit of the unconstrained linear fit; ≈ 1.
    pub scale: f64,
    /// Translation along the axis per radian of the unconstrained fit,
    /// m/rad (revolute; ≈ 0 for a pure revolute joint).
    pub pitch: f64,
    /// RMS rotation residual of the samples about the fitted axis, radians.
    pub rms_rotation_rad: f64,
    /// RMS translation residual at the hand's centre, metres.
    pub rms_translation_m: f64,
    /// Samples used.
    pub samples: usize,
    /// Samples dropped as outliers before the final fit.
    pub outliers: usize,
    /// Encoder span covered, rad or m.
    pub span: f64,
}

impl AxisFit {
    /// The unit twist `[ω, v]` of the axis in its frame.
    pub fn twist(&self) -> Twist {
        twist_of(self.kind, self.axis, self.point)
    }
}

fn twist_of(kind: JointKind, axis: DVec3, point: DVec3) -> Twist {
    match kind {
        JointKind::Revolute => Twist::new(axis, -axis.cross(point)),
        JointKind::Prismatic => Twist::new(DVec3::ZERO, axis),
    }
}

/// Fits the axis of `joint` to `samples` of (encoder change `Δ_k` from the
/// zero reference, tracked pose `P_k` of the hand in the camera) (see the
/// module docs); `centre` is the hand's centre in the camera, metres,
/// about which the errors are measured.
/// `declared` is the kind the robot reports for the joint.
///
/// # Errors
/// [`KinidError::IllConditionedAxis`] when the sweep is too short or too
/// sparse, its screw is neither a rotation nor a translation per encoder
/// unit of about 1, it disagrees with `declared`, or the fitted axis is
/// more uncertain than the config allows; [`KinidError::InvalidInput`] for
/// non-finite samples or motions that are not rigid.
pub fn fit_axis(
    joint: &str,
    declared: JointKind,
    samples: &[(f64, DAffine3)],
    centre: DVec3,
    config: &FitConfig,
) -> Result<AxisFit, KinidError> {
    let samples: Vec<Sample> = samples
        .iter()
        .map(|&(delta, pose)| Sample {
            delta,
            pose,
            information: None,
        })
        .collect();
    fit_samples(joint, declared, &samples, centre, config)
}

/// [`fit_axis`] with each sample weighted by the tracker's information
/// matrix of its pose (`information[k]` for `samples[k]`, as
/// [`amb_icp::IcpResult::information`]: rotation first, a left
/// perturbation about the camera origin, in m²-based units). The tracker
/// knows which directions of each pose the geometry in view pins down and
/// which it barely does (a rotation about the line of sight of a hand seen
/// mostly face-on); the latter are where an imperfect hand model slides
/// the tracked pose as the view changes, and weighting by the information
/// keeps them from tilting the axis. One scale for the whole sweep is
/// estimated from the whitened residuals.
///
/// # Errors
/// As [`fit_axis`], and [`KinidError::InvalidInput`] when `information`
/// and `samples` differ in length or a matrix is not finite or not
/// positive semi-definite (a singular one is regularised, not refused).
pub fn fit_axis_weighted(
    joint: &str,
    declared: JointKind,
    samples: &[(f64, DAffine3)],
    information: &[Matrix6<f64>],
    centre: DVec3,
    config: &FitConfig,
) -> Result<AxisFit, KinidError> {
    if information.len() != samples.len() {
        return Err(KinidError::InvalidInput {
            stage: "axis fit",
            reason: format!(
                "{} information matrices for {} samples",
                information.len(),
                samples.len()
            ),
        });
    }
    let samples: Vec<Sample> = samples
        .iter()
        .zip(information)
        .map(|(&(delta, pose), info)| Sample {
            delta,
            pose,
            information: Some(*info),
        })
        .collect();
    fit_samples(joint, declared, &samples, centre, config)
}

/// One tracked pose, with the tracker's information matrix when known.
#[derive(Clone, Copy, Debug)]
struct Sample {
    delta: f64,
    pose: DAffine3,
    information: Option<Matrix6<f64>>,
}

fn fit_samples(
    joint: &str,
    declared: JointKind,
    samples: &[Sample],
    centre: DVec3,
    config: &FitConfig,
) -> Result<AxisFit, KinidError> {
    // The samples nearest the zero reference first: the hand model was
    // built there, so those poses are the best tracked (views far from it
    // can show surfaces the model lacks and slide the tracked pose: 0.5°
    // and 1.5 mm 7° into a sweep of the 7-DOF arm's joint4). The whole
    // sweep when the core is too short for a fit.
    if let Some(k) = samples.iter().position(|s| !s.delta.is_finite()) {
        return Err(KinidError::InvalidInput {
            stage: "axis fit",
            reason: format!(
                "sample {k}: encoder change {} is not finite",
                samples[k].delta
            ),
        });
    }
    let reach = samples.iter().map(|s| s.delta.abs()).fold(0.0, f64::max);
    let core: Vec<Sample> = samples
        .iter()
        .filter(|s| s.delta.abs() <= config.core_fraction * reach)
        .copied()
        .collect();
    let (mut fit, mut model, core_residuals) =
        match fit_core(joint, declared, &core, centre, config) {
            Ok(f) => f,
            Err(_) if core.len() < samples.len() => {
                fit_core(joint, declared, samples, centre, config)?
            }
            Err(e) => return Err(e),
        };
    // Then every sample is tested against the fit so far: one whose
    // rotation or translation residual is beyond `outlier_factor` times
    // the median of those the fit used is not a rigid motion about that
    // axis (a tracking glitch or slide) and is left out; twice.
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    // (Floors of 1 µrad and 1 µm: noise-free data has no outliers.)
    let mut mr = median(core_residuals.iter().map(|r| r.0).collect()).max(1e-6);
    let mut mt = median(core_residuals.iter().map(|r| r.1).collect()).max(1e-6);
    for _ in 0..2 {
        let residuals = evaluate(&model, samples, centre)?;
        let keep: Vec<Sample> = samples
            .iter()
            .zip(&residuals)
            .filter(|(_, r)| r.0 <= config.outlier_factor * mr && r.1 <= config.outlier_factor * mt)
            .map(|(s, _)| *s)
            .collect();
        // A refit that fails (e.g. the span shrank below the minimum)
        // leaves the fit so far.
        let Ok((refit, refit_model, used)) = fit_core(joint, declared, &keep, centre, config)
        else {
            break;
        };
        fit = refit;
        fit.outliers = samples.len() - keep.len();
        model = refit_model;
        mr = median(used.iter().map(|r| r.0).collect()).max(1e-6);
        mt = median(used.iter().map(|r| r.1).collect()).max(1e-6);
    }
    if fit.axis_std_rad > config.max_axis_std_rad || fit.point_std_m > config.max_point_std_m {
        return Err(KinidError::IllConditionedAxis {
            joint: joint.to_owned(),
            reason: format!(
                "1-σ uncertainty {:.3}° / {:.2} mm exceeds {:.3}° / {:.2} mm",
                fit.axis_std_rad.to_degrees(),
                fit.point_std_m * 1e3,
                config.max_axis_std_rad.to_degrees(),
                config.max_point_std_m * 1e3
            ),
        });
    }
    Ok(fit)
}

/// A fitted motion model about the hand's centre: the unit twist and the
/// reference pose, both conjugated by the translation to the centre.
#[derive(Clone, Copy, Debug)]
struct MotionModel {
    twist: Twist,
    reference: RigidTransform,
}

/// Each sample's residual rotation (rad) and translation at the hand's
/// centre (m) under `model`.
fn evaluate(
    model: &MotionModel,
    samples: &[Sample],
    centre: DVec3,
) -> Result<Vec<(f64, f64)>, KinidError> {
    let to_c = DAffine3::from_translation(-centre);
    let ref_inv = model.reference.inverse();
    samples
        .iter()
        .enumerate()
        .map(|(k, &Sample { delta, pose, .. })| {
            let p = RigidTransform::from_affine_with_tolerance(to_c * pose, 1e-5).map_err(|e| {
                KinidError::InvalidInput {
                    stage: "axis fit",
                    reason: format!("sample {k}: {e}"),
                }
            })?;
            let e = (model.twist.scaled(-delta).exp()? * p * ref_inv).log();
            Ok((e.omega.length(), e.v.length()))
        })
        .collect()
}

/// One fit (steps 1 and 2 of the module docs) without the uncertainty
/// test, with its motion model and each sample's residual rotation (rad)
/// and translation at the hand's centre (m).
#[allow(clippy::type_complexity)]
fn fit_core(
    joint: &str,
    declared: JointKind,
    samples: &[Sample],
    centre: DVec3,
    config: &FitConfig,
) -> Result<(AxisFit, MotionModel, Vec<(f64, f64)>), KinidError> {
    let ill = |reason: String| KinidError::IllConditionedAxis {
        joint: joint.to_owned(),
        reason,
    };
    if samples.len() < config.min_samples {
        return Err(ill(format!(
            "{} samples, at least {} needed",
            samples.len(),
            config.min_samples
        )));
    }
    if !centre.is_finite() {
        return Err(KinidError::InvalidInput {
            stage: "axis fit",
            reason: format!("hand centre {centre} is not finite"),
        });
    }
    // Poses about the hand's centre: P' = T(−c) P, so that P'_k P'_ref⁻¹
    // is the motion conjugated by T(c).
    let to_c = DAffine3::from_translation(-centre);
    let mut data = Vec::with_capacity(samples.len());
    // With information matrices: each sample's whitening, the upper
    // Cholesky factor U of its information about the hand's centre,
    // Λ' = Aᵀ Λ A with A = [[I, 0], [[c]×, I]] (a left perturbation about
    // the camera origin is [ω, c × ω + v] of one about the centre).
    let weighted = !samples.is_empty() && samples.iter().all(|s| s.information.is_some());
    let cx = Matrix3::new(
        0.0, -centre.z, centre.y, centre.z, 0.0, -centre.x, -centre.y, centre.x, 0.0,
    );
    let mut adj = Matrix6::<f64>::identity();
    adj.fixed_view_mut::<3, 3>(3, 0).copy_from(&cx);
    let mut whiten = Vec::with_capacity(samples.len());
    for (
        k,
        &Sample {
            delta,
            pose,
            information,
        },
    ) in samples.iter().enumerate()
    {
        if weighted && let Some(info) = information {
            let local = adj.transpose() * info * adj;
            let local = (local + local.transpose()) * 0.5;
            if !local.iter().all(|x| x.is_finite()) {
                return Err(KinidError::InvalidInput {
                    stage: "axis fit",
                    reason: format!("sample {k}: the information matrix is not finite"),
                });
            }
            // A view that pins some direction down not at all (a singular
            // or, by rounding, indefinite matrix) gets a ridge of 1e-9 of
            // its mean eigenvalue there instead of failing the fit.
            let ridge = 1e-9 * (local.trace() / 6.0).abs().max(f64::MIN_POSITIVE);
            let Some(chol) = local
                .cholesky()
                .or_else(|| (local + Matrix6::identity() * ridge).cholesky())
            else {
                return Err(KinidError::InvalidInput {
                    stage: "axis fit",
                    reason: format!(
                        "sample {k}: the information matrix is not positive semi-definite"
                    ),
                });
            };
            whiten.push(chol.l().transpose());
        }
        if !delta.is_finite() {
            return Err(KinidError::InvalidInput {
                stage: "axis fit",
                reason: format!("sample {k}: encoder change {delta} is not finite"),
            });
        }
        let p = RigidTransform::from_affine_with_tolerance(to_c * pose, 1e-5).map_err(|e| {
            KinidError::InvalidInput {
                stage: "axis fit",
                reason: format!("sample {k}: {e}"),
            }
        })?;
        data.push((delta, p));
    }
    let (lo, hi) = data
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(d, _)| {
            (lo.min(d), hi.max(d))
        });
    let span = hi - lo;
    let min_span = match declared {
        JointKind::Revolute => config.min_span_rad,
        JointKind::Prismatic => config.min_span_m,
    };
    if span < min_span {
        return Err(ill(format!(
            "the sweep covered {span:.4} encoder units, at least {min_span:.4} needed"
        )));
    }

    // 1. Linear fit of the unconstrained twist, relative to the sample
    // nearest Δ = 0.
    let Some(&(d_ref, p_ref0)) = data.iter().min_by(|a, b| a.0.abs().total_cmp(&b.0.abs())) else {
        return Err(ill("no samples".into()));
    };
    let ref_inv = p_ref0.inverse();
    let (mut sw, mut sv, mut dd) = (DVec3::ZERO, DVec3::ZERO, 0.0);
    for (delta, p) in &data {
        let y = (*p * ref_inv).log();
        let d = delta - d_ref;
        sw += y.omega * d;
        sv += y.v * d;
        dd += d * d;
    }
    let (w, v) = (sw / dd, sv / dd);
    let rot_scale = w.length();
    let kind = if (rot_scale - 1.0).abs() <= config.max_scale_error {
        JointKind::Revolute
    } else if rot_scale <= config.max_scale_error
        && (v.length() - 1.0).abs() <= config.max_scale_error
    {
        JointKind::Prismatic
    } else {
        return Err(ill(format!(
            "the tracked motion is {rot_scale:.3} rad and {:.3} m per encoder unit, \
             neither a rotation nor a translation of 1 per unit (wrong gear ratio or slipping tracking?)",
            v.length()
        )));
    };
    if kind != declared {
        return Err(ill(format!(
            "the robot declares it {declared:?} but its motion is {kind:?} ({rot_scale:.3} rad per unit)"
        )));
    }
    let (scale, pitch, axis0, point0) = match kind {
        JointKind::Revolute => {
            let axis = w / rot_scale;
            // v = −ω×q + p ω  ⇒  q⊥ = ω×v/|ω|², pitch = ω·v/|ω|².
            let q = w.cross(v) / (rot_scale * rot_scale);
            (rot_scale, w.dot(v) / (rot_scale * rot_scale), axis, q)
        }
        JointKind::Prismatic => (v.length(), 0.0, v.normalize(), DVec3::ZERO),
    };
    // The reference pose (at Δ = 0) implied by the linear fit.
    let mut p_ref = twist_of(kind, axis0, point0).scaled(-d_ref).exp()? * p_ref0;

    // 2. Gauss–Newton over the constrained twist and the reference pose,
    // weighted by the residual variances: P_k = exp(ξ Δ_k) · P_ref.
    let mut axis = axis0;
    let mut point = point0;
    let mut sigma = (1e-3f64, 1e-3f64);
    let n_axis = match kind {
        JointKind::Revolute => 4,
        JointKind::Prismatic => 2,
    };
    let n_par = n_axis + 6;
    let mut cov = DMatrix::<f64>::identity(n_par, n_par);
    for iteration in 0..config.iterations.max(1) {
        let (b1, b2) = axis.any_orthonormal_pair();
        let params_to = |p: &[f64]| -> Result<(DVec3, DVec3, RigidTransform), KinidError> {
            let a = (axis + b1 * p[0] + b2 * p[1]).normalize();
            let q = if n_axis == 4 {
                point + b1 * p[2] + b2 * p[3]
            } else {
                DVec3::ZERO
            };
            let r = &p[n_axis..n_axis + 6];
            let dref = Twist::new(DVec3::new(r[0], r[1], r[2]), DVec3::new(r[3], r[4], r[5]));
            Ok((a, q, dref.exp()? * p_ref))
        };
        let residuals = |p: &[f64], sigma: (f64, f64)| -> Result<Vec<f64>, KinidError> {
            let (a, q, reference) = params_to(p)?;
            let xi = twist_of(kind, a, q);
            let ref_inv = reference.inverse();
            let mut r = Vec::with_capacity(6 * data.len());
            if weighted {
                // The left error of each pose, whitened by its information.
                for ((delta, pose), u) in data.iter().zip(&whiten) {
                    let e = (*pose * (xi.scaled(*delta).exp()? * reference).inverse()).log();
                    let w = u * Vector6::new(e.omega.x, e.omega.y, e.omega.z, e.v.x, e.v.y, e.v.z);
                    r.extend(w.iter().map(|x| x / sigma.0));
                }
                return Ok(r);
            }
            for (delta, pose) in &data {
                let e = (xi.scaled(-*delta).exp()? * *pose * ref_inv).log();
                r.extend_from_slice(&[
                    e.omega.x / sigma.0,
                    e.omega.y / sigma.0,
                    e.omega.z / sigma.0,
                    e.v.x / sigma.1,
                    e.v.y / sigma.1,
                    e.v.z / sigma.1,
                ]);
            }
            Ok(r)
        };
        let zero = vec![0.0; n_par];
        // Residual variances at the current estimate (unweighted), with the
        // parameters' degrees of freedom taken out.
        if iteration < 3 {
            let r0 = residuals(&zero, (1.0, 1.0))?;
            let dof = ((6 * data.len()) as f64 - n_par as f64).max(1.0) / 2.0;
            let (mut sr, mut st) = (0.0, 0.0);
            for c in r0.chunks_exact(6) {
                sr += c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
                st += c[3] * c[3] + c[4] * c[4] + c[5] * c[5];
            }
            // A floor keeps noise-free data finite: 1e-9 rad, 1e-9 m.
            sigma = if weighted {
                // One scale: the whitened residuals' RMS.
                let s = ((sr + st) / (2.0 * dof)).sqrt().max(1e-9);
                (s, s)
            } else {
                ((sr / dof).sqrt().max(1e-9), (st / dof).sqrt().max(1e-9))
            };
        }
        let r0 = DVector::from_vec(residuals(&zero, sigma)?);
        let mut jac = DMatrix::<f64>::zeros(r0.len(), n_par);
        for j in 0..n_par {
            let h = 1e-7;
            let mut p = zero.clone();
            p[j] = h;
            let rp = DVector::from_vec(residuals(&p, sigma)?);
            p[j] = -h;
            let rm = DVector::from_vec(residuals(&p, sigma)?);
            jac.set_column(j, &((rp - rm) / (2.0 * h)));
        }
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * &r0;
        let Some(chol) = jtj.cholesky() else {
            return Err(ill("the normal equations are singular".into()));
        };
        let step = -chol.solve(&jtr);
        let (a, q, reference) = params_to(step.as_slice())?;
        axis = a;
        point = q;
        p_ref = reference;
        cov = chol.inverse();
        if step.norm() < 1e-12 {
            break;
        }
    }
    let largest =
        |m: nalgebra::Matrix2<f64>| SymmetricEigen::new(m).eigenvalues.max().max(0.0).sqrt();
    let block = |i: usize| {
        nalgebra::Matrix2::new(
            cov[(i, i)],
            cov[(i, i + 1)],
            cov[(i + 1, i)],
            cov[(i + 1, i + 1)],
        )
    };
    let axis_std_rad = largest(block(0));
    let point_std_m = if n_axis == 4 { largest(block(2)) } else { 0.0 };
    // Final residuals, unweighted.
    let xi = twist_of(kind, axis, point);
    let ref_inv = p_ref.inverse();
    let (mut sr, mut st) = (0.0, 0.0);
    let mut residuals = Vec::with_capacity(data.len());
    for (delta, pose) in &data {
        let e = (xi.scaled(-*delta).exp()? * *pose * ref_inv).log();
        sr += e.omega.length_squared();
        st += e.v.length_squared();
        residuals.push((e.omega.length(), e.v.length()));
    }
    let n = data.len() as f64;
    let model = MotionModel {
        twist: xi,
        reference: p_ref,
    };
    // Back to the camera frame; the point closest to its origin.
    let point = match kind {
        JointKind::Revolute => {
            let q = point + centre;
            q - axis * q.dot(axis)
        }
        JointKind::Prismatic => DVec3::ZERO,
    };
    Ok((
        AxisFit {
            joint: joint.to_owned(),
            kind,
            axis,
            point,
            axis_std_rad,
            point_std_m,
            scale,
            pitch,
            rms_rotation_rad: (sr / n).sqrt(),
            rms_translation_m: (st / n).sqrt(),
            samples: data.len(),
            outliers: 0,
            span,
        },
        model,
        residuals,
    ))
}
