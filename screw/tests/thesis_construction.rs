//! The decomposition against the thesis's own construction (4.2.4.2), coded
//! literally as the slow, obvious reference: ŝ as the eigenvector of R for
//! eigenvalue 1, θ from the trace (eq. 4.16), d = ŝ · t (eq. 4.17), and s₀
//! as the intersection of the planes bisecting x→x′ and x′→x″ (eq. 4.18,
//! 4.19, Fig. 4.9), with the plane ŝ · p = 0 fixing the point closest to the
//! origin; at θ = π, the midpoint of x and x′.

mod common;

use std::f64::consts::PI;

use amb_screw::{RigidTransform, Screw, ScrewMotion};
use glam::{DMat3, DVec3};
use proptest::prelude::*;

use common::screw_mismatch;

/// The thesis's method. `None` if it finds no usable point x.
fn thesis_decompose(t: &RigidTransform) -> Option<Screw> {
    let r = t.rotation();
    let m = r - DMat3::IDENTITY;
    // Null vector of R − I: the largest cross product of two of its rows.
    let rows = [m.row(0), m.row(1), m.row(2)];
    let axis = [
        rows[0].cross(rows[1]),
        rows[1].cross(rows[2]),
        rows[2].cross(rows[0]),
    ]
    .into_iter()
    .max_by(|a, b| a.length().total_cmp(&b.length()))?
    .try_normalize()?;
    // eq. 4.16, with trace(R) (the 3x3 block of T).
    let trace = r.x_axis.x + r.y_axis.y + r.z_axis.z;
    let theta = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    // The eigenvector's sign is arbitrary: take the one for which R turns
    // by +θ (R − Rᵀ = 2 sin θ [ŝ]×).
    let skew = DVec3::new(
        r.y_axis.z - r.z_axis.y,
        r.z_axis.x - r.x_axis.z,
        r.x_axis.y - r.y_axis.x,
    );
    let axis = if skew.dot(axis) < 0.0 { -axis } else { axis };
    let d = axis.dot(t.translation()); // eq. 4.17
    let apply = |x: DVec3| t.transform_point(x) - axis * d; // eq. 4.18, 4.19
    // "A maximum of 3 non co-linear points need to be tested."
    for x in [DVec3::X, DVec3::Y, DVec3::Z] {
        let x1 = apply(x);
        let x2 = apply(x1);
        if (x1 - x).length() < 1e-6 {
            continue; // x is (nearly) on the axis
        }
        let point = if (PI - theta).abs() < 1e-6 {
            // "For the special case of θ = π, s₀ is set as the midpoint
            // between x and x′", then moved along the axis to the plane ŝ·p = 0.
            let mid = 0.5 * (x + x1);
            mid - axis * axis.dot(mid)
        } else {
            // Bisecting planes: n·p = n·midpoint, n = x′ − x and x″ − x′.
            let (n1, n2) = (x1 - x, x2 - x1);
            let normals = DMat3::from_cols(n1, n2, axis).transpose();
            let rhs = DVec3::new(n1.dot(0.5 * (x + x1)), n2.dot(0.5 * (x1 + x2)), 0.0);
            normals.inverse() * rhs
        };
        return Screw::new(axis, point, theta, d).ok();
    }
    None
}

fn screw_strategy() -> impl Strategy<Value = Screw> {
    let axis = (-1.0..1.0_f64, -1.0..1.0_f64, -1.0..1.0_f64)
        .prop_filter_map("normalisable", |(x, y, z)| {
            DVec3::new(x, y, z).try_normalize()
        });
    let point =
        (-3.0..3.0_f64, -3.0..3.0_f64, -3.0..3.0_f64).prop_map(|(x, y, z)| DVec3::new(x, y, z));
    // acos of the trace is the reference's weak point near 0 and π, so the
    // comparison stays where it is accurate, plus π itself (midpoint rule).
    let theta = prop_oneof![0.05..(PI - 0.05), Just(PI)];
    (axis, point, theta, -1.0..1.0_f64)
        .prop_map(|(a, p, th, d)| Screw::new(a, p, th, d).expect("valid screw"))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn decompose_agrees_with_the_thesis_construction(screw in screw_strategy()) {
        let t = screw.to_transform();
        let reference = thesis_decompose(&t);
        prop_assert!(reference.is_some(), "the thesis method found no point x for {screw:?}");
        let Some(reference) = reference else { unreachable!() };
        let ScrewMotion::Screw(found) = Screw::decompose(&t) else {
            return Err(TestCaseError::fail(format!("no screw for {screw:?}")));
        };
        // acos loses accuracy near π: θ from the trace is good to ~1e-8 there.
        let tol = if (PI - screw.angle()).abs() < 1e-6 { 1e-7 } else { 1e-9 };
        if let Some(why) = screw_mismatch(&found, &reference, tol, tol, tol) {
            prop_assert!(false, "{}", why);
        }
    }
}
