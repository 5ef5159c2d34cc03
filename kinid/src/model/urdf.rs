//! URDF export of the zero-reference model, and URDF's roll-pitch-yaw.
//!
//! ## Link frames
//!
//! The root link `camera` is the camera optical frame (x right, y down,
//! z forward). Link i (after joint i) has, at the zero reference, the
//! camera's orientation and its origin at pᵢ, joint i's axis point. Then
//! `camera_from_link_i(q) = Π_{j≤i} exp(ξⱼΔⱼ) · Trans(pᵢ)`, and the
//! transform from link i−1 to link i is, with `exp(ξΔ) = Trans(p) Rot(ω, Δ)
//! Trans(−p)` and `Δ = q − zero`,
//!
//! ```text
//! revolute:  Trans(pᵢ − pᵢ₋₁) · Rot(ωᵢ, −zeroᵢ) · Rot(ωᵢ, qᵢ)
//! prismatic: Trans(pᵢ − pᵢ₋₁ − ωᵢ zeroᵢ)        · Trans(ωᵢ qᵢ)
//! ```
//!
//! which is URDF's `origin · motion(axis, q)` with `origin` the first
//! factor(s) and `axis = ωᵢ` (Rot(ωᵢ, ·) leaves ωᵢ fixed, so the axis reads
//! the same in the joint frame), and p₀ = 0. The joint variable is therefore
//! the encoder reading q itself, and the URDF limits are the encoder
//! limits. A fixed joint `Trans(−pₙ) · camera_from_hand_zero` ends the
//! chain at link `hand`.

use amb_hw::JointKind;
use glam::{DAffine3, DMat3, DVec3};
use std::fmt::Write as _;

use super::KinematicModel;

/// URDF's roll-pitch-yaw of a rotation: `(r, p, y)` (rad) with
/// `R = Rz(y) · Ry(p) · Rx(r)` (fixed axes x, then y, then z), p ∈ [−π/2, π/2].
/// At gimbal lock (cos p = 0, where only r ∓ y is determined) y is set to 0.
/// Accurate to ~1e-15 in the reconstructed matrix for every rotation:
/// r is computed from `Ry(p)ᵀ Rz(y)ᵀ R` once p and y are known.
pub fn rpy_from_rotation(r: DMat3) -> DVec3 {
    // Row-major reading: r_ij = r.col(j)[i].
    let (r00, r10, r20) = (r.x_axis.x, r.x_axis.y, r.x_axis.z);
    let cos_pitch = r00.hypot(r10);
    let pitch = (-r20).atan2(cos_pitch);
    // Near gimbal lock yaw is inaccurate (error ~1e-16 / cos p), but roll is
    // then fitted to it, and the product stays accurate to ~1e-16.
    let yaw = if cos_pitch > 0.0 { r10.atan2(r00) } else { 0.0 };
    // Rx(roll) = Ry(p)ᵀ Rz(y)ᵀ R.
    let rest =
        DMat3::from_rotation_y(pitch).transpose() * DMat3::from_rotation_z(yaw).transpose() * r;
    // Rx(r) = [[1,0,0],[0,c,−s],[0,s,c]]: s = rest_21, c = rest_22.
    let roll = rest.y_axis.z.atan2(rest.z_axis.z);
    DVec3::new(roll, pitch, yaw)
}

/// The rotation of URDF roll-pitch-yaw `(r, p, y)` (rad):
/// `Rz(y) · Ry(p) · Rx(r)`.
pub fn rotation_from_rpy(rpy: DVec3) -> DMat3 {
    DMat3::from_rotation_z(rpy.z) * DMat3::from_rotation_y(rpy.y) * DMat3::from_rotation_x(rpy.x)
}

/// Escapes the five XML special characters of an attribute value.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// `"x y z"`, each number written exactly (shortest round-trip form).
fn triple(v: DVec3) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

