//! `sim_render`: sweeps the default rig's arm while grabbing RGB-D frames,
//! writes the first depth frame (false colour) and colour frame as PNG,
//! measures the rig's ISO 9283 repeatability (thesis 3.3), and reports the
//! median render time per frame.
//!
//! ```text
//! cargo run --release --example sim_render -- --frames 90 --out out/sim_render --seed 0
//! ```
//! Options: `--rig FILE` for another rig.

use std::time::Instant;

use amb_examples::{Args, depth_to_rgb, median, progress, rig_from_args, write_metrics};
use amb_hw::{Actuators, DepthCamera, JointTarget};
use amb_sim::{Sim, measure_repeatability};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse(&[
        ("frames", "number of frames to render (default 90)"),
        ("out", "output folder (default out/sim_render)"),
        ("seed", "noise seed (default 0)"),
        ("rig", "rig TOML file (default: the built-in BERT-like rig)"),
    ]);
    let frames: usize = args.get("frames", 90);
    let seed: u64 = args.get("seed", 0);
    let out = args.path("out").unwrap_or_else(|| "out/sim_render".into());
    std::fs::create_dir_all(&out)?;

    let (rig, dir) = rig_from_args(&args, seed)?;
    let mut sim = Sim::new(rig.clone(), &dir)?;

    // Sweep: every arm joint (all but the first two, the neck on the default
    // rig) moves towards +10° at full speed while frames are grabbed.
    let joints = sim.joints().to_vec();
    let start = sim.read_positions()?.positions;
    let sweep: Vec<JointTarget> = joints
        .iter()
        .zip(&start)
        .skip(if joints.len() > 2 { 2 } else { 0 })
        .map(|(j, &p)| {
            let target = (p + 10f64.to_radians()).min(j.limits.upper - 1e-3);
            JointTarget::new(j.name.clone(), target, j.limits.max_speed)
        })
        .collect();
    sim.command(&sweep)?;

    let bar = progress(frames as u64, "rendering");
    let mut times_ms = Vec::with_capacity(frames);
    let mut valid = Vec::with_capacity(frames);
    for i in 0..frames {
        let t0 = Instant::now();
        let frame = sim.grab()?;
        times_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        valid.push(frame.depth.valid_count() as f64 / frame.intrinsics.pixel_count() as f64);
        if i == 0 {
            depth_to_rgb(&frame.depth, 0.5, 2.5).save(out.join("depth.png"))?;
            frame.colour.save(out.join("colour.png"))?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let faults_during_sweep = sim.faults().len();

    // ISO 9283 repeatability (eq. 3.1): N = 10 returns to the power-on pose
    // from a pose 10° away on every joint, on a fresh robot with the same noise.
    let mut rsim = Sim::new(rig, &dir)?;
    let pose = vec![0.0; joints.len()];
    let away: Vec<f64> = joints
        .iter()
        .zip(&start)
        .map(|(j, &p)| {
            if p + 0.17 < j.limits.upper {
                0.17
            } else {
                -0.17
            }
        })
        .collect();
    let speed = 5f64.to_radians();
    let rep = measure_repeatability(&mut rsim, &pose, &away, 10, speed)?;

    let metrics = serde_json::json!({
        "frames": frames,
        "seed": seed,
        "render_ms_per_frame": median(&times_ms),
        "render_ms_max": times_ms.iter().cloned().fold(0.0, f64::max),
        "valid_depth_fraction": median(&valid),
        "repeatability_mm": rep.r * 1e3,
        "repeatability_mean_mm": rep.mean_distance * 1e3,
        "faults": faults_during_sweep + rsim.faults().len(),
        "sim_s": sim.time(),
    });
    write_metrics(&out, &metrics)?;
    Ok(())
}
