//! The hand stage draws the hand as the Sim does: same texture, albedo and
//! light, so colours of a model built in the Sim hold on the stage.

mod common;

use amb_hw::DepthCamera;
use amb_sim::DepthNoise;
use amb_sim::stage::{HandStage, affine_f32};

#[test]
fn the_stage_draws_the_hand_as_the_sim_does() {
    let mut sim = common::quiet_default();
    let frame = sim.grab().unwrap();
    let truth = sim.ground_truth();
    let mut stage = HandStage::from_sim(&sim, DepthNoise::exact(), 0).unwrap();
    let on_stage = stage
        .render(affine_f32(&truth.camera_from_hand()), 0)
        .unwrap();
    let (w, h) = (frame.depth.width(), frame.depth.height());
    let mut diffs = Vec::new();
    for v in 0..h {
        for u in 0..w {
            let (Some(a), Some(b)) = (frame.depth.get(u, v), on_stage.depth.get(u, v)) else {
                continue;
            };
            // Hand pixels: the stage's wall is 1.2 m away.
            if b > 1.0 || (a - b).abs() > 1e-4 {
                continue;
            }
            let (p, q) = (
                frame.colour.get_pixel(u, v).0,
                on_stage.colour.get_pixel(u, v).0,
            );
            let d = (0..3).map(|c| p[c].abs_diff(q[c])).max().unwrap_or(0);
            diffs.push(d);
        }
    }
    assert!(
        diffs.len() > 1000,
        "hand pixels seen by both: {}",
        diffs.len()
    );
    diffs.sort_unstable();
    let q = |f: f64| diffs[((diffs.len() - 1) as f64 * f) as usize];
    // Texel lookups round, so a pose in f32 instead of f64 moves a few
    // pixels across a texel edge; everywhere else the colour is the same.
    assert!(
        q(0.5) == 0 && q(0.95) <= 2,
        "median {} 95% {} max {}",
        q(0.5),
        q(0.95),
        q(1.0)
    );
}
