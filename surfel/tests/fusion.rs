//! The update rules of 4.2.3.2, the confidence rules (Keller et al. 2013,
//! ElasticFusion) and the φ_model merge schedule.

mod common;

use amb_hw::Intrinsics;
use amb_surfel::fusion::{radial_weight, view_weight};
use amb_surfel::{
    CloudConfig, ConfidenceRules, FusionConfig, FusionReport, FusionRules, MergeConfig,
    MergeTrigger, NO_VIEW, OrganisedCloud, OrientedBox, Surfel, SurfelError, SurfelModel, fuse,
};
use common::{frame_from, plane_depth, small_camera};
use glam::{Affine3A, Quat, Vec2, Vec3};
use proptest::prelude::*;

fn wall(z: f32) -> OrganisedCloud {
    let k = small_camera();
    let config = CloudConfig {
        erosion_radius: 0,
        ..CloudConfig::default()
    };
    OrganisedCloud::from_frame(&frame_from(k, |_, _| z), &config, None).unwrap()
}

fn model_of_wall(z: f32) -> SurfelModel {
    SurfelModel::from_cloud(&wall(z), Affine3A::IDENTITY).unwrap()
}

/// Fuses `cloud` into `model` with the camera at the model origin and the
/// thesis defaults (d_max = 10 mm).
fn fuse_here(model: &mut SurfelModel, cloud: &OrganisedCloud) -> FusionReport {
    fuse(model, cloud, Affine3A::IDENTITY, &FusionConfig::default()).unwrap()
}

#[test]
fn a_point_more_than_d_max_behind_replaces_its_surfel() {
    let mut model = model_of_wall(1.0);
    let m = model.len();
    let cloud = wall(1.015);
    let report = fuse_here(&mut model, &cloud);
    assert_eq!(
        report,
        FusionReport {
            replaced: m,
            ..FusionReport::default()
        }
    );
    assert_eq!(model.len(), m);
    for i in 0..m {
        let s = model.get(i).unwrap();
        assert_eq!(s.position, cloud.points()[i]);
        assert_eq!(s.observations, 1);
        assert_eq!(s.radius, cloud.radii()[i]);
    }
}

#[test]
fn a_point_more_than_d_max_in_front_is_ignored() {
    let mut model = model_of_wall(1.0);
    let before = model.clone();
    let report = fuse_here(&mut model, &wall(0.985));
    assert_eq!(
        report,
        FusionReport {
            ignored_in_front: before.len(),
            ..FusionReport::default()
        }
    );
    assert_eq!(model, before);
}

#[test]
fn a_point_within_d_max_is_averaged_in() {
    let mut model = model_of_wall(1.0);
    let first = model.clone();
    let report = fuse_here(&mut model, &wall(1.006));
    assert_eq!(report.averaged, model.len());
    assert_eq!(report.added + report.replaced + report.ignored_in_front, 0);
    // Second observation at 1.006 m: running mean z = 1.003 m; the radius of
    // the nearer first observation is kept.
    for i in 0..model.len() {
        let s = model.get(i).unwrap();
        assert!((s.position.z - 1.003).abs() < 1e-6);
        assert_eq!(s.observations, 2);
        assert_eq!(s.radius, first.radii()[i]);
    }
    // A third, nearer observation at 0.997 m: mean (1 + 1.006 + 0.997) / 3,
    // and its smaller radius wins.
    let near = wall(0.997);
    fuse_here(&mut model, &near);
    for i in 0..model.len() {
        let s = model.get(i).unwrap();
        assert!((s.position.z - 1.001).abs() < 1e-6);
        assert_eq!(s.observations, 3);
        assert_eq!(s.radius, near.radii()[i]);
    }
    // d_max is a parameter: with 5 mm, a point 6 mm behind replaces.
    let mut strict = first.clone();
    let report = fuse(
        &mut strict,
        &wall(1.006),
        Affine3A::IDENTITY,
        &FusionConfig {
            d_max: 0.005,
            ..FusionConfig::thesis()
        },
    )
    .unwrap();
    assert_eq!(report.replaced, strict.len());
}

#[test]
fn a_new_colour_is_read_where_the_surfel_projects() {
    // The frame's colour is a ramp (red = 5u, green = 7v); the surfel sits
    // on the wall 0.4 px right of pixel (10, 10)'s centre, and averaging
    // with that pixel's point moves it to 0.2 px.
    let cloud = wall(1.0);
    let k = small_camera();
    let i = cloud.index(10, 10).unwrap();
    let mut model = SurfelModel::new();
    model
        .try_push(Surfel {
            position: k.unproject(Vec2::new(10.4, 10.0), 1.0),
            normal: Vec3::NEG_Z,
            radius: 0.05,
            colour: [9, 9, 9],
            observations: 1,
            view_cos: 0.5,
        })
        .unwrap();
    assert_eq!(model.colour_views()[0], NO_VIEW);
    for config in [FusionConfig::thesis(), FusionConfig::confidence()] {
        let mut m = model.clone();
        fuse(&mut m, &cloud, Affine3A::IDENTITY, &config).unwrap();
        let s = m.get(0).unwrap();
        let u = k.project(s.position).unwrap().x;
        assert!(u > 10.01 && u < 10.4, "{config:?}: surfel at u = {u}");
        let red = (5.0 * u).round() as u8;
        assert_ne!(red, cloud.colours()[i][0], "the pixel centre's colour");
        assert_eq!(s.colour, [red, 70, 100], "{config:?}");
        // The camera that took the colour: the identity here.
        assert!(m.colour_views()[0].abs_diff_eq(Quat::IDENTITY, 1e-6));
    }
}

