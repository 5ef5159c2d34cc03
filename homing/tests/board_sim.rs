//! Marker board detection (5.1.2) on the simulated BERT, scored against
//! ground truth (which only these tests read).

use amb_homing::HomingError;
use amb_homing::board::{
    BoardConfig, BoardDetection, BoardLayout, Refinement, board_pose, detect_board,
};
use amb_hw::{Actuators, DepthCamera, JointTarget, RgbdFrame};
use amb_sim::{MarkerBoard, Noise, Rig, Sim};
use glam::{DAffine3, DVec2, DVec3};
use std::path::Path;

/// The BERT rig with its board, noise as given.
fn bert_with_board(noise: Noise) -> Sim {
    let mut rig = Rig::default_rig();
    rig.noise = noise;
    rig.scene.marker_board = Some(MarkerBoard::bert());
    Sim::new(rig, Path::new(".")).expect("built-in rig")
}

/// Drives the neck to encoder angles (degrees) and lets it settle.
fn look(sim: &mut Sim, pan_deg: f64, tilt_deg: f64) {
    sim.command(&[
        JointTarget::new("neck_pan", pan_deg.to_radians(), 1.0),
        JointTarget::new("neck_tilt", tilt_deg.to_radians(), 1.0),
    ])
    .unwrap();
    while !sim.is_settled().unwrap() {
        sim.step();
    }
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}

/// Ground truth: the camera-from-board pose when `frame` was grabbed.
fn true_camera_from_board(sim: &Sim) -> DAffine3 {
    sim.ground_truth().world_from_camera().inverse() * MarkerBoard::bert().world_from_board()
}

fn project(frame: &RgbdFrame, p: DVec3) -> DVec2 {
    let k = frame.intrinsics;
    DVec2::new(
        k.fx as f64 * p.x / p.z + k.cx as f64,
        k.fy as f64 * p.y / p.z + k.cy as f64,
    )
}

/// Detected corners against their ground-truth projections: (mean offset,
/// largest distance), pixels.
fn corner_errors(det: &BoardDetection, frame: &RgbdFrame, cam: &DAffine3) -> (DVec2, f64) {
    let mut sum = DVec2::ZERO;
    let mut worst: f64 = 0.0;
    let mut n = 0.0;
    for (board, px) in det.correspondences() {
        let truth = project(
            frame,
            cam.transform_point3(DVec3::new(board.x, board.y, 0.0)),
        );
        sum += px - truth;
        worst = worst.max((px - truth).length());
        n += 1.0;
    }
    (sum / n, worst)
}

#[test]
fn the_layout_matches_the_simulated_board() {
    let (sim, layout) = (MarkerBoard::bert(), BoardLayout::bert());
    assert_eq!(
        (sim.rows, sim.cols, sim.first_id),
        (layout.rows, layout.cols, layout.first_id)
    );
    assert_eq!(
        (sim.tag_size, sim.spacing),
        (layout.tag_size_m, layout.spacing_m)
    );
    for r in 0..layout.rows {
        for c in 0..layout.cols {
            let a = sim.tag_corners(r, c).map(|p| p.truncate());
            assert_eq!(a, layout.tag_corners(r, c));
        }
    }
}

/// With noise off, every tag is found; AprilTag's own corners are within
/// its refinement's bias of ground truth (this pins down the corner order
/// and the half-pixel convention: either wrong would be off by 0.5 px or a
/// whole tag), and the corners through the edge-refined homography are
/// within 0.02 px.
#[test]
fn noise_free_corners_are_exact() {
    let mut sim = bert_with_board(Noise::off());
    look(&mut sim, 0.0, -20.0);
    let frame = sim.grab().unwrap();
    let det = detect_board(&frame.colour, &BoardLayout::bert(), &BoardConfig::default())
        .unwrap()
        .expect("board in view");
    assert_eq!(
        det.tags.iter().map(|t| t.id).collect::<Vec<_>>(),
        (0..12).collect::<Vec<_>>()
    );
    assert_eq!(det.tags.iter().map(|t| t.hamming).max(), Some(0));
    assert!(det.edge_points > 500, "{} edge points", det.edge_points);
    let cam = true_camera_from_board(&sim);
    let (mean, worst) = corner_errors(&det, &frame, &cam);
    eprintln!("noise off: AprilTag corners mean offset {mean}, worst {worst:.3} px");
    assert!(mean.length() < 0.25, "mean corner offset {mean} px");
    assert!(worst < 0.4, "worst corner error {worst} px");
    let mut worst_fit: f64 = 0.0;
    for (board, _) in det.correspondences() {
        let truth = project(
            &frame,
            cam.transform_point3(DVec3::new(board.x, board.y, 0.0)),
        );
        worst_fit = worst_fit.max((det.project(board) - truth).length());
    }
    let centre = project(&frame, cam.translation);
    let err = (det.centre_px - centre).length();
    eprintln!(
        "noise off: homography corners worst {worst_fit:.4} px, centre error {err:.4} px, rms {:.4} px",
        det.rms_px
    );
    // The simulator renders edge pixels with 34 sub-samples (0.020 px
    // measured here; 0.005 px with 89, which rendered 6× slower).
    assert!(
        worst_fit < 0.03,
        "worst homography corner error {worst_fit} px"
    );
    assert!(err < 0.01, "centre error {err} px");
}

