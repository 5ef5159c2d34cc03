//! The Kinect depth model on a fronto-parallel plane: statistics with noise
//! on, exactness with it off, quantisation steps.

mod common;

use amb_hw::{DepthCamera, is_valid_depth};
use amb_sim::{DepthNoise, Noise};

/// Valid depths of the central 400x300 pixels (away from any border effect).
fn central_depths(frame: &amb_hw::RgbdFrame) -> Vec<f64> {
    let mut out = Vec::new();
    for v in 90..390 {
        for u in 120..520 {
            if let Some(z) = frame.depth.get(u, v) {
                out.push(z as f64);
            }
        }
    }
    out
}

/// Sample mean and standard deviation.
fn mean_sd(z: &[f64]) -> (f64, f64) {
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (z.len() - 1) as f64;
    (mean, var.sqrt())
}

#[test]
fn noisy_plane_at_one_metre_has_kinect_statistics() {
    let mut sim = common::plane_sim("noisy-plane", 1.0, Noise::default());
    let frame = sim.grab().unwrap();
    let z = central_depths(&frame);
    assert!(z.len() > 110_000, "only {} valid pixels", z.len());
    let (mean, sd) = mean_sd(&z);
    assert!((mean - 1.0).abs() < 0.0005, "mean depth {mean} m");
    assert!(
        (sd - 0.0015).abs() < 0.0003,
        "standard deviation {} mm",
        sd * 1e3
    );
    // The noise is fresh every frame. With σ at 0.43 of a quantisation step
    // most pixels repeat their value, but about 40% move by a step.
    let next = sim.grab().unwrap();
    let changed = frame
        .depth
        .as_slice()
        .iter()
        .zip(next.depth.as_slice())
        .filter(|(a, b)| a != b)
        .count();
    let n = frame.depth.as_slice().len();
    assert!(
        changed > n / 4 && changed < 3 * n / 4,
        "{changed} of {n} pixels changed"
    );
}

#[test]
fn noise_grows_with_the_square_of_depth() {
    let mut sim = common::plane_sim("noisy-plane-2m", 2.0, Noise::default());
    let z = central_depths(&sim.grab().unwrap());
    let (mean, sd) = mean_sd(&z);
    assert!((mean - 2.0).abs() < 0.002, "mean depth {mean} m");
    assert!(
        (sd - 0.006).abs() < 0.0012,
        "standard deviation {} mm at 2 m",
        sd * 1e3
    );
}

#[test]
fn noise_off_gives_exact_depth() {
    let mut sim = common::plane_sim("exact-plane", 1.3, Noise::off());
    let frame = sim.grab().unwrap();
    let n = frame.depth.as_slice().len();
    assert_eq!(frame.depth.valid_count(), n, "every pixel sees the plane");
    for &z in frame.depth.as_slice() {
        assert!((z - 1.3).abs() < 1e-6, "depth {z}");
    }
}

#[test]
fn quantisation_alone_gives_exact_disparity_steps() {
    let noise = Noise {
        depth: DepthNoise {
            disparity_step_px: 0.125,
            ..DepthNoise::exact()
        },
        ..Noise::off()
    };
    let model = noise.depth.clone();
    // A plane at a depth between two steps lands on the nearest step.
    let mut sim = common::plane_sim("quantised-plane", 1.0, noise);
    let frame = sim.grab().unwrap();
    let expect = model.quantise(1.0);
    assert!((expect - 1.0).abs() < model.quantisation_step(1.0));
    for &z in frame
        .depth
        .as_slice()
        .iter()
        .filter(|z| is_valid_depth(**z))
    {
        assert!((z - expect).abs() < 1e-6, "depth {z}, expected {expect}");
        // Every value is f·b / (m / 8) for an integer m.
        let m = model.focal_baseline / z * 8.0;
        assert!((m - m.round()).abs() < 1e-3, "{m} is not an integer count");
    }
}

#[test]
fn quantised_values_on_a_slanted_surface_are_consecutive_steps() {
    // The default rig's table is seen obliquely: with only quantisation on,
    // distinct depths along a column differ by exactly one disparity step.
    let mut rig = amb_sim::Rig::default_rig();
    rig.noise = Noise {
        depth: DepthNoise {
            disparity_step_px: 0.125,
            ..DepthNoise::exact()
        },
        ..Noise::off()
    };
    let model = rig.noise.depth.clone();
    rig.scene.distractor = false;
    let mut sim = amb_sim::Sim::new(rig, std::path::Path::new(".")).unwrap();
    let frame = sim.grab().unwrap();
    let mut counts: Vec<i64> = (0..480)
        .filter_map(|v| frame.depth.get(40, v))
        .map(|z| (model.focal_baseline / z * 8.0).round() as i64)
        .collect();
    counts.sort();
    counts.dedup();
    assert!(
        counts.len() > 20,
        "too few distinct depths: {}",
        counts.len()
    );
    let consecutive = counts.windows(2).filter(|w| w[1] - w[0] == 1).count();
    assert!(consecutive * 10 >= (counts.len() - 1) * 8, "{counts:?}");
}

#[test]
fn out_of_range_surfaces_give_no_return() {
    let mut near = common::plane_sim("near-plane", 0.45, Noise::off());
    assert_eq!(near.grab().unwrap().depth.valid_count(), 0);
    let mut far = common::plane_sim("far-plane", 4.2, Noise::off());
    assert_eq!(far.grab().unwrap().depth.valid_count(), 0);
}
