//! Frame-rate benchmarks of the simulator (docs/BENCHMARKS.md).
//!
//! `cargo bench -p amb-sim --bench render`
//!
//! - `grab/default_rig`: one full RGB-D frame of the built-in rig with all
//!   noise on: one 30 Hz actuator step with collision checks, rasterisation,
//!   shading, the Kinect depth model and colour noise.
//! - `grab/default_rig_noise_off`: the same with every noise source off.
//! - `step/default_rig_moving`: one actuator step (joint motion and
//!   collision checks) without rendering.
//! - `kinect/apply`: the depth sensor model alone on a rendered frame.
//! - `held/kinect_grab`: one RGB-D frame (noise on) with a printed box
//!   (`assets/text_objects/crackers.json`) held in the hand beside it.
//! - `held/zoom_grab_zoom_1`, `held/zoom_grab_zoom_5`: one 2048x1536 zoom
//!   camera photo of the same scene at the widest and tightest zoom: six
//!   actuator steps (the 0.2 s capture delay), rasterisation, shading on two
//!   threads, lens blur, colour noise.

use amb_hw::{Actuators, DepthCamera, JointTarget, ZoomCamera};
use amb_sim::render::{DrawItem, IdealFrame, Renderer};
use amb_sim::{DepthNoise, Noise, ObjectSpec, Rig, Sim, TriMesh};
use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Affine3A, DAffine3, DMat3, DVec3, Vec3};
use rand::SeedableRng;
use std::hint::black_box;
use std::path::Path;

fn moving_sim(noise: Noise) -> Sim {
    let mut rig = Rig::default_rig();
    rig.noise = noise;
    let mut sim = Sim::new(rig, Path::new(".")).expect("default rig");
    // Keep the arm moving through the whole benchmark: a slow sweep of
    // shoulder and elbow, so that every frame includes a collision check.
    let targets: Vec<JointTarget> = ["r_shoulder_yaw", "r_elbow"]
        .iter()
        .map(|j| JointTarget::new(*j, 0.3, 0.001))
        .collect();
    sim.command(&targets).expect("command");
    sim
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("grab");
    let mut sim = moving_sim(Noise::default());
    g.bench_function("default_rig", |b| {
        b.iter(|| black_box(sim.grab().expect("grab")))
    });
    let mut sim = moving_sim(Noise::off());
    g.bench_function("default_rig_noise_off", |b| {
        b.iter(|| black_box(sim.grab().expect("grab")))
    });
    g.finish();

    // Actuator stepping alone: the arm sweeps back and forth so that every
    // step moves joints and runs the collision checks.
    let mut sim = moving_sim(Noise::default());
    let mut out = true;
    c.bench_function("step/default_rig_moving", |b| {
        b.iter(|| {
            if sim.is_settled().expect("settled") {
                out = !out;
                let q = if out { 0.3 } else { 0.0 };
                sim.command(&[JointTarget::new("r_shoulder_yaw", q, 0.2)])
                    .expect("command");
            }
            sim.step()
        })
    });

    // The sensor model alone, on an ideal frame of the hand in front of a wall.
    let sim = Sim::default_rig().expect("default rig");
    let gt = sim.ground_truth();
    let hand = gt.hand_mesh();
    let wall = TriMesh::cuboid(Vec3::new(4.0, 4.0, 0.05));
    let camera_from_hand =
        Affine3A::from_cols_array(&gt.camera_from_hand().to_cols_array().map(|v| v as f32));
    let items = [
        DrawItem {
            mesh: &hand,
            camera_from_mesh: camera_from_hand,
            albedo: Vec3::splat(0.8),
            texture_seed: 1,
        },
        DrawItem {
            mesh: &wall,
            camera_from_mesh: Affine3A::from_translation(Vec3::new(0.0, 0.0, 1.5)),
            albedo: Vec3::splat(0.7),
            texture_seed: 2,
        },
    ];
    let mut renderer = Renderer::new(sim.intrinsics());
    let mut ideal = IdealFrame::new();
    c.bench_function("render/hand_and_wall", |b| {
        b.iter(|| renderer.render(black_box(&items), Vec3::NEG_Z, &mut ideal))
    });
    let noise = DepthNoise::default();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
    let mut scratch = amb_sim::kinect::KinectScratch::default();
    let mut out = vec![0.0f32; 640 * 480];
    c.bench_function("kinect/apply", |b| {
        b.iter(|| noise.apply(black_box(&ideal), 640, &mut rng, &mut scratch, &mut out))
    });
}

/// The built-in rig (noise on) holding the crackers box beside its hand,
/// its front towards the depth camera.
fn holding_sim() -> Sim {
    let mut sim = Sim::default_rig().expect("default rig");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/text_objects/crackers.json");
    let spec = ObjectSpec::from_json_file(&path).expect("crackers");
    let gt = sim.ground_truth();
    let world_from_camera = gt.world_from_camera();
    let world_from_hand = gt.world_from_link("r_hand").expect("hand");
    let hand = (world_from_camera.inverse() * world_from_hand).translation;
    // Box x → camera x, y → camera z (front −y faces the camera), z → −y.
    let camera_from_object = DAffine3::from_mat3_translation(
        DMat3::from_cols(DVec3::X, DVec3::Z, DVec3::NEG_Y),
        hand + DVec3::new(-0.12, -0.04, 0.04),
    );
    let world_from_object = world_from_camera * camera_from_object;
    sim.present_object(&spec, world_from_object)
        .expect("present");
    sim.grasp_presented(world_from_hand.inverse() * world_from_object)
        .expect("grasp");
    sim
}

fn bench_held(c: &mut Criterion) {
    let mut g = c.benchmark_group("held");
    let mut sim = holding_sim();
    g.bench_function("kinect_grab", |b| {
        b.iter(|| black_box(sim.grab().expect("grab")))
    });
    let mut camera = sim.zoom_camera().expect("zoom camera");
    for level in [0, 3] {
        camera.set_zoom(level).expect("zoom");
        let name = format!("zoom_grab_zoom_{}", camera.zoom_levels()[level]);
        g.bench_function(name, |b| {
            b.iter(|| black_box(camera.grab().expect("photo")))
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}

criterion_group! {
    name = held;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(5));
    targets = bench_held
}

criterion_main!(benches, held);
