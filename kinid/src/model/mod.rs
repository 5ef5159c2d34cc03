//! # The zero-reference kinematic model (thesis 4.2.4.3)
//!
//! After every joint has been identified (4.2.4), the robot knows, in the
//! camera frame and at one reference configuration (the *zero reference*:
//! every encoder at its `zero` reading), each joint's axis and the pose of
//! its hand. That is the zero-reference model of Mooring, Roth and Driels
//! (*Fundamentals of Manipulator Calibration*, Wiley 1991, ch. 2), and its
//! forward kinematics is the product of exponentials (Brockett 1984):
//!
//! ```text
//! camera_from_hand(q) = exp(ξ₁Δ₁) · … · exp(ξₙΔₙ) · camera_from_hand_zero,   Δᵢ = qᵢ − zeroᵢ
//! ξᵢ = [ωᵢ, −ωᵢ × pᵢ]  (revolute: axis ωᵢ through pᵢ),   ξᵢ = [0, ωᵢ]  (prismatic)
//! ```
//!
//! with twists `[ω, v]` rotation first (see `amb_screw`). Camera-side joints
//! (a neck) fit the same formula because their axes are stored as the hand
//! motion they cause *as observed in the camera*, and the chain lists them
//! from the camera outwards.
//!
//! This module gives the model ([`KinematicModel`], [`ModelJoint`]),
//! forward kinematics ([`KinematicModel::forward`]), the spatial and
//! hand Jacobians, damped-least-squares inverse kinematics inside the joint
//! limits ([`KinematicModel::ik`]), conversion to Denavit–Hartenberg
//! parameters ([`KinematicModel::to_dh`]) and URDF / JSON export.
//!
//! ```
//! use amb_hw::{JointKind, JointLimits};
//! use amb_kinid::{ChainSide, IkConfig, KinematicModel, ModelJoint};
//! use glam::{DAffine3, DVec3};
//!
//! // A planar 2-link arm 1 m in front of the camera, turning about the
//! // camera's z axis: shoulder at (0, 0, 1), elbow 0.3 m to its right,
//! // hand another 0.3 m out.
//! let joint = |name: &str, point: DVec3| ModelJoint {
//!     name: name.into(),
//!     kind: JointKind::Revolute,
//!     axis: DVec3::Z,
//!     point,
//!     side: ChainSide::Hand,
//!     zero: 0.0,
//!     limits: JointLimits { lower: -2.5, upper: 2.5, max_speed: 1.0 },
//!     axis_std_rad: 0.0,
//!     point_std_m: 0.0,
//! };
//! let model = KinematicModel::new(
//!     vec![joint("shoulder", DVec3::new(0.0, 0.0, 1.0)), joint("elbow", DVec3::new(0.3, 0.0, 1.0))],
//!     DAffine3::from_translation(DVec3::new(0.6, 0.0, 1.0)),
//! )?;
//!
//! // Forward kinematics: shoulder +90° about z swings the hand from +x to +y.
//! let camera_from_hand = model.forward(&[std::f64::consts::FRAC_PI_2, 0.0])?;
//! assert!((camera_from_hand.translation - DVec3::new(0.0, 0.6, 1.0)).length() < 1e-12);
//!
//! // Inverse kinematics back to a pose the arm can reach.
//! let target = model.forward(&[0.4, -0.9])?;
//! let solution = model.ik(target, &[0.0, 0.0], &IkConfig::default())?;
//! assert!(solution.position_err_m < 1e-5 && solution.rotation_err_rad < 1e-4);
//! assert!((solution.q[0] - 0.4).abs() < 1e-3 && (solution.q[1] + 0.9).abs() < 1e-3);
//! # Ok::<(), amb_kinid::KinidError>(())
//! ```

use amb_hw::{JointKind, JointLimits};
use amb_screw::{RigidTransform, Twist};
use glam::{DAffine3, DMat3, DVec3};
use nalgebra::Matrix6xX;

use crate::KinidError;

pub mod dh;
pub mod ik;
pub mod urdf;

