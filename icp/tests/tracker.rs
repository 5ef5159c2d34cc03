//! Integration tests of `amb_icp::Tracker` over synthetic sequences.

mod common;

use amb_icp::{IcpError, LostReason, TrackOutcome, Tracker, TrackerConfig};
use amb_surfel::{CloudConfig, OrganisedCloud, OrientedBox, SurfelModel};
use common::*;
use glam::{Affine3A, Vec3};

fn tracker(crop: Option<OrientedBox>) -> Tracker {
    let shapes = spheres_and_plane();
    let f0 = render(camera(), &shapes, Affine3A::IDENTITY);
    let cloud = OrganisedCloud::from_frame(&f0, &CloudConfig::default(), None).expect("cloud");
    let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).expect("model");
    Tracker::new(model, Affine3A::IDENTITY, crop, TrackerConfig::default()).expect("tracker")
}

fn truth(k: u32) -> Affine3A {
    let k = k as f32;
    motion(
        Vec3::new(0.4, 1.0, -0.3),
        1.5 * k,
        Vec3::new(0.003, -0.002, 0.002) * k,
        CENTRE,
    )
}

#[test]
fn tracked_pose_follows_a_known_motion_with_a_moving_crop() {
    // The box is in the model frame: it surrounds the spheres, cuts the plane.
    let crop = OrientedBox::new(
        Affine3A::from_translation(CENTRE),
        Vec3::new(0.3, 0.28, 0.2),
    )
    .expect("box");
    let mut t = tracker(Some(crop));
    for k in 1..=8 {
        let frame = render(camera(), &spheres_and_plane(), truth(k));
        let outcome = t.track(&frame).expect("track");
        let TrackOutcome::Tracked(r) = &outcome else {
            panic!("frame {k}: {outcome:?}");
        };
        let (rot, tr) = report(&format!("tracker frame {k}"), r, truth(k));
        assert!(rot < 0.05, "frame {k}: rotation error {rot} deg");
        assert!(tr < 5e-4, "frame {k}: translation error {tr} m");
        assert_eq!(t.camera_from_model(), r.camera_from_model);
        // The crop moved with the model.
        let placed = t.crop_in_camera().expect("crop").expect("some");
        let centre = placed.camera_from_box().transform_point3(Vec3::ZERO);
        assert!(centre.distance(truth(k).transform_point3(CENTRE)) < 1e-3);
    }
    // 12° and 2.4 cm from the start: the tracker followed, not stood still.
    let (rot0, _) = pose_error(Affine3A::IDENTITY, truth(8));
    assert!(rot0 > 10.0);
}

#[test]
fn empty_frame_reports_lost_and_keeps_the_last_pose() {
    let crop = OrientedBox::new(
        Affine3A::from_translation(CENTRE),
        Vec3::new(0.3, 0.28, 0.2),
    )
    .expect("box");
    let mut t = tracker(Some(crop));
    let frame = render(camera(), &spheres_and_plane(), truth(1));
    assert!(matches!(t.track(&frame), Ok(TrackOutcome::Tracked(_))));
    let good = t.camera_from_model();

    let empty = common::frame(camera(), vec![0.0; camera().pixel_count()]);
    let outcome = t.track(&empty).expect("track");
    assert!(
        matches!(
            outcome,
            TrackOutcome::TrackingLost {
                reason: LostReason::NoPoints { .. },
                result: None
            }
        ),
        "{outcome:?}"
    );
    assert_eq!(t.camera_from_model(), good);

    // The scene moved out of the crop: nothing left inside it.
    let away = Affine3A::from_translation(Vec3::new(0.0, 0.0, 2.0)) * truth(1);
    let outcome = t
        .track(&render(camera(), &spheres_and_plane(), away))
        .expect("track");
    assert!(
        matches!(outcome, TrackOutcome::TrackingLost { .. }),
        "{outcome:?}"
    );
    assert_eq!(t.camera_from_model(), good);

    // A degenerate view (only a wall) is lost too, without moving the pose.
    let n = Vec3::new(0.0, 0.0, -1.0);
    let wall = render(
        camera(),
        &[Shape::Plane { n, d: -0.95 }],
        Affine3A::IDENTITY,
    );
    let outcome = t.track(&wall).expect("track");
    assert!(
        matches!(outcome, TrackOutcome::TrackingLost { .. }),
        "{outcome:?}"
    );
    assert_eq!(t.camera_from_model(), good);

    // Tracking resumes from the kept pose.
    let frame = render(camera(), &spheres_and_plane(), truth(2));
    let TrackOutcome::Tracked(r) = t.track(&frame).expect("track") else {
        panic!("not re-acquired");
    };
    let (rot, tr) = pose_error(r.camera_from_model, truth(2));
    assert!(rot < 0.05 && tr < 5e-4, "{rot} deg, {tr} m");
}

#[test]
fn tracker_rejects_bad_construction() {
    let r = Tracker::new(
        SurfelModel::new(),
        Affine3A::IDENTITY,
        None,
        TrackerConfig::default(),
    );
    assert!(matches!(r, Err(IcpError::EmptyModel)));
    let shapes = spheres_and_plane();
    let f0 = render(camera(), &shapes, Affine3A::IDENTITY);
    let cloud = OrganisedCloud::from_frame(&f0, &CloudConfig::default(), None).expect("cloud");
    let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).expect("model");
    let config = TrackerConfig {
        min_inliers: 0,
        ..TrackerConfig::default()
    };
    let r = Tracker::new(model, Affine3A::IDENTITY, None, config);
    assert!(matches!(
        r,
        Err(IcpError::InvalidConfig {
            parameter: "min_inliers",
            ..
        })
    ));
}
