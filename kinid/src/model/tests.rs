//! Tests of the zero-reference model: FK, Jacobians, IK, DH, URDF, JSON.

use amb_hw::{JointKind, JointLimits};
use amb_screw::{RigidTransform, so3};
use glam::{DAffine3, DMat3, DVec3};
use proptest::prelude::*;
use rand::RngExt;

use super::test_support::{
    RELATIONS, Relation, mat_diff, max_diff, random_model, random_q, rng, unit,
};
use super::*;
use crate::KinidError;

fn revolute(
    name: &str,
    axis: DVec3,
    point: DVec3,
    zero: f64,
    lower: f64,
    upper: f64,
) -> ModelJoint {
    ModelJoint {
        name: name.into(),
        kind: JointKind::Revolute,
        axis,
        point,
        side: ChainSide::Hand,
        zero,
        limits: JointLimits {
            lower,
            upper,
            max_speed: 1.0,
        },
        axis_std_rad: 0.0,
        point_std_m: 0.0,
    }
}

fn prismatic(name: &str, axis: DVec3, zero: f64, lower: f64, upper: f64) -> ModelJoint {
    ModelJoint {
        kind: JointKind::Prismatic,
        ..revolute(name, axis, DVec3::ZERO, zero, lower, upper)
    }
}

/// Shoulder and elbow about the camera's +y through (0, 0, 1) and
/// (0.4, 0, 1), then a slide along +x, hand at (0.7, 0.1, 1).
fn planar_arm() -> KinematicModel {
    KinematicModel::new(
        vec![
            revolute(
                "shoulder",
                DVec3::Y,
                DVec3::new(0.0, 0.0, 1.0),
                0.2,
                -2.0,
                2.0,
            ),
            revolute(
                "elbow",
                DVec3::Y,
                DVec3::new(0.4, 0.0, 1.0),
                -0.1,
                -2.0,
                2.0,
            ),
            prismatic("slide", DVec3::X, 0.05, -0.1, 0.2),
        ],
        DAffine3::from_translation(DVec3::new(0.7, 0.1, 1.0)),
    )
    .expect("valid")
}

#[test]
fn forward_of_planar_arm_matches_hand_computation() {
    let model = planar_arm();
    let q = [0.7, -0.4, 0.12];
    let (phi1, phi12, slide): (f64, f64, f64) = (0.7 - 0.2, 0.7 - 0.2 + (-0.4 + 0.1), 0.12 - 0.05);
    // Rotation by φ about +y maps (x, z) to (x cos φ + z sin φ, −x sin φ + z cos φ).
    let reach = 0.3 + slide;
    let expected = DVec3::new(
        0.4 * phi1.cos() + reach * phi12.cos(),
        0.1,
        1.0 - 0.4 * phi1.sin() - reach * phi12.sin(),
    );
    let hand = model.forward(&q).expect("valid q");
    assert!(
        (hand.translation - expected).length() < 1e-14,
        "{hand:?} vs {expected}"
    );
    assert!(mat_diff(hand.matrix3, DMat3::from_rotation_y(phi12)) < 1e-15);
    // At the zero readings the hand is at its zero-reference pose.
    let zero = model.forward(&model.zero_readings()).expect("valid");
    assert!(max_diff(zero, model.camera_from_hand_zero) < 1e-15);
    // forward_frames ends with the whole motion.
    let frames = model.forward_frames(&q).expect("valid");
    assert_eq!(frames.len(), 3);
    assert!(max_diff(frames[2] * model.camera_from_hand_zero, hand) < 1e-15);
}

#[test]
fn twists_follow_the_axis_convention() {
    let model = planar_arm();
    let xi = model.twist(1);
    assert_eq!(xi.omega, DVec3::Y);
    // v = −ω × p: the velocity of the camera origin under a unit rotation.
    assert!((xi.v - (-DVec3::Y.cross(DVec3::new(0.4, 0.0, 1.0)))).length() < 1e-15);
    assert_eq!(model.twist(2).omega, DVec3::ZERO);
    assert_eq!(model.twist(2).v, DVec3::X);
}

