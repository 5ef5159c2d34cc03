//! No input makes `align` or the tracker panic: arbitrary depth (NaN, ±inf,
//! negative, huge), arbitrary poses (including non-finite and singular) and
//! arbitrary configurations give typed errors or results whose pose is
//! finite and whose status says what happened.

use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
use amb_icp::{Aligner, IcpConfig, IcpError, Kernel, Metric, Status, Tracker, TrackerConfig};
use amb_surfel::{CloudConfig, OrganisedCloud, SurfelModel};
use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};
use proptest::prelude::*;

fn depth_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => 0.5f32..1.5,
        1 => Just(0.0f32),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => -1.0f32..0.0,
        1 => Just(f32::MAX),
        1 => any::<f32>(),
    ]
}

fn frame(w: u32, h: u32) -> impl Strategy<Value = RgbdFrame> {
    proptest::collection::vec(depth_value(), (w * h) as usize).prop_map(move |data| RgbdFrame {
        depth: DepthImage::from_vec(w, h, data).expect("size"),
        colour: RgbImage::new(w, h),
        intrinsics: Intrinsics {
            width: w,
            height: h,
            fx: 20.0,
            fy: 20.0,
            cx: w as f32 / 2.0,
            cy: h as f32 / 2.0,
        },
        timestamp: 0.0,
        sequence: 0,
    })
}

fn pose() -> impl Strategy<Value = Affine3A> {
    prop_oneof![
        6 => (any::<[f32; 4]>(), -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(q, x, y, z)| {
            let q = Quat::from_xyzw(q[0], q[1], q[2], q[3]);
            let q = if q.is_finite() && q.length() > 1e-3 { q.normalize() } else { Quat::IDENTITY };
            Affine3A::from_rotation_translation(q, Vec3::new(x, y, z) * 0.2)
        }),
        1 => Just(Affine3A::from_translation(Vec3::new(f32::NAN, 0.0, 0.0))),
        1 => Just(Affine3A { matrix3: Mat3A::ZERO, translation: Vec3A::ZERO }),
        1 => Just(Affine3A::from_translation(Vec3::new(0.0, 0.0, 1e30))),
    ]
}

fn config() -> impl Strategy<Value = IcpConfig> {
    (
        prop_oneof![Just(Metric::PointToPlane), Just(Metric::PointToPoint)],
        prop_oneof![
            Just(Kernel::None),
            Just(Kernel::Huber { delta: 0.01 }),
            Just(Kernel::Tukey { c: 0.02 }),
            Just(Kernel::Huber { delta: -1.0 })
        ],
        0u32..12,
        prop_oneof![Just(0.05f32), Just(f32::NAN), Just(0.0)],
        1usize..6,
    )
        .prop_map(
            |(metric, kernel, max_iterations, max_distance, coarse_stride)| IcpConfig {
                metric,
                kernel,
                max_iterations,
                max_distance,
                coarse_stride,
                min_correspondences: 6,
                ..IcpConfig::default()
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn align_never_panics(model_frame in frame(24, 18), target in frame(24, 18), guess in pose(), config in config()) {
        let cloud_config = CloudConfig { erosion_radius: 0, ..CloudConfig::default() };
        let (Ok(a), Ok(b)) = (
            OrganisedCloud::from_frame(&model_frame, &cloud_config, None),
            OrganisedCloud::from_frame(&target, &cloud_config, None),
        ) else {
            return Ok(()); // bad frames are the cloud's typed errors (tested in amb-surfel)
        };
        let model = SurfelModel::from_cloud(&a, Affine3A::IDENTITY).expect("model");
        match Aligner::new().align(&model, &b, guess, &config) {
            Ok(r) => {
                prop_assert!(r.iterations <= config.max_iterations);
                prop_assert!(r.camera_from_model.is_finite());
                if matches!(r.status, Status::Degenerate | Status::TooFewCorrespondences) {
                    prop_assert_eq!(r.camera_from_model, guess);
                }
                prop_assert!(r.rms_residual.is_finite() && r.rms_residual >= 0.0);
            }
            Err(IcpError::InvalidConfig { .. }) => prop_assert!(config.validate().is_err()),
            Err(IcpError::Surfel { .. }) => prop_assert!(!guess.is_finite() || guess.matrix3.determinant().abs() < 1e-6),
            Err(other) => prop_assert!(false, "unexpected error {other}"),
        }
    }

    #[test]
    fn the_tracker_never_panics(model_frame in frame(24, 18), frames in proptest::collection::vec(frame(24, 18), 1..4)) {
        let cloud_config = CloudConfig { erosion_radius: 0, ..CloudConfig::default() };
        let Ok(a) = OrganisedCloud::from_frame(&model_frame, &cloud_config, None) else {
            return Ok(());
        };
        let model = SurfelModel::from_cloud(&a, Affine3A::IDENTITY).expect("model");
        let config = TrackerConfig { cloud: cloud_config, min_inliers: 6, icp: IcpConfig { min_correspondences: 6, ..IcpConfig::default() }, ..TrackerConfig::default() };
        let mut tracker = Tracker::new(model, Affine3A::IDENTITY, None, config).expect("tracker");
        for f in &frames {
            let before = tracker.camera_from_model();
            match tracker.track(f) {
                Ok(amb_icp::TrackOutcome::Tracked(r)) => prop_assert_eq!(tracker.camera_from_model(), r.camera_from_model),
                Ok(amb_icp::TrackOutcome::TrackingLost { .. }) => prop_assert_eq!(tracker.camera_from_model(), before),
                Err(IcpError::Surfel { .. }) => prop_assert!(f.depth.as_slice().iter().any(|z| z.is_nan())),
                Err(other) => prop_assert!(false, "unexpected error {other}"),
            }
            prop_assert!(tracker.camera_from_model().is_finite());
        }
    }
}
