//! `bootstrap`: the robot builds its own kinematic model from vision
//! (thesis Chapter 4 end to end; amb's main job).
//!
//! ```text
//! cargo run --release --example bootstrap -- --out out/bootstrap --seed 0
//! cargo run --release --example bootstrap -- --rig hw/sim/assets/arm7/rig.toml --out out/arm7
//! ```
//!
//! From a power-on state in which only the joints' order, ranges and gear
//! ratios are known, [`amb_kinid::bootstrap`] waves the last joint to find
//! the hand, centres it, turns the wrist to build a surfel model of it,
//! sweeps every joint while tracking it and fits each joint's axis, and
//! assembles the zero-reference model. Then this example validates the
//! model the way the thesis did (4.3):
//!
//! - **grid**: the hand is sent by inverse kinematics to a 3×3×3 grid of
//!   positions 2.5 cm apart (±2.5 cm across, 0–5 cm towards the camera from
//!   its zero-reference position; position-only IK), where the measured (ICP) pose is compared with the model's
//!   prediction from the encoder readings (Fig. 4.14; each joint kept
//!   within the range its sweep explored), and 10 frames of the
//!   still hand give the tracking precision (Table 4.1);
//! - **centring**: from 6 start poses (the centring joints moved by ±4°,
//!   seeded), the hand is found and centred again (Fig. 4.11).
//!
//! Ground truth (the simulator's) is read only to score: the true joint
//! axes at the zero reference, the true hand mesh, and the true position
//! of the point the centring servoes.
//!
//! Writes `hand.ply`, `model.json`, `hand_reference.{ply,json}` (for
//! `homing --model DIR`), `model.urdf`, `dh.csv`, `errors.png`
//! (histograms of the grid errors), `report.md` and `metrics.json`.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use amb_examples::score::score_model;
use amb_examples::{Args, median, progress, rig_from_args, write_metrics};
use amb_hw::{Actuators, DepthCamera};
use amb_icp::{Aligner, IcpConfig, Status};
use amb_kinid::robot::{command_all, settle};
use amb_kinid::{Bootstrap, BootstrapConfig, IkConfig, Stage, bootstrap};
use amb_sim::Sim;
use amb_sim::stage::{affine_f32, affine_f64};
use amb_surfel::{CloudConfig, OrganisedCloud, OrientedBox, PlyEncoding};
use glam::{DAffine3, DVec3, Vec2};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse(&[
        ("out", "output folder (default out/bootstrap)"),
        ("seed", "noise seed (default 0)"),
        ("rig", "rig TOML file (default: the built-in BERT rig)"),
    ]);
    let seed: u64 = args.get("seed", 0);
    let out = args.path("out").unwrap_or_else(|| "out/bootstrap".into());
    std::fs::create_dir_all(&out)?;
    let (rig, dir) = rig_from_args(&args, seed)?;
    let mut sim = Sim::new(rig, &dir)?;
    let wall = Instant::now();

    // 1-5: the bootstrap itself.
    let config = BootstrapConfig::default();
    let n = sim.joints().len() as u64;
    let bar = progress(5 + n, "bootstrap");
    let mut stage_log: Vec<(String, f64, f64)> = Vec::new();
    let clock = sim.clone();
    let result = bootstrap(&mut sim, &config, &mut |stage| {
        stage_log.push((
            format!("{stage:?}"),
            wall.elapsed().as_secs_f64(),
            clock.time(),
        ));
        bar.inc(1);
        bar.set_message(match stage {
            Stage::FindHand => "waving".to_owned(),
            Stage::Centre => "centring".to_owned(),
            Stage::HandModel => "hand model".to_owned(),
            Stage::Prune => "pruning".to_owned(),
            Stage::Sweep { joint, .. } => joint.clone(),
            Stage::Model => "model".to_owned(),
        });
    })?;
    bar.finish();
    let bootstrap_s = wall.elapsed().as_secs_f64();
    stage_log.push(("end".into(), bootstrap_s, sim.time()));
    for w in stage_log.windows(2) {
        eprintln!(
            "{:<60} {:6.2} s compute {:6.1} s robot",
            w[0].0,
            w[1].1 - w[0].1,
            w[1].2 - w[0].2
        );
    }
    let model = &result.model;
    amb_surfel::save_model(
        &out.join("hand.ply"),
        &result.hand.model,
        PlyEncoding::BinaryLittleEndian,
    )?;
    std::fs::write(out.join("model.json"), model.to_json()?)?;
    // What `homing --model DIR` needs besides the model.
    amb_homing::measure::HandReference::from_bootstrap(&result).save(&out)?;
    std::fs::write(out.join("model.urdf"), model.to_urdf(&sim.rig().name))?;
    std::fs::write(out.join("dh.csv"), model.to_dh_csv()?)?;

    // Scoring the axes and the hand model against ground truth.
    let axes = score_axes(&sim, &result)?;
    let hand_score = score_hand(&sim, &result, seed)?;

    // 6: validation on a grid reached by IK, then centring from 6 poses.
    let true_zero = sim.ground_truth().camera_from_hand();
    let t = Instant::now();
    let grid = validate_grid(&mut sim, &result, true_zero)?;
    eprintln!("grid {:.2} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let centring = centring_trials(&mut sim, &result, &config, seed)?;
    eprintln!("centring trials {:.2} s", t.elapsed().as_secs_f64());
    let compute_s = wall.elapsed().as_secs_f64();
    plot_errors(&out.join("errors.png"), &grid)?;

    let pos_errs: Vec<f64> = grid.points.iter().map(|p| p.pos_err_mm).collect();
    let rot_errs: Vec<f64> = grid.points.iter().map(|p| p.rot_err_deg).collect();
    let metrics = serde_json::json!({
        "rig": sim.rig().name,
        "seed": seed,
        "hand_found_episodes": result.detection.episodes,
        "hand_iou_bbox_px": result.detection.bbox,
        "centring_px_final_max": centring.iter().map(|c| c.final_px).fold(0.0, f64::max),
        "centring_steps_max": centring.iter().map(|c| c.steps).max().unwrap_or(0),
        "centring_trials": centring.iter().map(|c| serde_json::json!({
            "start_px": c.start_px, "final_px": c.final_px, "steps": c.steps, "episodes": c.episodes,
            "servo_final_px": c.servo_px, "servo_steps_px": c.servo_steps_px,
        })).collect::<Vec<_>>(),
        "main_centring_steps": result.centring.steps.len(),
        "hand_model_rms_mm": hand_score.rms_visible_mm,
        "hand_model_rms_all_mm": hand_score.rms_all_mm,
        "hand_model_surfel_rms_mm": hand_score.surfel_rms_mm,
        "hand_model_visible_fraction": hand_score.visible_fraction,
        "hand_model_surfels": result.hand.model.len(),
        "hand_model_pruned": result.prune.removed,
        "axis_dir_err_deg_max": axes.iter().map(|a| a.dir_err_deg).fold(0.0, f64::max),
        "axis_pos_err_mm_max": axes.iter().map(|a| a.pos_err_mm).fold(0.0, f64::max),
        "axes": axes.iter().map(|a| serde_json::json!({
            "joint": a.joint, "side": a.side, "dir_err_deg": a.dir_err_deg, "pos_err_mm": a.pos_err_mm,
            "dir_std_deg": a.dir_std_deg, "pos_std_mm": a.pos_std_mm, "samples": a.samples,
            "span_deg": a.span_deg, "lost": a.lost, "hidden": a.hidden,
        })).collect::<Vec<_>>(),
        "grid_points": grid.points.len(),
        "grid_unreachable": grid.unreachable,
        "grid_pos_err_mm_median": median(&pos_errs),
        "grid_pos_err_mm_max": pos_errs.iter().copied().fold(0.0, f64::max),
        "grid_rot_err_deg_max": rot_errs.iter().copied().fold(0.0, f64::max),
        "grid_true_pos_err_mm_max": grid.points.iter().map(|p| p.true_pos_err_mm).fold(0.0, f64::max),
        "grid_true_rot_err_deg_max": grid.points.iter().map(|p| p.true_rot_err_deg).fold(0.0, f64::max),
        "grid": grid.points.iter().map(|p| serde_json::json!({
            "pos_err_mm": p.pos.to_array(), "rot_err_deg": p.rot.to_array(),
            "true_pos_err_mm": p.true_pos_err_mm, "true_rot_err_deg": p.true_rot_err_deg,
        })).collect::<Vec<_>>(),
        "grid_ik_target_err_mm_max": grid.points.iter().map(|p| p.target_err_mm).fold(0.0, f64::max),
        "precision_mm_max": grid.points.iter().map(|p| p.precision_mm).fold(0.0, f64::max),
        "precision_deg_max": grid.points.iter().map(|p| p.precision_deg).fold(0.0, f64::max),
        "bootstrap_s": bootstrap_s,
        "compute_s": compute_s,
        "sim_s": sim.time(),
        "faults": sim.faults().len(),
        "fault_list": sim.faults().iter().map(|f| format!("{:.2} s: {:?}", f.time, f.kind)).collect::<Vec<_>>(),
    });
    std::fs::write(out.join("report.md"), report(&metrics, &axes))?;
    write_metrics(&out, &metrics)?;
    Ok(())
}