/// AprilTag's corners alone ([`Refinement::Corners`]) still put the centre
/// within a quarter of a pixel, but not within the edge fit's fiftieth.
#[test]
fn corners_alone_are_less_accurate_than_edges() {
    let mut sim = bert_with_board(Noise::default());
    look(&mut sim, 0.0, -20.0);
    let frame = sim.grab().unwrap();
    let cam = true_camera_from_board(&sim);
    let truth = project(&frame, cam.translation);
    let error = |refinement| {
        let config = BoardConfig {
            refinement,
            ..BoardConfig::default()
        };
        let det = detect_board(&frame.colour, &BoardLayout::bert(), &config)
            .unwrap()
            .unwrap();
        (det.centre_px - truth).length()
    };
    let (corners, edges) = (error(Refinement::Corners), error(Refinement::Edges));
    eprintln!("centre error: corners only {corners:.4} px, with edges {edges:.4} px");
    assert!(corners < 0.25 && edges < 0.02 && edges < corners);
}

/// The main figure: with default noise, at true tilt −20° and pan 0°, the
/// board centre from the homography is within 0.02 px of ground truth on
/// every one of 8 frames (the aim was 0.2 px).
#[test]
fn board_centre_is_within_a_fiftieth_of_a_pixel_with_noise() {
    let mut sim = bert_with_board(Noise::default());
    look(&mut sim, 0.0, -20.0);
    let layout = BoardLayout::bert();
    let config = BoardConfig::default();
    let mut errors = Vec::new();
    for _ in 0..8 {
        let frame = sim.grab().unwrap();
        let det = detect_board(&frame.colour, &layout, &config)
            .unwrap()
            .expect("board in view");
        assert_eq!(det.tags.len(), 12);
        let cam = true_camera_from_board(&sim);
        let truth = project(&frame, cam.translation);
        errors.push((det.centre_px - truth).length());
        let (_, worst) = corner_errors(&det, &frame, &cam);
        assert!(worst < 0.5, "worst corner error {worst} px");
        assert!(det.rms_px < 0.1, "rms {} px", det.rms_px);
        let margin = det
            .tags
            .iter()
            .map(|t| t.decision_margin)
            .fold(f32::MAX, f32::min);
        eprintln!(
            "noise on: centre error {:.4} px, rms {:.3} px, worst corner {worst:.3} px, lowest margin {margin:.0}",
            errors.last().unwrap(),
            det.rms_px
        );
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    eprintln!("noise on: centre error mean {mean:.4} px, worst {worst:.4} px over 8 frames");
    assert!(worst < 0.02, "centre errors {errors:?}");
}

/// The pose from the homography agrees with ground truth.
#[test]
fn board_pose_matches_ground_truth() {
    let mut sim = bert_with_board(Noise::default());
    look(&mut sim, 0.0, -20.0);
    let frame = sim.grab().unwrap();
    let det = detect_board(&frame.colour, &BoardLayout::bert(), &BoardConfig::default())
        .unwrap()
        .unwrap();
    let pose = board_pose(&det, &frame.intrinsics).unwrap();
    let truth = true_camera_from_board(&sim);
    let dt = (pose.camera_from_board.translation - truth.translation).length();
    let rel = pose.camera_from_board.matrix3.transpose() * truth.matrix3;
    let angle = ((rel.x_axis.x + rel.y_axis.y + rel.z_axis.z - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    eprintln!(
        "pose: translation error {:.2} mm, rotation error {angle:.3} deg, rms {:.3} px",
        dt * 1e3,
        pose.rms_px
    );
    assert!(dt < 0.002, "translation error {dt} m");
    assert!(angle < 0.2, "rotation error {angle} deg");
    // The homography is that of a rigid board seen through these intrinsics.
    assert!(pose.rms_px < 0.01, "pose rms {} px", pose.rms_px);
}

/// Looking away (pan 60°, well inside the exploratory range [−40°, 80°]):
/// no board, and no error.
#[test]
fn no_board_in_view_is_none() {
    let mut sim = bert_with_board(Noise::default());
    look(&mut sim, 60.0, -20.0);
    let frame = sim.grab().unwrap();
    let found = detect_board(&frame.colour, &BoardLayout::bert(), &BoardConfig::default()).unwrap();
    assert!(found.is_none(), "{found:?}");
}

/// With the board half out of the image (pan 31° puts its centre at the
/// right edge) the visible tags still give the centre, outside the tags
/// that were seen.
#[test]
fn half_a_board_still_gives_its_centre() {
    let mut sim = bert_with_board(Noise::default());
    look(&mut sim, 31.0, -20.0);
    let frame = sim.grab().unwrap();
    let det = detect_board(&frame.colour, &BoardLayout::bert(), &BoardConfig::default())
        .unwrap()
        .expect("half the board is in view");
    let cam = true_camera_from_board(&sim);
    let truth = project(&frame, cam.translation);
    let err = (det.centre_px - truth).length();
    let ids: Vec<u32> = det.tags.iter().map(|t| t.id).collect();
    eprintln!("half board: tags {ids:?}, centre at {truth}, error {err:.4} px");
    assert!(det.tags.len() >= 4 && det.tags.len() <= 8, "tags {ids:?}");
    assert!(err < 0.05, "centre error {err} px");
}

/// A layout of only the top row (ids 0–3) keeps those four tags, counts
/// the other eight as foreign, and its centre is the top row's centre.
#[test]
fn tags_not_in_the_layout_are_ignored() {
    let mut sim = bert_with_board(Noise::default());
    look(&mut sim, 0.0, -20.0);
    let frame = sim.grab().unwrap();
    let top_row = BoardLayout {
        rows: 1,
        ..BoardLayout::bert()
    };
    let det = detect_board(&frame.colour, &top_row, &BoardConfig::default())
        .unwrap()
        .unwrap();
    assert_eq!(
        det.tags.iter().map(|t| t.id).collect::<Vec<_>>(),
        vec![0, 1, 2, 3]
    );
    assert_eq!(det.rejected.foreign_id, 8);
    let board = MarkerBoard::bert();
    let top_centre = board.tag_centre(0, 0).lerp(board.tag_centre(0, 3), 0.5);
    let truth = project(
        &frame,
        true_camera_from_board(&sim).transform_point3(top_centre),
    );
    assert!((det.centre_px - truth).length() < 0.3);
    // More tags than are there: none.
    let strict = BoardConfig {
        min_tags: 5,
        ..BoardConfig::default()
    };
    assert!(
        detect_board(&frame.colour, &top_row, &strict)
            .unwrap()
            .is_none()
    );
}

/// A second copy of tag 0 (pasted onto the wall) makes both copies
/// suspect: both are dropped and the board rests on the other eleven.
/// Tags decided with too small a margin are dropped too.
#[test]
fn duplicate_and_weak_tags_are_dropped() {
    let mut sim = bert_with_board(Noise::default());
    look(&mut sim, 0.0, -20.0);
    let mut frame = sim.grab().unwrap();
    let cam = true_camera_from_board(&sim);
    let board = MarkerBoard::bert();
    // Tag 0 with its white border (10 cells), pasted 150 px to the left.
    let border = board.tag_size / 8.0;
    let c = board.tag_corners(0, 0);
    let (tl, br) = (
        project(
            &frame,
            cam.transform_point3(c[0] + DVec3::new(-border, border, 0.0)),
        ),
        project(
            &frame,
            cam.transform_point3(c[2] + DVec3::new(border, -border, 0.0)),
        ),
    );
    let src = frame.colour.clone();
    for v in tl.y.floor() as u32..=br.y.ceil() as u32 {
        for u in tl.x.floor() as u32..=br.x.ceil() as u32 {
            frame.colour.put_pixel(u - 150, v, *src.get_pixel(u, v));
        }
    }
    let det = detect_board(&frame.colour, &BoardLayout::bert(), &BoardConfig::default())
        .unwrap()
        .unwrap();
    assert_eq!(det.rejected.duplicate, 2);
    assert_eq!(det.tags.len(), 11);
    assert!(det.tags.iter().all(|t| t.id != 0));
    let truth = project(&frame, cam.translation);
    assert!((det.centre_px - truth).length() < 0.02);
    let picky = BoardConfig {
        min_decision_margin: 1000.0,
        ..BoardConfig::default()
    };
    assert!(
        detect_board(&src, &BoardLayout::bert(), &picky)
            .unwrap()
            .is_none()
    );
}

#[test]
fn bad_configs_and_layouts_are_refused() {
    let image = amb_hw::image::RgbImage::new(64, 48);
    let layout = BoardLayout::bert();
    for config in [
        BoardConfig {
            min_tags: 0,
            ..BoardConfig::default()
        },
        BoardConfig {
            max_hamming: 4,
            ..BoardConfig::default()
        },
        BoardConfig {
            decimation: 0.5,
            ..BoardConfig::default()
        },
        BoardConfig {
            min_decision_margin: f32::NAN,
            ..BoardConfig::default()
        },
    ] {
        let err = detect_board(&image, &layout, &config).unwrap_err();
        assert!(matches!(err, HomingError::InvalidConfig { .. }), "{err}");
    }
    let squeezed = BoardLayout {
        spacing_m: 0.04,
        ..layout.clone()
    };
    let err = detect_board(&image, &squeezed, &BoardConfig::default()).unwrap_err();
    assert!(matches!(err, HomingError::InvalidInput { .. }), "{err}");
    let empty = amb_hw::image::RgbImage::new(0, 0);
    assert!(detect_board(&empty, &layout, &BoardConfig::default()).is_err());
    // A blank image is no board, not an error.
    assert!(
        detect_board(&image, &layout, &BoardConfig::default())
            .unwrap()
            .is_none()
    );
}
