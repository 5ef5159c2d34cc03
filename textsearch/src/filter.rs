//! Object filtering (thesis 7.3.1.1): of the depth camera's cloud keep only
//! the held object, by dropping the background and the robot's own arm and
//! hand.
//!
//! 1. Points deeper than [`FilterConfig::max_depth_m`] (λ_depth) go.
//! 2. The arm is a chain of capsules (the thesis's "simple cylinder
//!    model"): [`arm_capsules`] puts one between each pair of consecutive
//!    *joint centres*, the points where consecutive revolute axes of the
//!    kinematic model come closest (for an anthropomorphic arm the
//!    shoulder, elbow and wrist), posed by forward kinematics at the
//!    current encoder readings. Points within λ_model of a capsule
//!    (`parry3d` distance queries) go.
//! 3. The hand is its surfel model from Chapter 4 posed by forward
//!    kinematics: points within [`FilterConfig::model_margin_m`] (λ_model)
//!    of a hand surfel go, found through a hash grid of the posed surfels.
//!
//! 4. Beyond the thesis: points farther than
//!    [`FilterConfig::max_hand_distance_m`] from the hand go, and of the
//!    rest only the clusters (voxels of [`CLUSTER_CELL_M`], 26-connected)
//!    that come within [`FilterConfig::touch_distance_m`] of the hand
//!    model stay. The held object is in the hand; a table or a person
//!    within λ_depth is not.
//!
//! The thesis used λ_model = 0.1 cm with its hand model. Here the default
//! is 1 cm: the Kinect's depth noise at arm's length (σ ≈ 0.7 mm) and the
//! identified model's hand-pose error (1–2 mm) would leave a fringe of hand
//! points at 1 mm, and the fingers close on the object, away from where
//! the open-hand model put them.

use std::collections::HashMap;

use amb_kinid::{ChainSide, KinematicModel};
use amb_surfel::OrganisedCloud;
use glam::{DAffine3, DVec3, Vec3};
use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::Capsule;

use crate::TextError;

/// Parameters of object filtering.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterConfig {
    /// λ_depth: points farther along the optical axis go, metres.
    pub max_depth_m: f32,
    /// λ_model: points this close to the arm or hand model go, metres.
    pub model_margin_m: f32,
    /// Radius of the arm's capsules, metres.
    pub arm_radius_m: f32,
    /// Points farther than this from the hand frame's origin go, metres.
    pub max_hand_distance_m: f32,
    /// Of what is left, only clusters that come within this distance of
    /// the hand model are the held object, metres (0: keep every cluster).
    pub touch_distance_m: f32,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            max_depth_m: 0.8,
            model_margin_m: 0.01,
            arm_radius_m: 0.05,
            max_hand_distance_m: 0.3,
            touch_distance_m: 0.04,
        }
    }
}

/// A capsule of the arm model, camera frame, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmCapsule {
    /// One end.
    pub a: Vec3,
    /// The other end.
    pub b: Vec3,
    /// Radius.
    pub radius: f32,
}

/// The arm's capsules at encoder readings `q`: between consecutive joint
/// centres of the model's hand-side revolute joints (the midpoints of the
/// shortest segments between consecutive axes; centres within 2 cm of each
/// other are one), and from the last centre to the hand. For an arm whose
/// consecutive axes meet (shoulder, elbow and wrist of an anthropomorphic
/// arm, as on BERT) these are the joints; two parallel consecutive axes
/// have no such point, and the midpoint of their points nearest the camera
/// stands in, which may lie off the arm: such a robot should describe its
/// arm with its own capsules ([`ObjectFilter::with_capsules`]).
///
/// # Errors
/// [`TextError::InvalidInput`] if `q` does not fit the model.
pub fn arm_capsules(
    model: &KinematicModel,
    q: &[f64],
    radius: f32,
) -> Result<Vec<ArmCapsule>, TextError> {
    let twists = model
        .twists_at(q)
        .map_err(|e| TextError::InvalidInput(format!("arm pose: {e}")))?;
    let hand = model
        .forward(q)
        .map_err(|e| TextError::InvalidInput(format!("arm pose: {e}")))?;
    // Axes (point, direction) of the hand-side revolute joints, in order.
    let axes: Vec<(DVec3, DVec3)> = model
        .joints
        .iter()
        .zip(&twists)
        .filter(|(j, _)| j.side == ChainSide::Hand && j.kind == amb_hw::JointKind::Revolute)
        .filter_map(|(_, t)| {
            let w = t.omega;
            let n = w.length();
            (n > 1e-9).then(|| {
                let w = w / n;
                // v = −ω × p, so the point on the axis closest to the origin is ω × v.
                (w.cross(t.v / n), w)
            })
        })
        .collect();
    let mut centres: Vec<DVec3> = Vec::new();
    for pair in axes.windows(2) {
        let ((p1, d1), (p2, d2)) = (pair[0], pair[1]);
        let c = closest_midpoint(p1, d1, p2, d2);
        if centres.last().is_none_or(|l| (*l - c).length() > 0.02) {
            centres.push(c);
        }
    }
    centres.push(hand.translation);
    Ok(centres
        .windows(2)
        .map(|w| ArmCapsule {
            a: w[0].as_vec3(),
            b: w[1].as_vec3(),
            radius,
        })
        .collect())
}

