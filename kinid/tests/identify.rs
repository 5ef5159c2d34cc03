//! Axis fits on synthetic sweeps with tracker-like noise.

use amb_hw::JointKind;
use amb_kinid::KinidError;
use amb_kinid::identify::{FitConfig, fit_axis, fit_axis_weighted};
use amb_screw::{Screw, Twist};
use glam::{DAffine3, DVec3};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Gaussian sample by Box–Muller.
fn gauss(rng: &mut Xoshiro256PlusPlus) -> f64 {
    let u: f64 = rng.random_range(1e-12..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// A sweep of `joint` (motion per encoder unit) by `deltas`, each observed
/// pose perturbed about `centre` by σ_rot (rad) and σ_t (m).
fn sweep(
    motion: impl Fn(f64) -> DAffine3,
    deltas: &[f64],
    centre: DVec3,
    sigma: (f64, f64),
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<(f64, DAffine3)> {
    deltas
        .iter()
        .map(|&d| {
            let w = DVec3::new(gauss(rng), gauss(rng), gauss(rng)) * sigma.0;
            let t = DVec3::new(gauss(rng), gauss(rng), gauss(rng)) * sigma.1;
            let noise = Twist::new(w, t).exp().unwrap().to_affine();
            let about_centre =
                DAffine3::from_translation(centre) * noise * DAffine3::from_translation(-centre);
            (d, about_centre * motion(d) * reference())
        })
        .collect()
}

/// The hand's pose at Δ = 0: not the identity, so that the fit must
/// estimate it.
fn reference() -> DAffine3 {
    DAffine3::from_translation(DVec3::new(0.02, -0.03, 0.7))
        * DAffine3::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 0.7)
}

fn revolute(axis: DVec3, point: DVec3) -> impl Fn(f64) -> DAffine3 {
    move |d| {
        Screw::new(axis, point, d, 0.0)
            .unwrap()
            .to_transform()
            .to_affine()
    }
}

fn line_distance_at(a: DVec3, p: DVec3, b: DVec3, q: DVec3, at: DVec3) -> f64 {
    // Distance from the point of line (b, q) nearest `at` to line (a, p).
    let on_b = q + b * (at - q).dot(b);
    let r = on_b - p;
    (r - a * r.dot(a)).length()
}

#[test]
fn noisy_revolute_sweep_gives_the_axis_and_a_calibrated_uncertainty() {
    let axis = DVec3::new(0.3, -0.9, 0.2).normalize();
    let point = DVec3::new(0.05, 0.1, 0.8);
    let centre = DVec3::new(0.0, 0.05, 0.7);
    let deltas: Vec<f64> = (0..=60)
        .map(|k| (-15.0 + 0.5 * k as f64).to_radians())
        .collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let (mut dir_err2, mut dir_std2, mut pos_err2, mut pos_std2) = (0.0, 0.0, 0.0, 0.0);
    let trials = 40;
    for _ in 0..trials {
        let s = sweep(
            revolute(axis, point),
            &deltas,
            centre,
            (0.05f64.to_radians(), 5e-5),
            &mut rng,
        );
        let fit = fit_axis("j", JointKind::Revolute, &s, centre, &FitConfig::default()).unwrap();
        assert_eq!(fit.kind, JointKind::Revolute);
        assert!((fit.scale - 1.0).abs() < 0.01, "scale {}", fit.scale);
        dir_err2 += fit.axis.angle_between(axis).powi(2);
        dir_std2 += fit.axis_std_rad.powi(2);
        pos_err2 += line_distance_at(fit.axis, fit.point, axis, point, centre).powi(2);
        pos_std2 += fit.point_std_m.powi(2);
    }
    let n = trials as f64;
    let (de, ds) = ((dir_err2 / n).sqrt(), (dir_std2 / n).sqrt());
    let (pe, ps) = ((pos_err2 / n).sqrt(), (pos_std2 / n).sqrt());
    // The errors are small in absolute terms...
    assert!(
        de.to_degrees() < 0.05,
        "direction RMS error {}°",
        de.to_degrees()
    );
    assert!(pe < 3e-4, "position RMS error {} m", pe);
    // ...and the reported 1-σ (largest axis) bounds the 2D error's RMS
    // within a factor consistent with 2 degrees of freedom.
    assert!(
        de / ds > 0.5 && de / ds < 2.0,
        "direction error/std {}",
        de / ds
    );
    assert!(
        pe / ps > 0.5 && pe / ps < 2.0,
        "position error/std {}",
        pe / ps
    );
}

#[test]
fn exact_revolute_motion_is_recovered_exactly() {
    let axis = DVec3::new(-0.2, 0.1, 0.97).normalize();
    let point = DVec3::new(0.2, -0.1, 1.0);
    let deltas: Vec<f64> = (0..20).map(|k| (k as f64 * 1.5).to_radians()).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
    let s = sweep(
        revolute(axis, point),
        &deltas,
        DVec3::new(0.0, 0.0, 0.9),
        (0.0, 0.0),
        &mut rng,
    );
    let fit = fit_axis(
        "j",
        JointKind::Revolute,
        &s,
        DVec3::new(0.0, 0.0, 0.9),
        &FitConfig::default(),
    )
    .unwrap();
    assert!(fit.axis.angle_between(axis) < 1e-8);
    let expected = point - axis * point.dot(axis);
    assert!(
        (fit.point - expected).length() < 1e-8,
        "{} vs {}",
        fit.point,
        expected
    );
    assert!(fit.pitch.abs() < 1e-9);
}

#[test]
fn prismatic_sweep_gives_its_direction() {
    let dir = DVec3::new(0.0, 0.6, 0.8);
    let deltas: Vec<f64> = (0..30).map(|k| k as f64 * 0.002).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let s = sweep(
        move |d| DAffine3::from_translation(dir * d),
        &deltas,
        DVec3::new(0.0, 0.0, 0.7),
        (0.02f64.to_radians(), 5e-5),
        &mut rng,
    );
    let fit = fit_axis(
        "slide",
        JointKind::Prismatic,
        &s,
        DVec3::new(0.0, 0.0, 0.7),
        &FitConfig::default(),
    )
    .unwrap();
    assert_eq!(fit.kind, JointKind::Prismatic);
    assert!(
        fit.axis.angle_between(dir).to_degrees() < 0.2,
        "{}",
        fit.axis
    );
    // A prismatic sweep declared revolute is refused.
    let err = fit_axis(
        "slide",
        JointKind::Revolute,
        &s,
        DVec3::new(0.0, 0.0, 0.7),
        &FitConfig::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, KinidError::IllConditionedAxis { .. }),
        "{err}"
    );
}

#[test]
fn bad_sweeps_are_typed_errors_naming_the_joint() {
    let axis = DVec3::Y;
    let point = DVec3::new(0.0, 0.0, 0.8);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let c = DVec3::new(0.0, 0.0, 0.7);
    // Too short a sweep.
    let short: Vec<f64> = (0..10).map(|k| (k as f64 * 0.2).to_radians()).collect();
    let s = sweep(revolute(axis, point), &short, c, (0.0, 0.0), &mut rng);
    let err = fit_axis("elbow", JointKind::Revolute, &s, c, &FitConfig::default()).unwrap_err();
    assert!(
        err.to_string().contains("elbow") && err.to_string().contains("covered"),
        "{err}"
    );
    // A gear ratio off by 2: the motion is half a radian per encoder radian.
    let long: Vec<f64> = (0..30).map(|k| (k as f64).to_radians()).collect();
    let s = sweep(
        move |d| revolute(axis, point)(0.5 * d),
        &long,
        c,
        (0.0, 0.0),
        &mut rng,
    );
    let err = fit_axis("elbow", JointKind::Revolute, &s, c, &FitConfig::default()).unwrap_err();
    assert!(err.to_string().contains("gear ratio"), "{err}");
    // Noise so large that the axis is not determined.
    let s = sweep(
        revolute(axis, point),
        &long,
        c,
        (2f64.to_radians(), 0.01),
        &mut rng,
    );
    let err = fit_axis("elbow", JointKind::Revolute, &s, c, &FitConfig::default()).unwrap_err();
    assert!(
        matches!(err, KinidError::IllConditionedAxis { .. }),
        "{err}"
    );
    // Non-finite input.
    let mut s = sweep(revolute(axis, point), &long, c, (0.0, 0.0), &mut rng);
    s[3].0 = f64::NAN;
    let err = fit_axis("elbow", JointKind::Revolute, &s, c, &FitConfig::default()).unwrap_err();
    assert!(matches!(err, KinidError::InvalidInput { .. }), "{err}");
}

#[test]
fn a_glitch_in_the_tracking_is_dropped_as_an_outlier() {
    let axis = DVec3::new(0.1, 0.95, 0.3).normalize();
    let point = DVec3::new(0.0, 0.1, 0.75);
    let centre = DVec3::new(0.0, 0.05, 0.7);
    let deltas: Vec<f64> = (0..=40)
        .map(|k| (-10.0 + 0.5 * k as f64).to_radians())
        .collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    let mut s = sweep(
        revolute(axis, point),
        &deltas,
        centre,
        (0.03f64.to_radians(), 3e-5),
        &mut rng,
    );
    // Three frames where the tracker slipped by 1.5° about the camera.
    for k in [7, 19, 30] {
        s[k].1 = DAffine3::from_axis_angle(DVec3::X, 1.5f64.to_radians()) * s[k].1;
    }
    let fit = fit_axis("j", JointKind::Revolute, &s, centre, &FitConfig::default()).unwrap();
    assert_eq!(fit.outliers, 3);
    assert!(
        fit.axis.angle_between(axis).to_degrees() < 0.1,
        "{}°",
        fit.axis.angle_between(axis).to_degrees()
    );
    // Without the second fit the glitches tilt the axis or, as here, make
    // it too uncertain to be accepted.
    let plain = fit_axis(
        "j",
        JointKind::Revolute,
        &s,
        centre,
        &FitConfig {
            outlier_factor: f64::INFINITY,
            ..FitConfig::default()
        },
    );
    match plain {
        Ok(p) => assert!(p.axis.angle_between(axis) > 2.0 * fit.axis.angle_between(axis)),
        Err(e) => assert!(matches!(e, KinidError::IllConditionedAxis { .. }), "{e}"),
    }
}

#[test]
fn a_slide_far_from_the_zero_reference_is_left_out() {
    // Beyond +8° the tracker slides (a view the hand model lacks): every
    // pose there is off by a growing 0.4–0.6° tilt and 1–1.5 mm, smoothly,
    // as on the simulated 7-DOF arm. The fit that starts from the samples
    // near the zero reference and admits only those that agree with it
    // stays on the axis; fitting everything at once does not.
    let axis = DVec3::new(0.2, 0.9, -0.3).normalize();
    let point = DVec3::new(-0.1, 0.05, 0.9);
    let centre = DVec3::new(0.0, 0.05, 0.75);
    let deltas: Vec<f64> = (0..=60)
        .map(|k| (-15.0 + 0.5 * k as f64).to_radians())
        .collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(21);
    let mut s = sweep(
        revolute(axis, point),
        &deltas,
        centre,
        (0.04f64.to_radians(), 4e-5),
        &mut rng,
    );
    for (d, pose) in &mut s {
        let beyond = d.to_degrees() - 8.0;
        if beyond > 0.0 {
            let f = 0.6 + 0.06 * beyond;
            let slide = DAffine3::from_translation(centre + DVec3::new(0.0, 1e-3 * f, 0.0))
                * DAffine3::from_axis_angle(DVec3::X, (0.6 * f).to_radians())
                * DAffine3::from_translation(-centre);
            *pose = slide * *pose;
        }
    }
    let fit = fit_axis("j", JointKind::Revolute, &s, centre, &FitConfig::default()).unwrap();
    let err = fit.axis.angle_between(axis).to_degrees();
    // Within its own (calibrated) uncertainty, which the shorter
    // span of agreeing samples makes about 0.05°.
    assert!(
        err < 0.1 && err < 4.0 * fit.axis_std_rad.to_degrees(),
        "{err}°"
    );
    assert!(fit.outliers >= 10, "{} outliers", fit.outliers);
    let all_at_once = fit_axis(
        "j",
        JointKind::Revolute,
        &s,
        centre,
        &FitConfig {
            core_fraction: 1.0,
            ..FitConfig::default()
        },
    );
    match all_at_once {
        Ok(p) => assert!(
            p.axis.angle_between(axis).to_degrees() > 2.0 * err,
            "{}° against {err}°",
            p.axis.angle_between(axis).to_degrees()
        ),
        Err(e) => assert!(matches!(e, KinidError::IllConditionedAxis { .. }), "{e}"),
    }
}

/// A sweep whose poses are poorly determined in one direction (rotation
/// about the line of sight, 0.4° against 0.02°: a hand seen face-on), with
/// each pose's information matrix about the camera origin as the tracker
/// reports it (scaled arbitrarily: only its shape matters).
#[test]
fn weighting_by_the_tracker_information_discounts_its_weak_direction() {
    let axis = DVec3::new(0.8, 0.1, 0.5).normalize();
    let point = DVec3::new(0.0, 0.12, 0.75);
    let centre = DVec3::new(0.03, 0.0, 0.72);
    let deltas: Vec<f64> = (0..=60)
        .map(|k| (-15.0 + 0.5 * k as f64).to_radians())
        .collect();
    let sd = [
        0.02f64.to_radians(),
        0.02f64.to_radians(),
        0.4f64.to_radians(),
        5e-5,
        5e-5,
        5e-5,
    ];
    // Covariance about the centre, then information about the origin:
    // ε_origin = A ε_centre with A = [[I, 0], [[c]×, I]].
    let mut a = nalgebra::Matrix6::<f64>::identity();
    let cx = nalgebra::Matrix3::new(
        0.0, -centre.z, centre.y, centre.z, 0.0, -centre.x, -centre.y, centre.x, 0.0,
    );
    a.fixed_view_mut::<3, 3>(3, 0).copy_from(&cx);
    let cov_c = nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::from_iterator(
        sd.iter().map(|s| s * s),
    ));
    let info = (a * cov_c * a.transpose()).try_inverse().unwrap() * 3.7e-4;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let (mut plain2, mut weighted2, mut std2) = (0.0, 0.0, 0.0);
    let trials = 30;
    for _ in 0..trials {
        let s: Vec<(f64, DAffine3)> = deltas
            .iter()
            .map(|&d| {
                let e: Vec<f64> = sd.iter().map(|s| s * gauss(&mut rng)).collect();
                let noise = Twist::new(DVec3::new(e[0], e[1], e[2]), DVec3::new(e[3], e[4], e[5]))
                    .exp()
                    .unwrap()
                    .to_affine();
                let about_centre = DAffine3::from_translation(centre)
                    * noise
                    * DAffine3::from_translation(-centre);
                (d, about_centre * revolute(axis, point)(d) * reference())
            })
            .collect();
        let infos = vec![info; s.len()];
        let plain = fit_axis("j", JointKind::Revolute, &s, centre, &FitConfig::default()).unwrap();
        let weighted = fit_axis_weighted(
            "j",
            JointKind::Revolute,
            &s,
            &infos,
            centre,
            &FitConfig::default(),
        )
        .unwrap();
        plain2 += plain.axis.angle_between(axis).powi(2);
        weighted2 += weighted.axis.angle_between(axis).powi(2);
        std2 += weighted.axis_std_rad.powi(2);
    }
    let n = f64::from(trials);
    let (plain, weighted) = (
        (plain2 / n).sqrt().to_degrees(),
        (weighted2 / n).sqrt().to_degrees(),
    );
    let std = (std2 / n).sqrt().to_degrees();
    // Half the error of the isotropic fit, and an uncertainty that says
    // how large it is (the largest-axis 1-σ against a 2D error's RMS).
    assert!(
        weighted < 0.6 * plain,
        "weighted {weighted}° vs plain {plain}°"
    );
    assert!(
        weighted / std > 0.5 && weighted / std < 2.0,
        "weighted error {weighted}° against its 1-σ {std}°"
    );
}

