//! `icp_bench`: scores and times `amb_icp` on simulated Kinect frames of the
//! default rig's hand, and exports the pair for comparison with other ICP
//! implementations (`bench/compare_icp.py`).
//!
//! ```text
//! cargo run --release --example icp_bench -- --out out/icp_bench --seed 0
//! cargo run --release --example icp_bench -- --out out/icp_bench_built --built
//! cargo run --release --example icp_bench -- --out out/icp_sequence --built --sequence
//! ```
//!
//! **Pair mode** (default). Frame A shows the hand alone (its centre
//! 0.7 m in front of the camera on the optical axis, the rig's hand
//! orientation, a wall 0.5 m behind it) with the default Kinect noise. The
//! model is A's cloud cropped to a box around the hand (model frame =
//! camera frame of A), or with `--built` the model `hand_model` builds by
//! turning the wrist 180° on the simulated robot (see
//! `amb_examples::hand`), placed in frame A. Frame B shows the hand after a
//! known motion (3° about the oblique axis (1, 2, 3) through the hand's
//! centre, then 8 mm along (2, −1, 1)), with fresh noise. ICP starts from
//! the identity. Timed, each over `--runs` runs with buffers kept between
//! runs (as a tracker keeps them): the full-frame cloud of B, ICP against
//! it (`icp_ms_median`, what the comparison uses), and a tracker's
//! per-frame work (the cloud inside the crop box at the last pose, then
//! ICP: `track_ms_median`).
//!
//! **Sequence mode** (`--sequence`). The hand turns 180° about its long
//! axis through its centre (−90° to +90° from frame A's orientation, what
//! the wrist turn of `--built` covers, starting from the known start
//! pose), 1° a frame, with fresh noise each frame; an
//! `amb_icp::Tracker` follows the model from the last good pose (its crop
//! box, the one the model was built with, moves with it) and
//! `metrics.json` reports frames per second of compute (cloud + ICP) and
//! the drift against ground truth.
//!
//! Pair mode writes `model.ply` (positions and normals, in frame-A camera
//! coordinates, of the surfels that face camera A: all of a model made
//! from frame A, the near side of a built one; `model_full.ply` has every
//! surfel), `frame.ply` (every valid point of frame B, with
//! normals), `gt.txt` (the 4x4 mapping the model onto frame B, row-major:
//! the true motion after the model's measured pose in frame A),
//! `init.txt` (the identity) and `metrics.json`. Ground truth is used only
//! to render frames, to place the built model in frame A, and to score.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use amb_examples::hand::{ScanConfig, scan_hand};
use amb_examples::{Args, median, progress, write_metrics};
use amb_icp::{Aligner, IcpConfig, Status, TrackOutcome, Tracker, TrackerConfig};
use amb_sim::stage::{HandStage, affine_f64};
use amb_sim::{DepthNoise, Sim};
use amb_surfel::{CloudConfig, OrganisedCloud, OrientedBox, PlyEncoding, SurfelModel};
use glam::{Affine3A, DAffine3, DVec3, Mat4, Vec3};

