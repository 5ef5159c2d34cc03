//! Offset calibration (eq. 5.3) on the BERT model that `bootstrap --seed 0`
//! identified, with simulated noisy hand measurements (the protocol of
//! Figs. 5.4 and 5.5, on a few offsets).

use amb_homing::calib::{CalibConfig, HandMeasurement, Trust, calibrate, find_outliers};
use amb_kinid::KinematicModel;
use glam::{DAffine3, DMat3, DVec3};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

mod common;
use common::{alpha_deg, bert};

/// A hand pose in front of the camera (the zero reference, where the
/// bootstrap left the hand centred).
fn measurements(
    model: &KinematicModel,
    offsets: &[f64],
    k: usize,
    spread_deg: f64,
    sigma_p: f64,
    sigma_r: f64,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<HandMeasurement> {
    let np = Normal::new(0.0, sigma_p).unwrap();
    let nr = Normal::new(0.0, sigma_r).unwrap();
    let base: Vec<f64> = model
        .joints
        .iter()
        .zip(offsets)
        .map(|(j, o)| j.zero - o)
        .collect();
    (0..k)
        .map(|i| {
            let readings: Vec<f64> = base
                .iter()
                .zip(&model.joints)
                .map(|(b, j)| {
                    if i == 0 || j.name.starts_with("neck") {
                        *b
                    } else {
                        b + rng.random_range(-spread_deg..spread_deg).to_radians()
                    }
                })
                .collect();
            let q: Vec<f64> = readings.iter().zip(offsets).map(|(e, o)| e + o).collect();
            let truth = model.forward(&q).unwrap();
            let dp = DVec3::new(np.sample(rng), np.sample(rng), np.sample(rng));
            let dr = DVec3::new(nr.sample(rng), nr.sample(rng), nr.sample(rng));
            let noisy = DAffine3::from_mat3_translation(
                DMat3::from_axis_angle(dr.normalize_or(DVec3::X), dr.length()) * truth.matrix3,
                truth.translation + dp,
            );
            HandMeasurement {
                readings,
                camera_from_hand: noisy,
            }
        })
        .collect()
}

/// BERT's power-on uncertainty α per model joint (rad).
fn alpha_rad(model: &KinematicModel) -> Vec<f64> {
    model
        .joints
        .iter()
        .map(|j| alpha_deg(&j.name).to_radians())
        .collect()
}

/// The neck homed first (offset 0), the arm's offsets free.
fn neck_known(model: &KinematicModel) -> Vec<Option<f64>> {
    model
        .joints
        .iter()
        .map(|j| j.name.starts_with("neck").then_some(0.0))
        .collect()
}

/// σ_p and σ_R as measured on the simulator (0.5 mm, 0.1°).
fn measured_noise() -> CalibConfig {
    CalibConfig {
        position_sigma_m: 0.0005,
        rotation_sigma_rad: 0.1f64.to_radians(),
        ..CalibConfig::default()
    }
}

struct Study {
    within_half_deg: usize,
    trusted: usize,
    worst_trusted_deg: f64,
    verdicts: Vec<Trust>,
}

/// `trials` random arm offsets (the neck homed), each calibrated from `k`
/// measurements spread ±`spread_deg` per arm joint around the first.
fn study(trials: usize, k: usize, spread_deg: f64, sigma_p: f64, sigma_r_deg: f64) -> Study {
    let model = bert();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let alpha = alpha_rad(&model);
    let sigma_r = sigma_r_deg.to_radians();
    let config = CalibConfig {
        position_sigma_m: sigma_p,
        rotation_sigma_rad: sigma_r,
        ..CalibConfig::default()
    };
    let known = neck_known(&model);
    let mut s = Study {
        within_half_deg: 0,
        trusted: 0,
        worst_trusted_deg: 0.0,
        verdicts: vec![],
    };
    for _ in 0..trials {
        let offsets: Vec<f64> = model
            .joints
            .iter()
            .zip(&alpha)
            .map(|(j, a)| {
                if j.name.starts_with("neck") {
                    0.0
                } else {
                    rng.random_range(-a..=*a)
                }
            })
            .collect();
        let m = measurements(&model, &offsets, k, spread_deg, sigma_p, sigma_r, &mut rng);
        let fit = calibrate(&model, &m, &known, &alpha, &config).unwrap();
        let err = fit
            .offsets
            .iter()
            .zip(&offsets)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            .to_degrees();
        if err <= 0.5 {
            s.within_half_deg += 1;
        }
        if fit.trust.is_trusted() {
            s.trusted += 1;
            s.worst_trusted_deg = s.worst_trusted_deg.max(err);
        }
        s.verdicts.push(fit.trust);
    }
    s
}

#[test]
fn five_well_spread_measurements_recover_the_arm_offsets_within_half_a_degree() {
    // 0.5 mm and 0.1° of measurement noise, poses ±20° apart.
    let s = study(20, 5, 20.0, 0.0005, 0.1);
    assert!(
        s.within_half_deg >= 19,
        "{} of 20 within 0.5°",
        s.within_half_deg
    );
    assert!(
        s.trusted >= 18 && s.worst_trusted_deg <= 0.6,
        "{:?}",
        s.verdicts
    );
}

#[test]
fn closely_spaced_measurements_are_flagged_as_ill_conditioned_not_trusted() {
    // ±8° apart with 1 mm / 0.2° of noise: shoulder yaw is nearly a
    // self-motion of the 7-joint arm and its 1-σ exceeds 0.5°.
    let s = study(10, 5, 8.0, 0.001, 0.2);
    let ill = s
        .verdicts
        .iter()
        .filter(|t| matches!(t, Trust::IllConditioned { .. }))
        .count();
    assert!(ill >= 8, "{:?}", s.verdicts);
    // Whatever was trusted is right.
    assert!(s.worst_trusted_deg <= 1.0);
}

#[test]
fn one_measurement_cannot_home_seven_joints_and_a_bad_one_is_a_poor_fit() {
    let model = bert();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let alpha = alpha_rad(&model);
    let known = neck_known(&model);
    let offsets: Vec<f64> = model
        .joints
        .iter()
        .map(|j| if j.name.starts_with("neck") { 0.0 } else { 0.1 })
        .collect();
    let config = measured_noise();
    // 6 equations, 7 unknowns: a one-parameter family of exact answers.
    let one = measurements(
        &model,
        &offsets,
        1,
        20.0,
        0.0005,
        0.1f64.to_radians(),
        &mut rng,
    );
    let fit = calibrate(&model, &one, &known, &alpha, &config).unwrap();
    assert!(!fit.trust.is_trusted(), "{:?}", fit.trust);
    // A measurement 5 cm off contradicts the others.
    let mut five = measurements(
        &model,
        &offsets,
        5,
        20.0,
        0.0005,
        0.1f64.to_radians(),
        &mut rng,
    );
    five[3].camera_from_hand.translation.x += 0.05;
    let fit = calibrate(&model, &five, &known, &alpha, &config).unwrap();
    assert!(
        matches!(fit.trust, Trust::PoorFit { .. } | Trust::Ambiguous { .. }),
        "{:?}",
        fit.trust
    );
}

#[test]
fn two_slipped_measurements_of_ten_are_found_by_the_robust_fit_and_the_rest_home_the_arm() {
    let model = bert();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(88);
    let alpha = alpha_rad(&model);
    let known = neck_known(&model);
    let offsets: Vec<f64> = model
        .joints
        .iter()
        .map(|j| {
            if j.name.starts_with("neck") {
                0.0
            } else {
                rng.random_range(-0.3..0.3)
            }
        })
        .collect();
    let config = measured_noise();
    let mut ten = measurements(
        &model,
        &offsets,
        10,
        15.0,
        0.0005,
        0.1f64.to_radians(),
        &mut rng,
    );
    // As in trial 88 of `homing --seed 0`: a tracker that slipped by 46 mm
    // and 10°, then by 89 mm and 25°, on two consecutive measurements.
    for (k, (dp, angle_deg)) in [(2, (0.046, 10.0)), (3, (0.089, 25.0))] {
        let m = &mut ten[k].camera_from_hand;
        let axis = DVec3::new(0.49, 0.19, 0.85).normalize();
        m.matrix3 = DMat3::from_axis_angle(axis, f64::to_radians(angle_deg)) * m.matrix3;
        m.translation += DVec3::new(0.6, -0.3, 0.74).normalize() * dp;
    }
    // Least squares is pulled away by them.
    let plain = calibrate(&model, &ten, &known, &alpha, &config);
    assert!(
        plain.as_ref().map_or(true, |c| !c.trust.is_trusted()),
        "{plain:?}"
    );
    let found = find_outliers(&model, &ten, &known, &alpha, &config).unwrap();
    assert_eq!(found.outliers, vec![2, 3], "terms {:?}", found.terms);
    ten.remove(3);
    ten.remove(2);
    let fit = calibrate(&model, &ten, &known, &alpha, &config).unwrap();
    assert!(fit.trust.is_trusted(), "{:?}", fit.trust);
    let worst = fit
        .offsets
        .iter()
        .zip(&offsets)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        .to_degrees();
    assert!(worst < 0.5, "worst offset error {worst}°");
}
