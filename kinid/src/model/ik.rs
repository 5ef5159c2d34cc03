//! Inverse kinematics: damped least squares (Levenberg–Marquardt) on the
//! hand pose error, inside the joint limits.

use amb_hw::JointKind;
use amb_screw::{RigidTransform, so3};
use glam::DAffine3;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::TAU;

use super::{ChainSide, KinematicModel, checked_target};
use crate::KinidError;

const STAGE: &str = "inverse kinematics";

/// What the IK must match.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum IkTask {
    /// Position and orientation of the hand frame.
    #[default]
    Pose,
    /// Only the position of the hand frame's origin; the orientation is
    /// free (its error is still reported).
    PositionOnly,
}

/// Parameters of [`KinematicModel::ik`]. The thesis gives no values for
/// them; the defaults suit arms of ~1 m with encoder resolution ~1e-4 rad.
///
/// ```
/// use amb_kinid::IkConfig;
/// let c = IkConfig::default();
/// assert_eq!((c.position_tolerance_m, c.rotation_tolerance_rad), (1e-5, 1e-4));
/// assert_eq!((c.position_weight, c.orientation_weight), (1.0, 0.1));
/// assert_eq!((c.max_iterations, c.restarts, c.limit_margin), (100, 32, 1e-6));
/// assert!(c.active.is_none());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct IkConfig {
    /// Which joints may move, in `joints` order. `None`: exactly the
    /// [`ChainSide::Hand`] joints (the camera keeps looking where it looks).
    /// Joints that may not move keep their `q_start` reading exactly.
    pub active: Option<Vec<bool>>,
    /// Pose or position only.
    pub task: IkTask,
    /// Weight w_p of the position error (1/m) in the cost
    /// `(w_p |e_p|)² + (w_r |e_r|)²`. Default 1.
    pub position_weight: f64,
    /// Weight w_r of the rotation error (1/rad). Default 0.1: 1 rad of
    /// rotation error costs as much as 0.1 m of position error. Ignored for
    /// [`IkTask::PositionOnly`].
    pub orientation_weight: f64,
    /// Convergence: position error of the hand origin at most this (m).
    /// Default 1e-5.
    pub position_tolerance_m: f64,
    /// Convergence: rotation error at most this (rad), for
    /// [`IkTask::Pose`]. Default 1e-4.
    pub rotation_tolerance_rad: f64,
    /// Iterations (accepted or rejected steps) per attempt. Default 100.
    pub max_iterations: usize,
    /// Further attempts from random configurations inside the limits if the
    /// attempt from `q_start` fails. Default 32.
    pub restarts: usize,
    /// Distance (rad or m) kept from every joint limit: the solution lies in
    /// `[lower + margin, upper − margin]` (the midpoint if the range is
    /// narrower than 2·margin). Default 1e-6.
    pub limit_margin: f64,
    /// Initial Levenberg–Marquardt damping λ (dimensionless on the weighted
    /// residual). Default 1e-3.
    pub initial_damping: f64,
    /// Seed of the restart configurations (the IK is deterministic).
    pub seed: u64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            active: None,
            task: IkTask::Pose,
            position_weight: 1.0,
            orientation_weight: 0.1,
            position_tolerance_m: 1e-5,
            rotation_tolerance_rad: 1e-4,
            max_iterations: 100,
            restarts: 32,
            limit_margin: 1e-6,
            initial_damping: 1e-3,
            seed: 0x5eed_1c0d,
        }
    }
}

/// A configuration reaching an IK target, with its residual.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// Encoder readings (rad or m), in `joints` order, inside
    /// `[lower + margin, upper − margin]` for every joint that moved.
    pub q: Vec<f64>,
    /// Distance of the hand origin from the target's (m).
    pub position_err_m: f64,
    /// Angle of the rotation from the hand's orientation to the target's
    /// (rad), reported even for [`IkTask::PositionOnly`].
    pub rotation_err_rad: f64,
    /// Iterations used over all attempts.
    pub iterations: usize,
    /// Attempts made (1 = converged from `q_start`).
    pub attempts: usize,
}

/// Which box a Levenberg–Marquardt run keeps to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bounds {
    /// `[lower + margin, upper − margin]` for the active joints.
    Limits,
    /// No limits on the active joints (exploration only; never returned
    /// unless the result lies inside the limits).
    Free,
}

/// One attempt's end state.
struct Attempt {
    q: Vec<f64>,
    cost: f64,
    position_err_m: f64,
    rotation_err_rad: f64,
    iterations: usize,
    converged: bool,
}

