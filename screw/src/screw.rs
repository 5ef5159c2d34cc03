//! Screws: constructing a rigid transform from a screw (thesis 4.2.4.1,
//! eq. 4.10–4.12) and decomposing a rigid transform into its screw by
//! Chasles' theorem (4.2.4.2, eq. 4.13–4.19).

use glam::{DMat3, DVec3};

use crate::rigid::{check_finite, check_magnitude, check_tolerance};
use crate::{RigidTransform, ScrewError, Twist, so3};

/// A screw motion (thesis Fig. 4.8): rotation by θ about the line through
/// s₀ with unit direction ŝ, and displacement d along ŝ.
///
/// Invariants (kept by [`Screw::new`]): ŝ is a unit vector, s₀ is the point
/// of the axis closest to the origin (s₀ · ŝ = 0), and all values are finite.
/// θ is any real angle (rad, right-handed about ŝ); d is in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Screw {
    axis: DVec3,
    point: DVec3,
    angle: f64,
    displacement: f64,
}

/// The screw of a rigid transform, from [`Screw::decompose`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScrewMotion {
    /// θ ≤ `min_angle` and |t| ≤ `min_translation` ([`DecomposeConfig`]):
    /// no axis is defined.
    Identity,
    /// θ ≤ `min_angle`, |t| > `min_translation`: a prismatic motion. The
    /// screw has ŝ = t/|t|, θ = 0, d = |t| and, since any parallel line is an
    /// equally good axis (4.2.4.2: "if θ = 0 it is not possible to determine
    /// a value for s₀"), the line through the origin: s₀ = 0.
    Translation(Screw),
    /// θ > `min_angle`: a revolute or helical motion with a unique axis
    /// line, θ ∈ (0, π] and d = ŝ · t.
    Screw(Screw),
}

impl ScrewMotion {
    /// The screw, if the motion is not the identity.
    pub fn screw(&self) -> Option<&Screw> {
        match self {
            ScrewMotion::Identity => None,
            ScrewMotion::Translation(s) | ScrewMotion::Screw(s) => Some(s),
        }
    }

    /// The transform this motion describes (eq. 4.10). Equal to the
    /// decomposed transform up to rounding, and up to the dropped rotation
    /// (≤ `min_angle`) or translation (≤ `min_translation`) for
    /// [`Translation`](Self::Translation) and [`Identity`](Self::Identity).
    pub fn to_transform(&self) -> RigidTransform {
        self.screw()
            .map_or(RigidTransform::IDENTITY, Screw::to_transform)
    }
}

/// Thresholds of [`Screw::decompose_with`] (thesis 4.2.4.2, which tests
/// θ = 0 exactly and names no tolerance);
/// these defaults are that test up to rounding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecomposeConfig {
    /// Rotation angles θ at or below this (rad) count as zero: the motion is
    /// a translation or the identity. Above it, s₀ is determined to about
    /// ε·|t| / θ metres (ε = 2.2e-16), so a larger threshold suits noisy
    /// tracked motions. Default 1e-12 rad.
    pub min_angle: f64,
    /// With θ ≤ `min_angle`, translations |t| at or below this (m) count as
    /// zero: the motion is the identity. Default 1e-12 m.
    pub min_translation: f64,
}

impl Default for DecomposeConfig {
    /// ```
    /// let c = amb_screw::DecomposeConfig::default();
    /// assert_eq!((c.min_angle, c.min_translation), (1e-12, 1e-12));
    /// ```
    fn default() -> Self {
        Self {
            min_angle: 1e-12,
            min_translation: 1e-12,
        }
    }
}

impl Screw {
    /// A screw with axis direction `axis` (any non-zero length; it is
    /// normalised to ŝ), through `point` (m; any point on the axis: it is
    /// replaced by the one closest to the origin, s₀ = p − (p·ŝ)ŝ), rotating
    /// by `angle` θ (rad) and displacing by `displacement` d (m) along ŝ.
    ///
    /// # Errors
    /// [`ScrewError::NonFinite`] / [`ScrewError::OutOfRange`] for a
    /// non-finite or oversized input, [`ScrewError::ZeroAxis`] if `axis`
    /// cannot be normalised.
    pub fn new(
        axis: DVec3,
        point: DVec3,
        angle: f64,
        displacement: f64,
    ) -> Result<Self, ScrewError> {
        check_finite("screw axis", &axis.to_array())?;
        check_magnitude("screw point", &point.to_array())?;
        check_magnitude("screw angle", &[angle])?;
        check_magnitude("screw displacement", &[displacement])?;
        let axis = axis.try_normalize().ok_or(ScrewError::ZeroAxis {
            norm: axis.length(),
        })?;
        Ok(Self::from_unit_parts(axis, point, angle, displacement))
    }

