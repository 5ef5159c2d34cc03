//! DIRECT-L on the standard test functions of Jones et al. (1993) and
//! Gablonsky & Kelley (2001), and its behaviour on awkward inputs.

mod common;

use amb_boxmodel::BoxModelError;
use amb_boxmodel::direct::{DirectConfig, HullRule, StopReason, minimise};
use common::{percent_error, problems};

/// Evaluations to reach Jones's stopping rule (percent error < 0.01) with
/// both hull rules, printed as a table (`cargo test -- --nocapture`).
#[test]
fn evaluations_to_reach_one_hundredth_percent() {
    println!("{:<16} {:>10} {:>10}", "problem", "exact/1e-4", "nlopt/0");
    for p in problems() {
        let mut counts = Vec::new();
        for config in [DirectConfig::default(), DirectConfig::nlopt()] {
            let target = if p.f_star == 0.0 {
                1e-4
            } else {
                p.f_star + 1e-4 * p.f_star.abs()
            };
            let config = DirectConfig {
                target: Some(target),
                ..config
            };
            let r = minimise(p.f, &p.lower, &p.upper, 20_000, &config).unwrap();
            counts.push((r.evaluations, r.stop, percent_error(r.f_best, p.f_star)));
        }
        println!(
            "{:<16} {:>10} {:>10}   {:?}",
            p.name, counts[0].0, counts[1].0, counts
        );
    }
}

/// Each test function's minimum is found to Jones's 0.01 % within a
/// budget about twice what this implementation needs (the table above:
/// 104–282 evaluations, 756 for Rosenbrock; not compared number for number
/// with Gablonsky & Kelley's table, which was not at hand).
#[test]
fn known_minima_within_budget() {
    for p in problems() {
        let budget = match p.name {
            "Hartmann 6" => 600,
            "Rosenbrock 2-D" => 1600,
            _ => 400,
        };
        let r = minimise(p.f, &p.lower, &p.upper, budget, &DirectConfig::default()).unwrap();
        let err = percent_error(r.f_best, p.f_star);
        assert!(
            err < 0.01,
            "{}: f = {} vs f* = {} ({err} %)",
            p.name,
            r.f_best,
            p.f_star
        );
        assert!(
            err > -1e-3,
            "{}: below the known minimum: {}",
            p.name,
            r.f_best
        );
        assert_eq!(
            (r.evaluations, r.stop),
            (budget, StopReason::MaxEvaluations)
        );
        assert_eq!((p.f)(&r.x_best), r.f_best);
    }
}

#[test]
fn finds_the_known_minimisers() {
    // Goldstein–Price: (0, −1).
    let r = minimise(
        common::goldstein_price,
        &[-2.0; 2],
        &[2.0; 2],
        400,
        &DirectConfig::default(),
    )
    .unwrap();
    assert!(
        r.x_best[0].abs() < 2e-3 && (r.x_best[1] + 1.0).abs() < 2e-3,
        "{:?}",
        r.x_best
    );
    // Branin: one of (−π, 12.275), (π, 2.275), (9.42478, 2.475).
    let r = minimise(
        common::branin,
        &[-5.0, 0.0],
        &[10.0, 15.0],
        400,
        &DirectConfig::default(),
    )
    .unwrap();
    let minima = [
        (-std::f64::consts::PI, 12.275),
        (std::f64::consts::PI, 2.275),
        (9.42478, 2.475),
    ];
    let d = minima
        .iter()
        .map(|m| (r.x_best[0] - m.0).hypot(r.x_best[1] - m.1))
        .fold(f64::INFINITY, f64::min);
    assert!(d < 0.01, "{:?}", r.x_best);
    // Six-hump camel: (±0.0898, ∓0.7126).
    let r = minimise(
        common::six_hump_camel,
        &[-3.0, -2.0],
        &[3.0, 2.0],
        400,
        &DirectConfig::default(),
    )
    .unwrap();
    assert!((r.x_best[0].abs() - 0.0898).abs() < 5e-3 && (r.x_best[1].abs() - 0.7126).abs() < 5e-3);
    assert!(r.x_best[0] * r.x_best[1] < 0.0);
}

