//! # Making the hand visible: exploratory pose sets (thesis 5.1.3, eq. 5.1)
//!
//! With unknown offsets, a pose that shows the hand when the robot is homed
//! may not show it now. The cost of a set Ψ of exploratory poses is the
//! fraction of M random offsets for which the hand is visible at none of
//! them:
//!
//! ```text
//! poseSetCost(Ψ) = 1 − (1/M) Σᵢ isVisible(Ψ, oᵢ)                       (5.1)
//! ```
//!
//! where the hand counts as visible when the model predicts its centre at
//! least `m` pixels inside the image (and inside the depth camera's range).
//! Following the thesis, poses are added one at a time: each is found by
//! Particle Swarm Optimisation (Kennedy and Eberhart 1995) with the earlier
//! ones fixed, so it covers as many as possible of the offsets they miss,
//! and the set is visited in that order (each pose is the most likely to
//! show the hand given that the ones before it did not).
//!
//! The Monte Carlo estimate uses the same M offsets for every candidate
//! (common random numbers), so the PSO compares candidates without sampling
//! noise; its standard error is `√(c(1 − c)/M)`. Only the offsets still
//! uncovered are evaluated when a pose is added, and the hand position is
//! computed by applying each joint's rotation to one point (Rodrigues),
//! not by composing transforms: about 0.2 µs per offset on this machine.
//!
//! The PSO is written here rather than taken from argmin: argmin 0.11's
//! `ParticleSwarm` draws from rand 0.9 (the workspace uses rand 0.10) and
//! has no stall-based convergence test, which "add a pose each time PSO
//! converges" needs. It is the standard global-best PSO with Clerc's
//! constriction coefficients (w = 0.7298, c₁ = c₂ = 1.49618).
//!
//! ```
//! use amb_hw::{Intrinsics, JointKind, JointLimits};
//! use amb_homing::poseset::{optimise_pose_set, PoseSetConfig};
//! use amb_kinid::{ChainSide, KinematicModel, ModelJoint};
//! use glam::{DAffine3, DVec3};
//! // One joint swinging the hand across the view, 0.8 m in front of the camera.
//! let j = ModelJoint {
//!     name: "swing".into(), kind: JointKind::Revolute, axis: DVec3::Y,
//!     point: DVec3::new(0.0, 0.0, 0.4), side: ChainSide::Hand, zero: 0.0,
//!     limits: JointLimits { lower: -1.5, upper: 1.5, max_speed: 1.0 },
//!     axis_std_rad: 0.0, point_std_m: 0.0,
//! };
//! let model = KinematicModel::new(vec![j], DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.8)))?;
//! let config = PoseSetConfig { samples: 2000, max_poses: 2, ..PoseSetConfig::default() };
//! let set = optimise_pose_set(&model, Intrinsics::kinect_v1(), &[(-1.0, 1.0)], &[0.6], &config)?;
//! assert!(set.visible_fraction.last().copied().unwrap_or(0.0) > 0.99);
//! # Ok::<(), amb_homing::HomingError>(())
//! ```

use amb_hw::{Intrinsics, JointKind};
use amb_kinid::KinematicModel;
use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::HomingError;
use crate::support::{Clearance, camera_side_joints};

/// Covered offsets a candidate pose loses per sampled offset that would put
/// the hand too close to the table.
pub const UNSAFE_PENALTY: i64 = 20;

