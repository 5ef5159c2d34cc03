//! The haptic hinge test (6.4.4.3) on the cardboard simulator, noise on:
//! the profile recorded over one of Box B's hinges, then the same motion
//! over another true hinge (no abort) and over card with no hinge (an
//! abort, before the simulator records any damage).
//!
//! Setting the box down at a pose (which hinge lies on the ideal hinge
//! line) is the experimenter's job here and reads the simulator's ground
//! truth; the haptic test itself sees only the arm's encoder and effort.

use amb_boxmodel::hinge::{
    EffortProfile, HapticConfig, HapticMonitor, HapticVerdict, play_test_motion,
};
use amb_sim::FaultKind;
use amb_sim::cardboard::{BoxSpec, CardboardConfig, CardboardSim, TEST_JOINT};
use glam::DVec2;

mod sim;
use sim::hold_at;

#[test]
fn a_true_hinge_passes_and_card_without_one_aborts_before_any_damage() {
    let sim = CardboardSim::new(BoxSpec::box_b(), CardboardConfig::default()).unwrap();
    let config = HapticConfig::default();
    let half_pi = std::f64::consts::FRAC_PI_2;
    let mut arm = sim.test_arm();
    let mut camera = sim.front_camera();
    let top = 0.9;
    let speed = 0.2;
    let mut play = |monitor: Option<&mut HapticMonitor>| {
        play_test_motion(
            &mut arm,
            &mut camera,
            TEST_JOINT,
            top,
            speed,
            monitor,
            5000,
            |_, _| Ok(()),
        )
        .unwrap()
    };

    // The baseline: Box B's +x hinge on the ideal hinge line.
    hold_at(&sim, DVec2::ZERO, [0.75, 0.01, -half_pi]);
    let known = play(None);
    assert!(known.abort.is_none() && known.max_phase > top - 0.01);
    let run: Vec<(f64, f64)> = known
        .samples
        .iter()
        .take_while(|s| s.phase < known.max_phase - 1e-3)
        .map(|s| (s.phase, s.force_n))
        .collect();
    let profile = EffortProfile::from_run(&run, &config).unwrap();
    assert!(profile.points().len() > 40);

    // Another true hinge (the −x arm's): no abort, the whole motion.
    hold_at(&sim, DVec2::ZERO, [0.75, 0.01, half_pi]);
    let mut monitor = HapticMonitor::new(profile.clone(), config.clone()).unwrap();
    let other = play(Some(&mut monitor));
    assert!(
        other.abort.is_none(),
        "a true hinge was called absent: {:?}",
        other.abort
    );
    assert!(other.max_phase > top - 0.01);
    assert!(
        monitor.worst_excess_n() < 2.0,
        "{}",
        monitor.worst_excess_n()
    );

    // No hinge: the −y arm is solid card.
    hold_at(&sim, DVec2::new(0.0, 0.02), [0.75, 0.0, 0.0]);
    let mut monitor = HapticMonitor::new(profile, config).unwrap();
    let solid = play(Some(&mut monitor));
    let Some(HapticVerdict::Abort { phase, .. }) = solid.abort else {
        panic!(
            "no abort over solid card: worst excess {}",
            monitor.worst_excess_n()
        );
    };
    assert!(phase < 0.35, "aborted late, at {:.1}°", phase.to_degrees());
    let damage: Vec<_> = sim
        .faults()
        .into_iter()
        .filter(|f| !matches!(f.kind, FaultKind::JointLimit { .. }))
        .collect();
    assert!(damage.is_empty(), "{damage:?}");
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}
