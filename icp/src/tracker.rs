//! Rigid tracking of a surfel model over frames (thesis 4.2.3.3): each
//! frame is aligned by [`crate::align`] starting from the last good pose,
//! with an optional box crop that moves with the model.

use amb_hw::RgbdFrame;
use amb_surfel::{CloudConfig, OrganisedCloud, OrientedBox, SurfelError, SurfelModel};
use glam::Affine3A;

use crate::{Aligner, IcpConfig, IcpError, IcpResult, Status};

/// Parameters of a [`Tracker`].
///
/// ```
/// let c = amb_icp::TrackerConfig::default();
/// assert_eq!(c.min_inliers, 100);
/// assert!(c.recentre);
/// assert_eq!(c.icp, amb_icp::IcpConfig::default());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerConfig {
    /// ICP parameters used on every frame.
    pub icp: IcpConfig,
    /// How each frame becomes a cloud.
    pub cloud: CloudConfig,
    /// Fewest inliers `N_track` at the converged pose for the frame to count
    /// as tracked, pairs. Default 100.
    pub min_inliers: usize,
    /// When ICP from the last pose does not converge, retry once from that
    /// pose translated so that the centroid of the surfels facing the
    /// camera lands on the centroid of the frame's points (meaningful with
    /// a crop box, which leaves only the object's points). Widens the
    /// basin beyond the object's width in the image. Default true.
    pub recentre: bool,
    /// A converged pose that turned the model by more than this from the
    /// last pose, degrees, is suspect (a wrong minimum) and triggers the
    /// recentred retry. Default 15°.
    pub max_rotation_jump: f32,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            icp: IcpConfig::default(),
            cloud: CloudConfig::default(),
            min_inliers: 100,
            recentre: true,
            max_rotation_jump: 15.0,
        }
    }
}

/// Why a frame was not tracked.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum LostReason {
    /// The frame (inside the crop, if any) gave no usable point.
    NoPoints {
        /// What `amb_surfel::OrganisedCloud::from_frame` reported.
        error: SurfelError,
    },
    /// ICP ended with a status other than [`Status::Converged`].
    NotConverged {
        /// The status.
        status: Status,
    },
    /// ICP converged on fewer than [`TrackerConfig::min_inliers`] pairs.
    TooFewInliers {
        /// Inliers at the converged pose.
        inliers: usize,
        /// The minimum required.
        required: usize,
    },
}

/// What [`Tracker::track`] did with a frame.
#[derive(Clone, Debug, PartialEq)]
pub enum TrackOutcome {
    /// The pose was updated to the result's.
    Tracked(IcpResult),
    /// Tracking was lost on this frame; the last good pose was kept.
    TrackingLost {
        /// Why.
        reason: LostReason,
        /// The ICP result, if ICP ran.
        result: Option<IcpResult>,
    },
}

/// Keeps a surfel model's pose in the camera over a sequence of frames.
#[derive(Clone, Debug)]
pub struct Tracker {
    model: SurfelModel,
    camera_from_model: Affine3A,
    crop_in_model: Option<OrientedBox>,
    config: TrackerConfig,
    aligner: Aligner,
}