pub use dh::{DhRow, PARALLEL_AXIS_TOLERANCE, dh_forward};
pub use ik::{IkConfig, IkSolution, IkTask};
pub use urdf::{rotation_from_rpy, rpy_from_rotation};

/// Tolerance (dimensionless) on unit lengths accepted by
/// [`KinematicModel::new`]: an axis with `| |ω| − 1 | ≤ 1e-6`, and a hand
/// rotation whose RᵀR − I has no entry above 1e-6, are accepted and
/// re-normalised; anything further off is rejected as a mistake.
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// Deviations below this are left alone, so that a model that is already
/// normalised is stored bit for bit (and round-trips through JSON exactly).
const EXACT_TOLERANCE: f64 = 1e-12;

/// Largest coordinate magnitude (m, or rad/m for readings) accepted in a
/// model: far beyond any robot, and small enough that no product formed
/// here overflows.
const MAX_COORDINATE: f64 = 1e9;

const STAGE: &str = "kinematic model";

/// Which side of the chain a joint is on: `Camera` joints move the camera (e.g. a neck), `Hand` joints move the hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ChainSide {
    /// The joint moves the camera (a neck joint); the hand appears to move
    /// the opposite way.
    Camera,
    /// The joint moves the hand.
    Hand,
}

/// One identified joint of the zero-reference model (thesis 4.2.4.3).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelJoint {
    /// Joint name, as the robot's `amb_hw::JointInfo` spells it.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Unit axis direction in the camera frame at the zero reference. For a revolute joint a right-handed rotation about it by +Δ is the hand motion observed in the camera when the encoder increases by Δ; for a prismatic joint, the direction of the observed hand translation per +1 m.
    pub axis: DVec3,
    /// Point on the axis (closest to the camera origin), camera frame, metres. Zero for prismatic joints.
    pub point: DVec3,
    /// Which side of the chain the joint is on.
    pub side: ChainSide,
    /// Encoder reading at the zero reference (rad or m).
    pub zero: f64,
    /// Allowed encoder range (rad or m) and max speed.
    pub limits: JointLimits,
    /// 1-σ uncertainty of the axis direction (rad) and of the axis position perpendicular to it (m), from the fit.
    pub axis_std_rad: f64,
    /// 1-σ uncertainty of the axis position perpendicular to the axis (m),
    /// from the fit.
    pub point_std_m: f64,
}

impl ModelJoint {
    /// The joint's unit twist ξ = `[ω, v]` in the camera frame at the zero
    /// reference: `[ω, −ω × p]` for a revolute joint (ω unit, rad per rad;
    /// v in m per rad), `[0, ω]` for a prismatic one (m per m). Eq. 4.10
    /// written as a twist: `exp(ξ Δ)` is the joint's motion by Δ.
    pub fn twist(&self) -> Twist {
        match self.kind {
            JointKind::Revolute => Twist::new(self.axis, -self.axis.cross(self.point)),
            JointKind::Prismatic => Twist::new(DVec3::ZERO, self.axis),
        }
    }
}

/// The zero-reference kinematic model from the camera to the hand
/// (thesis 4.2.4.3; Mooring et al. 1991): joint axes in the camera frame at
/// the reference configuration and the hand pose there. See the
/// [module docs](self) for the forward-kinematics formula.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KinematicModel {
    /// Joints in chain order from the camera to the hand.
    pub joints: Vec<ModelJoint>,
    /// Pose of the hand frame (at the hand model's centroid) in the camera frame when every encoder reads its `zero`.
    pub camera_from_hand_zero: DAffine3,
}

