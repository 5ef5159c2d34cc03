//! Fusing one 640x480 frame into a ~20k-surfel model (thesis 4.2.3.2 and
//! the confidence rules), the budget being 3 ms per merge.
//!
//! The scene is three spheres 0.7–0.75 m from a Kinect-like camera (about
//! the image area of a hand), rendered without noise; the model is the
//! first frame, and the fused frame is the scene turned by 1° and shifted
//! by 2 mm, fused at its true pose. Each iteration fuses into a fresh
//! clone of the model (cloning is not timed).
//!
//! Run with `cargo bench -p amb-surfel --bench fusion`.

use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::Rgb, image::RgbImage};
use amb_surfel::{CloudConfig, FusionConfig, OrganisedCloud, SurfelModel, associate, fuse};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use glam::{Affine3A, Vec2, Vec3};
use std::hint::black_box;

/// Spheres (centre, radius), metres, model frame = first camera frame.
const SPHERES: [(Vec3, f32); 3] = [
    (Vec3::new(0.0, 0.0, 0.7), 0.085),
    (Vec3::new(0.14, 0.07, 0.75), 0.055),
    (Vec3::new(-0.14, 0.07, 0.75), 0.055),
];

fn kinect() -> Intrinsics {
    Intrinsics {
        width: 640,
        height: 480,
        fx: 525.0,
        fy: 525.0,
        cx: 319.5,
        cy: 239.5,
    }
}

/// Ray-cast depth of the spheres placed in the camera by `camera_from_model`.
fn render(k: Intrinsics, camera_from_model: Affine3A) -> OrganisedCloud {
    let spheres = SPHERES.map(|(c, r)| (camera_from_model.transform_point3(c), r));
    let mut depth = Vec::with_capacity(k.pixel_count());
    for v in 0..k.height {
        for u in 0..k.width {
            let ray = k.unproject(Vec2::new(u as f32, v as f32), 1.0);
            let mut z = f32::INFINITY;
            for (c, r) in spheres {
                let (a, b, cc) = (
                    ray.length_squared(),
                    -2.0 * ray.dot(c),
                    c.length_squared() - r * r,
                );
                let disc = b * b - 4.0 * a * cc;
                if disc >= 0.0 {
                    let t = (-b - disc.sqrt()) / (2.0 * a);
                    if t > 0.0 {
                        z = z.min(t);
                    }
                }
            }
            depth.push(if z.is_finite() { z } else { 0.0 });
        }
    }
    let frame = RgbdFrame {
        depth: DepthImage::from_vec(k.width, k.height, depth).expect("size"),
        colour: RgbImage::from_fn(k.width, k.height, |u, v| Rgb([u as u8, v as u8, 128])),
        intrinsics: k,
        timestamp: 0.0,
        sequence: 0,
    };
    OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None).expect("cloud")
}

fn bench_fusion(c: &mut Criterion) {
    let k = kinect();
    let first = render(k, Affine3A::IDENTITY);
    let thesis_model = SurfelModel::from_cloud(&first, Affine3A::IDENTITY).expect("model");
    let mut confidence_model = SurfelModel::new();
    fuse(
        &mut confidence_model,
        &first,
        Affine3A::IDENTITY,
        &FusionConfig::confidence(),
    )
    .expect("fuse");
    // The scene turned by 1° about a tilted axis through the big sphere
    // and shifted by 2 mm.
    let centre = SPHERES[0].0;
    let camera_from_model = Affine3A::from_translation(centre + Vec3::new(0.002, -0.001, 0.001))
        * Affine3A::from_axis_angle(Vec3::new(0.3, 1.0, 0.1).normalize(), 1f32.to_radians())
        * Affine3A::from_translation(-centre);
    let moved = render(k, camera_from_model);
    eprintln!(
        "fusion bench: model {} surfels, fused frame {} valid points",
        thesis_model.len(),
        moved.valid_count()
    );

    for (name, model, config) in [
        ("thesis", &thesis_model, FusionConfig::thesis()),
        ("confidence", &confidence_model, FusionConfig::confidence()),
    ] {
        let report = fuse(&mut model.clone(), &moved, camera_from_model, &config).expect("fuse");
        eprintln!("fusion bench: {name}: {report:?}");
    }

    let mut group = c.benchmark_group("fuse");
    group.bench_function("associate_20k", |b| {
        b.iter(|| {
            associate(
                black_box(&thesis_model),
                black_box(&moved),
                camera_from_model,
            )
        })
    });
    for (name, model, config) in [
        ("thesis_20k", &thesis_model, FusionConfig::thesis()),
        (
            "confidence_20k",
            &confidence_model,
            FusionConfig::confidence(),
        ),
    ] {
        group.bench_function(name, |b| {
            b.iter_batched(
                || model.clone(),
                |mut m| {
                    let report = fuse(&mut m, black_box(&moved), camera_from_model, &config);
                    (m, report)
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench_fusion);
criterion_main!(benches);
