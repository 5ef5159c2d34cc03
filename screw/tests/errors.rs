//! Inputs that are not rigid transforms (or not valid screws, twists or
//! tolerances) are typed errors that say what was wrong and by how much.

use amb_screw::{
    DecomposeConfig, MAX_MAGNITUDE, RIGIDITY_TOLERANCE, RigidTransform, Screw, ScrewError, Twist,
};
use glam::{DAffine3, DMat3, DQuat, DVec3};

fn rotation() -> DMat3 {
    DMat3::from_axis_angle(DVec3::new(1.0, 2.0, 2.0) / 3.0, 0.8)
}

/// A row-major 4x4 matrix from parts, without any check.
fn row_major(r: DMat3, t: DVec3) -> [f64; 16] {
    let c = |j: usize| r.col(j);
    [
        c(0).x,
        c(1).x,
        c(2).x,
        t.x, //
        c(0).y,
        c(1).y,
        c(2).y,
        t.y, //
        c(0).z,
        c(1).z,
        c(2).z,
        t.z, //
        0.0,
        0.0,
        0.0,
        1.0,
    ]
}

#[test]
fn a_valid_matrix_is_accepted() {
    let m = row_major(rotation(), DVec3::new(0.1, 0.2, 0.3));
    let t = RigidTransform::from_row_major(&m).expect("rigid");
    assert_eq!(t.to_row_major(), m);
}

#[test]
fn nan_and_infinity_name_their_entry() {
    let mut m = row_major(rotation(), DVec3::ZERO);
    m[6] = f64::NAN;
    let err = RigidTransform::from_row_major(&m).expect_err("NaN");
    assert!(
        matches!(err, ScrewError::NonFinite { index: 6, value, .. } if value.is_nan()),
        "{err:?}"
    );
    let mut m = row_major(rotation(), DVec3::ZERO);
    m[11] = f64::NEG_INFINITY;
    assert_eq!(
        RigidTransform::from_row_major(&m),
        Err(ScrewError::NonFinite {
            what: "matrix (row-major)",
            index: 11,
            value: f64::NEG_INFINITY
        })
    );
    let affine = DAffine3::from_mat3_translation(rotation(), DVec3::new(0.0, f64::INFINITY, 0.0));
    assert!(matches!(
        RigidTransform::from_affine(affine),
        Err(ScrewError::NonFinite { index: 7, .. })
    ));
}

#[test]
fn scaled_rotation_reports_its_deviation() {
    let m = row_major(rotation() * 1.001, DVec3::ZERO);
    let err = RigidTransform::from_row_major(&m).expect_err("scaled");
    let ScrewError::NotOrthonormal {
        max_deviation,
        tolerance,
    } = err
    else {
        panic!("{err:?}");
    };
    // RᵀR = 1.001² I: the diagonal is off by 2.001e-3.
    assert!((max_deviation - 2.001e-3).abs() < 1e-12, "{max_deviation}");
    assert_eq!(tolerance, RIGIDITY_TOLERANCE);
    let text = ScrewError::NotOrthonormal {
        max_deviation,
        tolerance,
    }
    .to_string();
    assert!(text.contains("2.001") && text.contains("1e-9"), "{text}");
}

#[test]
fn sheared_matrix_is_not_orthonormal() {
    let shear = DMat3::from_cols(DVec3::X, DVec3::new(0.01, 1.0, 0.0), DVec3::Z);
    let m = row_major(shear, DVec3::ZERO);
    assert!(matches!(
        RigidTransform::from_row_major(&m),
        Err(ScrewError::NotOrthonormal { max_deviation, .. }) if (max_deviation - 0.01).abs() < 1e-15
    ));
}

#[test]
fn reflection_reports_its_determinant() {
    let mirror = rotation() * DMat3::from_diagonal(DVec3::new(1.0, 1.0, -1.0));
    let m = row_major(mirror, DVec3::ZERO);
    let err = RigidTransform::from_row_major(&m).expect_err("reflection");
    assert!(
        matches!(err, ScrewError::NotProperRotation { determinant } if (determinant + 1.0).abs() < 1e-12),
        "{err:?}"
    );
    let affine = DAffine3::from_mat3_translation(mirror, DVec3::ZERO);
    assert!(matches!(
        RigidTransform::from_affine(affine),
        Err(ScrewError::NotProperRotation { .. })
    ));
}

