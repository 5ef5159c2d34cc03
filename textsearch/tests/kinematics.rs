//! Gaze (eq. 7.1), planar alignment (eq. 7.2) and object filtering
//! (7.3.1.1) through a kinematic model of a neck and a 5-joint arm.

mod arm;

use amb_textsearch::TextError;
use amb_textsearch::filter::{FilterConfig, ObjectFilter, arm_capsules};
use amb_textsearch::gaze::{GazeConfig, align, gaze, zoom_from_hand};
use arm::{model, zoom_intrinsics};
use glam::{DAffine3, DVec3, Vec3};

#[test]
fn gaze_centres_the_target_and_refuses_what_it_cannot_reach() {
    let m = model(2.0);
    let depth_from_zoom = DAffine3::from_translation(DVec3::new(0.06, -0.02, 0.0));
    let k = zoom_intrinsics();
    let q = vec![0.0, 0.0, 0.3, -0.4, 0.2, 0.1, 0.0];
    let target = DVec3::new(0.03, -0.02, 0.01);
    let sol = gaze(&m, &depth_from_zoom, &k, &q, target, &GazeConfig::default()).unwrap();
    let p = zoom_from_hand(&m, &depth_from_zoom, &sol.q)
        .unwrap()
        .transform_point3(target);
    let (u, v) = (2200.0 * p.x / p.z, 2200.0 * p.y / p.z);
    assert!(
        u.hypot(v) < 0.5,
        "{u} {v} after {} iterations",
        sol.iterations
    );
    // Only the neck moved, and within its limits.
    assert_eq!(&sol.q[2..], &q[2..]);
    assert!(sol.q[0].abs() <= 1.2 && sol.q[1].abs() <= 0.8);
    assert!(sol.q[0].abs() > 1e-3, "the neck had to turn");
    // A target far to the side needs more pan than the neck has.
    let far = DVec3::new(-3.0, 0.0, -0.6);
    match gaze(&m, &depth_from_zoom, &k, &q, far, &GazeConfig::default()) {
        Err(TextError::Unreachable { residual, .. }) => assert!(residual > 10.0),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        gaze(
            &m,
            &depth_from_zoom,
            &k,
            &q[..3],
            target,
            &GazeConfig::default()
        ),
        Err(TextError::InvalidInput(_))
    ));
}

#[test]
fn alignment_turns_a_face_to_the_camera_within_the_limits() {
    let depth_from_zoom = DAffine3::from_translation(DVec3::new(0.06, -0.02, 0.0));
    let q = vec![0.1, 0.0, 0.3, -0.4, 0.0, 0.0, 0.0];
    let wrist = [4, 5, 6];
    // A face whose normal points along the hand's +x (seen edge on).
    let normal = DVec3::X;
    let before = (zoom_from_hand(&model(2.0), &depth_from_zoom, &q)
        .unwrap()
        .matrix3
        * normal)
        .z;
    assert!(before.abs() < 0.2);
    let sol = align(
        &model(2.0),
        &depth_from_zoom,
        &q,
        &wrist,
        normal,
        &GazeConfig::default(),
    )
    .unwrap();
    assert!(sol.cost < -0.9999, "cost {}", sol.cost);
    assert_eq!(&sol.q[..4], &q[..4]);
    // With a wrist that turns only ±0.3 rad the best is partial, and legal.
    let narrow = model(0.3);
    let sol = align(
        &narrow,
        &depth_from_zoom,
        &q,
        &wrist,
        normal,
        &GazeConfig::default(),
    )
    .unwrap();
    assert!(sol.cost < before - 0.2 && sol.cost > -0.9);
    for &i in &wrist {
        assert!(sol.q[i].abs() <= 0.3, "joint {i} at {}", sol.q[i]);
    }
    assert!(
        align(
            &narrow,
            &depth_from_zoom,
            &q,
            &[],
            normal,
            &GazeConfig::default()
        )
        .is_err()
    );
    assert!(
        align(
            &narrow,
            &depth_from_zoom,
            &q,
            &wrist,
            DVec3::ZERO,
            &GazeConfig::default()
        )
        .is_err()
    );
}

#[test]
fn the_filter_drops_background_arm_and_hand_and_keeps_the_object() {
    let m = model(2.0);
    let q = vec![0.0; 7];
    // Joint centres: shoulder–elbow axes are parallel (x): the centre is
    // between them; elbow–wrist roll meet at the elbow's x line; the wrist
    // axes meet at the wrist centre.
    let caps = arm_capsules(&m, &q, 0.05).unwrap();
    assert!(!caps.is_empty());
    let last = caps.last().unwrap();
    assert!(
        (last.b - Vec3::new(0.15, 0.05, 0.6)).length() < 1e-5,
        "ends at the hand: {last:?}"
    );
    let hand: Vec<Vec3> = (0..200)
        .map(|k| {
            Vec3::new(
                0.01 * ((k % 10) as f32 - 5.0),
                0.004 * (k / 10) as f32 - 0.04,
                0.0,
            )
        })
        .collect();
    let f = ObjectFilter::new(&m, &q, &hand, &FilterConfig::default()).unwrap();
    // Background beyond 0.8 m.
    assert!(!f.keeps(Vec3::new(0.0, 0.0, 1.2)));
    // On the forearm between elbow and wrist.
    assert!(!f.keeps(Vec3::new(0.15, 0.22, 0.55)));
    // On the hand model (posed at the hand).
    assert!(!f.keeps(Vec3::new(0.15 + 0.02, 0.05 - 0.02, 0.6 + 0.004)));
    // An object held 8 cm in front of the hand, clear of the arm.
    assert!(f.keeps(Vec3::new(0.15, 0.0, 0.48)));
    assert!(!f.keeps(Vec3::new(f32::NAN, 0.0, 0.5)));
    // A table top 40 cm from the hand, nearer than λ_depth.
    assert!(!f.keeps(Vec3::new(0.15, 0.45, 0.6)));
    assert!(ObjectFilter::new(&m, &q[..2], &hand, &FilterConfig::default()).is_err());
    let bad = FilterConfig {
        model_margin_m: 0.0,
        ..FilterConfig::default()
    };
    assert!(ObjectFilter::new(&m, &q, &hand, &bad).is_err());
}