    /// `axis` must be unit and everything finite.
    fn from_unit_parts(axis: DVec3, point: DVec3, angle: f64, displacement: f64) -> Self {
        let point = point - axis * axis.dot(point);
        Self {
            axis,
            point,
            angle,
            displacement,
        }
    }

    /// Unit axis direction ŝ.
    pub fn axis(&self) -> DVec3 {
        self.axis
    }

    /// The point s₀ of the axis closest to the origin (m); s₀ · ŝ = 0.
    pub fn point(&self) -> DVec3 {
        self.point
    }

    /// Rotation angle θ about ŝ (rad, right-handed).
    pub fn angle(&self) -> f64 {
        self.angle
    }

    /// Displacement d along ŝ (m).
    pub fn displacement(&self) -> f64 {
        self.displacement
    }

    /// Pitch h = d / θ (m/rad), or `None` for θ = 0 (infinite pitch: a pure
    /// translation).
    pub fn pitch(&self) -> Option<f64> {
        (self.angle != 0.0).then(|| self.displacement / self.angle)
    }

    /// The rigid transform of this screw, eq. 4.10:
    ///
    /// ```text
    /// T = ⎡ R_ŝ(θ)  s₀ − R_ŝ(θ) s₀ + d ŝ ⎤
    ///     ⎣   0               1          ⎦
    /// R_ŝ(θ) = I + [ŝ]× sin θ + [ŝ]×² (1 − cos θ)      (eq. 4.11, 4.12)
    /// ```
    ///
    /// Evaluated without cancellation: 1 − cos θ as 2 sin²(θ/2), and, since
    /// s₀ ⊥ ŝ, s₀ − R s₀ = (1 − cos θ) s₀ − sin θ (ŝ × s₀) (eq. 4.11 applied
    /// to s₀) rather than as a difference of two nearly equal vectors, so a
    /// small rotation about a distant axis keeps full relative accuracy.
    pub fn to_transform(&self) -> RigidTransform {
        let k = so3::hat(self.axis);
        let (sin, half) = (self.angle.sin(), (0.5 * self.angle).sin());
        let one_minus_cos = 2.0 * half * half;
        let r = DMat3::IDENTITY + k * sin + (k * k) * one_minus_cos;
        let t = self.point * one_minus_cos - self.axis.cross(self.point) * sin
            + self.axis * self.displacement;
        RigidTransform::from_parts_unchecked(r, t)
    }

    /// The twist `[θŝ, θ s₀ × ŝ + d ŝ]` (rotation first) whose exponential
    /// is [`to_transform`](Self::to_transform): the exponential coordinates
    /// of the screw.
    pub fn to_twist(&self) -> Twist {
        Twist::new(
            self.axis * self.angle,
            self.point.cross(self.axis) * self.angle + self.axis * self.displacement,
        )
    }

    /// Decomposes a rigid transform into its screw (Chasles' theorem,
    /// thesis 4.2.4.2) with the default [`DecomposeConfig`].
    ///
    /// ```
    /// use amb_screw::{Screw, ScrewMotion};
    /// use glam::DVec3;
    /// let joint = Screw::new(DVec3::Y, DVec3::new(0.2, 0.0, 1.0), 0.5, 0.0)?;
    /// let ScrewMotion::Screw(found) = Screw::decompose(&joint.to_transform()) else {
    ///     panic!("a rotation has an axis");
    /// };
    /// assert!((found.point() - DVec3::new(0.2, 0.0, 1.0)).length() < 1e-12);
    /// # Ok::<(), amb_screw::ScrewError>(())
    /// ```
    pub fn decompose(transform: &RigidTransform) -> ScrewMotion {
        decompose_checked(transform, &DecomposeConfig::default())
    }

