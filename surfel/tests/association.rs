//! Projective association against brute-force nearest neighbours (4.2.3.1).

mod common;

use amb_surfel::{
    CloudConfig, Match, OrganisedCloud, Surfel, SurfelModel, associate, nearest_neighbours,
};
use common::{frame_from, plane_depth, small_camera, sphere_depth};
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
    let mut state = 7u32;
    let mut rand = move || {
        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
    };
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
