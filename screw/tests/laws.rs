//! The algebraic laws of SE(3) as a reusable suite (after sophus-rs): it
//! takes the implementation under test as functions, refuses to pass on an
//! empty case list, and is shown to catch broken implementations, so it is
//! not a test that cannot fail.

mod common;

use std::f64::consts::PI;

use amb_screw::{RigidTransform, Twist, se3, so3};
use glam::{DQuat, DVec3};
use proptest::prelude::*;

use common::{max_abs_diff, transform_diff, twist_diff};

/// An implementation of exp and log to check.
struct Se3Impl {
    exp: fn(&Twist) -> RigidTransform,
    log: fn(&RigidTransform) -> Twist,
}

fn amb_exp(xi: &Twist) -> RigidTransform {
    se3::exp(xi).expect("test twists are finite")
}

const AMB: Se3Impl = Se3Impl {
    exp: amb_exp,
    log: se3::log,
};

/// Tolerance for a law whose values have size `scale` (m or rad).
fn tol(scale: f64) -> f64 {
    1e-10 * (1.0 + scale)
}

/// Checks every law on every case. Returns the number of law instances
/// checked, or the first violation. Empty case lists are an error, not a
/// vacuous pass.
fn check_laws(
    imp: &Se3Impl,
    twists: &[Twist],
    transforms: &[RigidTransform],
) -> Result<usize, String> {
    if twists.is_empty() || transforms.is_empty() {
        return Err(format!(
            "refusing to pass on {} twists and {} transforms",
            twists.len(),
            transforms.len()
        ));
    }
    let exp = imp.exp;
    let log = imp.log;
    let mut checked = 0;
    let mut law = |ok: bool, what: String| {
        checked += 1;
        if ok { Ok(()) } else { Err(what) }
    };
    for t in transforms {
        let scale = t.translation().length();
        // exp ∘ log = id on SE(3).
        law(
            transform_diff(&exp(&log(t)), t) <= tol(scale),
            format!("exp(log T) ≠ T for {t:?}"),
        )?;
        // log(T⁻¹) = −log(T) inside the principal range.
        let w = log(t);
        if w.omega.length() < PI - 1e-6 {
            let inv = log(&t.inverse());
            law(
                twist_diff(&inv, &w.scaled(-1.0)) <= tol(scale),
                format!("log(T⁻¹) ≠ −log T for {t:?}"),
            )?;
        }
        for u in transforms {
            // Ad_{TU} = Ad_T Ad_U.
            let (a, b, ab) = (t.adjoint(), u.adjoint(), (*t * *u).adjoint());
            let mut product = [0.0; 36];
            for i in 0..6 {
                for j in 0..6 {
                    product[6 * i + j] = (0..6).map(|k| a[i][k] * b[k][j]).sum();
                }
            }
            let ab: Vec<f64> = ab.iter().flatten().copied().collect();
            let s = scale + u.translation().length();
            law(
                max_abs_diff(&product, &ab) <= tol(s * s),
                "Ad_{TU} ≠ Ad_T Ad_U".into(),
            )?;
        }
    }
    for xi in twists {
        let scale = xi.v.length();
        let t = exp(xi);
        // log ∘ exp = id inside the principal range |ω| < π.
        if xi.omega.length() < PI {
            law(
                twist_diff(&log(&t), xi) <= tol(scale),
                format!("log(exp ξ) ≠ ξ for {xi:?}"),
            )?;
        }
        // exp(−ξ) = exp(ξ)⁻¹.
        law(
            transform_diff(&exp(&xi.scaled(-1.0)), &t.inverse()) <= tol(scale),
            format!("exp(−ξ) ≠ exp(ξ)⁻¹ for {xi:?}"),
        )?;
        // One-parameter subgroup: exp(aξ) exp(bξ) = exp((a + b)ξ).
        let split = exp(&xi.scaled(0.3)) * exp(&xi.scaled(0.7));
        law(
            transform_diff(&split, &t) <= tol(scale),
            format!("exp(.3ξ)exp(.7ξ) ≠ exp ξ for {xi:?}"),
        )?;
        for g in transforms {
            // Adjoint: T exp(ξ) T⁻¹ = exp(Ad_T ξ).
            let lhs = *g * t * g.inverse();
            let rhs = exp(&g.adjoint_apply(xi));
            let s = scale + g.translation().length() * (1.0 + xi.omega.length());
            law(
                transform_diff(&lhs, &rhs) <= tol(s),
                format!("T exp(ξ) T⁻¹ ≠ exp(Ad_T ξ) for {xi:?}, {g:?}"),
            )?;
        }
    }
    Ok(checked)
}

/// Hand-picked twists: the edge cases of the crate's numerics.
fn edge_twists() -> Vec<Twist> {
    let axis = DVec3::new(0.36, 0.48, -0.8);
    let v = DVec3::new(0.3, -1.1, 0.6);
    [
        0.0,
        1e-12,
        1e-9,
        1e-5,
        0.0999,
        0.1001,
        1.0,
        2.5,
        PI - 1e-6,
        PI - 1e-9,
        PI,
    ]
    .into_iter()
    .flat_map(|theta| {
        [
            Twist::new(axis * theta, v),
            Twist::new(axis * theta, v * 100.0),
            Twist::new(axis * theta, DVec3::ZERO),
        ]
    })
    .collect()
}