#[test]
fn weighted_fit_needs_one_usable_information_matrix_per_sample() {
    let axis = DVec3::Y;
    let centre = DVec3::new(0.0, 0.0, 0.7);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
    let deltas: Vec<f64> = (0..20).map(|k| (k as f64).to_radians()).collect();
    let s = sweep(
        revolute(axis, centre),
        &deltas,
        centre,
        (0.0, 0.0),
        &mut rng,
    );
    let fit = |infos: &[nalgebra::Matrix6<f64>]| {
        fit_axis_weighted(
            "j",
            JointKind::Revolute,
            &s,
            infos,
            centre,
            &FitConfig::default(),
        )
    };
    let one_fewer = vec![nalgebra::Matrix6::<f64>::identity(); s.len() - 1];
    let err = fit(&one_fewer).unwrap_err();
    assert!(matches!(err, KinidError::InvalidInput { .. }), "{err}");
    // Not positive semi-definite, or not finite: refused; a view that
    // constrains nothing (zero information) only weighs nothing.
    let with = |m: nalgebra::Matrix6<f64>| {
        let mut infos = vec![nalgebra::Matrix6::<f64>::identity(); s.len()];
        infos[3] = m;
        infos
    };
    for bad in [
        -nalgebra::Matrix6::<f64>::identity(),
        nalgebra::Matrix6::<f64>::from_element(f64::NAN),
    ] {
        let err = fit(&with(bad)).unwrap_err();
        assert!(matches!(err, KinidError::InvalidInput { .. }), "{err}");
    }
    let fit = fit(&with(nalgebra::Matrix6::zeros())).unwrap();
    assert!(fit.axis.angle_between(axis) < 1e-6, "{}", fit.axis);
}