/// The prepared problem: target, weights, the box and the active joints.
struct Problem<'a> {
    model: &'a KinematicModel,
    config: &'a IkConfig,
    target: RigidTransform,
    lower: Vec<f64>,
    upper: Vec<f64>,
    active: Vec<usize>,
}

impl KinematicModel {
    /// Inverse kinematics: encoder readings that put the hand frame at
    /// `target` (a `camera_from_hand` pose), starting from `q_start`.
    ///
    /// Damped least squares (Levenberg–Marquardt; Wampler 1986, Nakamura &
    /// Hanafusa 1986) on the weighted error `r = [w_r e_r; w_p e_p]`, with
    /// `e_p = p* − p(q)` and `e_r = log(R* R(q)ᵀ)` (camera frame) and the
    /// [hand Jacobian](Self::hand_jacobian) restricted to the active joints:
    /// `(JᵀJ + λI) δ = Jᵀr`. Joint limits are kept strictly: a joint at a
    /// bound of `[lower + margin, upper − margin]` that the step would push
    /// outwards is frozen and the step re-solved without it, the remaining
    /// step is clamped into the box, and a step is accepted only if it
    /// lowers the cost (otherwise λ grows). If the attempt from `q_start`
    /// does not converge, up to `restarts` attempts start from random
    /// configurations inside the limits.
    ///
    /// Active joints whose `q_start` lies outside the box are first clamped
    /// into it.
    ///
    /// # Errors
    /// - [`KinidError::Unreachable`] if no attempt meets the tolerances; it
    ///   carries the best residual found. Never a solution outside the
    ///   limits.
    /// - [`KinidError::InvalidInput`]: `q_start` of the wrong length or not
    ///   finite, a mask of the wrong length or with no active joint, a target
    ///   that is not finite or not rigid.
    /// - [`KinidError::LimitViolation`]: a joint that may not move starts
    ///   outside its limits.
    /// - [`KinidError::InvalidConfig`]: a non-positive or non-finite weight,
    ///   tolerance, damping or margin, or `max_iterations = 0`.
    pub fn ik(
        &self,
        target: DAffine3,
        q_start: &[f64],
        config: &IkConfig,
    ) -> Result<IkSolution, KinidError> {
        check_config(config)?;
        self.check_readings(q_start)?;
        let target = checked_target(target)?;
        let active_mask = match &config.active {
            Some(mask) if mask.len() != self.len() => {
                return Err(KinidError::InvalidInput {
                    stage: STAGE,
                    reason: format!(
                        "active mask has {} entries for {} joints",
                        mask.len(),
                        self.len()
                    ),
                });
            }
            Some(mask) => mask.clone(),
            None => self
                .joints
                .iter()
                .map(|j| j.side == ChainSide::Hand)
                .collect(),
        };
        let active: Vec<usize> = (0..self.len()).filter(|&i| active_mask[i]).collect();
        if active.is_empty() {
            return Err(KinidError::InvalidInput {
                stage: STAGE,
                reason: "no joint may move (active mask, or no hand-side joint)".into(),
            });
        }
        let mut lower = Vec::with_capacity(self.len());
        let mut upper = Vec::with_capacity(self.len());
        for (i, joint) in self.joints.iter().enumerate() {
            let limits = joint.limits;
            if !active_mask[i] {
                if !limits.contains(q_start[i]) {
                    return Err(KinidError::LimitViolation {
                        joint: joint.name.clone(),
                        position: q_start[i],
                        lower: limits.lower,
                        upper: limits.upper,
                    });
                }
                lower.push(q_start[i]);
                upper.push(q_start[i]);
            } else if limits.upper - limits.lower > 2.0 * config.limit_margin {
                lower.push(limits.lower + config.limit_margin);
                upper.push(limits.upper - config.limit_margin);
            } else {
                let mid = 0.5 * (limits.lower + limits.upper);
                lower.push(mid);
                upper.push(mid);
            }
        }
        let problem = Problem {
            model: self,
            config,
            target,
            lower,
            upper,
            active,
        };

        let mut rng = SplitMix64(config.seed);
        let mut start: Vec<f64> = q_start.to_vec();
        let mut best: Option<Attempt> = None;
        let mut iterations = 0;
        for attempt_index in 0..=config.restarts {
            if attempt_index > 0 {
                for &i in &problem.active {
                    start[i] =
                        problem.lower[i] + rng.unit() * (problem.upper[i] - problem.lower[i]);
                }
            }
            let attempt = problem.attempt(&start)?;
            iterations += attempt.iterations;
            if attempt.converged {
                return Ok(IkSolution {
                    q: attempt.q,
                    position_err_m: attempt.position_err_m,
                    rotation_err_rad: attempt.rotation_err_rad,
                    iterations,
                    attempts: attempt_index + 1,
                });
            }
            if best.as_ref().is_none_or(|b| attempt.cost < b.cost) {
                best = Some(attempt);
            }
        }
        let (position_err_m, rotation_err_rad) = best
            .map(|b| (b.position_err_m, b.rotation_err_rad))
            .unwrap_or((f64::INFINITY, f64::INFINITY));
        Err(KinidError::Unreachable {
            position_err_m,
            rotation_err_rad,
            iterations,
        })
    }
}

