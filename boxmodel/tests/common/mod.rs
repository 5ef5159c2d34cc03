//! Standard global-optimisation test functions with their domains and known
//! minima (Jones et al. 1993, Table 1; Dixon & Szegő 1978), shared by the
//! tests and the benchmark.

#![allow(dead_code)]

use std::f64::consts::PI;

/// A test problem: objective, box, known global minimum value.
pub struct Problem {
    /// Short name as in the papers' tables.
    pub name: &'static str,
    /// The objective.
    pub f: fn(&[f64]) -> f64,
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
    /// Known global minimum value f*.
    pub f_star: f64,
}

pub fn branin(x: &[f64]) -> f64 {
    let t = x[1] - 5.1 / (4.0 * PI * PI) * x[0] * x[0] + 5.0 / PI * x[0] - 6.0;
    t * t + 10.0 * (1.0 - 1.0 / (8.0 * PI)) * x[0].cos() + 10.0
}

pub fn goldstein_price(x: &[f64]) -> f64 {
    let (a, b) = (x[0], x[1]);
    let p = 1.0
        + (a + b + 1.0).powi(2)
            * (19.0 - 14.0 * a + 3.0 * a * a - 14.0 * b + 6.0 * a * b + 3.0 * b * b);
    let q = 30.0
        + (2.0 * a - 3.0 * b).powi(2)
            * (18.0 - 32.0 * a + 12.0 * a * a + 48.0 * b - 36.0 * a * b + 27.0 * b * b);
    p * q
}

pub fn six_hump_camel(x: &[f64]) -> f64 {
    let (a, b) = (x[0], x[1]);
    (4.0 - 2.1 * a * a + a.powi(4) / 3.0) * a * a + a * b + (-4.0 + 4.0 * b * b) * b * b
}

const H3_A: [[f64; 3]; 4] = [
    [3.0, 10.0, 30.0],
    [0.1, 10.0, 35.0],
    [3.0, 10.0, 30.0],
    [0.1, 10.0, 35.0],
];
const H3_P: [[f64; 3]; 4] = [
    [0.3689, 0.1170, 0.2673],
    [0.4699, 0.4387, 0.7470],
    [0.1091, 0.8732, 0.5547],
    [0.0381, 0.5743, 0.8828],
];
const H_ALPHA: [f64; 4] = [1.0, 1.2, 3.0, 3.2];

pub fn hartmann3(x: &[f64]) -> f64 {
    -(0..4)
        .map(|i| {
            let s: f64 = (0..3)
                .map(|j| H3_A[i][j] * (x[j] - H3_P[i][j]).powi(2))
                .sum();
            H_ALPHA[i] * (-s).exp()
        })
        .sum::<f64>()
}

const H6_A: [[f64; 6]; 4] = [
    [10.0, 3.0, 17.0, 3.5, 1.7, 8.0],
    [0.05, 10.0, 17.0, 0.1, 8.0, 14.0],
    [3.0, 3.5, 1.7, 10.0, 17.0, 8.0],
    [17.0, 8.0, 0.05, 10.0, 0.1, 14.0],
];
const H6_P: [[f64; 6]; 4] = [
    [0.1312, 0.1696, 0.5569, 0.0124, 0.8283, 0.5886],
    [0.2329, 0.4135, 0.8307, 0.3736, 0.1004, 0.9991],
    [0.2348, 0.1451, 0.3522, 0.2883, 0.3047, 0.6650],
    [0.4047, 0.8828, 0.8732, 0.5743, 0.1091, 0.0381],
];

pub fn hartmann6(x: &[f64]) -> f64 {
    -(0..4)
        .map(|i| {
            let s: f64 = (0..6)
                .map(|j| H6_A[i][j] * (x[j] - H6_P[i][j]).powi(2))
                .sum();
            H_ALPHA[i] * (-s).exp()
        })
        .sum::<f64>()
}

const SHEKEL_C: [[f64; 4]; 10] = [
    [4.0, 4.0, 4.0, 4.0],
    [1.0, 1.0, 1.0, 1.0],
    [8.0, 8.0, 8.0, 8.0],
    [6.0, 6.0, 6.0, 6.0],
    [3.0, 7.0, 3.0, 7.0],
    [2.0, 9.0, 2.0, 9.0],
    [5.0, 5.0, 3.0, 3.0],
    [8.0, 1.0, 8.0, 1.0],
    [6.0, 2.0, 6.0, 2.0],
    [7.0, 3.6, 7.0, 3.6],
];
const SHEKEL_BETA: [f64; 10] = [0.1, 0.2, 0.2, 0.4, 0.4, 0.6, 0.3, 0.7, 0.5, 0.5];

pub fn shekel(m: usize, x: &[f64]) -> f64 {
    -(0..m)
        .map(|i| {
            let s: f64 = (0..4).map(|j| (x[j] - SHEKEL_C[i][j]).powi(2)).sum();
            1.0 / (s + SHEKEL_BETA[i])
        })
        .sum::<f64>()
}

pub fn shekel5(x: &[f64]) -> f64 {
    shekel(5, x)
}
pub fn shekel7(x: &[f64]) -> f64 {
    shekel(7, x)
}
pub fn shekel10(x: &[f64]) -> f64 {
    shekel(10, x)
}

pub fn rosenbrock(x: &[f64]) -> f64 {
    100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2)
}

/// The problems of Jones et al. (1993) Table 1 that Gablonsky & Kelley
/// (2001) also report, plus 2-D Rosenbrock.
pub fn problems() -> Vec<Problem> {
    vec![
        Problem {
            name: "Branin",
            f: branin,
            lower: vec![-5.0, 0.0],
            upper: vec![10.0, 15.0],
            f_star: 0.397887,
        },
        Problem {
            name: "Goldstein-Price",
            f: goldstein_price,
            lower: vec![-2.0; 2],
            upper: vec![2.0; 2],
            f_star: 3.0,
        },
        Problem {
            name: "Six-hump camel",
            f: six_hump_camel,
            lower: vec![-3.0, -2.0],
            upper: vec![3.0, 2.0],
            f_star: -1.031628,
        },
        Problem {
            name: "Hartmann 3",
            f: hartmann3,
            lower: vec![0.0; 3],
            upper: vec![1.0; 3],
            f_star: -3.86278,
        },
        Problem {
            name: "Hartmann 6",
            f: hartmann6,
            lower: vec![0.0; 6],
            upper: vec![1.0; 6],
            f_star: -3.32237,
        },
        Problem {
            name: "Shekel 5",
            f: shekel5,
            lower: vec![0.0; 4],
            upper: vec![10.0; 4],
            f_star: -10.1532,
        },
        Problem {
            name: "Shekel 7",
            f: shekel7,
            lower: vec![0.0; 4],
            upper: vec![10.0; 4],
            f_star: -10.4029,
        },
        Problem {
            name: "Shekel 10",
            f: shekel10,
            lower: vec![0.0; 4],
            upper: vec![10.0; 4],
            f_star: -10.5364,
        },
        Problem {
            name: "Rosenbrock 2-D",
            f: rosenbrock,
            lower: vec![-2.048; 2],
            upper: vec![2.048; 2],
            f_star: 0.0,
        },
    ]
}

/// Jones's percent error: 100 (f − f*) / |f*|, or 100 f when f* = 0.
pub fn percent_error(f: f64, f_star: f64) -> f64 {
    if f_star == 0.0 {
        100.0 * f
    } else {
        100.0 * (f - f_star) / f_star.abs()
    }
}
