//! Frame-to-frame tracking (6.4.2.3) of a two-face card whose hinge opens
//! while it slides, seen obliquely like the chest camera of 6.4.4; the
//! images are ray-cast here from the card's own geometry (not the box
//! model's), anti-aliased, with noise.

use amb_boxmodel::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
use amb_boxmodel::track::{BoxState, BoxTracker, Motion, TrackerConfig};
use amb_hw::Intrinsics;
use glam::{DAffine3, DVec3};
use image::{Rgb, RgbImage};

mod scene;
use scene::{camera_from_world, card, render};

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
        let frame = tracker
            .features(&render(world_from_card(t), phi(t), 5.0, t as u64))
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