impl Problem<'_> {
    /// Weighted residual r, its cost |r|², and the unweighted errors
    /// (position m, rotation rad) at q.
    fn residual(&self, q: &[f64]) -> Result<(DVector<f64>, f64, f64, f64), KinidError> {
        let hand = RigidTransform::from_affine_with_tolerance(
            self.model.forward(q)?,
            super::UNIT_TOLERANCE,
        )?;
        let e_p = self.target.translation() - hand.translation();
        let e_r = so3::log(self.target.rotation() * hand.rotation().transpose());
        let (w_p, w_r) = (self.config.position_weight, self.config.orientation_weight);
        let r = match self.config.task {
            IkTask::Pose => DVector::from_vec(vec![
                w_r * e_r.x,
                w_r * e_r.y,
                w_r * e_r.z,
                w_p * e_p.x,
                w_p * e_p.y,
                w_p * e_p.z,
            ]),
            IkTask::PositionOnly => DVector::from_vec(vec![w_p * e_p.x, w_p * e_p.y, w_p * e_p.z]),
        };
        let cost = r.norm_squared();
        Ok((r, cost, e_p.length(), e_r.length()))
    }

    fn converged(&self, position_err: f64, rotation_err: f64) -> bool {
        position_err <= self.config.position_tolerance_m
            && (self.config.task == IkTask::PositionOnly
                || rotation_err <= self.config.rotation_tolerance_rad)
    }

    /// The weighted Jacobian rows matching [`residual`](Self::residual),
    /// all joints as columns.
    fn weighted_jacobian(&self, q: &[f64]) -> Result<DMatrix<f64>, KinidError> {
        let j = self.model.hand_jacobian(q)?;
        let (w_p, w_r) = (self.config.position_weight, self.config.orientation_weight);
        let n = self.model.len();
        Ok(match self.config.task {
            IkTask::Pose => {
                DMatrix::from_fn(6, n, |r, c| j[(r, c)] * if r < 3 { w_r } else { w_p })
            }
            IkTask::PositionOnly => DMatrix::from_fn(3, n, |r, c| j[(r + 3, c)] * w_p),
        })
    }

    /// The damped step on the joints `free` (indices into q), or `None` if
    /// the normal equations are singular.
    fn step(
        &self,
        j: &DMatrix<f64>,
        r: &DVector<f64>,
        free: &[usize],
        lambda: f64,
    ) -> Option<DVector<f64>> {
        let jf = DMatrix::from_fn(j.nrows(), free.len(), |row, c| j[(row, free[c])]);
        let jt = jf.transpose();
        let mut normal = &jt * &jf;
        for k in 0..free.len() {
            normal[(k, k)] += lambda * (1.0 + normal[(k, k)]);
        }
        let rhs = jt * r;
        normal.cholesky().map(|c| c.solve(&rhs))
    }

    /// One attempt from `start`: Levenberg–Marquardt inside the limits; if
    /// that ends in a local minimum on the boundary, the same without limits
    /// on the active joints, whose solution is used if it lies inside the
    /// limits (revolute readings wrapped by multiples of 2π), and otherwise
    /// projected onto the limits as the start of a last bounded run.
    fn attempt(&self, start: &[f64]) -> Result<Attempt, KinidError> {
        let bounded = self.solve_from(start, Bounds::Limits)?;
        if bounded.converged {
            return Ok(bounded);
        }
        let mut iterations = bounded.iterations;
        let free = self.solve_from(start, Bounds::Free)?;
        iterations += free.iterations;
        let mut q = free.q;
        for &i in &self.active {
            if self.model.joints[i].kind == JointKind::Revolute
                && !(self.lower[i]..=self.upper[i]).contains(&q[i])
            {
                let turns = ((q[i] - 0.5 * (self.lower[i] + self.upper[i])) / TAU).round();
                q[i] -= turns * TAU;
            }
            q[i] = q[i].max(self.lower[i]).min(self.upper[i]);
        }
        let mut polished = self.solve_from(&q, Bounds::Limits)?;
        polished.iterations += iterations;
        Ok(if polished.converged || polished.cost < bounded.cost {
            polished
        } else {
            Attempt {
                iterations: polished.iterations,
                ..bounded
            }
        })
    }

    /// One Levenberg–Marquardt run from `start` within `bounds`.
    fn solve_from(&self, start: &[f64], bounds: Bounds) -> Result<Attempt, KinidError> {
        let (lower, upper) = match bounds {
            Bounds::Limits => (self.lower.clone(), self.upper.clone()),
            Bounds::Free => {
                let mut lower = self.lower.clone();
                let mut upper = self.upper.clone();
                for &i in &self.active {
                    lower[i] = f64::NEG_INFINITY;
                    upper[i] = f64::INFINITY;
                }
                (lower, upper)
            }
        };
        let mut q: Vec<f64> = start
            .iter()
            .enumerate()
            .map(|(i, &x)| x.max(lower[i]).min(upper[i]))
            .collect();
        let (mut r, mut cost, mut pos_err, mut rot_err) = self.residual(&q)?;
        let mut lambda = self.config.initial_damping;
        let mut stalled = 0;
        let mut iterations = 0;
        while iterations < self.config.max_iterations && !self.converged(pos_err, rot_err) {
            iterations += 1;
            let j = self.weighted_jacobian(&q)?;
            // Freeze joints at a bound that the step pushes outwards, and
            // re-solve without them (active-set step).
            let mut free = self.active.clone();
            let delta = loop {
                let Some(delta) = self.step(&j, &r, &free, lambda) else {
                    break None;
                };
                let before = free.len();
                let mut k = 0;
                free.retain(|&i| {
                    let d = delta[k];
                    k += 1;
                    !((q[i] <= lower[i] && d < 0.0) || (q[i] >= upper[i] && d > 0.0))
                });
                if free.len() == before {
                    break Some(delta);
                }
                if free.is_empty() {
                    break None;
                }
            };
            let Some(delta) = delta else {
                break;
            };
            let mut candidate = q.clone();
            for (k, &i) in free.iter().enumerate() {
                candidate[i] = (q[i] + delta[k]).max(lower[i]).min(upper[i]);
            }
            // A step the model cannot evaluate (an unbounded exploration run
            // gone far out) counts as a rejected step.
            let evaluated = self.residual(&candidate).ok();
            if let Some((r_new, cost_new, pos_new, rot_new)) =
                evaluated.filter(|(_, cost_new, _, _)| *cost_new < cost)
            {
                stalled = if cost - cost_new <= 1e-12 * cost {
                    stalled + 1
                } else {
                    0
                };
                (q, r, cost, pos_err, rot_err) = (candidate, r_new, cost_new, pos_new, rot_new);
                lambda = (lambda / 3.0).max(1e-12);
                if stalled >= 5 {
                    break;
                }
            } else {
                lambda *= 4.0;
                if lambda > 1e10 {
                    break;
                }
            }
        }
        Ok(Attempt {
            converged: self.converged(pos_err, rot_err),
            q,
            cost,
            position_err_m: pos_err,
            rotation_err_rad: rot_err,
            iterations,
        })
    }
}