#[test]
fn colour_views_say_how_each_surfel_faced_the_camera_that_coloured_it() {
    let cloud = wall(1.0);
    let model_from_camera = Affine3A::from_rotation_translation(
        Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), 0.7),
        Vec3::new(0.1, -0.2, 0.3),
    );
    let mut model = SurfelModel::from_cloud(&cloud, model_from_camera).unwrap();
    let check = |model: &SurfelModel| {
        for (k, i) in cloud.valid_indices().enumerate() {
            let n_then = model.colour_views()[k] * model.normals()[k];
            assert!(
                (n_then - cloud.normals()[i]).length() < 1e-5,
                "{n_then} vs {}",
                cloud.normals()[i]
            );
        }
    };
    check(&model);
    // Moving the model to another frame keeps what each camera saw.
    model
        .transform(Affine3A::from_rotation_z(1.1) * Affine3A::from_translation(Vec3::X))
        .unwrap();
    check(&model);
    let coarse = model.every_nth(3);
    assert_eq!(coarse.colour_views()[1], model.colour_views()[3]);
}

#[test]
fn colour_follows_the_most_head_on_view() {
    let cloud = wall(1.0); // head-on: view cosine 1
    let i = cloud.index(10, 10).unwrap();
    for (stored_cos, expect_update) in [(0.5f32, true), (1.0, false)] {
        let mut model = SurfelModel::new();
        model
            .try_push(Surfel {
                position: cloud.points()[i],
                normal: Vec3::new(0.0, 0.6, -0.8),
                radius: 0.05,
                colour: [9, 9, 9],
                observations: 1,
                view_cos: stored_cos,
            })
            .unwrap();
        let report = fuse_here(&mut model, &cloud);
        assert_eq!(report.averaged, 1);
        let s = model.get(0).unwrap();
        let colour = if expect_update {
            cloud.colours()[i]
        } else {
            [9, 9, 9]
        };
        assert_eq!(s.colour, colour);
        // Normal: running mean of (0, 0.6, -0.8) and (0, 0, -1), normalised.
        assert!((s.normal - Vec3::new(0.0, 0.6, -1.8).normalize()).length() < 1e-6);
        assert_eq!(s.radius, cloud.radii()[i]);
    }
}

#[test]
fn unmatched_points_become_new_surfels() {
    let k = small_camera();
    let frame = frame_from(k, |_, _| 1.0);
    let config = CloudConfig {
        erosion_radius: 0,
        ..CloudConfig::default()
    };
    // First view: only the left half (x < 0) inside the box.
    let left = OrientedBox::new(
        Affine3A::from_translation(Vec3::new(-0.5, 0.0, 1.0)),
        Vec3::new(0.5, 1.0, 0.1),
    )
    .unwrap();
    let half = OrganisedCloud::from_frame(&frame, &config, Some(&left)).unwrap();
    let full = OrganisedCloud::from_frame(&frame, &config, None).unwrap();
    let mut model = SurfelModel::from_cloud(&half, Affine3A::IDENTITY).unwrap();
    assert_eq!(model.len(), 20 * 30);
    let report = fuse_here(&mut model, &full);
    assert_eq!(report.averaged, 20 * 30);
    assert_eq!(report.added, 20 * 30);
    assert_eq!(model.len(), 40 * 30);
    assert!(model.positions()[600..].iter().all(|p| p.x > 0.0));
}

#[test]
fn fusion_works_in_the_model_frame() {
    // The model lives in a frame turned and shifted from the camera's; the
    // observation is the same wall, so every surfel is averaged in place.
    let camera_from_model =
        Affine3A::from_translation(Vec3::new(0.0, 0.0, 1.0)) * Affine3A::from_rotation_x(0.3);
    let cloud = wall(1.0);
    let mut model = SurfelModel::from_cloud(&cloud, camera_from_model.inverse()).unwrap();
    let before = model.clone();
    let report = fuse(
        &mut model,
        &cloud,
        camera_from_model,
        &FusionConfig::default(),
    )
    .unwrap();
    assert_eq!(report.averaged, model.len());
    for (a, b) in model.positions().iter().zip(before.positions()) {
        assert!((*a - *b).length() < 1e-5);
    }
}