impl KinematicModel {
    /// A checked model.
    ///
    /// Axes within [`UNIT_TOLERANCE`] of unit length are normalised; a
    /// revolute joint's `point` is moved along its axis to the point closest
    /// to the camera origin (the same line, so the same kinematics); a
    /// prismatic joint's `point` is set to zero (it has no position); the
    /// hand rotation, if within [`UNIT_TOLERANCE`] of orthonormal, is
    /// re-orthonormalised (Gram–Schmidt). Values already exact to 1e-12 are
    /// stored unchanged.
    ///
    /// # Errors
    /// - [`KinidError::InvalidInput`]: no joints, an empty or repeated name,
    ///   a non-finite or huge value, an axis that is not unit length, a
    ///   lower limit above the upper one, a negative speed or uncertainty,
    ///   a hand rotation that is not a rotation.
    /// - [`KinidError::LimitViolation`]: a `zero` outside its joint's limits.
    pub fn new(
        mut joints: Vec<ModelJoint>,
        camera_from_hand_zero: DAffine3,
    ) -> Result<Self, KinidError> {
        if joints.is_empty() {
            return Err(invalid("the model has no joints".into()));
        }
        for i in 0..joints.len() {
            let name = &joints[i].name;
            if name.is_empty() {
                return Err(invalid(format!("joint {i} has an empty name")));
            }
            if joints[..i].iter().any(|j| &j.name == name) {
                return Err(invalid(format!("joint name {name:?} is used twice")));
            }
            validate_joint(&mut joints[i])?;
        }
        let camera_from_hand_zero = checked_rigid(camera_from_hand_zero, "camera_from_hand_zero")?;
        Ok(Self {
            joints,
            camera_from_hand_zero,
        })
    }

