//! [`RigidTransform`]: an element of SE(3), checked on construction.

use glam::{DAffine3, DMat3, DMat4, DQuat, DVec3};

use crate::{MAX_MAGNITUDE, RIGIDITY_TOLERANCE, ScrewError, Twist, se3};

/// A rigid transform T = (R, t) ∈ SE(3), eq. 4.13: it maps a point x to
/// `R x + t`, with R a rotation (orthonormal, det +1) and t in metres.
///
/// Name values by their frames: `camera_from_hand` maps hand coordinates to
/// camera coordinates. The motion of a tracked body between two instants,
/// expressed in the camera frame, is
/// `camera_from_hand_after * camera_from_hand_before.inverse()`; its screw
/// ([`Screw::decompose`](crate::Screw::decompose)) is then the joint axis in
/// camera coordinates.
///
/// Every constructor checks its input: R orthonormal and proper within a
/// tolerance ([`RIGIDITY_TOLERANCE`] unless given), every entry finite and at
/// most [`MAX_MAGNITUDE`] in size. R is stored as given, not
/// re-orthonormalised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    rotation: DMat3,
    translation: DVec3,
}

impl Default for RigidTransform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl RigidTransform {
    /// The identity transform.
    pub const IDENTITY: Self = Self {
        rotation: DMat3::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// From a 4x4 homogeneous matrix in row-major order
    /// `[r00, r01, r02, t0, r10, …, 0, 0, 0, 1]` (translation in metres),
    /// checked with [`RIGIDITY_TOLERANCE`].
    ///
    /// # Errors
    /// [`ScrewError::NonFinite`], [`ScrewError::OutOfRange`],
    /// [`ScrewError::NotHomogeneous`], [`ScrewError::NotOrthonormal`] or
    /// [`ScrewError::NotProperRotation`], naming the entry or the size of
    /// the violation.
    ///
    /// ```
    /// use amb_screw::{RigidTransform, ScrewError};
    /// let shifted = RigidTransform::from_row_major(&[
    ///     1.0, 0.0, 0.0, 0.5,
    ///     0.0, 1.0, 0.0, 0.0,
    ///     0.0, 0.0, 1.0, 0.0,
    ///     0.0, 0.0, 0.0, 1.0,
    /// ])?;
    /// assert_eq!(shifted.translation().x, 0.5);
    /// let scaled = RigidTransform::from_row_major(&[
    ///     2.0, 0.0, 0.0, 0.0,
    ///     0.0, 2.0, 0.0, 0.0,
    ///     0.0, 0.0, 2.0, 0.0,
    ///     0.0, 0.0, 0.0, 1.0,
    /// ]);
    /// assert!(matches!(scaled, Err(ScrewError::NotOrthonormal { max_deviation, .. }) if max_deviation == 3.0));
    /// # Ok::<(), ScrewError>(())
    /// ```
    pub fn from_row_major(m: &[f64; 16]) -> Result<Self, ScrewError> {
        Self::from_row_major_with_tolerance(m, RIGIDITY_TOLERANCE)
    }

    /// As [`from_row_major`](Self::from_row_major) with an explicit
    /// `tolerance` (dimensionless) on the entries of RᵀR − I and of the
    /// bottom row.
    ///
    /// # Errors
    /// As [`from_row_major`](Self::from_row_major), and
    /// [`ScrewError::InvalidTolerance`] if `tolerance` is negative or not
    /// finite.
    pub fn from_row_major_with_tolerance(
        m: &[f64; 16],
        tolerance: f64,
    ) -> Result<Self, ScrewError> {
        check_tolerance("tolerance", tolerance)?;
        check_finite("matrix (row-major)", m)?;
        let bottom_row = [m[12], m[13], m[14], m[15]];
        let max_deviation = bottom_row
            .iter()
            .zip([0.0, 0.0, 0.0, 1.0])
            .fold(0.0_f64, |a, (x, want)| a.max((x - want).abs()));
        if max_deviation > tolerance {
            return Err(ScrewError::NotHomogeneous {
                bottom_row,
                max_deviation,
                tolerance,
            });
        }
        let rotation = DMat3::from_cols(
            DVec3::new(m[0], m[4], m[8]),
            DVec3::new(m[1], m[5], m[9]),
            DVec3::new(m[2], m[6], m[10]),
        );
        let translation = DVec3::new(m[3], m[7], m[11]);
        check_magnitude("translation", &translation.to_array())?;
        check_rotation(rotation, tolerance)?;
        Ok(Self {
            rotation,
            translation,
        })
    }

    /// From a glam affine transform (`matrix3` must be a rotation,
    /// `translation` in metres), checked with [`RIGIDITY_TOLERANCE`].
    ///
    /// # Errors
    /// As [`from_row_major`](Self::from_row_major) (without the bottom-row
    /// check, which a `DAffine3` cannot violate).
    pub fn from_affine(affine: DAffine3) -> Result<Self, ScrewError> {
        Self::from_affine_with_tolerance(affine, RIGIDITY_TOLERANCE)
    }

    /// As [`from_affine`](Self::from_affine) with an explicit `tolerance` on
    /// the entries of RᵀR − I.
    ///
    /// # Errors
    /// As [`from_affine`](Self::from_affine), and
    /// [`ScrewError::InvalidTolerance`].
    pub fn from_affine_with_tolerance(
        affine: DAffine3,
        tolerance: f64,
    ) -> Result<Self, ScrewError> {
        // DMat4::from(DAffine3) has the exact bottom row [0, 0, 0, 1].
        let m = DMat4::from(affine).transpose().to_cols_array();
        Self::from_row_major_with_tolerance(&m, tolerance)
    }

    /// From a unit quaternion (|q| within [`RIGIDITY_TOLERANCE`] of 1) and a
    /// translation in metres. The quaternion is used as given (not
    /// renormalised).
    ///
    /// # Errors
    /// [`ScrewError::NonFinite`], [`ScrewError::OutOfRange`] or
    /// [`ScrewError::NotUnitQuaternion`].
    pub fn from_rotation_translation(
        rotation: DQuat,
        translation: DVec3,
    ) -> Result<Self, ScrewError> {
        check_finite("quaternion (x, y, z, w)", &rotation.to_array())?;
        check_magnitude("translation", &translation.to_array())?;
        let norm = rotation.length();
        if !((norm - 1.0).abs() <= RIGIDITY_TOLERANCE) {
            return Err(ScrewError::NotUnitQuaternion {
                norm,
                tolerance: RIGIDITY_TOLERANCE,
            });
        }
        Ok(Self {
            rotation: DMat3::from_quat(rotation),
            translation,
        })
    }

    /// A pure translation by `translation` (m).
    ///
    /// # Errors
    /// [`ScrewError::NonFinite`] or [`ScrewError::OutOfRange`].
    pub fn from_translation(translation: DVec3) -> Result<Self, ScrewError> {
        check_magnitude("translation", &translation.to_array())?;
        Ok(Self {
            rotation: DMat3::IDENTITY,
            translation,
        })
    }

    /// For results this crate has just computed from checked inputs
    /// (rotation orthonormal by construction).
    pub(crate) const fn from_parts_unchecked(rotation: DMat3, translation: DVec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// The rotation R (orthonormal, det +1).
    pub fn rotation(&self) -> DMat3 {
        self.rotation
    }

    /// The translation t (m).
    pub fn translation(&self) -> DVec3 {
        self.translation
    }

    /// As a glam affine transform.
    pub fn to_affine(&self) -> DAffine3 {
        DAffine3::from_mat3_translation(self.rotation, self.translation)
    }

    /// As a 4x4 homogeneous matrix, row-major (the layout
    /// [`from_row_major`](Self::from_row_major) reads).
    pub fn to_row_major(&self) -> [f64; 16] {
        let (r, t) = (self.rotation, self.translation);
        [
            r.x_axis.x, r.y_axis.x, r.z_axis.x, t.x, //
            r.x_axis.y, r.y_axis.y, r.z_axis.y, t.y, //
            r.x_axis.z, r.y_axis.z, r.z_axis.z, t.z, //
            0.0, 0.0, 0.0, 1.0,
        ]
    }

    /// T⁻¹ = (Rᵀ, −Rᵀt).
    pub fn inverse(&self) -> Self {
        let rt = self.rotation.transpose();
        Self {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// `R x + t` for a point `x` (m).
    pub fn transform_point(&self, point: DVec3) -> DVec3 {
        self.rotation * point + self.translation
    }

    /// `R x` for a direction `x` (translation ignored).
    pub fn transform_vector(&self, vector: DVec3) -> DVec3 {
        self.rotation * vector
    }

    /// The logarithm, a twist `[ω, v]` with |ω| ∈ [0, π]: see [`se3::log`].
    pub fn log(&self) -> Twist {
        se3::log(self)
    }

    /// The adjoint Ad_T applied to a twist `[ω, v]` (rotation first; not in
    /// the thesis, which needs no change of frame for twists):
    /// `Ad_T [ω, v] = [R ω, t × (R ω) + R v]`, so that
    /// `exp(Ad_T ξ) = T exp(ξ) T⁻¹`.
    pub fn adjoint_apply(&self, twist: &Twist) -> Twist {
        let omega = self.rotation * twist.omega;
        Twist::new(
            omega,
            self.translation.cross(omega) + self.rotation * twist.v,
        )
    }

    /// The 6x6 adjoint matrix (dimensionless blocks R, and hat(t) R in m)
    /// for twists `[ω, v]`, row-major
    /// (`adjoint()[row][column]`):
    ///
    /// ```text
    /// Ad_T = ⎡   R      0 ⎤
    ///        ⎣ hat(t) R  R ⎦
    /// ```
    pub fn adjoint(&self) -> [[f64; 6]; 6] {
        let r = self.rotation;
        let tr = crate::so3::hat(self.translation) * r;
        let mut ad = [[0.0; 6]; 6];
        for (i, row) in ad.iter_mut().enumerate() {
            for (j, entry) in row.iter_mut().enumerate() {
                // Blocks by (row, column) of the 2x2 block layout above.
                *entry = match (i < 3, j < 3) {
                    (true, true) | (false, false) => r.col(j % 3)[i % 3],
                    (true, false) => 0.0,
                    (false, true) => tr.col(j)[i - 3],
                };
            }
        }
        ad
    }
}

impl std::ops::Mul for RigidTransform {
    type Output = RigidTransform;

    /// Composition: `(a * b).transform_point(x) = a.transform_point(b.transform_point(x))`,
    /// so `camera_from_hand = camera_from_base * base_from_hand`.
    fn mul(self, rhs: RigidTransform) -> RigidTransform {
        RigidTransform {
            rotation: self.rotation * rhs.rotation,
            translation: self.rotation * rhs.translation + self.translation,
        }
    }
}

impl TryFrom<DAffine3> for RigidTransform {
    type Error = ScrewError;

    fn try_from(affine: DAffine3) -> Result<Self, ScrewError> {
        Self::from_affine(affine)
    }
}

impl From<RigidTransform> for DAffine3 {
    fn from(t: RigidTransform) -> DAffine3 {
        t.to_affine()
    }
}

pub(crate) fn check_tolerance(what: &'static str, value: f64) -> Result<(), ScrewError> {
    if !(value >= 0.0) || !value.is_finite() {
        return Err(ScrewError::InvalidTolerance { what, value });
    }
    Ok(())
}

pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<(), ScrewError> {
    match values.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(ScrewError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Finite and at most [`MAX_MAGNITUDE`] in absolute value.
pub(crate) fn check_magnitude(what: &'static str, values: &[f64]) -> Result<(), ScrewError> {
    check_finite(what, values)?;
    match values.iter().position(|x| x.abs() > MAX_MAGNITUDE) {
        Some(index) => Err(ScrewError::OutOfRange {
            what,
            index,
            value: values[index],
            limit: MAX_MAGNITUDE,
        }),
        None => Ok(()),
    }
}

fn check_rotation(r: DMat3, tolerance: f64) -> Result<(), ScrewError> {
    let e = r.transpose() * r - DMat3::IDENTITY;
    let max_deviation = e
        .to_cols_array()
        .iter()
        .fold(0.0_f64, |a, x| a.max(x.abs()));
    if !(max_deviation <= tolerance) {
        return Err(ScrewError::NotOrthonormal {
            max_deviation,
            tolerance,
        });
    }
    let determinant = r.determinant();
    if !(determinant > 0.0) {
        return Err(ScrewError::NotProperRotation { determinant });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> RigidTransform {
        let q = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 1.1);
        RigidTransform::from_rotation_translation(q, DVec3::new(0.3, -2.0, 5.0)).expect("rigid")
    }

    #[test]
    fn row_major_round_trip_and_layout() {
        let t = sample();
        let m = t.to_row_major();
        assert_eq!(m[3], 0.3);
        assert_eq!(m[7], -2.0);
        assert_eq!(m[11], 5.0);
        assert_eq!(m[12..], [0.0, 0.0, 0.0, 1.0]);
        let back = RigidTransform::from_row_major(&m).expect("rigid");
        assert_eq!(back, t);
        // Row-major: m[1] is row 0, column 1 = R.col(1).x.
        assert_eq!(m[1], t.rotation().y_axis.x);
    }

    #[test]
    fn affine_round_trip() {
        let t = sample();
        assert_eq!(RigidTransform::from_affine(t.to_affine()), Ok(t));
    }

    #[test]
    fn inverse_and_composition() {
        let t = sample();
        let x = DVec3::new(0.7, 0.1, -3.0);
        assert!(((t.inverse() * t).transform_point(x) - x).length() < 1e-14);
        let u = t * t;
        assert!((u.transform_point(x) - t.transform_point(t.transform_point(x))).length() < 1e-14);
    }

    #[test]
    fn adjoint_matrix_matches_adjoint_apply() {
        let t = sample();
        let xi = Twist::from_array([0.1, -0.4, 0.9, 1.5, 0.2, -0.3]);
        let ad = t.adjoint();
        let a = xi.to_array();
        let by_matrix: Vec<f64> = ad
            .iter()
            .map(|row| row.iter().zip(a).map(|(m, x)| m * x).sum())
            .collect();
        let by_apply = t.adjoint_apply(&xi).to_array();
        for (m, p) in by_matrix.iter().zip(by_apply) {
            assert!((m - p).abs() < 1e-14);
        }
    }

    #[test]
    fn reflection_is_rejected_with_its_determinant() {
        let m = [
            -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        assert_eq!(
            RigidTransform::from_row_major(&m),
            Err(ScrewError::NotProperRotation { determinant: -1.0 })
        );
    }
}
