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

/// The straightforward whole-image implementation of 4.2.3 that
/// `from_frame` replaced (kept here as the reference it must agree with):
/// back-project, crop, 4-triangle normals, erode with `erode_mask`.
/// Returns the validity mask and normals.
fn reference_cloud(
    frame: &amb_hw::RgbdFrame,
    config: &CloudConfig,
    crop: Option<&OrientedBox>,
) -> (Vec<bool>, Vec<Vec3>) {
    let k = frame.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let z = frame.depth.as_slice();
    let mut points = vec![Vec3::ZERO; w * h];
    let mut valid = vec![false; w * h];
    for i in 0..w * h {
        let d = z[i];
        if d > 0.0 && d.is_finite() {
            let p = k.unproject(glam::Vec2::new((i % w) as f32, (i / w) as f32), d);
            points[i] = p;
            valid[i] = crop.is_none_or(|b| b.contains(p));
        }
    }
    let mut normals = vec![Vec3::ZERO; w * h];
    let mut keep = vec![false; w * h];
    for i in 0..w * h {
        if !valid[i] {
            continue;
        }
        let (u, v) = (i % w, i / w);
        let nb = [
            (u + 1 < w).then(|| i + 1),
            (v + 1 < h).then(|| i + w),
            (u > 0).then(|| i - 1),
            (v > 0).then(|| i - w),
        ];
        let mut edges = [None; 4];
        let mut jump = false;
        for (e, j) in edges.iter_mut().zip(nb) {
            if let Some(j) = j.filter(|&j| valid[j]) {
                if (points[j].z - points[i].z).abs() > config.depth_jump {
                    jump = true;
                } else {
                    *e = Some(points[j] - points[i]);
                }
            }
        }
        if jump {
            continue;
        }
        let mut sum = Vec3::ZERO;
        for t in 0..4 {
            if let (Some(a), Some(b)) = (edges[t], edges[(t + 1) % 4]) {
                sum += a.cross(b);
            }
        }
        if let Some(mut n) = (-sum).try_normalize() {
            if n.dot(points[i]) > 0.0 {
                n = -n;
            }
            normals[i] = n;
            keep[i] = true;
        }
    }
    let keep = erode_mask(&keep, w, h, config.erosion_radius as usize);
    for i in 0..w * h {
        if !keep[i] {
            normals[i] = Vec3::ZERO;
        }
    }
    (keep, normals)
}

#[test]
fn from_frame_and_update_agree_with_the_reference_on_noisy_scenes() {
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;
    let k = amb_hw::Intrinsics {
        width: 96,
        height: 72,
        fx: 90.0,
        fy: 90.0,
        cx: 47.5,
        cy: 35.5,
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    // One cloud reused by `update` across every scene, crops and radii.
    let mut reused: Option<OrganisedCloud> = None;
    let mut compared = 0;
    for scene in 0..12 {
        let c = Vec3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            1.0,
        );
        let sphere = sphere_depth(k, c, 0.25);
        let wall = plane_depth(k, Vec3::new(0.1, 0.05, -1.0).normalize(), -1.6);
        let noise: Vec<f32> = (0..k.pixel_count())
            .map(|_| rng.random_range(-0.002..0.002))
            .collect();
        let holes: Vec<bool> = (0..k.pixel_count())
            .map(|_| rng.random_bool(0.02))
            .collect();
        let frame = frame_from(k, |u, v| {
            let i = (v * k.width + u) as usize;
            let s = sphere(u, v);
            let d = if s > 0.0 { s } else { wall(u, v) };
            if holes[i] { 0.0 } else { d + noise[i] }
        });
        let config = CloudConfig {
            erosion_radius: scene % 4,
            ..CloudConfig::default()
        };
        let crop = (scene % 2 == 1).then(|| {
            OrientedBox::new(
                Affine3A::from_translation(c) * Affine3A::from_rotation_z(0.3 * scene as f32),
                Vec3::new(0.2, 0.15, 0.3),
            )
            .unwrap()
        });
        let (keep, normals) = reference_cloud(&frame, &config, crop.as_ref());
        let fresh = OrganisedCloud::from_frame(&frame, &config, crop.as_ref()).unwrap();
        assert_eq!(fresh.valid(), &keep[..], "scene {scene}: masks differ");
        for i in fresh.valid_indices() {
            let d = (fresh.normals()[i] - normals[i]).length();
            assert!(d < 1e-5, "scene {scene} pixel {:?}: {d}", fresh.pixel(i));
            compared += 1;
        }
        match reused.as_mut() {
            None => reused = Some(fresh),
            Some(cloud) => {
                cloud.update(&frame, &config, crop.as_ref()).unwrap();
                assert!(
                    *cloud == fresh,
                    "scene {scene}: update differs from from_frame"
                );
                assert_eq!(cloud.valid_count(), fresh.valid_count());
            }
        }
    }
    assert!(compared > 20_000, "only {compared} points compared");
}

