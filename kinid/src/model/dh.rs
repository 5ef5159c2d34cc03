//! Denavit–Hartenberg parameters of the zero-reference model (Mooring,
//! Roth & Driels 1991, ch. 2, with Hayati's modification for parallel
//! axes: S. Hayati, "Robot arm geometric link parameter estimation",
//! IEEE CDC 1983, doi:10.1109/CDC.1983.269637).
//!
//! ## Frames and the row transform
//!
//! Frame 0 is the camera frame, and "axis 0" its optical axis (z through the
//! origin). Frame i (i = 1..n) is fixed to the link after joint i and, at the
//! zero reference, has its z on joint i's axis (pointing along ωᵢ), its x
//! along the common normal from axis i−1 to axis i, and its origin where
//! that normal meets axis i. Row i maps frame i−1 to frame i and then moves
//! by joint i:
//!
//! ```text
//! standard:  A_i(q) = Rot_z(θᵢ) · Trans_z(dᵢ) · Trans_x(aᵢ) · Rot_x(αᵢ) · J_i(qᵢ − zeroᵢ)
//! modified:  A_i(q) = Rot_z(θᵢ) · Trans_x(aᵢ) · Rot_x(αᵢ) · Rot_y(βᵢ)  · J_i(qᵢ − zeroᵢ)
//! J_i(Δ) = Rot_z(Δ) (revolute) or Trans_z(Δ) (prismatic)
//! camera_from_hand(q) = A_1(q) · … · A_n(q) · tool
//! ```
//!
//! θᵢ and dᵢ rotate about and slide along z_{i−1} (axis i−1) to the foot of
//! the common normal, aᵢ ≥ 0 is the normal's length and αᵢ the angle from
//! axis i−1 to axis i about it. When axes i−1 and i are (nearly) parallel
//! (`|ω_{i−1} × ωᵢ| <` [`PARALLEL_AXIS_TOLERANCE`]) the common normal is
//! not unique and d is ill-conditioned; Hayati's form then puts frame i's
//! origin where axis i crosses the plane through frame i−1's origin
//! normal to z_{i−1}, and replaces d by a rotation β about the new y.
//! A prismatic joint has no axis position; its line is taken through frame
//! i−1's origin (so d = a = 0 there).
//!
//! The joint variable is the encoder reading q, as in the rest of the
//! model; the joint's motion by `q − zero` follows the constant part, about
//! or along frame i's z.

use amb_hw::JointKind;
use glam::{DAffine3, DVec3};

use super::KinematicModel;
use crate::KinidError;

/// Consecutive axes with `|ω_{i−1} × ωᵢ|` below this (the sine of the angle
/// between them, dimensionless; 0.05 ≈ 2.9°) use Hayati's modified row.
/// Both forms are exact for any such angle; the switch only keeps d and a
/// of moderate size (d ~ offset / sin of the angle).
pub const PARALLEL_AXIS_TOLERANCE: f64 = 0.05;

/// Lengths (m) below this count as zero when choosing the direction of x.
const LENGTH_EPS: f64 = 1e-12;

/// One row of the Denavit–Hartenberg table of [`KinematicModel::to_dh`]
/// (see the [module docs](crate::model::dh) for the row transform).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DhRow {
    /// The joint this row ends with.
    pub joint: String,
    /// Revolute (`J = Rot_z`) or prismatic (`J = Trans_z`).
    pub kind: JointKind,
    /// dᵢ: translation along z_{i−1} (m); 0 in a modified row.
    pub d: f64,
    /// θᵢ: rotation about z_{i−1} from x_{i−1} to xᵢ at the zero
    /// reference (rad), in (−π, π].
    pub theta_offset: f64,
    /// aᵢ: length of the common normal (m), ≥ 0.
    pub a: f64,
    /// αᵢ: rotation about xᵢ from axis i−1 to axis i (rad), in (−π, π].
    pub alpha: f64,
    /// βᵢ: Hayati's rotation about yᵢ (rad), in [−π/2, π/2]; `Some` exactly
    /// for modified rows.
    pub beta: Option<f64>,
    /// Whether this row uses Hayati's form (axes i−1 and i parallel within
    /// [`PARALLEL_AXIS_TOLERANCE`]).
    pub modified: bool,
    /// The joint's encoder reading at the zero reference (rad or m): the
    /// joint moves by `q − zero`.
    pub zero: f64,
}

