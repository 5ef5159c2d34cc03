//! # amb-screw: rigid motions as screws
//!
//! SE(3)/se(3) exponential and logarithm, and the construction and
//! decomposition of screw motions (Chasles' theorem) with which amb turns
//! the tracked motion of the robot's hand into a joint axis (thesis 4.2.4,
//! eq. 4.10–4.19).
//!
//! ```
//! use amb_screw::{RigidTransform, Screw, ScrewMotion, Twist};
//! use glam::DVec3;
//! use std::f64::consts::FRAC_PI_2;
//!
//! // A revolute joint about z through (1, 0, 0), turned by 90° (eq. 4.10).
//! let joint = Screw::new(DVec3::Z, DVec3::new(1.0, 0.0, 0.0), FRAC_PI_2, 0.0)?;
//! let motion: RigidTransform = joint.to_transform();
//! assert!((motion.transform_point(DVec3::ZERO) - DVec3::new(1.0, -1.0, 0.0)).length() < 1e-15);
//!
//! // Chasles (eq. 4.13–4.19): the transform gives the axis back.
//! let ScrewMotion::Screw(axis) = Screw::decompose(&motion) else { panic!("it rotates") };
//! assert!((axis.point() - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-14);
//! assert!((axis.angle() - FRAC_PI_2).abs() < 1e-15);
//!
//! // The same motion as the exponential of its twist [ω, v].
//! let twist: Twist = motion.log();
//! assert!((twist.omega - DVec3::new(0.0, 0.0, FRAC_PI_2)).length() < 1e-15);
//! assert!(twist.exp()?.to_row_major().iter().zip(motion.to_row_major()).all(|(a, b)| (a - b).abs() < 1e-15));
//! # Ok::<(), amb_screw::ScrewError>(())
//! ```
//!
//! ## Conventions (relied on by every amb crate)
//!
//! - **Twists are `[ω, v]`, rotation first**: ω ∈ ℝ³ the rotation vector
//!   (rad; angle |ω|, axis ω/|ω|) and v ∈ ℝ³ (m), with
//!   `hat([ω, v]) = [[hat(ω), v], [0, 0]]` and `T = exp(hat(ξ))`. v is the
//!   velocity of the frame's origin, not of a point on the axis. The same
//!   order is used by [`Twist::to_array`], by the 6x6
//!   [`RigidTransform::adjoint`], and by pytransform3d's exponential
//!   coordinates and Modern Robotics' screw axes (the test vectors of this
//!   crate come from pytransform3d).
//! - **Transforms act on points** by `x ↦ R x + t` and compose as matrices:
//!   `a_from_c = a_from_b * b_from_c`. A motion observed in the camera frame
//!   is `camera_from_hand_after * camera_from_hand_before.inverse()`; its
//!   screw axis is in camera coordinates.
//! - **Units**: metres for points, translations and displacements, radians
//!   for angles; pitch in m/rad.
//! - **Screws** (ŝ, s₀, θ, d): ŝ unit, s₀ the point of the axis closest to
//!   the origin, θ right-handed about ŝ. Decomposition returns θ ∈ (0, π]
//!   (a negative rotation comes back as a positive one about −ŝ).
//! - **Degenerate motions** are a typed outcome, [`ScrewMotion`]:
//!   `Identity`, `Translation` (θ = 0: axis = translation direction and, by
//!   convention, s₀ = 0, the axis through the origin) or `Screw`.
//! - **Checked inputs**: a [`RigidTransform`] can only be built from a
//!   rotation that is orthonormal and proper to within
//!   [`RIGIDITY_TOLERANCE`] and from finite entries; anything else is a
//!   [`ScrewError`] saying what was wrong and by how much.
//!
//! ## Numerics
//!
//! Every formula is evaluated so that it is accurate for all angles in
//! [0, π]: coefficients that cancel near θ = 0 use Taylor series, the angle
//! comes from `atan2` of the skew and trace parts rather than `acos` of the
//! trace, and near θ = π the axis is read from the symmetric part of R,
//! where the skew part vanishes. See [`so3::log`] and [`Screw::decompose_with`].

mod error;
mod rigid;
mod screw;
pub mod se3;
mod series;
pub mod so3;

pub use error::ScrewError;
pub use rigid::RigidTransform;
pub use screw::{DecomposeConfig, Screw, ScrewMotion};
pub use se3::Twist;

/// Default tolerance (dimensionless) of the rigidity checks: every entry of
/// RᵀR − I, and of the bottom row of a 4x4 matrix minus `[0, 0, 0, 1]`, must
/// be at most this in magnitude. 1e-9 admits rotations computed in f64
/// (errors ~1e-15) and rejects anything visibly scaled or sheared; use the
/// `_with_tolerance` constructors for matrices converted from f32
/// (errors ~1e-7).
pub const RIGIDITY_TOLERANCE: f64 = 1e-9;

/// Largest magnitude (m or rad) of any input component. Far beyond any
/// robot, and small enough that no product or sum formed in this crate can
/// overflow to infinity.
pub const MAX_MAGNITUDE: f64 = 1e150;
