//! Hinge tests end to end on the cardboard simulator (noise on), through
//! `amb_boxmodel::explore::BoxExplorer`: the survey from the top camera,
//! the effort profile over a known hinge, then a potential hinge placed
//! off a real one of Box B (found present and moved onto it by eq. 6.15
//! and the least-squares polish) and one across the solid arm (found
//! absent by the haptic test, before any damage).
//!
//! The experimenter (this test) names the known hinge and the potential
//! hinges from the simulator's ground truth, as the thesis's experimenter
//! did by hand; the explorer sees only the cameras, the arms' encoders and
//! the effort.

use amb_boxmodel::explore::{
    AbsentReason, BoxExplorer, Devices, ExploreConfig, RigCalibration, Verdict,
};
use amb_boxmodel::outline::OutlineConfig;
use amb_sim::cardboard::{BoxSpec, CARD_Z};
use glam::{DAffine3, DVec2};

mod sim;

#[test]
fn a_misplaced_hinge_is_moved_onto_the_real_one_and_solid_card_aborts() {
    let world = sim::world(BoxSpec::box_b(), 3);
    let ideal = world.ideal_hinge();
    let calibration = RigCalibration::new(
        world.top_camera().world_from_camera(),
        world.front_camera().world_from_camera(),
        CARD_Z,
        DVec2::from_array(ideal.centre),
        ideal.direction().truncate(),
    );
    let config = ExploreConfig {
        outline: OutlineConfig {
            min_area_px: 2_000.0,
            clean_radius_px: 0,
            ..OutlineConfig::default()
        },
        ..ExploreConfig::default()
    };
    let devices = Devices {
        gripper: world.suction_arm(),
        tester: world.test_arm(),
        top: world.top_camera(),
        front: world.front_camera(),
    };
    let mut explorer = BoxExplorer::survey(devices, calibration, config).unwrap();

    // Scoring and set-up only: Box B's card frame in the model's frame.
    let model_from_card: DAffine3 =
        explorer.world_from_box().inverse() * world.ground_truth().world_from_card();
    let to_model = |x: f64, y: f64| {
        model_from_card
            .transform_point3(DVec2::new(x, y).extend(0.0))
            .truncate()
    };
    let snap =
        |explorer: &BoxExplorer<_, _, _, _>, p: DVec2| explorer.model().nearest_edge_point(p);

    // The known hinge: Box B's +x hinge (card x = 0.06).
    let known = (
        snap(&explorer, to_model(0.06, -0.05)),
        snap(&explorer, to_model(0.06, 0.05)),
    );
    let (profile, _) = explorer.record_profile(known).unwrap();

    // The +y hinge (card y = 0.06, x from −0.06 to 0.04), its ends moved
    // 9 and 4 mm across it.
    let (ra, rb) = (to_model(-0.06, 0.06), to_model(0.04, 0.06));
    let start = (
        snap(&explorer, to_model(-0.06, 0.069)),
        snap(&explorer, to_model(0.04, 0.056)),
    );
    let test = explorer.test_hinge(start, &profile).unwrap();
    let Verdict::Present { axis, .. } = test.verdict else {
        panic!("the real hinge was not found present: {:?}", test.verdict);
    };
    let dir = (rb - ra).normalize();
    let off = |e: DVec2| (e - ra).perp_dot(dir).abs();
    let p = explorer.model().edge_points();
    let start_err = 0.5 * (off(p[start.0]) + off(p[start.1]));
    let pos_err = 0.5 * (off(axis.0) + off(axis.1));
    let d = (axis.1 - axis.0).normalize();
    let ang_err = d.perp_dot(dir).abs().atan2(d.dot(dir).abs());
    eprintln!(
        "{} frames, start {:.1} mm off; refined {:.2} mm, {:.2}°",
        test.frames.len(),
        start_err * 1e3,
        pos_err * 1e3,
        ang_err.to_degrees()
    );
    assert!(start_err > 0.004);
    assert!(test.motion.as_ref().is_some_and(|m| m.abort.is_none()));
    assert!(
        pos_err < 0.002 && ang_err < 1f64.to_radians(),
        "refined {:.2} mm, {:.2}° off",
        pos_err * 1e3,
        ang_err.to_degrees()
    );

    // Across the −y arm, which is solid card: the haptic test aborts.
    let solid = (
        snap(&explorer, to_model(-0.05, -0.10)),
        snap(&explorer, to_model(0.05, -0.10)),
    );
    let test = explorer.test_hinge(solid, &profile).unwrap();
    assert!(
        matches!(
            test.verdict,
            Verdict::Absent(AbsentReason::HapticAbort { phase, .. }) if phase < 0.35
        ),
        "{:?}",
        test.verdict
    );
    assert!(world.faults().is_empty(), "{:?}", world.faults());
}
