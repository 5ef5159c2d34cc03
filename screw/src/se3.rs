//! SE(3) and se(3): the twist type, hat, vee, exp and log.
//!
//! Twists are `[ω, v]`, rotation first (see the crate docs): ω ∈ ℝ³ in rad
//! (or rad/s for a velocity) and v ∈ ℝ³ in m (or m/s), and
//!
//! ```text
//! hat([ω, v]) = ⎡ hat(ω)  v ⎤ ∈ se(3)
//!               ⎣   0     0 ⎦
//! ```
//!
//! with `hat(ω)` of [`so3::hat`] (eq. 4.12). v is the velocity of the
//! point at the origin of the frame the twist is expressed in, not of a
//! point on the screw axis: a screw with axis (ŝ, s₀), angle θ and
//! displacement d has the twist `[θŝ, θ s₀ × ŝ + d ŝ]`
//! ([`Screw::to_twist`](crate::Screw::to_twist)).

use glam::{DMat3, DMat4, DVec3};

use crate::rigid::check_magnitude;
use crate::{RigidTransform, ScrewError, series, so3};

/// A twist `[ω, v]` (rotation first): ω in rad, v in m (or rad/s and m/s
/// for a velocity). Plain data; [`exp`] checks it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Rotational part ω (rad, or rad/s): θ = |ω| is the rotation angle and
    /// ω/|ω| the axis direction.
    pub omega: DVec3,
    /// Translational part v (m, or m/s).
    pub v: DVec3,
}

impl Twist {
    /// The zero twist (`exp` of it is the identity).
    pub const ZERO: Self = Self {
        omega: DVec3::ZERO,
        v: DVec3::ZERO,
    };

    /// From its rotational part ω (rad) and translational part v (m).
    pub const fn new(omega: DVec3, v: DVec3) -> Self {
        Self { omega, v }
    }

    /// From `[ω_x, ω_y, ω_z, v_x, v_y, v_z]` (rotation first).
    pub const fn from_array(a: [f64; 6]) -> Self {
        Self {
            omega: DVec3::new(a[0], a[1], a[2]),
            v: DVec3::new(a[3], a[4], a[5]),
        }
    }

    /// As `[ω_x, ω_y, ω_z, v_x, v_y, v_z]` (rotation first).
    pub const fn to_array(&self) -> [f64; 6] {
        [
            self.omega.x,
            self.omega.y,
            self.omega.z,
            self.v.x,
            self.v.y,
            self.v.z,
        ]
    }

    /// The twist multiplied by a scalar (e.g. a joint angle times a unit
    /// joint twist).
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            omega: self.omega * factor,
            v: self.v * factor,
        }
    }

    /// [`hat`] of this twist.
    pub fn hat(&self) -> DMat4 {
        hat(self)
    }

    /// [`exp`] of this twist.
    ///
    /// # Errors
    /// As [`exp`].
    pub fn exp(&self) -> Result<RigidTransform, ScrewError> {
        exp(self)
    }
}

/// Hat of se(3), eq. 4.12 extended to twists: the 4x4 matrix
/// `[[hat(ω), v], [0, 0]]` (see the module docs; units those of ω and v),
/// so that `hat(ξ) · (x, 1)ᵀ = (ω × x + v, 0)ᵀ` is the velocity of
/// point x.
pub fn hat(twist: &Twist) -> DMat4 {
    let w = so3::hat(twist.omega);
    DMat4::from_cols(
        w.x_axis.extend(0.0),
        w.y_axis.extend(0.0),
        w.z_axis.extend(0.0),
        twist.v.extend(0.0),
    )
}

/// Vee of se(3), the inverse of [`hat`]: ω from the upper-left 3x3 block
/// (read as in [`so3::vee`]) and v from the last column. It does not check
/// that `m` lies in se(3).
pub fn vee(m: DMat4) -> Twist {
    let block = DMat3::from_cols(
        m.x_axis.truncate(),
        m.y_axis.truncate(),
        m.z_axis.truncate(),
    );
    Twist::new(so3::vee(block), m.w_axis.truncate())
}

/// Exponential map se(3) → SE(3), `exp(hat(ξ))` in closed form:
///
/// ```text
/// exp([ω, v]) = ⎡ exp(ω)  V v ⎤,   V = I + B(θ) Ω + C(θ) Ω²,
///               ⎣   0      1  ⎦
/// Ω = hat(ω), θ = |ω|, B = (1 − cos θ)/θ², C = (θ − sin θ)/θ³
/// ```
///
/// with exp(ω) by Rodrigues ([`so3::exp`], eq. 4.11) and C by its Taylor
/// series below θ = 0.1 rad, so exp is exact at θ = 0 (V = I) and keeps
/// full accuracy for θ ~ 1e-9. V is the left Jacobian of SO(3). Any |ω|
/// is accepted (angles beyond π wrap). For a unit-speed screw twist
/// exp(θ ξ̂) is the transform of eq. 4.10.
///
/// # Errors
/// [`ScrewError::NonFinite`] or [`ScrewError::OutOfRange`] (index in
/// `[ω, v]` order) if a component is not finite or exceeds
/// [`MAX_MAGNITUDE`](crate::MAX_MAGNITUDE).
pub fn exp(twist: &Twist) -> Result<RigidTransform, ScrewError> {
    check_magnitude("twist", &twist.to_array())?;
    let theta = twist.omega.length();
    let k = so3::hat(twist.omega);
    let k2 = k * k;
    let rotation = so3::exp(twist.omega);
    let v = DMat3::IDENTITY
        + k * series::one_minus_cos_over_sq(theta)
        + k2 * series::theta_minus_sin_over_cube(theta);
    let translation = v * twist.v;
    check_magnitude("exp translation", &translation.to_array())?;
    Ok(RigidTransform::from_parts_unchecked(rotation, translation))
}

