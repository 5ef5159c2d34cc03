//! Projective association against brute-force nearest neighbours (4.2.3.1).

mod common;

use amb_surfel::{
    Associator, CloudConfig, FacingSet, Match, OrganisedCloud, Surfel, SurfelError, SurfelModel,
    associate, nearest_neighbours,
};
use common::{centred_uniform, frame_from, plane_depth, small_camera, sphere_depth};
use glam::{Affine3A, Vec3};

fn no_erosion() -> CloudConfig {
    CloudConfig {
        erosion_radius: 0,
        ..CloudConfig::default()
    }
}

#[test]
fn projective_association_agrees_with_brute_force_on_small_motions() {
    let k = small_camera();
    let scenes = [
        frame_from(
            k,
            plane_depth(k, Vec3::new(0.2, 0.1, -1.0).normalize(), -1.0),
        ),
        frame_from(k, sphere_depth(k, Vec3::new(0.05, 0.0, 1.0), 0.35)),
    ];
    let mut rand = centred_uniform(7);
    let mut compared = 0;
    for frame in &scenes {
        let cloud = OrganisedCloud::from_frame(frame, &no_erosion(), None).unwrap();
        let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).unwrap();
        for _ in 0..10 {
            // Motions of under 0.1 pixel footprint (25 mm at 1 m here): each
            // surfel stays on its pixel and nearest to its own point.
            let camera_from_model =
                Affine3A::from_translation(Vec3::new(rand(), rand(), rand()) * 0.004)
                    * Affine3A::from_rotation_y(rand() * 0.002);
            let fast = associate(&model, &cloud, camera_from_model).unwrap();
            let slow = nearest_neighbours(&model, &cloud, camera_from_model).unwrap();
            let in_image: Vec<Match> = slow
                .iter()
                .copied()
                .filter(|m| {
                    let p = camera_from_model.transform_point3(model.positions()[m.surfel]);
                    k.project(p).is_some_and(|px| k.contains(px))
                })
                .collect();
            assert!(fast.matches.len() > 100);
            assert_eq!(fast.matches, in_image);
            compared += fast.matches.len();
        }
    }
    assert!(compared > 2000);
}

#[test]
fn whole_pixel_shifts_match_the_neighbouring_point_like_brute_force() {
    let k = small_camera();
    let frame = frame_from(k, |_, _| 1.0);
    let cloud = OrganisedCloud::from_frame(&frame, &no_erosion(), None).unwrap();
    let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).unwrap();
    let footprint = 1.0 / 40.0; // metres per pixel at 1 m
    for (du, dv) in [(1i32, 0i32), (-2, 1), (3, -3)] {
        let t = Vec3::new(
            du as f32 * footprint + 0.001,
            dv as f32 * footprint - 0.0015,
            0.0,
        );
        let camera_from_model = Affine3A::from_translation(t);
        let fast = associate(&model, &cloud, camera_from_model).unwrap();
        let slow = nearest_neighbours(&model, &cloud, camera_from_model).unwrap();
        let expected_count = (40 - du.unsigned_abs() as usize) * (30 - dv.unsigned_abs() as usize);
        assert_eq!(fast.matches.len(), expected_count);
        assert_eq!(fast.visible, expected_count);
        for m in &fast.matches {
            let (u, v) = cloud.pixel(m.surfel);
            assert_eq!(
                cloud.pixel(m.point),
                ((u as i32 + du) as u32, (v as i32 + dv) as u32)
            );
            assert!(slow.contains(m));
        }
    }
}

fn surfel_at(position: Vec3, normal: Vec3) -> Surfel {
    Surfel {
        position,
        normal,
        radius: 0.01,
        colour: [1, 2, 3],
        observations: 1,
        view_cos: 1.0,
    }
}

#[test]
fn z_buffer_gives_the_pixel_to_the_nearest_surfel_and_skips_back_faces() {
    let k = small_camera();
    let cloud =
        OrganisedCloud::from_frame(&frame_from(k, |_, _| 1.0), &no_erosion(), None).unwrap();
    let ray = Vec3::new(0.1, -0.05, 1.0);
    for near_first in [true, false] {
        let mut model = SurfelModel::new();
        let (a, b) = if near_first { (0.9, 1.3) } else { (1.3, 0.9) };
        model.try_push(surfel_at(ray * a, Vec3::NEG_Z)).unwrap();
        model.try_push(surfel_at(ray * b, Vec3::NEG_Z)).unwrap();
        // A back-facing surfel nearer still, and one behind the camera.
        model.try_push(surfel_at(ray * 0.5, Vec3::Z)).unwrap();
        model.try_push(surfel_at(-ray, Vec3::NEG_Z)).unwrap();
        let assoc = associate(&model, &cloud, Affine3A::IDENTITY).unwrap();
        let nearest = if near_first { 0 } else { 1 };
        let px = k.project(ray).unwrap();
        let point = cloud
            .index(px.x.round() as u32, px.y.round() as u32)
            .unwrap();
        assert_eq!(
            assoc.matches,
            vec![Match {
                surfel: nearest,
                point
            }]
        );
        assert_eq!(assoc.visible, 2);
        assert_eq!(assoc.owner[point], Some(nearest as u32));
    }
}

