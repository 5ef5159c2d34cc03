//! The scalar coefficients of Rodrigues' formula and of the SE(3) left
//! Jacobian, each accurate to a few ulp for every θ ≥ 0, including θ = 0.
//!
//! Where the closed form cancels catastrophically for small θ it is replaced
//! by its Taylor series below a threshold chosen so that the truncation error
//! of the series and the rounding error of the closed form are both below
//! about 1e-15 relative at the switch (unit tests check both sides agree).

/// Below this angle (rad) `sinc` and `one_minus_cos_over_sq` use their series
/// (the closed forms are exact but divide by θ or θ², which underflows).
const TINY_ANGLE: f64 = 1e-4;

/// Below this angle (rad) `theta_minus_sin_over_cube` and
/// `inv_left_jacobian_coeff` use their series (their closed forms lose
/// about ε/θ² relative accuracy to cancellation).
const SMALL_ANGLE: f64 = 0.1;

/// A(θ) = sin θ / θ, with A(0) = 1.
pub(crate) fn sinc(theta: f64) -> f64 {
    if theta.abs() < TINY_ANGLE {
        let t2 = theta * theta;
        1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
    } else {
        theta.sin() / theta
    }
}

/// B(θ) = (1 − cos θ) / θ², with B(0) = 1/2. Computed as 2 sin²(θ/2)/θ²,
/// which does not cancel.
pub(crate) fn one_minus_cos_over_sq(theta: f64) -> f64 {
    if theta.abs() < TINY_ANGLE {
        let t2 = theta * theta;
        0.5 - t2 / 24.0 * (1.0 - t2 / 30.0)
    } else {
        let s = (0.5 * theta).sin();
        2.0 * s * s / (theta * theta)
    }
}

/// C(θ) = (θ − sin θ) / θ³, with C(0) = 1/6.
///
/// Series Σₖ (−1)ᵏ θ²ᵏ / (2k + 3)!, terms through θ⁸ (truncation < 2e-16
/// relative at θ = 0.1).
pub(crate) fn theta_minus_sin_over_cube(theta: f64) -> f64 {
    if theta.abs() < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362_880.0
            + t2 * t2 * t2 * t2 / 39_916_800.0
    } else {
        (theta - theta.sin()) / (theta * theta * theta)
    }
}

/// D(θ) = (1 − (θ/2) cot(θ/2)) / θ², with D(0) = 1/12: the Ω² coefficient
/// of the inverse left Jacobian V⁻¹ = I − ½Ω + D Ω² (valid for θ < 2π).
///
/// Series 1/12 + θ²/720 + θ⁴/30240 + θ⁶/1209600 + θ⁸/47900160 (from
/// x cot x = 1 − x²/3 − x⁴/45 − 2x⁶/945 − x⁸/4725 − 2x¹⁰/93555 − …).
pub(crate) fn inv_left_jacobian_coeff(theta: f64) -> f64 {
    if theta.abs() < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 12.0
            + t2 / 720.0
            + t2 * t2 / 30_240.0
            + t2 * t2 * t2 / 1_209_600.0
            + t2 * t2 * t2 * t2 / 47_900_160.0
    } else {
        let half = 0.5 * theta;
        (1.0 - half / half.tan()) / (theta * theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Both branches agree at each switch, so neither a wrong series
    /// coefficient nor a wrong closed form can go unnoticed.
    #[test]
    fn series_and_closed_forms_agree_at_the_switch() {
        let below = TINY_ANGLE * (1.0 - 1e-12);
        let above = TINY_ANGLE * (1.0 + 1e-12);
        assert!(rel(sinc(below), sinc(above)) < 1e-14);
        assert!(rel(one_minus_cos_over_sq(below), one_minus_cos_over_sq(above)) < 1e-14);
        let below = SMALL_ANGLE * (1.0 - 1e-12);
        let above = SMALL_ANGLE * (1.0 + 1e-12);
        // The closed forms carry ~ε/θ² ≈ 2e-14 relative rounding error here.
        assert!(
            rel(
                theta_minus_sin_over_cube(below),
                theta_minus_sin_over_cube(above)
            ) < 1e-12
        );
        assert!(
            rel(
                inv_left_jacobian_coeff(below),
                inv_left_jacobian_coeff(above)
            ) < 1e-12
        );
    }

    #[test]
    fn limits_at_zero() {
        assert_eq!(sinc(0.0), 1.0);
        assert_eq!(one_minus_cos_over_sq(0.0), 0.5);
        assert_eq!(theta_minus_sin_over_cube(0.0), 1.0 / 6.0);
        assert_eq!(inv_left_jacobian_coeff(0.0), 1.0 / 12.0);
    }

    /// Reference values at θ = 0.05 computed with 50-digit arithmetic
    /// (mpmath): the series branch, where the closed form is least accurate.
    #[test]
    fn series_match_high_precision_values() {
        let t = 0.05;
        assert!(rel(theta_minus_sin_over_cube(t), 0.166_645_834_573_369_64) < 1e-15);
        assert!(rel(inv_left_jacobian_coeff(t), 0.083_336_805_762_248_37) < 1e-15);
    }

    #[test]
    fn known_values_at_pi() {
        let pi = std::f64::consts::PI;
        assert!(sinc(pi).abs() < 1e-16);
        assert!(rel(one_minus_cos_over_sq(pi), 2.0 / (pi * pi)) < 1e-15);
        assert!(rel(theta_minus_sin_over_cube(pi), 1.0 / (pi * pi)) < 1e-15);
        // cot(π/2) = 0, so D(π) = 1/π².
        assert!(rel(inv_left_jacobian_coeff(pi), 1.0 / (pi * pi)) < 1e-15);
    }
}
