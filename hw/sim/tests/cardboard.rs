//! The cardboard world of thesis Chapter 6: rendering, arms, the hinge
//! test's physics, the effort stream, faults, specs and seeds.

use amb_hw::{Actuators, DepthCamera, EffortSensor, HwError, JointTarget};
use amb_sim::FaultKind;
use amb_sim::cardboard::geometry::point_in_polygon;
use amb_sim::cardboard::{
    BoxSpec, BoxSpecError, CARD_Z, CardboardConfig, CardboardNoise, CardboardSim, Contact,
    HingeSpec,
};
use glam::{DVec2, DVec3};

fn quiet() -> CardboardConfig {
    CardboardConfig {
        noise: CardboardNoise::off(),
        ..CardboardConfig::default()
    }
}

/// Moves the suction arm and waits until it settles.
fn move_cup(sim: &CardboardSim, targets: &[(&str, f64)]) {
    let mut arm = sim.suction_arm();
    let t: Vec<JointTarget> = targets
        .iter()
        .map(|&(j, p)| JointTarget::new(j, p, 1.0))
        .collect();
    arm.command(&t).unwrap();
    for _ in 0..3000 {
        if arm.is_settled().unwrap() {
            return;
        }
        sim.step();
    }
    panic!("suction arm did not settle");
}

/// Puts the box at (x, y, yaw) and grips it with the cup at world (cx, cy).
fn place_and_grip(sim: &CardboardSim, pose: [f64; 3], cup: [f64; 2]) {
    sim.place_box(pose[0], pose[1], pose[2]).unwrap();
    move_cup(sim, &[("suction_x", cup[0]), ("suction_y", cup[1])]);
    move_cup(sim, &[("suction_lift", 0.0)]);
    move_cup(sim, &[("suction_vacuum", 1.0)]);
    assert!(sim.suction_arm().is_holding());
}

/// Box B with its +x arm's hinge (card x = 0.06) exactly on the ideal
/// hinge (world y = −0.05, along +x), the arm on the lifted side, held at
/// the centre face; `shift` moves the box across the line (towards +y).
fn box_b_over_hinge(shift: f64) -> CardboardSim {
    let sim = CardboardSim::new(BoxSpec::box_b(), quiet()).unwrap();
    let y = 0.01 + shift;
    place_and_grip(&sim, [0.75, y, -std::f64::consts::FRAC_PI_2], [0.75, y]);
    sim
}

/// Box B with its solid −y arm over the ideal line: no hinge between the
/// finger and the cup.
fn box_b_no_hinge() -> CardboardSim {
    let sim = CardboardSim::new(BoxSpec::box_b(), quiet()).unwrap();
    place_and_grip(&sim, [0.75, 0.0, 0.0], [0.75, 0.02]);
    sim
}

/// Plays the test motion to `phase` at `speed`, returning (phase, noise-free
/// force magnitude, contact) at every 100 Hz sample.
fn play(sim: &CardboardSim, phase: f64, speed: f64) -> Vec<(f64, f64, Contact)> {
    let mut arm = sim.test_arm();
    arm.command(&[JointTarget::new("test_phase", phase, speed)])
        .unwrap();
    let truth = sim.ground_truth();
    let mut out = Vec::new();
    while !arm.is_settled().unwrap() {
        sim.advance(0.01);
        let p = arm.read_positions().unwrap().positions[0];
        out.push((p, truth.finger_force().length(), truth.contact()));
        assert!(out.len() < 100_000);
    }
    out
}

fn is_blue(px: &[u8]) -> bool {
    px[2] as f32 > 1.5 * px[1] as f32 && px[2] > 60
}