fn central_difference(model: &KinematicModel, q: &[f64], i: usize, h: f64) -> (DAffine3, DAffine3) {
    let (mut plus, mut minus) = (q.to_vec(), q.to_vec());
    plus[i] += h;
    minus[i] -= h;
    (
        model.forward(&plus).expect("valid"),
        model.forward(&minus).expect("valid"),
    )
}

#[test]
fn spatial_jacobian_matches_central_differences() {
    let mut rng = rng(11);
    for trial in 0..20 {
        let model = random_model(&mut rng, 6, &RELATIONS, 0.25, trial % 2 == 0);
        let q = random_q(&mut rng, &model);
        let j = model.jacobian(&q).expect("valid");
        let h = 1e-6;
        for i in 0..model.len() {
            let (plus, minus) = central_difference(&model, &q, i, h);
            // T(q + h eᵢ) T(q − h eᵢ)⁻¹ ≈ exp(2h ξᵢ') with ξᵢ' the spatial column.
            let rel = RigidTransform::from_affine_with_tolerance(plus * minus.inverse(), 1e-9)
                .expect("rigid");
            let fd = rel.log().scaled(1.0 / (2.0 * h)).to_array();
            for (r, value) in fd.iter().enumerate() {
                assert!(
                    (j[(r, i)] - value).abs() < 1e-7,
                    "trial {trial} joint {i} row {r}"
                );
            }
        }
    }
}

#[test]
fn hand_jacobian_matches_central_differences() {
    let mut rng = rng(12);
    for trial in 0..20 {
        let model = random_model(&mut rng, 6, &RELATIONS, 0.25, trial % 3 == 0);
        let q = random_q(&mut rng, &model);
        let j = model.hand_jacobian(&q).expect("valid");
        let h = 1e-6;
        for i in 0..model.len() {
            let (plus, minus) = central_difference(&model, &q, i, h);
            let omega = so3::log(plus.matrix3 * minus.matrix3.transpose()) / (2.0 * h);
            let velocity = (plus.translation - minus.translation) / (2.0 * h);
            for r in 0..3 {
                assert!(
                    (j[(r, i)] - omega[r]).abs() < 1e-7,
                    "trial {trial} ω joint {i}"
                );
                assert!(
                    (j[(r + 3, i)] - velocity[r]).abs() < 1e-7,
                    "trial {trial} ṗ joint {i}"
                );
            }
        }
    }
}

#[test]
fn ik_reaches_targets_from_forward_kinematics() {
    let mut rng = rng(21);
    let config = IkConfig::default();
    for trial in 0..20 {
        let model = random_model(&mut rng, 6, &[Relation::Generic], 0.0, false);
        let q_true = random_q(&mut rng, &model);
        let target = model.forward(&q_true).expect("valid");
        let solution = model
            .ik(target, &model.zero_readings(), &config)
            .unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        let reached = model.forward(&solution.q).expect("valid");
        let position_err = (reached.translation - target.translation).length();
        let rotation_err = so3::log(reached.matrix3 * target.matrix3.transpose()).length();
        assert!(position_err < 1e-4 && rotation_err < 1e-3, "trial {trial}");
        assert!((position_err - solution.position_err_m).abs() < 1e-12);
        assert!(solution.position_err_m <= config.position_tolerance_m);
        assert!(solution.rotation_err_rad <= config.rotation_tolerance_rad);
        for (joint, &qi) in model.joints.iter().zip(&solution.q) {
            assert!(qi >= joint.limits.lower + config.limit_margin);
            assert!(qi <= joint.limits.upper - config.limit_margin);
        }
    }
}