/// Distance of the hand's centre from the camera, metres.
const HAND_Z: f32 = 0.7;
/// Distance of the wall behind the hand's centre, metres.
const WALL_BEHIND: f32 = 0.5;
/// Half extents of the crop box around the hand, metres.
const CROP_HALF: f32 = 0.15;
/// The known motion: rotation (degrees) about an oblique axis through the
/// hand's centre, then a translation (metres) along another direction.
const MOTION_DEG: f32 = 3.0;
const MOTION_AXIS: [f32; 3] = [1.0, 2.0, 3.0];
const MOTION_MM: f32 = 8.0;
const MOTION_DIR: [f32; 3] = [2.0, -1.0, 1.0];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse_with_flags(
        &[
            ("out", "output folder (default out/icp_bench)"),
            ("seed", "noise seed (default 0)"),
            ("runs", "number of timed runs (default 30)"),
            ("max-iterations", "ICP iteration cap (default: IcpConfig's)"),
            (
                "huber-mm",
                "ICP's Huber kernel threshold, mm (default: no kernel)",
            ),
            (
                "insignificant-step",
                "ICP's convergence step, standard deviations (default: IcpConfig's)",
            ),
            (
                "photometric-weight",
                "weight of ICP's photometric term, 0 = depth only (default: IcpConfig's)",
            ),
            (
                "colour-smoothing",
                "radius of the clouds' colour smoothing, px, for every cloud (default: CloudConfig's)",
            ),
            (
                "erosion",
                "erosion radius of the tracked frames' clouds, px (default: CloudConfig's)",
            ),
            (
                "scan-erosion",
                "with --built, erosion radius of the model scan's tracking clouds, px (default: ScanConfig's)",
            ),
        ],
        &[
            (
                "built",
                "use the model built by turning the wrist 180° (as hand_model)",
            ),
            (
                "sequence",
                "track through a 180° turn instead of timing one pair",
            ),
            (
                "noise-off",
                "render exact depth (for diagnosis; figures use the default noise)",
            ),
            (
                "colour-noise-off",
                "render colour without noise (for diagnosis, with --noise-off: every noise source off)",
            ),
            (
                "precision",
                "repeat measurements of a still hand on a grid of positions (Table 4.1)",
            ),
        ],
    );
    let seed: u64 = args.get("seed", 0);
    let runs: usize = args.get::<usize>("runs", 30).max(1);
    let out = args.path("out").unwrap_or_else(|| "out/icp_bench".into());
    std::fs::create_dir_all(&out)?;
    let mut icp_config = IcpConfig::default();
    icp_config.max_iterations = args.get("max-iterations", icp_config.max_iterations);
    let huber_mm: f32 = args.get("huber-mm", 0.0);
    if huber_mm > 0.0 {
        icp_config.kernel = amb_icp::Kernel::Huber {
            delta: huber_mm * 1e-3,
        };
    }
    icp_config.insignificant_step = args.get("insignificant-step", icp_config.insignificant_step);
    icp_config.photometric_weight = args.get("photometric-weight", icp_config.photometric_weight);
    let mut cloud_config = CloudConfig::default();
    cloud_config.colour_smoothing = args.get("colour-smoothing", cloud_config.colour_smoothing);
    cloud_config.erosion_radius = args.get("erosion", cloud_config.erosion_radius);

    let mut scan_config = ScanConfig::default();
    scan_config.cloud.colour_smoothing = cloud_config.colour_smoothing;
    scan_config.fusion_cloud.colour_smoothing = cloud_config.colour_smoothing;
    scan_config.cloud.erosion_radius = args.get("scan-erosion", scan_config.cloud.erosion_radius);
    // With --built, the model holds some of the forearm and wrist too, so
    // they are drawn.
    let rig_sim = Sim::default_rig()?;
    let noise = if args.flag("noise-off") {
        DepthNoise::exact()
    } else {
        DepthNoise::default()
    };
    let mut stage = HandStage::from_sim(&rig_sim, noise, seed)?;
    if args.flag("built") {
        stage = stage.with_links_from(&rig_sim, &scan_config.joint)?;
    }
    stage.set_wall_distance(HAND_Z + WALL_BEHIND);
    if args.flag("colour-noise-off") {
        stage.set_colour_sigma(0.0);
    }
    let centre = Vec3::new(0.0, 0.0, HAND_Z);
    let camera_from_hand_a = stage.pose_with_centre_at(centre);
    let crop = OrientedBox::new(
        camera_from_hand_a * Affine3A::from_translation(stage.centre_in_hand()),
        Vec3::splat(CROP_HALF),
    )?;
    let frame_a = stage.render(camera_from_hand_a, 0)?;

    // The model in frame-A camera coordinates.
    // The model in frame-A camera coordinates, and the crop box it was
    // built with (in the same frame).
    let (model, crop_in_model, build) = if args.flag("built") {
        let mut sim = Sim::default_rig()?;
        let scan = scan_hand(&mut sim, &scan_config)?;
        // model frame -> hand (true start pose of the scan) -> frame A.
        let place = camera_from_hand_a * scan.true_camera_from_hand[0].inverse();
        let mut model = scan.model;
        model.transform(place)?;
        let b = scan.crop_in_model;
        let crop_in_model = OrientedBox::new(place * b.camera_from_box(), b.half_extents())?;
        (
            model,
            crop_in_model,
            Some(scan.frame_ms.iter().sum::<f64>()),
        )
    } else {
        let cloud_a = OrganisedCloud::from_frame(&frame_a, &cloud_config, Some(&crop))?;
        (
            SurfelModel::from_cloud(&cloud_a, Affine3A::IDENTITY)?,
            crop,
            None,
        )
    };

    let model_points = model.len();
    let mut bench = Bench {
        stage,
        model,
        camera_from_hand_a,
        crop,
        crop_in_model,
        cloud_config,
        icp_config,
    };
    let mut metrics = if args.flag("precision") {
        precision(&mut bench)?
    } else if args.flag("sequence") {
        sequence(&mut bench)?
    } else {
        pair(&mut bench, &frame_a, runs, &out)?
    };
    metrics["seed"] = seed.into();
    metrics["built"] = args.flag("built").into();
    metrics["model_points"] = model_points.into();
    if let Some(ms) = build {
        metrics["model_build_ms"] = ms.into();
    }
    write_metrics(&out, &metrics)?;
    Ok(())
}