/// One joint's axis against the simulator's.
struct AxisScore {
    joint: String,
    side: &'static str,
    dir_err_deg: f64,
    pos_err_mm: f64,
    dir_std_deg: f64,
    pos_std_mm: f64,
    samples: usize,
    span_deg: f64,
    lost: usize,
    hidden: usize,
}

/// The true axis of every swept joint in the camera frame at the zero
/// reference, as the hand's motion shows it: the joint's URDF axis,
/// negated for a joint that moves the camera (its motion is seen in
/// reverse). The position error is the largest distance from the true
/// line to the estimated one over ±10 cm around the point of the true
/// axis nearest the hand.
fn score_axes(sim: &Sim, result: &Bootstrap) -> Result<Vec<AxisScore>, Box<dyn std::error::Error>> {
    let truth = sim.ground_truth();
    let robot = truth.robot();
    let camera_from_world = truth.world_from_camera().inverse();
    let camera_link = robot.link_index(&sim.rig().camera.link);
    let hand = affine_f64(&result.hand.camera_from_model)
        .transform_point3(result.centre_in_model.as_dvec3());
    let mut scores = Vec::new();
    for (fit, sweep) in result.fits.iter().zip(&result.sweeps) {
        let ji = robot
            .joint_index(&fit.joint)
            .ok_or("joint missing in the URDF")?;
        let joint = &robot.joints[ji];
        let world_from_parent = truth
            .world_from_link(&robot.links[joint.parent].name)
            .ok_or("link missing")?;
        let camera_from_joint = camera_from_world * world_from_parent * joint.parent_from_joint;
        let mut dir = camera_from_joint.transform_vector3(joint.axis).normalize();
        let point = camera_from_joint.translation;
        // Is the joint an ancestor of the camera?
        let mut moves_camera = false;
        let mut link = camera_link;
        while let Some(l) = link {
            match robot.links[l].parent_joint {
                Some(pj) if pj == ji => {
                    moves_camera = true;
                    break;
                }
                Some(pj) => link = Some(robot.joints[pj].parent),
                None => break,
            }
        }
        if moves_camera {
            dir = -dir;
        }
        let dir_err_deg = fit.axis.angle_between(dir).to_degrees();
        let pos_err_mm = if fit.kind == amb_hw::JointKind::Revolute {
            let centre = point + dir * (hand - point).dot(dir);
            [-0.1, 0.0, 0.1]
                .iter()
                .map(|s| {
                    let x = centre + dir * *s;
                    let r = x - fit.point;
                    (r - fit.axis * r.dot(fit.axis)).length() * 1e3
                })
                .fold(0.0, f64::max)
        } else {
            0.0
        };
        scores.push(AxisScore {
            joint: fit.joint.clone(),
            side: if sweep.moves_camera { "camera" } else { "hand" },
            dir_err_deg,
            pos_err_mm,
            dir_std_deg: fit.axis_std_rad.to_degrees(),
            pos_std_mm: fit.point_std_m * 1e3,
            samples: fit.samples,
            span_deg: fit.span.to_degrees(),
            lost: sweep.lost,
            hidden: sweep.hidden,
        });
        if moves_camera != sweep.moves_camera {
            eprintln!(
                "warning: {} classified as moving the {}",
                fit.joint,
                if sweep.moves_camera { "camera" } else { "hand" }
            );
        }
    }
    Ok(scores)
}