#[test]
fn ik_position_only_and_mixed_chains() {
    let mut rng = rng(22);
    let config = IkConfig {
        task: IkTask::PositionOnly,
        ..IkConfig::default()
    };
    for trial in 0..20 {
        let model = random_model(&mut rng, 4, &RELATIONS, 0.3, false);
        let q_true = random_q(&mut rng, &model);
        let target = model.forward(&q_true).expect("valid");
        // Any orientation: position only.
        let target =
            DAffine3::from_mat3_translation(DMat3::from_rotation_x(1.0), target.translation);
        let solution = model
            .ik(target, &model.zero_readings(), &config)
            .unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        let reached = model.forward(&solution.q).expect("valid");
        assert!(
            (reached.translation - target.translation).length() < 1e-5,
            "trial {trial}"
        );
    }
}

#[test]
fn ik_solves_targets_next_to_the_limits() {
    let mut rng = rng(23);
    let config = IkConfig::default();
    for trial in 0..30 {
        let model = random_model(&mut rng, 6, &[Relation::Generic], 0.0, false);
        // Every joint within 1e-3 of one of its limits.
        let q_true: Vec<f64> = model
            .joints
            .iter()
            .map(|j| {
                let inset = rng.random_range(1e-5..1e-3);
                if rng.random_bool(0.5) {
                    j.limits.lower + inset
                } else {
                    j.limits.upper - inset
                }
            })
            .collect();
        let target = model.forward(&q_true).expect("valid");
        let solution = model
            .ik(target, &model.zero_readings(), &config)
            .unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        for (joint, &qi) in model.joints.iter().zip(&solution.q) {
            assert!(joint.limits.contains(qi), "trial {trial}");
        }
    }
}

#[test]
fn ik_never_leaves_the_limits() {
    // One joint about z through (0.2, 0, 1), limited to ±0.5 rad: a turn of
    // 1 rad is beyond the limit.
    let model = KinematicModel::new(
        vec![revolute(
            "wrist",
            DVec3::Z,
            DVec3::new(0.2, 0.0, 1.0),
            0.0,
            -0.5,
            0.5,
        )],
        DAffine3::from_translation(DVec3::new(0.5, 0.0, 1.0)),
    )
    .expect("valid");
    let mut unlimited = model.clone();
    unlimited.joints[0].limits = JointLimits {
        lower: -3.0,
        upper: 3.0,
        max_speed: 1.0,
    };
    let target = unlimited.forward(&[1.0]).expect("valid");
    match model.ik(target, &[0.0], &IkConfig::default()) {
        Err(KinidError::Unreachable {
            position_err_m,
            rotation_err_rad,
            ..
        }) => {
            // The best the limited joint can do: stop at the limit, 0.5 rad short.
            assert!((rotation_err_rad - 0.5).abs() < 1e-3, "{rotation_err_rad}");
            assert!(position_err_m > 0.1);
        }
        other => panic!("expected Unreachable, got {other:?}"),
    }
    // Just inside the limit it is reachable.
    let target = model.forward(&[0.4999]).expect("valid");
    let solution = model
        .ik(target, &[-0.3], &IkConfig::default())
        .expect("reachable");
    assert!((solution.q[0] - 0.4999).abs() < 1e-4 && solution.q[0] <= 0.5 - 1e-6);

    // A 2-link arm whose elbow may bend only one way cannot reach the
    // mirror-image configuration's orientation, nor the position with the
    // other elbow sign.
    let arm = KinematicModel::new(
        vec![
            revolute(
                "shoulder",
                DVec3::Z,
                DVec3::new(0.0, 0.0, 1.0),
                0.0,
                -3.0,
                3.0,
            ),
            revolute("elbow", DVec3::Z, DVec3::new(0.3, 0.0, 1.0), 0.0, 0.0, 2.5),
        ],
        DAffine3::from_translation(DVec3::new(0.6, 0.0, 1.0)),
    )
    .expect("valid");
    let mut free = arm.clone();
    free.joints[1].limits.lower = -2.5;
    let target = free.forward(&[0.3, -1.2]).expect("valid");
    let err = arm.ik(target, &[0.0, 1.0], &IkConfig::default());
    assert!(
        matches!(err, Err(KinidError::Unreachable { .. })),
        "{err:?}"
    );
    // Position only, the other elbow branch reaches the same point inside the limits.
    let position_only = IkConfig {
        task: IkTask::PositionOnly,
        ..IkConfig::default()
    };
    let solution = arm
        .ik(target, &[0.0, 1.0], &position_only)
        .expect("other branch");
    assert!(solution.q[1] > 1.2 - 1e-3 && solution.q[1] <= 2.5);
    assert!(solution.position_err_m < 1e-5);
}

