//! Gaze control and planar alignment through the kinematic model (thesis
//! 7.3.1.2, eq. 7.1, and 7.3.2.2, eq. 7.2).
//!
//! The zoom camera is rigidly mounted beside the depth camera:
//! `depth_from_zoom` (a rig calibration) maps its optical frame to the
//! depth camera's, whose frame the Chapter 4 [`KinematicModel`] is
//! written in. With encoder readings `q`,
//! `zoom_from_hand(q) = depth_from_zoom⁻¹ · forward(q)`.
//!
//! - **Gaze** (eq. 7.1): the camera-side joints (the neck,
//!   [`ChainSide::Camera`]) that bring a point `t` in hand space to the
//!   image centre `c`: `argmin |S(θ, θ_neck, t) − c|²`.
//! - **Alignment** (eq. 7.2): the wrist joints that turn a plane normal
//!   `n` in hand space to face the zoom camera: `argmin T(θ, θ_wrist, n)·z`,
//!   solved as the least squares `|T n + z|² = 2 + 2 T n·z`.
//!
//! Both are small bounded non-linear least squares (2 or 3 unknowns),
//! solved by Levenberg–Marquardt with forward-difference Jacobians through
//! `forward`, every iterate clamped to the joints' limits (so no answer
//! ever leaves a joint's allowed range). amb writes this small solver
//! itself because the function is the kinematic model and the bounds are
//! the joint limits; no maintained crate offers bounded LM.

use amb_hw::Intrinsics;
use amb_kinid::{ChainSide, KinematicModel};
use glam::{DAffine3, DVec3};
use nalgebra::{DMatrix, DVector};

use crate::TextError;

/// Parameters of the two solvers.
#[derive(Clone, Debug, PartialEq)]
pub struct GazeConfig {
    /// Most Levenberg–Marquardt iterations.
    pub max_iterations: usize,
    /// A gaze whose target ends farther than this from the image centre is
    /// unreachable, pixels (at the zoom level's intrinsics).
    pub max_gaze_error_px: f64,
    /// Margin kept from every joint limit, radians (or metres).
    pub limit_margin: f64,
}

impl Default for GazeConfig {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            max_gaze_error_px: 10.0,
            limit_margin: 0.01,
        }
    }
}

/// The zoom camera's pose through the model: `zoom_from_hand(q)`.
///
/// # Errors
/// [`TextError::InvalidInput`] if `q` does not fit the model.
pub fn zoom_from_hand(
    model: &KinematicModel,
    depth_from_zoom: &DAffine3,
    q: &[f64],
) -> Result<DAffine3, TextError> {
    let camera_from_hand = model
        .forward(q)
        .map_err(|e| TextError::InvalidInput(format!("forward kinematics: {e}")))?;
    Ok(depth_from_zoom.inverse() * camera_from_hand)
}

/// A solution of [`gaze`] or [`align`].
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// All encoder readings, in model order (only the solved joints changed).
    pub q: Vec<f64>,
    /// Final cost: pixels from the centre for [`gaze`]; `T n · z` (−1 is
    /// head on) for [`align`].
    pub cost: f64,
    /// Iterations used.
    pub iterations: usize,
}

/// Eq. 7.1: the camera-side joints' readings that put `target_in_hand`
/// (hand frame, metres) at the centre of the zoom image with `intrinsics`,
/// starting from `q`.
///
/// # Errors
/// [`TextError::InvalidInput`] if the model has no camera-side joint or `q`
/// does not fit it; [`TextError::Unreachable`] if the best gaze within the
/// joint limits leaves the target more than `max_gaze_error_px` from the
/// centre or behind the camera.
pub fn gaze(
    model: &KinematicModel,
    depth_from_zoom: &DAffine3,
    intrinsics: &Intrinsics,
    q: &[f64],
    target_in_hand: DVec3,
    cfg: &GazeConfig,
) -> Result<Solution, TextError> {
    let joints: Vec<usize> = (0..model.len())
        .filter(|&i| model.joints[i].side == ChainSide::Camera)
        .collect();
    if joints.is_empty() {
        return Err(TextError::InvalidInput(
            "the model has no camera-side (neck) joint to gaze with".into(),
        ));
    }
    let (cx, cy) = (f64::from(intrinsics.cx), f64::from(intrinsics.cy));
    let (fx, fy) = (f64::from(intrinsics.fx), f64::from(intrinsics.fy));
    // Residual in pixels; behind the camera it is the ray's angle scaled
    // large, so the solver turns towards the target.
    let residual = |q: &[f64]| -> Result<Vec<f64>, TextError> {
        let p = zoom_from_hand(model, depth_from_zoom, q)?.transform_point3(target_in_hand);
        if p.z <= 1e-3 {
            return Ok(vec![
                fx * p.x.signum() * 10.0,
                fy * p.y.signum() * 10.0 + fy * 10.0,
            ]);
        }
        Ok(vec![fx * p.x / p.z + cx - cx, fy * p.y / p.z + cy - cy])
    };
    let sol = solve(model, q, &joints, &residual, cfg)?;
    let r = residual(&sol.q)?;
    let err = (r[0] * r[0] + r[1] * r[1]).sqrt();
    let p = zoom_from_hand(model, depth_from_zoom, &sol.q)?.transform_point3(target_in_hand);
    if !(err <= cfg.max_gaze_error_px) || p.z <= 0.0 {
        return Err(TextError::Unreachable {
            what: format!("gaze at {target_in_hand:?} in hand space"),
            residual: err,
        });
    }
    Ok(Solution { cost: err, ..sol })
}

