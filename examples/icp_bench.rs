//! `icp_bench`: scores and times `amb_icp::align` on a simulated pair of
//! Kinect frames of the default rig's hand, and exports the pair for
//! comparison with other ICP implementations.
//!
//! Frame A shows the hand alone (its centre 0.7 m in front of the camera, a
//! wall 0.5 m behind it) with the default Kinect noise; the model is built
//! from A's cloud cropped to a box around the true hand pose (model frame =
//! camera frame of A). Frame B shows the hand after a known motion (3° about
//! the oblique axis (1, 2, 3) through the hand's centre, then 8 mm along
//! (2, −1, 1)), with fresh noise. ICP starts from the identity.
//!
//! ```text
//! cargo run --release --example icp_bench -- --out out/icp_bench --seed 0 --runs 30
//! ```
//! Options: `--max-iterations N` for another ICP iteration cap.
//!
//! Writes `model.ply` (frame-A camera coordinates), `frame.ply` (every valid
//! point of frame B, uncropped), `gt.txt` (the 4x4 mapping the model onto
//! frame B, row-major), `init.txt` (the identity) and `metrics.json`.
//! Ground truth is used here only to render the frames and to score ICP.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use amb_examples::{Args, median, progress, write_metrics};
use amb_hw::image::RgbImage;
use amb_hw::{DepthImage, RgbdFrame};
use amb_icp::{Aligner, IcpConfig};
use amb_sim::kinect::KinectSensor;
use amb_sim::render::{DrawItem, Renderer};
use amb_sim::{DepthNoise, Sim, TriMesh};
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
    let args = Args::parse(&[
        ("out", "output folder (default out/icp_bench)"),
        ("seed", "noise seed (default 0)"),
        ("runs", "number of timed ICP runs (default 30)"),
        (
            "max-iterations",
            "ICP iteration cap (default: IcpConfig's, 30)",
        ),
    ]);
    let seed: u64 = args.get("seed", 0);
    let runs: usize = args.get::<usize>("runs", 30).max(1);
    let out = args.path("out").unwrap_or_else(|| "out/icp_bench".into());
    std::fs::create_dir_all(&out)?;

    // The hand, from the default rig (ground truth: this example renders its
    // own frames and scores ICP against the motion it applies).
    let sim = Sim::default_rig()?;
    let rig = sim.rig();
    let k = rig.camera.intrinsics;
    let truth = sim.ground_truth();
    let hand = truth.hand_mesh();
    if hand.positions.is_empty() {
        return Err("the default rig's hand mesh is empty".into());
    }
    // Centre of the hand's bounding box, in the hand frame.
    let (lo, hi) = hand.positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    let centre_in_hand = 0.5 * (lo + hi);
    // Keep the rig's hand orientation, put the hand's centre on the optical
    // axis at HAND_Z so that it is fully in view.
    let rot = affine_f32(&truth.camera_from_hand()).matrix3;
    let centre = Vec3::new(0.0, 0.0, HAND_Z);
    let camera_from_hand_a = Affine3A {
        matrix3: rot,
        translation: (centre - rot * centre_in_hand).into(),
    };

    // The known motion in the camera frame: model (frame A) -> frame B.
    let axis = Vec3::from_array(MOTION_AXIS).normalize();
    let dir = Vec3::from_array(MOTION_DIR).normalize();
    let gt = Affine3A::from_translation(centre + dir * (MOTION_MM * 1e-3))
        * Affine3A::from_axis_angle(axis, MOTION_DEG.to_radians())
        * Affine3A::from_translation(-centre);
    let camera_from_hand_b = gt * camera_from_hand_a;

    // A wall behind the hand, facing the camera, so that there is background.
    let wall = TriMesh::cuboid(Vec3::new(3.0, 3.0, 0.02));
    let camera_from_wall = Affine3A::from_translation(Vec3::new(0.0, 0.0, HAND_Z + WALL_BEHIND));

    let mut renderer = Renderer::new(k);
    let mut sensor = KinectSensor::new(DepthNoise::default(), rig.noise.colour_sigma, seed);
    // Light from above and behind the camera (unit vector towards the light).
    let light = Vec3::new(-0.3, -0.5, -1.0).normalize();
    let mut grab = |camera_from_hand: Affine3A, sequence: u64| {
        let items = [
            DrawItem {
                mesh: &hand,
                camera_from_mesh: camera_from_hand,
                albedo: Vec3::new(0.7, 0.7, 0.72),
                texture_seed: 1,
            },
            DrawItem {
                mesh: &wall,
                camera_from_mesh: camera_from_wall,
                albedo: Vec3::new(0.6, 0.55, 0.5),
                texture_seed: 2,
            },
        ];
        renderer.rasterise(&items, light);
        let (depth, colour) = sensor.capture(&renderer);
        Ok::<_, Box<dyn std::error::Error>>(RgbdFrame {
            depth: DepthImage::from_vec(k.width, k.height, depth)?,
            colour: RgbImage::from_raw(k.width, k.height, colour)
                .ok_or("colour buffer has the wrong size")?,
            intrinsics: k,
            timestamp: sequence as f64 / 30.0,
            sequence,
        })
    };
    let frame_a = grab(camera_from_hand_a, 0)?;
    let frame_b = grab(camera_from_hand_b, 1)?;

    let cloud_config = CloudConfig::default();
    let crop = OrientedBox::new(
        camera_from_hand_a * Affine3A::from_translation(centre_in_hand),
        Vec3::splat(CROP_HALF),
    )?;
    let cloud_a = OrganisedCloud::from_frame(&frame_a, &cloud_config, Some(&crop))?;
    let model = SurfelModel::from_cloud(&cloud_a, Affine3A::IDENTITY)?;

    // Timed runs, each from the identity: the full-frame cloud of frame B
    // (what the exported frame.ply holds), ICP against it, and the
    // tracker's per-frame work (the cloud inside the crop box placed at the
    // last pose, then ICP). Buffers persist across runs as in a tracker:
    // every run does all of the per-frame work, none of the allocation.
    let mut icp_config = IcpConfig::default();
    icp_config.max_iterations = args.get("max-iterations", icp_config.max_iterations);
    let bar = progress(runs as u64, "icp runs");
    let mut cloud_ms = Vec::with_capacity(runs);
    let mut icp_ms = Vec::with_capacity(runs);
    let mut track_ms = Vec::with_capacity(runs);
    let mut cloud_b = OrganisedCloud::from_frame(&frame_b, &cloud_config, None)?;
    let mut cropped_b = cloud_b.clone();
    let mut aligner = Aligner::new();
    let mut result = None;
    let mut tracked = None;
    for _ in 0..runs {
        let t0 = Instant::now();
        cloud_b.update(&frame_b, &cloud_config, None)?;
        cloud_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let t0 = Instant::now();
        let r = aligner.align(&model, &cloud_b, Affine3A::IDENTITY, &icp_config)?;
        icp_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        result = Some(r);
        let t0 = Instant::now();
        cropped_b.update(&frame_b, &cloud_config, Some(&crop))?;
        let r = aligner.align(&model, &cropped_b, Affine3A::IDENTITY, &icp_config)?;
        track_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        tracked = Some(r);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let (Some(result), Some(tracked)) = (result, tracked) else {
        return Err("no ICP run".into());
    };

    // Error transform truth⁻¹ · estimate, in f64; translation error at the
    // hand's centre.
    let rot_err_deg = rotation_error_deg(&gt, &result.camera_from_model);
    let trans_err_mm = translation_error_mm(&gt, &result.camera_from_model, centre);

    amb_surfel::save_model(
        &out.join("model.ply"),
        &model,
        PlyEncoding::BinaryLittleEndian,
    )?;
    let mut f = std::io::BufWriter::new(std::fs::File::create(out.join("frame.ply"))?);
    amb_surfel::write_cloud(&mut f, &cloud_b, PlyEncoding::BinaryLittleEndian)?;
    f.flush()?;
    write_matrix(&out.join("gt.txt"), &gt)?;
    write_matrix(&out.join("init.txt"), &Affine3A::IDENTITY)?;

    let metrics = serde_json::json!({
        "seed": seed,
        "runs": runs,
        "icp_ms_median": median(&icp_ms),
        "cloud_ms_median": median(&cloud_ms),
        "track_ms_median": median(&track_ms),
        "track_rot_err_deg": rotation_error_deg(&gt, &tracked.camera_from_model),
        "track_trans_err_mm": translation_error_mm(&gt, &tracked.camera_from_model, centre),
        "track_iterations": tracked.iterations,
        "track_points": cropped_b.valid_count(),
        "score_point": centre.to_array(),
        "rot_err_deg": rot_err_deg,
        "trans_err_mm": trans_err_mm,
        "max_iterations": icp_config.max_iterations,
        "iterations": result.iterations,
        "status": format!("{:?}", result.status),
        "inliers": result.inliers,
        "rms_residual_mm": f64::from(result.rms_residual) * 1e3,
        "model_points": model.len(),
        "frame_points": cloud_b.valid_count(),
    });
    write_metrics(&out, &metrics)?;
    Ok(())
}

fn affine_f32(a: &DAffine3) -> Affine3A {
    Affine3A::from_mat4(a_mat4(a))
}

fn a_mat4(a: &DAffine3) -> Mat4 {
    glam::DMat4::from(*a).as_mat4()
}

fn affine_f64(a: &Affine3A) -> DAffine3 {
    DAffine3::from_mat4(Mat4::from(*a).as_dmat4())
}

/// Angle of `truth⁻¹ · estimate`, degrees.
fn rotation_error_deg(truth: &Affine3A, estimate: &Affine3A) -> f64 {
    rotation_angle_deg(&(affine_f64(truth).inverse() * affine_f64(estimate)))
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