#[test]
fn ik_moves_only_the_active_joints() {
    let mut rng = rng(24);
    let mut model = random_model(&mut rng, 7, &[Relation::Generic], 0.0, true);
    assert_eq!(model.joints[0].side, ChainSide::Camera);
    let q_start = random_q(&mut rng, &model);
    let mut q_true = random_q(&mut rng, &model);
    q_true[0] = q_start[0];
    let target = model.forward(&q_true).expect("valid");
    // Default: the camera-side joint stays exactly where it is.
    let solution = model
        .ik(target, &q_start, &IkConfig::default())
        .expect("reachable");
    assert_eq!(solution.q[0].to_bits(), q_start[0].to_bits());
    // An explicit mask that also freezes joint 3: position only with 5 joints left.
    let mask = vec![false, true, true, false, true, true, true];
    let config = IkConfig {
        active: Some(mask.clone()),
        task: IkTask::PositionOnly,
        ..IkConfig::default()
    };
    let mut q_true2 = q_true.clone();
    q_true2[3] = q_start[3];
    let target2 = model.forward(&q_true2).expect("valid");
    let solution = model.ik(target2, &q_start, &config).expect("reachable");
    for (i, &active) in mask.iter().enumerate() {
        if !active {
            assert_eq!(solution.q[i].to_bits(), q_start[i].to_bits(), "joint {i}");
        }
    }
    // A target that needs the camera joint to move cannot be reached
    // without it: a model whose only hand joint cannot produce the motion.
    model.joints.truncate(2);
    model.joints[1].kind = JointKind::Prismatic;
    model.joints[1].point = DVec3::ZERO;
    let target = model
        .forward(&[q_start[0] + 0.5, model.joints[1].zero])
        .expect("valid");
    let err = model.ik(
        target,
        &[q_start[0], model.joints[1].zero],
        &IkConfig::default(),
    );
    assert!(
        matches!(err, Err(KinidError::Unreachable { .. })),
        "{err:?}"
    );
    // A frozen joint outside its limits is refused, not silently used.
    let mut q_bad = q_start.clone();
    let mut model = random_model(&mut rng, 3, &[Relation::Generic], 0.0, true);
    q_bad.truncate(3);
    q_bad[0] = model.joints[0].limits.upper + 0.1;
    let err = model.ik(
        model.forward(&model.zero_readings()).expect("valid"),
        &q_bad,
        &IkConfig::default(),
    );
    assert!(
        matches!(err, Err(KinidError::LimitViolation { .. })),
        "{err:?}"
    );
    // Only camera-side joints: nothing may move.
    model
        .joints
        .iter_mut()
        .for_each(|j| j.side = ChainSide::Camera);
    let err = model.ik(
        DAffine3::IDENTITY,
        &model.zero_readings(),
        &IkConfig::default(),
    );
    assert!(
        matches!(err, Err(KinidError::InvalidInput { .. })),
        "{err:?}"
    );
}

