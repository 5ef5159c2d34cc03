//! # amb-boxmodel: articulated models of flat-pack boxes (thesis Chapter 6)
//!
//! ```
//! use amb_boxmodel::direct::{DirectConfig, minimise};
//! // Branin: three global minima with f* = 0.397887 (thesis 6.4.2.3 uses
//! // DIRECT-L to track boxes; here it finds a test function's minimum).
//! let branin = |x: &[f64]| {
//!     let pi = std::f64::consts::PI;
//!     let t = x[1] - 5.1 / (4.0 * pi * pi) * x[0] * x[0] + 5.0 / pi * x[0] - 6.0;
//!     t * t + 10.0 * (1.0 - 1.0 / (8.0 * pi)) * x[0].cos() + 10.0
//! };
//! let r = minimise(branin, &[-5.0, 0.0], &[10.0, 15.0], 300, &DirectConfig::default())?;
//! assert!((r.f_best - 0.397887).abs() < 1e-3);
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```
//!
//! ```
//! use amb_boxmodel::model::{BoxModel, BoxModelConfig};
//! use glam::DVec2;
//! // The box model of 6.4.1: a 0.3 m square outline, canonical pose.
//! let square = [DVec2::new(0.0, 0.0), DVec2::new(0.3, 0.0), DVec2::new(0.3, 0.3), DVec2::new(0.0, 0.3)];
//! let model = BoxModel::from_polygon(&square, &BoxModelConfig::default())?;
//! assert_eq!(model.len(), 4 * 60); // 5 mm apart
//! assert!(model.edge_points().iter().sum::<DVec2>().length() < 1e-12); // mean at the origin
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```
//!
//! Modules, in the order the robot uses them: [`outline`] (6.4.4, the
//! outline from an image), [`model`] (6.4.1, the box model: edge points,
//! normals, hinges, faces and their poses), [`propose`] (beyond 6.4.4.1:
//! potential hinges from creases and concave outline points), [`fitness`]
//! (6.4.2.2, `boxfit`; its edges from [`edges`], a fast Canny), [`init`]
//! (6.4.3, finding the box by an exhaustive search on an image pyramid),
//! [`track`] (6.4.2.3, frame-to-frame tracking, with [`direct`]: DIRECT-L,
//! Gablonsky & Kelley 2001), [`hinge`] (6.4.4.2–6.4.4.3: placing a hinge
//! on the test line, the test motion and the haptic test), [`refine`]
//! (6.4.4.4: the visual test and eq. 6.15) and [`explore`] (6.4.4, 6.5:
//! the whole experiment, `BoxExplorer`, on any robot with a holding arm, a
//! test arm with an effort sensor and two calibrated cameras).
//! `examples/boxes.rs` runs it on the simulator; docs/CHAPTER6.md is the
//! guide, with the results.
//! Faces are not triangulated: nothing here renders them (the edge and
//! colour fitness of 6.4.2 need edge points and face outlines only).
//!
//! With the cargo feature `nlopt` (needs cmake), `tests/nlopt_cross_check.rs`
//! and `benches/direct.rs` also run NLopt's own `NLOPT_GN_DIRECT_L`.

pub mod direct;
pub mod edges;
mod error;
pub mod explore;
pub mod fitness;
mod geom;
pub mod hinge;
pub mod init;
pub mod model;
pub mod outline;
pub mod propose;
pub mod refine;
pub mod track;

pub use error::BoxModelError;
