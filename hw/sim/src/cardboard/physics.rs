//! Quasi-static mechanics of the hinge test (thesis 6.4.4.2–6.4.4.3) and
//! the effort sensor's noise.
//!
//! # The test motion
//!
//! The test arm's finger moves on a circle of radius `lever` about the
//! *ideal hinge line* ([`IdealHinge`]), fixed on the table: at phase `φ`
//! its tip is at `c + lever·(cos φ·s + sin φ·z)`, `c` the line's centre,
//! `s` the unit vector across the line towards the lifted side and `z` up.
//! At `φ = 0` it is under the card, touching its underside.
//!
//! # What the card does (resolved every physics tick, no dynamics)
//!
//! Let `q₀` be the card point over the finger at `φ = 0`, `F_c` the face
//! holding it and `F_r` the *root* face, under the suction cup.
//!
//! - `q₀` off the card: the finger moves in free air, no force.
//! - `F_c = F_r`: no hinge separates finger and cup, so the card would have
//!   to bend. The finger is stopped by the card: the commanded lift
//!   `z = lever·sin φ` stretches the arm's series-elastic spring and the
//!   card in series, the force is `k_eff·z` with
//!   `1/k_eff = 1/k_card + 1/k_arm`, and the card deflects by `F/k_card`
//!   at the contact (recorded, not drawn: a few millimetres before the
//!   test is aborted).
//! - Otherwise the *true* hinge between `F_c` and its parent in the face
//!   tree rooted at `F_r` (the last hinge on the path from the cup to the
//!   finger) turns, carrying `F_c` and every face beyond it: the card rests
//!   on the finger, so the angle is that of the finger tip about the true
//!   hinge line, `θ = atan2(w·z, w·u)` with `w` the tip's offset from the
//!   line across it and `u` the in-plane direction into `F_c`. The contact
//!   slides along the face when the true hinge is not the ideal line. The
//!   finger pushes along the face normal with
//!   `F = (k_crease·θ + m·g·r_⊥·cos θ) / r_c` (crease spring plus the
//!   weight of the lifted faces, `r_⊥` their centroid's distance from the
//!   hinge, `r_c` the contact's): small and growing smoothly. If the
//!   contact slides off the lifted faces they drop flat.
//!
//! Only the tested hinge bends; every other hinge stays flat, and a hinge
//! springs back flat when the finger leaves it.

use glam::{DAffine3, DQuat, DVec2, DVec3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::geometry::CardGeometry;
use super::spec::BoxSpec;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// The ideal hinge location of the recorded test motion (thesis 6.4.4.2,
/// the red line of Fig. 6.6): a segment on the table about which the test
/// arm's finger turns. Known to the robot (it is where the motion was
/// recorded), so not ground truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IdealHinge {
    /// Centre of the segment on the table, world (x, y), metres.
    pub centre: [f64; 2],
    /// Direction of the segment as a yaw angle in the table plane, rad
    /// (0 = along world +x).
    pub yaw: f64,
    /// Half its length, metres.
    pub half_length: f64,
}

impl Default for IdealHinge {
    /// Along world +x through (0.75, −0.05) m, 0.20 m long: the card on
    /// its left (+y, the suction arm's side) is held, the card on its right
    /// is lifted towards the test arm; the front camera looks along it.
    fn default() -> Self {
        Self {
            centre: [0.75, -0.05],
            yaw: 0.0,
            half_length: 0.10,
        }
    }
}

impl IdealHinge {
    /// Unit direction of the line, world.
    pub fn direction(&self) -> DVec3 {
        DVec3::new(self.yaw.cos(), self.yaw.sin(), 0.0)
    }

    /// Unit vector across the line towards the lifted side (to the right of
    /// the direction, seen from above), world.
    pub fn lift_side(&self) -> DVec3 {
        DVec3::new(self.yaw.sin(), -self.yaw.cos(), 0.0)
    }

    /// The segment's ends on the table, world, metres.
    pub fn ends(&self, table_z: f64) -> (DVec3, DVec3) {
        let c = DVec3::new(self.centre[0], self.centre[1], table_z);
        let d = self.direction() * self.half_length;
        (c - d, c + d)
    }
}

/// What the finger is doing to the card (ground truth).
#[derive(Clone, Debug, PartialEq)]
pub enum Contact {
    /// Not touching the card (phase 0, off the card, card lifted, or the
    /// contact slid off the lifted faces).
    Free,
    /// Lifting faces about a true hinge.
    Hinge {
        /// The turning hinge (index into the spec's hinges).
        hinge: usize,
        /// Its angle, rad (positive: the lifted faces turn up).
        angle: f64,
        /// Faces that turn with it.
        faces: Vec<usize>,
        /// Distance from the hinge line to the contact, metres.
        lever: f64,
    },
    /// Pushing card that cannot bend there (no hinge between finger and cup).
    Blocked {
        /// Deflection of the card at the contact, metres.
        bend: f64,
    },
}