/// Eq. 7.2: the readings of `wrist` joints (model indices) that turn the
/// hand-space unit normal `normal_in_hand` to face the zoom camera,
/// starting from `q`. The cost of the answer is `T n · z` (−1: head on);
/// it is the best within the joint limits, however far from −1.
///
/// # Errors
/// [`TextError::InvalidInput`] for no wrist joint, an index out of range,
/// a zero normal, or `q` that does not fit the model.
pub fn align(
    model: &KinematicModel,
    depth_from_zoom: &DAffine3,
    q: &[f64],
    wrist: &[usize],
    normal_in_hand: DVec3,
    cfg: &GazeConfig,
) -> Result<Solution, TextError> {
    if wrist.is_empty() || wrist.iter().any(|&i| i >= model.len()) {
        return Err(TextError::InvalidInput(format!(
            "wrist joints {wrist:?} do not fit a {}-joint model",
            model.len()
        )));
    }
    let n = normal_in_hand
        .try_normalize()
        .ok_or_else(|| TextError::InvalidInput("the plane normal is zero".into()))?;
    let residual = |q: &[f64]| -> Result<Vec<f64>, TextError> {
        let m = zoom_from_hand(model, depth_from_zoom, q)?.matrix3;
        let r = m * n + DVec3::Z;
        Ok(vec![r.x, r.y, r.z])
    };
    let sol = solve(model, q, wrist, &residual, cfg)?;
    let cost = (zoom_from_hand(model, depth_from_zoom, &sol.q)?.matrix3 * n).z;
    Ok(Solution { cost, ..sol })
}

/// A residual function of all the model's encoder readings.
type Residual<'a> = dyn Fn(&[f64]) -> Result<Vec<f64>, TextError> + 'a;

/// Bounded Levenberg–Marquardt over the joints `free` of `q`.
fn solve(
    model: &KinematicModel,
    q: &[f64],
    free: &[usize],
    residual: &Residual<'_>,
    cfg: &GazeConfig,
) -> Result<Solution, TextError> {
    if q.len() != model.len() || q.iter().any(|v| !v.is_finite()) {
        return Err(TextError::InvalidInput(format!(
            "{} readings for a {}-joint model (or a non-finite one)",
            q.len(),
            model.len()
        )));
    }
    let bounds: Vec<(f64, f64)> = free
        .iter()
        .map(|&i| {
            let l = &model.joints[i].limits;
            let m = cfg.limit_margin.min(0.25 * (l.upper - l.lower));
            (l.lower + m, l.upper - m)
        })
        .collect();
    let clamp = |x: &mut Vec<f64>| {
        for (k, &i) in free.iter().enumerate() {
            x[i] = x[i].clamp(bounds[k].0, bounds[k].1);
        }
    };
    let mut x = q.to_vec();
    clamp(&mut x);
    let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut r = residual(&x)?;
    let mut c = cost(&r);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for _ in 0..cfg.max_iterations {
        iterations += 1;
        let h = 1e-6;
        let mut jac = DMatrix::<f64>::zeros(r.len(), free.len());
        for (k, &i) in free.iter().enumerate() {
            let mut xp = x.clone();
            // Step inside the bounds.
            let step = if xp[i] + h > bounds[k].1 { -h } else { h };
            xp[i] += step;
            let rp = residual(&xp)?;
            for (row, (a, b)) in rp.iter().zip(&r).enumerate() {
                jac[(row, k)] = (a - b) / step;
            }
        }
        let rv = DVector::from_vec(r.clone());
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let g = &jt * &rv;
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj.clone();
            for d in 0..free.len() {
                a[(d, d)] += lambda * (1.0 + jtj[(d, d)]);
            }
            let Some(delta) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let mut xn = x.clone();
            for (k, &i) in free.iter().enumerate() {
                xn[i] += delta[k];
            }
            clamp(&mut xn);
            let rn = residual(&xn)?;
            let cn = cost(&rn);
            if cn < c {
                let moved = free
                    .iter()
                    .map(|&i| (xn[i] - x[i]).abs())
                    .fold(0.0, f64::max);
                (x, r, c) = (xn, rn, cn);
                lambda = (lambda * 0.3).max(1e-9);
                improved = moved > 1e-9;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Ok(Solution {
        q: x,
        cost: c,
        iterations,
    })
}
