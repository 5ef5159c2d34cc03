//! SO(3) and so(3): hat, vee, exp (Rodrigues, eq. 4.11) and log.
//!
//! A rotation vector ω ∈ ℝ³ (rad) has angle θ = |ω| and unit axis ŝ = ω/θ.
//! Matrices are [`DMat3`] (column-major storage; the formulas below are in
//! ordinary row-column notation).

use glam::{DMat3, DVec3};

use crate::series;

/// Hat of so(3), eq. 4.12: the skew-symmetric matrix with
/// `hat(ω) · x = ω × x`.
///
/// ```text
///          ⎡  0   −ω_z   ω_y ⎤
/// hat(ω) = ⎢ ω_z    0   −ω_x ⎥
///          ⎣−ω_y   ω_x    0  ⎦
/// ```
///
/// Units follow ω (rad for a rotation vector, rad/s for an angular velocity).
///
/// ```
/// use glam::DVec3;
/// let (w, x) = (DVec3::new(1.0, 2.0, 3.0), DVec3::new(-4.0, 0.5, 2.0));
/// assert_eq!(amb_screw::so3::hat(w) * x, w.cross(x));
/// ```
pub fn hat(omega: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, omega.z, -omega.y),
        DVec3::new(-omega.z, 0.0, omega.x),
        DVec3::new(omega.y, -omega.x, 0.0),
    )
}

/// Vee of so(3), the inverse of [`hat`]: reads `(M₂₁, M₀₂, M₁₀)` (row,
/// column). It does not check that `m` is skew-symmetric; `vee(hat(ω)) = ω`
/// exactly.
pub fn vee(m: DMat3) -> DVec3 {
    DVec3::new(m.y_axis.z, m.z_axis.x, m.x_axis.y)
}

/// Exponential map so(3) → SO(3), Rodrigues' formula (eq. 4.11 with
/// ω = θŝ):
///
/// ```text
/// exp(ω) = I + A(θ) hat(ω) + B(θ) hat(ω)²,  θ = |ω|,
/// A = sin θ / θ,  B = (1 − cos θ) / θ² = 2 sin²(θ/2) / θ²
/// ```
///
/// with Taylor series for A and B below θ = 1e-4 rad, so `exp(0) = I`
/// exactly and small rotations keep full relative accuracy. `omega` in rad;
/// any magnitude (angles beyond π wrap).
pub fn exp(omega: DVec3) -> DMat3 {
    let theta = omega.length();
    let k = hat(omega);
    DMat3::IDENTITY + k * series::sinc(theta) + (k * k) * series::one_minus_cos_over_sq(theta)
}

/// Angle of a rotation matrix, θ ∈ [0, π] (rad), from eq. 4.16 written
/// robustly as `θ = atan2(|vee(R − Rᵀ)| / 2, (tr R − 1) / 2)`: accurate near
/// 0 (where `acos` of the trace loses half the digits) and near π.
pub fn angle(r: DMat3) -> f64 {
    let skew = vee(r - r.transpose());
    let trace = r.x_axis.x + r.y_axis.y + r.z_axis.z;
    (0.5 * skew.length()).atan2(0.5 * (trace - 1.0))
}

/// Logarithm SO(3) → so(3), eq. 4.14 solved for (ŝ, θ): the rotation
/// vector ω = θŝ with θ ∈ [0, π] (rad) and `exp(log(R)) = R`. `r` must be a rotation matrix (for example
/// [`RigidTransform::rotation`](crate::RigidTransform::rotation)); for other
/// matrices the result is meaningless, but this function never panics.
///
/// - θ = [`angle`]`(R)`.
/// - θ ≤ π/2: ω = vee(R − Rᵀ) / (2 A(θ)), since R − Rᵀ = 2 sin θ hat(ŝ)
///   (eq. 4.11); A(θ) by series near 0, so `log(I) = 0` exactly and
///   θ ~ 1e-9 keeps full relative accuracy.
/// - θ > π/2: the skew part vanishes as θ → π, so the axis comes from the
///   symmetric part instead, (R + Rᵀ)/2 − cos θ I = (1 − cos θ) ŝŝᵀ: ŝ is
///   its column with the largest diagonal entry, normalised. Its sign is
///   taken from the skew part (ŝ · vee(R − Rᵀ) ≥ 0). At θ = π exactly both
///   ±ŝ are correct (exp(πŝ) = exp(−πŝ)); the sign is then whichever the
///   rounding of the skew part favours, and if the skew part is exactly
///   zero, the one whose largest-magnitude component is positive.
pub fn log(r: DMat3) -> DVec3 {
    let skew = vee(r - r.transpose()); // 2 sin θ ŝ
    let theta = angle(r);
    if theta <= std::f64::consts::FRAC_PI_2 {
        return skew / (2.0 * series::sinc(theta));
    }
    let cos = theta.cos();
    let b = (r + r.transpose()) * 0.5 - DMat3::from_diagonal(DVec3::splat(cos));
    let diag = [b.x_axis.x, b.y_axis.y, b.z_axis.z];
    let k = if diag[0] >= diag[1] && diag[0] >= diag[2] {
        0
    } else if diag[1] >= diag[2] {
        1
    } else {
        2
    };
    let column = b.col(k);
    let Some(mut axis) = column.try_normalize().or_else(|| skew.try_normalize()) else {
        // Only reachable for matrices that are not rotations.
        return DVec3::ZERO;
    };
    let along = axis.dot(skew);
    if along < 0.0 || (along == 0.0 && axis[largest_component(axis)] < 0.0) {
        axis = -axis;
    }
    axis * theta
}