/// The finger's effect resolved for one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct TestResolution {
    /// What happens at the contact.
    pub contact: Contact,
    /// Force the finger exerts on the card, world, newtons (noise-free).
    pub force: DVec3,
}

/// Inputs of [`resolve`] that do not change during a run.
#[derive(Clone, Copy, Debug)]
pub struct TestRig<'a> {
    /// The box.
    pub spec: &'a BoxSpec,
    /// Its faces.
    pub geometry: &'a CardGeometry,
    /// The ideal hinge.
    pub ideal: &'a IdealHinge,
    /// Radius of the finger's circle, metres.
    pub lever: f64,
    /// Stiffness of the arm's series-elastic spring at the finger, N/m.
    pub arm_stiffness: f64,
}

/// Phases (rad) up to which the test finger rests under the card, touching
/// nothing: 0.5°, above the test joint's play.
pub const RESTING_PHASE: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// Resolves the hinge test quasi-statically (see the module docs).
///
/// `world_from_card` is the pose of the card lying flat on the table with
/// its plane at world height `card_z`; `root` the face under the cup;
/// `phase` the finger's phase, rad.
pub fn resolve(
    rig: &TestRig<'_>,
    world_from_card: &DAffine3,
    card_z: f64,
    root: usize,
    phase: f64,
) -> TestResolution {
    let free = TestResolution {
        contact: Contact::Free,
        force: DVec3::ZERO,
    };
    // Below this the finger rests under the card without pushing it (the
    // joint's play keeps a returned arm a hair above 0).
    if !(phase > RESTING_PHASE) {
        return free;
    }
    let c = DVec3::new(rig.ideal.centre[0], rig.ideal.centre[1], card_z);
    let s = rig.ideal.lift_side();
    let tip = c + rig.lever * (phase.cos() * s + phase.sin() * DVec3::Z);
    let card_from_world = world_from_card.inverse();
    let q0 = card_from_world
        .transform_point3(c + rig.lever * s)
        .truncate();
    let g = rig.geometry;
    let Some(fc) = g.face_at(q0) else {
        return free;
    };
    if fc == root {
        return blocked(rig, phase);
    }
    let Some(link) = g.tree(root)[fc] else {
        return free;
    };
    let h = &g.hinges[link.hinge];
    let faces = g.subtree(root, fc);
    let d_card = (h.b - h.a).normalize();
    let left = d_card.perp();
    let u_card = if h.faces[0] == fc { left } else { -left };
    let a_world = world_from_card.transform_point3(h.a.extend(0.0));
    let d_world = world_from_card.transform_vector3(d_card.extend(0.0));
    let u_world = world_from_card.transform_vector3(u_card.extend(0.0));
    // Where the finger first met the card, across the hinge: behind it
    // (under a part of a non-convex face that reaches round its hinge),
    // lifting would turn the face down into the table, so the card must
    // bend instead, as over the held face.
    if (c + rig.lever * s - a_world).dot(u_world) <= 0.0 {
        return blocked(rig, phase);
    }
    let w = tip - a_world;
    let along = w.dot(d_world);
    let w_perp = w - along * d_world;
    let angle = w_perp.z.atan2(w_perp.dot(u_world)).max(0.0);
    let r_c = w_perp.length();
    let contact_card = h.a + d_card * along + u_card * r_c;
    let on_lifted = g.face_at(contact_card).is_some_and(|f| faces.contains(&f));
    if !on_lifted || r_c < 1e-3 {
        return free;
    }
    let (mut area, mut moment) = (0.0, DVec2::ZERO);
    for &f in &faces {
        area += g.faces[f].area;
        moment += g.faces[f].centroid * g.faces[f].area;
    }
    let r_perp = (moment / area - h.a).dot(u_card);
    let mass = rig.spec.areal_mass * area;
    let torque = rig.spec.crease_stiffness * angle + mass * GRAVITY * r_perp * angle.cos();
    let magnitude = if angle > 0.0 {
        (torque / r_c).max(0.0)
    } else {
        0.0
    };
    let normal = angle.cos() * DVec3::Z - angle.sin() * u_world;
    TestResolution {
        contact: Contact::Hinge {
            hinge: link.hinge,
            angle,
            faces,
            lever: r_c,
        },
        force: normal * magnitude,
    }
}

/// The finger pushing card that cannot turn: the card's bending spring in
/// series with the arm's.
fn blocked(rig: &TestRig<'_>, phase: f64) -> TestResolution {
    let k_card = rig.spec.card_stiffness;
    let k_eff = 1.0 / (1.0 / k_card + 1.0 / rig.arm_stiffness);
    let force = k_eff * rig.lever * phase.sin();
    TestResolution {
        contact: Contact::Blocked {
            bend: force / k_card,
        },
        force: DVec3::Z * force,
    }
}