#[test]
fn top_camera_sees_box_b_where_the_geometry_says() {
    let sim = CardboardSim::new(BoxSpec::box_b(), quiet()).unwrap();
    let mut cam = sim.top_camera();
    let frame = cam.grab().unwrap();
    let world_from_camera = cam.world_from_camera();
    let truth = sim.ground_truth();
    let outline: Vec<DVec2> = truth
        .outline_in_world()
        .iter()
        .map(|p| p.truncate())
        .collect();
    let k = frame.intrinsics;
    let (mut seen, mut expected, mut wrong) = (0usize, 0usize, 0usize);
    let (mut sum_seen, mut sum_exp) = (DVec2::ZERO, DVec2::ZERO);
    for v in 0..k.height {
        for u in 0..k.width {
            // The ray of pixel (u, v) meets the card plane at...
            let ray_c = DVec3::new(
                (u as f64 - k.cx as f64) / k.fx as f64,
                (v as f64 - k.cy as f64) / k.fy as f64,
                1.0,
            );
            let ray_w = world_from_camera.transform_vector3(ray_c);
            let o = world_from_camera.translation;
            let s = (CARD_Z - o.z) / ray_w.z;
            let hit = (o + ray_w * s).truncate();
            let inside = point_in_polygon(hit, &outline);
            let blue = is_blue(frame.colour.get_pixel(u, v).0.as_slice());
            let px = DVec2::new(u as f64, v as f64);
            if inside {
                expected += 1;
                sum_exp += px;
            }
            if blue {
                seen += 1;
                sum_seen += px;
            }
            wrong += (inside != blue) as usize;
        }
    }
    // Projected area: the card plane is 0.799 m from a fronto-parallel camera.
    let scale = 525.0 / (0.80 - CARD_Z);
    let area_px = BoxSpec::box_b().area() * scale * scale;
    assert!(
        (expected as f64 - area_px).abs() < 0.01 * area_px,
        "{expected} vs {area_px}"
    );
    assert!(
        (seen as f64 - area_px).abs() < 0.02 * area_px,
        "{seen} vs {area_px}"
    );
    let perimeter_px = 1.3 * scale; // Box B's outline is about 1.3 m long
    assert!(
        (wrong as f64) < 0.5 * perimeter_px,
        "{wrong} pixels disagree"
    );
    let c_seen = sum_seen / seen as f64;
    let c_exp = sum_exp / expected as f64;
    assert!(c_seen.distance(c_exp) < 0.5, "{c_seen} vs {c_exp}");
}

/// Mean luminance of the top image at world points.
fn luminance_at(frame: &amb_hw::RgbdFrame, cam: &amb_sim::cardboard::BoxCamera, p: DVec3) -> f64 {
    let pc = cam
        .world_from_camera()
        .inverse()
        .transform_point3(p)
        .as_vec3();
    let px = frame.intrinsics.project(pc).unwrap();
    let c = frame
        .colour
        .get_pixel(px.x.round() as u32, px.y.round() as u32)
        .0;
    c.iter().map(|&v| v as f64).sum::<f64>() / 3.0
}

/// Ratio of the image's brightness on a card line to that 6 mm either side
/// of it, averaged along the line's middle 80%.
fn line_contrast(
    sim: &CardboardSim,
    frame: &amb_hw::RgbdFrame,
    cam: &amb_sim::cardboard::BoxCamera,
    a: [f64; 2],
    b: [f64; 2],
) -> f64 {
    let world_from_card = sim.ground_truth().world_from_card();
    let (a, b) = (DVec2::from_array(a), DVec2::from_array(b));
    let n = (b - a).normalize().perp();
    let (mut on, mut off) = (0.0, 0.0);
    for i in 0..=20 {
        let p = a.lerp(b, 0.1 + 0.8 * i as f64 / 20.0);
        let w = |q: DVec2| world_from_card.transform_point3(q.extend(0.0));
        on += luminance_at(frame, cam, w(p));
        off += 0.5
            * (luminance_at(frame, cam, w(p + n * 0.006))
                + luminance_at(frame, cam, w(p - n * 0.006)));
    }
    on / off
}

#[test]
fn hinges_and_decoys_appear_as_lines_and_plain_card_does_not() {
    let spec = BoxSpec::box_a();
    let sim = CardboardSim::new(spec.clone(), quiet()).unwrap();
    let mut cam = sim.top_camera();
    let frame = cam.grab().unwrap();
    for (i, h) in spec.hinges.iter().enumerate() {
        let r = line_contrast(&sim, &frame, &cam, h.a, h.b);
        assert!(r < 0.90, "hinge {i}: contrast {r}");
    }
    for (i, d) in spec.decoys.iter().enumerate() {
        let r = line_contrast(&sim, &frame, &cam, d.a, d.b);
        assert!(r < 0.75, "decoy {i}: contrast {r}");
    }
    // A line across the plain back panel, where nothing is drawn.
    let r = line_contrast(&sim, &frame, &cam, [0.06, -0.05], [0.10, -0.05]);
    assert!((r - 1.0).abs() < 0.04, "plain card: contrast {r}");
}