/// What every mode works on.
struct Bench {
    stage: HandStage,
    /// The model, frame-A camera coordinates.
    model: SurfelModel,
    /// The hand's pose in frame A.
    camera_from_hand_a: Affine3A,
    /// A 0.15 m half-extent box around the hand in frame A.
    crop: OrientedBox,
    /// The crop box the model was built with, model frame.
    crop_in_model: OrientedBox,
    cloud_config: CloudConfig,
    icp_config: IcpConfig,
}

/// Pair mode: see the module docs.
fn pair(
    bench: &mut Bench,
    frame_a: &amb_hw::RgbdFrame,
    runs: usize,
    out: &Path,
) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let Bench {
        stage,
        model,
        camera_from_hand_a,
        crop,
        cloud_config,
        icp_config,
        ..
    } = bench;
    let camera_from_hand_a = *camera_from_hand_a;
    let centre = camera_from_hand_a.transform_point3(stage.centre_in_hand());
    // The known motion in the camera frame: model (frame A) -> frame B.
    let axis = Vec3::from_array(MOTION_AXIS).normalize();
    let dir = Vec3::from_array(MOTION_DIR).normalize();
    let gt = Affine3A::from_translation(centre + dir * (MOTION_MM * 1e-3))
        * Affine3A::from_axis_angle(axis, MOTION_DEG.to_radians())
        * Affine3A::from_translation(-centre);
    let frame_b = stage.render(gt * camera_from_hand_a, 1)?;
    // The model's pose in frame A, measured the same way: the motion is
    // then measured as pose_B · pose_A⁻¹, which does not depend on how well
    // a built model's own frame matches the hand (for a model made from
    // frame A, pose_A is the identity to within ICP's tolerance).
    let cloud_a = OrganisedCloud::from_frame(frame_a, cloud_config, None)?;
    let pose_a = Aligner::new().align(model, &cloud_a, Affine3A::IDENTITY, icp_config)?;
    let motion = |pose_b: Affine3A| pose_b * pose_a.camera_from_model.inverse();

    let bar = progress(runs as u64, "icp runs");
    let (mut cloud_ms, mut icp_ms, mut track_ms) = (Vec::new(), Vec::new(), Vec::new());
    let mut cloud_b = OrganisedCloud::from_frame(&frame_b, cloud_config, None)?;
    let mut cropped_b = cloud_b.clone();
    let mut aligner = Aligner::new();
    let (mut result, mut tracked) = (None, None);
    for _ in 0..runs {
        let t0 = Instant::now();
        cloud_b.update(&frame_b, cloud_config, None)?;
        cloud_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let t0 = Instant::now();
        let r = aligner.align(model, &cloud_b, Affine3A::IDENTITY, icp_config)?;
        icp_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        result = Some(r);
        let t0 = Instant::now();
        cropped_b.update(&frame_b, cloud_config, Some(crop))?;
        let r = aligner.align(model, &cropped_b, Affine3A::IDENTITY, icp_config)?;
        track_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        tracked = Some(r);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let (Some(result), Some(tracked)) = (result, tracked) else {
        return Err("no ICP run".into());
    };

    // model.ply holds the surfels that face camera A (what projective
    // association can match; a nearest-neighbour ICP given the far side
    // too would match it to the near side), model_full.ply all of them.
    let mut facing = SurfelModel::new();
    for i in 0..model.len() {
        if let Some(s) = model.get(i)
            && s.normal.dot(s.position) < 0.0
        {
            facing.try_push(s)?;
        }
    }
    amb_surfel::save_model(
        &out.join("model.ply"),
        &facing,
        PlyEncoding::BinaryLittleEndian,
    )?;
    amb_surfel::save_model(
        &out.join("model_full.ply"),
        model,
        PlyEncoding::BinaryLittleEndian,
    )?;
    let mut f = std::io::BufWriter::new(std::fs::File::create(out.join("frame.ply"))?);
    amb_surfel::write_cloud(&mut f, &cloud_b, PlyEncoding::BinaryLittleEndian)?;
    f.flush()?;
    // The truth for the exported model: the motion after the model's own
    // pose in frame A (the identity for a model made from frame A).
    write_matrix(&out.join("gt.txt"), &(gt * pose_a.camera_from_model))?;
    write_matrix(&out.join("init.txt"), &Affine3A::IDENTITY)?;

    Ok(serde_json::json!({
        "mode": "pair",
        "runs": runs,
        "icp_ms_median": median(&icp_ms),
        "cloud_ms_median": median(&cloud_ms),
        "track_ms_median": median(&track_ms),
        "rot_err_deg": rotation_error_deg(&gt, &motion(result.camera_from_model)),
        "rot_err_vec_deg": rotation_error_vec_deg(&gt, &motion(result.camera_from_model)).to_array(),
        "rot_bound_deg": rotation_bound_deg(&result).length(),
        "trans_err_mm": translation_error_mm(&gt, &motion(result.camera_from_model), centre),
        "pose_a_rot_deg": rotation_error_deg(&Affine3A::IDENTITY, &pose_a.camera_from_model),
        "pose_a_trans_mm": translation_error_mm(&Affine3A::IDENTITY, &pose_a.camera_from_model, centre),
        "max_iterations": icp_config.max_iterations,
        "iterations": result.iterations,
        "status": format!("{:?}", result.status),
        "inliers": result.inliers,
        "rms_residual_mm": f64::from(result.rms_residual) * 1e3,
        "frame_points": cloud_b.valid_count(),
        "exported_model_points": facing.len(),
        "track_rot_err_deg": rotation_error_deg(&gt, &motion(tracked.camera_from_model)),
        "track_trans_err_mm": translation_error_mm(&gt, &motion(tracked.camera_from_model), centre),
        "track_iterations": tracked.iterations,
        "track_points": cropped_b.valid_count(),
        "score_point": centre.to_array(),
    }))
}

