//! The update rules of 4.2.3.2 and the φ_model merge schedule.

mod common;

use amb_surfel::{
    CloudConfig, FusionConfig, FusionReport, MergeConfig, MergeTrigger, OrganisedCloud,
    OrientedBox, Surfel, SurfelError, SurfelModel, fuse,
};
use common::{frame_from, small_camera};
use glam::{Affine3A, Vec3};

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
        &FusionConfig { d_max: 0.005 },
    )
    .unwrap();
    assert_eq!(report.replaced, strict.len());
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
                &FusionConfig { d_max }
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