#[test]
fn suction_arm_slides_and_turns_the_box_rigidly() {
    let sim = CardboardSim::new(BoxSpec::box_b(), quiet()).unwrap();
    let truth = sim.ground_truth();
    // Grip the centre face 2 cm off the card origin.
    place_and_grip(&sim, [0.75, 0.12, 0.0], [0.77, 0.12]);
    let before = truth.world_from_card();
    assert_eq!(
        truth.held_face(),
        sim.ground_truth().geometry().face_at(DVec2::new(0.02, 0.0))
    );
    move_cup(
        &sim,
        &[
            ("suction_x", 0.82),
            ("suction_y", 0.05),
            ("suction_yaw", 0.4),
        ],
    );
    let after = truth.world_from_card();
    // The card point under the cup stays under the cup.
    let grip_in_card = before
        .inverse()
        .transform_point3(DVec3::new(0.77, 0.12, CARD_Z));
    let now = after.transform_point3(grip_in_card);
    assert!(
        (now - DVec3::new(0.82, 0.05, CARD_Z)).length() < 1e-9,
        "{now}"
    );
    // And the card turned by the cup's yaw, flat on the table.
    let x = after.matrix3.x_axis;
    assert!((x.y.atan2(x.x) - 0.4).abs() < 1e-9);
    assert!(after.matrix3.z_axis.distance(DVec3::Z) < 1e-12);
    // Release: the box stays where it was left.
    move_cup(&sim, &[("suction_vacuum", 0.0)]);
    move_cup(&sim, &[("suction_lift", 0.1), ("suction_x", 0.6)]);
    assert!(!sim.suction_arm().is_holding());
    assert!(truth.world_from_card().abs_diff_eq(after, 1e-12));
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}

#[test]
fn test_motion_over_a_true_hinge_turns_its_face_with_little_smooth_effort() {
    let sim = box_b_over_hinge(0.0);
    let truth = sim.ground_truth();
    let g = truth.geometry();
    let arm = g.face_at(DVec2::new(0.1, 0.0)).unwrap();
    let log = play(&sim, 0.8, 0.3);
    let mut prev = 0.0;
    for (phase, force, contact) in &log {
        if *phase > 0.01 {
            match contact {
                Contact::Hinge {
                    hinge,
                    angle,
                    faces,
                    ..
                } => {
                    assert_eq!(*hinge, 0);
                    assert_eq!(faces, &vec![arm]);
                    // True hinge on the ideal line: the face follows the finger.
                    assert!((angle - phase).abs() < 1e-9, "{angle} vs {phase}");
                }
                c => panic!("at phase {phase}: {c:?}"),
            }
            assert!(*force < 2.0, "{force} N at {phase}");
            assert!(
                *force >= prev - 1e-9 && *force - prev < 0.05,
                "{prev} -> {force}"
            );
            prev = *force;
        }
    }
    assert!(prev > 0.3, "effort at the top {prev}");
    // The arm's far corner turned about the true hinge.
    let corner = DVec2::new(0.16, 0.05);
    let p = truth.face_point(arm, corner).unwrap();
    let hinge_end = truth
        .world_from_card()
        .transform_point3(DVec3::new(0.06, 0.05, 0.0));
    assert!(((p - hinge_end).length() - 0.10).abs() < 1e-9);
    assert!((p.z - CARD_Z - 0.10 * 0.8f64.sin()).abs() < 1e-6, "{p}");
    assert_eq!(truth.hinge_angles()[1..], [0.0, 0.0]);
    // Back down: the hinge springs back flat.
    play(&sim, 0.0, 0.3);
    assert_eq!(truth.hinge_angles(), vec![0.0; 3]);
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}