    /// Decomposes a rigid transform T = (R, t) (eq. 4.13) into its screw:
    ///
    /// 1. R = R_ŝ(θ) (eq. 4.14): θ ∈ [0, π] and ŝ from [`so3::log`] (the
    ///    eigenvector of eigenvalue 1: from the skew part of R for θ ≤ π/2,
    ///    from its symmetric part above, so θ near π is accurate). θ is the
    ///    trace relation eq. 4.16 evaluated robustly ([`so3::angle`]).
    /// 2. d = ŝ · t (eq. 4.17).
    /// 3. s₀ solves eq. 4.15, t⊥ = t − dŝ = (I − R) s₀ with s₀ ⊥ ŝ, in closed
    ///    form: s₀ = ½ (t⊥ + cot(θ/2) ŝ × t⊥). This is the point where the
    ///    bisecting planes of eq. 4.18–4.19 (Fig. 4.9) meet the plane
    ///    ŝ · x = 0, without having to search for a point x off the axis; at
    ///    θ = π it is the thesis's midpoint rule, s₀ = ½ t⊥.
    ///
    /// θ ≤ `min_angle` gives [`ScrewMotion::Translation`] (axis = t/|t|,
    /// s₀ = 0) or [`ScrewMotion::Identity`]. At θ = π exactly, ŝ and −ŝ
    /// describe the same motion (with d negated); the sign follows
    /// [`so3::log`].
    ///
    /// # Errors
    /// [`ScrewError::InvalidTolerance`] if a threshold in `config` is
    /// negative or not finite.
    pub fn decompose_with(
        transform: &RigidTransform,
        config: &DecomposeConfig,
    ) -> Result<ScrewMotion, ScrewError> {
        check_tolerance("DecomposeConfig::min_angle", config.min_angle)?;
        check_tolerance("DecomposeConfig::min_translation", config.min_translation)?;
        Ok(decompose_checked(transform, config))
    }
}

