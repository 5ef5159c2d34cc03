//! Finding the hand by waving it on the simulator (thesis 4.2.1), with
//! noise and the distractor on, scored against ground truth.
//!
//! Criterion: the detection's box has IoU ≥ 0.5 with the projected box of
//! everything the waved joint moves, and contains the centre of the hand
//! mesh's projected box. The first is what a wave can reveal at all (on
//! BERT the wrist moves only the hand, so it is the hand's box; on arm7 the
//! last joint turns the wrist link with the tool, and both wave); 0.5 is
//! the usual detection threshold, and an 8-px block grid caps the IoU of a
//! ~90 px box near 0.85. The second is what the next stage needs: centring
//! (4.2.2) drives the box centre to the image centre, and the hand model
//! (4.2.3) is cut from the box.

use std::path::Path;

use amb_hw::{Actuators, DepthCamera};
use amb_kinid::{WaveConfig, WaveDetection, find_hand};
use amb_sim::Sim;
use glam::DVec3;

/// Pixel bounding box `[u0, v0, u1, v1]` of camera-frame points, clipped
/// to the image (pixel `u` covers `[u − 0.5, u + 0.5)`).
fn project_box(sim: &Sim, points_in_camera: impl IntoIterator<Item = DVec3>) -> [f64; 4] {
    let k = sim.intrinsics();
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for q in points_in_camera {
        assert!(q.z > 0.1, "point behind the camera");
        let u = k.fx as f64 * q.x / q.z + k.cx as f64;
        let v = k.fy as f64 * q.y / q.z + k.cy as f64;
        b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
    }
    [
        (b[0] + 0.5).max(0.0),
        (b[1] + 0.5).max(0.0),
        (b[2] + 0.5).min(k.width as f64),
        (b[3] + 0.5).min(k.height as f64),
    ]
}

/// Projected box of the true hand mesh (ground truth, for scoring only).
fn hand_box(sim: &Sim) -> [f64; 4] {
    let truth = sim.ground_truth();
    let camera_from_hand = truth.camera_from_hand();
    let points: Vec<DVec3> = truth
        .hand_mesh()
        .positions
        .iter()
        .map(|p| camera_from_hand.transform_point3(p.as_dvec3()))
        .collect();
    project_box(sim, points)
}

/// Projected box of everything the waved joint moves: the visuals of every
/// link below it. On BERT that is the hand; on arm7 the last joint turns
/// the wrist link as well as the tool, and the wave shows both.
fn moved_box(sim: &Sim, joint: &str) -> [f64; 4] {
    let truth = sim.ground_truth();
    let robot = truth.robot();
    let camera_from_world = truth.world_from_camera().inverse();
    let below = |mut link: usize| {
        while let Some(j) = robot.links[link].parent_joint {
            if robot.joints[j].name == joint {
                return true;
            }
            link = robot.joints[j].parent;
        }
        false
    };
    let mut points = Vec::new();
    for (_, link) in robot.links.iter().enumerate().filter(|(i, _)| below(*i)) {
        let camera_from_link = camera_from_world * truth.world_from_link(&link.name).unwrap();
        for v in &link.visuals {
            let f = camera_from_link * v.link_from_mesh;
            points.extend(
                v.mesh
                    .positions
                    .iter()
                    .map(|p| f.transform_point3(p.as_dvec3())),
            );
        }
    }
    assert!(!points.is_empty(), "joint {joint} moves no visual");
    project_box(sim, points)
}

fn area(b: [f64; 4]) -> f64 {
    (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0)
}

fn iou(a: [f64; 4], b: [f64; 4]) -> f64 {
    let i = [
        a[0].max(b[0]),
        a[1].max(b[1]),
        a[2].min(b[2]),
        a[3].min(b[3]),
    ];
    let inter = area(i);
    inter / (area(a) + area(b) - inter)
}

