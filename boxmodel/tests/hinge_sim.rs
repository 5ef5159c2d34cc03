//! A potential hinge placed near a real one of Box B is tested on the
//! cardboard simulator (noise on), end to end through amb-boxmodel: the
//! outline and the colour model from the top camera, the box's pose in the
//! front camera from the two cameras' calibration, planar tracking of the
//! front camera's frames while the test motion bends the card, the haptic
//! test against a recorded profile, the visual test, and eq. 6.15.
//!
//! The experimenter (this test) puts the box down so that the real hinge
//! lies on the ideal hinge line and places the potential hinge 12 and 4 mm
//! off it, reading the simulator's ground truth; amb-boxmodel sees only the
//! cameras, the arm's encoder and its effort.

use amb_boxmodel::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
use amb_boxmodel::hinge::{EffortProfile, HapticConfig, HapticMonitor, play_test_motion};
use amb_boxmodel::model::{BoxModel, BoxModelConfig};
use amb_boxmodel::outline::{OutlineConfig, extract_outline};
use amb_boxmodel::refine::{RefineConfig, TestFrame, refine_hinge, visual_test};
use amb_boxmodel::track::{BoxState, BoxTracker, Motion, TrackerConfig};
use amb_hw::DepthCamera;
use amb_sim::cardboard::{BoxSpec, CARD_Z, CardboardConfig, CardboardSim, TEST_JOINT};
use glam::{DAffine3, DVec2, DVec3};

mod sim;
use sim::{hold_at, planar};

