//! ICP on simulated Kinect frames of the default rig's hand
//! (`amb_sim::stage::HandStage`): the hand's centre 0.7 m in front of the
//! camera, a wall behind it. Ground truth only renders and scores.

use amb_icp::{Aligner, IcpConfig, Status, TrackOutcome, Tracker, TrackerConfig};
use amb_sim::DepthNoise;
use amb_sim::stage::HandStage;
use amb_surfel::{CloudConfig, OrganisedCloud, OrientedBox, SurfelModel};
use glam::{Affine3A, Vec3};

const HAND_Z: f32 = 0.7;

/// A stage, the hand pose of frame A, and the model made from frame A
/// (cropped to a 0.3 m box around the hand; model frame = camera frame A).
fn setup(noise: DepthNoise, seed: u64) -> (HandStage, Affine3A, SurfelModel, OrientedBox) {
    let sim = amb_sim::Sim::default_rig().expect("default rig");
    let mut stage = HandStage::from_sim(&sim, noise, seed).expect("stage");
    stage.set_wall_distance(HAND_Z + 0.5);
    let pose_a = stage.pose_with_centre_at(Vec3::new(0.0, 0.0, HAND_Z));
    let crop = OrientedBox::new(
        pose_a * Affine3A::from_translation(stage.centre_in_hand()),
        Vec3::splat(0.15),
    )
    .expect("box");
    let frame = stage.render(pose_a, 0).expect("render");
    let cloud =
        OrganisedCloud::from_frame(&frame, &CloudConfig::default(), Some(&crop)).expect("cloud");
    let model = SurfelModel::from_cloud(&cloud, Affine3A::IDENTITY).expect("model");
    (stage, pose_a, model, crop)
}

/// A motion of `deg` degrees about `axis` through the hand's centre, then
/// `shift` metres.
fn motion(axis: Vec3, deg: f32, shift: Vec3) -> Affine3A {
    let c = Vec3::new(0.0, 0.0, HAND_Z);
    Affine3A::from_translation(c + shift)
        * Affine3A::from_axis_angle(axis.normalize(), deg.to_radians())
        * Affine3A::from_translation(-c)
}

/// Rotation (degrees) and translation at the hand's centre (mm) of
/// `truth⁻¹ · estimate`.
fn error(truth: Affine3A, estimate: Affine3A) -> (f32, f32) {
    let e = truth.inverse() * estimate;
    let c = Vec3::new(0.0, 0.0, HAND_Z);
    let q = glam::Quat::from_mat3a(&e.matrix3);
    let angle = 2.0 * q.xyz().length().atan2(q.w.abs());
    (
        angle.to_degrees(),
        (e.transform_point3(c) - c).length() * 1e3,
    )
}

/// Small-angle rotation components (radians, about the camera axes) of
/// `a`'s rotation.
fn small_angles(a: Affine3A) -> Vec3 {
    let m = a.matrix3;
    Vec3::new(
        m.y_axis.z - m.z_axis.y,
        m.z_axis.x - m.x_axis.z,
        m.x_axis.y - m.y_axis.x,
    ) * 0.5
}

/// Per-component sample standard deviation.
fn std_dev(v: &[Vec3]) -> Vec3 {
    let mean = v.iter().copied().sum::<Vec3>() / v.len() as f32;
    let var = v.iter().map(|x| (*x - mean) * (*x - mean)).sum::<Vec3>() / (v.len() - 1) as f32;
    Vec3::new(var.x.sqrt(), var.y.sqrt(), var.z.sqrt())
}

fn track(
    stage: &mut HandStage,
    pose_a: Affine3A,
    model: &SurfelModel,
    truth: Affine3A,
    seq: u64,
) -> amb_icp::IcpResult {
    let frame = stage.render(truth * pose_a, seq).expect("render");
    let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), None).expect("cloud");
    Aligner::new()
        .align(model, &cloud, Affine3A::IDENTITY, &IcpConfig::default())
        .expect("align")
}

#[test]
fn noise_off_the_hand_motion_is_recovered_exactly() {
    let (mut stage, pose_a, model, _) = setup(DepthNoise::exact(), 0);
    let truth = motion(
        Vec3::new(1.0, 2.0, 3.0),
        3.0,
        Vec3::new(0.004, -0.002, 0.002) * 2.0,
    );
    let r = track(&mut stage, pose_a, &model, truth, 1);
    let (rot, mm) = error(truth, r.camera_from_model);
    assert_eq!(r.status, Status::Converged);
    // The residual error is the sampling of two pixel grids on a hand with
    // edges and 8.5 mm fingers, not noise.
    assert!(rot < 0.05, "rotation error {rot}°");
    assert!(mm < 0.05, "translation error {mm} mm");
}

#[test]
fn the_convergence_basin_covers_ten_degrees_and_three_centimetres() {
    // The hand really moved 10° about each of several axes and 3 cm; the
    // tracker starts from the old pose, its crop box placed there, and has
    // to come back that far. A 3 cm jump is wider than the hand seen edge
    // on, so projective ICP alone finds no overlap; the tracker recentres.
    let (mut stage, pose_a, model, crop) = setup(DepthNoise::exact(), 0);
    let axes = [Vec3::X, Vec3::Y, Vec3::Z, Vec3::new(1.0, -1.0, 1.0)];
    let shifts = [
        Vec3::X,
        Vec3::Y,
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(0.0, -1.0, 1.0),
    ];
    for (k, (axis, dir)) in axes.into_iter().zip(shifts).enumerate() {
        let truth = motion(axis, 10.0, dir.normalize() * 0.03);
        let frame = stage.render(truth * pose_a, k as u64 + 1).expect("render");
        let crop_in_model = crop; // model frame = camera frame A
        let mut tracker = Tracker::new(
            model.clone(),
            Affine3A::IDENTITY,
            Some(crop_in_model),
            TrackerConfig::default(),
        )
        .expect("tracker");
        let outcome = tracker.track(&frame).expect("track");
        let TrackOutcome::Tracked(r) = outcome else {
            panic!("axis {axis}, shift {dir}: {outcome:?}");
        };
        let (rot, mm) = error(truth, r.camera_from_model);
        assert!(
            rot < 0.1 && mm < 0.2,
            "axis {axis}: {rot}°, {mm} mm after {} iterations",
            r.iterations
        );
    }
}

