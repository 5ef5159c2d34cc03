//! `homing`: the robot homes its joints at power-on by vision alone
//! (thesis Chapter 5 end to end).
//!
//! ```text
//! cargo run --release --example homing -- --trials 100 --seed 0 --out out/homing
//! ```
//!
//! Builds the kinematic model with `bootstrap` on a homed robot (Chapter 4;
//! all noise on), optimises the exploratory pose set (Table 5.1), then
//! powers the robot on `--trials` times with random offsets within ±α
//! (20° neck, 25° shoulder and elbow, 30° wrist, as on BERT) and homes it
//! through amb-homing on a [`Guarded`] robot. Ground truth (the
//! simulator's power-on offsets) is read only to score.

use std::time::Instant;

use amb_examples::timed::{DeviceClock, Timed};
use amb_examples::{Args, progress, rig_from_args, write_metrics};
use amb_homing::home::{ArmHomingConfig, home_arm, robot_indices};
use amb_homing::neck::{NeckConfig, home_neck, record_reference};
use amb_homing::poseset::{PoseSetConfig, optimise_pose_set};
use amb_homing::support::{Clearance, PlaneConfig, fit_support_plane};
use amb_homing::{ExploratorySpace, Guarded};
use amb_hw::{Actuators, DepthCamera, JointInfo};
use amb_kinid::robot::{command_all, settle};
use amb_sim::Sim;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Power-on uncertainty α of a joint (rad), by name as on BERT.
fn alpha_of(name: &str) -> f64 {
    let deg = if name.starts_with("neck") {
        20.0
    } else if name.contains("wrist") {
        30.0
    } else {
        25.0
    };
    f64::to_radians(deg)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse(&[
        ("out", "output folder (default out/homing)"),
        ("seed", "noise and offset seed (default 0)"),
        ("rig", "rig TOML file (default: the built-in BERT rig)"),
        (
            "model",
            "folder with model.json and hand_reference.{ply,json} (from bootstrap or an earlier homing run; default: bootstrap now)",
        ),
        ("trials", "power-on trials (default 100)"),
        (
            "first-trial",
            "index of the first trial (default 0): replays trial N of a longer run",
        ),
        (
            "study-offsets",
            "random offsets per point of the Figs. 5.4/5.5 study (default 100; 0 skips it)",
        ),
    ]);
    let study_offsets: usize = args.get("study-offsets", 100);
    let seed: u64 = args.get("seed", 0);
    let trials: usize = args.get("trials", 100);
    let first_trial: usize = args.get("first-trial", 0);
    let out = args.path("out").unwrap_or_else(|| "out/homing".into());
    std::fs::create_dir_all(&out)?;
    let (mut rig, dir) = rig_from_args(&args, seed)?;
    // The marker board of 5.1.2 on BERT's table (a rig file may place its
    // own under [scene.marker_board]).
    if rig.scene.marker_board.is_none() && rig.name == "bert" {
        rig.scene.marker_board = Some(amb_sim::MarkerBoard::bert());
    }
    let neck_config = NeckConfig::default();

    // Chapter 4 on the homed robot.
    let mut sim = Sim::new(rig.clone(), &dir)?;
    // The model and hand reference: loaded from an earlier run (`--model
    // DIR` holding `model.json` and the hand reference), or built now by
    // Chapter 4 on the homed robot and saved under --out for the next run.
    let (model, hand) = amb_examples::model_from_args_or_bootstrap(&args, &mut sim, &out)?;
    // 5.1.2: where the board appears with the neck at pan 0°, tilt −20°
    // (recorded once, on the homed robot).
    let reference = record_reference(&mut sim, [0.0, -20f64.to_radians()], &neck_config)?;
    eprintln!("board reference {:?}", reference);
    // Beyond the thesis: the table top, seen with the neck tilted down (true
    // +20°), in the zero-reference camera frame; poses keep the hand centre
    // 15 cm above it.
    let clearance = {
        let mut q = sim.read_positions()?.positions;
        let tilt = sim.joint_index("neck_tilt")?;
        let pan = sim.joint_index("neck_pan")?;
        q[pan] = 0.0;
        q[tilt] = 20f64.to_radians();
        command_all(&mut sim, &q, 1.0)?;
        let frame = settle(&mut sim, 600, "table")?;
        let plane = fit_support_plane(&frame, &PlaneConfig::default())?;
        let now = sim.read_positions()?.positions;
        let readings: Vec<f64> = model
            .joints
            .iter()
            .map(|j| sim.joint_index(&j.name).map(|r| now[r]))
            .collect::<Result<_, _>>()?;
        let plane = plane.to_zero_reference(&model, &readings)?;
        eprintln!("table plane {plane:?}");
        Clearance { plane, min_m: 0.15 }
    };
    let joints: Vec<JointInfo> = sim.joints().to_vec();
    let alpha_robot: Vec<f64> = joints.iter().map(|j| alpha_of(&j.name)).collect();
    let space = ExploratorySpace::new(&joints, &alpha_robot)?;
    let index = robot_indices(&sim, &model)?;

    // Table 5.1: the pose set, with the neck homed first (its α is 0 here).
    // Poses stay within the safe box around the zero reference (see
    // ArmHomingConfig::safe_box_rad) for the arm; the neck may look anywhere
    // in its exploratory range.
    let safe = ArmHomingConfig::default().safe_box_rad;
    let bounds: Vec<(f64, f64)> = index
        .iter()
        .zip(&model.joints)
        .map(|(&r, j)| {
            let (lo, hi) = space.range(r);
            if j.name.starts_with("neck") {
                (lo, hi)
            } else {
                (lo.max(j.zero - safe), hi.min(j.zero + safe))
            }
        })
        .collect();
    let alpha_model: Vec<f64> = model.joints.iter().map(|j| alpha_of(&j.name)).collect();
    let sampling: Vec<f64> = model
        .joints
        .iter()
        .map(|j| {
            if j.name.starts_with("neck") {
                0.0
            } else {
                alpha_of(&j.name)
            }
        })
        .collect();
    let t = Instant::now();
    let set = optimise_pose_set(
        &model,
        sim.intrinsics(),
        &bounds,
        &sampling,
        &PoseSetConfig {
            max_poses: 3,
            clearance: Some(clearance),
            ..PoseSetConfig::default()
        },
    )?;
    let safe_set_s = t.elapsed().as_secs_f64();
    eprintln!(
        "safe pose set {:?} in {safe_set_s:.1} s",
        set.visible_fraction
    );
    // Table 5.1 as the thesis defines it: the hand centre 30 px inside the
    // image, nothing else (no facing test, no table clearance), 1 to 5 poses.
    let t = Instant::now();
    let thesis_set = optimise_pose_set(
        &model,
        sim.intrinsics(),
        &bounds,
        &sampling,
        &PoseSetConfig {
            max_poses: 5,
            max_view_angle_rad: None,
            target_fraction: 1.0,
            ..PoseSetConfig::default()
        },
    )?;
    let pose_set_s = t.elapsed().as_secs_f64();
    eprintln!(
        "Table 5.1 pose sets {:?} in {pose_set_s:.1} s",
        thesis_set.visible_fraction
    );

    // Figs. 5.4 and 5.5: the simulation study of 5.2.
    let ks = [1usize, 2, 3, 4, 5, 6, 8, 10];
    let levels = [
        (0.0005, 0.1f64.to_radians()),
        (0.001, 0.25f64.to_radians()),
        (0.002, 0.5f64.to_radians()),
    ];
    let mut study_json = serde_json::Map::new();
    if study_offsets > 0 {
        let t = Instant::now();
        for (neck_first, file, title) in [
            (
                false,
                "fig5_4_whole_chain.png",
                "Fig. 5.4: homing the whole chain from the hand",
            ),
            (true, "fig5_5_neck_first.png", "Fig. 5.5: neck homed first"),
        ] {
            let mut lines = Vec::new();
            for &noise in &levels {
                lines.push(study(
                    &model,
                    &set.poses[0],
                    &alpha_model,
                    &ks,
                    noise,
                    neck_first,
                    study_offsets,
                    seed,
                )?);
            }
            plot_study(&out.join(file), title, &ks, &lines)?;
            study_json.insert(
                if neck_first { "neck_first" } else { "whole_chain" }.into(),
                serde_json::json!(lines.iter().map(|l| serde_json::json!({
                    "noise": l.label, "within_1deg_pct_by_k": l.within_1deg, "confident_wrong": l.confident_wrong
                })).collect::<Vec<_>>()),
            );
        }
        eprintln!("study in {:.1} s", t.elapsed().as_secs_f64());
    }

    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x5eed);
    let bar = progress(trials as u64, "homing");
    let mut errors_deg = Vec::new();
    let mut compute = Vec::new();
    let mut sim_time = Vec::new();
    let mut failures = Vec::new();
    let (mut limit_faults, mut collisions, mut refused) = (0, 0, 0);
    for trial in 0..first_trial + trials {
        let mut r = rig.clone();
        r.noise.seed = seed * 1000 + trial as u64 + 1;
        // Within ±α, and where the joint can physically be.
        let truth: Vec<f64> = joints
            .iter()
            .map(|j| {
                let a = alpha_of(&j.name);
                rng.random_range((-a).max(j.limits.lower)..=a.min(j.limits.upper))
            })
            .collect();
        if trial < first_trial {
            continue; // its offsets were drawn: the next trials match a longer run
        }
        for (rj, o) in r.joints.iter_mut().zip(&truth) {
            rj.power_on_deg = o.to_degrees();
        }
        let sim = Sim::new(r, &dir)?;
        let clock = sim.clone();
        // Device calls render frames and step physics: the robot's time,
        // not the homing's.
        let device_clock = DeviceClock::default();
        let timed = Timed::new(sim, &device_clock);
        let mut robot = Guarded::new(timed, space.clone())?;
        let wall = Instant::now();
        let result = home_neck(&mut robot, &reference, &neck_config).and_then(|neck| {
            // The neck's offsets are known from here on (5.1.2).
            let known: Vec<Option<f64>> = model
                .joints
                .iter()
                .map(|j| {
                    neck_config
                        .joints
                        .iter()
                        .position(|n| *n == j.name)
                        .map(|i| neck.offsets[i])
                })
                .collect();
            let arm = ArmHomingConfig {
                seed: trial as u64,
                clearance: Some(clearance),
                ..ArmHomingConfig::default()
            };
            home_arm(
                &mut robot,
                &model,
                &hand,
                &set.poses,
                &known,
                &alpha_model,
                &arm,
            )
            .map(|arm| (neck, arm))
        });
        let device = device_clock.seconds();
        refused += robot.refused();
        compute.push(wall.elapsed().as_secs_f64() - device);
        sim_time.push(clock.time());
        let trial_faults = clock.faults();
        if let Some(f) = trial_faults.first() {
            eprintln!(
                "trial {trial}: {} faults, first {:?}",
                trial_faults.len(),
                f
            );
        }
        for f in trial_faults {
            match f.kind {
                amb_sim::FaultKind::JointLimit { .. } => limit_faults += 1,
                _ => collisions += 1,
            }
        }
        match result {
            Ok((neck, h)) => {
                eprintln!(
                    "trial {trial}: neck after {} search poses, {} steps, {:.2} px",
                    neck.search_poses, neck.steps, neck.final_error_px
                );
                let err = h
                    .offsets
                    .iter()
                    .zip(&truth)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
                    .to_degrees();
                eprintln!(
                    "trial {trial}: max err {err:.3}° poses {} failed moves {} dropped {} K {} std {:?}",
                    h.poses_tried,
                    h.failed_moves,
                    h.dropped,
                    h.measurements.len(),
                    h.calibration
                        .std
                        .iter()
                        .map(|s| (s.to_degrees() * 1000.0).round() / 1000.0)
                        .collect::<Vec<_>>()
                );
                for (k, m) in h.measurements.iter().enumerate() {
                    let mut q = m.readings.clone();
                    for (qm, j) in q.iter_mut().zip(&model.joints) {
                        *qm += truth[joints.iter().position(|x| x.name == j.name).unwrap()];
                    }
                    let p = model.forward(&q)?;
                    let dp = (p.translation - m.camera_from_hand.translation).length() * 1000.0;
                    let dr = glam::DQuat::from_mat3(
                        &(p.matrix3 * m.camera_from_hand.matrix3.transpose()),
                    )
                    .to_axis_angle()
                    .1
                    .to_degrees();
                    eprintln!(
                        "  measurement {k}: {dp:.2} mm {dr:.3}° off the model at the true angles"
                    );
                }
                errors_deg.push(err);
            }
            Err(e) => {
                eprintln!("trial {trial}: {e}");
                failures.push(e.to_string());
            }
        }
        bar.inc(1);
    }
    bar.finish();
    let pct = |limit: f64| {
        100.0 * errors_deg.iter().filter(|&&e| e <= limit).count() as f64 / trials.max(1) as f64
    };
    let metrics = serde_json::json!({
        "visible_pct_by_pose_count": thesis_set.visible_fraction.iter().map(|f| 100.0 * f).collect::<Vec<_>>(),
        "safe_visible_pct_by_pose_count": set.visible_fraction.iter().map(|f| 100.0 * f).collect::<Vec<_>>(),
        "safe_pose_set_opt_s": safe_set_s,
        "pose_set_opt_s": pose_set_s,
        "within_0_5deg_pct": pct(0.5),
        "within_1deg_pct": pct(1.0),
        "within_2_5deg_pct": pct(2.5),
        "within_5deg_pct": pct(5.0),
        "max_joint_err_deg": errors_deg.iter().copied().fold(0.0, f64::max),
        "not_homed": failures.len(),
        "limit_violations": limit_faults,
        "collisions": collisions,
        "refused_commands": refused,
        "compute_s_per_homing": compute.iter().sum::<f64>() / trials.max(1) as f64,
        "sim_s_per_homing": sim_time.iter().sum::<f64>() / trials.max(1) as f64,
        "trials": trials,
        "study_k": ks,
        "study": study_json,
        "seed": seed,
    });
    let mut report = String::new();
    report.push_str("# Visual homing (thesis Chapter 5) on the simulated BERT\n\n");
    report.push_str(&format!(
        "{trials} power-on trials, seed {seed}, all noise on, the model from `bootstrap`; every joint\n\
         powered on within ±α of its zero (20° neck, 25° shoulder and elbow, 30° wrist, inside its\n\
         range); the neck homed on the marker board, then the arm from hand measurements.\n\n"
    ));
    report.push_str("## Table 5.1: exploratory pose sets\n\n| poses | visible offsets, thesis definition (%) | safe set used for homing (%) | thesis (%) |\n|---|---|---|---|\n");
    let thesis_51 = [89.52, 95.34, 99.47, 99.98, 99.98];
    for (k, thesis) in thesis_51.iter().enumerate() {
        let cell = |v: &[f64]| {
            v.get(k)
                .map_or("—".to_owned(), |f| format!("{:.2}", 100.0 * f))
        };
        report.push_str(&format!(
            "| {} | {} | {} | {thesis:.2} |\n",
            k + 1,
            cell(&thesis_set.visible_fraction),
            cell(&set.visible_fraction),
        ));
    }
    report.push_str(&format!(
        "\nThe thesis definition counts the hand as visible when its centre is 30 px inside the image\n\
         (optimised in {pose_set_s:.1} s). The safe set used for homing also needs the hand to face the\n\
         camera within 45° of how it was modelled and to stay 15 cm above the table for every sampled\n\
         offset; it stops where no further pose is safe (optimised in {safe_set_s:.1} s).\n\n\
         ## Table 5.2: offsets by maximum joint error\n\n| max joint error | offsets (%) | thesis, real BERT (%) |\n|---|---|---|\n"
    ));
    for (limit, thesis) in [(0.5, 23), (1.0, 74), (2.5, 92), (5.0, 100)] {
        report.push_str(&format!("| ≤ {limit}° | {:.0} | {thesis} |\n", pct(limit)));
    }
    report.push_str(&format!("\nNot homed (typed refusal): {}. Faults: {limit_faults} limit hits, {collisions} collisions.\n", failures.len()));
    std::fs::write(out.join("report.md"), report)?;
    write_metrics(&out, &metrics)?;
    Ok(())
}