/// The hand model's RMS against the true hand mesh (4.3.3), over the
/// surface visible from the poses of the wrist turn.
fn score_hand(
    sim: &Sim,
    result: &Bootstrap,
    seed: u64,
) -> Result<amb_examples::score::ModelScore, Box<dyn std::error::Error>> {
    let truth = sim.ground_truth();
    let robot = truth.robot();
    let hand = &result.hand;
    let camera_from_world = truth.world_from_camera().inverse();
    let names: Vec<String> = sim.joints().iter().map(|j| j.name.clone()).collect();
    let q_true = truth.joint_positions();
    let offsets = truth.encoder_offsets();
    let mut q_all = vec![0.0; robot.joints.len()];
    for (i, name) in names.iter().enumerate() {
        if let Some(ji) = robot.joint_index(name) {
            q_all[ji] = q_true[i];
        }
    }
    let turn = names
        .iter()
        .position(|n| *n == hand.joint)
        .ok_or("turn joint")?;
    let turn_ji = robot.joint_index(&hand.joint).ok_or("turn joint in URDF")?;
    let hand_link = robot.link_index(&sim.rig().hand_link).ok_or("hand link")?;
    let mut poses = Vec::new();
    for k in 0..=36 {
        let enc = hand.turn.0 + (hand.turn.1 - hand.turn.0) * f64::from(k) / 36.0;
        q_all[turn_ji] = enc + offsets[turn];
        let world_from_hand = robot.link_poses(&q_all)[hand_link];
        poses.push(affine_f32(&(camera_from_world * world_from_hand)));
    }
    let model_from_hand = hand.camera_from_model.inverse() * affine_f32(&truth.camera_from_hand());
    Ok(score_model(
        sim,
        &hand.model,
        model_from_hand,
        &poses,
        seed,
    )?)
}