#[test]
fn a_misplaced_hinge_turns_about_the_true_one() {
    // The true hinge lies 1.5 cm beyond the ideal line, towards the finger.
    let sim = box_b_over_hinge(-0.015);
    let truth = sim.ground_truth();
    let log = play(&sim, 0.6, 0.3);
    let (phase, _, contact) = log.last().unwrap().clone();
    let Contact::Hinge { hinge, angle, .. } = contact else {
        panic!("{contact:?}");
    };
    assert_eq!(hinge, 0);
    // The finger (5 cm from the ideal line) is 3.5 cm from the true hinge
    // horizontally at phase 0: the face turns faster than the motion.
    let expect = (0.05 * phase.sin()).atan2(0.05 * phase.cos() - 0.015);
    assert!((angle - expect).abs() < 1e-9, "{angle} vs {expect}");
    // Points on the true hinge did not move; points on the ideal line did.
    let arm = truth.geometry().face_at(DVec2::new(0.1, 0.0)).unwrap();
    let on_true = truth.face_point(arm, DVec2::new(0.06, 0.0)).unwrap();
    assert!((on_true.z - CARD_Z).abs() < 1e-12);
    let on_ideal = truth.face_point(arm, DVec2::new(0.075, 0.0)).unwrap();
    assert!(on_ideal.z - CARD_Z > 0.01);
}

#[test]
fn no_hinge_gives_a_sharp_rise_and_the_card_does_not_fold() {
    let hinge = play(&box_b_over_hinge(0.0), 0.2, 0.2);
    let sim = box_b_no_hinge();
    let blocked = play(&sim, 0.2, 0.2);
    let at = |log: &[(f64, f64, Contact)], phase: f64| {
        log.iter().find(|s| s.0 >= phase).map(|s| s.1).unwrap()
    };
    let phase = 7f64.to_radians();
    let (fh, fb) = (at(&hinge, phase), at(&blocked, phase));
    assert!(fb > fh + 4.0, "at 7 deg: no hinge {fb} N, hinge {fh} N");
    assert!(matches!(blocked.last().unwrap().2, Contact::Blocked { .. }));
    assert_eq!(sim.ground_truth().hinge_angles(), vec![0.0; 3]);
    // 0.2 rad is still below the damage limits (15 N, 10 mm).
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}

#[test]
fn forcing_card_without_a_hinge_is_damage_and_stops_the_arm() {
    let sim = box_b_no_hinge();
    let log = play(&sim, 1.2, 0.3);
    let faults = sim.faults();
    assert_eq!(faults.len(), 1, "{faults:?}");
    let FaultKind::CardDamage { force, bend } = faults[0].kind else {
        panic!("{faults:?}");
    };
    assert!(
        force > 15.0 - 0.5 || bend > 0.010 - 1e-3,
        "{force} N, {bend} m"
    );
    // The arm stopped soon after the limit instead of finishing the motion.
    let (phase, _, _) = log.last().unwrap();
    assert!(*phase < 0.5, "stopped at {phase}");
}

#[test]
fn an_abort_at_the_thesis_threshold_prevents_damage() {
    // The thesis' haptic check (6.4.4.3): 50-sample moving average of the
    // noisy effort, abort 4 N above the hinge-present profile.
    let config = CardboardConfig::default(); // noise on
    let sim = CardboardSim::new(BoxSpec::box_b(), config).unwrap();
    place_and_grip(&sim, [0.75, 0.0, 0.0], [0.75, 0.02]);
    let mut arm = sim.test_arm();
    arm.effort_samples();
    arm.command(&[JointTarget::new("test_phase", 1.0, 0.2)])
        .unwrap();
    let mut window: Vec<f64> = Vec::new();
    let baseline = {
        let mut b = Vec::new();
        // Hinge-present profile: a fresh world, true hinge under the line.
        let s2 = CardboardSim::new(BoxSpec::box_b(), CardboardConfig::default()).unwrap();
        place_and_grip(
            &s2,
            [0.75, 0.01, -std::f64::consts::FRAC_PI_2],
            [0.75, 0.01],
        );
        let mut a2 = s2.test_arm();
        a2.effort_samples();
        a2.command(&[JointTarget::new("test_phase", 1.0, 0.2)])
            .unwrap();
        for _ in 0..500 {
            s2.advance(0.01);
            b.extend(a2.effort_samples().iter().map(|w| w.force.length()));
        }
        b
    };
    let mut aborted = None;
    for i in 0..500 {
        sim.advance(0.01);
        for w in arm.effort_samples() {
            window.push(w.force.length());
        }
        let n = window.len();
        if n >= 50 {
            let mean: f64 = window[n - 50..].iter().sum::<f64>() / 50.0;
            let base: f64 = baseline[n - 50..n].iter().sum::<f64>() / 50.0;
            if mean > base + 4.0 {
                let p = arm.read_positions().unwrap().positions[0];
                arm.command(&[JointTarget::new("test_phase", p, 0.2)])
                    .unwrap();
                arm.command(&[JointTarget::new("test_phase", 0.0, 0.2)])
                    .unwrap();
                aborted = Some((i, p));
                break;
            }
        }
    }
    let (_, p) = aborted.expect("the abort never fired");
    assert!(p < 0.3, "aborted late, at phase {p}");
    for _ in 0..200 {
        sim.step();
    }
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}