#[test]
fn bounds_are_validated() {
    let c = DirectConfig::default();
    let f = |x: &[f64]| x[0];
    assert_eq!(
        minimise(f, &[], &[], 10, &c),
        Err(BoxModelError::EmptyBounds)
    );
    assert_eq!(
        minimise(f, &[0.0], &[1.0, 2.0], 10, &c),
        Err(BoxModelError::BoundsLengthMismatch { lower: 1, upper: 2 })
    );
    assert!(matches!(
        minimise(f, &[0.0, f64::NAN], &[1.0, 1.0], 10, &c),
        Err(BoxModelError::NonFiniteBound { index: 1, .. })
    ));
    assert!(matches!(
        minimise(f, &[0.0], &[f64::INFINITY], 10, &c),
        Err(BoxModelError::NonFiniteBound { index: 0, .. })
    ));
    assert_eq!(
        minimise(f, &[0.0, 1.0], &[1.0, 1.0], 10, &c),
        Err(BoxModelError::EmptyInterval {
            index: 1,
            lower: 1.0,
            upper: 1.0
        })
    );
    assert!(matches!(
        minimise(f, &[2.0], &[1.0], 10, &c),
        Err(BoxModelError::EmptyInterval { index: 0, .. })
    ));
    // A width that overflows f64.
    assert!(matches!(
        minimise(f, &[-f64::MAX], &[f64::MAX], 10, &c),
        Err(BoxModelError::EmptyInterval { index: 0, .. })
    ));
    assert_eq!(
        minimise(f, &[0.0], &[1.0], 0, &c),
        Err(BoxModelError::ZeroBudget)
    );
}

#[test]
fn config_is_validated() {
    let f = |x: &[f64]| x[0];
    for (c, field) in [
        (
            DirectConfig {
                epsilon: -1.0,
                ..Default::default()
            },
            "epsilon",
        ),
        (
            DirectConfig {
                epsilon: f64::NAN,
                ..Default::default()
            },
            "epsilon",
        ),
        (
            DirectConfig {
                target: Some(f64::NAN),
                ..Default::default()
            },
            "target",
        ),
        (
            DirectConfig {
                x_tol_rel: Some(0.0),
                ..Default::default()
            },
            "x_tol_rel",
        ),
    ] {
        assert!(
            matches!(minimise(f, &[0.0], &[1.0], 10, &c), Err(BoxModelError::InvalidConfig { field: g, .. }) if g == field),
            "{field}"
        );
    }
}

#[test]
fn one_dimensional_functions() {
    // A smooth multimodal 1-D function: sin(x) + sin(10x/3) on [2.7, 7.5],
    // global minimum −1.899599 at x = 5.145735.
    let f = |x: &[f64]| x[0].sin() + (10.0 * x[0] / 3.0).sin();
    let r = minimise(f, &[2.7], &[7.5], 100, &DirectConfig::default()).unwrap();
    assert!((r.x_best[0] - 5.145735).abs() < 1e-3, "{:?}", r.x_best);
    assert!((r.f_best + 1.899599).abs() < 1e-5);
    // A long run in 1-D goes far below f64 resolution of the sides without
    // panicking or stalling.
    let r = minimise(
        |x: &[f64]| (x[0] - 0.3).abs(),
        &[0.0],
        &[1.0],
        20_000,
        &DirectConfig::nlopt(),
    )
    .unwrap();
    assert_eq!(r.evaluations, 20_000);
    assert!(r.f_best < 1e-12, "{}", r.f_best);
}

#[test]
fn constant_function_stops_at_the_budget() {
    for config in [DirectConfig::default(), DirectConfig::nlopt()] {
        let r = minimise(|_: &[f64]| 1.0, &[0.0; 3], &[1.0; 3], 777, &config).unwrap();
        assert_eq!(
            (r.evaluations, r.stop, r.f_best),
            (777, StopReason::MaxEvaluations, 1.0)
        );
        // The first point evaluated (the centre) stays the best.
        assert_eq!(r.x_best, vec![0.5; 3]);
    }
}

#[test]
fn nan_and_infinite_values_are_infeasible() {
    // NaN on the left half, −∞ on a strip: the minimum of (x−0.7)²+(y−0.2)²
    // on the feasible part is still found and no non-finite value is
    // reported as the best.
    let calls = std::cell::Cell::new(0usize);
    let f = |x: &[f64]| {
        calls.set(calls.get() + 1);
        if x[0] < 0.5 {
            f64::NAN
        } else if (0.9..0.95).contains(&x[1]) {
            f64::NEG_INFINITY
        } else {
            (x[0] - 0.7).powi(2) + (x[1] - 0.2).powi(2)
        }
    };
    let r = minimise(f, &[0.0; 2], &[1.0; 2], 500, &DirectConfig::default()).unwrap();
    assert!(r.f_best.is_finite() && r.f_best < 1e-6, "{r:?}");
    assert!(r.infeasible_evaluations > 0);
    assert_eq!(calls.get(), 500);
    // Nothing feasible at all: a typed error, after the whole budget.
    assert_eq!(
        minimise(
            |_: &[f64]| f64::NAN,
            &[0.0; 2],
            &[1.0; 2],
            50,
            &DirectConfig::default()
        ),
        Err(BoxModelError::NoFiniteValue { evaluations: 50 })
    );
    // Infeasible centre, feasible elsewhere.
    let r = minimise(
        |x: &[f64]| {
            if (x[0] - 0.5).abs() < 0.1 {
                f64::INFINITY
            } else {
                x[0]
            }
        },
        &[0.0],
        &[1.0],
        60,
        &DirectConfig::default(),
    )
    .unwrap();
    assert!(r.f_best < 0.01, "{r:?}");
}