#[test]
fn invalid_d_max_is_rejected() {
    let mut model = model_of_wall(1.0);
    for d_max in [0.0, -0.01, f32::NAN, f32::INFINITY] {
        assert!(matches!(
            fuse(
                &mut model,
                &wall(1.0),
                Affine3A::IDENTITY,
                &FusionConfig {
                    d_max,
                    ..FusionConfig::thesis()
                }
            ),
            Err(SurfelError::InvalidConfig {
                parameter: "d_max",
                ..
            })
        ));
    }
}

#[test]
fn merge_trigger_fires_every_phi_model_of_rotation() {
    let mut trigger = MergeTrigger::new(MergeConfig::default(), Affine3A::IDENTITY).unwrap();
    let axis = Vec3::new(0.3, 1.0, 0.2).normalize();
    let mut merges = Vec::new();
    // A 180° wrist turn in 1° steps with a moving translation (ignored).
    for deg in 1..=180 {
        let pose = Affine3A::from_translation(Vec3::new(0.0, 0.0, 0.5 + deg as f32 * 1e-3))
            * Affine3A::from_axis_angle(axis, (deg as f32).to_radians());
        if trigger.should_merge(pose).unwrap() {
            merges.push(deg);
        }
    }
    // 1° steps accumulate with f32 rounding, so 5° may land on 5 or 6.
    assert!(merges.len() >= 30 && merges.len() <= 36, "{merges:?}");
    assert!(
        merges
            .windows(2)
            .all(|w| w[1] - w[0] == 5 || w[1] - w[0] == 6),
        "{merges:?}"
    );
    // Jitter back and forth below φ_model never merges.
    let mut trigger = MergeTrigger::new(MergeConfig::default(), Affine3A::IDENTITY).unwrap();
    for step in 0..100 {
        let angle = if step % 2 == 0 { 0.04 } else { -0.04 };
        assert!(
            !trigger
                .should_merge(Affine3A::from_rotation_x(angle))
                .unwrap()
        );
    }
}

// ---------------------------------------------------------------------------
// Confidence rules (Keller et al. 2013; ElasticFusion).
// ---------------------------------------------------------------------------

fn confidence_rules(stable_confidence: f32, unstable_max_age: u32) -> FusionConfig {
    FusionConfig {
        rules: FusionRules::Confidence(ConfidenceRules {
            stable_confidence,
            unstable_max_age,
            ..ConfidenceRules::default()
        }),
        ..FusionConfig::confidence()
    }
}

/// Fuses with the camera at the model origin under `config`.
fn fuse_with(
    model: &mut SurfelModel,
    cloud: &OrganisedCloud,
    config: &FusionConfig,
) -> FusionReport {
    fuse(model, cloud, Affine3A::IDENTITY, config).unwrap()
}

/// A surfel facing the camera at pixel (u, v) of the small camera, at
/// depth `z`, with radius `radius` and no colour history.
fn surfel_at_pixel(u: u32, v: u32, z: f32, radius: f32) -> Surfel {
    Surfel {
        position: small_camera().unproject(Vec2::new(u as f32, v as f32), z),
        normal: Vec3::NEG_Z,
        radius,
        colour: [9, 9, 9],
        observations: 1,
        view_cos: 0.0,
    }
}

#[test]
fn confidence_weighted_average_matches_a_hand_computation() {
    // Small camera: 40x30 px, f = 40 px, principal point (19.5, 14.5),
    // half diagonal √(20² + 15²) = 25 px. Pixel (35, 26) is (15.5, 11.5) px
    // off centre: ρ² = 372.5 / 625 = 0.596, γ = exp(−0.596 / 0.72) = 0.43702;
    // the wall's normal is −z and the ray is (15.5/40, 11.5/40, 1)
    // normalised, so |n̂ · r̂| = 1 / √1.232813 = 0.90064; α = 0.39360.
    let alpha = 0.393_597_35_f32;
    let k = small_camera();
    let mut model = SurfelModel::new();
    let s = surfel_at_pixel(35, 26, 1.0, 0.05);
    model.try_push_with_confidence(s, 2.0).unwrap();
    let cloud = wall(1.006);
    let i = cloud.index(35, 26).unwrap();
    let rules = ConfidenceRules::default();
    let w = rules.observation_weight(
        &k,
        Vec2::new(35.0, 26.0),
        cloud.points()[i],
        cloud.normals()[i],
    );
    assert!((w - alpha).abs() < 1e-5, "α = {w}");

    let report = fuse_with(&mut model, &cloud, &FusionConfig::confidence());
    assert_eq!(report.averaged, 1);
    assert_eq!(report.added, cloud.valid_count() - 1);
    assert_eq!(model.merge_count(), 1);
    let fused = model.get(0).unwrap();
    // 𝐯 ← (c̄𝐯 + α𝐯_obs)/(c̄ + α), c̄ ← c̄ + α with c̄ = 2.
    let expected = (s.position * 2.0 + cloud.points()[i] * alpha) / (2.0 + alpha);
    assert!((fused.position - expected).length() < 1e-6);
    assert!((fused.position.z - 1.000_986_6).abs() < 1e-6);
    assert!((model.confidences()[0] - (2.0 + alpha)).abs() < 1e-5);
    assert_eq!(fused.normal, Vec3::NEG_Z);
    assert_eq!(fused.observations, 2);
    assert_eq!(fused.radius, cloud.radii()[i]); // the smaller radius wins
    assert_eq!(fused.colour, cloud.colours()[i]); // the first real view
    assert_eq!((model.created_at()[0], model.updated_at()[0]), (0, 1));
    // A new surfel starts with its own weight as confidence.
    let corner = (0..model.len())
        .find(|&j| (model.positions()[j] - cloud.points()[0]).length() < 1e-7)
        .unwrap();
    assert!((model.confidences()[corner] - 0.230_09).abs() < 1e-4);
    assert_eq!(model.created_at()[corner], 1);
}

