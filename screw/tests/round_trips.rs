//! Property tests: screw → transform → screw and twist → exp → log → exp,
//! over random values mixed with the edge cases (θ = 0 exactly, θ = 1e-9,
//! θ = π exactly, θ = π − 1e-9, negative θ, pure translation, axis through
//! the origin and 100–1000 m away from it).

mod common;

use std::f64::consts::PI;

use amb_screw::{Screw, ScrewMotion, Twist};
use glam::DVec3;
use proptest::prelude::*;

use common::{point_tolerance, screw_mismatch, transform_diff, twist_diff};

fn unit_vector() -> impl Strategy<Value = DVec3> {
    prop_oneof![
        4 => (-1.0..1.0_f64, -1.0..1.0_f64, -1.0..1.0_f64)
            .prop_filter_map("too short to normalise", |(x, y, z)| DVec3::new(x, y, z).try_normalize()),
        1 => prop_oneof![Just(DVec3::X), Just(DVec3::Y), Just(-DVec3::Z)],
    ]
}

/// A point (m): the origin, near it, or far from it.
fn point() -> impl Strategy<Value = DVec3> {
    prop_oneof![
        Just(DVec3::ZERO),
        (-2.0..2.0_f64, -2.0..2.0_f64, -2.0..2.0_f64).prop_map(|(x, y, z)| DVec3::new(x, y, z)),
        (
            -1000.0..1000.0_f64,
            -1000.0..1000.0_f64,
            -1000.0..1000.0_f64
        )
            .prop_map(|(x, y, z)| DVec3::new(x, y, z)),
    ]
}

/// A screw angle (rad), edge cases first.
fn angle() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(1e-9),
        Just(-1e-9),
        Just(PI),
        Just(PI - 1e-9),
        Just(-(PI - 1e-9)),
        1e-6..PI,
        -PI..-1e-6,
    ]
}

/// A displacement along the axis (m).
fn displacement() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), -3.0..3.0_f64, -200.0..200.0_f64]
}

/// The rotation-vector length |ω| (rad) of a twist.
fn twist_angle() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(1e-9),
        Just(PI - 1e-9),
        Just(PI),
        1e-6..PI,
        0.0..1e-3
    ]
}

fn twist() -> impl Strategy<Value = Twist> {
    (unit_vector(), twist_angle(), point()).prop_map(|(axis, theta, v)| Twist::new(axis * theta, v))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]

    #[test]
    fn screw_to_transform_to_screw(axis in unit_vector(), p in point(), theta in angle(), d in displacement()) {
        let screw = Screw::new(axis, p, theta, d).expect("valid screw");
        let t = screw.to_transform();
        let motion = Screw::decompose(&t);
        // Whatever the outcome, it reproduces the transform.
        let scale = 1.0 + t.translation().length();
        prop_assert!(transform_diff(&motion.to_transform(), &t) <= 1e-12 * scale, "{motion:?} does not reproduce {t:?}");
        match motion {
            ScrewMotion::Identity => prop_assert!(theta == 0.0 && d == 0.0, "identity from θ = {theta}, d = {d}"),
            ScrewMotion::Translation(found) => {
                prop_assert!(theta == 0.0 && d != 0.0, "translation from θ = {theta}");
                prop_assert!((found.axis() - axis * d.signum()).length() <= 1e-15);
                prop_assert!((found.displacement() - d.abs()).abs() <= 1e-15 * d.abs());
                prop_assert_eq!(found.point(), DVec3::ZERO);
            }
            ScrewMotion::Screw(found) => {
                prop_assert!(theta != 0.0);
                // Decomposition returns θ ∈ (0, π]: a negative rotation comes back about −ŝ.
                let sign = theta.signum();
                let want = Screw::new(axis * sign, p, theta.abs(), d * sign).expect("valid screw");
                let point_tol = point_tolerance(1e-12 * (1.0 + p.length()), theta, t.translation().length());
                let d_tol = 1e-12 * (1.0 + t.translation().length());
                if let Some(why) = screw_mismatch(&found, &want, 1e-12, d_tol, point_tol) {
                    prop_assert!(false, "{}", why);
                }
            }
        }
    }

    /// exp∘log∘exp = exp, and log∘exp = id inside the principal range
    /// (|ω| < π); at |ω| = π, log returns ±ω.
    #[test]
    fn twist_exp_log_exp(xi in twist()) {
        let t = xi.exp().expect("finite twist");
        let back = t.log();
        let t2 = back.exp().expect("finite twist");
        let scale = 1.0 + xi.v.length();
        prop_assert!(transform_diff(&t, &t2) <= 1e-12 * scale, "exp(log(exp ξ)) ≠ exp ξ for {xi:?}");
        let theta = xi.omega.length();
        if theta < PI {
            prop_assert!(twist_diff(&back, &xi) <= 1e-11 * scale, "log(exp ξ) = {back:?} ≠ {xi:?}");
        } else {
            let same = (back.omega - xi.omega).length() <= 1e-12;
            let opposite = (back.omega + xi.omega).length() <= 1e-12;
            prop_assert!(same || opposite, "|ω| = π: log gave ω = {}", back.omega);
        }
    }

    /// The screw's twist and its transform agree: exp(to_twist) = to_transform.
    #[test]
    fn screw_twist_is_its_exponential_coordinates(axis in unit_vector(), p in point(), theta in angle(), d in displacement()) {
        let screw = Screw::new(axis, p, theta, d).expect("valid screw");
        let by_exp = screw.to_twist().exp().expect("finite twist");
        let scale = 1.0 + p.length() + d.abs();
        prop_assert!(transform_diff(&by_exp, &screw.to_transform()) <= 1e-12 * scale);
    }
}

/// The generators really produce the edge cases the properties claim to
/// cover (a mis-weighted `prop_oneof!` would silently drop them).
#[test]
fn edge_cases_are_generated() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let strategy = angle();
    let mut seen = [false; 4];
    for _ in 0..2000 {
        let a = strategy.new_tree(&mut runner).expect("tree").current();
        for (slot, edge) in seen.iter_mut().zip([0.0, 1e-9, PI, PI - 1e-9]) {
            *slot |= a == edge;
        }
    }
    assert_eq!(seen, [true; 4], "θ = 0, 1e-9, π, π − 1e-9 all generated");
}
