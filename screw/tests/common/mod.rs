//! Helpers shared by the integration tests.
#![allow(dead_code)] // each test binary uses a different subset

use amb_screw::{RigidTransform, Screw, Twist};

/// Largest absolute difference between two equally long slices.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "compared slices differ in length");
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
}

/// Largest entry difference of two transforms' 4x4 matrices.
pub fn transform_diff(a: &RigidTransform, b: &RigidTransform) -> f64 {
    max_abs_diff(&a.to_row_major(), &b.to_row_major())
}

/// Largest component difference of two twists.
pub fn twist_diff(a: &Twist, b: &Twist) -> f64 {
    max_abs_diff(&a.to_array(), &b.to_array())
}

/// How well s₀ is determined by a 4x4 matrix of f64 (m): t carries an
/// absolute rounding error of about ε|t|, and s₀ = ½(t⊥ + cot(θ/2) ŝ × t⊥)
/// amplifies it by 1/(2 sin(θ/2)). `base` is the tolerance a well-conditioned
/// case is held to.
pub fn point_tolerance(base: f64, theta: f64, translation_norm: f64) -> f64 {
    base + 16.0 * f64::EPSILON * translation_norm / (0.5 * theta).sin().abs()
}

/// `None` if `found` describes the same screw as `want` (θ ∈ (0, π]):
/// axis and angle within `tol`, displacement within `d_tol` (m), point
/// within `point_tol` (m).
/// At θ = π (within 1e-12) the pair (−ŝ, −d) is accepted too, because it
/// describes the same motion.
pub fn screw_mismatch(
    found: &Screw,
    want: &Screw,
    tol: f64,
    d_tol: f64,
    point_tol: f64,
) -> Option<String> {
    let near_half_turn = (want.angle() - std::f64::consts::PI).abs() < 1e-12;
    let sign = if near_half_turn && found.axis().dot(want.axis()) < 0.0 {
        -1.0
    } else {
        1.0
    };
    let axis = (found.axis() - want.axis() * sign).abs().max_element();
    let angle = (found.angle() - want.angle()).abs();
    let d = (found.displacement() - want.displacement() * sign).abs();
    let point = (found.point() - want.point()).abs().max_element();
    if axis <= tol && angle <= tol && d <= d_tol && point <= point_tol {
        None
    } else {
        Some(format!(
            "found {found:?}, want {want:?}: axis err {axis:e}, angle err {angle:e}, d err {d:e}, point err {point:e} (tol {tol:e}, d tol {d_tol:e}, point tol {point_tol:e})"
        ))
    }
}