/// Sequence mode: see the module docs.
fn sequence(bench: &mut Bench) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let Bench {
        stage,
        model,
        camera_from_hand_a,
        crop_in_model: crop,
        cloud_config,
        icp_config,
        ..
    } = bench;
    let camera_from_hand_a = *camera_from_hand_a;
    let centre = camera_from_hand_a.transform_point3(stage.centre_in_hand());
    // The hand's long axis (its bounding box's longest side), camera frame.
    let (lo, hi) = stage.hand_mesh().bounds().ok_or("the hand mesh is empty")?;
    let size = hi - lo;
    let long = if size.z >= size.x.max(size.y) {
        Vec3::Z
    } else if size.y >= size.x {
        Vec3::Y
    } else {
        Vec3::X
    };
    let axis = camera_from_hand_a.transform_vector3(long).normalize();
    // The library's tracker: the crop box (the one the model was built
    // with, in the model frame) moves with the model, each frame starts
    // from the last good pose.
    let tracker_config = TrackerConfig {
        icp: *icp_config,
        cloud: *cloud_config,
        ..TrackerConfig::default()
    };
    // The turn covers what the wrist turn that built the model showed,
    // -90° to +90° from frame A's orientation; like hand_model, it starts
    // from the known start pose.
    let turned = |deg: f32| {
        Affine3A::from_translation(centre)
            * Affine3A::from_axis_angle(axis, deg.to_radians())
            * Affine3A::from_translation(-centre)
    };
    let mut tracker = Tracker::new(model.clone(), turned(-90.0), Some(*crop), tracker_config)?;
    let (mut frame_ms, mut rot_err, mut trans_err) = (Vec::new(), Vec::new(), Vec::new());
    let mut lost = 0;
    let frames = 180;
    let bar = progress(frames, "frames");
    for f in 1..=frames {
        let truth = turned(-90.0 + f as f32);
        let frame = stage.render(truth * camera_from_hand_a, f)?;
        let t0 = Instant::now();
        if let TrackOutcome::TrackingLost { .. } = tracker.track(&frame)? {
            lost += 1;
        }
        frame_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let pose = tracker.camera_from_model();
        rot_err.push(rotation_error_deg(&truth, &pose));
        trans_err.push(translation_error_mm(&truth, &pose, centre));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    Ok(serde_json::json!({
        "mode": "sequence",
        "frames": frames,
        "frame_ms_median": median(&frame_ms),
        "fps": 1e3 / median(&frame_ms),
        "lost_frames": lost,
        "drift_rot_deg": rot_err.last().copied().unwrap_or(f64::NAN),
        "drift_trans_mm": trans_err.last().copied().unwrap_or(f64::NAN),
        "max_rot_err_deg": max(&rot_err),
        "max_trans_err_mm": max(&trans_err),
    }))
}

