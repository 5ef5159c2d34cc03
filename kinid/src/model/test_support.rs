//! Random models for the tests: generic, parallel, nearly parallel,
//! intersecting and perpendicular consecutive axes, prismatic joints and
//! camera-side joints.

use amb_hw::{JointKind, JointLimits};
use glam::{DAffine3, DQuat, DVec3};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::{ChainSide, KinematicModel, ModelJoint};

pub(crate) fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

pub(crate) fn unit(rng: &mut Xoshiro256PlusPlus) -> DVec3 {
    loop {
        let v = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.length() > 0.2 && v.length() < 1.0 {
            return v.normalize();
        }
    }
}

/// A unit vector perpendicular to unit `u`.
pub(crate) fn perpendicular(rng: &mut Xoshiro256PlusPlus, u: DVec3) -> DVec3 {
    loop {
        let v = unit(rng);
        let p = v - u * v.dot(u);
        if p.length() > 0.2 {
            return p.normalize();
        }
    }
}

pub(crate) fn rigid(rng: &mut Xoshiro256PlusPlus) -> DAffine3 {
    let rotation = DQuat::from_axis_angle(unit(rng), rng.random_range(-3.0..3.0));
    let t = DVec3::new(
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.5..0.5),
        rng.random_range(0.5..1.5),
    );
    DAffine3::from_rotation_translation(rotation, t)
}

/// The relation of a joint's axis to the previous axis (the camera's z for
/// the first joint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Relation {
    Generic,
    Parallel,
    NearlyParallel,
    Intersecting,
    Perpendicular,
}

pub(crate) const RELATIONS: [Relation; 5] = [
    Relation::Generic,
    Relation::Parallel,
    Relation::NearlyParallel,
    Relation::Intersecting,
    Relation::Perpendicular,
];

/// A random model of `n` joints with the given relations (cycled) and the
/// given probability of a prismatic joint. The first joint is camera-side
/// when `neck` is set.
pub(crate) fn random_model(
    rng: &mut Xoshiro256PlusPlus,
    n: usize,
    relations: &[Relation],
    prismatic_probability: f64,
    neck: bool,
) -> KinematicModel {
    let mut joints = Vec::new();
    let (mut u, mut c) = (DVec3::Z, DVec3::ZERO);
    for i in 0..n {
        let relation = relations[i % relations.len()];
        let prismatic = rng.random_bool(prismatic_probability);
        let mut point = DVec3::new(
            rng.random_range(-0.4..0.4),
            rng.random_range(-0.4..0.4),
            rng.random_range(0.6..1.4),
        );
        let axis = match relation {
            Relation::Generic => unit(rng),
            Relation::Parallel => {
                if rng.random_bool(0.5) {
                    u
                } else {
                    -u
                }
            }
            Relation::NearlyParallel => DQuat::from_axis_angle(perpendicular(rng, u), 0.01) * u,
            Relation::Intersecting => {
                point = c + u * rng.random_range(-0.5..0.5);
                unit(rng)
            }
            Relation::Perpendicular => perpendicular(rng, u),
        };
        let zero = rng.random_range(-0.5..0.5);
        let half = if prismatic { 0.3 } else { 1.5 };
        joints.push(ModelJoint {
            name: format!("j{i}"),
            kind: if prismatic {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
            axis,
            point: if prismatic { DVec3::ZERO } else { point },
            side: if neck && i == 0 {
                ChainSide::Camera
            } else {
                ChainSide::Hand
            },
            zero,
            limits: JointLimits {
                lower: zero - half,
                upper: zero + half,
                max_speed: 1.0,
            },
            axis_std_rad: 0.001,
            point_std_m: 0.002,
        });
        u = axis;
        c = if prismatic { c } else { point };
    }
    KinematicModel::new(joints, rigid(rng)).expect("valid random model")
}

/// Random readings inside the model's limits.
pub(crate) fn random_q(rng: &mut Xoshiro256PlusPlus, model: &KinematicModel) -> Vec<f64> {
    model
        .joints
        .iter()
        .map(|j| rng.random_range(j.limits.lower..j.limits.upper))
        .collect()
}

/// Largest absolute entry difference of two affine transforms.
pub(crate) fn max_diff(a: DAffine3, b: DAffine3) -> f64 {
    a.to_cols_array()
        .iter()
        .zip(b.to_cols_array())
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
}

/// Largest absolute entry difference of two 3x3 matrices.
pub(crate) fn mat_diff(a: glam::DMat3, b: glam::DMat3) -> f64 {
    a.to_cols_array()
        .iter()
        .zip(b.to_cols_array())
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
}