/// The card-frame motion of a face turned by `angle` about hinge `a → b`
/// with the face on side `u` of it (unit, in the card plane): points of
/// the face in the flat card frame go to where they are when folded.
pub fn fold_about(a: DVec2, b: DVec2, u: DVec2, angle: f64) -> DAffine3 {
    let d = (b - a).normalize_or_zero().extend(0.0);
    // Axis k with k × u = z, so that u turns up towards +z.
    let u3 = u.extend(0.0);
    let k = u3.cross(DVec3::Z);
    let k = if k.dot(d) >= 0.0 { d } else { -d };
    let a3 = a.extend(0.0);
    DAffine3::from_translation(a3)
        * DAffine3::from_quat(DQuat::from_axis_angle(k, angle))
        * DAffine3::from_translation(-a3)
}

/// Noise of the effort sensor (thesis 6.4.4.3: Baxter's effort is reported
/// at 100 Hz and "very noisy"; the thesis filters it with a 50-sample
/// moving average and decides with a 4 N threshold).
///
/// Each sample is `true + bias(φ) + drift + white`, per axis of the force.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EffortNoise {
    /// White noise per force axis, standard deviation, N (default 1.2: the
    /// force magnitude then scatters by about 2 N, so a single sample says
    /// little and the 50-sample average is needed).
    pub white_sigma: f64,
    /// Slow drift per axis (first-order Gauss–Markov), stationary standard
    /// deviation, N (default 0.3).
    pub drift_sigma: f64,
    /// Time constant of the drift, s (default 2).
    pub drift_tau: f64,
    /// Constant bias of the arm's gravity compensation, magnitude, N
    /// (default 0.8), in a seeded direction.
    pub bias: f64,
    /// Pose-dependent bias, magnitude at phase 90°, N (default 0.6): grows
    /// as `sin φ` along a seeded direction as the test arm moves, which is
    /// why the thesis compares with a recorded hinge-present profile.
    pub pose_bias: f64,
}

impl Default for EffortNoise {
    fn default() -> Self {
        Self {
            white_sigma: 1.2,
            drift_sigma: 0.3,
            drift_tau: 2.0,
            bias: 0.8,
            pose_bias: 0.6,
        }
    }
}

impl EffortNoise {
    /// No noise and no bias: samples are the true force.
    pub fn off() -> Self {
        Self {
            white_sigma: 0.0,
            drift_sigma: 0.0,
            drift_tau: 2.0,
            bias: 0.0,
            pose_bias: 0.0,
        }
    }
}

/// The state of the effort noise: biases drawn once, the drift evolving.
#[derive(Clone, Debug)]
pub struct EffortNoiseState {
    config: EffortNoise,
    bias: DVec3,
    pose_bias: DVec3,
    drift: DVec3,
}

impl EffortNoiseState {
    /// Draws the bias directions from `rng`.
    pub fn new(config: EffortNoise, rng: &mut impl Rng) -> Self {
        let b = random_unit(rng);
        let p = random_unit(rng);
        Self {
            bias: b * config.bias,
            pose_bias: p * config.pose_bias,
            drift: DVec3::ZERO,
            config,
        }
    }

    /// One sample `dt` seconds after the previous one: the true force plus
    /// noise, at test phase `phase` (rad).
    pub fn sample(&mut self, force: DVec3, phase: f64, dt: f64, rng: &mut impl Rng) -> DVec3 {
        let c = &self.config;
        let mut normal3 = |sigma: f64| -> DVec3 {
            if sigma > 0.0 {
                let mut n = || -> f64 { StandardNormal.sample(&mut *rng) };
                DVec3::new(n(), n(), n()) * sigma
            } else {
                DVec3::ZERO
            }
        };
        if c.drift_sigma > 0.0 && c.drift_tau > 0.0 {
            let a = (-dt / c.drift_tau).exp();
            self.drift = self.drift * a + normal3(c.drift_sigma * (1.0 - a * a).sqrt());
        }
        force + self.bias + self.pose_bias * phase.sin() + self.drift + normal3(c.white_sigma)
    }
}

/// A uniformly random unit vector.
fn random_unit(rng: &mut impl Rng) -> DVec3 {
    let mut n = || -> f64 { StandardNormal.sample(&mut *rng) };
    DVec3::new(n(), n(), n())
        .try_normalize()
        .unwrap_or(DVec3::Z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fold_lifts_the_side_of_u_whichever_way_the_hinge_runs() {
        for (a, b) in [(DVec2::ZERO, DVec2::X), (DVec2::X, DVec2::ZERO)] {
            let t = fold_about(a, b, DVec2::NEG_Y, 0.5);
            let p = t.transform_point3(DVec3::new(0.5, -1.0, 0.0));
            assert!((p.z - 0.5f64.sin()).abs() < 1e-12, "{p}");
            assert!((p.y + 0.5f64.cos()).abs() < 1e-12, "{p}");
            // Points on the hinge stay.
            let q = t.transform_point3(DVec3::new(0.3, 0.0, 0.0));
            assert!((q - DVec3::new(0.3, 0.0, 0.0)).length() < 1e-12);
        }
    }
}
