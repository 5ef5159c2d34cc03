//! Merging an aligned point cloud into the surfel model (thesis 4.2.3.2, a
//! simplified form of Weise et al. 2009, "In-hand scanning with online loop
//! closure", doi:10.1109/ICCVW.2009.5457479).

use glam::{Affine3A, Quat};

use crate::association::{associate, ray_direction};
use crate::surfel::{check_pose, point_surfel};
use crate::{OrganisedCloud, Surfel, SurfelError, SurfelModel};

/// Parameters of [`fuse`].
///
/// ```
/// let c = amb_surfel::FusionConfig::default();
/// assert_eq!(c.d_max, 0.010); // metres
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FusionConfig {
    /// Distance threshold along the view ray between a surfel and its
    /// matched point, metres (d_max in 4.2.3.2). Default 0.010 m.
    pub d_max: f32,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self { d_max: 0.010 }
    }
}

impl FusionConfig {
    /// Checks that `d_max` is finite and positive.
    pub fn validate(&self) -> Result<(), SurfelError> {
        if !(self.d_max > 0.0 && self.d_max.is_finite()) {
            return Err(SurfelError::InvalidConfig {
                parameter: "d_max",
                value: f64::from(self.d_max),
                reason: "must be finite and positive (metres)",
            });
        }
        Ok(())
    }
}

/// What [`fuse`] did, per rule of 4.2.3.2.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FusionReport {
    /// Surfels created from points without a matching surfel.
    pub added: usize,
    /// Surfels updated by the running average (|Δ| ≤ d_max).
    pub averaged: usize,
    /// Surfels replaced by a point more than d_max behind them.
    pub replaced: usize,
    /// Matches ignored because the point is more than d_max in front of
    /// its surfel (a possible occluder).
    pub ignored_in_front: usize,
}

/// Merges `cloud` into `model`, with `camera_from_model` the aligned pose
/// (e.g. from ICP, eq. 4.9), by the rules of 4.2.3.2:
///
/// 1. surfels and points are matched by projective association
///    ([`associate`]);
/// 2. with Δ = (𝐯_c(𝔰) − 𝐯(𝔭)) · r̂ the signed distance of the surfel
///    from its point along the point's view ray r̂ (the thesis writes
///    Δ = v_z(𝔰) − v_z(𝔭); along the ray is the same test for points off
///    the optical axis):
///    - Δ < −d_max: the point is far behind the surfel; the surfel is wrong
///      and is replaced by a new surfel made from the point;
///    - Δ > d_max: the point is far in front (an occluder); ignored;
///    - otherwise the point is a new observation: position and normal
///      become the running average over the observations, the radius
///      (eq. 4.8) the smaller of the two, and the colour the point's if the
///      point's normal is closer to the camera axis than every earlier
///      observation's (`|n̂_c · ẑ|` larger);
/// 3. every valid point whose pixel no visible surfel covers becomes a new
///    surfel.
///
/// # Errors
/// [`SurfelError::InvalidConfig`] for a bad `config`,
/// [`SurfelError::InvalidPose`] for a non-finite or singular pose.
pub fn fuse(
    model: &mut SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
    config: &FusionConfig,
) -> Result<FusionReport, SurfelError> {
    config.validate()?;
    let assoc = associate(model, cloud, camera_from_model)?;
    let model_from_camera = camera_from_model.inverse();
    check_pose(model_from_camera, "model_from_camera")?;
    let mut report = FusionReport::default();
    for m in &assoc.matches {
        let Some(s) = model.get(m.surfel) else {
            continue;
        };
        let p_c = cloud.points()[m.point];
        let s_c = camera_from_model.transform_point3(s.position);
        let delta = (s_c - p_c).dot(ray_direction(p_c));
        let obs = point_surfel(cloud, m.point, model_from_camera);
        if delta < -config.d_max {
            model.set(m.surfel, obs);
            report.replaced += 1;
        } else if delta > config.d_max {
            report.ignored_in_front += 1;
        } else {
            model.set(m.surfel, average(s, obs));
            report.averaged += 1;
        }
    }
    for i in cloud.valid_indices() {
        if !assoc.is_covered(i) {
            model.push(point_surfel(cloud, i, model_from_camera));
            report.added += 1;
        }
    }
    Ok(report)
}