#[test]
fn stops_at_the_target_value() {
    let config = DirectConfig {
        target: Some(-3.8),
        ..Default::default()
    };
    let r = minimise(common::hartmann3, &[0.0; 3], &[1.0; 3], 10_000, &config).unwrap();
    assert_eq!(r.stop, StopReason::TargetReached);
    assert!(r.f_best <= -3.8);
    assert!(r.evaluations < 200, "{}", r.evaluations);
    // The target is checked after every evaluation: the last one reached it.
    let mut last = f64::NAN;
    let r2 = minimise(
        |x: &[f64]| {
            last = common::hartmann3(x);
            last
        },
        &[0.0; 3],
        &[1.0; 3],
        10_000,
        &config,
    )
    .unwrap();
    assert_eq!(last, r2.f_best);
}

#[test]
fn stops_after_max_iterations_and_at_x_tolerance() {
    let config = DirectConfig {
        max_iterations: Some(1),
        ..Default::default()
    };
    let r = minimise(common::branin, &[-5.0, 0.0], &[10.0, 15.0], 1000, &config).unwrap();
    // Round 1 samples the centre and c ± δ e_i along both sides.
    assert_eq!(
        (r.iterations, r.evaluations, r.rectangles, r.stop),
        (1, 5, 5, StopReason::MaxIterations)
    );
    let config = DirectConfig {
        max_iterations: Some(0),
        ..Default::default()
    };
    let r = minimise(common::branin, &[-5.0, 0.0], &[10.0, 15.0], 1000, &config).unwrap();
    assert_eq!((r.iterations, r.evaluations), (0, 1));

    // A largest rectangle is divided in every round, so the x tolerance
    // fires only once one of the largest class ends up as small as the
    // tolerance: sides of 3^-3 ≈ 0.037 are the first below 0.05.
    let config = DirectConfig {
        x_tol_rel: Some(0.05),
        ..Default::default()
    };
    let r = minimise(
        |x: &[f64]| (x[0] - 0.3).powi(2),
        &[0.0],
        &[1.0],
        10_000,
        &config,
    )
    .unwrap();
    assert_eq!(r.stop, StopReason::XTolerance);
    assert!(r.evaluations < 100, "{r:?}");
    assert!((r.x_best[0] - 0.3).abs() < 0.037 / 2.0, "{r:?}");
    // A tighter tolerance takes longer.
    let config = DirectConfig {
        x_tol_rel: Some(0.005),
        ..Default::default()
    };
    let r2 = minimise(
        |x: &[f64]| (x[0] - 0.3).powi(2),
        &[0.0],
        &[1.0],
        10_000,
        &config,
    )
    .unwrap();
    assert_eq!(r2.stop, StopReason::XTolerance);
    assert!(
        r2.evaluations > r.evaluations && r2.f_best <= r.f_best,
        "{r2:?}"
    );
}

#[test]
fn deterministic() {
    for hull in [HullRule::Exact, HullRule::Nlopt] {
        let c = DirectConfig {
            hull,
            ..Default::default()
        };
        let a = minimise(common::shekel7, &[0.0; 4], &[10.0; 4], 700, &c).unwrap();
        let b = minimise(common::shekel7, &[0.0; 4], &[10.0; 4], 700, &c).unwrap();
        assert_eq!(a, b);
    }
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Random boxes and random convex or indefinite quadratics: no
        /// panic, x inside the bounds, f_best = f(x_best), budget respected.
        #[test]
        fn random_quadratics(
            bounds in proptest::collection::vec((-1e3f64..1e3, 1e-6f64..1e3), 1..5),
            coeffs in proptest::collection::vec(-10.0f64..10.0, 30),
            budget in 1usize..400,
            eps in prop_oneof![Just(0.0), Just(1e-4), 0.0f64..0.1],
            nlopt_hull in any::<bool>(),
        ) {
            let n = bounds.len();
            let lower: Vec<f64> = bounds.iter().map(|b| b.0).collect();
            let upper: Vec<f64> = bounds.iter().map(|b| b.0 + b.1).collect();
            let f = |x: &[f64]| {
                let mut s = 0.0;
                for i in 0..n {
                    s += coeffs[i] * x[i] + coeffs[5 + i] * x[i] * x[i];
                    for j in 0..i {
                        s += coeffs[10 + i * 4 + j] * x[i] * x[j];
                    }
                }
                s
            };
            let hull = if nlopt_hull { HullRule::Nlopt } else { HullRule::Exact };
            let config = DirectConfig { epsilon: eps, hull, ..Default::default() };
            let r = minimise(f, &lower, &upper, budget, &config).unwrap();
            prop_assert_eq!(r.evaluations, budget);
            prop_assert_eq!(r.x_best.len(), n);
            for i in 0..n {
                prop_assert!(lower[i] <= r.x_best[i] && r.x_best[i] <= upper[i]);
            }
            prop_assert_eq!(f(&r.x_best), r.f_best);
        }
    }
}