fn decompose_checked(transform: &RigidTransform, config: &DecomposeConfig) -> ScrewMotion {
    let t = transform.translation();
    let omega = so3::log(transform.rotation());
    let theta = omega.length();
    if theta <= config.min_angle {
        let distance = t.length();
        if distance <= config.min_translation {
            return ScrewMotion::Identity;
        }
        return match t.try_normalize() {
            Some(axis) => {
                ScrewMotion::Translation(Screw::from_unit_parts(axis, DVec3::ZERO, 0.0, distance))
            }
            // |t| > min_translation ≥ 0 but too small to normalise (denormal).
            None => ScrewMotion::Identity,
        };
    }
    let Some(axis) = omega.try_normalize() else {
        return ScrewMotion::Identity; // unreachable: θ > min_angle ≥ 0
    };
    let d = axis.dot(t); // eq. 4.17
    let t_perp = t - axis * d;
    let cot_half = 1.0 / (0.5 * theta).tan();
    let point = 0.5 * (t_perp + axis.cross(t_perp) * cot_half);
    ScrewMotion::Screw(Screw::from_unit_parts(axis, point, theta, d))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn new_normalises_axis_and_projects_point() {
        let s = Screw::new(
            DVec3::new(0.0, 0.0, 2.0),
            DVec3::new(1.0, 2.0, 7.0),
            0.3,
            0.1,
        )
        .expect("valid");
        assert_eq!(s.axis(), DVec3::Z);
        assert_eq!(s.point(), DVec3::new(1.0, 2.0, 0.0));
        assert_eq!(s.pitch(), Some(0.1 / 0.3));
    }

    /// eq. 4.10 as the product of its four factors, against the closed form.
    #[test]
    fn to_transform_is_the_product_of_eq_4_10() {
        let s = Screw::new(
            DVec3::new(1.0, -1.0, 0.5),
            DVec3::new(0.3, 0.2, -1.0),
            2.2,
            -0.4,
        )
        .expect("valid");
        let shift = |v: DVec3| RigidTransform::from_translation(v).expect("finite");
        let rot = RigidTransform::from_parts_unchecked(
            DMat3::from_axis_angle(s.axis(), s.angle()),
            DVec3::ZERO,
        );
        let product =
            shift(s.axis() * s.displacement()) * shift(s.point()) * rot * shift(-s.point());
        let a = product.to_row_major();
        let b = s.to_transform().to_row_major();
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-14);
        }
    }

    #[test]
    fn revolute_joint_recovered() {
        let s = Screw::new(DVec3::X, DVec3::new(0.0, 1.0, 2.0), 1.0, 0.0).expect("valid");
        let ScrewMotion::Screw(found) = Screw::decompose(&s.to_transform()) else {
            panic!("expected a screw");
        };
        assert!((found.axis() - DVec3::X).length() < 1e-15);
        assert!((found.point() - DVec3::new(0.0, 1.0, 2.0)).length() < 1e-14);
        assert!((found.angle() - 1.0).abs() < 1e-15);
        assert!(found.displacement().abs() < 1e-15);
    }

    #[test]
    fn negative_angle_comes_back_with_flipped_axis() {
        let s = Screw::new(DVec3::Z, DVec3::new(1.0, 0.0, 0.0), -0.5, 0.2).expect("valid");
        let found = *Screw::decompose(&s.to_transform()).screw().expect("screw");
        assert!((found.axis() + DVec3::Z).length() < 1e-15);
        assert!((found.angle() - 0.5).abs() < 1e-15);
        assert!((found.displacement() + 0.2).abs() < 1e-15);
        assert!((found.point() - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-14);
    }

    /// Regression: s₀ − R s₀ used to be evaluated as a difference, which
    /// lost ε|s₀| in t and so put s₀ 1.6e-5 m off for θ = 1e-9 about an axis
    /// 700 m away (found by the round-trip property test).
    #[test]
    fn small_rotation_about_distant_axis_keeps_its_point() {
        let p = DVec3::new(-703.4005213459408, -172.00021098330762, 0.0);
        let s = Screw::new(DVec3::Z, p, 1e-9, 0.0).expect("valid");
        let found = *Screw::decompose(&s.to_transform()).screw().expect("screw");
        assert!((found.point() - p).length() < 1e-9, "{:?}", found.point());
    }

    #[test]
    fn half_turn_uses_midpoint_rule() {
        let s = Screw::new(DVec3::Y, DVec3::new(3.0, 0.0, -1.0), PI, 0.0).expect("valid");
        let found = *Screw::decompose(&s.to_transform()).screw().expect("screw");
        assert!((found.point() - DVec3::new(3.0, 0.0, -1.0)).length() < 1e-14);
        assert!(found.axis().cross(DVec3::Y).length() < 1e-15);
        assert_eq!(found.angle(), PI);
    }

    #[test]
    fn identity_and_translation_outcomes() {
        assert_eq!(
            Screw::decompose(&RigidTransform::IDENTITY),
            ScrewMotion::Identity
        );
        let t = RigidTransform::from_translation(DVec3::new(0.0, 3.0, 4.0)).expect("finite");
        let ScrewMotion::Translation(s) = Screw::decompose(&t) else {
            panic!("expected a translation");
        };
        assert!((s.axis() - DVec3::new(0.0, 0.6, 0.8)).length() < 1e-15);
        assert_eq!(s.point(), DVec3::ZERO);
        assert_eq!((s.angle(), s.displacement(), s.pitch()), (0.0, 5.0, None));
    }

    #[test]
    fn thresholds_decide_the_outcome() {
        let tiny = Screw::new(DVec3::Z, DVec3::new(1.0, 0.0, 0.0), 1e-9, 0.0)
            .expect("valid")
            .to_transform();
        assert!(matches!(Screw::decompose(&tiny), ScrewMotion::Screw(_)));
        let coarse = DecomposeConfig {
            min_angle: 1e-6,
            min_translation: 1e-6,
        };
        // |t| ≈ 1e-9 m: below both thresholds.
        assert_eq!(
            Screw::decompose_with(&tiny, &coarse),
            Ok(ScrewMotion::Identity)
        );
        let bad = DecomposeConfig {
            min_angle: f64::NAN,
            ..coarse
        };
        assert!(matches!(
            Screw::decompose_with(&tiny, &bad),
            Err(ScrewError::InvalidTolerance {
                what: "DecomposeConfig::min_angle",
                ..
            })
        ));
    }
}