impl Tracker {
    /// A tracker of `model`, first placed at `camera_from_model`.
    ///
    /// `crop_in_model`, if given, is a box **in the model frame** (its
    /// [`OrientedBox::camera_from_box`] is read as `model_from_box`); each
    /// frame it is moved with the current pose and only the points inside
    /// it are used (thesis Fig. 4.5).
    ///
    /// # Errors
    /// [`IcpError::EmptyModel`], or [`IcpError::InvalidConfig`] from
    /// [`IcpConfig::validate`] and `min_inliers == 0`.
    pub fn new(
        model: SurfelModel,
        camera_from_model: Affine3A,
        crop_in_model: Option<OrientedBox>,
        config: TrackerConfig,
    ) -> Result<Self, IcpError> {
        config.icp.validate()?;
        config.cloud.validate().map_err(|source| IcpError::Surfel {
            stage: "cloud config",
            source,
        })?;
        if config.min_inliers == 0 {
            return Err(IcpError::InvalidConfig {
                parameter: "min_inliers",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        if model.is_empty() {
            return Err(IcpError::EmptyModel);
        }
        Ok(Self {
            model,
            camera_from_model,
            crop_in_model,
            config,
            aligner: Aligner::new(),
        })
    }

    /// The last good pose of the model in the camera.
    pub fn camera_from_model(&self) -> Affine3A {
        self.camera_from_model
    }

    /// Moves the pose the next [`Tracker::track`] starts from (and the
    /// crop box with it), e.g. to a constant-velocity prediction or to a
    /// pose predicted by a kinematic model.
    pub fn set_camera_from_model(&mut self, camera_from_model: Affine3A) {
        self.camera_from_model = camera_from_model;
    }

    /// The tracker's configuration.
    pub fn config(&self) -> TrackerConfig {
        self.config
    }

    /// The crop box in the model frame, if any.
    pub fn crop_in_model(&self) -> Option<OrientedBox> {
        self.crop_in_model
    }

    /// The tracked model.
    pub fn model(&self) -> &SurfelModel {
        &self.model
    }

    /// The crop box placed in the camera at the current pose, if any.
    ///
    /// # Errors
    /// [`IcpError::Surfel`] if the placed box is not a valid pose.
    pub fn crop_in_camera(&self) -> Result<Option<OrientedBox>, IcpError> {
        self.crop_in_model
            .map(|b| {
                OrientedBox::new(
                    self.camera_from_model * b.camera_from_box(),
                    b.half_extents(),
                )
                .map_err(|source| IcpError::Surfel {
                    stage: "crop box",
                    source,
                })
            })
            .transpose()
    }

    /// Aligns the model with `frame`, starting from the last good pose.
    ///
    /// The pose is updated only if ICP converged with at least
    /// [`TrackerConfig::min_inliers`] inliers; otherwise
    /// [`TrackOutcome::TrackingLost`] is returned and the last good pose is
    /// kept, so the caller can retry or re-detect.
    ///
    /// # Errors
    /// [`IcpError::Surfel`] for a malformed frame (size mismatch, NaN depth,
    /// bad intrinsics); a frame with no usable point is
    /// [`LostReason::NoPoints`], not an error.
    pub fn track(&mut self, frame: &RgbdFrame) -> Result<TrackOutcome, IcpError> {
        let crop = self.crop_in_camera()?;
        let cloud = match OrganisedCloud::from_frame(frame, &self.config.cloud, crop.as_ref()) {
            Ok(c) => c,
            Err(error @ (SurfelError::NoValidDepth { .. } | SurfelError::NoPointsLeft { .. })) => {
                return Ok(TrackOutcome::TrackingLost {
                    reason: LostReason::NoPoints { error },
                    result: None,
                });
            }
            Err(source) => {
                return Err(IcpError::Surfel {
                    stage: "cloud",
                    source,
                });
            }
        };
        let mut result = self.aligner.align(
            &self.model,
            &cloud,
            self.camera_from_model,
            &self.config.icp,
        )?;
        let jump = rotation_angle(result.camera_from_model * self.camera_from_model.inverse());
        let suspect =
            result.status != Status::Converged || jump > self.config.max_rotation_jump.to_radians();
        if suspect && self.config.recentre {
            // Projective association needs the model and the object to
            // overlap in the image; after a jump larger than the object's
            // width they do not, and ICP stops or slides into a wrong
            // minimum. Inside the crop box the points are the object's, so
            // moving the model's visible centroid onto theirs restores the
            // overlap. Keep the converged run with more inliers.
            if let Some(guess) = recentred(&self.model, &cloud, self.camera_from_model) {
                let retry = self
                    .aligner
                    .align(&self.model, &cloud, guess, &self.config.icp)?;
                let better = retry.status == Status::Converged
                    && (result.status != Status::Converged || retry.inliers > result.inliers);
                if better {
                    result = retry;
                }
            }
        }
        let reason = if result.status != Status::Converged {
            Some(LostReason::NotConverged {
                status: result.status,
            })
        } else if result.inliers < self.config.min_inliers {
            Some(LostReason::TooFewInliers {
                inliers: result.inliers,
                required: self.config.min_inliers,
            })
        } else {
            None
        };
        Ok(match reason {
            None => {
                self.camera_from_model = result.camera_from_model;
                TrackOutcome::Tracked(result)
            }
            Some(reason) => TrackOutcome::TrackingLost {
                reason,
                result: Some(result),
            },
        })
    }
}

/// `camera_from_model` translated so that the centroid of the model's
/// surfels that face the camera meets the centroid of the cloud's valid
/// points, or `None` if either set is empty.
fn recentred(
    model: &SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
) -> Option<Affine3A> {
    let (mut sum_m, mut n_m) = (glam::DVec3::ZERO, 0usize);
    for (&p, &n) in model.positions().iter().zip(model.normals()) {
        let p_c = camera_from_model.transform_point3(p);
        if camera_from_model.transform_vector3(n).dot(p_c) < 0.0 {
            sum_m += p_c.as_dvec3();
            n_m += 1;
        }
    }
    let (mut sum_c, mut n_c) = (glam::DVec3::ZERO, 0usize);
    for i in cloud.valid_indices() {
        sum_c += cloud.points()[i].as_dvec3();
        n_c += 1;
    }
    if n_m == 0 || n_c == 0 {
        return None;
    }
    let shift = (sum_c / n_c as f64 - sum_m / n_m as f64).as_vec3();
    Some(Affine3A::from_translation(shift) * camera_from_model)
}

/// Rotation angle of a rigid transform, radians.
fn rotation_angle(a: Affine3A) -> f32 {
    let q = glam::Quat::from_mat3a(&a.matrix3);
    2.0 * q.xyz().length().atan2(q.w.abs())
}