impl DhRow {
    /// The constant part of the row, frame i−1 → frame i at the zero
    /// reference ([module docs](crate::model::dh)).
    pub fn fixed_transform(&self) -> DAffine3 {
        let start = DAffine3::from_rotation_z(self.theta_offset)
            * DAffine3::from_translation(DVec3::new(
                0.0,
                0.0,
                if self.modified { 0.0 } else { self.d },
            ))
            * DAffine3::from_translation(DVec3::new(self.a, 0.0, 0.0))
            * DAffine3::from_rotation_x(self.alpha);
        match self.beta {
            Some(beta) => start * DAffine3::from_rotation_y(beta),
            None => start,
        }
    }

    /// The whole row `A_i(q)` for encoder reading `q` (rad or m).
    pub fn transform(&self, q: f64) -> DAffine3 {
        let delta = q - self.zero;
        let joint = match self.kind {
            JointKind::Revolute => DAffine3::from_rotation_z(delta),
            JointKind::Prismatic => DAffine3::from_translation(DVec3::new(0.0, 0.0, delta)),
        };
        self.fixed_transform() * joint
    }
}

/// Forward kinematics from a DH table: `A_1(q₁) · … · A_n(qₙ) · tool`
/// ([module docs](crate::model::dh)), the `camera_from_hand` pose for encoder readings `q`
/// (rad or m) in row order.
///
/// # Errors
/// [`KinidError::InvalidInput`] if `q` has the wrong length or a non-finite
/// entry.
pub fn dh_forward(rows: &[DhRow], tool: DAffine3, q: &[f64]) -> Result<DAffine3, KinidError> {
    if q.len() != rows.len() || q.iter().any(|x| !x.is_finite()) {
        return Err(KinidError::InvalidInput {
            stage: "DH forward kinematics",
            reason: format!(
                "{} rows need {} finite readings, got {q:?}",
                rows.len(),
                rows.len()
            ),
        });
    }
    Ok(rows
        .iter()
        .zip(q)
        .fold(DAffine3::IDENTITY, |acc, (row, &qi)| {
            acc * row.transform(qi)
        })
        * tool)
}

/// Signed angle (rad) from unit vector `from` to unit vector `to`, both
/// normal to unit `about`, right-handed about it.
fn angle_about(from: DVec3, to: DVec3, about: DVec3) -> f64 {
    from.cross(to).dot(about).atan2(from.dot(to))
}

impl KinematicModel {
    /// The Denavit–Hartenberg table of the model, one row per joint
    /// (Mooring et al. 1991's conversion of the zero-reference model; see
    /// the [`dh` module docs](crate::model::dh) for the frames and the row
    /// transform). The fixed transform from the last frame to the hand is
    /// [`dh_tool`](Self::dh_tool).
    ///
    /// # Errors
    /// [`KinidError::InvalidInput`] if the model's fields were changed into
    /// something [`new`](Self::new) would reject (non-finite axes).
    pub fn to_dh(&self) -> Result<Vec<DhRow>, KinidError> {
        Ok(self.dh_table()?.0)
    }

    /// The fixed transform `frame_n_from_hand` that ends the DH chain of
    /// [`to_dh`](Self::to_dh): `dh_forward(&rows, tool, q) = forward(q)`.
    ///
    /// # Errors
    /// As [`to_dh`](Self::to_dh).
    pub fn dh_tool(&self) -> Result<DAffine3, KinidError> {
        Ok(self.dh_table()?.1)
    }

