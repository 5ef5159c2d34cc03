//! Organised clouds: normals, erosion, box filter, errors (thesis 4.2.3).

mod common;

use amb_hw::image::RgbImage;
use amb_surfel::{
    CloudConfig, OrganisedCloud, OrientedBox, SurfelError, erode_mask, surfel_radius,
};
use common::{frame_from, plane_depth, small_camera, sphere_depth};
use glam::{Affine3A, Vec3};

#[test]
fn tilted_plane_normals_are_exact_and_face_the_camera() {
    let k = small_camera();
    let n_true = Vec3::new(0.3, -0.2, -1.0).normalize(); // facing the camera
    let frame = frame_from(k, plane_depth(k, n_true, -1.0));
    let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None).unwrap();
    assert!(cloud.valid_count() > 900);
    for i in cloud.valid_indices() {
        let n = cloud.normals()[i];
        assert!(
            (n - n_true).length() < 1e-3,
            "pixel {:?}: {n} vs {n_true}",
            cloud.pixel(i)
        );
        assert!(n.dot(cloud.points()[i]) < 0.0);
        assert!((n_true.dot(cloud.points()[i]) + 1.0).abs() < 1e-4);
    }
}

#[test]
fn sphere_normals_point_from_the_centre() {
    let k = small_camera();
    let c = Vec3::new(0.0, 0.0, 1.0);
    let frame = frame_from(k, sphere_depth(k, c, 0.3));
    let config = CloudConfig {
        depth_jump: f32::INFINITY,
        ..CloudConfig::default()
    };
    let cloud = OrganisedCloud::from_frame(&frame, &config, None).unwrap();
    assert!(cloud.valid_count() > 100);
    for i in cloud.valid_indices() {
        let p = cloud.points()[i];
        let expected = (p - c).normalize();
        // Finite differences on a sphere sampled every ~2 cm: a few degrees.
        assert!(
            cloud.normals()[i].dot(expected) > 0.99,
            "pixel {:?}",
            cloud.pixel(i)
        );
    }
}

#[test]
fn erosion_removes_points_within_the_radius_of_a_hole() {
    let k = small_camera();
    // A wall at 1 m with a 4x4 hole at u, v in 10..14.
    let hole = |u: u32, v: u32| (10..14).contains(&u) && (10..14).contains(&v);
    let frame = frame_from(k, |u, v| if hole(u, v) { 0.0 } else { 1.0 });
    for r in [0u32, 1, 2, 3] {
        let config = CloudConfig {
            erosion_radius: r,
            ..CloudConfig::default()
        };
        let cloud = OrganisedCloud::from_frame(&frame, &config, None).unwrap();
        for v in 0..k.height {
            for u in 0..k.width {
                let i = cloud.index(u, v).unwrap();
                let du = if u < 10 { 10 - u } else { u.saturating_sub(13) };
                let dv = if v < 10 { 10 - v } else { v.saturating_sub(13) };
                let chebyshev = du.max(dv); // 0 inside the hole
                assert_eq!(cloud.valid()[i], chebyshev > r, "r = {r}, pixel ({u}, {v})");
            }
        }
    }
}

#[test]
fn depth_steps_are_removed_as_discontinuities() {
    let k = small_camera();
    // Two walls, 1.0 m left of column 20 and 1.5 m from it on.
    let frame = frame_from(k, |u, _| if u < 20 { 1.0 } else { 1.5 });
    let config = CloudConfig {
        erosion_radius: 1,
        ..CloudConfig::default()
    };
    let cloud = OrganisedCloud::from_frame(&frame, &config, None).unwrap();
    for v in 0..k.height {
        for u in 0..k.width {
            let expected = !(18..=21).contains(&u);
            assert_eq!(
                cloud.valid()[cloud.index(u, v).unwrap()],
                expected,
                "({u}, {v})"
            );
        }
    }
    // Normals of the remaining points are those of the walls.
    assert!(
        cloud
            .valid_indices()
            .all(|i| cloud.normals()[i].z < -0.9999)
    );
}

#[test]
fn erode_mask_matches_a_brute_force_min_filter() {
    let (w, h) = (13usize, 9usize);
    let mut state = 12345u32;
    for trial in 0..20 {
        let mask: Vec<bool> = (0..w * h)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                !(state >> 24).is_multiple_of(7)
            })
            .collect();
        let r = trial % 4;
        let fast = erode_mask(&mask, w, h, r);
        for y in 0..h {
            for x in 0..w {
                let mut all = true;
                for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                    for xx in x.saturating_sub(r)..(x + r + 1).min(w) {
                        all &= mask[yy * w + xx];
                    }
                }
                assert_eq!(fast[y * w + x], all, "trial {trial}, r {r}, ({x}, {y})");
            }
        }
    }
}