/// One line of Figs. 5.4 / 5.5: a noise level and the fraction of offsets
/// recovered within 1° for each K.
struct StudyLine {
    label: String,
    within_1deg: Vec<f64>,
    confident_wrong: usize,
}

/// The simulation study of 5.2 (Figs. 5.4 and 5.5): `offsets` random
/// power-on offsets; for each, K hand measurements at random poses within
/// ±20° of the first exploratory pose, each corrupted by zero-mean Gaussian
/// noise (σ_p per position axis, σ_R per rotation axis), calibrated by
/// eq. 5.3 homing the whole chain (`neck_first` false: the neck's offsets
/// are unknowns too) or with the neck homed first.
#[allow(clippy::too_many_arguments)]
fn study(
    model: &amb_kinid::KinematicModel,
    pose: &[f64],
    alpha: &[f64],
    ks: &[usize],
    noise: (f64, f64),
    neck_first: bool,
    offsets: usize,
    seed: u64,
) -> Result<StudyLine, Box<dyn std::error::Error>> {
    use amb_homing::calib::{CalibConfig, HandMeasurement, calibrate};
    use glam::{DAffine3, DMat3, DVec3};
    use rand_distr::{Distribution, Normal};
    let (sp, sr) = noise;
    let np = Normal::new(0.0, sp)?;
    let nr = Normal::new(0.0, sr)?;
    let neck: Vec<bool> = model
        .joints
        .iter()
        .map(|j| j.name.starts_with("neck"))
        .collect();
    let config = CalibConfig {
        position_sigma_m: sp,
        rotation_sigma_rad: sr,
        restarts: 8,
        ..CalibConfig::default()
    };
    let mut within = vec![0usize; ks.len()];
    let mut confident_wrong = 0;
    for i in 0..offsets {
        let mut rng =
            Xoshiro256PlusPlus::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9e37_79b9));
        let truth: Vec<f64> = model
            .joints
            .iter()
            .zip(alpha)
            .map(|(j, &a)| rng.random_range((-a).max(j.limits.lower)..=a.min(j.limits.upper)))
            .collect();
        let kmax = ks.iter().copied().max().unwrap_or(1);
        let mut all = Vec::with_capacity(kmax);
        for k in 0..kmax {
            let readings: Vec<f64> = pose
                .iter()
                .zip(&neck)
                .map(|(p, &is_neck)| {
                    if k == 0 || is_neck {
                        *p
                    } else {
                        p + rng.random_range(-20f64..20.0).to_radians()
                    }
                })
                .collect();
            let q: Vec<f64> = readings.iter().zip(&truth).map(|(e, o)| e + o).collect();
            let x = model.forward(&q)?;
            let dp = DVec3::new(
                np.sample(&mut rng),
                np.sample(&mut rng),
                np.sample(&mut rng),
            );
            let dr = DVec3::new(
                nr.sample(&mut rng),
                nr.sample(&mut rng),
                nr.sample(&mut rng),
            );
            let rot = DMat3::from_axis_angle(dr.normalize_or(DVec3::X), dr.length());
            all.push(HandMeasurement {
                readings,
                camera_from_hand: DAffine3::from_mat3_translation(
                    rot * x.matrix3,
                    x.translation + dp,
                ),
            });
        }
        let known: Vec<Option<f64>> = neck
            .iter()
            .zip(&truth)
            .map(|(&is_neck, o)| (neck_first && is_neck).then_some(*o))
            .collect();
        for (slot, &k) in ks.iter().enumerate() {
            let fit = match calibrate(model, &all[..k], &known, alpha, &config) {
                Ok(fit) => fit,
                // No minimum inside the offset box: not homed.
                Err(amb_homing::HomingError::NotUnique { .. }) => continue,
                Err(e) => return Err(e.into()),
            };
            let err = fit
                .offsets
                .iter()
                .zip(&truth)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                .to_degrees();
            if err <= 1.0 {
                within[slot] += 1;
            } else if fit.trust.is_trusted() {
                confident_wrong += 1;
            }
        }
    }
    Ok(StudyLine {
        label: format!("σ = {:.1} mm, {:.2}°", sp * 1000.0, sr.to_degrees()),
        within_1deg: within
            .iter()
            .map(|&w| 100.0 * w as f64 / offsets.max(1) as f64)
            .collect(),
        confident_wrong,
    })
}

