//! Cross-check against NLopt's own DIRECT-L (`NLOPT_GN_DIRECT_L`, NLopt
//! 2.9.1 bundled by the `nlopt` crate 0.8). Needs `--features nlopt` and
//! cmake:
//!
//! ```text
//! cargo test -p amb-boxmodel --features nlopt --test nlopt_cross_check -- --nocapture
//! ```
#![cfg(feature = "nlopt")]

mod common;

use amb_boxmodel::direct::{DirectConfig, minimise};
use common::{percent_error, problems};
use nlopt::{Algorithm, Nlopt, Target};

/// NLopt's GN_DIRECT_L with the same budget; returns (f_best, points
/// evaluated in order).
fn nlopt_direct_l(p: &common::Problem, budget: usize) -> (f64, Vec<Vec<f64>>) {
    let points = std::cell::RefCell::new(Vec::new());
    let f_best = {
        let f = |x: &[f64], _g: Option<&mut [f64]>, _: &mut ()| {
            points.borrow_mut().push(x.to_vec());
            (p.f)(x)
        };
        let mut opt = Nlopt::new(Algorithm::DirectL, p.lower.len(), f, Target::Minimize, ());
        opt.set_lower_bounds(&p.lower).unwrap();
        opt.set_upper_bounds(&p.upper).unwrap();
        opt.set_maxeval(budget as u32).unwrap();
        let mut x: Vec<f64> = p
            .lower
            .iter()
            .zip(&p.upper)
            .map(|(l, u)| 0.5 * (l + u))
            .collect();
        match opt.optimize(&mut x) {
            Ok((_, f)) => f,
            Err((state, f)) => panic!("NLopt failed on {}: {state:?} (f = {f})", p.name),
        }
    };
    (f_best, points.into_inner())
}

#[test]
fn matches_or_beats_nlopt_direct_l() {
    println!(
        "{:<16} {:>6} | {:>13} {:>6} | {:>13} {:>6} | {:>13} {:>6} | same points",
        "problem", "budget", "NLopt f", "evals", "ours(nlopt) f", "evals", "ours(dflt) f", "evals"
    );
    for p in problems() {
        for budget in [100, 300, 1000] {
            let (f_nlopt, nlopt_points) = nlopt_direct_l(&p, budget);
            let mut our_points = Vec::new();
            let ours = minimise(
                |x: &[f64]| {
                    our_points.push(x.to_vec());
                    (p.f)(x)
                },
                &p.lower,
                &p.upper,
                budget,
                &DirectConfig::nlopt(),
            )
            .unwrap();
            let dflt = minimise(p.f, &p.lower, &p.upper, budget, &DirectConfig::default()).unwrap();
            // How many leading evaluations are bit-identical.
            let same = our_points
                .iter()
                .zip(&nlopt_points)
                .take_while(|(a, b)| a == b)
                .count();
            println!(
                "{:<16} {:>6} | {:>13.7} {:>6} | {:>13.7} {:>6} | {:>13.7} {:>6} | {same}/{}",
                p.name,
                budget,
                f_nlopt,
                nlopt_points.len(),
                ours.f_best,
                ours.evaluations,
                dflt.f_best,
                dflt.evaluations,
                nlopt_points.len()
            );
            let tol = 1e-6 * f_nlopt.abs().max(1.0);
            assert!(
                ours.f_best <= f_nlopt + tol,
                "{} at {budget}: ours {} vs NLopt {f_nlopt}",
                p.name,
                ours.f_best
            );
            assert!(
                dflt.f_best <= f_nlopt + 1e-3 * f_nlopt.abs().max(1.0),
                "{} at {budget}: default config {} vs NLopt {f_nlopt} ({} %)",
                p.name,
                dflt.f_best,
                percent_error(dflt.f_best, p.f_star)
            );
            assert_eq!(ours.evaluations, nlopt_points.len());
            // With NLopt's settings the runs start out point for point the
            // same. They part later on some problems (2-D: after 61
            // evaluations; the cause is not found yet, see the crate docs),
            // with the same final f at these budgets.
            assert!(
                same >= budget.min(61),
                "{}: only {same} identical points",
                p.name
            );
        }
    }
}
