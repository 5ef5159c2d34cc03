//! Tracking the hand model from frame to frame with a constant-velocity
//! prediction (thesis 4.2.3.3), on top of [`amb_icp::Tracker`].

use amb_hw::RgbdFrame;
use amb_icp::{IcpResult, TrackOutcome, Tracker, TrackerConfig};
use amb_surfel::{OrientedBox, SurfelModel};
use glam::Affine3A;

use crate::KinidError;

/// A hand tracker: each frame starts ICP from the last pose extrapolated by
/// the last inter-frame motion, and on a lost frame keeps the last good
/// pose and forgets the velocity.
#[derive(Clone, Debug)]
pub struct HandTracker {
    tracker: Tracker,
    last: Affine3A,
    velocity: Option<Affine3A>,
    lost_in_row: usize,
}

impl HandTracker {
    /// Tracks `model` (with its crop box in the model frame) from
    /// `camera_from_model`.
    ///
    /// # Errors
    /// [`KinidError::Icp`] for an empty model or a bad config.
    pub fn new(
        model: SurfelModel,
        camera_from_model: Affine3A,
        crop_in_model: Option<OrientedBox>,
        config: TrackerConfig,
    ) -> Result<Self, KinidError> {
        Ok(Self {
            tracker: Tracker::new(model, camera_from_model, crop_in_model, config)?,
            last: camera_from_model,
            velocity: None,
            lost_in_row: 0,
        })
    }

    /// The last good pose of the model in the camera.
    pub fn camera_from_model(&self) -> Affine3A {
        self.last
    }

    /// Frames lost in a row since the last good one.
    pub fn lost_in_row(&self) -> usize {
        self.lost_in_row
    }

    /// The tracked model.
    pub fn model(&self) -> &SurfelModel {
        self.tracker.model()
    }

    /// Replaces the tracked model (e.g. after a fusion), keeping the pose,
    /// the velocity and the crop box.
    ///
    /// # Errors
    /// [`KinidError::Icp`] for an empty model.
    pub fn replace_model(&mut self, model: SurfelModel) -> Result<(), KinidError> {
        let config = self.tracker.config();
        let crop = self.tracker.crop_in_model();
        self.tracker = Tracker::new(model, self.last, crop, config)?;
        Ok(())
    }

    /// Places the model at `camera_from_model` (e.g. a pose predicted by a
    /// kinematic model), forgets the velocity and the lost-frame count.
    pub fn reset(&mut self, camera_from_model: Affine3A) {
        self.last = camera_from_model;
        self.velocity = None;
        self.lost_in_row = 0;
        self.tracker.set_camera_from_model(camera_from_model);
    }

    /// Tracks one frame: `Some(result)` if it was tracked (the pose is
    /// `result.camera_from_model`), `None` if it was lost.
    ///
    /// # Errors
    /// [`KinidError::Icp`] for errors that are not a lost frame.
    pub fn track(&mut self, frame: &RgbdFrame) -> Result<Option<IcpResult>, KinidError> {
        let guess = self.velocity.map_or(self.last, |v| v * self.last);
        self.tracker.set_camera_from_model(guess);
        match self.tracker.track(frame)? {
            TrackOutcome::Tracked(result) => {
                self.velocity = Some(result.camera_from_model * self.last.inverse());
                self.last = result.camera_from_model;
                self.lost_in_row = 0;
                Ok(Some(result))
            }
            TrackOutcome::TrackingLost { .. } => {
                self.tracker.set_camera_from_model(self.last);
                self.velocity = None;
                self.lost_in_row += 1;
                Ok(None)
            }
        }
    }
}