/// Precision mode (thesis 4.3.2, Table 4.1): at each position of a 3D grid
/// around frame A's hand position, 10 frames of the still hand with fresh
/// noise are aligned (each from the model's pose in frame A moved by the
/// grid offset); the precision at a position is the standard deviation of
/// the 10 measurements, per camera axis: translation of the hand's centre
/// (mm) and rotation (degrees, small-angle components about the camera
/// axes relative to the mean rotation). Runs that hit the iteration cap
/// are counted (`iteration_capped_runs`) and kept: their pose is the last
/// iterate. Each position also reports the Cramér–Rao bound of its runs'
/// rotation (`rot_bound_deg`, [`rotation_bound_deg`]), from ICP's own
/// information matrix: depth alone with `--photometric-weight 0`, depth
/// and colour by default.
fn precision(bench: &mut Bench) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let Bench {
        stage,
        model,
        camera_from_hand_a,
        crop,
        cloud_config,
        icp_config,
        ..
    } = bench;
    let camera_from_hand_a = *camera_from_hand_a;
    const REPEATS: usize = 10;
    let centre = camera_from_hand_a.transform_point3(stage.centre_in_hand());
    let mut aligner = Aligner::new();
    let mut cloud = OrganisedCloud::from_frame(
        &stage.render(camera_from_hand_a, 0)?,
        cloud_config,
        Some(crop),
    )?;
    // The model's pose in frame A (the identity for a model made from A).
    let pose_a = aligner
        .align(model, &cloud, Affine3A::IDENTITY, icp_config)?
        .camera_from_model;
    let mut rows = Vec::new();
    let mut sequence = 1;
    let mut capped = 0;
    for dz in [-0.1f32, 0.0, 0.1] {
        for dy in [-0.05f32, 0.05] {
            for dx in [-0.1f32, 0.0, 0.1] {
                let offset = Affine3A::from_translation(Vec3::new(dx, dy, dz));
                let guess = offset * pose_a;
                let box_here =
                    OrientedBox::new(offset * crop.camera_from_box(), crop.half_extents())?;
                let mut t = Vec::new();
                let mut r = Vec::new();
                let mut bound = DVec3::ZERO;
                for _ in 0..REPEATS {
                    let frame = stage.render(offset * camera_from_hand_a, sequence)?;
                    sequence += 1;
                    cloud.update(&frame, cloud_config, Some(&box_here))?;
                    let res = aligner.align(model, &cloud, guess, icp_config)?;
                    match res.status {
                        Status::Converged => {}
                        Status::MaxIterations => capped += 1,
                        other => {
                            return Err(format!(
                                "ICP failed at offset ({dx}, {dy}, {dz}): {other:?}"
                            )
                            .into());
                        }
                    }
                    let pose = res.camera_from_model * pose_a.inverse();
                    t.push(pose.transform_point3(centre).as_dvec3() * 1e3);
                    r.push(affine_f64(&pose));
                    bound += rotation_bound_deg(&res) / REPEATS as f64;
                }
                let (st, sr) = (std_dev(&t), rotation_std_deg(&r));
                rows.push(serde_json::json!({
                    "offset_m": [dx, dy, dz],
                    "trans_std_mm": st.to_array(),
                    "rot_std_deg": sr.to_array(),
                    "rot_bound_deg": bound.to_array(),
                }));
            }
        }
    }
    let axis_mean = |key: &str, k: usize| {
        rows.iter()
            .map(|r| r[key][k].as_f64().unwrap_or(f64::NAN))
            .sum::<f64>()
            / rows.len() as f64
    };
    let axis_max = |key: &str| {
        rows.iter()
            .flat_map(|r| (0..3).map(move |k| r[key][k].as_f64().unwrap_or(f64::NAN)))
            .fold(0.0, f64::max)
    };
    Ok(serde_json::json!({
        "mode": "precision",
        "positions": rows.len(),
        "repeats": REPEATS,
        "iteration_capped_runs": capped,
        "trans_std_mm_mean": [axis_mean("trans_std_mm", 0), axis_mean("trans_std_mm", 1), axis_mean("trans_std_mm", 2)],
        "rot_std_deg_mean": [axis_mean("rot_std_deg", 0), axis_mean("rot_std_deg", 1), axis_mean("rot_std_deg", 2)],
        "rot_bound_deg_mean": [axis_mean("rot_bound_deg", 0), axis_mean("rot_bound_deg", 1), axis_mean("rot_bound_deg", 2)],
        "trans_std_mm_max": axis_max("trans_std_mm"),
        "rot_std_deg_max": axis_max("rot_std_deg"),
        "grid": rows,
    }))
}

