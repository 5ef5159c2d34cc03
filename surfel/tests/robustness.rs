//! Arbitrary depth images never panic the pipeline: they give typed errors
//! or results that keep the documented invariants.

use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
use amb_surfel::{
    CloudConfig, FusionConfig, OrganisedCloud, SurfelError, SurfelModel, associate, fuse,
};
use glam::Affine3A;
use proptest::prelude::*;

fn depth_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => 0.3f32..3.0,
        1 => Just(0.0f32),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => -10.0f32..0.0,
        1 => Just(f32::MAX),
        1 => Just(f32::MIN_POSITIVE),
        1 => Just(1e-42f32),
        1 => any::<f32>(),
    ]
}

fn frame() -> impl Strategy<Value = RgbdFrame> {
    (0u32..9, 0u32..7).prop_flat_map(|(w, h)| {
        (
            proptest::collection::vec(depth_value(), (w * h) as usize),
            prop_oneof![Just(1.0f32), Just(1e-30f32), 0.5f32..2000.0],
            any::<bool>(),
        )
            .prop_map(move |(data, f, mismatch)| {
                let (cw, ch) = if mismatch && w > 0 {
                    (w - 1, h)
                } else {
                    (w, h)
                };
                RgbdFrame {
                    depth: DepthImage::from_vec(w, h, data).expect("size"),
                    colour: RgbImage::new(cw, ch),
                    intrinsics: Intrinsics {
                        width: w,
                        height: h,
                        fx: f,
                        fy: f,
                        cx: w as f32 / 2.0,
                        cy: h as f32 / 2.0,
                    },
                    timestamp: 0.0,
                    sequence: 0,
                }
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_depth_gives_errors_or_valid_clouds(f in frame(), r in 0u32..3, jump_inf in any::<bool>()) {
        let config = CloudConfig {
            erosion_radius: r,
            depth_jump: if jump_inf { f32::INFINITY } else { 0.02 },
            ..CloudConfig::default()
        };
        let has_nan = f.depth.as_slice().iter().any(|z| z.is_nan());
        match OrganisedCloud::from_frame(&f, &config, None) {
            Ok(cloud) => {
                prop_assert!(!has_nan);
                prop_assert!(cloud.valid_count() > 0);
                prop_assert_eq!(cloud.valid_indices().count(), cloud.valid_count());
                for i in cloud.valid_indices() {
                    let (p, n, rad) = (cloud.points()[i], cloud.normals()[i], cloud.radii()[i]);
                    prop_assert!(p.is_finite() && p.z > 0.0);
                    prop_assert!((n.length() - 1.0).abs() < 1e-4);
                    prop_assert!(n.dot(p) <= 0.0);
                    prop_assert!(rad.is_finite() && rad > 0.0);
                }
                let mut model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).unwrap();
                let assoc = associate(&model, &cloud, Affine3A::IDENTITY).unwrap();
                prop_assert!(assoc.matches.len() <= model.len());
                let m = model.len();
                let report = fuse(&mut model, &cloud, Affine3A::IDENTITY, &FusionConfig::default()).unwrap();
                prop_assert_eq!(model.len(), m + report.added);
                prop_assert!(model.positions().iter().all(|p| p.is_finite()));
            }
            Err(SurfelError::NanDepth { u, v }) => {
                prop_assert!(has_nan);
                prop_assert!(f.depth.as_slice()[(v * f.depth.width() + u) as usize].is_nan());
            }
            Err(SurfelError::EmptyFrame { .. }) => prop_assert_eq!(f.depth.as_slice().len(), 0),
            Err(SurfelError::SizeMismatch { .. }) => prop_assert!(f.colour.dimensions() != (f.depth.width(), f.depth.height())),
            Err(SurfelError::NoValidDepth { .. }) => {
                prop_assert!(!f.depth.as_slice().iter().any(|&z| amb_hw::is_valid_depth(z)));
            }
            Err(SurfelError::NoPointsLeft { .. }) | Err(SurfelError::InvalidIntrinsics { .. }) => {}
            Err(other) => prop_assert!(false, "unexpected error {other}"),
        }
    }
}
