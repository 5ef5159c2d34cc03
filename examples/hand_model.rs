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
use amb_examples::{Args, median, rig_from_args, write_metrics};
use amb_sim::render::{DrawItem, IdealFrame, Renderer};
use amb_sim::stage::visuals_in_link_frame;
use amb_sim::{Sim, TriMesh};
use amb_surfel::{FusionConfig, PlyEncoding};
use glam::{DMat3, DVec3, Vec3};
use kiddo::{ImmutableKdTree, SquaredEuclidean};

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
    let truth = TrueHand::new(&sim, 0.25e-6, seed)?;
    let visible = truth.visible_in_any(&scan.true_camera_from_hand, sim.rig().camera.intrinsics);
    let model_from_hand = scan.true_camera_from_hand[0];
    let samples: Vec<[f64; 3]> = truth
        .samples
        .iter()
        .map(|(p, _)| model_from_hand.transform_point3(*p).as_dvec3().to_array())
        .collect();
    // Align the model to the mesh samples by ICP (each surfel has a true
    // surface point; many samples lie where the camera never looked, so
    // they are the target, not the source), then measure both ways.
    let sample_tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&samples);
    let surfels: Vec<DVec3> = scan
        .model
        .positions()
        .iter()
        .map(|p| p.as_dvec3())
        .collect();
    let aligned = align_points(&surfels, &samples, &sample_tree, 50);
    let model_pts: Vec<[f64; 3]> = aligned.iter().map(|p| p.to_array()).collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&model_pts);
    let nearest = |t: &ImmutableKdTree<f64, 3>, p: &[f64; 3]| {
        t.nearest_one::<SquaredEuclidean>(p).distance.sqrt()
    };
    let d: Vec<f64> = samples.iter().map(|p| nearest(&tree, p)).collect();
    let d_visible: Vec<f64> = d
        .iter()
        .zip(&visible)
        .filter(|(_, v)| **v)
        .map(|(d, _)| *d)
        .collect();
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let surfel_d: Vec<f64> = model_pts.iter().map(|p| nearest(&sample_tree, p)).collect();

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
        "model_rms_mm": rms(&d_visible) * 1e3,
        "model_rms_all_mm": rms(&d) * 1e3,
        "visible_fraction": d_visible.len() as f64 / d.len().max(1) as f64,
        "covered_fraction_2mm": d_visible.iter().filter(|&&x| x < 0.002).count() as f64 / d_visible.len().max(1) as f64,
        "surfel_rms_mm": rms(&surfel_d) * 1e3,
        "surfel_err_mm_p50": percentile(&surfel_d, 0.5) * 1e3,
        "surfel_err_mm_p90": percentile(&surfel_d, 0.9) * 1e3,
        "surfel_err_mm_p99": percentile(&surfel_d, 0.99) * 1e3,
        "track_rot_err_deg_max": errors.iter().map(|e| e.0).fold(0.0, f64::max),
        "track_trans_err_mm_max": errors.iter().map(|e| e.1).fold(0.0, f64::max),
        "track_rot_err_deg_final": errors.last().map_or(f64::NAN, |e| e.0),
        "track_trans_err_mm_final": errors.last().map_or(f64::NAN, |e| e.1),
        "mesh_samples": samples.len(),
        "wall_s": wall_s,
    });
    write_metrics(&out, &metrics)?;
    Ok(())
}

/// The true outer surface of the hand, as samples with outward normals
/// (hand frame), and the robot's solids for visibility tests.
struct TrueHand {
    /// Points sampled uniformly by area on the hand link's visual geometry,
    /// without those inside another closed (convex primitive) visual of the
    /// robot: the hand is a union of overlapping primitives, and the parts
    /// of one inside another are not surface. Meshes read from files are
    /// not known to be closed, so they exclude nothing.
    samples: Vec<(Vec3, Vec3)>,
    /// Every visual of the robot in the hand frame (at the end of the scan;
    /// the links turned by the wrist keep their pose relative to the hand).
    solids: Vec<TriMesh>,
}

impl TrueHand {
    fn new(sim: &Sim, area_per: f64, seed: u64) -> Result<Self, amb_sim::SimError> {
        let hand_name = sim.rig().hand_link;
        let hand_index = sim.ground_truth().robot().link_index(&hand_name);
        let visuals = visuals_in_link_frame(sim, &hand_name)?;
        let of_hand: Vec<bool> = visuals.iter().map(|v| Some(v.link) == hand_index).collect();
        let solids: Vec<TriMesh> = visuals.into_iter().map(|v| v.mesh).collect();
        let mut samples = Vec::new();
        for (k, mesh) in solids.iter().enumerate() {
            if !of_hand[k] {
                continue;
            }
            for (p, n) in sample_surface(mesh, area_per, seed.wrapping_add(k as u64)) {
                let hidden = solids
                    .iter()
                    .enumerate()
                    .any(|(j, other)| j != k && other.closed && inside_convex(other, p));
                if !hidden {
                    samples.push((p, n));
                }
            }
        }
        Ok(Self { samples, solids })
    }

