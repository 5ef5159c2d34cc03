//! Criterion benchmarks of projective association and ICP on simulated
//! Kinect frames of the default rig's hand (`amb_sim::stage::HandStage`,
//! default noise): a model from one frame (~2.7k surfels) and a model fused
//! from a 180° turn of the hand at known poses (~20k surfels), each
//! tracked against a 640x480 frame after a 3° / 8 mm motion.
//!
//! ```text
//! cargo bench -p amb-icp --bench align
//! ```

use amb_icp::{Aligner, IcpConfig};
use amb_sim::DepthNoise;
use amb_sim::stage::HandStage;
use amb_surfel::{
    Associator, CloudConfig, FusionConfig, OrganisedCloud, OrientedBox, SurfelModel, fuse,
};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use glam::{Affine3A, Vec3};
use std::hint::black_box;

struct Scene {
    single: SurfelModel,
    fused: SurfelModel,
    frame: OrganisedCloud,
    cropped: OrganisedCloud,
    /// The frame with erosion radius 1, for the measurement setting.
    frame_eroded_1: OrganisedCloud,
    crop: OrientedBox,
    frame_b: amb_hw::RgbdFrame,
}

fn scene() -> Scene {
    let sim = amb_sim::Sim::default_rig().expect("rig");
    let mut stage = HandStage::from_sim(&sim, DepthNoise::default(), 0).expect("stage");
    let centre = Vec3::new(0.0, 0.0, 0.7);
    let pose_a = stage.pose_with_centre_at(centre);
    let crop = OrientedBox::new(
        pose_a * Affine3A::from_translation(stage.centre_in_hand()),
        Vec3::splat(0.15),
    )
    .expect("box");
    let config = CloudConfig::default();
    let frame_a = stage.render(pose_a, 0).expect("render");
    let cloud_a = OrganisedCloud::from_frame(&frame_a, &config, Some(&crop)).expect("cloud");
    let single = SurfelModel::from_cloud(&cloud_a, Affine3A::IDENTITY).expect("model");
    // Fused model: the hand turned about the camera's y axis through its
    // centre, -90°..90° in 5° steps, fused at the true poses (a benchmark
    // fixture; the examples build theirs by tracking).
    let mut fused = single.clone();
    for (k, deg) in (-90..=90).step_by(5).enumerate() {
        let turn = Affine3A::from_translation(centre)
            * Affine3A::from_rotation_y((deg as f32).to_radians())
            * Affine3A::from_translation(-centre);
        let frame = stage.render(turn * pose_a, k as u64 + 1).expect("render");
        let b = OrientedBox::new(turn * crop.camera_from_box(), crop.half_extents()).expect("box");
        let cloud = OrganisedCloud::from_frame(&frame, &config, Some(&b)).expect("cloud");
        fuse(&mut fused, &cloud, turn, &FusionConfig::default()).expect("fuse");
    }
    let motion = Affine3A::from_translation(centre + Vec3::new(2.0, -1.0, 1.0).normalize() * 0.008)
        * Affine3A::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), 3f32.to_radians())
        * Affine3A::from_translation(-centre);
    let frame_b = stage.render(motion * pose_a, 100).expect("render");
    let frame = OrganisedCloud::from_frame(&frame_b, &config, None).expect("cloud");
    let cropped = OrganisedCloud::from_frame(&frame_b, &config, Some(&crop)).expect("cloud");
    let eroded_1 = CloudConfig {
        erosion_radius: 1,
        ..config
    };
    let frame_eroded_1 = OrganisedCloud::from_frame(&frame_b, &eroded_1, None).expect("cloud");
    Scene {
        single,
        fused,
        frame,
        cropped,
        frame_eroded_1,
        crop,
        frame_b,
    }
}

fn benches(c: &mut Criterion) {
    let s = scene();
    eprintln!(
        "models: single {} surfels, fused {} surfels; frame {} points, cropped {}",
        s.single.len(),
        s.fused.len(),
        s.frame.valid_count(),
        s.cropped.valid_count()
    );
    let config = IcpConfig::default();
    let mut g = c.benchmark_group("align");
    for (name, model) in [("single", &s.single), ("fused", &s.fused)] {
        let mut aligner = Aligner::new();
        let mut run = |id: String, frame: &OrganisedCloud, config: &IcpConfig| {
            let r = aligner
                .align(model, frame, Affine3A::IDENTITY, config)
                .expect("align");
            eprintln!(
                "{id}: {:?} after {} iterations, {} inliers",
                r.status, r.iterations, r.inliers
            );
            g.bench_function(id, |b| {
                b.iter(|| {
                    aligner
                        .align(black_box(model), frame, Affine3A::IDENTITY, config)
                        .expect("align")
                })
            });
        };
        run(format!("{name}_full_frame"), &s.frame, &config);
        // With the photometric term (off by default).
        let colour = IcpConfig {
            photometric_weight: 1.0,
            ..config
        };
        run(format!("{name}_full_frame_photometric"), &s.frame, &colour);
        if name == "fused" {
            // The measurement setting of docs/BENCHMARKS.md: erosion 1 and
            // photometric weight 0.5.
            let precise = IcpConfig {
                photometric_weight: 0.5,
                ..config
            };
            run(
                format!("{name}_full_frame_precise"),
                &s.frame_eroded_1,
                &precise,
            );
            // The same when the model changed since the last call (as when
            // fusing every frame): the Aligner culls it anew.
            g.bench_function(format!("{name}_full_frame_precise_changed_model"), |b| {
                b.iter_batched(
                    || {
                        let mut changed = model.clone();
                        changed.transform(Affine3A::IDENTITY).expect("transform");
                        changed
                    },
                    |changed| {
                        aligner
                            .align(&changed, &s.frame_eroded_1, Affine3A::IDENTITY, &precise)
                            .expect("align")
                    },
                    BatchSize::LargeInput,
                )
            });
        }
        let mut associator = Associator::new();
        let mut matches = Vec::new();
        g.bench_function(format!("{name}_associate"), |b| {
            b.iter(|| {
                associator
                    .associate(black_box(model), &s.frame, Affine3A::IDENTITY, &mut matches)
                    .expect("associate")
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("cloud");
    let config = CloudConfig::default();
    let mut cloud = s.frame.clone();
    g.bench_function("full_frame", |b| {
        b.iter(|| {
            cloud
                .update(black_box(&s.frame_b), &config, None)
                .expect("cloud")
        })
    });
    // The cost of smoothing the colours (off by default):
    let smoothed = CloudConfig {
        colour_smoothing: 1,
        ..CloudConfig::default()
    };
    g.bench_function("full_frame_colour_smoothing_1", |b| {
        b.iter(|| {
            cloud
                .update(black_box(&s.frame_b), &smoothed, None)
                .expect("cloud")
        })
    });
    let mut cloud = s.cropped.clone();
    g.bench_function("cropped_0.3m_box", |b| {
        b.iter(|| {
            cloud
                .update(black_box(&s.frame_b), &config, Some(&s.crop))
                .expect("cloud")
        })
    });
    g.bench_function("cropped_0.3m_box_colour_smoothing_1", |b| {
        b.iter(|| {
            cloud
                .update(black_box(&s.frame_b), &smoothed, Some(&s.crop))
                .expect("cloud")
        })
    });
    g.finish();
}

criterion_group!(benches_group, benches);
criterion_main!(benches_group);