#[test]
fn border_and_grazing_observations_weigh_less_than_centre_and_head_on() {
    // A Kinect-like 640x480 camera: half diagonal 400 px.
    let k = Intrinsics {
        width: 640,
        height: 480,
        fx: 525.0,
        fy: 525.0,
        cx: 319.5,
        cy: 239.5,
    };
    let sigma = ConfidenceRules::default().sigma;
    let centre = radial_weight(&k, Vec2::new(320.0, 240.0), sigma);
    let edge = radial_weight(&k, Vec2::new(0.0, 240.0), sigma);
    let corner = radial_weight(&k, Vec2::new(0.0, 0.0), sigma);
    // exp(−ρ²/0.72) with ρ² = 0.5/400², (319.5² + 0.5²)/400²,
    // (319.5² + 239.5²)/400².
    assert!((centre - 0.999_996).abs() < 1e-5, "{centre}");
    assert!((edge - 0.412_25).abs() < 1e-4, "{edge}");
    assert!((corner - 0.250_57).abs() < 1e-4, "{corner}");
    assert!(corner < edge && edge < centre);

    let p = Vec3::new(0.0, 0.0, 1.0);
    let tilted = |deg: f32| Vec3::new(0.0, -deg.to_radians().sin(), -deg.to_radians().cos());
    assert_eq!(view_weight(p, tilted(0.0)), 1.0);
    assert!((view_weight(p, tilted(45.0)) - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-5);
    assert!((view_weight(p, tilted(80.0)) - 0.173_65).abs() < 1e-5);

    // End to end: a fresh surfel's confidence is its observation's weight.
    // A wall seen head-on: the corner surfel weighs 0.230, the centre 0.999.
    let mut model = SurfelModel::new();
    let cloud = wall(1.0);
    fuse_with(&mut model, &cloud, &FusionConfig::confidence());
    let at = |u, v| model.confidences()[cloud.index(u, v).unwrap()];
    assert!((at(0, 0) - 0.230_09).abs() < 1e-4);
    assert!((at(19, 14) - 0.998_9).abs() < 1e-3);
    // The same centre pixel on a plane turned 75° about x: |n̂ · r̂| ≈ cos 75°
    // (depth steps ≈ 0.1 m per row, so no step counts as a discontinuity).
    let n = Vec3::new(
        0.0,
        -(75f32.to_radians().sin()),
        -(75f32.to_radians().cos()),
    );
    let config = CloudConfig {
        erosion_radius: 0,
        depth_jump: f32::INFINITY,
        ..CloudConfig::default()
    };
    let k = small_camera();
    let oblique =
        OrganisedCloud::from_frame(&frame_from(k, plane_depth(k, n, -0.3)), &config, None).unwrap();
    let i = oblique.index(19, 14).unwrap();
    let mut model = SurfelModel::new();
    fuse_with(&mut model, &oblique, &FusionConfig::confidence());
    let j = (0..model.len())
        .find(|&j| (model.positions()[j] - oblique.points()[i]).length() < 1e-7)
        .unwrap();
    let ray = oblique.points()[i].normalize();
    let expected = 0.998_9 * n.dot(ray).abs();
    assert!(expected < 0.27);
    assert!(
        (model.confidences()[j] - expected).abs() < 2e-3,
        "{}",
        model.confidences()[j]
    );
}

#[test]
fn coarser_observations_only_raise_confidence() {
    let cloud = wall(1.0);
    let (a, b) = (cloud.index(10, 10).unwrap(), cloud.index(30, 20).unwrap());
    let mut model = SurfelModel::new();
    // Surfel A is finer than the gate allows the observation to be
    // (r_obs = 1.6 r > 1.5 r); surfel B passes (r_obs = 1.4 r). Both are
    // 4 mm behind the wall, within d_max.
    let sa = surfel_at_pixel(10, 10, 1.004, cloud.radii()[a] / 1.6);
    let sb = surfel_at_pixel(30, 20, 1.004, cloud.radii()[b] / 1.4);
    model.try_push_with_confidence(sa, 1.0).unwrap();
    model.try_push_with_confidence(sb, 1.0).unwrap();
    let report = fuse_with(&mut model, &cloud, &FusionConfig::confidence());
    assert_eq!((report.radius_gated, report.averaged), (1, 1));
    let rules = ConfidenceRules::default();
    let weight = |i: usize| {
        let (u, v) = cloud.pixel(i);
        rules.observation_weight(
            cloud.intrinsics(),
            Vec2::new(u as f32, v as f32),
            cloud.points()[i],
            cloud.normals()[i],
        )
    };
    // A: untouched but for its confidence and update stamp.
    let fa = model.get(0).unwrap();
    assert_eq!(fa, sa);
    assert!((model.confidences()[0] - (1.0 + weight(a))).abs() < 1e-6);
    assert_eq!(model.updated_at()[0], 1);
    // B: averaged towards the wall; it keeps its own, smaller radius.
    let fb = model.get(1).unwrap();
    let expected = (sb.position + cloud.points()[b] * weight(b)) / (1.0 + weight(b));
    assert!((fb.position - expected).length() < 1e-6);
    assert!(fb.position.z < 1.004 - 1e-4);
    assert_eq!((fb.radius, fb.observations), (sb.radius, 2));
    assert!((model.confidences()[1] - (1.0 + weight(b))).abs() < 1e-6);
    // The gate is a parameter: with 1.7 both are averaged.
    let mut loose = SurfelModel::new();
    loose.try_push_with_confidence(sa, 1.0).unwrap();
    let config = FusionConfig {
        rules: FusionRules::Confidence(ConfidenceRules {
            radius_gate: 1.7,
            ..ConfidenceRules::default()
        }),
        ..FusionConfig::confidence()
    };
    assert_eq!(fuse_with(&mut loose, &cloud, &config).averaged, 1);
}

#[test]
fn unconfirmed_surfels_are_culled_after_t_max_merges_and_confirmed_ones_kept() {
    let config = confidence_rules(2.1, 3);
    let cloud = wall(1.0);
    let mut model = SurfelModel::new();
    // Merge 1 starts the model: every surfel's confidence is its weight α,
    // from 0.23 in the corners to 1.0 in the centre.
    fuse_with(&mut model, &cloud, &config);
    let m = model.len();
    let first: Vec<f32> = model.confidences().to_vec();
    assert!(first.iter().all(|&c| (c - 0.42).abs() > 1e-3)); // no tie at 5α = 2.1
    // A surfel that faces away is never seen again: it stays at 0.5.
    let hidden = Surfel {
        normal: Vec3::Z,
        ..surfel_at_pixel(5, 5, 1.2, 0.02)
    };
    model.try_push_with_confidence(hidden, 0.5).unwrap();
    assert_eq!(model.created_at()[m], 1);
    // Merges 2..=4: ages 1..=3 ≤ t_max = 3, nothing is culled.
    for merge in 2..=4 {
        let report = fuse_with(&mut model, &cloud, &config);
        assert_eq!(
            (report.culled_unstable, report.added),
            (0, 0),
            "merge {merge}"
        );
        assert_eq!(model.len(), m + 1);
    }
    // Merge 5: age 4 > t_max. Each wall surfel now holds 5α; those below
    // c_stable = 2.1 (α < 0.42, near the border) go, with the hidden one.
    let weak = first.iter().filter(|&&c| 5.0 * c < 2.1).count();
    assert!(weak > 0 && weak < m / 2, "{weak} of {m}");
    let report = fuse_with(&mut model, &cloud, &config);
    assert_eq!(report.culled_unstable, weak + 1);
    assert_eq!(model.len(), m - weak);
    assert!(!model.positions().contains(&hidden.position));
    assert!(model.confidences().iter().all(|&c| c >= 2.1));
    // The confirmed centre surfel is kept, with five observations.
    let centre = cloud.points()[cloud.index(19, 14).unwrap()];
    let j = model.positions().iter().position(|&p| p == centre).unwrap();
    assert!((model.confidences()[j] - 5.0 * first[cloud.index(19, 14).unwrap()]).abs() < 1e-5);
    assert_eq!(model.observations()[j], 5);
    // Merge 6 refills the culled pixels with new surfels created now.
    let report = fuse_with(&mut model, &cloud, &config);
    assert_eq!((report.added, report.culled_unstable), (weak, 0));
    assert_eq!(model.len(), m);
    assert_eq!(model.created_at().iter().filter(|&&t| t == 6).count(), weak);
}

#[test]
fn surfels_the_camera_sees_through_are_culled_and_occluded_ones_kept() {
    // A wall at 1.1 m, and two floaters at 0.90 m and 0.95 m on the ray of
    // pixel (10, 10); the camera now sees a wall at 1.0 m.
    let back = model_of_wall(1.1);
    let m = back.len();
    let f1 = surfel_at_pixel(10, 10, 0.90, 0.02);
    let f2 = surfel_at_pixel(10, 10, 0.95, 0.02);
    let mut model = SurfelModel::new();
    model.try_push(f1).unwrap(); // first, so that compaction must shift
    for i in 0..m {
        model.try_push(back.get(i).unwrap()).unwrap();
    }
    model.try_push(f2).unwrap();
    let before = model.clone();
    let cloud = wall(1.0);
    let report = fuse_with(&mut model, &cloud, &FusionConfig::confidence());
    // f1 wins the z-buffer at (10, 10), f2 is visible behind it: the camera
    // sees through both (the point is ≥ 50 mm behind them), so both go.
    assert_eq!(report.culled_free_space, 2);
    // The wall surfels are behind the observed points: occluded, kept.
    assert_eq!(report.ignored_in_front, m - 1);
    // No surviving surfel claims pixel (10, 10) (the wall surfel there is
    // 100 mm behind its point), so the point becomes a new surfel.
    assert_eq!(report.added, 1);
    assert_eq!(
        report.averaged + report.radius_gated + report.culled_unstable,
        0
    );
    assert_eq!(model.len(), m + 1);
    // Compaction keeps order and keeps the arrays in step.
    for i in 0..m {
        assert_eq!(model.get(i), back.get(i), "surfel {i}");
        assert_eq!(model.confidences()[i], 1.0);
    }
    let new = model.get(m).unwrap();
    assert_eq!(new.position, cloud.points()[cloud.index(10, 10).unwrap()]);
    assert_eq!(model.created_at()[m], 1);
    assert_eq!(
        (
            model.confidences().len(),
            model.created_at().len(),
            model.updated_at().len()
        ),
        (m + 1, m + 1, m + 1)
    );
    // The thesis rules replace only the winner: f2 stays.
    let mut thesis = before.clone();
    let report = fuse_here(&mut thesis, &cloud);
    assert_eq!((report.replaced, report.culled_free_space), (1, 0));
    assert_eq!(thesis.len(), m + 2);
    assert_eq!(thesis.get(m + 1), Some(f2));
}

#[test]
fn a_surfel_in_front_of_a_consistent_one_is_culled_without_a_duplicate() {
    // A floater in front of a correct wall surfel: the floater goes, the
    // wall surfel (within d_max of the point) is averaged in no more, but
    // claims its pixel, so no duplicate surfel is made there.
    let mut model = model_of_wall(1.0);
    let m = model.len();
    model.try_push(surfel_at_pixel(10, 10, 0.9, 0.02)).unwrap();
    let report = fuse_with(&mut model, &wall(1.0), &FusionConfig::confidence());
    assert_eq!(report.culled_free_space, 1);
    assert_eq!((report.added, report.averaged), (0, m - 1));
    assert_eq!(model.len(), m);
}

#[test]
fn thesis_rules_weigh_every_observation_one_and_never_cull() {
    let mut model = model_of_wall(1.0);
    let m = model.len();
    for z in [1.006, 0.997, 1.002] {
        let report = fuse_here(&mut model, &wall(z));
        assert_eq!((report.culled_unstable, report.culled_free_space), (0, 0));
        assert_eq!(report.radius_gated, 0);
    }
    assert_eq!(model.len(), m);
    assert_eq!(model.merge_count(), 0);
    for i in 0..m {
        assert_eq!(model.confidences()[i], model.observations()[i] as f32);
        assert_eq!(model.observations()[i], 4);
    }
    // A replacement restarts the count at one observation.
    fuse_here(&mut model, &wall(1.03));
    assert!(model.confidences().iter().all(|&c| c == 1.0));
    assert!(model.observations().iter().all(|&o| o == 1));
}

#[test]
fn invalid_confidence_rules_are_rejected() {
    let bad = |rules: ConfidenceRules, name: &str| {
        let config = FusionConfig {
            rules: FusionRules::Confidence(rules),
            ..FusionConfig::confidence()
        };
        let mut model = model_of_wall(1.0);
        let before = model.clone();
        match fuse(&mut model, &wall(1.0), Affine3A::IDENTITY, &config) {
            Err(SurfelError::InvalidConfig { parameter, .. }) => assert_eq!(parameter, name),
            other => panic!("{name}: {other:?}"),
        }
        assert_eq!(model, before);
    };
    let d = ConfidenceRules::default();
    for sigma in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        bad(ConfidenceRules { sigma, ..d }, "sigma");
    }
    for radius_gate in [0.99, 0.0, f32::NAN, f32::INFINITY] {
        bad(ConfidenceRules { radius_gate, ..d }, "radius_gate");
    }
    for stable_confidence in [-0.1, f32::NAN, f32::INFINITY] {
        bad(
            ConfidenceRules {
                stable_confidence,
                ..d
            },
            "stable_confidence",
        );
    }
    assert!(FusionConfig::confidence().validate().is_ok());
    let mut model = SurfelModel::new();
    let err = model.try_push_with_confidence(surfel_at_pixel(1, 1, 1.0, 0.01), -1.0);
    assert!(matches!(
        err,
        Err(SurfelError::InvalidConfig {
            parameter: "confidence",
            ..
        })
    ));
    assert!(model.is_empty());
}