/// Whether any of `capsules` cuts a line of sight from `eye` to one of
/// `targets` (all in one frame, metres), short of the last centimetre
/// before the target (so a target on a surface the arm touches is not
/// hidden by it). Used to reject views in which the arm hides the text.
pub fn sight_blocked(capsules: &[ArmCapsule], eye: Vec3, targets: &[Vec3]) -> bool {
    let shapes: Vec<Capsule> = capsules
        .iter()
        .map(|c| Capsule::new(c.a, c.b, c.radius))
        .collect();
    targets.iter().any(|x| {
        let d = *x - eye;
        let len = d.length();
        if !(len > 0.01) {
            return false;
        }
        let ray = Ray::new(eye, d / len);
        shapes
            .iter()
            .any(|s| s.intersects_local_ray(&ray, len - 0.01))
    })
}

/// The midpoint of the shortest segment between two lines (or, for
/// parallel lines, the first line's point and its projection averaged).
fn closest_midpoint(p1: DVec3, d1: DVec3, p2: DVec3, d2: DVec3) -> DVec3 {
    let r = p1 - p2;
    let (a, b, c) = (d1.dot(d1), d1.dot(d2), d2.dot(d2));
    let (d, e) = (d1.dot(r), d2.dot(r));
    let den = a * c - b * b;
    let (s, t) = if den.abs() < 1e-9 {
        (0.0, e / c)
    } else {
        ((b * e - c * d) / den, (a * e - b * d) / den)
    };
    0.5 * ((p1 + s * d1) + (p2 + t * d2))
}

/// The three filters for one arm pose.
pub struct ObjectFilter {
    cfg: FilterConfig,
    capsules: Vec<Capsule>,
    hand: HashGrid,
    hand_origin: Vec3,
}

impl std::fmt::Debug for ObjectFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObjectFilter")
            .field("cfg", &self.cfg)
            .field("capsules", &self.capsules.len())
            .finish()
    }
}

impl ObjectFilter {
    /// The filter at encoder readings `q`: `hand_in_hand` is the hand
    /// model's surfel positions in the hand frame of `model`
    /// (`camera_from_hand_zero`'s frame).
    ///
    /// # Errors
    /// [`TextError::InvalidInput`] if `q` does not fit the model;
    /// [`TextError::InvalidConfig`] for a non-positive parameter.
    pub fn new(
        model: &KinematicModel,
        q: &[f64],
        hand_in_hand: &[Vec3],
        cfg: &FilterConfig,
    ) -> Result<Self, TextError> {
        if !(cfg.max_depth_m > 0.0
            && cfg.model_margin_m > 0.0
            && cfg.arm_radius_m >= 0.0
            && cfg.max_hand_distance_m > 0.0)
        {
            return Err(TextError::InvalidConfig {
                field: "FilterConfig".into(),
                reason: "max_depth_m, model_margin_m and max_hand_distance_m must be > 0, arm_radius_m ≥ 0".into(),
            });
        }
        let capsules = arm_capsules(model, q, cfg.arm_radius_m)?
            .into_iter()
            .map(|c| Capsule::new(c.a, c.b, c.radius))
            .collect();
        let camera_from_hand: DAffine3 = model
            .forward(q)
            .map_err(|e| TextError::InvalidInput(format!("hand pose: {e}")))?;
        let hand = HashGrid::new(
            hand_in_hand
                .iter()
                .map(|p| camera_from_hand.transform_point3(p.as_dvec3()).as_vec3()),
            cfg.model_margin_m,
        );
        Ok(Self {
            cfg: cfg.clone(),
            capsules,
            hand,
            hand_origin: camera_from_hand.translation.as_vec3(),
        })
    }

