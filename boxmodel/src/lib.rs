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
//! Modules: [`direct`] (DIRECT-L, Gablonsky & Kelley 2001, the optimiser of
//! 6.4.2.3).

pub mod direct;
mod error;

pub use error::BoxModelError;