/// The Cramér–Rao bound of one run's rotation, per camera axis, degrees:
/// `sqrt(diag((JᵀWJ)⁻¹) · rms²)` from the run's own pairs, i.e. the
/// smallest standard deviation any unbiased estimator could reach from
/// these pairs if their residuals were independent with the run's RMS
/// (`JᵀWJ` holds the photometric term too when it is on, in point-to-plane
/// units, see `amb_icp::icp`). The rotation block does not depend on the reference point of
/// the perturbation, so it compares directly with [`rotation_std_deg`].
fn rotation_bound_deg(res: &amb_icp::IcpResult) -> DVec3 {
    let sigma2 = f64::from(res.rms_residual).powi(2);
    let Some(cov) = res.information.try_inverse() else {
        return DVec3::splat(f64::INFINITY);
    };
    DVec3::new(cov[(0, 0)], cov[(1, 1)], cov[(2, 2)]).map(|v| (v * sigma2).sqrt().to_degrees())
}

/// Per-component sample standard deviation.
fn std_dev(v: &[DVec3]) -> DVec3 {
    let n = v.len() as f64;
    let mean = v.iter().copied().sum::<DVec3>() / n;
    let var = v.iter().map(|x| (*x - mean) * (*x - mean)).sum::<DVec3>() / (n - 1.0);
    DVec3::new(var.x.sqrt(), var.y.sqrt(), var.z.sqrt())
}