    /// The same filter with the arm described by `capsules` (camera frame,
    /// at the pose the filter was made for) instead of [`arm_capsules`].
    pub fn with_capsules(mut self, capsules: &[ArmCapsule]) -> Self {
        self.capsules = capsules
            .iter()
            .map(|c| Capsule::new(c.a, c.b, c.radius))
            .collect();
        self
    }

    /// Whether the camera-frame point `p` is kept: not beyond λ_depth, not
    /// within λ_model of the arm or the hand.
    pub fn keeps(&self, p: Vec3) -> bool {
        let margin = self.cfg.model_margin_m;
        p.is_finite()
            && p.z <= self.cfg.max_depth_m
            && (p - self.hand_origin).length() <= self.cfg.max_hand_distance_m
            && self
                .capsules
                .iter()
                .all(|c| c.distance_to_local_point(p, true) > margin)
            && !self.hand.any_within(p, margin)
    }

    /// The object's points: indices of the valid points of `cloud` that
    /// are kept and, with [`FilterConfig::touch_distance_m`] > 0, belong to
    /// a cluster that touches the hand.
    pub fn object_points(&self, cloud: &OrganisedCloud) -> Vec<usize> {
        let points = cloud.points();
        let kept: Vec<usize> = cloud
            .valid_indices()
            .filter(|&i| self.keeps(points[i]))
            .collect();
        if self.cfg.touch_distance_m <= 0.0 {
            return kept;
        }
        self.touching_hand(points, kept)
    }

    /// Of `kept` (indices into `points`), those in clusters (points linked
    /// within one [`CLUSTER_CELL_M`] voxel step) that come within
    /// `touch_distance_m` of the hand model.
    fn touching_hand(&self, points: &[Vec3], kept: Vec<usize>) -> Vec<usize> {
        let cell = CLUSTER_CELL_M;
        let key = |p: Vec3| HashGrid::key(p, cell);
        // Voxels of the kept points, and their clusters by 26-connectivity.
        let mut voxel_of: HashMap<(i32, i32, i32), usize> = HashMap::new();
        let mut voxels: Vec<(i32, i32, i32)> = Vec::new();
        for &i in &kept {
            let k = key(points[i]);
            voxel_of.entry(k).or_insert_with(|| {
                voxels.push(k);
                voxels.len() - 1
            });
        }
        let mut cluster = vec![usize::MAX; voxels.len()];
        let mut touches: Vec<bool> = Vec::new();
        let reach = (self.cfg.touch_distance_m / cell).ceil() as i32;
        for start in 0..voxels.len() {
            if cluster[start] != usize::MAX {
                continue;
            }
            let id = touches.len();
            let mut touch = false;
            let mut todo = vec![start];
            cluster[start] = id;
            while let Some(v) = todo.pop() {
                let (x, y, z) = voxels[v];
                if !touch {
                    let c = Vec3::new(x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5) * cell;
                    touch =
                        self.hand
                            .any_within_far(c, self.cfg.touch_distance_m + cell, reach + 1);
                }
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            if let Some(&n) = voxel_of.get(&(x + dx, y + dy, z + dz))
                                && cluster[n] == usize::MAX
                            {
                                cluster[n] = id;
                                todo.push(n);
                            }
                        }
                    }
                }
            }
            touches.push(touch);
        }
        kept.into_iter()
            .filter(|&i| touches[cluster[voxel_of[&key(points[i])]]])
            .collect()
    }
}

/// Voxel side of the clustering that keeps the object touching the hand,
/// metres: points of one surface seen by a Kinect at arm's length are
/// 1–2 mm apart, and a held object is separated from a table or a person
/// by more than this.
pub const CLUSTER_CELL_M: f32 = 0.012;

/// Points in a uniform hash grid of cell `cell`, for "is any point within
/// r ≤ cell of p" queries (27 cells).
struct HashGrid {
    cell: f32,
    cells: HashMap<(i32, i32, i32), Vec<Vec3>>,
}

impl HashGrid {
    fn new(points: impl Iterator<Item = Vec3>, cell: f32) -> Self {
        let mut cells: HashMap<(i32, i32, i32), Vec<Vec3>> = HashMap::new();
        for p in points.filter(|p| p.is_finite()) {
            cells.entry(Self::key(p, cell)).or_default().push(p);
        }
        Self { cell, cells }
    }