    /// Number of joints n.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Whether the model has no joints (never true for a model built by
    /// [`new`](Self::new)).
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Index of the joint called `name`, if any.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The encoder readings of the zero reference (rad or m), in `joints`
    /// order: `forward(&zero_readings())` is `camera_from_hand_zero`.
    pub fn zero_readings(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.zero).collect()
    }

    /// The unit twist ξᵢ of joint `i` (see [`ModelJoint::twist`]).
    ///
    /// # Panics
    /// If `i >= self.len()` (like slice indexing).
    pub fn twist(&self, i: usize) -> Twist {
        self.joints[i].twist()
    }

    /// Forward kinematics, the product of exponentials (module docs; Mooring
    /// et al. 1991 eq. 2.58 in the zero-reference form):
    /// `camera_from_hand(q) = Πᵢ exp(ξᵢ (qᵢ − zeroᵢ)) · camera_from_hand_zero`.
    /// `q` holds encoder readings (rad or m) in `joints` order; they are not
    /// checked against the limits.
    ///
    /// # Errors
    /// [`KinidError::InvalidInput`] if `q` has the wrong length or a
    /// non-finite entry; [`KinidError::Screw`] if a reading is so large
    /// that the motion overflows.
    pub fn forward(&self, q: &[f64]) -> Result<DAffine3, KinidError> {
        let (motions, hand) = self.motions(q)?;
        Ok((motions[self.len()] * hand).to_affine())
    }

    /// The cumulative joint motions `Π_{j≤i} exp(ξⱼΔⱼ)` for i = 1..n, in the
    /// camera frame (element `i − 1` is the displacement, from the zero
    /// reference, of everything beyond joint i). The last one times
    /// `camera_from_hand_zero` is [`forward`](Self::forward).
    ///
    /// # Errors
    /// As [`forward`](Self::forward).
    pub fn forward_frames(&self, q: &[f64]) -> Result<Vec<DAffine3>, KinidError> {
        let (motions, _) = self.motions(q)?;
        Ok(motions[1..].iter().map(RigidTransform::to_affine).collect())
    }

    /// The joint axes at configuration `q`, in the camera frame: joint i's
    /// twist moved by the motions of the joints before it,
    /// `Ad(Π_{j<i} exp(ξⱼΔⱼ)) ξᵢ` (the columns of [`jacobian`](Self::jacobian)).
    ///
    /// # Errors
    /// As [`forward`](Self::forward).
    pub fn twists_at(&self, q: &[f64]) -> Result<Vec<Twist>, KinidError> {
        let (motions, _) = self.motions(q)?;
        Ok(self
            .joints
            .iter()
            .zip(&motions)
            .map(|(joint, before)| before.adjoint_apply(&joint.twist()))
            .collect())
    }

    /// The spatial (camera-frame) manipulator Jacobian at `q` (Murray, Li &
    /// Sastry 1994, eq. 3.54): column i is `Ad(Π_{j<i} exp(ξⱼΔⱼ)) ξᵢ`, rows
    /// `[ω; v]`, so that the hand's spatial velocity twist is `J q̇`
    /// (ω in rad/s, v in m/s: the velocity of the body point at the camera
    /// origin). Columns are per rad (revolute) or per m (prismatic).
    ///
    /// # Errors
    /// As [`forward`](Self::forward).
    pub fn jacobian(&self, q: &[f64]) -> Result<Matrix6xX<f64>, KinidError> {
        let twists = self.twists_at(q)?;
        let mut j = Matrix6xX::zeros(twists.len());
        for (i, xi) in twists.iter().enumerate() {
            for (r, value) in xi.to_array().into_iter().enumerate() {
                j[(r, i)] = value;
            }
        }
        Ok(j)
    }

    /// The geometric Jacobian of the hand origin at `q`: rows 0–2 the hand's
    /// angular velocity ω (rad/s, camera frame), rows 3–5 the linear velocity
    /// of the hand frame's origin p, `ṗ = v + ω × p` (m/s, camera frame),
    /// from the spatial Jacobian `[ω; v]` (Murray, Li & Sastry 1994,
    /// eq. 3.55 with the point at the hand origin).
    ///
    /// # Errors
    /// As [`forward`](Self::forward).
    pub fn hand_jacobian(&self, q: &[f64]) -> Result<Matrix6xX<f64>, KinidError> {
        let (motions, hand) = self.motions(q)?;
        let p = (motions[self.len()] * hand).translation();
        let mut j = Matrix6xX::zeros(self.len());
        for (i, (joint, before)) in self.joints.iter().zip(&motions).enumerate() {
            let xi = before.adjoint_apply(&joint.twist());
            let linear = xi.v + xi.omega.cross(p);
            for r in 0..3 {
                j[(r, i)] = xi.omega[r];
                j[(r + 3, i)] = linear[r];
            }
        }
        Ok(j)
    }

    /// The model as pretty-printed JSON (SI units: m, rad).
    ///
    /// # Errors
    /// [`KinidError::Serde`] (not expected for a valid model).
    pub fn to_json(&self) -> Result<String, KinidError> {
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// A model from the JSON of [`to_json`](Self::to_json), checked as by
    /// [`new`](Self::new).
    ///
    /// # Errors
    /// [`KinidError::Serde`] for malformed JSON, and the errors of
    /// [`new`](Self::new).
    pub fn from_json(json: &str) -> Result<Self, KinidError> {
        let raw: Self = serde_json::from_str(json)?;
        Self::new(raw.joints, raw.camera_from_hand_zero)
    }

    /// Checks q and returns the prefix products `Π_{j<i} exp(ξⱼΔⱼ)` for
    /// i = 0..=n and the checked hand transform at the zero reference.
    fn motions(&self, q: &[f64]) -> Result<(Vec<RigidTransform>, RigidTransform), KinidError> {
        self.check_readings(q)?;
        let hand =
            RigidTransform::from_affine_with_tolerance(self.camera_from_hand_zero, UNIT_TOLERANCE)?;
        let mut motions = Vec::with_capacity(self.len() + 1);
        let mut acc = RigidTransform::IDENTITY;
        motions.push(acc);
        for (joint, &qi) in self.joints.iter().zip(q) {
            acc = acc * joint.twist().scaled(qi - joint.zero).exp()?;
            motions.push(acc);
        }
        Ok((motions, hand))
    }

    /// `q` has one finite reading per joint.
    pub(crate) fn check_readings(&self, q: &[f64]) -> Result<(), KinidError> {
        if q.len() != self.len() {
            return Err(invalid(format!(
                "expected {} joint readings, got {}",
                self.len(),
                q.len()
            )));
        }
        if let Some((joint, value)) = self.joints.iter().zip(q).find(|(_, v)| !v.is_finite()) {
            return Err(invalid(format!(
                "reading of joint {:?} is {value}",
                joint.name
            )));
        }
        Ok(())
    }
}

fn invalid(reason: String) -> KinidError {
    KinidError::InvalidInput {
        stage: STAGE,
        reason,
    }
}