// A noisy 180° turn of a non-symmetric object, merged every 5° with a
// small pose error at each merge (as ICP leaves): the defaults of the
// confidence rules must remove most misplaced surfels and keep coverage.

/// Three spheres (centre, radius; metres, model frame).
const BLOB: [(Vec3, f32); 3] = [
    (Vec3::new(0.0, 0.0, 0.0), 0.05),
    (Vec3::new(0.05, 0.02, 0.0), 0.03),
    (Vec3::new(-0.02, 0.05, 0.03), 0.02),
];

fn blob_distance(p: Vec3) -> f32 {
    BLOB.iter()
        .map(|&(c, r)| (p - c).length() - r)
        .fold(f32::INFINITY, f32::min)
}

/// xorshift64 with Box–Muller: a seeded standard normal.
struct Gauss(u64);

impl Gauss {
    fn uniform(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 40) as f32 + 0.5) / (1u64 << 24) as f32
    }

    fn next(&mut self) -> f32 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f32::consts::TAU * b).cos()
    }
}

fn render_blob(k: Intrinsics, camera_from_model: Affine3A, rng: &mut Gauss) -> OrganisedCloud {
    let model_from_camera = camera_from_model.inverse();
    let origin = model_from_camera.transform_point3(Vec3::ZERO);
    let mut depth = vec![0.0f32; k.pixel_count()];
    for v in 0..k.height {
        for u in 0..k.width {
            let d = model_from_camera
                .transform_vector3(k.unproject(Vec2::new(u as f32, v as f32), 1.0));
            let mut t_min = f32::INFINITY;
            for (c, r) in BLOB {
                let oc = origin - c;
                let (a, b, cc) = (
                    d.length_squared(),
                    2.0 * d.dot(oc),
                    oc.length_squared() - r * r,
                );
                let disc = b * b - 4.0 * a * cc;
                if disc >= 0.0 {
                    let t = (-b - disc.sqrt()) / (2.0 * a);
                    if t > 0.0 {
                        t_min = t_min.min(t);
                    }
                }
            }
            if t_min.is_finite() {
                // The ray has unit z, so t is the depth; Kinect-like noise.
                depth[(v * k.width + u) as usize] = t_min + rng.next() * 0.0015 * t_min * t_min;
            }
        }
    }
    let frame = frame_from(k, |u, v| depth[(v * k.width + u) as usize]);
    OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None).unwrap()
}

