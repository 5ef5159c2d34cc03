//! Chapter 7 in the simulator: printed objects presented to the robot and
//! held in its hand, photographed by the zoom camera and seen by the
//! depth camera.

use std::path::Path;

use amb_hw::{Actuators, DepthCamera, JointTarget, ZoomCamera};
use amb_sim::{HoldState, Noise, ObjectSpec, Rig, Sim, SimError};
use glam::{DAffine3, DMat3, DVec3};

/// A white box 12 x 6 x 16 cm whose front (−y) carries a black 40 x 30 mm
/// rectangle centred 30 mm left of and 40 mm above the face's centre, and
/// a line of text.
fn target_spec() -> ObjectSpec {
    ObjectSpec::from_json_str(
        r#"{
          "name": "target",
          "shape": {"box": {"size_m": [0.12, 0.06, 0.16]}},
          "colour": [0.9, 0.9, 0.9],
          "faces": [{"face": "-y", "colour": [0.95, 0.95, 0.95],
            "artwork": [{"rect": {"at_mm": [10, 25], "size_mm": [40, 30], "colour": [0, 0, 0]}}],
            "text": [{"text": "Ibuprofen Tablets", "size_mm": 6, "at_mm": [10, 120]}]}]
        }"#,
        Path::new("<target>"),
    )
    .expect("valid spec")
}

/// The built-in rig without noise or distractor motion.
fn quiet_sim() -> Sim {
    let mut rig = Rig::default_rig();
    rig.noise = Noise::off();
    rig.scene.distractor = false;
    Sim::new(rig, Path::new(".")).expect("rig")
}

/// `camera_from_object` turning a box's −y face towards a camera at
/// distance `z` on its optical axis, +z of the box up in the image.
fn facing(z: f64) -> DAffine3 {
    // Columns: object x → camera x, object y → camera z, object z → −y.
    DAffine3::from_mat3_translation(
        DMat3::from_cols(DVec3::X, DVec3::Z, DVec3::NEG_Y),
        DVec3::new(0.0, 0.0, z),
    )
}

/// Mean luminance of a square of side `2r + 1` around pixel `(u, v)`.
fn mean_at(image: &amb_hw::image::RgbImage, u: f32, v: f32, r: i32) -> f32 {
    let (mut sum, mut n) = (0.0, 0.0);
    for dv in -r..=r {
        for du in -r..=r {
            let (x, y) = (u.round() as i32 + du, v.round() as i32 + dv);
            if x >= 0 && y >= 0 && (x as u32) < image.width() && (y as u32) < image.height() {
                let p = image.get_pixel(x as u32, y as u32).0;
                sum += (p[0] as f32 + p[1] as f32 + p[2] as f32) / 3.0;
                n += 1.0;
            }
        }
    }
    sum / n
}

/// Pixel of a point on the box's front face given in face mm.
fn face_pixel(k: &amb_hw::Intrinsics, camera_from_object: &DAffine3, mm: [f64; 2]) -> glam::Vec2 {
    // Face −y of a 120 x 160 mm box: x right = +x, y down = −z.
    let p = DVec3::new(mm[0] / 1000.0 - 0.06, -0.03, 0.08 - mm[1] / 1000.0);
    k.project(camera_from_object.transform_point3(p).as_vec3())
        .expect("in front of the camera")
}

#[test]
fn zoom_camera_levels_intrinsics_and_time() {
    let sim = quiet_sim();
    let mut camera = sim.zoom_camera().expect("the built-in rig has one");
    assert_eq!(camera.zoom_levels(), [1.0, 1.7, 2.9, 5.0]);
    assert_eq!(camera.zoom(), 0);
    assert!(camera.set_zoom(4).is_err());
    assert_eq!(camera.zoom(), 0);
    let t0 = sim.time();
    let photo = camera.grab().unwrap();
    assert_eq!((photo.image.width(), photo.image.height()), (2048, 1536));
    // A still photo takes the capture delay: 0.2 s, 6 frames at 30 Hz.
    assert!(
        (photo.timestamp - t0 - 0.2).abs() < 1e-9,
        "{}",
        photo.timestamp
    );
    let hfov = 2.0 * (1024.0f32 / photo.intrinsics.fx).atan().to_degrees();
    assert!((hfov - 50.0).abs() < 0.1, "{hfov}");
    // Levels are shared by every handle.
    let other = sim.zoom_camera().unwrap();
    camera.set_zoom(2).unwrap();
    assert_eq!(other.zoom(), 2);
    assert_eq!(other.intrinsics().fx, photo.intrinsics.fx * 2.9);
    // Without a [zoom_camera] there is none.
    let mut rig = Rig::default_rig();
    rig.zoom_camera = None;
    let plain = Sim::new(rig, Path::new(".")).unwrap();
    assert!(matches!(
        plain.zoom_camera(),
        Err(SimError::NoZoomCamera { .. })
    ));
}

