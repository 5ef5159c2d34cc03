//! Frame-to-frame tracking (6.4.2.3) of a two-face card whose hinge opens
//! while it slides, seen obliquely like the chest camera of 6.4.4; the
//! images are ray-cast here from the card's own geometry (not the box
//! model's), anti-aliased, with noise.

use amb_boxmodel::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
use amb_boxmodel::model::{BoxModel, BoxModelConfig};
use amb_boxmodel::track::{BoxState, BoxTracker, Motion, TrackerConfig};
use amb_hw::Intrinsics;
use glam::{DAffine3, DVec2, DVec3};
use image::{Rgb, RgbImage};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const HALF_X: f64 = 0.15;
const HALF_Y: f64 = 0.1;

/// The camera (OpenCV convention) looking at the world origin from above
/// and in front.
fn camera_from_world() -> DAffine3 {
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
fn render(world_from_card: DAffine3, phi: f64, noise: f64, seed: u64) -> RgbImage {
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

struct Card {
    model: BoxModel,
    /// +1 if the model's positive angle lifts the right face, else −1.
    sign: f64,
}

fn card() -> Card {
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

fn pose_error(a: &DAffine3, b: &DAffine3) -> (f64, f64) {
    let d = a.inverse() * *b;
    let angle = glam::DQuat::from_mat3(&d.matrix3).to_axis_angle().1.abs();
    (
        d.translation.length(),
        angle.min(std::f64::consts::TAU - angle),
    )
}

#[test]
fn a_sliding_card_whose_hinge_opens_is_tracked_within_1_5_mm_0_75_degrees_and_1_degree_of_hinge() {
    let card = card();
    let k = Intrinsics::kinect_v1();
    let config = FitnessConfig::default();
    let world_from_card = |t: usize| {
        DAffine3::from_translation(DVec3::new(0.003 * t as f64, 0.001 * t as f64, 0.0))
            * DAffine3::from_rotation_z((0.8 * t as f64).to_radians())
    };
    let phi = |t: usize| (4.0 * t as f64).to_radians();
    // The colour model from the first frame at the true state.
    let first = FrameFeatures::new(&render(world_from_card(0), 0.0, 5.0, 100), &config).unwrap();
    let truth_state = |t: usize| BoxState {
        camera_from_box: camera_from_world() * world_from_card(t),
        angles: vec![card.sign * phi(t)],
    };
    let colour = ColourModel::from_state(
        &first,
        &card.model,
        &k,
        &truth_state(0).camera_from_box,
        &[0.0],
        &config,
    )
    .unwrap();
    let fitness = Fitness::new(&card.model, colour, &config).unwrap();
    let mut tracker =
        BoxTracker::new(fitness, k, truth_state(0), TrackerConfig::default()).unwrap();
    for t in 1..=10 {
        let frame = FrameFeatures::new(&render(world_from_card(t), phi(t), 5.0, t as u64), &config)
            .unwrap();
        let step = tracker
            .track(&frame, &Motion::Free { hinges: vec![0] })
            .unwrap();
        let (dp, dr) = pose_error(&step.state.camera_from_box, &truth_state(t).camera_from_box);
        let dh = (step.state.angles[0] - card.sign * phi(t)).abs();
        assert!(!step.lost, "frame {t}: lost ({:?})", step.scores);
        assert!(
            dp < 0.0015 && dr < 0.75f64.to_radians() && dh < 1f64.to_radians(),
            "frame {t}: {:.2} mm, {:.2}°, hinge {:.2}° off ({:?})",
            dp * 1e3,
            dr.to_degrees(),
            dh.to_degrees(),
            step.scores
        );
    }
}

#[test]
fn the_planar_mode_follows_a_hinge_test_and_a_vanished_card_is_lost() {
    let card = card();
    let k = Intrinsics::kinect_v1();
    let config = FitnessConfig::default();
    let world_from_card = DAffine3::from_rotation_z(0.1);
    let state = |phi: f64| BoxState {
        camera_from_box: camera_from_world() * world_from_card,
        angles: vec![card.sign * phi],
    };
    let first = FrameFeatures::new(&render(world_from_card, 0.0, 5.0, 7), &config).unwrap();
    let colour = ColourModel::from_state(
        &first,
        &card.model,
        &k,
        &state(0.0).camera_from_box,
        &[0.0],
        &config,
    )
    .unwrap();
    let fitness = Fitness::new(&card.model, colour, &config).unwrap();
    let mut tracker = BoxTracker::new(fitness, k, state(0.0), TrackerConfig::default()).unwrap();
    for t in 1..=8 {
        let phi = (5.0 * t as f64).to_radians();
        let frame =
            FrameFeatures::new(&render(world_from_card, phi, 5.0, 50 + t), &config).unwrap();
        let step = tracker.track(&frame, &Motion::Planar { hinge: 0 }).unwrap();
        let dh = (step.state.angles[0] - card.sign * phi).abs();
        assert!(
            dh < 1f64.to_radians(),
            "frame {t}: hinge {:.2}° off",
            dh.to_degrees()
        );
    }
    // The card taken away: an empty table.
    let empty = RgbImage::from_pixel(k.width, k.height, Rgb([45, 85, 60]));
    let frame = FrameFeatures::new(&empty, &config).unwrap();
    let step = tracker.track(&frame, &Motion::Planar { hinge: 0 }).unwrap();
    assert!(step.lost, "{:?}", step.scores);
    // A hinge the model does not have.
    assert!(tracker.track(&frame, &Motion::Planar { hinge: 3 }).is_err());
}
