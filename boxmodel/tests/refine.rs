//! Eq. 6.15: a potential hinge placed 1.5 cm and 3° off the card's real
//! one is moved onto it by the frames of a test motion that bends the real
//! one (ray-cast with noise; the box pose as the tracker would hold it).

use amb_boxmodel::fitness::{ColourModel, FitnessConfig, FrameFeatures};
use amb_boxmodel::model::{BoxModel, BoxModelConfig};
use amb_boxmodel::refine::{RefineConfig, TestFrame, refine_hinge};
use amb_hw::Intrinsics;
use glam::{DAffine3, DVec2};

mod scene;
use scene::{HALF_X, HALF_Y, camera_from_world, render};

#[test]
fn a_misplaced_hinge_is_moved_onto_the_real_one_within_2_mm_and_1_degree() {
    let k = Intrinsics::kinect_v1();
    let config = FitnessConfig::default();
    let corners = [
        DVec2::new(-HALF_X, -HALF_Y),
        DVec2::new(HALF_X, -HALF_Y),
        DVec2::new(HALF_X, HALF_Y),
        DVec2::new(-HALF_X, HALF_Y),
    ];
    let model = BoxModel::from_polygon(
        &corners,
        &BoxModelConfig {
            root_point: DVec2::new(-0.07, 0.0),
            ..BoxModelConfig::default()
        },
    )
    .unwrap();
    let world_from_card = DAffine3::from_rotation_z(0.1);
    let pose = camera_from_world() * world_from_card;
    let flat = FrameFeatures::new(&render(world_from_card, 0.0, 5.0, 1), &config).unwrap();
    let colour = ColourModel::from_state(&flat, &model, &k, &pose, &[], &config).unwrap();
    let frames: Vec<TestFrame> = (0..=10)
        .map(|t| TestFrame {
            features: FrameFeatures::new(
                &render(world_from_card, (4.0 * t as f64).to_radians(), 5.0, 10 + t),
                &config,
            )
            .unwrap(),
            camera_from_box: pose,
            angles: vec![],
        })
        .collect();
    // The real hinge runs along x = 0; the potential one from (15, −100) mm
    // to (25, 100) mm.
    let a = model.nearest_edge_point(DVec2::new(0.015, -HALF_Y));
    let b = model.nearest_edge_point(DVec2::new(0.025, HALF_Y));
    let r = refine_hinge(
        &model,
        &colour,
        &config,
        &k,
        &frames,
        (a.min(b), a.max(b)),
        &RefineConfig::default(),
    )
    .unwrap();
    let p = model.edge_points();
    let (e0, e1) = (p[r.hinge.0], p[r.hinge.1]);
    // Distance of each end from the real hinge line x = 0, and the angle.
    let pos_err = 0.5 * (e0.x.abs() + e1.x.abs());
    let d = e1 - e0;
    let ang_err = d.x.atan2(d.y).abs().min((-d.x).atan2(-d.y).abs());
    eprintln!(
        "refined to {e0} – {e1}: {:.2} mm, {:.2}° (boxfit {:.3} from {:.3}, {} candidates)",
        pos_err * 1e3,
        ang_err.to_degrees(),
        r.mean_boxfit,
        r.start_boxfit,
        r.candidates
    );
    assert!(
        pos_err < 0.002 && ang_err < 1f64.to_radians(),
        "refined to {e0} – {e1}: {:.1} mm, {:.2}° (boxfit {:.3} from {:.3}, {} candidates)",
        pos_err * 1e3,
        ang_err.to_degrees(),
        r.mean_boxfit,
        r.start_boxfit,
        r.candidates
    );
    assert!(r.mean_boxfit > r.start_boxfit);
    // The hinge angle followed the motion (to 40°) up to its sign.
    let last = r.angles.last().unwrap().abs().to_degrees();
    assert!((last - 40.0).abs() < 3.0, "final angle {last}°");
}