/// One grid point of the validation.
struct GridPoint {
    /// Measured − predicted hand centre, camera axes, mm.
    pos: DVec3,
    /// Measured vs predicted rotation (small-angle vector), degrees.
    rot: DVec3,
    pos_err_mm: f64,
    rot_err_deg: f64,
    /// Predicted vs true hand centre, mm.
    true_pos_err_mm: f64,
    /// Predicted vs true rotation from the zero reference, degrees.
    true_rot_err_deg: f64,
    /// Predicted hand centre vs the IK target, mm.
    target_err_mm: f64,
    /// Largest per-axis standard deviation of 10 measurements, mm / deg.
    precision_mm: f64,
    precision_deg: f64,
}

struct Grid {
    points: Vec<GridPoint>,
    unreachable: usize,
}

fn small_angle(m: glam::DMat3) -> DVec3 {
    DVec3::new(
        m.y_axis.z - m.z_axis.y,
        m.z_axis.x - m.x_axis.z,
        m.x_axis.y - m.y_axis.x,
    ) * 0.5
}

/// The thesis's grid test (4.3.2, 4.3.4): see the module docs.
fn validate_grid(
    sim: &mut Sim,
    result: &Bootstrap,
    true_camera_from_hand_zero: DAffine3,
) -> Result<Grid, Box<dyn std::error::Error>> {
    let model = &result.model;
    let robot_names: Vec<String> = sim.joints().iter().map(|j| j.name.clone()).collect();
    // Model joint i is robot joint index[i].
    let index: Vec<usize> = model
        .joints
        .iter()
        .map(|j| {
            robot_names
                .iter()
                .position(|n| *n == j.name)
                .ok_or("model joint not on the robot")
        })
        .collect::<Result<_, _>>()?;
    let to_model = |q: &[f64]| index.iter().map(|&i| q[i]).collect::<Vec<f64>>();
    let zero_model = to_model(&result.zero);
    let home = model.forward(&zero_model)?;
    // IK may move each joint only over the range its sweep covered: the
    // robot knows nothing of its own shape, but it has been there.
    let mut explored = model.clone();
    for j in &mut explored.joints {
        if let Some(s) = result.sweeps.iter().find(|s| s.joint == j.name) {
            j.limits.lower = j.limits.lower.max(j.zero + s.reached.1);
            j.limits.upper = j.limits.upper.min(j.zero + s.reached.0);
        }
    }
    let explored = amb_kinid::KinematicModel::new(explored.joints, explored.camera_from_hand_zero)?;
    let centre = result.centre_in_model.as_dvec3();
    let model_from_hand = DAffine3::from_translation(centre);
    let mut points = Vec::new();
    let mut unreachable = 0;
    // Like Fig. 4.12: a 3x3x3 grid 2.5 cm apart, from the zero-reference
    // hand position towards the camera (a hand held out in front of the
    // robot usually cannot go much farther away).
    let d = 0.025;
    let mut offsets = Vec::new();
    for (iz, z) in [-2.0 * d, -d, 0.0].iter().enumerate() {
        for (iy, y) in [-d, 0.0, d].iter().enumerate() {
            let xs = if (iz * 3 + iy) % 2 == 0 {
                [-d, 0.0, d]
            } else {
                [d, 0.0, -d]
            };
            for x in xs {
                offsets.push(DVec3::new(x, *y, *z));
            }
        }
    }
    // Positions, as in Fig. 4.12: the orientation is left free (holding it
    // as well needs more than the explored ranges for most points); each
    // measurement is compared with the model's prediction at the reached
    // configuration, whatever its orientation.
    let ik_config = IkConfig {
        task: amb_kinid::model::IkTask::PositionOnly,
        ..IkConfig::default()
    };
    let bar = progress(offsets.len() as u64, "grid");
    let mut aligner = Aligner::new();
    let icp = IcpConfig::default();
    for offset in offsets {
        bar.inc(1);
        let target = DAffine3::from_translation(offset) * home;
        // From the zero reference each time: the solution nearest it keeps
        // the arm in the region the sweeps showed to be free.
        let Ok(sol) = explored.ik(target, &zero_model, &ik_config) else {
            unreachable += 1;
            continue;
        };
        let mut q_robot = result.zero.clone();
        for (k, &i) in index.iter().enumerate() {
            q_robot[i] = sol.q[k];
        }
        command_all(sim, &q_robot, 0.5)?;
        settle(sim, 900, "grid")?;
        let read = to_model(&sim.read_positions()?.positions);
        let predicted = model.forward(&read)?;
        let guess = affine_f32(&(predicted * model_from_hand.inverse()));
        let mut measured = Vec::new();
        for _ in 0..10 {
            let frame = sim.grab()?;
            let crop = OrientedBox::new(
                guess * result.hand.crop_in_model.camera_from_box(),
                result.hand.crop_in_model.half_extents(),
            )?;
            let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), Some(&crop))?;
            let r = aligner.align(&result.hand.model, &cloud, guess, &icp)?;
            if matches!(r.status, Status::Converged | Status::MaxIterations) {
                measured.push(affine_f64(&r.camera_from_model) * model_from_hand);
            }
        }
        if measured.is_empty() {
            continue;
        }
        let pc = predicted.translation;
        let centres: Vec<DVec3> = measured.iter().map(|m| m.translation).collect();
        let rots: Vec<DVec3> = measured
            .iter()
            .map(|m| small_angle(m.matrix3 * predicted.matrix3.transpose()))
            .collect();
        let mean = |v: &[DVec3]| v.iter().copied().sum::<DVec3>() / v.len() as f64;
        let std = |v: &[DVec3]| {
            let m = mean(v);
            let var =
                v.iter().map(|x| (*x - m) * (*x - m)).sum::<DVec3>() / (v.len().max(2) - 1) as f64;
            DVec3::new(var.x.sqrt(), var.y.sqrt(), var.z.sqrt())
        };
        let pos = (mean(&centres) - pc) * 1e3;
        let rot = mean(&rots).map(f64::to_degrees);
        let truth = sim.ground_truth();
        // The true hand centre: the hand link's true pose carries the
        // model's centre at the zero reference.
        let centre_in_true_hand = true_camera_from_hand_zero
            .inverse()
            .transform_point3(home.translation);
        let true_centre = truth
            .camera_from_hand()
            .transform_point3(centre_in_true_hand);
        // The predicted rotation from the zero reference against the true
        // one (both as seen from the camera).
        let true_motion =
            truth.camera_from_hand().matrix3 * true_camera_from_hand_zero.matrix3.transpose();
        let predicted_motion = predicted.matrix3 * home.matrix3.transpose();
        let true_rot = small_angle(predicted_motion * true_motion.transpose()).map(f64::to_degrees);
        points.push(GridPoint {
            pos,
            rot,
            true_rot_err_deg: true_rot.length(),
            pos_err_mm: pos.length(),
            rot_err_deg: rot.length(),
            true_pos_err_mm: (true_centre - pc).length() * 1e3,
            target_err_mm: (pc - target.translation).length() * 1e3,
            precision_mm: std(&centres).max_element() * 1e3,
            precision_deg: std(&rots).max_element().to_degrees(),
        });
    }
    bar.finish();
    command_all(sim, &result.zero, 0.5)?;
    settle(sim, 900, "grid")?;
    Ok(Grid {
        points,
        unreachable,
    })
}