/// The running-average update of a surfel `s` by an observation `obs`
/// (4.2.3.2, the |Δ| ≤ d_max case).
fn average(s: Surfel, obs: Surfel) -> Surfel {
    let k = s.observations as f32;
    let k1 = k + 1.0;
    let (colour, view_cos) = if obs.view_cos > s.view_cos {
        (obs.colour, obs.view_cos)
    } else {
        (s.colour, s.view_cos)
    };
    Surfel {
        position: (s.position * k + obs.position) / k1,
        normal: (s.normal * k + obs.normal)
            .try_normalize()
            .unwrap_or(obs.normal),
        radius: s.radius.min(obs.radius),
        colour,
        observations: s.observations.saturating_add(1),
        view_cos,
    }
}

/// Parameters of [`MergeTrigger`].
///
/// ```
/// let c = amb_surfel::MergeConfig::default();
/// assert!((c.phi_model - 5f32.to_radians()).abs() < 1e-7); // radians
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergeConfig {
    /// Model rotation between merges, radians (φ_model in 4.2.3.2).
    /// Default 5° = 0.0873 rad.
    pub phi_model: f32,
}

impl Default for MergeConfig {
    fn default() -> Self {
        Self {
            phi_model: 5f32.to_radians(),
        }
    }
}

/// Says when to merge a cloud into the model (4.2.3.2): whenever the model
/// has turned by at least φ_model relative to the camera since the last
/// merge. The angle is that of the relative rotation between the current
/// pose and the pose at the last merge, so tracking jitter does not
/// accumulate into spurious merges.
///
/// ```
/// use amb_surfel::{MergeConfig, MergeTrigger};
/// use glam::{Affine3A, Vec3};
/// let mut t = MergeTrigger::new(MergeConfig::default(), Affine3A::IDENTITY)?;
/// assert!(!t.should_merge(Affine3A::from_rotation_z(3f32.to_radians()))?);
/// assert!(t.should_merge(Affine3A::from_rotation_z(5.5f32.to_radians()))?);
/// assert!(!t.should_merge(Affine3A::from_rotation_z(7f32.to_radians()))?);
/// # Ok::<(), amb_surfel::SurfelError>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergeTrigger {
    config: MergeConfig,
    rotation_at_last_merge: Quat,
}

impl MergeTrigger {
    /// Starts counting from `camera_from_model` at the last merge (usually
    /// the pose at which the model was initialised).
    pub fn new(config: MergeConfig, camera_from_model: Affine3A) -> Result<Self, SurfelError> {
        if !(config.phi_model >= 0.0 && config.phi_model.is_finite()) {
            return Err(SurfelError::InvalidConfig {
                parameter: "phi_model",
                value: f64::from(config.phi_model),
                reason: "must be finite and non-negative (radians)",
            });
        }
        Ok(Self {
            config,
            rotation_at_last_merge: rotation_of(camera_from_model, "camera_from_model")?,
        })
    }

    /// Rotation angle of `camera_from_model` relative to the pose at the
    /// last merge, radians in [0, π].
    pub fn rotation_since_last_merge(
        &self,
        camera_from_model: Affine3A,
    ) -> Result<f32, SurfelError> {
        let q = rotation_of(camera_from_model, "camera_from_model")?;
        Ok(q.angle_between(self.rotation_at_last_merge))
    }

    /// Whether to merge at `camera_from_model`; if so, this pose becomes the
    /// pose of the last merge.
    pub fn should_merge(&mut self, camera_from_model: Affine3A) -> Result<bool, SurfelError> {
        let angle = self.rotation_since_last_merge(camera_from_model)?;
        if angle >= self.config.phi_model {
            self.rotation_at_last_merge = rotation_of(camera_from_model, "camera_from_model")?;
            return Ok(true);
        }
        Ok(false)
    }
}

fn rotation_of(pose: Affine3A, name: &'static str) -> Result<Quat, SurfelError> {
    check_pose(pose, name)?;
    let q = Quat::from_mat3a(&pose.matrix3);
    let len = q.length();
    if !(len > 1e-6 && len.is_finite()) {
        return Err(SurfelError::InvalidPose {
            name,
            reason: "rotation part is not a rotation",
        });
    }
    Ok(q * (1.0 / len))
}