/// Builds a model over the turn; returns (surfels, share farther than
/// 5 mm from the true surface, 95th-percentile distance in metres,
/// coverage: share of 400 visible-side surface samples with a surfel
/// within 3 mm).
fn turn(config: &FusionConfig) -> (usize, f32, f32, f32) {
    let k = Intrinsics {
        width: 320,
        height: 240,
        fx: 262.5,
        fy: 262.5,
        cx: 159.5,
        cy: 119.5,
    };
    let axis = Vec3::new(0.2, 1.0, 0.1).normalize();
    let mut rng = Gauss(0x1234_5678_9abc_def1);
    let mut model = SurfelModel::new();
    for step in 0..=36 {
        let truth = Affine3A::from_translation(Vec3::new(0.0, 0.0, 0.6))
            * Affine3A::from_axis_angle(axis, (step as f32 * 5.0).to_radians());
        let cloud = render_blob(k, truth, &mut rng);
        let error_axis = Vec3::new(rng.next(), rng.next(), rng.next()).normalize();
        let error =
            Affine3A::from_translation(Vec3::new(rng.next(), rng.next(), rng.next()) * 1e-3)
                * Affine3A::from_axis_angle(error_axis, rng.next() * 0.5f32.to_radians());
        let pose = if step == 0 { truth } else { error * truth };
        fuse(&mut model, &cloud, pose, config).unwrap();
    }
    let mut distances: Vec<f32> = model
        .positions()
        .iter()
        .map(|&p| blob_distance(p).abs())
        .collect();
    distances.sort_by(f32::total_cmp);
    let far = distances.iter().filter(|&&d| d > 0.005).count() as f32 / distances.len() as f32;
    let p95 = distances[distances.len() * 95 / 100];
    let mut samples = Gauss(99);
    let (mut covered, mut total) = (0, 0);
    for _ in 0..400 {
        let dir = Vec3::new(samples.next(), samples.next(), samples.next()).normalize();
        let (c, r) = BLOB[(samples.uniform() * 3.0) as usize % 3];
        let p = c + dir * r;
        if blob_distance(p) < -1e-4 {
            continue; // inside another sphere
        }
        total += 1;
        if model.positions().iter().any(|&q| (q - p).length() < 0.003) {
            covered += 1;
        }
    }
    (model.len(), far, p95, covered as f32 / total as f32)
}