/// Parameters of [`optimise_pose_set`].
#[derive(Clone, Debug, PartialEq)]
pub struct PoseSetConfig {
    /// M, random offsets in the Monte Carlo estimate (thesis: 10 000).
    pub samples: usize,
    /// m, how far inside the image border the hand centre must be, pixels
    /// (thesis: 30 for the 640x480 Kinect).
    pub margin_px: f64,
    /// Nearest and farthest depth at which the hand counts as visible, m
    /// (the Kinect's 0.5–4 m).
    pub depth_range_m: (f64, f64),
    /// Largest pose set to build (Table 5.1 goes to 5).
    pub max_poses: usize,
    /// Largest angle between the side of the hand that faced the camera at
    /// the zero reference and the direction to the camera (rad); `None`
    /// for the thesis's test (the centre's pixel only). A hand seen from
    /// behind its forearm cannot be measured by ICP against its model.
    pub max_view_angle_rad: Option<f64>,
    /// Keep the hand this far from the table for every sampled offset
    /// ([`crate::support`]); `None` for the thesis's joint limits only. A
    /// candidate pose loses [`UNSAFE_PENALTY`] covered offsets per offset
    /// that would put the hand too close.
    pub clearance: Option<Clearance>,
    /// Stop adding poses once this fraction of offsets is covered.
    pub target_fraction: f64,
    /// Particles per swarm.
    pub particles: usize,
    /// Iteration cap per swarm.
    pub max_iterations: usize,
    /// A swarm has converged when its best cost has not improved by more
    /// than [`min_improvement`](Self::min_improvement) for this many
    /// iterations.
    pub stall_iterations: usize,
    /// Smallest improvement of the covered fraction (of the M offsets) that
    /// resets the stall count.
    pub min_improvement: f64,
    /// Seed of the offsets and the swarm.
    pub seed: u64,
}

impl Default for PoseSetConfig {
    fn default() -> Self {
        Self {
            samples: 10_000,
            margin_px: 30.0,
            depth_range_m: (0.5, 4.0),
            max_poses: 5,
            max_view_angle_rad: Some(45f64.to_radians()),
            clearance: None,
            target_fraction: 0.9999,
            particles: 32,
            max_iterations: 150,
            stall_iterations: 20,
            min_improvement: 0.0005,
            seed: 0,
        }
    }
}

/// An exploratory pose set and its Monte Carlo visibility (Table 5.1).
#[derive(Clone, Debug, PartialEq)]
pub struct PoseSet {
    /// Poses (encoder readings, model joint order), in visiting order.
    pub poses: Vec<Vec<f64>>,
    /// `visible_fraction[k]`: fraction of the M offsets for which the hand
    /// is visible at one of the first k + 1 poses (1 − eq. 5.1).
    pub visible_fraction: Vec<f64>,
    /// Cost evaluations made by the swarms.
    pub evaluations: usize,
    /// Swarm iterations per pose.
    pub iterations: Vec<usize>,
}

/// The hand-centre forward kinematics of a model, stripped for speed.
#[derive(Clone, Debug)]
pub struct HandPoint {
    joints: Vec<(JointKind, DVec3, DVec3, f64)>,
    /// Leading camera-side joints (the neck).
    camera_side: usize,
    hand: DVec3,
    /// Unit direction from the hand to the camera at the zero reference.
    view: DVec3,
}

impl HandPoint {
    /// From a kinematic model.
    pub fn new(model: &KinematicModel) -> Self {
        Self {
            joints: model
                .joints
                .iter()
                .map(|j| (j.kind, j.axis, j.point, j.zero))
                .collect(),
            camera_side: camera_side_joints(model),
            hand: model.camera_from_hand_zero.translation,
            view: (-model.camera_from_hand_zero.translation).normalize_or_zero(),
        }
    }

    /// The hand centre (m) and the hand-fixed direction that pointed at the
    /// camera at the zero reference (unit), in the camera at true readings
    /// `q` (model order, unchecked).
    pub fn with_view(&self, q: &[f64]) -> (DVec3, DVec3) {
        let (x, d, _) = self.evaluate(q);
        (x, d)
    }

    /// As [`with_view`](Self::with_view), and the hand centre in the camera
    /// frame of the zero reference (the hand-side joints applied, not the
    /// camera-side ones: where the hand is relative to the robot's base).
    pub fn evaluate(&self, q: &[f64]) -> (DVec3, DVec3, DVec3) {
        let (mut x, mut d) = (self.hand, self.view);
        let mut base = x;
        for (i, (&(kind, axis, point, zero), &qi)) in self.joints.iter().zip(q).enumerate().rev() {
            if i + 1 == self.camera_side {
                base = x;
            }
            let delta = qi - zero;
            if kind == JointKind::Revolute {
                let (s, c) = delta.sin_cos();
                let rot = |v: DVec3| v * c + axis.cross(v) * s + axis * (axis.dot(v) * (1.0 - c));
                x = point + rot(x - point);
                d = rot(d);
            } else {
                x += axis * delta;
            }
        }
        if self.camera_side == 0 {
            base = x;
        }
        (x, d, base)
    }

