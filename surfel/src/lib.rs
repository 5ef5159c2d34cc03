//! # amb-surfel: surfel models of what the camera sees
//!
//! Depth image → organised point cloud with normals (depth map as a height
//! map), erosion at depth discontinuities, surfel model, projective
//! association and fusion: the model building of thesis 4.2.3, used with
//! `amb-icp` (4.2.3.1) to build and track a model of the robot's hand.
//!
//! ```
//! use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
//! use amb_surfel::{CloudConfig, FusionConfig, OrganisedCloud, SurfelModel, associate, fuse};
//! use glam::Affine3A;
//!
//! // A 64x48 camera looking at a wall 1 m away.
//! let k = Intrinsics { width: 64, height: 48, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 };
//! let frame = RgbdFrame {
//!     depth: DepthImage::from_vec(64, 48, vec![1.0; 64 * 48])?,
//!     colour: RgbImage::new(64, 48),
//!     intrinsics: k,
//!     timestamp: 0.0,
//!     sequence: 0,
//! };
//! let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None)?;
//! // Normals face the camera: -z for a fronto-parallel wall.
//! assert!(cloud.valid_indices().all(|i| cloud.normals()[i].z < -0.999));
//!
//! // The first cloud becomes the model (eq. 4.8 radii: ~1 pixel).
//! let mut model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY)?;
//! assert_eq!(model.len(), cloud.valid_count());
//! assert!((model.radii()[0] - 1.0 / (2f32.sqrt() * 50.0)).abs() < 1e-6);
//!
//! // Projective association matches each surfel with the point at its pixel ...
//! let assoc = associate(&model, &cloud, Affine3A::IDENTITY)?;
//! assert_eq!(assoc.matches.len(), model.len());
//! // ... and fusing the same view again averages every surfel, adds none.
//! let report = fuse(&mut model, &cloud, Affine3A::IDENTITY, &FusionConfig::default())?;
//! assert_eq!((report.averaged, report.added), (model.len(), 0));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Conventions
//!
//! Metres and radians; camera frame x right, y down, z forward; poses are
//! `glam::Affine3A` named `a_from_b` (maps frame-b coordinates to frame a):
//! `camera_from_model` places the model in the camera. Per-pixel and
//! per-surfel data are flat `f32` arrays (struct of arrays).
//!
//! ## Modules, in the order of the method
//!
//! - [`cloud`]: [`OrganisedCloud`] from an [`amb_hw::RgbdFrame`] (4.2.3);
//!   [`OrganisedCloud::update`] rebuilds one in place, only inside the crop
//!   box's projection;
//! - [`surfel`]: [`SurfelModel`] and the radius of eq. 4.8;
//! - [`association`]: projective association with a z-buffer (4.2.3.1);
//!   keep an [`Associator`] for repeated calls;
//! - [`fusion`]: the update rules with d_max (4.2.3.2), the thesis's
//!   ([`FusionConfig::thesis`], the default) or ElasticFusion-style
//!   confidence rules ([`FusionConfig::confidence`]; docs/FUSION.md compares
//!   them on a hand model), and the φ_model merge schedule;
//! - [`ply`]: PLY files of models and clouds.

#![warn(missing_docs)]

pub mod association;
pub mod cloud;
mod error;
pub mod fusion;
pub mod ply;
pub mod surfel;

pub use association::{Association, Associator, FacingSet, Match, associate, nearest_neighbours};
pub use cloud::{
    CloudConfig, OrganisedCloud, OrientedBox, connected_depth_end, erode_mask, surfel_radius,
};
pub use error::SurfelError;
pub use fusion::{
    ConfidenceRules, FusionConfig, FusionReport, FusionRules, MergeConfig, MergeTrigger, fuse,
};
pub use ply::{PlyEncoding, load_model, read_model, save_model, write_cloud, write_model};
pub use surfel::{NO_VIEW, Surfel, SurfelModel};