    /// Whether each sample was visible to the depth sensor in at least one
    /// of the frames `camera_from_hand`: in the image, 0.5–4 m away, facing
    /// the camera at less than the sensor's 75° grazing cut-off, and not
    /// hidden by any solid (noise-free z-buffer of all solids, 2 mm
    /// tolerance).
    fn visible_in_any(
        &self,
        camera_from_hand: &[glam::Affine3A],
        k: amb_hw::Intrinsics,
    ) -> Vec<bool> {
        let mut renderer = Renderer::new(k);
        let mut ideal = IdealFrame::new();
        let mut seen = vec![false; self.samples.len()];
        let cos_max = 75f32.to_radians().cos();
        let w = k.width as usize;
        for pose in camera_from_hand {
            let items: Vec<DrawItem<'_>> = self
                .solids
                .iter()
                .map(|m| DrawItem {
                    mesh: m,
                    camera_from_mesh: *pose,
                    albedo: Vec3::ONE,
                    texture_seed: 0,
                })
                .collect();
            renderer.render(&items, Vec3::NEG_Z, &mut ideal);
            for (s, (p, n)) in seen.iter_mut().zip(&self.samples) {
                if *s {
                    continue;
                }
                let p_c = pose.transform_point3(*p);
                let n_c = pose.transform_vector3(*n);
                if !(0.5..=4.0).contains(&p_c.z) || n_c.dot(-p_c.normalize()) < cos_max {
                    continue;
                }
                let Some(px) = k.project(p_c).filter(|px| k.contains(*px)) else {
                    continue;
                };
                let i = (px.y.round() as usize).min(k.height as usize - 1) * w
                    + (px.x.round() as usize).min(w - 1);
                let inv = ideal.inv_depth[i];
                *s = inv > 0.0 && p_c.z <= 1.0 / inv + 0.002;
            }
        }
        seen
    }
}

/// Whether `p` is strictly inside a closed convex mesh wound
/// counter-clockwise from outside (behind every face plane by 0.1 mm).
fn inside_convex(mesh: &TriMesh, p: Vec3) -> bool {
    mesh.triangles.iter().all(|t| {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let n = (b - a).cross(c - a);
        let len = n.length();
        len == 0.0 || (p - a).dot(n) / len < -1e-4
    })
}

/// Points sampled uniformly by area on `mesh`, about one per `area_per`
/// square metres (deterministic for a seed), with their triangle's unit
/// normal (outward for a counter-clockwise mesh).
fn sample_surface(mesh: &TriMesh, area_per: f64, seed: u64) -> Vec<(Vec3, Vec3)> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut uniform = move || {
        // xorshift64*: enough for sampling positions on triangles.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut out = Vec::new();
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize].as_dvec3());
        let cross = (b - a).cross(c - a);
        let area = 0.5 * cross.length();
        let normal = cross.normalize_or_zero().as_vec3();
        let expected = area / area_per;
        let mut n = expected.floor() as usize;
        if uniform() < expected - n as f64 {
            n += 1;
        }
        for _ in 0..n {
            let (mut r1, mut r2) = (uniform(), uniform());
            if r1 + r2 > 1.0 {
                (r1, r2) = (1.0 - r1, 1.0 - r2);
            }
            out.push(((a + (b - a) * r1 + (c - a) * r2).as_vec3(), normal));
        }
    }
    out
}

/// Rigidly aligns `points` to `target` by point-to-point ICP with nearest
/// neighbours from `tree` (pairs closer than 10 mm, the closed-form
/// rotation of Kabsch/Horn each iteration), as MeshLab's alignment does;
/// returns the moved points.
fn align_points(
    points: &[DVec3],
    target: &[[f64; 3]],
    tree: &ImmutableKdTree<f64, 3>,
    iterations: usize,
) -> Vec<DVec3> {
    let mut moved = points.to_vec();
    for _ in 0..iterations {
        let pairs: Vec<(DVec3, DVec3)> = moved
            .iter()
            .filter_map(|p| {
                let nn = tree.nearest_one::<SquaredEuclidean>(&p.to_array());
                (nn.distance < 1e-4).then(|| (*p, DVec3::from_array(target[nn.item as usize])))
            })
            .collect();
        if pairs.len() < 3 {
            break;
        }
        let n = pairs.len() as f64;
        let (cp, cq) = pairs
            .iter()
            .fold((DVec3::ZERO, DVec3::ZERO), |(a, b), (p, q)| {
                (a + *p, b + *q)
            });
        let (cp, cq) = (cp / n, cq / n);
        let mut h = nalgebra::Matrix3::<f64>::zeros();
        for (p, q) in &pairs {
            let (a, b) = (*p - cp, *q - cq);
            h += nalgebra::Vector3::new(a.x, a.y, a.z)
                * nalgebra::Vector3::new(b.x, b.y, b.z).transpose();
        }
        let svd = h.svd(true, true);
        let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
            break;
        };
        let mut r = vt.transpose() * u.transpose();
        if r.determinant() < 0.0 {
            let mut v = vt.transpose();
            v.column_mut(2).neg_mut();
            r = v * u.transpose();
        }
        let rot = DMat3::from_cols_array(&[
            r[(0, 0)],
            r[(1, 0)],
            r[(2, 0)],
            r[(0, 1)],
            r[(1, 1)],
            r[(2, 1)],
            r[(0, 2)],
            r[(1, 2)],
            r[(2, 2)],
        ]);
        let t = cq - rot * cp;
        let mut step = 0.0f64;
        for p in &mut moved {
            let q = rot * *p + t;
            step = step.max((q - *p).length());
            *p = q;
        }
        if step < 1e-7 {
            break;
        }
    }
    moved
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

/// The `q`-quantile of `values` (nearest rank).
fn percentile(values: &[f64], q: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 * q) as usize).min(v.len().saturating_sub(1)))
        .copied()
        .unwrap_or(f64::NAN)
}

fn centroid(points: &[Vec3]) -> Vec3 {
    points.iter().copied().sum::<Vec3>() / points.len().max(1) as f32
}