#[test]
fn confidence_defaults_remove_misplaced_surfels_of_a_noisy_turn_and_keep_coverage() {
    let (m_thesis, far_thesis, p95_thesis, cov_thesis) = turn(&FusionConfig::thesis());
    let (m_conf, far_conf, p95_conf, cov_conf) = turn(&FusionConfig::confidence());
    let summary = format!(
        "thesis: M = {m_thesis}, far = {far_thesis:.4}, p95 = {:.2} mm, coverage = {cov_thesis:.3}; \
         confidence: M = {m_conf}, far = {far_conf:.4}, p95 = {:.2} mm, coverage = {cov_conf:.3}",
        p95_thesis * 1e3,
        p95_conf * 1e3
    );
    // Measured when the defaults were chosen: far 2.2% → 1.4%, p95 3.3 →
    // 2.4 mm, coverage 0.62 → 0.58 (ElasticFusion's c_stable = 10 after 20
    // merges would lose a quarter of the coverage).
    assert!(far_conf < 0.75 * far_thesis, "{summary}");
    assert!(p95_conf < 0.85 * p95_thesis, "{summary}");
    assert!(cov_conf > 0.9 * cov_thesis, "{summary}");
    assert!(m_conf < m_thesis, "{summary}");
}

#[test]
fn tiny_weights_still_give_unit_normals() {
    // Regression: with σ = 0.05 the weights away from the centre underflow
    // to ~1e-30 and below; blending normals as c̄n̂ + αn̂_obs then normalised
    // a vector of length ~1e-30 and gave normals of length ≠ 1 (found by
    // `confidence_fusion_keeps_the_model_consistent`).
    let config = FusionConfig {
        rules: FusionRules::Confidence(ConfidenceRules {
            sigma: 0.05,
            stable_confidence: 0.0,
            ..ConfidenceRules::default()
        }),
        ..FusionConfig::confidence()
    };
    let k = small_camera();
    let cloud_config = CloudConfig {
        erosion_radius: 0,
        ..CloudConfig::default()
    };
    let tilted = |n: Vec3, d: f32| {
        OrganisedCloud::from_frame(&frame_from(k, plane_depth(k, n, d)), &cloud_config, None)
            .unwrap()
    };
    let mut model = SurfelModel::new();
    fuse_with(
        &mut model,
        &tilted(Vec3::new(0.3, 0.0, -1.0).normalize(), -1.0),
        &config,
    );
    assert!(model.confidences().iter().any(|&c| c < 1e-30));
    fuse_with(
        &mut model,
        &tilted(Vec3::new(0.25, 0.05, -1.0).normalize(), -1.0),
        &config,
    );
    for (i, n) in model.normals().iter().enumerate() {
        assert!(
            (n.length() - 1.0).abs() < 1e-5,
            "surfel {i}: |n| = {}",
            n.length()
        );
    }
}