#[test]
fn projective_bottom_row_is_rejected() {
    let mut m = row_major(rotation(), DVec3::ZERO);
    m[14] = 0.5;
    assert_eq!(
        RigidTransform::from_row_major(&m),
        Err(ScrewError::NotHomogeneous {
            bottom_row: [0.0, 0.0, 0.5, 1.0],
            max_deviation: 0.5,
            tolerance: RIGIDITY_TOLERANCE
        })
    );
}

#[test]
fn tolerance_is_a_sharp_boundary() {
    let r = rotation();
    let perturbed = |eps: f64| {
        let mut m = row_major(r, DVec3::ZERO);
        m[0] += eps;
        m
    };
    // RᵀR − I changes by about 2·eps·r00 on its first diagonal entry.
    assert!(RigidTransform::from_row_major(&perturbed(1e-12)).is_ok());
    assert!(matches!(
        RigidTransform::from_row_major(&perturbed(1e-8)),
        Err(ScrewError::NotOrthonormal { .. })
    ));
    assert!(RigidTransform::from_row_major_with_tolerance(&perturbed(1e-8), 1e-6).is_ok());
    assert_eq!(
        RigidTransform::from_row_major_with_tolerance(&perturbed(0.0), -1.0),
        Err(ScrewError::InvalidTolerance {
            what: "tolerance",
            value: -1.0
        })
    );
    assert!(matches!(
        RigidTransform::from_affine_with_tolerance(DAffine3::IDENTITY, f64::NAN),
        Err(ScrewError::InvalidTolerance { .. })
    ));
}

#[test]
fn oversized_translation_is_out_of_range() {
    let m = row_major(rotation(), DVec3::new(0.0, 0.0, 1e200));
    assert_eq!(
        RigidTransform::from_row_major(&m),
        Err(ScrewError::OutOfRange {
            what: "translation",
            index: 2,
            value: 1e200,
            limit: MAX_MAGNITUDE
        })
    );
}

#[test]
fn non_unit_quaternion_is_rejected() {
    let q = DQuat::from_xyzw(0.0, 0.0, 0.6, 0.9);
    let err = RigidTransform::from_rotation_translation(q, DVec3::ZERO).expect_err("not unit");
    assert!(
        matches!(err, ScrewError::NotUnitQuaternion { norm, .. } if (norm - 1.17_f64.sqrt()).abs() < 1e-12),
        "{err:?}"
    );
    let nan = DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0);
    assert!(matches!(
        RigidTransform::from_rotation_translation(nan, DVec3::ZERO),
        Err(ScrewError::NonFinite { index: 0, .. })
    ));
}

#[test]
fn invalid_screws_are_rejected() {
    assert_eq!(
        Screw::new(DVec3::ZERO, DVec3::ZERO, 1.0, 0.0),
        Err(ScrewError::ZeroAxis { norm: 0.0 })
    );
    assert!(matches!(
        Screw::new(DVec3::new(1e-320, 0.0, 0.0), DVec3::ZERO, 1.0, 0.0),
        Err(ScrewError::ZeroAxis { .. })
    ));
    assert!(matches!(
        Screw::new(DVec3::Z, DVec3::new(0.0, f64::NAN, 0.0), 1.0, 0.0),
        Err(ScrewError::NonFinite {
            what: "screw point",
            index: 1,
            ..
        })
    ));
    assert!(matches!(
        Screw::new(DVec3::Z, DVec3::ZERO, f64::INFINITY, 0.0),
        Err(ScrewError::NonFinite {
            what: "screw angle",
            ..
        })
    ));
    assert!(matches!(
        Screw::new(DVec3::Z, DVec3::ZERO, 0.0, -1e160),
        Err(ScrewError::OutOfRange {
            what: "screw displacement",
            ..
        })
    ));
}

#[test]
fn invalid_twists_are_rejected_by_exp() {
    let xi = Twist::from_array([0.0, 0.0, 0.0, 0.0, f64::NAN, 0.0]);
    assert!(matches!(
        xi.exp(),
        Err(ScrewError::NonFinite {
            what: "twist",
            index: 4,
            ..
        })
    ));
    let xi = Twist::from_array([1e151, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(matches!(
        xi.exp(),
        Err(ScrewError::OutOfRange {
            what: "twist",
            index: 0,
            ..
        })
    ));
}

#[test]
fn invalid_decompose_thresholds_are_rejected() {
    let config = DecomposeConfig {
        min_translation: -1e-3,
        ..DecomposeConfig::default()
    };
    assert_eq!(
        Screw::decompose_with(&RigidTransform::IDENTITY, &config),
        Err(ScrewError::InvalidTolerance {
            what: "DecomposeConfig::min_translation",
            value: -1e-3
        })
    );
}