#[test]
fn effort_samples_arrive_at_100_hz_of_sim_time() {
    let sim = CardboardSim::new(BoxSpec::box_b(), quiet()).unwrap();
    let mut arm = sim.test_arm();
    sim.advance(1.0);
    let s = arm.effort_samples();
    assert_eq!(s.len(), 100);
    for (i, w) in s.iter().enumerate() {
        assert!(
            (w.timestamp - (i + 1) as f64 / 100.0).abs() < 1e-12,
            "{i}: {}",
            w.timestamp
        );
    }
    assert!(arm.effort_samples().is_empty());
    // Thirty more top-camera frames (one second) bring 100 samples, 3 or 4
    // a frame.
    let mut cam = sim.top_camera();
    // The camera's first frame is the one at t = 1 s, now.
    cam.skip().unwrap();
    assert!(arm.effort_samples().is_empty());
    let mut per_frame = Vec::new();
    for _ in 0..30 {
        cam.skip().unwrap();
        per_frame.push(arm.effort_samples().len());
    }
    assert_eq!(per_frame.iter().sum::<usize>(), 100);
    assert!(per_frame.iter().all(|&n| n == 3 || n == 4), "{per_frame:?}");
    assert!((sim.time() - 2.0).abs() < 1e-12);
    assert_eq!(arm.wrench().unwrap().timestamp, 2.0);
    // Two cameras grabbed in turn see the same instant.
    let t_top = cam.grab().unwrap().timestamp;
    let t_front = sim.front_camera().grab().unwrap().timestamp;
    assert_eq!(t_top, t_front);
    assert!((cam.grab().unwrap().timestamp - (t_top + 1.0 / 30.0)).abs() < 1e-12);
}

#[test]
fn commands_beyond_limits_are_refused_and_recorded() {
    let sim = CardboardSim::new(BoxSpec::box_b(), quiet()).unwrap();
    let mut arm = sim.suction_arm();
    let before = arm.read_positions().unwrap();
    let err = arm
        .command(&[
            JointTarget::new("suction_y", 0.1, 0.1),
            JointTarget::new("suction_x", 2.0, 0.1),
        ])
        .unwrap_err();
    assert!(matches!(err, HwError::LimitViolation { .. }), "{err}");
    let err = sim
        .test_arm()
        .command(&[JointTarget::new("test_phase", -0.1, 0.1)])
        .unwrap_err();
    assert!(matches!(err, HwError::LimitViolation { .. }), "{err}");
    assert!(matches!(
        arm.command(&[JointTarget::new("elbow", 0.0, 0.1)]),
        Err(HwError::UnknownJoint { .. })
    ));
    sim.advance(1.0);
    // Nothing moved, and both violations are faults.
    assert_eq!(arm.read_positions().unwrap().positions, before.positions);
    let faults = sim.faults();
    assert_eq!(faults.len(), 2, "{faults:?}");
    assert!(
        faults
            .iter()
            .all(|f| matches!(f.kind, FaultKind::JointLimit { .. }))
    );
}

#[test]
fn a_test_on_an_unheld_box_is_a_fault() {
    let sim = CardboardSim::new(BoxSpec::box_b(), quiet()).unwrap();
    sim.place_box(0.75, 0.0, 0.0).unwrap();
    play(&sim, 0.05, 0.2);
    let faults = sim.faults();
    assert!(
        faults.iter().any(|f| f.kind == FaultKind::UnheldHingeTest),
        "{faults:?}"
    );
}