/// Figs. 5.4 / 5.5 as a PNG: % of offsets within 1° against K.
fn plot_study(
    path: &std::path::Path,
    title: &str,
    ks: &[usize],
    lines: &[StudyLine],
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let font = std::fs::read("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf").map_err(|e| {
        format!("the plots need /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf (apt fonts-dejavu-core): {e}")
    })?;
    plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        Box::leak(font.into_boxed_slice()),
    )
    .map_err(|_| "the DejaVu font could not be registered")?;
    let (w, h) = (900u32, 600u32);
    let mut buffer = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let kmax = ks.iter().copied().max().unwrap_or(1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(0.5..kmax + 0.5, 0.0..100.0)?;
        chart
            .configure_mesh()
            .x_desc("wrist pose measurements K")
            .y_desc("offsets within 1° (%)")
            .draw()?;
        let colours = [BLUE, RED, GREEN, MAGENTA, CYAN];
        for (i, line) in lines.iter().enumerate() {
            let colour = colours[i % colours.len()];
            let points: Vec<(f64, f64)> = ks
                .iter()
                .zip(&line.within_1deg)
                .map(|(&k, &v)| (k as f64, v))
                .collect();
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?
                .label(line.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
    }
    image::RgbImage::from_raw(w, h, buffer)
        .ok_or("plot buffer size")?
        .save(path)?;
    Ok(())
}
