//! `hand_model`: the robot builds a surfel model of its own hand by turning
//! its wrist 180° in front of the camera (thesis 4.2.3, 4.3.2), and the
//! model is scored against the true hand mesh with the protocol of 4.3.3.
//!
//! ```text
//! cargo run --release --example hand_model -- --out out/hand_model --seed 0
//! ```
//! Options: `--fusion thesis|confidence` (fusion rules), `--rig FILE`,
//! `--joint NAME` (the joint that turns the hand, default `r_wrist_roll`).
//!
//! The hand starts where the rig's power-on pose puts it (the next issue
//! finds and centres it by itself); only that start pose and the mesh's
//! bounds are read from ground truth, to place the crop box. Then, frame
//! by frame, the wrist turns 1° (30°/s at 30 Hz) from −90° to +90°, the
//! hand is tracked by ICP from the last pose and fused into the model every
//! φ_model = 5°.
//!
//! Scoring (ground truth, after the build): points are sampled uniformly on
//! the true hand mesh (one per 0.25 mm²), placed in the model frame with
//! the true start pose, and aligned with the model by point-to-point ICP (as the
//! thesis aligned its 3dMD scan in MeshLab; the model is moved onto the
//! samples, since every surfel has a true surface point but many samples
//! lie where the camera never looked), and `model_rms_mm` is the RMS
//! of the distances from each sample to the nearest surfel (MeshLab's
//! Hausdorff sampling, 4.3.3) over the samples the sensor could see in at
//! least one processed frame (in view, in range, less than 75° from
//! head-on, not occluded: like the thesis's 3dMD scan, the reference is
//! the surface a camera could see, not the surface between the fingers).
//! `visible_fraction` says how much of the outer surface that is,
//! `model_rms_all_mm` is the RMS over every sample, and `surfel_rms_mm` the
//! RMS distance from each surfel to the mesh (how accurate the surfels
//! themselves are).
//!
//! Writes `hand.ply` (the model, binary PLY) and `metrics.json`.

use std::time::Instant;

