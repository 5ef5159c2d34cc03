//! # amb-icp: aligning and tracking surfel models
//!
//! Point-to-plane ICP (thesis 4.2.3.1, eq. 4.9) and point-to-point ICP
//! (5.1.5, eq. 5.2) of an `amb-surfel` [`SurfelModel`](amb_surfel::SurfelModel)
//! against an [`OrganisedCloud`](amb_surfel::OrganisedCloud), with projective
//! association every iteration, and a rigid [`Tracker`] that follows the
//! model over frames. Beyond the thesis, an optional refinement phase
//! ([`IcpConfig::photometric_weight`]) adds a brightness residual against
//! the model's colours, relit for the frame, and interpolated pairs: on
//! the simulated hand it lowers the spread of repeated measurements by a
//! third (docs/BENCHMARKS.md).
//!
//! ```
//! use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
//! use amb_icp::{IcpConfig, Status, align};
//! use amb_surfel::{CloudConfig, OrganisedCloud, SurfelModel};
//! use glam::{Affine3A, Vec3};
//!
//! // A 64x48 camera looking into an asymmetric bowl about 1 m away.
//! let k = Intrinsics { width: 64, height: 48, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 };
//! let depth: Vec<f32> = (0..48 * 64)
//!     .map(|i| {
//!         let (x, y) = (((i % 64) as f32 - 31.5) / 50.0, ((i / 64) as f32 - 23.5) / 50.0);
//!         1.0 - 0.8 * x * x - 1.6 * y * y + 0.3 * x * y + 0.1 * x
//!     })
//!     .collect();
//! let frame = RgbdFrame {
//!     depth: DepthImage::from_vec(64, 48, depth)?,
//!     colour: RgbImage::new(64, 48),
//!     intrinsics: k,
//!     timestamp: 0.0,
//!     sequence: 0,
//! };
//! let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None)?;
//! let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY)?;
//!
//! // Start 1° and 5 mm off: ICP finds the identity again.
//! let guess = Affine3A::from_translation(Vec3::new(0.005, 0.0, 0.0))
//!     * Affine3A::from_rotation_y(1f32.to_radians());
//! let result = align(&model, &cloud, guess, &IcpConfig::default())?;
//! assert_eq!(result.status, Status::Converged);
//! assert!(result.camera_from_model.translation.length() < 1e-4);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Conventions
//!
//! Metres, radians inside, degrees in configuration; camera frame x right,
//! y down, z forward; poses are `glam::Affine3A` named `a_from_b`. Twists
//! and 6x6 matrices are ordered **rotation first**, `[ω, v]`. Per-pair
//! loops run in `f32` (glam); the 6x6 normal equations are accumulated and
//! solved in `f64` (nalgebra).
//!
//! ## Modules, in the order of the method
//!
//! - [`icp`]: one alignment, [`align`] with [`IcpConfig`] → [`IcpResult`];
//! - [`tracker`]: [`Tracker`], frame after frame from the last good pose.

#![warn(missing_docs)]

mod error;
pub mod icp;
pub mod tracker;

pub use error::IcpError;
pub use icp::{Aligner, IcpConfig, IcpResult, Kernel, Metric, Status, align};
pub use tracker::{LostReason, TrackOutcome, Tracker, TrackerConfig};