/// One centring trial from a perturbed start pose.
struct CentringTrial {
    start_px: f64,
    final_px: f64,
    /// The servo's own final error (template position), pixels.
    servo_px: f64,
    /// The servo's error before each step, pixels.
    servo_steps_px: Vec<f64>,
    steps: usize,
    episodes: usize,
}

/// Centring from 6 start poses (4.3.1, Fig. 4.11): the centring joints
/// moved by ±4° (seeded signs), then the hand found by waving and centred.
/// The error is that of the point of the hand the servo follows (its
/// reported [`Centring::start_px`](amb_kinid::servo::Centring::start_px),
/// with the measured depth there, fixed to the hand with the true pose at
/// the start) projected with the true pose after centring. (Choosing the
/// point again here, from another frame, once picked a hand pixel 14 px
/// and 5 cm in depth from the servo's, and scored a 0.3 px centring as
/// 17 px on the 7-DOF arm.)
fn centring_trials(
    sim: &mut Sim,
    result: &Bootstrap,
    config: &BootstrapConfig,
    seed: u64,
) -> Result<Vec<CentringTrial>, Box<dyn std::error::Error>> {
    let joints = sim.joints().to_vec();
    let moved: Vec<usize> = if joints.len() < 4 {
        (0..joints.len()).collect()
    } else {
        (0..joints.len() - 3).collect()
    };
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut coin = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state & 1 == 1
    };
    let bar = progress(6, "centring");
    let mut trials = Vec::new();
    for _ in 0..6 {
        bar.inc(1);
        let mut q = result.zero.clone();
        for &j in &moved {
            let step = if coin() {
                4f64.to_radians()
            } else {
                -4f64.to_radians()
            };
            let lim = joints[j].limits;
            q[j] = (q[j] + step).clamp(lim.lower + 0.05, lim.upper - 0.05);
        }
        command_all(sim, &q, 0.5)?;
        settle(sim, 900, "centring trial")?;
        let detection = amb_kinid::find_hand(sim, &config.wave)?;
        let frame = settle(sim, 900, "centring trial")?;
        let k = frame.intrinsics;
        // The point the servo follows is reported by it (a pixel of the
        // hand in its first frame; the hand is settled, so it is the same
        // in this one). It is fixed to the hand with the true pose now and
        // projected with the true pose after centring.
        let hand_at_start = sim.ground_truth().camera_from_hand();
        let target = DVec3::new(f64::from(k.cx), f64::from(k.cy), 0.0);
        let distance = |p: DVec3| {
            k.project(p.as_vec3()).map_or(f64::INFINITY, |px| {
                (DVec3::new(f64::from(px.x), f64::from(px.y), 0.0) - target).length()
            })
        };
        // A failed centring is a result of the trial, not an error of the run.
        let outcome = amb_kinid::servo::centre_hand(sim, detection.bbox, &config.centring);
        let start = match &outcome {
            Ok(c) => c.start_px,
            // Without the servo's report, the same rule on this frame.
            Err(_) => {
                amb_kinid::servo::HandTemplate::new(&frame, detection.bbox, &config.centring)?
                    .position()
            }
        };
        let c = Vec2::new(start[0] as f32, start[1] as f32);
        let z = pixel_depth(&frame.depth, c).ok_or("no depth at the followed point")?;
        let in_hand = hand_at_start
            .inverse()
            .transform_point3(k.unproject(c, z).as_dvec3());
        let start_px = distance(hand_at_start.transform_point3(in_hand));
        let final_px = distance(
            sim.ground_truth()
                .camera_from_hand()
                .transform_point3(in_hand),
        );
        let (steps, servo_px, servo_steps_px) = match outcome {
            Ok(c) => (
                c.steps.len(),
                c.final_error_px,
                c.steps.iter().map(|s| s.error_px).collect(),
            ),
            Err(amb_kinid::KinidError::CentringFailed { steps, error_px }) => {
                eprintln!("centring trial failed: {error_px:.1} px after {steps} steps");
                (steps, error_px, Vec::new())
            }
            Err(e) => return Err(e.into()),
        };
        trials.push(CentringTrial {
            start_px,
            final_px,
            servo_px,
            servo_steps_px,
            steps,
            episodes: detection.episodes,
        });
    }
    bar.finish();
    command_all(sim, &result.zero, 0.5)?;
    settle(sim, 900, "centring trial")?;
    Ok(trials)
}

