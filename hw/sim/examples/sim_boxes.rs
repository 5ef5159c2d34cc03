//! `sim_boxes`: the cardboard world of thesis Chapter 6. For Box A and
//! Box B (or a `--box FILE` JSON spec) it writes the top and front camera
//! images at rest; for the presets it also slides the box with the suction
//! arm so that a true hinge lies on the ideal hinge, plays the test motion
//! (front image mid-test), and for Box B writes the effort profile with the
//! hinge present and absent (thesis Fig. 6.7: 50-sample moving average,
//! abort 4 N above the hinge-present profile). Reports the median render
//! time per frame.
//!
//! ```text
//! cargo run --release -p amb-sim --example sim_boxes -- --out out/sim_boxes --seed 0
//! ```

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use amb_hw::{Actuators, DepthCamera, JointTarget};
use amb_sim::cardboard::{BoxSpec, CardboardConfig, CardboardSim};
use glam::{DAffine3, DQuat, DVec2, DVec3};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == &format!("--{name}"))
        .and_then(|i| args.get(i + 1).cloned())
}

fn settle(sim: &CardboardSim, targets: &[(&str, f64)]) -> Res<()> {
    let mut arm = sim.suction_arm();
    let t: Vec<JointTarget> = targets
        .iter()
        .map(|&(j, p)| JointTarget::new(j, p, 1.0))
        .collect();
    arm.command(&t)?;
    while !arm.is_settled()? {
        sim.step();
    }
    Ok(())
}

/// Grips the box at card point `grip` and slides it to card pose
/// `target` = (x, y, yaw), then leaves the cup holding it.
fn align(sim: &CardboardSim, grip: DVec2, target: [f64; 3]) -> Res<()> {
    let start = sim.ground_truth().world_from_card(); // the robot measured this from above
    let at = start.transform_point3(grip.extend(0.0));
    settle(
        sim,
        &[
            ("suction_x", at.x),
            ("suction_y", at.y),
            ("suction_yaw", 0.0),
        ],
    )?;
    settle(sim, &[("suction_lift", 0.0)])?;
    settle(sim, &[("suction_vacuum", 1.0)])?;
    let start_yaw = start.matrix3.x_axis.y.atan2(start.matrix3.x_axis.x);
    let goal = DAffine3::from_rotation_translation(
        DQuat::from_rotation_z(target[2]),
        DVec3::new(target[0], target[1], 0.0),
    )
    .transform_point3(grip.extend(0.0));
    settle(
        sim,
        &[
            ("suction_x", goal.x),
            ("suction_y", goal.y),
            ("suction_yaw", target[2] - start_yaw),
        ],
    )
}

/// Plays the test motion to `phase` and back, aborting 4 N above
/// `baseline` (50-sample moving averages); returns per-sample
/// (time, phase, |F|, moving average) and the abort phase.
fn hinge_test(
    sim: &CardboardSim,
    baseline: Option<&[f64]>,
    front_png: Option<PathBuf>,
) -> Res<(Vec<[f64; 4]>, Option<f64>)> {
    let mut arm = sim.test_arm();
    arm.effort_samples();
    arm.command(&[JointTarget::new("test_phase", 0.9, 0.2)])?;
    let mut cam = sim.front_camera();
    let (mut rows, mut mags) = (Vec::new(), Vec::<f64>::new());
    let mut abort = None;
    let mut going_up = true;
    let mut saved = false;
    loop {
        let frame = cam.grab()?;
        let phase = arm.read_positions()?.positions[0];
        if !saved && phase > 0.6 {
            if let Some(p) = &front_png {
                frame.colour.save(p)?;
            }
            saved = true;
        }
        for w in arm.effort_samples() {
            mags.push(w.force.length());
            let n = mags.len();
            let ma = mags[n.saturating_sub(50)..].iter().sum::<f64>() / (n.min(50) as f64);
            rows.push([w.timestamp, phase, w.force.length(), ma]);
            if let Some(b) = baseline
                && going_up
                && abort.is_none()
                && n >= 50
                && n <= b.len()
            {
                let base = b[n - 50..n].iter().sum::<f64>() / 50.0;
                if ma > base + 4.0 {
                    abort = Some(phase);
                }
            }
        }
        if going_up && (abort.is_some() || arm.is_settled()?) {
            going_up = false;
            arm.command(&[JointTarget::new("test_phase", 0.0, 0.2)])?;
        } else if !going_up && arm.is_settled()? {
            break;
        }
    }
    Ok((rows, abort))
}

