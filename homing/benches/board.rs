//! Speed of marker board detection (5.1.2) on a 640x480 frame of the
//! simulated BERT with its board in view (all 12 tags), default noise.
//!
//! `cargo bench -p amb-homing --bench board`
//!
//! - `board/detect_edges`: a reused [`BoardDetector`] with the default
//!   edge refinement (greyscale conversion, AprilTag, corner and edge fits).
//! - `board/detect_corners`: the same fitting AprilTag's corners only.
//! - `board/detect_board_one_shot`: [`detect_board`], which also builds the
//!   AprilTag detector (its tag36h11 decoding table) every call.
//! - `board/no_board`: a reused detector on a frame without the board.

use amb_homing::board::{BoardConfig, BoardDetector, BoardLayout, Refinement, detect_board};
use amb_hw::{Actuators, DepthCamera, JointTarget};
use amb_sim::{MarkerBoard, Rig, Sim};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

/// A colour frame with the neck at encoder pan, tilt (degrees).
fn frame(pan_deg: f64, tilt_deg: f64) -> amb_hw::image::RgbImage {
    let mut rig = Rig::default_rig();
    rig.scene.marker_board = Some(MarkerBoard::bert());
    let mut sim = Sim::new(rig, Path::new(".")).expect("built-in rig");
    sim.command(&[
        JointTarget::new("neck_pan", pan_deg.to_radians(), 1.0),
        JointTarget::new("neck_tilt", tilt_deg.to_radians(), 1.0),
    ])
    .expect("neck command");
    while !sim.is_settled().expect("settled") {
        sim.step();
    }
    sim.grab().expect("frame").colour
}

fn bench(c: &mut Criterion) {
    let layout = BoardLayout::bert();
    let with_board = frame(0.0, -20.0);
    let without = frame(60.0, -20.0);
    let mut group = c.benchmark_group("board");
    for (name, refinement) in [
        ("detect_edges", Refinement::Edges),
        ("detect_corners", Refinement::Corners),
    ] {
        let config = BoardConfig {
            refinement,
            ..BoardConfig::default()
        };
        let mut detector = BoardDetector::new(&layout, &config).expect("detector");
        assert!(detector.detect(&with_board).expect("detect").is_some());
        group.bench_function(name, |b| {
            b.iter(|| detector.detect(black_box(&with_board)).expect("detect"))
        });
    }
    let config = BoardConfig::default();
    group.bench_function("detect_board_one_shot", |b| {
        b.iter(|| detect_board(black_box(&with_board), &layout, &config).expect("detect"))
    });
    let mut detector = BoardDetector::new(&layout, &config).expect("detector");
    assert!(detector.detect(&without).expect("detect").is_none());
    group.bench_function("no_board", |b| {
        b.iter(|| detector.detect(black_box(&without)).expect("detect"))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