#[test]
fn a_misplaced_hinge_on_box_b_is_found_present_and_moved_onto_the_real_one() {
    let sim = CardboardSim::new(BoxSpec::box_b(), CardboardConfig::default()).unwrap();
    let config = FitnessConfig::default();

    // From above: the outline, the model, its pose and its colours.
    let mut top = sim.top_camera();
    let frame = top.grab().unwrap();
    let k_top = frame.intrinsics;
    let world_from_table = DAffine3::from_translation(DVec3::new(0.0, 0.0, CARD_Z));
    let top_from_world = top.world_from_camera().inverse();
    let outline = extract_outline(
        &frame.colour,
        &k_top,
        &(top_from_world * world_from_table),
        &OutlineConfig::default(),
    )
    .unwrap();
    let model = BoxModel::from_polygon(&outline.polygon_m, &BoxModelConfig::default()).unwrap();
    let seen_from_box =
        world_from_table * DAffine3::from_translation(model.centre_in_input().extend(0.0));
    let top_features = FrameFeatures::new(&frame.colour, &config).unwrap();
    let colour = ColourModel::from_state(
        &top_features,
        &model,
        &k_top,
        &(top_from_world * seen_from_box),
        &[],
        &config,
    )
    .unwrap();
    // The box slid so its +x hinge lies on the ideal hinge line; where it is
    // now follows from the cup's motion (it moves rigidly with the cup).
    let (gripped, now) = hold_at(
        &sim,
        DVec2::ZERO,
        [0.75, 0.01, -std::f64::consts::FRAC_PI_2],
    );
    let world_from_box = planar(now) * planar(gripped).inverse() * seen_from_box;

    // The potential hinge: the real +x hinge (card x = 0.06) moved 12 mm and
    // 4 mm outwards at its two ends (about 2.3° off).
    let truth = sim.ground_truth();
    let box_from_world = world_from_box.inverse();
    let to_model = |card: DVec2| {
        box_from_world
            .transform_point3(truth.world_from_card().transform_point3(card.extend(0.0)))
            .truncate()
    };
    let real = (
        to_model(DVec2::new(0.06, -0.05)),
        to_model(DVec2::new(0.06, 0.05)),
    );
    let j = model.nearest_edge_point(to_model(DVec2::new(0.072, -0.05)));
    let k = model.nearest_edge_point(to_model(DVec2::new(0.064, 0.05)));
    let start = (j.min(k), j.max(k));
    let mut with = model.clone();
    with.add_hinge(start.0, start.1).unwrap();

    // The hinge test, tracked by the front camera.
    let mut front = sim.front_camera();
    let k_front = front.intrinsics();
    let front_from_box = front.world_from_camera().inverse() * world_from_box;
    let fitness = Fitness::new(&with, colour.clone(), &config).unwrap();
    let mut tracker = BoxTracker::new(
        fitness,
        k_front,
        BoxState {
            camera_from_box: front_from_box,
            angles: vec![0.0],
        },
        TrackerConfig::default(),
    )
    .unwrap();
    let mut arm = sim.test_arm();
    // A profile recorded on a known hinge: here the same motion over
    // this one, with the haptic monitor watching the second run.
    let known = play_test_motion(
        &mut arm,
        &mut front,
        TEST_JOINT,
        0.9,
        0.2,
        None,
        5000,
        |_, _| Ok(()),
    )
    .unwrap();
    let run: Vec<(f64, f64)> = known
        .samples
        .iter()
        .take_while(|s| s.phase < known.max_phase - 1e-3)
        .map(|s| (s.phase, s.force_n))
        .collect();
    let haptic = HapticConfig::default();
    let mut monitor =
        HapticMonitor::new(EffortProfile::from_run(&run, &haptic).unwrap(), haptic).unwrap();
    let mut frames = Vec::new();
    let mut boxfit = Vec::new();
    let mut count = 0;
    let motion = play_test_motion(
        &mut arm,
        &mut front,
        TEST_JOINT,
        0.9,
        0.2,
        Some(&mut monitor),
        5000,
        |frame, _| {
            count += 1;
            if count % 6 != 0 {
                return Ok(());
            }
            let features = tracker.features(&frame.colour)?;
            let step = tracker.track(&features, &Motion::Planar { hinge: 0 })?;
            boxfit.push(step.scores.boxfit);
            frames.push(TestFrame {
                features,
                camera_from_box: step.state.camera_from_box,
                angles: vec![],
            });
            Ok(())
        },
    )
    .unwrap();
    assert!(
        motion.abort.is_none(),
        "a real hinge felt absent: {:?}",
        motion.abort
    );
    let visual = visual_test(&boxfit, 0.45);
    let r = refine_hinge(
        &model,
        &colour,
        &config,
        &k_front,
        &frames,
        start,
        &RefineConfig::default(),
    )
    .unwrap();
    let p = model.edge_points();
    let (e0, e1) = (p[r.hinge.0], p[r.hinge.1]);
    // Each refined end's distance from the real hinge's line, and the angle.
    let dir = (real.1 - real.0).normalize();
    let off = |e: DVec2| (e - real.0).perp_dot(dir).abs();
    let pos_err = 0.5 * (off(e0) + off(e1));
    let d = (e1 - e0).normalize();
    let ang_err = d.perp_dot(dir).abs().asin();
    let start_err = 0.5 * (off(p[start.0]) + off(p[start.1]));
    eprintln!(
        "{} frames tracked, min boxfit {:.3} (visual test {}), start {:.1} mm off; refined {:.2} mm, {:.2}° (mean boxfit {:.3} from {:.3}, {} candidates)",
        frames.len(),
        boxfit.iter().cloned().fold(f64::INFINITY, f64::min),
        if visual { "passed" } else { "failed" },
        start_err * 1e3,
        pos_err * 1e3,
        ang_err.to_degrees(),
        r.mean_boxfit,
        r.start_boxfit,
        r.candidates
    );
    assert!(r.mean_boxfit >= r.start_boxfit);
    assert!(visual, "the real hinge failed the visual test: {boxfit:?}");
    assert!(
        pos_err < 0.002 && ang_err < 1f64.to_radians(),
        "refined {:.2} mm, {:.2}° off",
        pos_err * 1e3,
        ang_err.to_degrees()
    );
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}