fn arbitrary_rules() -> impl Strategy<Value = FusionConfig> {
    (
        0.05f32..2.0,
        1.0f32..3.0,
        0.0f32..5.0,
        0u32..4,
        0.001f32..0.05,
    )
        .prop_map(
            |(sigma, radius_gate, stable_confidence, unstable_max_age, d_max)| FusionConfig {
                d_max,
                rules: FusionRules::Confidence(ConfidenceRules {
                    sigma,
                    radius_gate,
                    stable_confidence,
                    unstable_max_age,
                }),
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Fusing tilted planes from wobbling poses keeps the struct of arrays
    /// consistent and the report's arithmetic exact.
    #[test]
    fn confidence_fusion_keeps_the_model_consistent(
        config in arbitrary_rules(),
        tilts in proptest::collection::vec((-0.6f32..0.6, -0.6f32..0.6, 0.8f32..1.4), 1..6),
        wobble in proptest::collection::vec((-0.1f32..0.1, -0.02f32..0.02), 6),
    ) {
        let k = small_camera();
        let cloud_config = CloudConfig { erosion_radius: 0, ..CloudConfig::default() };
        let mut model = SurfelModel::new();
        for (step, &(a, b, d)) in tilts.iter().enumerate() {
            let n = Vec3::new(a, b, -1.0).normalize();
            let Ok(cloud) = OrganisedCloud::from_frame(&frame_from(k, plane_depth(k, n, -d)), &cloud_config, None) else {
                continue;
            };
            let (angle, shift) = wobble[step];
            let pose = Affine3A::from_translation(Vec3::splat(shift)) * Affine3A::from_rotation_y(angle);
            let m = model.len();
            let report = fuse(&mut model, &cloud, pose, &config).unwrap();
            prop_assert_eq!(model.len() + report.culled_unstable + report.culled_free_space, m + report.added);
            prop_assert_eq!(model.confidences().len(), model.len());
            prop_assert_eq!(model.created_at().len(), model.len());
            prop_assert_eq!(model.updated_at().len(), model.len());
            prop_assert_eq!(model.observations().len(), model.len());
            prop_assert_eq!(model.merge_count() as usize, step + 1);
            prop_assert!(model.confidences().iter().all(|c| c.is_finite() && *c >= 0.0));
            prop_assert!(model.positions().iter().all(|p| p.is_finite()));
            prop_assert!(model.normals().iter().all(|n| (n.length() - 1.0).abs() < 1e-4));
            prop_assert!(model.created_at().iter().zip(model.updated_at()).all(|(c, u)| c <= u && *u <= model.merge_count()));
        }
    }
}