fn check_config(c: &IkConfig) -> Result<(), KinidError> {
    let positive = [
        ("IkConfig::position_weight", c.position_weight),
        ("IkConfig::position_tolerance_m", c.position_tolerance_m),
        ("IkConfig::rotation_tolerance_rad", c.rotation_tolerance_rad),
        ("IkConfig::initial_damping", c.initial_damping),
    ];
    for (field, value) in positive {
        if !(value.is_finite() && value > 0.0) {
            return Err(KinidError::InvalidConfig {
                field,
                value: value.to_string(),
                reason: "must be finite and > 0",
            });
        }
    }
    let non_negative = [
        ("IkConfig::orientation_weight", c.orientation_weight),
        ("IkConfig::limit_margin", c.limit_margin),
    ];
    for (field, value) in non_negative {
        if !(value.is_finite() && value >= 0.0) {
            return Err(KinidError::InvalidConfig {
                field,
                value: value.to_string(),
                reason: "must be finite and ≥ 0",
            });
        }
    }
    if c.task == IkTask::Pose && !(c.orientation_weight > 0.0) {
        return Err(KinidError::InvalidConfig {
            field: "IkConfig::orientation_weight",
            value: c.orientation_weight.to_string(),
            reason: "must be > 0 for IkTask::Pose",
        });
    }
    if c.max_iterations == 0 {
        return Err(KinidError::InvalidConfig {
            field: "IkConfig::max_iterations",
            value: "0".into(),
            reason: "must be ≥ 1",
        });
    }
    Ok(())
}

/// SplitMix64 (Steele, Lea & Flood 2014): the restart configurations'
/// generator, so that the IK is deterministic without a `rand` dependency.
struct SplitMix64(u64);

impl SplitMix64 {
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}