#[test]
fn rig_zoom_section_is_validated() {
    let bad = amb_sim::DEFAULT_RIG.replace(
        "zoom_levels = [1.0, 1.7, 2.9, 5.0]",
        "zoom_levels = [1.0, 2.9, 1.7]",
    );
    assert_ne!(bad, amb_sim::DEFAULT_RIG);
    match Rig::from_toml_str(&bad, Path::new("bad.toml")) {
        Err(SimError::Rig { field, .. }) => assert_eq!(field, "zoom_camera.zoom_levels"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn presented_object_appears_where_projection_says_and_zoom_magnifies_it() {
    let mut sim = quiet_sim();
    let gt = sim.ground_truth();
    let world_from_zoom = gt.world_from_zoom_camera().unwrap();
    // Nearer than the arm, which crosses the view at about 0.5 m.
    let camera_from_object = facing(0.3);
    sim.present_object(&target_spec(), world_from_zoom * camera_from_object)
        .unwrap();
    assert_eq!(sim.hold_state(), HoldState::Presented);
    let mut camera = sim.zoom_camera().unwrap();
    let mut sizes = Vec::new();
    for level in [0, 1] {
        camera.set_zoom(level).unwrap();
        let photo = camera.grab().unwrap();
        let k = photo.intrinsics;
        // Noise is off: the object has not moved.
        let c_from_o = gt.zoom_camera_from_object().unwrap();
        assert!((c_from_o.translation - camera_from_object.translation).length() < 1e-9);
        // The black rectangle (face x 10..50 mm, y 25..55 mm) is dark at
        // its centre, the face around it is bright.
        let centre = face_pixel(&k, &c_from_o, [30.0, 40.0]);
        assert!(mean_at(&photo.image, centre.x, centre.y, 3) < 15.0);
        let blank = face_pixel(&k, &c_from_o, [90.0, 80.0]);
        assert!(mean_at(&photo.image, blank.x, blank.y, 3) > 150.0);
        // The text line "Ibuprofen Tablets" (6 mm caps, baseline at y = 120
        // mm from x = 10 mm) has dark ink pixels; the blank face between
        // the rectangle and it has none.
        let dark_in = |lo: [f64; 2], hi: [f64; 2]| {
            let (a, b) = (face_pixel(&k, &c_from_o, lo), face_pixel(&k, &c_from_o, hi));
            let mut dark = 0;
            for v in a.y as u32..b.y as u32 {
                for u in a.x as u32..b.x as u32 {
                    let p = photo.image.get_pixel(u, v).0;
                    dark += (p.iter().map(|&c| c as u32).sum::<u32>() < 3 * 80) as u32;
                }
            }
            dark
        };
        let ink = dark_in([10.0, 114.5], [60.0, 119.5]);
        let area = {
            let (a, b) = (
                face_pixel(&k, &c_from_o, [10.0, 114.5]),
                face_pixel(&k, &c_from_o, [60.0, 119.5]),
            );
            (b.x - a.x) * (b.y - a.y)
        };
        assert!(ink as f32 > 0.15 * area, "{ink} dark of {area} pixels");
        assert_eq!(dark_in([60.0, 60.0], [110.0, 105.0]), 0);
        // Its left and right edges: the 50% crossings along the
        // rectangle's middle row lie where the edges project (< 1 px at
        // either zoom).
        let left = face_pixel(&k, &c_from_o, [10.0, 40.0]);
        let right = face_pixel(&k, &c_from_o, [50.0, 40.0]);
        let row = left.y.round() as u32;
        let lum = |u: u32| {
            let p = photo.image.get_pixel(u, row).0;
            (p[0] as f32 + p[1] as f32 + p[2] as f32) / 3.0
        };
        let half = 0.5 * (lum(left.x as u32 - 8) + lum(left.x as u32 + 8));
        let crossing = |at: f32| {
            let u0 = at as u32 - 6;
            (u0..u0 + 12)
                .find_map(|u| {
                    let (a, b) = (lum(u) - half, lum(u + 1) - half);
                    (a * b < 0.0 || (a != 0.0 && b == 0.0)).then(|| u as f32 + a / (a - b))
                })
                .unwrap_or_else(|| panic!("no edge near {at}"))
        };
        let (l, r) = (crossing(left.x), crossing(right.x));
        assert!((l - left.x).abs() < 1.0, "{l} vs {}", left.x);
        assert!((r - right.x).abs() < 1.0, "{r} vs {}", right.x);
        sizes.push(r - l);
    }
    let ratio = sizes[1] / sizes[0];
    assert!((ratio - 1.7).abs() < 0.01, "{sizes:?}");
}

#[test]
fn grasped_object_moves_with_the_wrist_and_the_depth_camera_sees_it() {
    let mut sim = quiet_sim();
    let gt = sim.ground_truth();
    let spec = target_spec();
    // Nothing presented: a typed error.
    assert!(matches!(
        sim.grasp_presented(DAffine3::IDENTITY),
        Err(SimError::HeldObject { .. })
    ));
    assert!(sim.release_object().is_err());
    // The person holds the box beside the hand (its centre 9 cm left of
    // it and 3 cm beyond, as seen from the depth camera), its front
    // towards the camera.
    let world_from_camera = gt.world_from_camera();
    let world_from_hand = gt.world_from_link("r_hand").unwrap();
    let camera_from_hand = world_from_camera.inverse() * world_from_hand;
    let mut camera_from_object = facing(camera_from_hand.translation.z + 0.03);
    camera_from_object.translation.x = camera_from_hand.translation.x - 0.09;
    camera_from_object.translation.y = camera_from_hand.translation.y - 0.03;
    let world_from_object = world_from_camera * camera_from_object;
    sim.present_object(&spec, world_from_object).unwrap();
    // A grasp 40 cm away is refused, the true relative pose is accepted.
    let far = DAffine3::from_translation(DVec3::new(0.4, 0.0, 0.0));
    assert!(matches!(
        sim.grasp_presented(far),
        Err(SimError::HeldObject { .. })
    ));
    // A grasp that would leave the object 30 cm off the hand is refused
    // even though the object would not move (the person holds it there).
    let off = DAffine3::from_translation(DVec3::new(0.0, 0.3, 0.0));
    sim.present_object(&spec, world_from_hand * off).unwrap();
    match sim.grasp_presented(off) {
        Err(SimError::HeldObject { reason }) => {
            assert!(reason.contains("from the hand"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    sim.present_object(&spec, world_from_object).unwrap();
    let hand_from_object = world_from_hand.inverse() * world_from_object;
    sim.grasp_presented(hand_from_object).unwrap();
    assert_eq!(sim.hold_state(), HoldState::Grasped);
    // The depth camera sees the front face where it is (the hand hides
    // some of it).
    let k = sim.intrinsics();
    let frame = sim.grab().unwrap();
    let c_from_o = gt.camera_from_object().unwrap();
    let expect = c_from_o.transform_point3(DVec3::new(0.0, -0.03, 0.0)).z;
    let mut seen = 0;
    for x in [15.0, 60.0, 105.0] {
        for y in [15.0, 80.0, 145.0] {
            let p = face_pixel(&k, &c_from_o, [x, y]);
            let z = frame.depth.get(p.x.round() as u32, p.y.round() as u32);
            seen += z.is_some_and(|z| (z as f64 - expect).abs() < 0.005) as u32;
        }
    }
    assert!(seen >= 5, "{seen} of 9 face points at depth {expect}");
    // A zoom photo, then a wrist turn, then another: the object's image
    // moves with its true pose.
    let mut camera = sim.zoom_camera().unwrap();
    let before = camera.grab().unwrap();
    let zoom_from_object = gt.zoom_camera_from_object().unwrap();
    let rect = face_pixel(&before.intrinsics, &zoom_from_object, [30.0, 40.0]);
    assert!(mean_at(&before.image, rect.x, rect.y, 2) < 30.0);
    sim.command(&[JointTarget::new("r_wrist_yaw", 0.6, 0.5)])
        .unwrap();
    while !sim.is_settled().unwrap() {
        sim.step();
    }
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
    let after = camera.grab().unwrap();
    let moved = gt.zoom_camera_from_object().unwrap();
    assert!((moved.translation - zoom_from_object.translation).length() > 0.01);
    let rect_after = face_pixel(&after.intrinsics, &moved, [30.0, 40.0]);
    assert!(
        (rect_after - rect).length() > 20.0,
        "{rect} -> {rect_after}"
    );
    assert!(mean_at(&after.image, rect_after.x, rect_after.y, 2) < 30.0);
    // Where the rectangle was is not dark any more.
    assert!(mean_at(&after.image, rect.x, rect.y, 2) > 60.0);
    // The object stays in the hand's frame.
    let hand_now = gt.world_from_link("r_hand").unwrap();
    let obj_now = gt.world_from_object().unwrap();
    let rel = hand_now.inverse() * obj_now;
    assert!((rel.translation - hand_from_object.translation).length() < 1e-9);
    // Released, it is gone.
    sim.release_object().unwrap();
    assert_eq!(sim.hold_state(), HoldState::Nothing);
    assert!(gt.world_from_object().is_none());
}

#[test]
fn zoom_photos_are_noisy_seeded_and_noise_free_when_switched_off() {
    let sim_with = |noise: Noise| {
        let mut rig = Rig::default_rig();
        rig.noise = noise;
        rig.scene.distractor = false;
        rig.noise.joint_play_deg = 0.0;
        Sim::new(rig, Path::new(".")).unwrap()
    };
    let grab = |sim: &Sim| sim.zoom_camera().unwrap().grab().unwrap().image;
    let (a, b) = (sim_with(Noise::default()), sim_with(Noise::default()));
    let (pa, pb) = (grab(&a), grab(&b));
    assert_eq!(pa, pb, "same seed, same photo");
    let pa2 = grab(&a);
    let differing = pa
        .as_raw()
        .iter()
        .zip(pa2.as_raw())
        .filter(|(x, y)| x != y)
        .count();
    assert!(differing > pa.as_raw().len() / 3, "{differing}");
    let quiet = sim_with(Noise::off());
    let (q1, q2) = (grab(&quiet), grab(&quiet));
    assert_eq!(q1, q2, "no noise, nothing moves: identical photos");
}

#[test]
fn example_objects_load_build_and_carry_their_words() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/text_objects");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "json") {
            continue;
        }
        let spec = ObjectSpec::from_json_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let object = spec.build().unwrap();
        let words = spec.ground_truth_text();
        assert!(words.len() >= 15, "{}: {} words", spec.name, words.len());
        // Textures stay within the documented budget.
        assert!(object.texture_bytes() < 160 << 20, "{}", spec.name);
        names.push(spec.name);
    }
    names.sort();
    let count = names.len();
    names.dedup();
    assert_eq!(names.len(), count, "object names are unique");
    assert!(count >= 6, "{names:?}");
    // The embedded copies are these files.
    let embedded = amb_sim::printed::example_objects().unwrap();
    assert_eq!(embedded.len(), count);
    for spec in &embedded {
        assert!(names.contains(&spec.name), "{}", spec.name);
    }
}

#[test]
fn a_zoom_camera_on_the_rig_leaves_the_depth_camera_frames_unchanged() {
    let mut with = Sim::default_rig().unwrap();
    let mut rig = Rig::default_rig();
    rig.zoom_camera = None;
    let mut without = Sim::new(rig, Path::new(".")).unwrap();
    for _ in 0..3 {
        let (a, b) = (with.grab().unwrap(), without.grab().unwrap());
        assert_eq!(a.depth, b.depth);
        assert_eq!(a.colour, b.colour);
    }
}