/// `<origin xyz=… rpy=…/>` of a rigid transform.
fn origin_tag(t: DAffine3) -> String {
    format!(
        "<origin xyz=\"{}\" rpy=\"{}\"/>",
        triple(t.translation),
        triple(rpy_from_rotation(t.matrix3))
    )
}

impl KinematicModel {
    /// The model as a URDF robot named `robot_name` (see the
    /// [`urdf` module docs](crate::model::urdf) for the frames): root link `camera` (the camera
    /// optical frame), one link `<joint>_link` and one revolute or
    /// prismatic joint per model joint with the model's joint name, whose
    /// variable is the encoder reading q (rad or m) and whose limits are the
    /// encoder limits (`effort` 0: unknown), and a fixed joint to link
    /// `hand` at the hand frame. SI units, angles in radians. All numbers
    /// are written in shortest round-trip form, so the URDF reproduces
    /// [`forward`](Self::forward) to rounding.
    pub fn to_urdf(&self, robot_name: &str) -> String {
        let link = |i: usize| -> String {
            if i == 0 {
                "camera".to_string()
            } else {
                xml_escape(&format!("{}_link", self.joints[i - 1].name))
            }
        };
        let mut fixed_name = "hand_fixed".to_string();
        while self.joints.iter().any(|j| j.name == fixed_name) {
            fixed_name.push('_');
        }
        let mut out = String::new();
        // Writing to a String cannot fail.
        let _ = writeln!(out, "<?xml version=\"1.0\"?>");
        let _ = writeln!(
            out,
            "<!-- Zero-reference kinematic model (amb-kinid, thesis 4.2.4.3). Root link \
             `camera` is the camera optical frame (x right, y down, z forward). Joint \
             variables are encoder readings; SI units (m, rad). -->"
        );
        let _ = writeln!(out, "<robot name=\"{}\">", xml_escape(robot_name));
        for i in 0..=self.len() {
            let _ = writeln!(out, "  <link name=\"{}\"/>", link(i));
        }
        let _ = writeln!(out, "  <link name=\"hand\"/>");
        let mut previous_point = DVec3::ZERO;
        for (i, joint) in self.joints.iter().enumerate() {
            let (kind, origin) = match joint.kind {
                JointKind::Revolute => (
                    "revolute",
                    DAffine3::from_translation(joint.point - previous_point)
                        * DAffine3::from_axis_angle(joint.axis, -joint.zero),
                ),
                JointKind::Prismatic => (
                    "prismatic",
                    DAffine3::from_translation(
                        joint.point - previous_point - joint.axis * joint.zero,
                    ),
                ),
            };
            previous_point = joint.point;
            let _ = writeln!(
                out,
                "  <joint name=\"{}\" type=\"{kind}\">",
                xml_escape(&joint.name)
            );
            let _ = writeln!(out, "    <parent link=\"{}\"/>", link(i));
            let _ = writeln!(out, "    <child link=\"{}\"/>", link(i + 1));
            let _ = writeln!(out, "    {}", origin_tag(origin));
            let _ = writeln!(out, "    <axis xyz=\"{}\"/>", triple(joint.axis));
            let _ = writeln!(
                out,
                "    <limit lower=\"{}\" upper=\"{}\" effort=\"0\" velocity=\"{}\"/>",
                joint.limits.lower, joint.limits.upper, joint.limits.max_speed
            );
            let _ = writeln!(out, "  </joint>");
        }
        let last_from_hand =
            DAffine3::from_translation(-previous_point) * self.camera_from_hand_zero;
        let _ = writeln!(
            out,
            "  <joint name=\"{}\" type=\"fixed\">",
            xml_escape(&fixed_name)
        );
        let _ = writeln!(out, "    <parent link=\"{}\"/>", link(self.len()));
        let _ = writeln!(out, "    <child link=\"hand\"/>");
        let _ = writeln!(out, "    {}", origin_tag(last_from_hand));
        let _ = writeln!(out, "  </joint>");
        let _ = writeln!(out, "</robot>");
        out
    }
}