    fn key(p: Vec3, cell: f32) -> (i32, i32, i32) {
        let k = (p / cell).floor();
        (k.x as i32, k.y as i32, k.z as i32)
    }

    /// Whether any point is within `r` of `p`, searching `cells` cells
    /// each way (for `r` larger than the cell).
    fn any_within_far(&self, p: Vec3, r: f32, cells: i32) -> bool {
        let (x, y, z) = Self::key(p, self.cell);
        let r2 = r * r;
        let n = ((r / self.cell).ceil() as i32).min(cells.max(1) * 4);
        (-n..=n).any(|dx| {
            (-n..=n).any(|dy| {
                (-n..=n).any(|dz| {
                    self.cells
                        .get(&(x + dx, y + dy, z + dz))
                        .is_some_and(|v| v.iter().any(|q| (*q - p).length_squared() <= r2))
                })
            })
        })
    }

    fn any_within(&self, p: Vec3, r: f32) -> bool {
        let (x, y, z) = Self::key(p, self.cell);
        let r2 = r * r;
        (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                (-1..=1).any(|dz| {
                    self.cells
                        .get(&(x + dx, y + dy, z + dz))
                        .is_some_and(|v| v.iter().any(|q| (*q - p).length_squared() <= r2))
                })
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_clusters_touching_the_hand_are_kept() {
        // Hand: a 6 x 6 cm plate at z = 0.6. Object: a plate 3 cm in front of
        // it. Table: a plate 15 cm below, not touching.
        let plate = |c: Vec3, n: usize, step: f32| -> Vec<Vec3> {
            (0..n * n)
                .map(|k| {
                    c + Vec3::new((k % n) as f32 * step, 0.0, (k / n) as f32 * step)
                        * Vec3::new(1.0, 0.0, 0.0)
                        + Vec3::new(0.0, (k / n) as f32 * step, 0.0)
                })
                .collect()
        };
        let hand = plate(Vec3::new(0.0, 0.0, 0.6), 30, 0.002);
        let grid = HashGrid::new(hand.iter().copied(), 0.01);
        let filter = ObjectFilter {
            cfg: FilterConfig::default(),
            capsules: Vec::new(),
            hand: grid,
            hand_origin: Vec3::new(0.03, 0.03, 0.6),
        };
        let object = plate(Vec3::new(0.0, 0.0, 0.57), 40, 0.0015);
        let table = plate(Vec3::new(0.0, 0.15, 0.6), 40, 0.002);
        let points: Vec<Vec3> = object.iter().chain(&table).copied().collect();
        let kept: Vec<usize> = (0..points.len())
            .filter(|&i| filter.keeps(points[i]))
            .collect();
        assert_eq!(kept.len(), points.len());
        let touching = filter.touching_hand(&points, kept);
        assert_eq!(touching.len(), object.len(), "{}", touching.len());
        assert!(touching.iter().all(|&i| i < object.len()));
    }

    #[test]
    fn a_forearm_between_the_eye_and_the_text_blocks_the_view() {
        // A forearm along x, 5 cm radius, 40 cm ahead; text 60 cm ahead.
        let forearm = [ArmCapsule {
            a: Vec3::new(-0.2, 0.0, 0.4),
            b: Vec3::new(0.05, 0.0, 0.4),
            radius: 0.05,
        }];
        let behind = [Vec3::new(0.0, 0.0, 0.6)];
        assert!(sight_blocked(&forearm, Vec3::ZERO, &behind));
        // Text off to the side of the forearm's end is seen.
        let beside = [Vec3::new(0.2, 0.0, 0.6)];
        assert!(!sight_blocked(&forearm, Vec3::ZERO, &beside));
        // One hidden corner of several is enough.
        assert!(sight_blocked(&forearm, Vec3::ZERO, &[beside[0], behind[0]]));
        // A point 5 mm into the forearm (text on what it touches, within
        // the last centimetre) is not hidden by it; nothing to see is
        // never blocked.
        let on_surface = [Vec3::new(0.0, 0.0, 0.355)];
        assert!(!sight_blocked(&forearm, Vec3::ZERO, &on_surface));
        assert!(!sight_blocked(&forearm, Vec3::ZERO, &[]));
        assert!(!sight_blocked(&[], Vec3::ZERO, &behind));
    }
}