#[test]
fn a_failed_update_leaves_no_valid_point() {
    let k = small_camera();
    let mut cloud =
        OrganisedCloud::from_frame(&frame_from(k, |_, _| 1.0), &CloudConfig::default(), None)
            .unwrap();
    assert!(cloud.valid_count() > 0);
    let far = OrientedBox::new(
        Affine3A::from_translation(Vec3::new(0.0, 0.0, 5.0)),
        Vec3::splat(0.1),
    )
    .unwrap();
    let err = cloud.update(
        &frame_from(k, |_, _| 1.0),
        &CloudConfig::default(),
        Some(&far),
    );
    assert!(
        matches!(err, Err(SurfelError::NoPointsLeft { .. })),
        "{err:?}"
    );
    assert_eq!(cloud.valid_count(), 0);
    assert!(cloud.valid().iter().all(|&b| !b));
    assert!(cloud.points().iter().all(|&p| p == Vec3::ZERO));
}

#[test]
fn image_box_becomes_a_3d_box_that_keeps_the_object_and_drops_the_wall() {
    let k = small_camera();
    let c = Vec3::new(0.0, 0.0, 0.8);
    let sphere = sphere_depth(k, c, 0.15);
    let frame = frame_from(k, |u, v| {
        let s = sphere(u, v);
        if s > 0.0 { s } else { 2.0 }
    });
    // The sphere's image: pixels whose depth is the sphere's.
    let (mut lo, mut hi) = ((u32::MAX, u32::MAX), (0, 0));
    for v in 0..k.height {
        for u in 0..k.width {
            if sphere(u, v) > 0.0 {
                lo = (lo.0.min(u), lo.1.min(v));
                hi = (hi.0.max(u + 1), hi.1.max(v + 1));
            }
        }
    }
    let b = OrientedBox::from_image_box(&frame.depth, &k, [lo.0, lo.1, hi.0, hi.1]).unwrap();
    // Every pixel (this camera's 2 cm pixels make the sphere's limb look
    // like depth jumps).
    let every = CloudConfig {
        erosion_radius: 0,
        depth_jump: f32::INFINITY,
        ..CloudConfig::default()
    };
    let all = OrganisedCloud::from_frame(&frame, &every, None).unwrap();
    let (mut sphere_in, mut sphere_n, mut wall_in) = (0, 0, 0);
    for i in all.valid_indices() {
        let p = all.points()[i];
        if p.z < 1.5 {
            sphere_n += 1;
            sphere_in += usize::from(b.contains(p));
        } else {
            wall_in += usize::from(b.contains(p));
        }
    }
    assert!(
        sphere_n > 50,
        "{sphere_n} sphere points, box {b:?}, rect {lo:?} {hi:?}, {} valid",
        all.valid_count()
    );
    assert_eq!(sphere_in, sphere_n, "every sphere point is inside the box");
    assert_eq!(wall_in, 0, "no wall point is inside the box");
    // Depth: from the sphere's front, no deeper than the box's diagonal.
    let front = b.camera_from_box().translation.z - b.half_extents().z;
    assert!((front - 0.65).abs() < 0.01, "front at {front} m");
    let diag_m = (((hi.0 - lo.0).pow(2) + (hi.1 - lo.1).pow(2)) as f32).sqrt() * front / k.fx;
    assert!((2.0 * b.half_extents().z - diag_m).abs() < 1e-4);
    // Typed errors.
    assert!(matches!(
        OrientedBox::from_image_box(&frame.depth, &k, [5, 5, 5, 9]),
        Err(SurfelError::InvalidConfig {
            parameter: "rect",
            ..
        })
    ));
    assert!(matches!(
        OrientedBox::from_image_box(&frame.depth, &k, [0, 0, k.width + 1, 4]),
        Err(SurfelError::InvalidConfig {
            parameter: "rect",
            ..
        })
    ));
    let empty = frame_from(k, |_, _| 0.0);
    assert!(matches!(
        OrientedBox::from_image_box(&empty.depth, &k, [0, 0, 10, 10]),
        Err(SurfelError::NoValidDepth { .. })
    ));
}

/// Binomial coefficient C(n, k) as f64.
fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |c, j| c * (n - j) as f64 / (j + 1) as f64)
}