fn edge_transforms() -> Vec<RigidTransform> {
    let q = |axis: DVec3, angle: f64| DQuat::from_axis_angle(axis.normalize(), angle);
    [
        (DQuat::IDENTITY, DVec3::ZERO),
        (DQuat::IDENTITY, DVec3::new(0.5, 0.0, -2.0)),
        (q(DVec3::Z, 1e-9), DVec3::new(1.0, 2.0, 3.0)),
        (
            q(DVec3::new(1.0, -2.0, 0.5), 1.3),
            DVec3::new(-0.2, 0.4, 1.5),
        ),
        (
            q(DVec3::new(0.0, 1.0, 1.0), PI - 1e-9),
            DVec3::new(30.0, -10.0, 5.0),
        ),
        (q(DVec3::new(0.2, 0.3, -1.0), PI), DVec3::new(0.1, 0.1, 0.1)),
    ]
    .into_iter()
    .map(|(r, t)| RigidTransform::from_rotation_translation(r, t).expect("rigid"))
    .collect()
}

#[test]
fn laws_hold_on_edge_cases() {
    let (twists, transforms) = (edge_twists(), edge_transforms());
    let checked = check_laws(&AMB, &twists, &transforms).expect("laws hold");
    // Every case contributed at least its per-case laws (counted, not assumed).
    assert!(
        checked
            >= twists.len() * (2 + transforms.len()) + transforms.len() * (1 + transforms.len())
    );
}

#[test]
fn laws_refuse_empty_case_lists() {
    assert!(check_laws(&AMB, &[], &edge_transforms()).is_err());
    assert!(check_laws(&AMB, &edge_twists(), &[]).is_err());
}

/// exp without the left Jacobian (t = v): a classic mistake.
#[test]
fn laws_catch_exp_without_left_jacobian() {
    fn broken(xi: &Twist) -> RigidTransform {
        let r = DQuat::from_scaled_axis(xi.omega);
        RigidTransform::from_rotation_translation(r, xi.v).expect("rigid")
    }
    let imp = Se3Impl {
        exp: broken,
        log: se3::log,
    };
    assert!(check_laws(&imp, &edge_twists(), &edge_transforms()).is_err());
}

/// log whose axis always comes from the skew part of R: fine for small
/// angles, wrong near π, which the edge cases include.
#[test]
fn laws_catch_log_that_ignores_the_symmetric_part() {
    fn naive(t: &RigidTransform) -> Twist {
        let r = t.rotation();
        let skew = so3::vee(r - r.transpose());
        let theta = so3::angle(r);
        let omega = if theta == 0.0 {
            DVec3::ZERO
        } else {
            skew * (theta / (2.0 * theta.sin()))
        };
        let good = se3::log(t);
        Twist::new(omega, good.v)
    }
    let imp = Se3Impl {
        exp: amb_exp,
        log: naive,
    };
    let err = check_laws(&imp, &edge_twists(), &edge_transforms()).expect_err("caught");
    assert!(err.contains("log"), "{err}");
}

/// exp that rotates the wrong way (left-handed), as a transposed hat
/// matrix would.
#[test]
fn laws_catch_exp_with_wrong_rotation_sense() {
    fn broken(xi: &Twist) -> RigidTransform {
        amb_exp(&Twist::new(-xi.omega, xi.v))
    }
    let imp = Se3Impl {
        exp: broken,
        log: se3::log,
    };
    assert!(check_laws(&imp, &edge_twists(), &edge_transforms()).is_err());
}

fn twist_strategy() -> impl Strategy<Value = Twist> {
    let axis = (-1.0..1.0_f64, -1.0..1.0_f64, -1.0..1.0_f64)
        .prop_filter_map("normalisable", |(x, y, z)| {
            DVec3::new(x, y, z).try_normalize()
        });
    let theta = prop_oneof![Just(0.0), Just(1e-9), Just(PI - 1e-9), Just(PI), 0.0..PI];
    let v = (-5.0..5.0_f64, -5.0..5.0_f64, -5.0..5.0_f64);
    (axis, theta, v).prop_map(|(a, th, (x, y, z))| Twist::new(a * th, DVec3::new(x, y, z)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// The same suite on random twists, and on random transforms made from
    /// them (so the transform cases include θ = π and θ ≈ 0 as well).
    #[test]
    fn laws_hold_on_random_cases(twists in prop::collection::vec(twist_strategy(), 1..6)) {
        let transforms: Vec<RigidTransform> = twists.iter().map(amb_exp).collect();
        let checked = check_laws(&AMB, &twists, &transforms);
        prop_assert!(matches!(checked, Ok(n) if n > 0), "{checked:?}");
    }
}