fn largest_component(v: DVec3) -> usize {
    let a = v.abs();
    if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn max_abs(m: DMat3) -> f64 {
        m.to_cols_array()
            .iter()
            .fold(0.0_f64, |a, x| a.max(x.abs()))
    }

    #[test]
    fn hat_vee_round_trip() {
        let w = DVec3::new(0.3, -1.5, 2.25);
        assert_eq!(vee(hat(w)), w);
        assert_eq!(hat(w).transpose(), -hat(w));
    }

    /// eq. 4.12 against the thesis's layout, entry by entry (row, column).
    #[test]
    fn hat_matches_eq_4_12_layout() {
        let m = hat(DVec3::new(1.0, 2.0, 3.0));
        let row = |i: usize| m.row(i).to_array();
        assert_eq!(row(0), [0.0, -3.0, 2.0]);
        assert_eq!(row(1), [3.0, 0.0, -1.0]);
        assert_eq!(row(2), [-2.0, 1.0, 0.0]);
    }

    #[test]
    fn exp_matches_glam_axis_angle() {
        for (axis, theta) in [
            (DVec3::Z, 0.7),
            (DVec3::new(1.0, -2.0, 0.5).normalize(), 2.9),
            (DVec3::new(-0.2, 0.1, 1.0).normalize(), PI),
            (DVec3::X, 1e-9),
        ] {
            let ours = exp(axis * theta);
            let glams = DMat3::from_axis_angle(axis, theta);
            assert!(max_abs(ours - glams) < 1e-15, "{axis} {theta}");
        }
    }

    #[test]
    fn log_of_identity_is_exactly_zero() {
        assert_eq!(log(DMat3::IDENTITY), DVec3::ZERO);
        assert_eq!(exp(DVec3::ZERO), DMat3::IDENTITY);
    }

    #[test]
    fn log_near_zero_keeps_relative_accuracy() {
        let w = DVec3::new(3e-10, -4e-10, 1.2e-9);
        let back = log(exp(w));
        assert!((back - w).length() < 1e-15 * w.length(), "{back} vs {w}");
    }

    #[test]
    fn log_at_and_near_pi_uses_symmetric_part() {
        let axis = DVec3::new(0.48, -0.6, 0.64); // unit
        for theta in [PI, PI - 1e-9, PI - 1e-6, 2.0] {
            let back = log(exp(axis * theta));
            let same = (back - axis * theta).length();
            let flipped = (back + axis * theta).length();
            if theta == PI {
                assert!(same.min(flipped) < 1e-14, "θ = π: {back}");
            } else {
                assert!(same < 1e-14, "θ = {theta}: {back}");
            }
        }
    }

    /// Rotation by π about x built exactly (no rounding in the skew part):
    /// the sign rule makes the largest component positive.
    #[test]
    fn exact_half_turn_sign_convention() {
        let r = DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
        assert_eq!(log(r), DVec3::new(PI, 0.0, 0.0));
        let r = DMat3::from_diagonal(DVec3::new(-1.0, -1.0, 1.0));
        assert_eq!(log(r), DVec3::new(0.0, 0.0, PI));
    }

    #[test]
    fn angle_is_accurate_where_acos_is_not() {
        let r = exp(DVec3::new(0.0, 2e-9, 0.0));
        assert!((angle(r) - 2e-9).abs() < 1e-24);
        let r = exp(DVec3::new(0.0, PI - 1e-9, 0.0));
        assert!((angle(r) - (PI - 1e-9)).abs() < 1e-15);
    }
}
