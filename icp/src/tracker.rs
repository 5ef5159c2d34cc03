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
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            icp: IcpConfig::default(),
            cloud: CloudConfig::default(),
            min_inliers: 100,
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
        let result = self.aligner.align(
            &self.model,
            &cloud,
            self.camera_from_model,
            &self.config.icp,
        )?;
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