#[test]
fn the_front_camera_sees_the_lifted_face_move() {
    let sim = box_b_over_hinge(0.0);
    let mut cam = sim.front_camera();
    let truth = sim.ground_truth();
    let arm = truth.geometry().face_at(DVec2::new(0.1, 0.0)).unwrap();
    let centre = truth.geometry().faces[arm].centroid;
    let flat = cam.grab().unwrap();
    play(&sim, 0.8, 0.3);
    let lifted = cam.grab().unwrap();
    let camera_from_world = cam.world_from_camera().inverse();
    // The lifted face's centroid, where the ground truth puts it, shows card.
    let p = truth.face_point(arm, centre).unwrap();
    assert!(p.z > 0.02, "{p}");
    let px = lifted
        .intrinsics
        .project(camera_from_world.transform_point3(p).as_vec3())
        .unwrap();
    let c = lifted.colour.get_pixel(px.x as u32, px.y as u32).0;
    assert!(is_blue(&c), "{c:?} at {px}");
    let diff: usize = flat
        .colour
        .pixels()
        .zip(lifted.colour.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0.iter()).any(|(x, y)| x.abs_diff(*y) > 30))
        .count();
    assert!(diff > 2000, "only {diff} pixels changed");
}

#[test]
fn seeds_make_runs_reproducible() {
    let run = |seed: u64| {
        let mut config = CardboardConfig::default();
        config.noise.seed = seed;
        let sim = CardboardSim::new(BoxSpec::box_a(), config).unwrap();
        let mut arm = sim.test_arm();
        arm.command(&[JointTarget::new("test_phase", 0.3, 0.3)])
            .unwrap();
        let frame = sim.front_camera().grab().unwrap();
        sim.advance(0.5);
        let effort: Vec<DVec3> = arm.effort_samples().iter().map(|w| w.force).collect();
        (
            frame.colour.into_raw(),
            frame.depth.as_slice().to_vec(),
            effort,
        )
    };
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(a, b);
    assert_ne!(a.0, c.0);
    assert_ne!(a.2, c.2);
}

#[test]
fn box_spec_json_round_trips_and_loads_from_a_file() {
    for spec in [BoxSpec::box_a(), BoxSpec::box_b()] {
        let json = spec.to_json().unwrap();
        assert_eq!(BoxSpec::from_json_str(&json).unwrap(), spec);
        let path = std::env::temp_dir().join(format!("amb_sim_box_{}.json", std::process::id()));
        std::fs::write(&path, &json).unwrap();
        assert_eq!(BoxSpec::from_json_file(&path).unwrap(), spec);
        std::fs::remove_file(&path).ok();
    }
    // Defaults fill what a minimal file leaves out.
    let minimal = r#"{"outline": [[0,0],[0.3,0],[0.3,0.2],[0,0.2]],
        "hinges": [{"a": [0.1, 0.0], "b": [0.1, 0.2]}],
        "front_colour": [0.5, 0.5, 0.1], "back_colour": [0.4, 0.3, 0.2]}"#;
    let spec = BoxSpec::from_json_str(minimal).unwrap();
    assert_eq!(spec.crease_stiffness, 0.05);
    assert!(CardboardSim::new(spec, quiet()).is_ok());
}