fn main() -> Res<()> {
    let out = PathBuf::from(arg("out").unwrap_or_else(|| "out/sim_boxes".into()));
    let seed: u64 = arg("seed").map_or(Ok(0), |s| s.parse())?;
    std::fs::create_dir_all(&out)?;
    let mut config = CardboardConfig::default();
    config.noise.seed = seed;
    let mut metrics = String::from("{");
    let boxes: Vec<(String, BoxSpec)> = match arg("box") {
        Some(f) => vec![("custom".into(), BoxSpec::from_json_file(f.as_ref())?)],
        None => vec![
            ("box_a".into(), BoxSpec::box_a()),
            ("box_b".into(), BoxSpec::box_b()),
        ],
    };
    let mut faults = 0;
    for (name, spec) in &boxes {
        let sim = CardboardSim::new(spec.clone(), config.clone())?;
        std::fs::write(out.join(format!("{name}.json")), spec.to_json()?)?;
        let (mut top, mut front) = (sim.top_camera(), sim.front_camera());
        top.grab()?
            .colour
            .save(out.join(format!("{name}_top.png")))?;
        front
            .grab()?
            .colour
            .save(out.join(format!("{name}_front.png")))?;
        let mut times = [Vec::new(), Vec::new()];
        for _ in 0..30 {
            for (i, cam) in [&mut top, &mut front].into_iter().enumerate() {
                let t0 = Instant::now();
                cam.grab()?;
                times[i].push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        for (i, label) in ["top", "front"].iter().enumerate() {
            times[i].sort_by(f64::total_cmp);
            let _ = write!(
                metrics,
                "\"{name}_{label}_render_ms\": {:.2}, ",
                times[i][15]
            );
        }
        // Align a true hinge with the ideal one (along world +x at y = -0.05,
        // lifted side towards -y): card +x turned to world -y.
        let turn = -std::f64::consts::FRAC_PI_2;
        let plan = match name.as_str() {
            // Box A: the front | side hinge (card x = -0.015), cup on the front.
            "box_a" => Some((DVec2::new(-0.08, 0.0), [0.75, -0.065, turn])),
            // Box B: the +x arm's hinge (card x = 0.06), cup on the centre.
            "box_b" => Some((DVec2::ZERO, [0.75, 0.01, turn])),
            _ => None,
        };
        if let Some((grip, target)) = plan {
            align(&sim, grip, target)?;
            top.grab()?
                .colour
                .save(out.join(format!("{name}_top_aligned.png")))?;
            let (present, _) =
                hinge_test(&sim, None, Some(out.join(format!("{name}_front_test.png"))))?;
            if name == "box_b" {
                // Hinge absent: the solid -y arm over the ideal line.
                settle(&sim, &[("suction_vacuum", 0.0)])?;
                settle(&sim, &[("suction_lift", 0.1)])?;
                align(&sim, DVec2::new(0.0, 0.02), [0.75, 0.0, 0.0])?;
                let base: Vec<f64> = present.iter().map(|r| r[2]).collect();
                let (absent, abort) = hinge_test(&sim, Some(&base), None)?;
                let mut csv =
                    String::from("t_s,phase_rad,present_n,present_ma50_n,absent_n,absent_ma50_n\n");
                let t0 = (present[0][0], absent[0][0]);
                for i in 0..present.len().max(absent.len()) {
                    let p = present.get(i).copied().unwrap_or([f64::NAN; 4]);
                    let a = absent.get(i).copied().unwrap_or([f64::NAN; 4]);
                    let _ = writeln!(
                        csv,
                        "{:.2},{:.4},{:.3},{:.3},{:.3},{:.3}",
                        (i as f64) * 0.01,
                        if p[1].is_nan() { a[1] } else { p[1] },
                        p[2],
                        p[3],
                        a[2],
                        a[3]
                    );
                }
                let _ = t0;
                std::fs::write(out.join("box_b_effort.csv"), csv)?;
                let _ = write!(
                    metrics,
                    "\"box_b_abort_phase_deg\": {}, ",
                    abort.map_or("null".into(), |p| format!("{:.2}", p.to_degrees()))
                );
            }
        }
        faults += sim.faults().len();
        for f in sim.faults() {
            eprintln!("{name}: fault {f:?}");
        }
    }
    let _ = write!(metrics, "\"faults\": {faults}}}");
    std::fs::write(out.join("metrics.json"), &metrics)?;
    println!("{metrics}");
    Ok(())
}