/// Logarithm SE(3) → se(3): the twist `[ω, v]` with |ω| = θ ∈ [0, π] and
/// `exp(log(T)) = T`:
///
/// ```text
/// ω = log(R)   (so3::log: skew part for θ ≤ π/2, symmetric part above)
/// v = V⁻¹ t,   V⁻¹ = I − ½ Ω + D(θ) Ω²,   D = (1 − (θ/2) cot(θ/2)) / θ²
/// ```
///
/// (The thesis works with screws, not twists; this is the twist form of its
/// decomposition, eq. 4.13–4.17, with [`Screw::to_twist`](crate::Screw::to_twist)
/// relating the two.) ω in rad, v in m.
///
/// D comes from its Taylor series below θ = 0.1 rad (exact at θ = 0, where
/// log is `[0, t]`). V⁻¹ is regular on the whole principal range (singular
/// only at θ = 2π). At θ = π exactly both ±ω are logarithms; the sign rule
/// is that of [`so3::log`], and v is computed for the ω chosen, so exp of
/// the result is T either way.
pub fn log(transform: &RigidTransform) -> Twist {
    let omega = so3::log(transform.rotation());
    let theta = omega.length();
    let k = so3::hat(omega);
    let v_inv = DMat3::IDENTITY - k * 0.5 + (k * k) * series::inv_left_jacobian_coeff(theta);
    Twist::new(omega, v_inv * transform.translation())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The homogeneous point (x, 1).
    fn point4(x: DVec3) -> glam::DVec4 {
        x.extend(1.0)
    }

    #[test]
    fn hat_vee_round_trip_and_layout() {
        let xi = Twist::from_array([0.1, 0.2, 0.3, 4.0, 5.0, 6.0]);
        assert_eq!(vee(hat(&xi)), xi);
        let m = hat(&xi);
        assert_eq!(m.row(0).to_array(), [0.0, -0.3, 0.2, 4.0]);
        assert_eq!(m.row(3).to_array(), [0.0; 4]);
        // Velocity of a point: ω × x + v.
        let x = DVec3::new(1.0, -2.0, 0.5);
        let vel = (m * point4(x)).truncate();
        assert!((vel - (xi.omega.cross(x) + xi.v)).length() < 1e-15);
    }

    /// exp(hat(ξ)) by its power series Σ hat(ξ)ⁿ/n!, the obvious slow
    /// reference, against the closed form.
    #[test]
    fn exp_matches_matrix_power_series() {
        for xi in [
            Twist::from_array([0.3, -0.2, 0.9, 0.5, 1.0, -2.0]),
            Twist::from_array([1.9, 1.2, -1.4, -0.1, 0.3, 0.7]),
            Twist::from_array([1e-9, 0.0, -2e-9, 1.0, 2.0, 3.0]),
            Twist::from_array([0.0, 0.0, 0.0, 1.0, 2.0, 3.0]),
        ] {
            let m = hat(&xi);
            let mut term = DMat4::IDENTITY;
            let mut sum = DMat4::IDENTITY;
            for n in 1..60 {
                term = term * m * (1.0 / n as f64);
                sum += term;
            }
            let closed = DMat4::from(exp(&xi).expect("finite").to_affine());
            let err = (sum - closed)
                .to_cols_array()
                .iter()
                .fold(0.0_f64, |a, x| a.max(x.abs()));
            assert!(err < 1e-13, "{xi:?}: {err}");
        }
    }

    #[test]
    fn log_of_translation_is_exact() {
        let t = RigidTransform::from_translation(DVec3::new(0.1, -2.0, 3.0)).expect("finite");
        assert_eq!(log(&t), Twist::new(DVec3::ZERO, DVec3::new(0.1, -2.0, 3.0)));
        assert_eq!(log(&RigidTransform::IDENTITY), Twist::ZERO);
    }

    #[test]
    fn exp_rejects_non_finite_and_huge() {
        let nan = Twist::from_array([0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]);
        assert!(matches!(
            exp(&nan),
            Err(ScrewError::NonFinite {
                what: "twist",
                index: 1,
                ..
            })
        ));
        let huge = Twist::from_array([0.0, 0.0, 0.0, 0.0, 0.0, 1e200]);
        assert!(matches!(
            exp(&huge),
            Err(ScrewError::OutOfRange {
                what: "twist",
                index: 5,
                ..
            })
        ));
    }
}