    /// The DH table as CSV: a header naming each column with its unit (SI:
    /// metres and radians), then one row per joint. `beta_rad` is empty for
    /// standard rows; `zero` is in rad (revolute) or m (prismatic). The
    /// final fixed transform ([`dh_tool`](Self::dh_tool)) is not a row.
    ///
    /// # Errors
    /// As [`to_dh`](Self::to_dh).
    pub fn to_dh_csv(&self) -> Result<String, KinidError> {
        let mut out = String::from(
            "joint,kind,theta_offset_rad,d_m,a_m,alpha_rad,beta_rad,modified,zero_rad_or_m\n",
        );
        for row in self.to_dh()? {
            let kind = match row.kind {
                JointKind::Revolute => "revolute",
                JointKind::Prismatic => "prismatic",
            };
            let beta = row.beta.map(|b| b.to_string()).unwrap_or_default();
            out.push_str(&format!(
                "{},{kind},{},{},{},{},{beta},{},{}\n",
                csv_field(&row.joint),
                row.theta_offset,
                row.d,
                row.a,
                row.alpha,
                row.modified,
                row.zero
            ));
        }
        Ok(out)
    }

    /// Rows and `frame_n_from_hand`.
    fn dh_table(&self) -> Result<(Vec<DhRow>, DAffine3), KinidError> {
        let mut frame = DAffine3::IDENTITY; // camera_from_frame_{i−1}
        let mut rows = Vec::with_capacity(self.len());
        for joint in &self.joints {
            let (w, p) = (joint.axis, joint.point);
            if !(w.is_finite()
                && p.is_finite()
                && (w.length() - 1.0).abs() <= super::UNIT_TOLERANCE)
            {
                return Err(KinidError::InvalidInput {
                    stage: "DH conversion",
                    reason: format!("joint {:?} has axis {w} through {p}", joint.name),
                });
            }
            let w = w.normalize();
            let (x_prev, u, origin) = (
                frame.matrix3.x_axis,
                frame.matrix3.z_axis,
                frame.translation,
            );
            let p = match joint.kind {
                JointKind::Revolute => p,
                JointKind::Prismatic => origin,
            };
            let sin = u.cross(w).length();
            let mut row = DhRow {
                joint: joint.name.clone(),
                kind: joint.kind,
                d: 0.0,
                theta_offset: 0.0,
                a: 0.0,
                alpha: 0.0,
                beta: None,
                modified: false,
                zero: joint.zero,
            };
            if sin < PARALLEL_AXIS_TOLERANCE {
                // Hayati: axis i meets the plane through `origin` normal to u.
                let t = (origin - p).dot(u) / w.dot(u);
                let r = p + w * t - origin;
                let r = r - u * r.dot(u); // exactly in the plane
                let a = r.length();
                let x = if a > LENGTH_EPS { r / a } else { x_prev };
                let y = u.cross(x);
                let local = DVec3::new(w.dot(x), w.dot(y), w.dot(u));
                row.theta_offset = angle_about(x_prev, x, u);
                row.a = a;
                row.alpha = (-local.y).atan2(local.z);
                row.beta = Some(local.x.atan2(local.y.hypot(local.z)));
                row.modified = true;
            } else {
                let n = u.cross(w) / sin;
                // Closest points origin + s u and p + t w of the two lines.
                let r0 = origin - p;
                let (b, du, dw) = (u.dot(w), u.dot(r0), w.dot(r0));
                let denom = sin * sin;
                let s = (b * dw - du) / denom;
                let t = (dw - b * du) / denom;
                let foot_prev = origin + u * s;
                let foot = p + w * t;
                let signed = (foot - foot_prev).dot(n);
                let x = if signed.abs() > LENGTH_EPS && signed < 0.0 {
                    -n
                } else {
                    n
                };
                row.theta_offset = angle_about(x_prev, x, u);
                row.d = s;
                row.a = (foot - foot_prev).dot(x).max(0.0);
                row.alpha = angle_about(u, w, x);
            }
            frame *= row.fixed_transform();
            rows.push(row);
        }
        let tool = frame.inverse() * self.camera_from_hand_zero;
        Ok((rows, tool))
    }
}

/// A CSV field, quoted if it contains a comma, quote or line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
