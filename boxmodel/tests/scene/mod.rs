//! A two-face printed card on a table, ray-cast from its own geometry (not
//! the box model's) for the tracking tests and benchmarks: anti-aliased (4
//! samples per pixel), with noise.

#![allow(dead_code)] // each user takes what it needs

use amb_boxmodel::model::{BoxModel, BoxModelConfig};
use amb_hw::Intrinsics;
use glam::{DAffine3, DVec2, DVec3};
use image::{Rgb, RgbImage};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

pub const HALF_X: f64 = 0.15;
pub const HALF_Y: f64 = 0.1;

/// The camera (OpenCV convention) looking at the world origin from above
/// and in front.
pub fn camera_from_world() -> DAffine3 {
    let eye = DVec3::new(0.02, -0.38, 0.52);
    let forward = (-eye).normalize();
    let right = forward.cross(DVec3::Z).normalize();
    let down = forward.cross(right);
    let rotation = glam::DMat3::from_cols(right, down, forward).transpose();
    DAffine3::from_mat3_translation(rotation, -(rotation * eye))
}

/// Renders the card at `world_from_card` (its left face, x ≤ 0, flat in
/// the card's z = 0 plane), the right face turned up by `phi` about the
/// card's y axis, on a table (world z = −1 mm).
pub fn render(world_from_card: DAffine3, phi: f64, noise: f64, seed: u64) -> RgbImage {
    let k = Intrinsics::kinect_v1();
    let world_from_camera = camera_from_world().inverse();
    let card_from_camera = world_from_card.inverse() * world_from_camera;
    // The right face's frame: turned by φ about the y axis (x = 0 line).
    let card_from_right = DAffine3::from_rotation_y(-phi);
    let right_from_camera = card_from_right.inverse() * card_from_camera;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    RgbImage::from_fn(k.width, k.height, |u, v| {
        let mut acc = [0.0f64; 3];
        for s in 0..4 {
            let px = DVec2::new(
                u as f64 + 0.25 + 0.5 * (s % 2) as f64,
                v as f64 + 0.25 + 0.5 * (s / 2) as f64,
            );
            let ray = DVec3::new(
                (px.x - k.cx as f64) / k.fx as f64,
                (px.y - k.cy as f64) / k.fy as f64,
                1.0,
            );
            // Hit of the ray with plane z = 0 of a frame (from camera).
            let hit = |frame_from_camera: &DAffine3| {
                let o = frame_from_camera.translation;
                let d = frame_from_camera.transform_vector3(ray);
                let t = -o.z / d.z;
                (t > 0.0).then(|| (t, o + t * d, d.z))
            };
            let mut best: Option<(f64, [f64; 3])> = None;
            let mut consider = |t: f64, c: [f64; 3]| {
                if best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, c));
                }
            };
            let print = |p: DVec3| {
                // Printed artwork: a stripe pattern that the histograms see.
                if ((p.x * 40.0).floor() as i64 + (p.y * 40.0).floor() as i64) % 5 == 0 {
                    [230.0, 200.0, 60.0]
                } else {
                    [200.0, 55.0, 45.0]
                }
            };
            if let Some((t, p, dz)) = hit(&card_from_camera)
                && (-HALF_X..=0.0).contains(&p.x)
                && p.y.abs() <= HALF_Y
            {
                consider(
                    t,
                    if dz < 0.0 {
                        print(p)
                    } else {
                        [170.0, 150.0, 110.0]
                    },
                );
            }
            if let Some((t, p, dz)) = hit(&right_from_camera)
                && (0.0..=HALF_X).contains(&p.x)
                && p.y.abs() <= HALF_Y
            {
                consider(
                    t,
                    if dz < 0.0 {
                        print(p)
                    } else {
                        [170.0, 150.0, 110.0]
                    },
                );
            }
            let table = DAffine3::from_translation(DVec3::new(0.0, 0.0, -0.001)).inverse()
                * world_from_camera;
            if let Some((t, _, _)) = hit(&table) {
                consider(t, [45.0, 85.0, 60.0]);
            }
            let c = best.map_or([0.0; 3], |b| b.1);
            for i in 0..3 {
                acc[i] += 0.25 * c[i];
            }
        }
        let mut out = [0u8; 3];
        for i in 0..3 {
            let n: f64 = (0..4).map(|_| rng.random_range(-1.0..1.0)).sum::<f64>() * noise * 0.866;
            out[i] = (acc[i] + n).clamp(0.0, 255.0) as u8;
        }
        Rgb(out)
    })
}

pub struct Card {
    pub model: BoxModel,
    /// +1 if the model's positive angle lifts the right face, else −1.
    pub sign: f64,
}

pub fn card() -> Card {
    let corners = [
        DVec2::new(-HALF_X, -HALF_Y),
        DVec2::new(HALF_X, -HALF_Y),
        DVec2::new(HALF_X, HALF_Y),
        DVec2::new(-HALF_X, HALF_Y),
    ];
    let config = BoxModelConfig {
        root_point: DVec2::new(-0.07, 0.0),
        ..BoxModelConfig::default()
    };
    let mut model = BoxModel::from_polygon(&corners, &config).unwrap();
    let a = model.nearest_edge_point(DVec2::new(0.0, -HALF_Y));
    let b = model.nearest_edge_point(DVec2::new(0.0, HALF_Y));
    model.add_hinge(a.min(b), a.max(b)).unwrap();
    let probe = model.nearest_edge_point(DVec2::new(HALF_X, 0.0));
    let lifted = model
        .posed_edge_points(&amb_screw::RigidTransform::IDENTITY, &[0.3])
        .unwrap()[probe]
        .position
        .z;
    Card {
        model,
        sign: lifted.signum(),
    }
}