#[test]
fn box_filter_keeps_only_points_inside_the_box() {
    let k = small_camera();
    let frame = frame_from(k, |_, _| 1.0);
    // A box rotated 30° about the optical axis, centred on it at 1 m.
    let camera_from_box =
        Affine3A::from_translation(Vec3::new(0.0, 0.0, 1.0)) * Affine3A::from_rotation_z(0.5);
    let b = OrientedBox::new(camera_from_box, Vec3::new(0.1, 0.05, 0.05)).unwrap();
    let config = CloudConfig {
        erosion_radius: 0,
        ..CloudConfig::default()
    };
    let all = OrganisedCloud::from_frame(&frame, &config, None).unwrap();
    let cropped = OrganisedCloud::from_frame(&frame, &config, Some(&b)).unwrap();
    assert!(cropped.valid_count() > 20 && cropped.valid_count() < all.valid_count());
    // A point is kept iff it is inside and forms at least one triangle
    // (two consecutive of its right, down, left, up neighbours) inside the
    // box, which its normal needs.
    let inside = |u: i64, v: i64| {
        (0..40).contains(&u)
            && (0..30).contains(&v)
            && b.contains(all.points()[(v * 40 + u) as usize])
    };
    for i in all.valid_indices() {
        let (u, v) = all.pixel(i);
        let (u, v) = (i64::from(u), i64::from(v));
        let nb = [(u + 1, v), (u, v + 1), (u - 1, v), (u, v - 1)];
        let triangle = (0..4)
            .any(|t| inside(nb[t].0, nb[t].1) && inside(nb[(t + 1) % 4].0, nb[(t + 1) % 4].1));
        assert_eq!(
            cropped.valid()[i],
            inside(u, v) && triangle,
            "pixel ({u}, {v})"
        );
    }
    // A box behind the wall keeps nothing.
    let far = OrientedBox::new(
        Affine3A::from_translation(Vec3::new(0.0, 0.0, 3.0)),
        Vec3::splat(0.5),
    )
    .unwrap();
    assert_eq!(
        OrganisedCloud::from_frame(&frame, &config, Some(&far)),
        Err(SurfelError::NoPointsLeft {
            stage: "box filter"
        })
    );
}

#[test]
fn points_colours_and_radii_follow_the_frame() {
    let k = small_camera();
    let frame = frame_from(k, |_, _| 2.0);
    let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None).unwrap();
    let i = cloud.index(7, 5).unwrap();
    assert_eq!(
        cloud.points()[i],
        Vec3::new((7.0 - 19.5) * 2.0 / 40.0, (5.0 - 14.5) * 2.0 / 40.0, 2.0)
    );
    assert_eq!(cloud.colours()[i], [35, 35, 100]);
    // eq. 4.8 head-on: r = z / (√2 l).
    assert!((cloud.radii()[i] - 2.0 / (2f32.sqrt() * 40.0)).abs() < 1e-6);
}

#[test]
fn surfel_radius_grows_with_tilt_up_to_the_floor() {
    let k = small_camera();
    let head_on = surfel_radius(1.0, Vec3::NEG_Z, &k, 0.25);
    let tilted = surfel_radius(
        1.0,
        Vec3::new(0.0, 60f32.to_radians().sin(), -0.5),
        &k,
        0.25,
    );
    let grazing = surfel_radius(1.0, Vec3::X, &k, 0.25);
    assert!((head_on - 1.0 / (2f32.sqrt() * 40.0)).abs() < 1e-7);
    assert!((tilted - 2.0 * head_on).abs() < 1e-6);
    assert!((grazing - 4.0 * head_on).abs() < 1e-6);
}

#[test]
fn bad_frames_are_typed_errors() {
    let k = small_camera();
    let config = CloudConfig::default();
    let mut empty = frame_from(k, |_, _| 1.0);
    empty.depth = amb_hw::DepthImage::new(0, 0);
    empty.intrinsics.width = 0;
    assert_eq!(
        OrganisedCloud::from_frame(&empty, &config, None),
        Err(SurfelError::EmptyFrame {
            width: 0,
            height: 0
        })
    );
    let zeros = frame_from(k, |_, _| 0.0);
    assert_eq!(
        OrganisedCloud::from_frame(&zeros, &config, None),
        Err(SurfelError::NoValidDepth {
            width: 40,
            height: 30
        })
    );
    let junk = frame_from(k, |u, _| if u % 2 == 0 { -1.0 } else { f32::INFINITY });
    assert!(matches!(
        OrganisedCloud::from_frame(&junk, &config, None),
        Err(SurfelError::NoValidDepth { .. })
    ));
    let nan = frame_from(k, |u, v| if (u, v) == (3, 4) { f32::NAN } else { 1.0 });
    assert_eq!(
        OrganisedCloud::from_frame(&nan, &config, None),
        Err(SurfelError::NanDepth { u: 3, v: 4 })
    );
    let mut wrong_colour = frame_from(k, |_, _| 1.0);
    wrong_colour.colour = RgbImage::new(39, 30);
    assert!(matches!(
        OrganisedCloud::from_frame(&wrong_colour, &config, None),
        Err(SurfelError::SizeMismatch {
            what: "colour image",
            found_width: 39,
            ..
        })
    ));
    let mut wrong_k = frame_from(k, |_, _| 1.0);
    wrong_k.intrinsics.height = 31;
    assert!(matches!(
        OrganisedCloud::from_frame(&wrong_k, &config, None),
        Err(SurfelError::SizeMismatch {
            what: "intrinsics",
            ..
        })
    ));
    let mut bad_k = frame_from(k, |_, _| 1.0);
    bad_k.intrinsics.fx = -1.0;
    assert!(matches!(
        OrganisedCloud::from_frame(&bad_k, &config, None),
        Err(SurfelError::InvalidIntrinsics { .. })
    ));
    let single = frame_from(k, |u, v| if (u, v) == (5, 5) { 1.0 } else { 0.0 });
    assert_eq!(
        OrganisedCloud::from_frame(&single, &config, None),
        Err(SurfelError::NoPointsLeft {
            stage: "normal estimation"
        })
    );
    let bad_config = CloudConfig {
        depth_jump: f32::NAN,
        ..config
    };
    assert!(matches!(
        OrganisedCloud::from_frame(&frame_from(k, |_, _| 1.0), &bad_config, None),
        Err(SurfelError::InvalidConfig {
            parameter: "depth_jump",
            ..
        })
    ));
}