/// Median valid depth in the 3×3 pixels around `px`, metres.
fn pixel_depth(depth: &amb_hw::DepthImage, px: Vec2) -> Option<f32> {
    let (u, v) = (px.x.floor() as i64, px.y.floor() as i64);
    let mut z: Vec<f32> = (-1..=1)
        .flat_map(|dv| (-1..=1).map(move |du| (u + du, v + dv)))
        .filter(|&(x, y)| x >= 0 && y >= 0)
        .filter_map(|(x, y)| depth.get(x as u32, y as u32))
        .filter(|z| amb_hw::is_valid_depth(*z))
        .collect();
    if z.is_empty() {
        return None;
    }
    z.sort_by(f32::total_cmp);
    Some(z[z.len() / 2])
}

/// One error component of a grid point.
type Component = fn(&GridPoint) -> f64;

/// Histograms of the grid errors per axis (Fig. 4.14) as a PNG.
fn plot_errors(path: &Path, grid: &Grid) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    // Text needs a font: Debian's DejaVu Sans (fonts-dejavu-core).
    let font = std::fs::read("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf")
        .map_err(|e| format!("errors.png needs /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf (apt fonts-dejavu-core): {e}"))?;
    plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        Box::leak(font.into_boxed_slice()),
    )
    .map_err(|_| "the DejaVu font could not be registered")?;
    let (w, h) = (1200u32, 700u32);
    let mut buffer = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 3));
        let series: [(&str, Component); 6] = [
            ("x error (mm)", |p: &GridPoint| p.pos.x),
            ("y error (mm)", |p: &GridPoint| p.pos.y),
            ("z error (mm)", |p: &GridPoint| p.pos.z),
            ("θx error (deg)", |p: &GridPoint| p.rot.x),
            ("θy error (deg)", |p: &GridPoint| p.rot.y),
            ("θz error (deg)", |p: &GridPoint| p.rot.z),
        ];
        for (panel, (title, f)) in panels.iter().zip(series.iter()) {
            let values: Vec<f64> = grid.points.iter().map(|p| f(p).abs()).collect();
            let top = values.iter().copied().fold(1e-6, f64::max) * 1.05;
            let bins = 10usize;
            let mut counts = vec![0u32; bins];
            for v in &values {
                counts[((v / top * bins as f64) as usize).min(bins - 1)] += 1;
            }
            let ymax = counts.iter().copied().max().unwrap_or(1).max(1);
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("|{title}|"), ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(0.0..top, 0u32..ymax + 1)?;
            chart.configure_mesh().disable_mesh().draw()?;
            chart.draw_series(counts.iter().enumerate().map(|(i, c)| {
                let x0 = top * i as f64 / bins as f64;
                let x1 = top * (i + 1) as f64 / bins as f64;
                Rectangle::new([(x0, 0), (x1, *c)], BLUE.mix(0.6).filled())
            }))?;
        }
        root.present()?;
    }
    let img = image::RgbImage::from_raw(w, h, buffer).ok_or("plot buffer size")?;
    img.save(path)?;
    Ok(())
}