#[test]
fn ik_rejects_bad_input_and_config() {
    let model = planar_arm();
    let target = model.forward(&[0.1, 0.2, 0.0]).expect("valid");
    let config = IkConfig::default();
    assert!(matches!(
        model.ik(target, &[0.0, f64::NAN, 0.0], &config),
        Err(KinidError::InvalidInput { .. })
    ));
    assert!(matches!(
        model.ik(target, &[0.0, 0.0], &config),
        Err(KinidError::InvalidInput { .. })
    ));
    let mut bad_target = target;
    bad_target.translation.x = f64::INFINITY;
    assert!(matches!(
        model.ik(bad_target, &[0.0; 3], &config),
        Err(KinidError::InvalidInput { .. })
    ));
    let sheared = DAffine3::from_mat3_translation(
        DMat3::from_diagonal(DVec3::new(1.0, 2.0, 1.0)),
        DVec3::ZERO,
    );
    assert!(matches!(
        model.ik(sheared, &[0.0; 3], &config),
        Err(KinidError::InvalidInput { .. })
    ));
    let wrong_mask = IkConfig {
        active: Some(vec![true]),
        ..IkConfig::default()
    };
    assert!(matches!(
        model.ik(target, &[0.0; 3], &wrong_mask),
        Err(KinidError::InvalidInput { .. })
    ));
    let bad_weight = IkConfig {
        position_weight: -1.0,
        ..IkConfig::default()
    };
    assert!(matches!(
        model.ik(target, &[0.0; 3], &bad_weight),
        Err(KinidError::InvalidConfig {
            field: "IkConfig::position_weight",
            ..
        })
    ));
}

#[test]
fn forward_and_jacobian_reject_bad_readings() {
    let model = planar_arm();
    for q in [
        vec![0.0, f64::NAN, 0.0],
        vec![0.0, 0.0],
        vec![f64::INFINITY, 0.0, 0.0],
    ] {
        assert!(
            matches!(model.forward(&q), Err(KinidError::InvalidInput { .. })),
            "{q:?}"
        );
        assert!(matches!(
            model.jacobian(&q),
            Err(KinidError::InvalidInput { .. })
        ));
        assert!(matches!(
            model.hand_jacobian(&q),
            Err(KinidError::InvalidInput { .. })
        ));
        assert!(matches!(
            model.forward_frames(&q),
            Err(KinidError::InvalidInput { .. })
        ));
    }
    // Finite but absurd: the exponential refuses it rather than overflow.
    assert!(matches!(
        model.forward(&[0.0, 0.0, 1e300]),
        Err(KinidError::Screw(_))
    ));
}

#[test]
fn new_checks_and_normalises() {
    let good = || planar_arm().joints;
    let hand = DAffine3::from_translation(DVec3::new(0.7, 0.1, 1.0));
    // Slightly off unit axis and a point not closest to the origin: normalised.
    let mut joints = good();
    joints[0].axis = DVec3::new(0.0, 1.0 + 5e-7, 0.0);
    joints[0].point = DVec3::new(0.0, 0.3, 1.0);
    let model = KinematicModel::new(joints, hand).expect("within tolerance");
    assert_eq!(model.joints[0].axis, DVec3::Y);
    assert!((model.joints[0].point - DVec3::new(0.0, 0.0, 1.0)).length() < 1e-15);
    // A clearly non-unit axis is refused.
    let mut joints = good();
    joints[1].axis = DVec3::new(0.0, 1.1, 0.0);
    assert!(matches!(
        KinematicModel::new(joints, hand),
        Err(KinidError::InvalidInput { reason, .. }) if reason.contains("elbow")
    ));
    let mut joints = good();
    joints[1].point.x = f64::NAN;
    assert!(matches!(
        KinematicModel::new(joints, hand),
        Err(KinidError::InvalidInput { .. })
    ));
    let mut joints = good();
    joints[2].zero = 0.5;
    assert!(matches!(
        KinematicModel::new(joints, hand),
        Err(KinidError::LimitViolation { joint, .. }) if joint == "slide"
    ));
    let mut joints = good();
    joints[2].name = "shoulder".into();
    assert!(matches!(
        KinematicModel::new(joints, hand),
        Err(KinidError::InvalidInput { .. })
    ));
    assert!(matches!(
        KinematicModel::new(vec![], hand),
        Err(KinidError::InvalidInput { .. })
    ));
    let mut joints = good();
    joints[0].limits.lower = 3.0;
    assert!(KinematicModel::new(joints, hand).is_err());
    let mut joints = good();
    joints[0].point_std_m = -1.0;
    assert!(matches!(
        KinematicModel::new(joints, hand),
        Err(KinidError::InvalidInput { .. })
    ));
    let scaled = DAffine3::from_scale(DVec3::splat(1.01));
    assert!(matches!(
        KinematicModel::new(good(), scaled),
        Err(KinidError::InvalidInput { .. })
    ));
    // A rotation off by 1e-8 is re-orthonormalised.
    let mut nearly = DAffine3::from_rotation_z(0.3);
    nearly.matrix3.x_axis *= 1.0 + 1e-8;
    let model = KinematicModel::new(good(), nearly).expect("within tolerance");
    let r = model.camera_from_hand_zero.matrix3;
    assert!(mat_diff(r.transpose() * r, DMat3::IDENTITY) < 1e-15);
    assert!(mat_diff(r, DMat3::from_rotation_z(0.3)) < 1e-8);
}

