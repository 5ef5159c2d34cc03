//! The cardboard simulator of `amb-sim` as the robot sees it: the top
//! camera's image and calibration, the arms parked out of view. Ground
//! truth (`BoxTruth`) is used by the tests for scoring only.

#![allow(dead_code)] // each test file takes what it needs

use amb_boxmodel::outline::{Outline, OutlineConfig, extract_outline};
use amb_hw::{Actuators, DepthCamera, JointTarget};
use amb_sim::cardboard::{BoxSpec, CARD_Z, CardboardConfig, CardboardNoise, CardboardSim};
use glam::{DAffine3, DQuat, DVec2, DVec3};
use image::RgbImage;

/// A world with `spec` at the default pose, noise on with `seed`.
pub fn world(spec: BoxSpec, seed: u64) -> CardboardSim {
    let config = CardboardConfig {
        noise: CardboardNoise {
            seed,
            ..CardboardNoise::default()
        },
        ..CardboardConfig::default()
    };
    let sim = CardboardSim::new(spec, config).unwrap();
    park_suction_arm(&sim);
    sim
}

/// Moves the suction arm up and away, out of the top camera's view (the
/// robot knows its own arm; the thesis raises it to look).
pub fn park_suction_arm(sim: &CardboardSim) {
    let mut arm = sim.suction_arm();
    arm.command(&[
        JointTarget::new("suction_x", 0.40, 0.10),
        JointTarget::new("suction_y", 0.45, 0.10),
        JointTarget::new("suction_lift", 0.30, 0.10),
    ])
    .unwrap();
    while !arm.is_settled().unwrap() {
        sim.step();
    }
}

/// The table frame of the outline module: the card's plane (z = CARD_Z
/// in the world), z up towards the camera, x and y the world's.
pub fn camera_from_table(sim: &CardboardSim) -> DAffine3 {
    sim.top_camera().world_from_camera().inverse()
        * DAffine3::from_translation(DVec3::new(0.0, 0.0, CARD_Z))
}

/// The top camera's next colour image.
pub fn top_image(sim: &CardboardSim) -> RgbImage {
    sim.top_camera().grab().unwrap().colour
}

/// Outline settings for the simulator's top view: regions under 2 000 px²
/// (0.005 m²) are not a box, and no morphological cleaning, which would
/// close Box A's 3 mm (2 px) notch between its flaps.
pub fn outline_config() -> OutlineConfig {
    OutlineConfig {
        min_area_px: 2_000.0,
        clean_radius_px: 0,
        ..OutlineConfig::default()
    }
}

/// The outline of the box in the top image.
pub fn outline(sim: &CardboardSim, image: &RgbImage) -> Outline {
    let k = sim.top_camera().intrinsics();
    extract_outline(image, &k, &camera_from_table(sim), &outline_config()).unwrap()
}

/// Drives the suction arm's joints to `targets` (full speed) and waits.
pub fn settle(sim: &CardboardSim, targets: &[(&str, f64)]) {
    let mut arm = sim.suction_arm();
    let t: Vec<JointTarget> = targets
        .iter()
        .map(|&(j, p)| JointTarget::new(j, p, 1.0))
        .collect();
    arm.command(&t).unwrap();
    while !arm.is_settled().unwrap() {
        sim.step();
    }
}

/// The experimenter's set-up, reading the ground truth: lets go of the
/// card if the cup holds it, grips it at card point `grip` and slides it to
/// card pose (x, y, yaw), the cup turning the shorter way. Returns the
/// cup's poses (x, y, yaw) when it gripped and where it stopped, from the
/// arm's encoders (what the robot knows of how it moved the box).
pub fn hold_at(sim: &CardboardSim, grip: DVec2, target: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    if sim.suction_arm().is_holding() {
        settle(sim, &[("suction_vacuum", 0.0)]);
        settle(sim, &[("suction_lift", 0.1)]);
    }
    let start = sim.ground_truth().world_from_card();
    let at = start.transform_point3(grip.extend(0.0));
    settle(
        sim,
        &[
            ("suction_x", at.x),
            ("suction_y", at.y),
            ("suction_yaw", 0.0),
        ],
    );
    settle(sim, &[("suction_lift", 0.0)]);
    settle(sim, &[("suction_vacuum", 1.0)]);
    let cup = |sim: &CardboardSim| {
        let mut arm = sim.suction_arm();
        let q = arm.read_positions().unwrap().positions;
        let at = |n: &str| q[arm.joint_index(n).unwrap()];
        [at("suction_x"), at("suction_y"), at("suction_yaw")]
    };
    let gripped = cup(sim);
    let start_yaw = start.matrix3.x_axis.y.atan2(start.matrix3.x_axis.x);
    let turn = (target[2] - start_yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    let goal = planar(target).transform_point3(grip.extend(0.0));
    settle(
        sim,
        &[
            ("suction_x", goal.x),
            ("suction_y", goal.y),
            ("suction_yaw", turn),
        ],
    );
    (gripped, cup(sim))
}

/// The planar pose (x, y, yaw) in the world.
pub fn planar(p: [f64; 3]) -> DAffine3 {
    DAffine3::from_rotation_translation(DQuat::from_rotation_z(p[2]), DVec3::new(p[0], p[1], 0.0))
}
