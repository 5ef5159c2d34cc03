//! The test arm shared by the kinematics and explorer tests: a neck, a
//! shoulder, an elbow and a three-axis wrist, and a zoom camera's
//! intrinsics.
#![allow(dead_code)]

use amb_hw::{Intrinsics, JointKind, JointLimits};
use amb_kinid::{ChainSide, KinematicModel, ModelJoint};
use glam::{DAffine3, DVec3};

pub fn joint(name: &str, side: ChainSide, axis: DVec3, point: DVec3, range: f64) -> ModelJoint {
    ModelJoint {
        name: name.into(),
        kind: JointKind::Revolute,
        axis,
        point,
        side,
        zero: 0.0,
        limits: JointLimits {
            lower: -range,
            upper: range,
            max_speed: 1.0,
        },
        axis_std_rad: 0.0,
        point_std_m: 0.0,
    }
}

/// Camera frame: x right, y down, z forward. A neck (pan about −y, tilt
/// about x, both through the camera), a shoulder and an elbow, and a
/// three-axis wrist at (0.15, 0.1, 0.6) holding the hand 5 cm beyond.
pub fn model(wrist_range: f64) -> KinematicModel {
    let wrist = DVec3::new(0.15, 0.1, 0.6);
    KinematicModel::new(
        vec![
            joint(
                "neck_pan",
                ChainSide::Camera,
                DVec3::NEG_Y,
                DVec3::ZERO,
                1.2,
            ),
            joint("neck_tilt", ChainSide::Camera, DVec3::X, DVec3::ZERO, 0.8),
            joint(
                "shoulder",
                ChainSide::Hand,
                DVec3::X,
                DVec3::new(0.15, 0.35, 0.25),
                1.5,
            ),
            joint(
                "elbow",
                ChainSide::Hand,
                DVec3::X,
                DVec3::new(0.15, 0.35, 0.5),
                1.5,
            ),
            joint("wrist_roll", ChainSide::Hand, DVec3::Y, wrist, wrist_range),
            joint("wrist_pitch", ChainSide::Hand, DVec3::X, wrist, wrist_range),
            joint("wrist_yaw", ChainSide::Hand, DVec3::Z, wrist, wrist_range),
        ],
        DAffine3::from_translation(wrist + DVec3::new(0.0, -0.05, 0.0)),
    )
    .unwrap()
}

pub fn zoom_intrinsics() -> Intrinsics {
    Intrinsics {
        width: 2048,
        height: 1536,
        fx: 2200.0,
        fy: 2200.0,
        cx: 1023.5,
        cy: 767.5,
    }
}