#[test]
fn json_round_trip_is_exact() {
    let mut rng = rng(31);
    for _ in 0..5 {
        let model = random_model(&mut rng, 5, &RELATIONS, 0.3, true);
        let json = model.to_json().expect("serialisable");
        let back = KinematicModel::from_json(&json).expect("parses");
        assert_eq!(back, model);
    }
    let json = planar_arm().to_json().expect("serialisable");
    assert!(json.contains("\"shoulder\"") && json.contains('\n'));
    // Loading checks the model as `new` does.
    let broken = json.replacen("\"zero\": 0.2", "\"zero\": 5.0", 1);
    assert_ne!(broken, json);
    assert!(matches!(
        KinematicModel::from_json(&broken),
        Err(KinidError::LimitViolation { .. })
    ));
    assert!(matches!(
        KinematicModel::from_json("{"),
        Err(KinidError::Serde(_))
    ));
}

#[test]
fn dh_forward_equals_product_of_exponentials() {
    let mut rng = rng(41);
    let (mut modified, mut standard) = (0, 0);
    for trial in 0..60 {
        // Relations in a random order, so each follows each.
        let relations: Vec<Relation> = (0..6).map(|_| RELATIONS[rng.random_range(0..5)]).collect();
        let model = random_model(&mut rng, 6, &relations, 0.25, trial % 4 == 0);
        let rows = model.to_dh().expect("valid model");
        let tool = model.dh_tool().expect("valid model");
        assert_eq!(rows.len(), model.len());
        // Frame i's z lies on joint i's axis at the zero reference.
        let mut frame = DAffine3::IDENTITY;
        for (row, joint) in rows.iter().zip(&model.joints) {
            frame *= row.fixed_transform();
            assert!(
                (frame.matrix3.z_axis - joint.axis).length() < 1e-9,
                "trial {trial}"
            );
            if joint.kind == JointKind::Revolute {
                let off = (frame.translation - joint.point).cross(joint.axis).length();
                assert!(off < 1e-9, "trial {trial}: origin {off} m off the axis");
            }
            assert!(row.a >= 0.0);
            assert_eq!(row.modified, row.beta.is_some());
            if row.modified {
                modified += 1;
                assert_eq!(row.d, 0.0);
            } else {
                standard += 1;
            }
        }
        for _ in 0..5 {
            let q = random_q(&mut rng, &model);
            let poe = model.forward(&q).expect("valid");
            let dh = dh_forward(&rows, tool, &q).expect("valid");
            assert!(
                max_diff(poe, dh) < 1e-9,
                "trial {trial}: {}",
                max_diff(poe, dh)
            );
        }
    }
    assert!(
        modified > 30 && standard > 100,
        "{modified} modified, {standard} standard rows"
    );
    assert!(matches!(
        dh_forward(&[], DAffine3::IDENTITY, &[1.0]),
        Err(KinidError::InvalidInput { .. })
    ));
}