    /// The hand centre in the camera (m) at true readings `q` (model order;
    /// not checked: the caller passes one finite value per joint).
    pub fn at(&self, q: &[f64]) -> DVec3 {
        self.evaluate(q).0
    }
}

/// The visibility test of eq. 5.1 for one pose and one offset.
#[derive(Clone, Debug)]
pub struct Visibility {
    chain: HandPoint,
    intrinsics: Intrinsics,
    margin_px: f64,
    depth_range_m: (f64, f64),
    min_view_cos: Option<f64>,
    clearance: Option<Clearance>,
}

impl Visibility {
    /// The test for `model` seen through `intrinsics`.
    pub fn new(
        model: &KinematicModel,
        intrinsics: Intrinsics,
        margin_px: f64,
        depth_range_m: (f64, f64),
    ) -> Self {
        Self {
            chain: HandPoint::new(model),
            intrinsics,
            margin_px,
            depth_range_m,
            min_view_cos: None,
            clearance: None,
        }
    }

    /// Also requires the hand centre to keep `clearance` from the table
    /// (see [`crate::support`]).
    pub fn with_clearance(mut self, clearance: Option<Clearance>) -> Self {
        self.clearance = clearance;
        self
    }

    /// Also requires the hand to show the camera the side it showed at the
    /// zero reference (where `bootstrap` saw and modelled it), within
    /// `max_angle` (rad): the angle between the hand-fixed direction that
    /// pointed at the camera then and the direction to the camera now.
    pub fn with_view_limit(mut self, max_angle: Option<f64>) -> Self {
        self.min_view_cos = max_angle.map(f64::cos);
        self
    }

    /// Whether the hand is visible at true readings `q` and clear of the
    /// table (see [`assess`](Self::assess)).
    pub fn visible(&self, q: &[f64]) -> bool {
        self.assess(q) == (true, true)
    }

    /// `(visible, clear)` at true readings `q`: visible when the hand
    /// centre projects at least `margin_px` inside the image at a depth
    /// inside the range (and, with [`with_view_limit`](Self::with_view_limit),
    /// faces the camera); clear when it keeps the
    /// [`with_clearance`](Self::with_clearance) distance from the table
    /// (always, without one).
    pub fn assess(&self, q: &[f64]) -> (bool, bool) {
        let (p, view, base) = self.chain.evaluate(q);
        let clear = self
            .clearance
            .is_none_or(|c| c.plane.distance(base) >= c.min_m);
        if !(p.z >= self.depth_range_m.0 && p.z <= self.depth_range_m.1) {
            return (false, clear);
        }
        if let Some(min_cos) = self.min_view_cos
            && view.dot(-p.normalize_or_zero()) < min_cos
        {
            return (false, clear);
        }
        let k = &self.intrinsics;
        let u = f64::from(k.fx) * p.x / p.z + f64::from(k.cx);
        let v = f64::from(k.fy) * p.y / p.z + f64::from(k.cy);
        let m = self.margin_px;
        let seen = u >= m && u <= f64::from(k.width) - m && v >= m && v <= f64::from(k.height) - m;
        (seen, clear)
    }

    /// The hand centre's pixel at true readings `q`, if in front of the camera.
    pub fn pixel(&self, q: &[f64]) -> Option<[f64; 2]> {
        let p = self.chain.at(q);
        (p.z > 0.0).then(|| {
            let k = &self.intrinsics;
            [
                f64::from(k.fx) * p.x / p.z + f64::from(k.cx),
                f64::from(k.fy) * p.y / p.z + f64::from(k.cy),
            ]
        })
    }
}