#[test]
fn invalid_specs_give_typed_errors() {
    let base = || BoxSpec {
        outline: vec![[0.0, 0.0], [0.3, 0.0], [0.3, 0.2], [0.0, 0.2]],
        hinges: vec![],
        ..BoxSpec::box_b()
    };
    let check = |spec: BoxSpec, ok: fn(&BoxSpecError) -> bool| {
        let e = spec.validate().unwrap_err();
        assert!(ok(&e), "{e}");
    };
    check(
        BoxSpec {
            outline: vec![[0.0, 0.0], [1.0, 0.0]],
            ..base()
        },
        |e| matches!(e, BoxSpecError::TooFewVertices { count: 2 }),
    );
    check(
        BoxSpec {
            outline: vec![[0.0, 0.0], [0.3, 0.2], [0.3, 0.0], [0.0, 0.2]],
            ..base()
        },
        |e| matches!(e, BoxSpecError::SelfIntersecting { .. }),
    );
    check(
        BoxSpec {
            outline: vec![[0.0, 0.0], [f64::NAN, 0.0], [0.3, 0.2]],
            ..base()
        },
        |e| matches!(e, BoxSpecError::NotFinite { .. }),
    );
    let hinge = |a: [f64; 2], b: [f64; 2]| HingeSpec { a, b };
    check(
        BoxSpec {
            hinges: vec![hinge([0.1, 0.01], [0.1, 0.2])],
            ..base()
        },
        |e| {
            matches!(
                e,
                BoxSpecError::HingeEndOffOutline {
                    hinge: 0,
                    end: 0,
                    ..
                }
            )
        },
    );
    check(
        BoxSpec {
            hinges: vec![hinge([0.1, 0.0], [0.2, 0.2]), hinge([0.2, 0.0], [0.1, 0.2])],
            ..base()
        },
        |e| matches!(e, BoxSpecError::HingesCross { a: 0, b: 1 }),
    );
    check(
        BoxSpec {
            hinges: vec![hinge([0.0, 0.0], [0.3, 0.0])],
            ..base()
        },
        |e| matches!(e, BoxSpecError::HingeOutside { hinge: 0 }),
    );
    // A chord across the notch of an L leaves the card.
    check(
        BoxSpec {
            outline: vec![
                [0.0, 0.0],
                [0.3, 0.0],
                [0.3, 0.1],
                [0.1, 0.1],
                [0.1, 0.3],
                [0.0, 0.3],
            ],
            hinges: vec![hinge([0.3, 0.1], [0.1, 0.3])],
            ..base()
        },
        |e| matches!(e, BoxSpecError::HingeOutside { hinge: 0 }),
    );
    check(
        BoxSpec {
            front_colour: [1.5, 0.0, 0.0],
            ..base()
        },
        |e| matches!(e, BoxSpecError::OutOfRange { .. }),
    );
    check(
        BoxSpec {
            card_stiffness: 0.0,
            ..base()
        },
        |e| matches!(e, BoxSpecError::OutOfRange { .. }),
    );
    assert!(matches!(
        BoxSpec::from_json_str("{\"outline\": 3}"),
        Err(BoxSpecError::Json { .. })
    ));
    assert!(matches!(
        BoxSpec::from_json_str(
            &base()
                .to_json()
                .unwrap()
                .replacen('{', "{\"colour\": 1,", 1)
        ),
        Err(BoxSpecError::Json { .. })
    ));
    assert!(matches!(
        CardboardSim::new(
            BoxSpec {
                outline: vec![],
                ..base()
            },
            quiet()
        ),
        Err(amb_sim::SimError::BoxSpec(
            BoxSpecError::TooFewVertices { .. }
        ))
    ));
}

#[test]
fn a_face_reaching_round_behind_its_hinge_is_blocked_not_folded() {
    // A held square (x < 0, above a 4 mm slit) and, across a hinge at
    // x ≈ 0, a face that runs down and back under the slit. The finger
    // meets that face behind its hinge: it cannot turn up there.
    let spec = BoxSpec {
        name: "wrap-around".into(),
        outline: vec![
            [-0.1, 0.1],
            [0.06, 0.1],
            [0.06, -0.06],
            [-0.1, -0.06],
            [-0.1, -0.004],
            [-0.004, -0.004],
            [-0.004, 0.0],
            [-0.1, 0.0],
        ],
        hinges: vec![HingeSpec {
            a: [0.0, 0.1],
            b: [-0.004, 0.0],
        }],
        decoys: Vec::new(),
        ..BoxSpec::box_b()
    };
    let sim = CardboardSim::new(spec, quiet()).unwrap();
    // Card point (−0.05, −0.03) under the finger's first contact, world
    // (0.75, −0.10); the cup on the square at card (−0.05, 0.05).
    place_and_grip(&sim, [0.80, -0.07, 0.0], [0.75, -0.02]);
    let log = play(&sim, 0.1, 0.2);
    let last = log.last().unwrap();
    assert!(matches!(last.2, Contact::Blocked { .. }), "{:?}", last.2);
    // The card's spring in series with the arm's: 800 N/m · 5 cm · sin φ.
    let expected = 800.0 * 0.05 * last.0.sin();
    assert!(
        (last.1 - expected).abs() < 0.05 * expected,
        "{} N, expected {expected}",
        last.1
    );
    assert_eq!(sim.ground_truth().hinge_angles(), vec![0.0]);
}
