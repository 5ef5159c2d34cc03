//! Tracking a box at 640x480 (thesis 6.4.2.3): the per-image features
//! (Canny, Sobel, hue–saturation bins), one boxfit evaluation, and one
//! tracking step (DIRECT-L, compass search, edge refinement) in the free
//! mode (6 + 1 parameters) and the planar hinge-test mode (4), on one core.
//! A frame is tracked at `1 / (features + step)`. Canny alone is timed
//! beside imageproc's on the same image.
//!
//! ```text
//! cargo bench -p amb-boxmodel --bench track
//! ```

#[path = "../tests/scene/mod.rs"]
mod scene;

use amb_boxmodel::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
use amb_boxmodel::track::{BoxState, BoxTracker, Motion, TrackerConfig};
use amb_hw::Intrinsics;
use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DAffine3, DVec3};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let card = scene::card();
    let k = Intrinsics::kinect_v1();
    let config = FitnessConfig::default();
    let start = DAffine3::IDENTITY;
    let moved = DAffine3::from_translation(DVec3::new(0.003, 0.001, 0.0))
        * DAffine3::from_rotation_z(0.8f64.to_radians());
    let phi = 4f64.to_radians();
    let state = |w: DAffine3, a: f64| BoxState {
        camera_from_box: scene::camera_from_world() * w,
        angles: vec![card.sign * a],
    };
    let first = scene::render(start, 0.0, 5.0, 1);
    let next = scene::render(moved, phi, 5.0, 2);
    let f0 = FrameFeatures::new(&first, &config).unwrap();
    let colour = ColourModel::from_state(
        &f0,
        &card.model,
        &k,
        &state(start, 0.0).camera_from_box,
        &[0.0],
        &config,
    )
    .unwrap();
    let fitness = Fitness::new(&card.model, colour, &config).unwrap();
    let grey = image::GrayImage::from_fn(next.width(), next.height(), |u, v| {
        image::Luma([next.get_pixel(u, v).0[1]])
    });
    c.bench_function("canny_640x480_amb", |b| {
        b.iter(|| amb_boxmodel::edges::canny(black_box(&grey), 1.4, 15.0, 40.0))
    });
    c.bench_function("canny_colour_640x480_amb", |b| {
        b.iter(|| amb_boxmodel::edges::canny_colour(black_box(&next), 1.4, 15.0, 40.0))
    });
    c.bench_function("canny_640x480_imageproc", |b| {
        b.iter(|| imageproc::edges::canny(black_box(&grey), 15.0, 40.0))
    });
    c.bench_function("frame_features_640x480", |b| {
        b.iter(|| FrameFeatures::new(black_box(&next), &config).unwrap())
    });
    let f1 = FrameFeatures::new(&next, &config).unwrap();
    let truth = state(moved, phi);
    c.bench_function("boxfit_one_state", |b| {
        b.iter(|| {
            fitness
                .boxfit(&f1, &k, black_box(&truth.camera_from_box), &truth.angles)
                .unwrap()
        })
    });
    let mut tracker =
        BoxTracker::new(fitness, k, state(start, 0.0), TrackerConfig::default()).unwrap();
    c.bench_function("frame_features_tracker_roi", |b| {
        b.iter(|| tracker.features(black_box(&next)).unwrap())
    });
    c.bench_function("track_step_free_7_parameters", |b| {
        b.iter(|| {
            tracker.reset(state(start, 0.0)).unwrap();
            tracker
                .track(&f1, &Motion::Free { hinges: vec![0] })
                .unwrap()
        })
    });
    c.bench_function("track_step_planar_4_parameters", |b| {
        b.iter(|| {
            tracker.reset(state(start, 0.0)).unwrap();
            tracker.track(&f1, &Motion::Planar { hinge: 0 }).unwrap()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