#[test]
fn dh_of_planar_arm_has_the_textbook_values() {
    // Camera z ⟂ y: the shoulder row is standard; shoulder ∥ elbow: modified
    // with a = 0.4, β = 0; the slide (along x) meets the elbow axis at
    // frame 2's origin: a = 0.
    let rows = planar_arm().to_dh().expect("valid");
    assert!(!rows[0].modified);
    assert!((rows[0].alpha.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!((rows[0].d - 1.0).abs() < 1e-12 && rows[0].a.abs() < 1e-12);
    assert!(rows[1].modified);
    assert!((rows[1].a - 0.4).abs() < 1e-12);
    assert!(rows[1].beta.expect("modified").abs() < 1e-12 && rows[1].alpha.abs() < 1e-12);
    assert!(!rows[2].modified && rows[2].a.abs() < 1e-12 && rows[2].d.abs() < 1e-12);
    let csv = planar_arm().to_dh_csv().expect("valid");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[0].contains("theta_offset_rad") && lines[0].contains("d_m"));
    let fields: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(fields[0], "elbow");
    assert_eq!(fields[7], "true");
    assert!((fields[4].parse::<f64>().expect("a") - 0.4).abs() < 1e-12);
    assert_eq!(lines[1].split(',').nth(6), Some(""));
}

#[test]
fn rpy_round_trips_including_gimbal_lock() {
    let mut rng = rng(51);
    let mut rotations: Vec<DMat3> = (0..200)
        .map(|_| DMat3::from_axis_angle(unit(&mut rng), rng.random_range(-3.1..3.1)))
        .collect();
    for pitch in [
        std::f64::consts::FRAC_PI_2,
        -std::f64::consts::FRAC_PI_2,
        // Near gimbal lock: cos(pitch) ~ 1e-7 and 1e-13.
        std::f64::consts::FRAC_PI_2 - 1e-7,
        -std::f64::consts::FRAC_PI_2 + 1e-13,
    ] {
        rotations.push(rotation_from_rpy(DVec3::new(0.3, pitch, -1.1)));
    }
    rotations.push(DMat3::IDENTITY);
    rotations.push(DMat3::from_rotation_z(std::f64::consts::PI));
    for r in rotations {
        let rpy = rpy_from_rotation(r);
        assert!(rpy.y.abs() <= std::f64::consts::FRAC_PI_2);
        let back = rotation_from_rpy(rpy);
        assert!(mat_diff(back, r) < 1e-14, "{r:?} → {rpy}");
    }
    // URDF's order: yaw about z applied last.
    let r = rotation_from_rpy(DVec3::new(0.0, 0.0, 0.5));
    assert!(mat_diff(r, DMat3::from_rotation_z(0.5)) < 1e-16);
}

/// Forward kinematics of a parsed URDF, from the root `camera` to `hand`.
fn urdf_forward(robot: &urdf_rs::Robot, q: &[f64], names: &[String]) -> DAffine3 {
    let mut link = "camera".to_string();
    let mut pose = DAffine3::IDENTITY;
    while link != "hand" {
        let joint = robot
            .joints
            .iter()
            .find(|j| j.parent.link == link)
            .unwrap_or_else(|| panic!("no joint after {link}"));
        let xyz = DVec3::from_array(*joint.origin.xyz);
        let rpy = DVec3::from_array(*joint.origin.rpy);
        let origin = DAffine3::from_mat3_translation(rotation_from_rpy(rpy), xyz);
        let axis = DVec3::from_array(*joint.axis.xyz).normalize();
        let motion = match joint.joint_type {
            urdf_rs::JointType::Fixed => DAffine3::IDENTITY,
            urdf_rs::JointType::Revolute => {
                let i = names
                    .iter()
                    .position(|n| *n == joint.name)
                    .expect("model joint");
                DAffine3::from_axis_angle(axis, q[i])
            }
            urdf_rs::JointType::Prismatic => {
                let i = names
                    .iter()
                    .position(|n| *n == joint.name)
                    .expect("model joint");
                DAffine3::from_translation(axis * q[i])
            }
            ref other => panic!("unexpected joint type {other:?}"),
        };
        pose = pose * origin * motion;
        link = joint.child.link.clone();
    }
    pose
}

#[test]
fn urdf_forward_equals_product_of_exponentials() {
    let mut rng = rng(61);
    for trial in 0..20 {
        let model = random_model(&mut rng, 6, &RELATIONS, 0.3, trial % 2 == 0);
        let text = model.to_urdf("amb & co");
        let robot = urdf_rs::read_from_string(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(robot.name, "amb & co");
        assert_eq!(robot.joints.len(), model.len() + 1);
        assert!(robot.links.iter().any(|l| l.name == "camera"));
        let names: Vec<String> = model.joints.iter().map(|j| j.name.clone()).collect();
        for joint in &model.joints {
            let parsed = robot
                .joints
                .iter()
                .find(|j| j.name == joint.name)
                .expect("same name");
            assert_eq!(parsed.limit.lower, joint.limits.lower);
            assert_eq!(parsed.limit.upper, joint.limits.upper);
            assert_eq!(parsed.limit.velocity, joint.limits.max_speed);
        }
        for _ in 0..5 {
            let q = random_q(&mut rng, &model);
            let poe = model.forward(&q).expect("valid");
            let urdf = urdf_forward(&robot, &q, &names);
            assert!(
                max_diff(poe, urdf) < 1e-9,
                "trial {trial}: {}",
                max_diff(poe, urdf)
            );
        }
        // At the zero readings, the hand is where the model says.
        let urdf = urdf_forward(&robot, &model.zero_readings(), &names);
        assert!(max_diff(urdf, model.camera_from_hand_zero) < 1e-12);
    }
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        -10.0..10.0_f64,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        proptest::num::f64::ANY,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// forward, the Jacobians and IK return a value or a typed error for
    /// any readings and any target, never panic.
    #[test]
    fn never_panics(
        seed in 0u64..1000,
        q in proptest::collection::vec(any_f64(), 0..6),
        target in proptest::array::uniform12(any_f64()),
        position_only in any::<bool>(),
    ) {
        let mut rng = rng(seed);
        let model = random_model(&mut rng, 4, &RELATIONS, 0.3, seed % 2 == 0);
        let _ = model.forward(&q);
        let _ = model.forward_frames(&q);
        let _ = model.jacobian(&q);
        let _ = model.hand_jacobian(&q);
        let config = IkConfig {
            task: if position_only { IkTask::PositionOnly } else { IkTask::Pose },
            max_iterations: 20,
            restarts: 2,
            ..IkConfig::default()
        };
        let arbitrary = DAffine3::from_cols_array(&target);
        let _ = model.ik(arbitrary, &q, &config);
        let rigid = DAffine3::from_rotation_translation(
            glam::DQuat::from_axis_angle(DVec3::Z, target[0].clamp(-10.0, 10.0)),
            DVec3::new(target[1], target[2], target[3]),
        );
        if let Ok(solution) = model.ik(rigid, &q, &config) {
            for (joint, &qi) in model.joints.iter().zip(&solution.q) {
                prop_assert!(joint.limits.contains(qi));
            }
        }
        let _ = model.ik(rigid, &model.zero_readings(), &config);
    }
}