/// Per-axis standard deviation of rotations, degrees: the small-angle
/// vector of each `R_i · R_0ᵀ`, about its mean.
fn rotation_std_deg(v: &[DAffine3]) -> DVec3 {
    let r0 = v[0].matrix3;
    let w: Vec<DVec3> = v
        .iter()
        .map(|a| {
            let m = a.matrix3 * r0.transpose();
            DVec3::new(
                m.y_axis.z - m.z_axis.y,
                m.z_axis.x - m.x_axis.z,
                m.x_axis.y - m.y_axis.x,
            ) * 0.5
        })
        .collect();
    std_dev(&w) * (180.0 / std::f64::consts::PI)
}

/// Angle of `truth⁻¹ · estimate`, degrees.
fn rotation_error_deg(truth: &Affine3A, estimate: &Affine3A) -> f64 {
    rotation_angle_deg(&(affine_f64(truth).inverse() * affine_f64(estimate)))
}

/// Rotation vector (axis × angle, camera axes) of `truth⁻¹ · estimate`,
/// degrees: the signed error, whose mean over noise seeds is the bias.
fn rotation_error_vec_deg(truth: &Affine3A, estimate: &Affine3A) -> DVec3 {
    let err = affine_f64(truth).inverse() * affine_f64(estimate);
    glam::DQuat::from_mat3(&err.matrix3).to_scaled_axis() * 180.0 / std::f64::consts::PI
}

/// How far `truth⁻¹ · estimate` moves the point `at` (metres), millimetres.
fn translation_error_mm(truth: &Affine3A, estimate: &Affine3A, at: Vec3) -> f64 {
    let err = affine_f64(truth).inverse() * affine_f64(estimate);
    let c = at.as_dvec3();
    (err.transform_point3(c) - c).length() * 1e3
}

/// Rotation angle of a (rigid) transform, degrees.
fn rotation_angle_deg(a: &DAffine3) -> f64 {
    let m = a.matrix3;
    let trace = m.x_axis.x + m.y_axis.y + m.z_axis.z;
    // atan2 of |sin| and cos is accurate for small angles, unlike acos.
    let s = DVec3::new(
        m.y_axis.z - m.z_axis.y,
        m.z_axis.x - m.x_axis.z,
        m.x_axis.y - m.y_axis.x,
    )
    .length()
        * 0.5;
    s.atan2(0.5 * (trace - 1.0)).to_degrees()
}

/// Writes a rigid transform as its 4x4 matrix, row-major, on one line.
fn write_matrix(path: &Path, a: &Affine3A) -> std::io::Result<()> {
    let m = Mat4::from(*a);
    let rows: Vec<String> = (0..4)
        .flat_map(|r| m.row(r).to_array())
        .map(|x| format!("{x:.9}"))
        .collect();
    std::fs::write(path, format!("{}\n", rows.join(" ")))
}