/// `report.md`: each result beside the thesis's figure for it.
fn report(m: &serde_json::Value, axes: &[AxisScore]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# bootstrap report ({} rig, seed {})\n",
        m["rig"].as_str().unwrap_or("?"),
        m["seed"]
    );
    let _ = writeln!(
        s,
        "| result | amb | thesis | issue target |\n|---|---|---|---|"
    );
    let row = |s: &mut String,
               name: &str,
               v: &serde_json::Value,
               unit: &str,
               thesis: &str,
               target: &str| {
        let v = v
            .as_f64()
            .map_or_else(|| v.to_string(), |x| format!("{x:.3}"));
        let _ = writeln!(s, "| {name} | {v} {unit} | {thesis} | {target} |");
    };
    row(
        &mut s,
        "wave episodes to find the hand",
        &m["hand_found_episodes"],
        "",
        "1 (4.3.1)",
        "1",
    );
    row(
        &mut s,
        "centring, worst final error of 6 starts",
        &m["centring_px_final_max"],
        "px",
        "< 20 px in 3 steps (Fig. 4.11)",
        "≤ 5 px",
    );
    row(
        &mut s,
        "centring, most steps",
        &m["centring_steps_max"],
        "",
        "2–3",
        "≤ 3",
    );
    row(
        &mut s,
        "hand model RMS",
        &m["hand_model_rms_mm"],
        "mm",
        "4 mm (4.3.3)",
        "≤ 2 mm",
    );
    row(
        &mut s,
        "axis direction error, worst joint",
        &m["axis_dir_err_deg_max"],
        "°",
        "—",
        "≤ 0.2°",
    );
    row(
        &mut s,
        "axis position error, worst joint",
        &m["axis_pos_err_mm_max"],
        "mm",
        "—",
        "≤ 1 mm",
    );
    row(
        &mut s,
        "grid: median position error (predicted vs measured)",
        &m["grid_pos_err_mm_median"],
        "mm",
        "< 10 mm in large areas (Fig. 4.14)",
        "≤ 2 mm",
    );
    row(
        &mut s,
        "grid: max position error",
        &m["grid_pos_err_mm_max"],
        "mm",
        "worse in z",
        "≤ 5 mm",
    );
    row(
        &mut s,
        "grid: max rotation error",
        &m["grid_rot_err_deg_max"],
        "°",
        "small systematic error",
        "≤ 0.2°",
    );
    row(
        &mut s,
        "grid: worst precision (std of 10 frames, any axis)",
        &m["precision_mm_max"],
        "mm",
        "9.22 mm worst, 1.14/1.68/0.31 mean (Table 4.1)",
        "",
    );
    row(
        &mut s,
        "compute",
        &m["compute_s"],
        "s",
        "≈ 1 min hand model + 20 min axes",
        "≤ 60 s",
    );
    row(&mut s, "simulated robot time", &m["sim_s"], "s", "", "");
    row(&mut s, "faults", &m["faults"], "", "", "0");
    let _ = writeln!(
        s,
        "\n## Joint axes\n\n| joint | moves | direction error | position error | fit 1-σ | samples | span |\n|---|---|---|---|---|---|---|"
    );
    for a in axes {
        let _ = writeln!(
            s,
            "| {} | {} | {:.3}° | {:.2} mm | {:.3}° / {:.2} mm | {} | {:.1}° |",
            a.joint,
            a.side,
            a.dir_err_deg,
            a.pos_err_mm,
            a.dir_std_deg,
            a.pos_std_mm,
            a.samples,
            a.span_deg
        );
    }
    s
}