#[test]
fn surfels_over_invalid_pixels_get_no_match() {
    let k = small_camera();
    let model_frame = frame_from(k, |_, _| 1.0);
    let cloud_frame = frame_from(k, |u, _| if u < 20 { 1.0 } else { 0.0 });
    let model = SurfelModel::from_cloud(
        &OrganisedCloud::from_frame(&model_frame, &no_erosion(), None).unwrap(),
        Affine3A::IDENTITY,
    )
    .unwrap();
    let cloud = OrganisedCloud::from_frame(&cloud_frame, &no_erosion(), None).unwrap();
    let assoc = associate(&model, &cloud, Affine3A::IDENTITY).unwrap();
    assert_eq!(assoc.visible, 40 * 30);
    assert_eq!(assoc.matches.len(), 20 * 30);
    assert!(
        assoc
            .matches
            .iter()
            .all(|m| cloud.pixel(m.point).0 < 20 && m.point == m.surfel)
    );
}

#[test]
fn non_finite_pose_is_rejected() {
    let k = small_camera();
    let cloud =
        OrganisedCloud::from_frame(&frame_from(k, |_, _| 1.0), &no_erosion(), None).unwrap();
    let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).unwrap();
    let bad = Affine3A::from_translation(Vec3::new(f32::NAN, 0.0, 0.0));
    assert!(matches!(
        associate(&model, &cloud, bad),
        Err(amb_surfel::SurfelError::InvalidPose { .. })
    ));
}

/// A closed sphere of surfels (Fibonacci lattice, outward normals) of
/// radius `r` about `c`: half of it faces any camera outside it.
fn sphere_model(c: Vec3, r: f32, n: usize) -> SurfelModel {
    let mut model = SurfelModel::new();
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    for i in 0..n {
        let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
        let ring = (1.0 - y * y).sqrt();
        let phi = golden * i as f32;
        let normal = Vec3::new(ring * phi.cos(), y, ring * phi.sin());
        model
            .try_push(Surfel {
                position: c + normal * r,
                normal,
                radius: 0.01,
                colour: [128, 128, 128],
                observations: 1,
                view_cos: 1.0,
            })
            .unwrap();
    }
    model
}

#[test]
fn facing_sets_leave_out_only_surfels_that_cannot_face_the_camera() {
    let k = small_camera();
    let centre = Vec3::new(0.0, 0.0, 1.0);
    let frame = frame_from(k, sphere_depth(k, centre, 0.3));
    let cloud = OrganisedCloud::from_frame(&frame, &no_erosion(), None).unwrap();
    let model = sphere_model(centre, 0.3, 4000);
    let mut facing = FacingSet::new();
    assert!(
        !facing.covers(&model, Affine3A::IDENTITY),
        "empty set covers nothing"
    );
    facing.rebuild(&model, Affine3A::IDENTITY, 0.1).unwrap();
    // From 1 m, the camera sees a cap of (1 - 0.3 / 1) / 2 = 35% of the
    // sphere; the margin adds a band at grazing, and leaves out the rest.
    let kept = facing.indices().len();
    let mut exact = FacingSet::new();
    exact.rebuild(&model, Affine3A::IDENTITY, 0.0).unwrap();
    let cap = exact.indices().len();
    assert!(
        (cap as f32 - 1400.0).abs() < 20.0,
        "{cap} of 4000 face the camera"
    );
    assert!(kept > cap && kept < 2000, "{kept} of 4000 kept");
    assert!(facing.indices().windows(2).all(|w| w[0] < w[1]));
    let mut rand = centred_uniform(11);
    let (mut associator, mut all, mut some) = (Associator::new(), Vec::new(), Vec::new());
    let (mut covered, mut uncovered) = (0, 0);
    for _ in 0..60 {
        // Turns of up to ±10° about the sphere's centre and shifts of up
        // to ±4 cm: the camera centre moves by up to ~0.2 m in the model.
        let turn = Affine3A::from_translation(centre)
            * Affine3A::from_axis_angle(
                Vec3::new(rand(), rand(), rand()).normalize(),
                rand() * 20f32.to_radians(),
            )
            * Affine3A::from_translation(-centre);
        let pose = Affine3A::from_translation(Vec3::new(rand(), rand(), rand()) * 0.08) * turn;
        let visible_all = associator
            .associate(&model, &cloud, pose, &mut all)
            .unwrap();
        if facing.covers(&model, pose) {
            let visible_some = associator
                .associate_subset(&model, facing.indices(), &cloud, pose, &mut some)
                .unwrap();
            assert_eq!(visible_some, visible_all);
            assert_eq!(some, all);
            let visible_packed = associator
                .associate_facing(&model, &facing, &cloud, pose, &mut some)
                .unwrap();
            assert_eq!(visible_packed, visible_all);
            // In pixel order.
            assert!(some.is_sorted_by_key(|m| m.point));
            some.sort_unstable_by_key(|m| m.surfel);
            assert_eq!(some, all);
            // Thinned, it is the facing set of the every-3rd model.
            let mut thin = FacingSet::new();
            facing.every_nth(3, &mut thin);
            associator
                .associate_facing(&model, &thin, &cloud, pose, &mut some)
                .unwrap();
            some.sort_unstable_by_key(|m| m.surfel);
            let coarse = associate(&model.every_nth(3), &cloud, pose).unwrap();
            let renamed: Vec<Match> = coarse
                .matches
                .iter()
                .map(|m| Match {
                    surfel: m.surfel * 3,
                    point: m.point,
                })
                .collect();
            assert_eq!(some, renamed);
            covered += 1;
        } else {
            uncovered += 1;
            // The packed path refuses a pose the set does not cover.
            assert!(matches!(
                associator.associate_facing(&model, &facing, &cloud, pose, &mut some),
                Err(SurfelError::InvalidPose { .. })
            ));
            // Rebuilt at the pose, with no margin, it is still exact there.
            let mut here = FacingSet::new();
            here.rebuild(&model, pose, 0.0).unwrap();
            assert!(here.covers(&model, pose));
            associator
                .associate_subset(&model, here.indices(), &cloud, pose, &mut some)
                .unwrap();
            assert_eq!(some, all);
        }
        assert!(all.len() > 50, "{} matches", all.len());
    }
    assert!(
        covered > 10 && uncovered > 10,
        "{covered} covered, {uncovered} not"
    );
    // Another model, or this one once changed, is not covered.
    assert!(!facing.covers(&sphere_model(centre, 0.3, 100), Affine3A::IDENTITY));
    assert!(facing.covers(&model.clone(), Affine3A::IDENTITY));
    let mut moved = model.clone();
    moved.transform(Affine3A::IDENTITY).unwrap();
    assert!(!facing.covers(&moved, Affine3A::IDENTITY));
    let mut fused = model.clone();
    amb_surfel::fuse(&mut fused, &cloud, Affine3A::IDENTITY, &Default::default()).unwrap();
    assert!(!facing.covers(&fused, Affine3A::IDENTITY));
}