use amb_examples::hand::{ScanConfig, scan_hand};
use amb_examples::score::{centroid, score_model};
use amb_examples::{Args, median, rig_from_args, write_metrics};
use amb_sim::Sim;
use amb_surfel::{FusionConfig, PlyEncoding};
use glam::DVec3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse(&[
        ("out", "output folder (default out/hand_model)"),
        ("seed", "noise seed (default 0)"),
        ("rig", "rig TOML file (default: the built-in BERT rig)"),
        ("joint", "joint that turns the hand (default r_wrist_roll)"),
        (
            "fusion",
            "fusion rules: thesis or confidence (default: FusionConfig's)",
        ),
        (
            "erosion",
            "erosion radius of the validity mask, pixels (default 2)",
        ),
        ("phi", "model rotation between merges, degrees (default 5)"),
    ]);
    let seed: u64 = args.get("seed", 0);
    let out = args.path("out").unwrap_or_else(|| "out/hand_model".into());
    std::fs::create_dir_all(&out)?;
    let (rig, dir) = rig_from_args(&args, seed)?;
    let mut sim = Sim::new(rig, &dir)?;
    let mut config = ScanConfig {
        joint: args.get("joint", "r_wrist_roll".to_string()),
        ..ScanConfig::default()
    };
    config.fusion_cloud.erosion_radius = args.get("erosion", config.fusion_cloud.erosion_radius);
    config.merge.phi_model = args
        .get("phi", config.merge.phi_model.to_degrees())
        .to_radians();
    config.fusion = match args.get("fusion", String::new()).as_str() {
        "" => FusionConfig::default(),
        "thesis" => FusionConfig::thesis(),
        "confidence" => FusionConfig::confidence(),
        other => return Err(format!("--fusion {other}: expected thesis or confidence").into()),
    };

    let wall = Instant::now();
    let scan = scan_hand(&mut sim, &config)?;
    let wall_s = wall.elapsed().as_secs_f64();
    amb_surfel::save_model(
        &out.join("hand.ply"),
        &scan.model,
        PlyEncoding::BinaryLittleEndian,
    )?;

    // Scoring against the true hand mesh (ground truth from here on).
    let score = score_model(
        &sim,
        &scan.model,
        scan.true_camera_from_hand[0],
        &scan.true_camera_from_hand,
        seed,
    )?;
    let (build_ms, track_ms) = (scan.frame_ms.iter().sum::<f64>(), median(&scan.frame_ms));
    let errors = tracking_errors(&scan);
    let mut csv = String::from("frame,rot_err_deg,trans_err_mm,icp_iterations,inliers\n");
    for (i, e) in errors.iter().enumerate() {
        let (it, inl) = i
            .checked_sub(1)
            .and_then(|j| scan.icp.get(j))
            .map_or((0, 0), |r| (r.iterations, r.inliers));
        csv.push_str(&format!("{i},{:.5},{:.4},{it},{inl}\n", e.0, e.1));
    }
    std::fs::write(out.join("tracking.csv"), csv)?;
    let metrics = serde_json::json!({
        "seed": seed,
        "fusion": match config.fusion.rules {
            amb_surfel::FusionRules::Thesis => "thesis",
            amb_surfel::FusionRules::Confidence(_) => "confidence",
        },
        "frames": scan.frame_ms.len(),
        "merges": scan.merges,
        "unconverged_frames": scan.unconverged,
        "surfels": scan.model.len(),
        "build_ms": build_ms,
        "frame_ms_median": track_ms,
        "fusion_ms_median": median(&scan.fusion_ms),
        "fusion_ms_max": scan.fusion_ms.iter().copied().fold(0.0, f64::max),
        "model_rms_mm": score.rms_visible_mm,
        "model_rms_all_mm": score.rms_all_mm,
        "visible_fraction": score.visible_fraction,
        "covered_fraction_2mm": score.covered_fraction_2mm,
        "surfel_rms_mm": score.surfel_rms_mm,
        "surfel_err_mm_p50": score.surfel_err_mm_p50,
        "surfel_err_mm_p90": score.surfel_err_mm_p90,
        "surfel_err_mm_p99": score.surfel_err_mm_p99,
        "track_rot_err_deg_max": errors.iter().map(|e| e.0).fold(0.0, f64::max),
        "track_trans_err_mm_max": errors.iter().map(|e| e.1).fold(0.0, f64::max),
        "track_rot_err_deg_final": errors.last().map_or(f64::NAN, |e| e.0),
        "track_trans_err_mm_final": errors.last().map_or(f64::NAN, |e| e.1),
        "mesh_samples": score.samples,
        "wall_s": wall_s,
    });
    write_metrics(&out, &metrics)?;
    Ok(())
}

/// Per frame, the error of the estimated `camera_from_model` against the
/// true one (`camera_from_hand(t) · camera_from_hand(0)⁻¹`, since the model
/// frame is the first camera frame): rotation (degrees) and the
/// displacement of the model's centroid (mm).
fn tracking_errors(scan: &amb_examples::hand::HandScan) -> Vec<(f64, f64)> {
    let first = scan.true_camera_from_hand[0];
    let c = centroid(scan.model.positions()).as_dvec3();
    scan.poses
        .iter()
        .zip(&scan.true_camera_from_hand)
        .map(|(est, truth)| {
            let truth = amb_sim::stage::affine_f64(&(*truth * first.inverse()));
            let err = truth.inverse() * amb_sim::stage::affine_f64(est);
            let m = err.matrix3;
            let s = DVec3::new(
                m.y_axis.z - m.z_axis.y,
                m.z_axis.x - m.x_axis.z,
                m.x_axis.y - m.y_axis.x,
            )
            .length()
                * 0.5;
            let cos = 0.5 * (m.x_axis.x + m.y_axis.y + m.z_axis.z - 1.0);
            (
                s.atan2(cos).to_degrees(),
                (err.transform_point3(c) - c).length() * 1e3,
            )
        })
        .collect()
}
