//! Injected faults, determinism, repeatability and ground truth.

mod common;

use amb_hw::{Actuators, DepthCamera, HwError};
use amb_sim::{Injection, Noise, Rig, Sim, measure_repeatability};
use std::path::Path;

#[test]
fn dropped_frames_time_out_and_time_still_advances() {
    let mut sim = common::quiet_default();
    sim.inject(Injection::DroppedFrames { frames: 2 }).unwrap();
    assert!(matches!(sim.grab(), Err(HwError::Timeout { .. })));
    assert!(matches!(sim.grab(), Err(HwError::Timeout { .. })));
    let f = sim.grab().unwrap();
    assert_eq!(f.sequence, 1);
    assert!((f.timestamp - 3.0 / 30.0).abs() < 1e-9);
}

#[test]
fn skipped_frames_advance_time_motion_and_pending_drops() {
    let mut sim = common::quiet_default();
    sim.inject(Injection::DroppedFrames { frames: 1 }).unwrap();
    assert!(matches!(sim.skip(), Err(HwError::Timeout { .. })));
    let elbow = sim.joint_index("r_elbow").unwrap();
    sim.command(&[amb_hw::JointTarget::new("r_elbow", 0.1, 0.1)])
        .unwrap();
    for _ in 0..9 {
        sim.skip().unwrap();
    }
    let f = sim.grab().unwrap();
    assert_eq!(f.sequence, 10, "a skipped frame counts in the sequence");
    assert!((f.timestamp - 11.0 / 30.0).abs() < 1e-9);
    // The servo moved 10 frames at 0.1 rad/s (the first grab found it at rest).
    let q = sim.ground_truth().joint_positions()[elbow];
    assert!((q - 10.0 * 0.1 / 30.0).abs() < 1e-9, "elbow at {q}");
}

#[test]
fn frozen_camera_repeats_images_with_new_timestamps() {
    let mut sim = Sim::default_rig().unwrap(); // noise on: live frames differ
    sim.inject(Injection::FrozenCamera { frames: 2 }).unwrap();
    let a = sim.grab().unwrap();
    let b = sim.grab().unwrap();
    let c = sim.grab().unwrap();
    let d = sim.grab().unwrap();
    assert_eq!(a.depth, b.depth);
    assert_eq!(a.depth, c.depth);
    assert_eq!(a.colour, c.colour);
    assert_ne!(c.depth, d.depth, "live again after the freeze");
    assert!(b.timestamp > a.timestamp && b.sequence == a.sequence + 1);
}

#[test]
fn a_blind_depth_camera_gives_no_returns_and_keeps_its_colour() {
    let mut sim = common::quiet_default();
    let before = sim.grab().unwrap();
    sim.inject(Injection::BlindDepth { frames: 2 }).unwrap();
    let a = sim.grab().unwrap();
    assert!(
        a.depth
            .as_slice()
            .iter()
            .all(|&z| !amb_hw::is_valid_depth(z))
    );
    assert_eq!(a.colour, before.colour, "colour unchanged (nothing moved)");
    sim.skip().unwrap(); // a skipped frame is the second blind one
    let b = sim.grab().unwrap();
    assert_eq!(b.depth, before.depth, "returns again after the fault");
}

#[test]
fn encoder_glitch_shifts_the_reading_not_the_joint() {
    let mut sim = common::quiet_default();
    sim.inject(Injection::EncoderGlitch {
        joint: "r_elbow".into(),
        jump: 0.01,
    })
    .unwrap();
    let enc = sim.read_positions().unwrap().positions;
    assert!((enc[5] - 0.01).abs() < 1e-12);
    assert!(sim.ground_truth().joint_positions()[5].abs() < 1e-12);
    assert!(
        sim.inject(Injection::EncoderGlitch {
            joint: "nope".into(),
            jump: 0.1
        })
        .is_err()
    );
}

#[test]
fn occluder_passes_in_front_of_the_camera() {
    let mut sim = common::quiet_default();
    let near = |f: &amb_hw::RgbdFrame| {
        f.depth
            .as_slice()
            .iter()
            .filter(|&&z| z > 0.5 && z < 0.62)
            .count()
    };
    let baseline = near(&sim.grab().unwrap());
    sim.inject(Injection::Occluder {
        frames: 10,
        distance: 0.6,
    })
    .unwrap();
    let mid = (0..6).map(|_| near(&sim.grab().unwrap())).max().unwrap();
    assert!(
        mid > baseline + 10_000,
        "occluder pixels: {mid} vs {baseline}"
    );
    for _ in 0..10 {
        sim.grab().unwrap();
    }
    assert_eq!(near(&sim.grab().unwrap()), baseline, "gone after its pass");
}

#[test]
fn same_seed_same_frames_other_seed_other_noise() {
    let grab = |seed: u64| {
        let mut rig = Rig::default_rig();
        rig.noise.seed = seed;
        Sim::new(rig, Path::new(".")).unwrap().grab().unwrap()
    };
    let (a, b, c) = (grab(5), grab(5), grab(6));
    assert_eq!(a.depth, b.depth);
    assert_eq!(a.colour, b.colour);
    assert_ne!(a.depth, c.depth);
}

#[test]
fn default_rig_sees_its_hand_and_has_no_faults_at_power_on() {
    let mut sim = Sim::default_rig().unwrap();
    let frame = sim.grab().unwrap();
    let gt = sim.ground_truth();
    let hand = gt.camera_from_hand();
    // The hand's centre projects into the image, with valid depth on the
    // hand's surface: in front of its centre by less than the hand's size.
    let centre = hand.transform_point3(glam::DVec3::new(0.0, 0.0, -0.1));
    let z = common::depth_where_projected(&frame, centre).expect("valid depth on the hand");
    let centre = centre.as_vec3();
    assert!(
        z < centre.z && centre.z - z < 0.1,
        "depth {z} vs hand centre {}",
        centre.z
    );
    assert!(centre.z > 0.55 && centre.z < 1.2);
    assert!(sim.faults().is_empty());
    assert!(gt.collision_pairs() > 20);
    assert!(gt.hand_mesh().triangles.len() > 100);
}

#[test]
fn repeatability_follows_joint_play() {
    let pose = vec![0.0; 9];
    let away: Vec<f64> = (0..9).map(|i| if i < 2 { 0.0 } else { 0.15 }).collect();
    let mut rig = Rig::default_rig();
    rig.noise = Noise::off();
    let mut exact = Sim::new(rig.clone(), Path::new(".")).unwrap();
    let r0 = measure_repeatability(&mut exact, &pose, &away, 10, 0.2).unwrap();
    assert!(r0.r < 1e-9, "no play, r = {} mm", r0.r * 1e3);
    rig.noise = Noise::default();
    let mut played = Sim::new(rig, Path::new(".")).unwrap();
    let r = measure_repeatability(&mut played, &pose, &away, 10, 0.2).unwrap();
    assert!(
        r.r > 0.1e-3 && r.r < 0.8e-3,
        "default play, r = {} mm",
        r.r * 1e3
    );
    assert_eq!(r.n, 10);
}