#[test]
fn a_subset_of_every_nth_surfel_matches_the_every_nth_model() {
    let k = small_camera();
    let frame = frame_from(k, sphere_depth(k, Vec3::new(0.05, 0.0, 1.0), 0.35));
    let cloud = OrganisedCloud::from_frame(&frame, &no_erosion(), None).unwrap();
    let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).unwrap();
    let pose = Affine3A::from_translation(Vec3::new(0.004, -0.002, 0.003))
        * Affine3A::from_rotation_y(0.01);
    let stride = 3;
    let subset: Vec<u32> = (0..model.len() as u32).step_by(stride).collect();
    let mut associator = Associator::new();
    let mut some = Vec::new();
    associator
        .associate_subset(&model, &subset, &cloud, pose, &mut some)
        .unwrap();
    let coarse = associate(&model.every_nth(stride), &cloud, pose).unwrap();
    let renamed: Vec<Match> = coarse
        .matches
        .iter()
        .map(|m| Match {
            surfel: m.surfel * stride,
            point: m.point,
        })
        .collect();
    assert!(some.len() > 50);
    assert_eq!(some, renamed);
}

#[test]
fn bad_subsets_and_margins_are_typed_errors() {
    let k = small_camera();
    let frame = frame_from(k, |_, _| 1.0);
    let cloud = OrganisedCloud::from_frame(&frame, &no_erosion(), None).unwrap();
    let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).unwrap();
    let mut associator = Associator::new();
    let mut matches = Vec::new();
    let n = model.len() as u32;
    for (subset, why) in [
        (vec![0, n], "below the model's length"),
        (vec![3, 3], "strictly increasing"),
        (vec![5, 2], "strictly increasing"),
    ] {
        match associator.associate_subset(&model, &subset, &cloud, Affine3A::IDENTITY, &mut matches)
        {
            Err(SurfelError::InvalidConfig {
                parameter: "subset",
                reason,
                ..
            }) => assert!(reason.contains(why), "{reason}"),
            other => panic!("{subset:?}: {other:?}"),
        }
    }
    let mut facing = FacingSet::new();
    for margin in [-0.1, f32::NAN, f32::INFINITY] {
        assert!(matches!(
            facing.rebuild(&model, Affine3A::IDENTITY, margin),
            Err(SurfelError::InvalidConfig {
                parameter: "margin",
                ..
            })
        ));
    }
    let nan = Affine3A::from_translation(Vec3::splat(f32::NAN));
    assert!(matches!(
        facing.rebuild(&model, nan, 0.1),
        Err(SurfelError::InvalidPose { .. })
    ));
    assert!(!facing.covers(&model, Affine3A::IDENTITY));
}