fn finite_vec(v: DVec3) -> bool {
    v.is_finite() && v.abs().max_element() <= MAX_COORDINATE
}

fn finite_scalar(x: f64) -> bool {
    x.is_finite() && x.abs() <= MAX_COORDINATE
}

/// Checks one joint and normalises its axis and point (see
/// [`KinematicModel::new`]).
fn validate_joint(joint: &mut ModelJoint) -> Result<(), KinidError> {
    let name = joint.name.clone();
    let bad = |what: String| invalid(format!("joint {name:?}: {what}"));
    if !finite_vec(joint.axis) {
        return Err(bad(format!("axis {} is not finite", joint.axis)));
    }
    let length = joint.axis.length();
    if !((length - 1.0).abs() <= UNIT_TOLERANCE) {
        return Err(bad(format!(
            "axis {} has length {length}, not 1",
            joint.axis
        )));
    }
    if (length - 1.0).abs() > EXACT_TOLERANCE {
        joint.axis /= length;
    }
    if !finite_vec(joint.point) {
        return Err(bad(format!("point {} is not finite", joint.point)));
    }
    match joint.kind {
        JointKind::Revolute => {
            let along = joint.point.dot(joint.axis);
            if along.abs() > EXACT_TOLERANCE {
                joint.point -= joint.axis * along;
            }
        }
        JointKind::Prismatic => joint.point = DVec3::ZERO,
    }
    let JointLimits {
        lower,
        upper,
        max_speed,
    } = joint.limits;
    if !(finite_scalar(lower) && finite_scalar(upper) && lower <= upper) {
        return Err(bad(format!(
            "limits [{lower}, {upper}] are not a finite range"
        )));
    }
    if !(max_speed.is_finite() && max_speed >= 0.0) {
        return Err(bad(format!("max_speed {max_speed} is not finite and ≥ 0")));
    }
    if !joint.zero.is_finite() || !joint.limits.contains(joint.zero) {
        return Err(KinidError::LimitViolation {
            joint: name,
            position: joint.zero,
            lower,
            upper,
        });
    }
    for (what, value) in [
        ("axis_std_rad", joint.axis_std_rad),
        ("point_std_m", joint.point_std_m),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(bad(format!("{what} = {value} is not finite and ≥ 0")));
        }
    }
    Ok(())
}

/// Checks that `transform` is rigid within [`UNIT_TOLERANCE`] and finite,
/// re-orthonormalising its rotation if it is off by more than 1e-12.
fn checked_rigid(transform: DAffine3, what: &str) -> Result<DAffine3, KinidError> {
    if !(finite_vec(transform.translation) && transform.matrix3.is_finite()) {
        return Err(invalid(format!("{what} is not finite")));
    }
    RigidTransform::from_affine_with_tolerance(transform, UNIT_TOLERANCE)
        .map_err(|e| invalid(format!("{what} is not a rigid transform: {e}")))?;
    let r = transform.matrix3;
    let deviation = (r.transpose() * r - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0.0_f64, |m, x| m.max(x.abs()));
    if deviation <= EXACT_TOLERANCE {
        return Ok(transform);
    }
    let x = r.x_axis.normalize();
    let y = (r.y_axis - x * x.dot(r.y_axis)).normalize();
    Ok(DAffine3::from_mat3_translation(
        DMat3::from_cols(x, y, x.cross(y)),
        transform.translation,
    ))
}

/// Checks a target transform for IK (finite, rigid within
/// [`UNIT_TOLERANCE`]) and returns it as a [`RigidTransform`].
pub(crate) fn checked_target(target: DAffine3) -> Result<RigidTransform, KinidError> {
    let rigid = checked_rigid(target, "IK target").map_err(|e| match e {
        KinidError::InvalidInput { reason, .. } => KinidError::InvalidInput {
            stage: "inverse kinematics",
            reason,
        },
        other => other,
    })?;
    Ok(RigidTransform::from_affine_with_tolerance(
        rigid,
        UNIT_TOLERANCE,
    )?)
}

#[cfg(test)]
pub(crate) mod test_support;

#[cfg(test)]
mod tests;