#[test]
fn colour_smoothing_is_the_masked_binomial_mean_of_valid_neighbours() {
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;
    let k = amb_hw::Intrinsics {
        width: 64,
        height: 48,
        fx: 60.0,
        fy: 60.0,
        cx: 31.5,
        cy: 23.5,
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let sphere = sphere_depth(k, Vec3::new(0.05, -0.03, 0.9), 0.2);
    let holes: Vec<bool> = (0..k.pixel_count())
        .map(|_| rng.random_bool(0.05))
        .collect();
    let mut frame = frame_from(k, |u, v| {
        let i = (v * k.width + u) as usize;
        let s = sphere(u, v);
        if holes[i] {
            0.0
        } else if s > 0.0 {
            s
        } else {
            1.5
        }
    });
    frame.colour = RgbImage::from_fn(k.width, k.height, |_, _| {
        amb_hw::image::Rgb([rng.random(), rng.random(), rng.random()])
    });
    let raw = frame.colour.as_raw();
    for r in 0..=3usize {
        let config = CloudConfig {
            erosion_radius: 1,
            colour_smoothing: r as u32,
            ..CloudConfig::default()
        };
        let cloud = OrganisedCloud::from_frame(&frame, &config, None).unwrap();
        let valid = cloud.valid();
        let (w, h) = (k.width as i64, k.height as i64);
        let mut checked = 0;
        for i in cloud.valid_indices() {
            let (u, v) = ((i as i64) % w, (i as i64) / w);
            let mut acc = [0.0f64; 4];
            for dv in -(r as i64)..=r as i64 {
                for du in -(r as i64)..=r as i64 {
                    let (x, y) = (u + du, v + dv);
                    if x < 0 || y < 0 || x >= w || y >= h || !valid[(y * w + x) as usize] {
                        continue;
                    }
                    let j = (y * w + x) as usize;
                    let kw = binomial(2 * r, (du + r as i64) as usize)
                        * binomial(2 * r, (dv + r as i64) as usize);
                    for ch in 0..3 {
                        acc[ch] += kw * f64::from(raw[3 * j + ch]);
                    }
                    acc[3] += kw;
                }
            }
            for ch in 0..3 {
                let want = acc[ch] / acc[3];
                let got = f64::from(cloud.colours()[i][ch]);
                assert!(
                    (got - want).abs() <= 0.5 + 1e-3,
                    "r {r} pixel ({u}, {v}) channel {ch}: {got} vs {want}"
                );
            }
            checked += 1;
        }
        assert!(checked > 1000, "r {r}: only {checked} points checked");
        if r == 0 {
            for i in cloud.valid_indices() {
                assert_eq!(
                    cloud.colours()[i],
                    [raw[3 * i], raw[3 * i + 1], raw[3 * i + 2]]
                );
            }
        }
    }
}

#[test]
fn smoothed_colours_never_take_the_background_in() {
    // A black sphere before a white wall, cropped to the sphere with no
    // erosion and no depth-jump rule: every kept point borders white
    // pixels, which must not leak in.
    let k = small_camera();
    let c = Vec3::new(0.0, 0.0, 0.8);
    let sphere = sphere_depth(k, c, 0.15);
    let mut frame = frame_from(k, |u, v| {
        let s = sphere(u, v);
        if s > 0.0 { s } else { 1.2 }
    });
    frame.colour = RgbImage::from_fn(k.width, k.height, |u, v| {
        let black = sphere(u, v) > 0.0;
        amb_hw::image::Rgb(if black { [0, 0, 0] } else { [255, 255, 255] })
    });
    let crop = OrientedBox::new(Affine3A::from_translation(c), Vec3::splat(0.16)).unwrap();
    let config = CloudConfig {
        erosion_radius: 0,
        depth_jump: f32::INFINITY,
        colour_smoothing: 3,
        ..CloudConfig::default()
    };
    let cloud = OrganisedCloud::from_frame(&frame, &config, Some(&crop)).unwrap();
    assert!(cloud.valid_count() > 100, "{} points", cloud.valid_count());
    for i in cloud.valid_indices() {
        assert_eq!(cloud.colours()[i], [0, 0, 0], "pixel {:?}", cloud.pixel(i));
    }
    // The same frame without the crop keeps the wall, whose white does
    // reach the sphere's rim: the crop, not luck, kept it out above.
    let open = OrganisedCloud::from_frame(&frame, &config, None).unwrap();
    assert!(open.valid_indices().any(|i| {
        open.points()[i].z < 0.8 && open.colours()[i][0] > 0 && open.colours()[i][0] < 255
    }));
    // Too wide a kernel is a typed error.
    let wide = CloudConfig {
        colour_smoothing: 9,
        ..CloudConfig::default()
    };
    assert!(matches!(
        OrganisedCloud::from_frame(&frame, &wide, None),
        Err(SurfelError::InvalidConfig {
            parameter: "colour_smoothing",
            ..
        })
    ));
}
