//! # Keeping clear of the table: the support plane (beyond the thesis)
//!
//! The thesis guards only against joint limits (5.1.1). A robot homing
//! from random offsets can also drive its hand into the table it stands
//! on: a pose that shows the hand for most offsets may put it into the
//! table top for others. amb measures the table once with the depth camera
//! ([`fit_support_plane`], RANSAC and a least-squares refit), expresses it
//! in the camera frame of the model's zero reference (where base-fixed
//! things sit still whatever the neck does, [`SupportPlane::to_zero_reference`]),
//! and the pose-set optimiser and the measurement planner then keep the
//! predicted hand centre at least a clearance above it for every offset
//! they consider ([`Clearance`]).

use amb_hw::RgbdFrame;
use amb_kinid::{ChainSide, KinematicModel};
use glam::{DAffine3, DVec3, Vec2};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::HomingError;

/// A plane `n · x + offset = 0` (n unit), with `n` pointing to the side
/// the camera is on: [`distance`](Self::distance) is positive there.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SupportPlane {
    /// Unit normal, towards the camera's side.
    pub normal: DVec3,
    /// Offset (m).
    pub offset: f64,
}

impl SupportPlane {
    /// Signed distance of `p` (m), positive on the camera's side.
    pub fn distance(&self, p: DVec3) -> f64 {
        self.normal.dot(p) + self.offset
    }

    /// The plane in frame a, given in frame b, with `a_from_b` rigid.
    pub fn transformed(&self, a_from_b: &DAffine3) -> Self {
        let normal = (a_from_b.matrix3 * self.normal).normalize();
        let point = a_from_b.transform_point3(-self.normal * self.offset);
        Self {
            normal,
            offset: -normal.dot(point),
        }
    }

    /// The plane measured in the camera at model readings `readings` (true
    /// angles, model order) expressed in the camera frame of the model's
    /// zero reference: undoes the motion of the camera-side joints (the
    /// neck), which the model describes as a motion of base-fixed points
    /// in the camera.
    ///
    /// # Errors
    /// Model errors for bad readings.
    pub fn to_zero_reference(
        &self,
        model: &KinematicModel,
        readings: &[f64],
    ) -> Result<Self, HomingError> {
        let camera_side = camera_side_joints(model);
        if camera_side == 0 {
            return Ok(*self);
        }
        let frames = model.forward_frames(readings)?;
        Ok(self.transformed(&frames[camera_side - 1].inverse()))
    }
}

/// Number of leading camera-side joints of the model (the neck).
pub(crate) fn camera_side_joints(model: &KinematicModel) -> usize {
    model
        .joints
        .iter()
        .take_while(|j| j.side == ChainSide::Camera)
        .count()
}

/// Keep the hand centre at least `min_m` above `plane` (a plane in the
/// camera frame of the model's zero reference).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// The table top, zero-reference camera frame.
    pub plane: SupportPlane,
    /// Smallest distance of the hand centre from it (m): the hand's reach
    /// from its centre and a margin.
    pub min_m: f64,
}

/// Parameters of [`fit_support_plane`].
#[derive(Clone, Debug, PartialEq)]
pub struct PlaneConfig {
    /// RANSAC hypotheses.
    pub iterations: usize,
    /// Inlier distance (m).
    pub inlier_m: f64,
    /// Returns farther than this are ignored (m): the table, not the floor.
    pub max_depth_m: f32,
    /// Only rows below this fraction of the image height are used (the
    /// table is seen below the horizon).
    pub from_row_fraction: f32,
    /// Every this-many-th pixel (in both directions) is sampled.
    pub stride: u32,
    /// Fewest inliers (sampled points) for a plane.
    pub min_inliers: usize,
    /// RANSAC seed.
    pub seed: u64,
}

impl Default for PlaneConfig {
    fn default() -> Self {
        Self {
            iterations: 300,
            inlier_m: 0.01,
            max_depth_m: 1.6,
            from_row_fraction: 0.4,
            stride: 4,
            min_inliers: 500,
            seed: 0,
        }
    }
}

/// The dominant plane among the near returns of the lower part of `frame`
/// (RANSAC over sampled pixels, then a least-squares fit to the inliers),
/// oriented towards the camera.
///
/// # Errors
/// [`HomingError::InvalidInput`] if fewer than
/// [`PlaneConfig::min_inliers`] points support the best plane.
pub fn fit_support_plane(
    frame: &RgbdFrame,
    config: &PlaneConfig,
) -> Result<SupportPlane, HomingError> {
    let k = frame.intrinsics;
    let stride = config.stride.max(1);
    let first_row = (config.from_row_fraction.clamp(0.0, 1.0) * k.height as f32) as u32;
    let mut points = Vec::new();
    for v in (first_row..k.height).step_by(stride as usize) {
        for u in (0..k.width).step_by(stride as usize) {
            if let Some(z) = frame.depth.get(u, v).filter(|&z| z <= config.max_depth_m) {
                points.push(k.unproject(Vec2::new(u as f32, v as f32), z).as_dvec3());
            }
        }
    }
    let not_enough = |found: usize| HomingError::InvalidInput {
        stage: "support plane",
        reason: format!(
            "{found} sampled returns support the best plane, fewer than {}",
            config.min_inliers
        ),
    };
    if points.len() < config.min_inliers.max(3) {
        return Err(not_enough(points.len()));
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(config.seed);
    let mut best: Option<(usize, DVec3, f64)> = None;
    for _ in 0..config.iterations {
        let pick = |rng: &mut Xoshiro256PlusPlus| points[rng.random_range(0..points.len())];
        let (a, b, c) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
        let Some(n) = (b - a).cross(c - a).try_normalize() else {
            continue;
        };
        let d = -n.dot(a);
        let count = points
            .iter()
            .filter(|p| (n.dot(**p) + d).abs() <= config.inlier_m)
            .count();
        if best.is_none_or(|(c, _, _)| count > c) {
            best = Some((count, n, d));
        }
    }
    let Some((count, n, d)) = best else {
        return Err(not_enough(0));
    };
    if count < config.min_inliers {
        return Err(not_enough(count));
    }
    // Least squares on the inliers: the centroid and the direction of least
    // spread.
    let inliers: Vec<DVec3> = points
        .into_iter()
        .filter(|p| (n.dot(*p) + d).abs() <= config.inlier_m)
        .collect();
    let centroid = inliers.iter().copied().sum::<DVec3>() / inliers.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in &inliers {
        let r = p - centroid;
        let r = Vector3::new(r.x, r.y, r.z);
        cov += r * r.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let i = eig.eigenvalues.imin();
    let e = eig.eigenvectors.column(i);
    let mut normal = DVec3::new(e[0], e[1], e[2]).normalize();
    // Towards the camera (the origin).
    if normal.dot(-centroid) < 0.0 {
        normal = -normal;
    }
    Ok(SupportPlane {
        normal,
        offset: -normal.dot(centroid),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_transformed_plane_keeps_distances() {
        let plane = SupportPlane {
            normal: DVec3::new(0.0, -1.0, 0.2).normalize(),
            offset: 0.3,
        };
        let m =
            DAffine3::from_rotation_x(0.3) * DAffine3::from_translation(DVec3::new(0.1, -0.2, 0.5));
        let moved = plane.transformed(&m);
        for p in [
            DVec3::ZERO,
            DVec3::new(0.3, 0.4, 1.0),
            DVec3::new(-1.0, 2.0, 0.1),
        ] {
            assert!((moved.distance(m.transform_point3(p)) - plane.distance(p)).abs() < 1e-12);
        }
    }
}