/// Builds an exploratory pose set (see the module docs): poses inside
/// `bounds` (per model joint, encoder readings: the exploratory space) and
/// offsets drawn uniformly in `±alpha` (per model joint; 0 for a joint
/// already homed, e.g. the neck).
///
/// # Errors
/// [`HomingError::InvalidInput`] for mismatched lengths or bad bounds,
/// [`HomingError::InvalidConfig`] for a bad config.
pub fn optimise_pose_set(
    model: &KinematicModel,
    intrinsics: Intrinsics,
    bounds: &[(f64, f64)],
    alpha: &[f64],
    config: &PoseSetConfig,
) -> Result<PoseSet, HomingError> {
    validate(config)?;
    let n = model.len();
    if bounds.len() != n || alpha.len() != n {
        return Err(HomingError::InvalidInput {
            stage: "pose set",
            reason: format!(
                "{} bounds and {} α for {n} joints",
                bounds.len(),
                alpha.len()
            ),
        });
    }
    if bounds
        .iter()
        .any(|&(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo <= hi))
        || alpha.iter().any(|a| !(a.is_finite() && *a >= 0.0))
    {
        return Err(HomingError::InvalidInput {
            stage: "pose set",
            reason: "bounds must be finite intervals and α finite and ≥ 0".into(),
        });
    }
    let vis = Visibility::new(model, intrinsics, config.margin_px, config.depth_range_m)
        .with_view_limit(config.max_view_angle_rad)
        .with_clearance(config.clearance);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(config.seed);
    let offsets: Vec<Vec<f64>> = (0..config.samples)
        .map(|_| {
            alpha
                .iter()
                .map(|&a| {
                    if a > 0.0 {
                        rng.random_range(-a..=a)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();

    let mut uncovered: Vec<usize> = (0..offsets.len()).collect();
    let mut set = PoseSet {
        poses: Vec::new(),
        visible_fraction: Vec::new(),
        evaluations: 0,
        iterations: Vec::new(),
    };
    let assess = |pose: &[f64], i: usize, q: &mut Vec<f64>| {
        q.clear();
        q.extend(pose.iter().zip(&offsets[i]).map(|(p, o)| p + o));
        vis.assess(q)
    };
    let covers = |pose: &[f64], i: usize, q: &mut Vec<f64>| assess(pose, i, q) == (true, true);
    let mut open = vec![true; offsets.len()];
    let mut q = Vec::with_capacity(n);
    while set.poses.len() < config.max_poses && !uncovered.is_empty() {
        let open_now = &open;
        let (pose, evaluations, iterations) = swarm(bounds, config, &mut rng, |pose| {
            let mut q = Vec::with_capacity(n);
            if config.clearance.is_none() {
                return uncovered
                    .iter()
                    .filter(|&&i| covers(pose, i, &mut q))
                    .count() as i64;
            }
            // One pass over every offset: the still uncovered ones count
            // when seen and clear, every one that is not clear costs.
            let mut score = 0i64;
            for (i, &is_open) in open_now.iter().enumerate() {
                match assess(pose, i, &mut q) {
                    (_, false) => score -= UNSAFE_PENALTY,
                    (true, true) if is_open => score += 1,
                    _ => {}
                }
            }
            score
        });
        set.evaluations += evaluations;
        set.iterations.push(iterations);
        let before = uncovered.len();
        let unsafe_ = (0..offsets.len())
            .filter(|&i| !assess(&pose, i, &mut q).1)
            .count();
        uncovered.retain(|&i| !covers(&pose, i, &mut q));
        open.iter_mut().for_each(|o| *o = false);
        for &i in &uncovered {
            open[i] = true;
        }
        if uncovered.len() == before || unsafe_ > 0 {
            break; // nothing more to cover, or only at a risk of hitting the table
        }
        set.poses.push(pose);
        let fraction = 1.0 - uncovered.len() as f64 / offsets.len() as f64;
        set.visible_fraction.push(fraction);
        if fraction >= config.target_fraction {
            break;
        }
    }
    Ok(set)
}

fn validate(c: &PoseSetConfig) -> Result<(), HomingError> {
    let bad = |field, value: String, reason| HomingError::InvalidConfig {
        field,
        value,
        reason,
    };
    if c.samples == 0 || c.particles < 2 || c.max_iterations == 0 || c.max_poses == 0 {
        return Err(bad(
            "PoseSetConfig::samples/particles/max_iterations/max_poses",
            format!(
                "{}/{}/{}/{}",
                c.samples, c.particles, c.max_iterations, c.max_poses
            ),
            "need ≥ 1 sample, ≥ 2 particles, ≥ 1 iteration and ≥ 1 pose",
        ));
    }
    if !(c.min_improvement.is_finite() && c.min_improvement >= 0.0) {
        return Err(bad(
            "PoseSetConfig::min_improvement",
            c.min_improvement.to_string(),
            "must be finite and ≥ 0",
        ));
    }
    if !(c.margin_px.is_finite() && c.margin_px >= 0.0) {
        return Err(bad(
            "PoseSetConfig::margin_px",
            c.margin_px.to_string(),
            "must be finite and ≥ 0",
        ));
    }
    let (near, far) = c.depth_range_m;
    if !(near.is_finite() && far.is_finite() && 0.0 <= near && near < far) {
        return Err(bad(
            "PoseSetConfig::depth_range_m",
            format!("{near}..{far}"),
            "must be 0 ≤ near < far, finite",
        ));
    }
    Ok(())
}

/// Global-best PSO maximising `score` (an integer) over the box
/// `bounds`; returns the best position, the evaluations and iterations.
/// Synchronous: each iteration moves every particle, scores them all (in
/// parallel on the machine's cores; `score` is pure, so the result does
/// not depend on the thread count), then updates the bests.
fn swarm(
    bounds: &[(f64, f64)],
    config: &PoseSetConfig,
    rng: &mut Xoshiro256PlusPlus,
    score: impl Fn(&[f64]) -> i64 + Sync,
) -> (Vec<f64>, usize, usize) {
    const W: f64 = 0.7298;
    const C: f64 = 1.49618;
    let n = bounds.len();
    let sample = |rng: &mut Xoshiro256PlusPlus| -> Vec<f64> {
        bounds
            .iter()
            .map(|&(lo, hi)| {
                if hi > lo {
                    rng.random_range(lo..=hi)
                } else {
                    lo
                }
            })
            .collect()
    };
    let vmax: Vec<f64> = bounds.iter().map(|&(lo, hi)| 0.25 * (hi - lo)).collect();
    let mut x: Vec<Vec<f64>> = (0..config.particles).map(|_| sample(rng)).collect();
    let mut v: Vec<Vec<f64>> = (0..config.particles)
        .map(|_| {
            vmax.iter()
                .map(|&m| {
                    if m > 0.0 {
                        rng.random_range(-m..=m)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    let first = score_all(&x, &score);
    let mut evaluations = x.len();
    let mut own: Vec<(i64, Vec<f64>)> = first.into_iter().zip(x.iter().cloned()).collect();
    let mut best = own
        .iter()
        .max_by_key(|(s, _)| *s)
        .cloned()
        .unwrap_or((0, sample(rng)));
    let (mut stall, mut iterations) = (0, 0);
    let step = (config.min_improvement * config.samples as f64).ceil() as i64;
    let mut reference = best.0;
    while iterations < config.max_iterations && stall < config.stall_iterations {
        iterations += 1;
        for p in 0..config.particles {
            for d in 0..n {
                let (r1, r2): (f64, f64) = (rng.random(), rng.random());
                let vel =
                    W * v[p][d] + C * r1 * (own[p].1[d] - x[p][d]) + C * r2 * (best.1[d] - x[p][d]);
                v[p][d] = vel.clamp(-vmax[d], vmax[d]);
                let (lo, hi) = bounds[d];
                let next = x[p][d] + v[p][d];
                if next < lo || next > hi {
                    v[p][d] = 0.0;
                }
                x[p][d] = next.clamp(lo, hi);
            }
        }
        let scores = score_all(&x, &score);
        evaluations += x.len();
        for (p, s) in scores.into_iter().enumerate() {
            if s > own[p].0 {
                own[p] = (s, x[p].clone());
                if s > best.0 {
                    best = own[p].clone();
                }
            }
        }
        if best.0 >= reference + step.max(1) {
            reference = best.0;
            stall = 0;
        } else {
            stall += 1;
        }
    }
    (best.1, evaluations, iterations)
}

/// `score` of every position, split over the available cores.
fn score_all(x: &[Vec<f64>], score: &(impl Fn(&[f64]) -> i64 + Sync)) -> Vec<i64> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(x.len().max(1));
    if threads <= 1 {
        return x.iter().map(|p| score(p)).collect();
    }
    let chunk = x.len().div_ceil(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = x
            .chunks(chunk)
            .map(|part| scope.spawn(move || part.iter().map(|p| score(p)).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use amb_hw::JointLimits;
    use amb_kinid::{ChainSide, ModelJoint};
    use glam::DAffine3;

    fn two_joint_model() -> KinematicModel {
        let joint = |name: &str, axis: DVec3, point: DVec3| ModelJoint {
            name: name.into(),
            kind: JointKind::Revolute,
            axis,
            point,
            side: ChainSide::Hand,
            zero: 0.1,
            limits: JointLimits {
                lower: -2.0,
                upper: 2.0,
                max_speed: 1.0,
            },
            axis_std_rad: 0.0,
            point_std_m: 0.0,
        };
        KinematicModel::new(
            vec![
                joint("a", DVec3::new(0.0, 1.0, 0.0), DVec3::new(0.1, 0.0, 0.5)),
                joint("b", DVec3::new(0.6, 0.0, 0.8), DVec3::new(0.2, 0.1, 0.5)),
            ],
            DAffine3::from_rotation_y(0.3) * DAffine3::from_translation(DVec3::new(0.3, -0.1, 0.6)),
        )
        .unwrap()
    }

    #[test]
    fn hand_point_matches_the_models_forward_kinematics() {
        let model = two_joint_model();
        let chain = HandPoint::new(&model);
        for q in [[0.1, 0.1], [0.7, -0.4], [-1.3, 1.9]] {
            let expected = model.forward(&q).unwrap().translation;
            assert!((chain.at(&q) - expected).length() < 1e-12, "{q:?}");
            // The view direction turns with the hand.
            let pose = model.forward(&q).unwrap();
            let zero = model.camera_from_hand_zero;
            let u0 = (-zero.translation).normalize();
            let want = pose.matrix3 * (zero.matrix3.transpose() * u0);
            assert!((chain.with_view(&q).1 - want).length() < 1e-12, "{q:?}");
        }
    }

    #[test]
    fn visibility_respects_the_margin_and_the_depth_range() {
        let model = two_joint_model();
        let k = Intrinsics::kinect_v1();
        let tight = Visibility::new(&model, k, 30.0, (0.5, 4.0));
        let q = [0.1, 0.1];
        let [u, v] = tight.pixel(&q).unwrap();
        let inside = (30.0..=610.0).contains(&u) && (30.0..=450.0).contains(&v);
        assert_eq!(tight.visible(&q), inside);
        // A margin wider than half the image leaves nothing visible.
        assert!(!Visibility::new(&model, k, 330.0, (0.5, 4.0)).visible(&q));
        // A depth range that excludes the hand too.
        let z = HandPoint::new(&model).at(&q).z;
        assert!(!Visibility::new(&model, k, 0.0, (z + 0.1, z + 1.0)).visible(&q));
    }

    #[test]
    fn more_poses_never_see_fewer_offsets_and_bad_config_is_refused() {
        let model = two_joint_model();
        let config = PoseSetConfig {
            samples: 3000,
            max_poses: 3,
            target_fraction: 1.0,
            ..PoseSetConfig::default()
        };
        let bounds = [(-0.5, 0.5), (-0.5, 0.5)];
        let set = optimise_pose_set(
            &model,
            Intrinsics::kinect_v1(),
            &bounds,
            &[0.6, 0.6],
            &config,
        )
        .unwrap();
        assert!(!set.poses.is_empty());
        assert!(set.visible_fraction.windows(2).all(|w| w[1] > w[0]));
        for p in &set.poses {
            assert!(
                p.iter()
                    .zip(&bounds)
                    .all(|(x, (lo, hi))| x >= lo && x <= hi)
            );
        }
        let bad = PoseSetConfig {
            particles: 1,
            ..config
        };
        assert!(matches!(
            optimise_pose_set(&model, Intrinsics::kinect_v1(), &bounds, &[0.6, 0.6], &bad),
            Err(HomingError::InvalidConfig { .. })
        ));
    }
}
