//! Scoring a surfel hand model against the simulator's true hand mesh
//! (thesis 4.3.3's protocol; ground truth, for evaluation only). Shared by
//! the `hand_model` and `bootstrap` examples.
//!
//! Points are sampled uniformly on the true hand mesh (one per 0.25 mm²),
//! placed in the model frame with the true pose of the hand in that frame,
//! and aligned with the model by point-to-point ICP (as the thesis aligned
//! its 3dMD scan in MeshLab); the model RMS is over the samples the sensor
//! could see in at least one of the given frames.

use amb_sim::render::{DrawItem, IdealFrame, Renderer};
use amb_sim::stage::visuals_in_link_frame;
use amb_sim::{Sim, TriMesh};
use amb_surfel::SurfelModel;
use glam::{Affine3A, DMat3, DVec3, Vec3};
use kiddo::{ImmutableKdTree, SquaredEuclidean};

/// How well a surfel model matches the true hand, millimetres.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelScore {
    /// RMS distance from each visible mesh sample to the nearest surfel.
    pub rms_visible_mm: f64,
    /// The same over every sample of the outer surface.
    pub rms_all_mm: f64,
    /// Fraction of the samples that were visible.
    pub visible_fraction: f64,
    /// Fraction of the visible samples within 2 mm of a surfel.
    pub covered_fraction_2mm: f64,
    /// RMS distance from each surfel to the nearest mesh sample.
    pub surfel_rms_mm: f64,
    /// Median surfel error.
    pub surfel_err_mm_p50: f64,
    /// 90th percentile of the surfel error.
    pub surfel_err_mm_p90: f64,
    /// 99th percentile of the surfel error.
    pub surfel_err_mm_p99: f64,
    /// Mesh samples.
    pub samples: usize,
}

/// Scores `model` (in the model frame) given the true `model_from_hand`
/// and the true `camera_from_hand` of the frames it was built from (for
/// visibility).
///
/// # Errors
/// Simulator errors reading the hand's visuals.
pub fn score_model(
    sim: &Sim,
    model: &SurfelModel,
    model_from_hand: Affine3A,
    camera_from_hand: &[Affine3A],
    seed: u64,
) -> Result<ModelScore, amb_sim::SimError> {
    let truth = TrueHand::new(sim, 0.25e-6, seed)?;
    let visible = truth.visible_in_any(camera_from_hand, sim.rig().camera.intrinsics);
    let samples: Vec<[f64; 3]> = truth
        .samples
        .iter()
        .map(|(p, _)| model_from_hand.transform_point3(*p).as_dvec3().to_array())
        .collect();
    // Align the model to the mesh samples by ICP (each surfel has a true
    // surface point; many samples lie where the camera never looked, so
    // they are the target, not the source), then measure both ways.
    let sample_tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&samples);
    let surfels: Vec<DVec3> = model.positions().iter().map(|p| p.as_dvec3()).collect();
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
    Ok(ModelScore {
        rms_visible_mm: rms(&d_visible) * 1e3,
        rms_all_mm: rms(&d) * 1e3,
        visible_fraction: d_visible.len() as f64 / d.len().max(1) as f64,
        covered_fraction_2mm: d_visible.iter().filter(|&&x| x < 0.002).count() as f64
            / d_visible.len().max(1) as f64,
        surfel_rms_mm: rms(&surfel_d) * 1e3,
        surfel_err_mm_p50: percentile(&surfel_d, 0.5) * 1e3,
        surfel_err_mm_p90: percentile(&surfel_d, 0.9) * 1e3,
        surfel_err_mm_p99: percentile(&surfel_d, 0.99) * 1e3,
        samples: samples.len(),
    })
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
pub fn sample_surface(mesh: &TriMesh, area_per: f64, seed: u64) -> Vec<(Vec3, Vec3)> {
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

/// The `q`-quantile of `values` (nearest rank).
pub fn percentile(values: &[f64], q: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 * q) as usize).min(v.len().saturating_sub(1)))
        .copied()
        .unwrap_or(f64::NAN)
}

/// Mean of `points`.
pub fn centroid(points: &[Vec3]) -> Vec3 {
    points.iter().copied().sum::<Vec3>() / points.len().max(1) as f32
}