#[test]
fn with_sensor_noise_the_three_degree_motion_is_measured_to_a_tenth_of_a_degree() {
    // Both frames noisy, the model from one frame: the error is at the
    // noise floor (about 0.06° RMS over seeds here, see docs/BENCHMARKS.md).
    let mut worst = (0.0f32, 0.0f32);
    for seed in 0..4 {
        let (mut stage, pose_a, model, _) = setup(DepthNoise::default(), seed);
        let truth = motion(
            Vec3::new(1.0, 2.0, 3.0),
            3.0,
            Vec3::new(2.0, -1.0, 1.0).normalize() * 0.008,
        );
        let r = track(&mut stage, pose_a, &model, truth, 1);
        assert_eq!(r.status, Status::Converged, "seed {seed}");
        let (rot, mm) = error(truth, r.camera_from_model);
        worst = (worst.0.max(rot), worst.1.max(mm));
    }
    assert!(worst.0 < 0.15, "worst rotation error {}°", worst.0);
    assert!(worst.1 < 0.3, "worst translation error {} mm", worst.1);
}

/// Rotation standard deviation per camera axis (degrees) of 10
/// measurements, with fresh noise, of the still hand moved by `shift`
/// (metres, camera frame) from where the model was made, and whether every
/// run converged.
fn still_hand_rotation_std(config: &IcpConfig, seed: u64, shift: Vec3) -> (Vec3, bool) {
    let (mut stage, pose_a, model, crop) = setup(DepthNoise::default(), seed);
    let offset = Affine3A::from_translation(shift);
    let crop = OrientedBox::new(offset * crop.camera_from_box(), crop.half_extents()).expect("box");
    let mut aligner = Aligner::new();
    let mut w = Vec::new();
    let mut converged = true;
    for seq in 1..=10 {
        let frame = stage.render(offset * pose_a, seq).expect("render");
        let cloud = OrganisedCloud::from_frame(&frame, &CloudConfig::default(), Some(&crop))
            .expect("cloud");
        let r = aligner
            .align(&model, &cloud, offset, config)
            .expect("align");
        converged &= r.status == Status::Converged;
        w.push(small_angles(r.camera_from_model));
    }
    (std_dev(&w) * 180.0 / std::f32::consts::PI, converged)
}

#[test]
fn the_colour_refinement_tightens_repeated_measurements() {
    // Table 4.1's protocol at two positions away from where the model was
    // made (at that pose itself depth alone locks onto the pixel grid).
    let depth = IcpConfig::default();
    let colour = IcpConfig {
        photometric_weight: 1.0,
        ..IcpConfig::default()
    };
    let (mut sum_depth, mut sum_colour) = (0.0, 0.0);
    for (seed, shift) in [
        (3, Vec3::new(0.0, 0.05, 0.0)),
        (7, Vec3::new(0.1, -0.05, 0.1)),
    ] {
        let (d, _) = still_hand_rotation_std(&depth, seed, shift);
        let (c, converged) = still_hand_rotation_std(&colour, seed, shift);
        println!("seed {seed}, shift {shift}: rotation std depth {d}°, depth + colour {c}°");
        assert!(converged, "seed {seed}: every refined run converges");
        sum_depth += d.x + d.y + d.z;
        sum_colour += c.x + c.y + c.z;
    }
    assert!(
        sum_colour < 0.85 * sum_depth,
        "colour {sum_colour}° against depth {sum_depth}° (sums of per-axis std)"
    );
}

#[test]
fn repeated_measurements_of_a_still_hand_are_precise() {
    // Table 4.1's protocol at one position: 10 frames of fresh noise.
    let (mut stage, pose_a, model, crop) = setup(DepthNoise::default(), 7);
    let mut aligner = Aligner::new();
    let mut cloud = None::<OrganisedCloud>;
    let (mut t, mut w) = (Vec::new(), Vec::new());
    for seq in 1..=10 {
        let frame = stage.render(pose_a, seq).expect("render");
        let c = match cloud.as_mut() {
            Some(c) => {
                c.update(&frame, &CloudConfig::default(), Some(&crop))
                    .expect("cloud");
                c
            }
            None => cloud.insert(
                OrganisedCloud::from_frame(&frame, &CloudConfig::default(), Some(&crop))
                    .expect("cloud"),
            ),
        };
        let r = aligner
            .align(&model, c, Affine3A::IDENTITY, &IcpConfig::default())
            .expect("align");
        assert_ne!(r.status, Status::Degenerate);
        t.push(
            r.camera_from_model
                .transform_point3(Vec3::new(0.0, 0.0, HAND_Z))
                * 1e3,
        );
        w.push(small_angles(r.camera_from_model));
    }
    let (st, sw) = (std_dev(&t), std_dev(&w) * 180.0 / std::f32::consts::PI);
    // The thesis measured 1.14 / 1.68 / 0.31 mm and 0.13 / 0.10 / 0.18°.
    assert!(st.max_element() < 0.3, "translation std {st} mm");
    assert!(sw.max_element() < 0.1, "rotation std {sw}°");
    assert!(st.max_element() > 0.0, "noise must move the estimate");
}