/// Waves the default joint (the last) and scores the detection: IoU with
/// the box of what the joint moves, IoU with the hand mesh's box, and
/// whether the detection contains the hand's box centre.
fn wave_and_score(sim: &mut Sim, label: &str) -> (WaveDetection, f64, f64, bool) {
    let joint = sim.joints().last().unwrap().name.clone();
    let (moved, hand_only) = (moved_box(sim, &joint), hand_box(sim));
    let theta0 = sim.read_positions().unwrap().positions;
    let start = std::time::Instant::now();
    let hand = find_hand(sim, &WaveConfig::default()).expect("hand found");
    // The episode ends where it started, settled (up to the joint play).
    assert!(sim.is_settled().unwrap());
    for (now, before) in sim.read_positions().unwrap().positions.iter().zip(&theta0) {
        assert!((now - before).abs() < 1e-3, "{now} vs {before}");
    }
    let bbox = hand.bbox.map(f64::from);
    let (score, score_hand) = (iou(bbox, moved), iou(bbox, hand_only));
    let centre = [
        0.5 * (hand_only[0] + hand_only[2]),
        0.5 * (hand_only[1] + hand_only[3]),
    ];
    let contains =
        (bbox[0]..bbox[2]).contains(&centre[0]) && (bbox[1]..bbox[3]).contains(&centre[1]);
    // Best score of a block outside the moved body's box (distractor,
    // background, the rest of the arm).
    let outside = (0..hand.blocks_y)
        .flat_map(|by| (0..hand.blocks_x).map(move |bx| (bx, by)))
        .filter(|&(bx, by)| {
            let b = [bx, by, bx + 1, by + 1].map(|v| f64::from(v * hand.block));
            area([
                b[0].max(moved[0]),
                b[1].max(moved[1]),
                b[2].min(moved[2]),
                b[3].min(moved[3]),
            ]) == 0.0
        })
        .map(|(bx, by)| hand.correlation[(by * hand.blocks_x + bx) as usize])
        .fold(f32::NEG_INFINITY, f32::max);
    eprintln!(
        "{label}: {} episode(s), {} blocks, bbox {:?}; moved body {:?}: IoU {score:.2}; \
         hand mesh {:?}: IoU {score_hand:.2}, centre inside: {contains}; \
         hand score {:.2} (best {:.2}), best outside {outside:.2}; {:.1} s",
        hand.episodes,
        hand.blocks.len(),
        hand.bbox,
        moved.map(|v| v.round()),
        hand_only.map(|v| v.round()),
        hand.hand_correlation,
        hand.best_correlation,
        start.elapsed().as_secs_f64()
    );
    (hand, score, score_hand, contains)
}

#[test]
fn finds_the_hand_on_the_default_rig_in_one_episode() {
    let mut sim = Sim::default_rig().unwrap();
    let (hand, score, score_hand, contains) = wave_and_score(&mut sim, "bert");
    assert_eq!(hand.episodes, 1);
    assert!(score >= 0.5, "IoU {score}");
    assert!(
        score_hand >= 0.5,
        "IoU with the hand mesh's box {score_hand}"
    );
    assert!(contains, "the hand's centre is outside the detection");
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}

#[test]
fn finds_the_hand_on_the_arm7_rig() {
    let rig = Path::new(env!("CARGO_MANIFEST_DIR")).join("../hw/sim/assets/arm7/rig.toml");
    let mut sim = Sim::from_rig_file(&rig).unwrap();
    let (hand, score, _, contains) = wave_and_score(&mut sim, "arm7");
    assert_eq!(hand.episodes, 1);
    assert!(score >= 0.5, "IoU {score}");
    assert!(contains, "the hand's centre is outside the detection");
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}

#[test]
fn an_unknown_joint_is_refused_before_anything_moves() {
    let mut sim = Sim::default_rig().unwrap();
    let config = WaveConfig {
        joint: Some("r_wrist_twist".into()),
        ..WaveConfig::default()
    };
    assert!(matches!(
        find_hand(&mut sim, &config),
        Err(amb_kinid::KinidError::UnknownJoint { .. })
    ));
    assert_eq!(sim.time(), 0.0, "no frame was grabbed");
}
