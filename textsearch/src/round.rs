//! Round objects: whether the points sensed of a held object lie on a
//! circular cylinder (a can, a cup), and if so its axis and the
//! directions round it.
//!
//! A box shows its print on up to six flat faces, each seen squarely from
//! one direction; [`crate::explore::face_directions`] finds them. A
//! cylinder's label wraps round its axis: no direction sees more than a
//! strip of it squarely, and a line of print may reach round a third of
//! the can. TCZ then steps its surveys round the axis
//! ([`RoundSurface::directions`]) instead of looking for faces.
//!
//! The test, on points in any frame (metres):
//! 1. a normal per point, by PCA of its neighbours within
//!    [`NORMAL_RADIUS_M`] (`kiddo` k-d tree);
//! 2. RANSAC over candidate axes, the cross products of pairs of
//!    normals: for each, a circle fitted (Kåsa's algebraic least squares)
//!    to the points whose normals are square to it, projected along it;
//!    the axis with most points on its cylinder (within 3 mm, normals
//!    along its radius) going at least [`MIN_ARC_DEG`] round it wins
//!    (a flat face is a piece of many a wide cylinder) and is refined on
//!    them;
//! 3. accepted as round when those points are at least a quarter of all, lie on
//!    it (RMS within [`MAX_RMS_M`] and a tenth of the radius), their
//!    normals point away from its axis (median [`MAX_NORMAL_DEG`]), and
//!    they go round at least [`MIN_ARC_DEG`] of it. A box's sides fail the normals test (a
//!    flat face's normal is constant while the radius turns), a bent sheet
//!    or a bag the arc or the fit.
//!
//! Written here: no maintained crate fits a cylinder to a point cloud
//! with normals; the neighbour search is `kiddo`'s and the linear algebra
//! `nalgebra`'s.
//!
//! ```
//! use amb_textsearch::round::round_surface;
//! use glam::Vec3;
//! // Half a can of radius 33 mm round the z axis, 4 mm apart.
//! let mut can = Vec::new();
//! for i in 0..40 {
//!     let a = i as f32 * std::f32::consts::PI / 40.0;
//!     for k in 0..25 {
//!         can.push(Vec3::new(0.033 * a.cos(), 0.033 * a.sin(), k as f32 * 0.004));
//!     }
//! }
//! let round = round_surface(&can).expect("a can is round");
//! assert!(round.axis.z.abs() > 0.99);
//! assert!((round.radius_m - 0.033).abs() < 0.002);
//! ```

use glam::{DVec3, Vec3};
use kiddo::{ImmutableKdTree, SquaredEuclidean};

use crate::plane::{pca_plane, xorshift};

/// Neighbourhood radius of the point normals, metres.
pub const NORMAL_RADIUS_M: f32 = 0.012;
/// Fewest neighbours (the point included) for a point to get a normal.
const MIN_NEIGHBOURS: usize = 8;
/// Normals within this angle of square to an axis are on its side.
const SIDE_DEG: f64 = 15.0;
/// Largest RMS distance of the side points from the circle, metres.
pub const MAX_RMS_M: f64 = 0.003;
/// Largest median angle between a side normal and the radius, degrees.
pub const MAX_NORMAL_DEG: f64 = 15.0;
/// Least arc of the circle the side points must cover, degrees.
pub const MIN_ARC_DEG: f64 = 120.0;
/// Radii accepted, metres: a pen to a bucket.
const RADIUS_M: (f64, f64) = (0.005, 0.2);
/// Share of the points with normals that must lie on the side.
const MIN_SIDE_SHARE: f64 = 0.25;
/// Axis candidates tried.
const AXIS_TRIALS: usize = 300;

/// A circular cylinder that the points lie on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundSurface {
    /// Unit direction of the axis, in the points' frame (sign arbitrary).
    pub axis: DVec3,
    /// A point on the axis, level with the middle of the side points,
    /// metres.
    pub centre: DVec3,
    /// Radius, metres.
    pub radius_m: f64,
    /// RMS distance of the side points from the cylinder, metres.
    pub rms_m: f64,
    /// Arc of the circle the side points cover, degrees (in 10° bins).
    pub arc_deg: f64,
    /// Half the length of the side points along the axis, metres.
    pub half_length_m: f64,
    /// Number of side points.
    pub side_points: usize,
}

impl RoundSurface {
    /// `n` unit directions square to the axis, evenly round it (the first
    /// along an arbitrary fixed perpendicular), then the axis both ways:
    /// the directions from which to look at the label and the two ends.
    pub fn directions(&self, n: usize) -> Vec<DVec3> {
        let u = self.axis.any_orthonormal_vector();
        let v = self.axis.cross(u);
        let mut out: Vec<DVec3> = (0..n)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / n as f64;
                u * a.cos() + v * a.sin()
            })
            .collect();
        out.push(self.axis);
        out.push(-self.axis);
        out
    }

    /// Where the ray from `origin` along `direction` (the points' frame)
    /// first meets the side (within its length, [`Self::half_length_m`]
    /// either side of [`Self::centre`]), else `None`.
    pub fn hit(&self, origin: DVec3, direction: DVec3) -> Option<DVec3> {
        let (o, d) = (origin - self.centre, direction.normalize_or_zero());
        // Components square to the axis.
        let (op, dp) = (
            o - self.axis * o.dot(self.axis),
            d - self.axis * d.dot(self.axis),
        );
        let a = dp.length_squared();
        let b = 2.0 * op.dot(dp);
        let c = op.length_squared() - self.radius_m * self.radius_m;
        let disc = b * b - 4.0 * a * c;
        if a < 1e-12 || disc < 0.0 {
            return None;
        }
        let t = (-b - disc.sqrt()) / (2.0 * a);
        let x = origin + d * t;
        (t > 0.0 && (x - self.centre).dot(self.axis).abs() <= self.half_length_m).then_some(x)
    }

    /// Where the ray from `origin` along `direction` meets the side, or,
    /// when it passes beside the cylinder, the point of the side's outline
    /// nearest it (the ray's closest approach to the axis, moved out to the
    /// radius). `None` when the ray is along the axis.
    pub fn hit_or_outline(&self, origin: DVec3, direction: DVec3) -> Option<DVec3> {
        if let Some(x) = self.hit(origin, direction) {
            return Some(x);
        }
        let d = direction.normalize_or_zero();
        let o = origin - self.centre;
        let (op, dp) = (
            o - self.axis * o.dot(self.axis),
            d - self.axis * d.dot(self.axis),
        );
        if dp.length_squared() < 1e-12 {
            return None;
        }
        let t = (-op.dot(dp) / dp.length_squared()).max(0.0);
        let x = o + d * t;
        let along = x
            .dot(self.axis)
            .clamp(-self.half_length_m, self.half_length_m);
        let radial = (x - self.axis * x.dot(self.axis)).normalize_or_zero();
        (radial != DVec3::ZERO).then(|| self.centre + self.axis * along + radial * self.radius_m)
    }

    /// The point of the side at azimuth `azimuth` (radians, as
    /// [`Self::azimuth`]) and `along` metres along the axis from
    /// [`Self::centre`].
    pub fn point_at(&self, azimuth: f64, along: f64) -> DVec3 {
        let u = self.axis.any_orthonormal_vector();
        let v = self.axis.cross(u);
        self.centre + self.axis * along + (u * azimuth.cos() + v * azimuth.sin()) * self.radius_m
    }

    /// The outward unit normal of the side at `x` (the points' frame).
    pub fn normal_at(&self, x: DVec3) -> DVec3 {
        let r = x - self.centre;
        (r - self.axis * r.dot(self.axis)).normalize_or(self.axis)
    }

    /// The angle of `x` round the axis, radians, from
    /// `axis.any_orthonormal_vector()` towards `axis × it`.
    pub fn azimuth(&self, x: DVec3) -> f64 {
        let u = self.axis.any_orthonormal_vector();
        let v = self.axis.cross(u);
        let r = x - self.centre;
        r.dot(v).atan2(r.dot(u))
    }
}

/// The circular cylinder that `points` (metres, any frame; non-finite
/// points ignored) lie on, or `None` if they do not (see the module docs
/// for the test), or are too few to tell.
pub fn round_surface(points: &[Vec3]) -> Option<RoundSurface> {
    let pts: Vec<Vec3> = points.iter().copied().filter(|p| p.is_finite()).collect();
    if pts.len() < 3 * MIN_NEIGHBOURS {
        return None;
    }
    let normals = point_normals(&pts);
    let with: Vec<(DVec3, DVec3)> = pts
        .iter()
        .zip(&normals)
        .filter_map(|(p, n)| n.map(|n| (p.as_dvec3(), n)))
        .collect();
    if with.len() < 3 * MIN_NEIGHBOURS {
        return None;
    }
    // RANSAC: candidate axes from pairs of normals, each scored by the
    // points that lie on its best cylinder with their normals along its
    // radius. (Counting only the normals square to an axis would let a
    // can's end and a strip of its side outvote the true axis.)
    let mut next = xorshift(0x9e37_79b9_7f4a_7c15);
    let min_sin = 20f64.to_radians().sin();
    let mut best: Option<(usize, Cylinder)> = None;
    for _ in 0..AXIS_TRIALS {
        let (a, b) = (with[next(with.len())].1, with[next(with.len())].1);
        let c = a.cross(b);
        if c.length() < min_sin {
            continue;
        }
        let Some(cyl) = Cylinder::fit(&with, c.normalize()) else {
            continue;
        };
        // A flat face is a piece of many a wide cylinder: only those its
        // points go round far enough count.
        let on: Vec<(DVec3, DVec3)> = cyl.inliers(&with).collect();
        let count = on.len();
        if cyl.arc_deg(&on) < MIN_ARC_DEG {
            continue;
        }
        if best.as_ref().is_none_or(|(k, _)| count > *k) {
            best = Some((count, cyl));
        }
    }
    let (_, cyl) = best?;
    // Refine on the inliers: the axis as the least direction of their
    // normals' scatter, then the circle again.
    let on: Vec<(DVec3, DVec3)> = cyl.inliers(&with).collect();
    let mut scatter = nalgebra::Matrix3::<f64>::zeros();
    for (_, n) in &on {
        let n = nalgebra::Vector3::new(n.x, n.y, n.z);
        scatter += n * n.transpose();
    }
    let eig = nalgebra::SymmetricEigen::new(scatter);
    let c = eig.eigenvectors.column(eig.eigenvalues.imin());
    let cyl = Cylinder::fit(&on, DVec3::new(c[0], c[1], c[2]).normalize_or(cyl.axis))?;
    let side: Vec<(DVec3, DVec3)> = cyl.inliers(&with).collect();
    if (side.len() as f64) < MIN_SIDE_SHARE * with.len() as f64 {
        return None;
    }
    if !(RADIUS_M.0..=RADIUS_M.1).contains(&cyl.radius) {
        return None;
    }
    let rms = (side
        .iter()
        .map(|(p, _)| cyl.distance(*p).powi(2))
        .sum::<f64>()
        / side.len() as f64)
        .sqrt();
    if rms > MAX_RMS_M || rms > 0.1 * cyl.radius {
        return None;
    }
    let mut off: Vec<f64> = side
        .iter()
        .map(|(p, n)| cyl.normal_off_deg(*p, *n))
        .collect();
    off.sort_by(f64::total_cmp);
    if off[off.len() / 2] > MAX_NORMAL_DEG {
        return None;
    }
    let arc = cyl.arc_deg(&side);
    if arc < MIN_ARC_DEG {
        return None;
    }
    let along: Vec<f64> = side.iter().map(|(p, _)| p.dot(cyl.axis)).collect();
    let (lo, hi) = along
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    Some(RoundSurface {
        axis: cyl.axis,
        centre: cyl.u * cyl.centre[0] + cyl.v * cyl.centre[1] + cyl.axis * (0.5 * (lo + hi)),
        radius_m: cyl.radius,
        rms_m: rms,
        arc_deg: arc,
        half_length_m: 0.5 * (hi - lo),
        side_points: side.len(),
    })
}

/// Largest distance of a side point from a candidate cylinder, metres.
const INLIER_M: f64 = 0.003;

/// A candidate cylinder: an axis, and the circle (in the plane square to
/// it, coordinates along `u` and `v`) fitted to the points whose normals
/// are square to it.
struct Cylinder {
    axis: DVec3,
    u: DVec3,
    v: DVec3,
    centre: [f64; 2],
    radius: f64,
}

impl Cylinder {
    /// The circle of the points of `with` whose normals lie within
    /// [`SIDE_DEG`] of square to `axis` (Kåsa); `None` for too few.
    fn fit(with: &[(DVec3, DVec3)], axis: DVec3) -> Option<Self> {
        let sin_side = SIDE_DEG.to_radians().sin();
        let u = axis.any_orthonormal_vector();
        let v = axis.cross(u);
        let flat: Vec<[f64; 2]> = with
            .iter()
            .filter(|(_, n)| n.dot(axis).abs() < sin_side)
            .map(|(p, _)| [p.dot(u), p.dot(v)])
            .collect();
        if flat.len() < 3 * MIN_NEIGHBOURS {
            return None;
        }
        let (centre, radius) = kasa_circle(&flat)?;
        Some(Self {
            axis,
            u,
            v,
            centre,
            radius,
        })
    }

    /// The point's offset from the axis, square to it.
    fn radial(&self, p: DVec3) -> DVec3 {
        let r = p - self.u * self.centre[0] - self.v * self.centre[1];
        r - self.axis * r.dot(self.axis)
    }

    /// Distance of `p` from the cylinder, metres.
    fn distance(&self, p: DVec3) -> f64 {
        (self.radial(p).length() - self.radius).abs()
    }

    /// Angle between normal `n` (either way) and the radius at `p`, degrees.
    fn normal_off_deg(&self, p: DVec3, n: DVec3) -> f64 {
        let r = self.radial(p).normalize_or_zero();
        n.dot(r).abs().clamp(0.0, 1.0).acos().to_degrees()
    }

    /// Angle of `p` round the axis, radians.
    fn azimuth(&self, p: DVec3) -> f64 {
        let r = self.radial(p);
        r.dot(self.v).atan2(r.dot(self.u))
    }

    /// The arc round the axis that `points` cover, degrees, in 10° bins.
    fn arc_deg(&self, points: &[(DVec3, DVec3)]) -> f64 {
        let mut bins = [false; 36];
        for (p, _) in points {
            let a = self.azimuth(*p).to_degrees().rem_euclid(360.0);
            bins[((a / 10.0) as usize).min(35)] = true;
        }
        10.0 * bins.iter().filter(|b| **b).count() as f64
    }

    /// The points of `with` on the cylinder (within [`INLIER_M`]) whose
    /// normals lie along its radius (within [`MAX_NORMAL_DEG`]).
    fn inliers<'a>(
        &'a self,
        with: &'a [(DVec3, DVec3)],
    ) -> impl Iterator<Item = (DVec3, DVec3)> + 'a {
        with.iter().copied().filter(|(p, n)| {
            self.distance(*p) < INLIER_M && self.normal_off_deg(*p, *n) < MAX_NORMAL_DEG
        })
    }
}

/// A unit normal per point: [`pca_plane`] of its neighbours within
/// [`NORMAL_RADIUS_M`]; `None` with fewer than [`MIN_NEIGHBOURS`] or on a
/// line.
fn point_normals(pts: &[Vec3]) -> Vec<Option<DVec3>> {
    let coords: Vec<[f32; 3]> = pts.iter().map(|p| p.to_array()).collect();
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&coords);
    let r2 = NORMAL_RADIUS_M * NORMAL_RADIUS_M;
    coords
        .iter()
        .map(|q| {
            let near = tree.within_unsorted::<SquaredEuclidean>(q, r2);
            if near.len() < MIN_NEIGHBOURS {
                return None;
            }
            let ps: Vec<Vec3> = near.iter().map(|n| pts[n.item as usize]).collect();
            pca_plane(&ps).map(|p| p.normal.as_dvec3().normalize_or_zero())
        })
        .collect()
}

/// Kåsa's circle fit: the centre and radius minimising
/// Σ (x² + y² + D x + E y + F)², by linear least squares. `None` for
/// fewer than 3 points or points on a line.
fn kasa_circle(pts: &[[f64; 2]]) -> Option<([f64; 2], f64)> {
    if pts.len() < 3 {
        return None;
    }
    // Centre the data for conditioning.
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for p in pts {
        let (x, y) = (p[0] - mx, p[1] - my);
        let row = nalgebra::Vector3::new(x, y, 1.0);
        ata += row * row.transpose();
        atb += row * -(x * x + y * y);
    }
    let s = ata.cholesky()?.solve(&atb);
    let (cx, cy) = (-0.5 * s[0], -0.5 * s[1]);
    let r2 = cx * cx + cy * cy - s[2];
    (r2 > 0.0 && r2.is_finite()).then(|| ([cx + mx, cy + my], r2.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points 4 mm apart on a cylinder of radius `r` round z, over
    /// `arc` radians, with a cap at z = 0 if `cap`.
    fn can(r: f32, arc: f32, cap: bool) -> Vec<Vec3> {
        let mut out = Vec::new();
        let steps = (arc * r / 0.004).ceil() as usize;
        for i in 0..=steps {
            let a = arc * i as f32 / steps as f32;
            for k in 0..25 {
                out.push(Vec3::new(r * a.cos(), r * a.sin(), 0.004 * k as f32));
            }
        }
        if cap {
            for i in -10..=10 {
                for j in -10..=10 {
                    let (x, y) = (0.004 * i as f32, 0.004 * j as f32);
                    if x.hypot(y) < r - 0.004 {
                        out.push(Vec3::new(x, y, 0.0));
                    }
                }
            }
        }
        out
    }

    fn noisy(mut pts: Vec<Vec3>, sigma: f32) -> Vec<Vec3> {
        let mut s: u64 = 12345;
        let mut u = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) as f32 - 0.5
        };
        for p in &mut pts {
            *p += Vec3::new(u(), u(), u()) * (sigma * 3.46);
        }
        pts
    }

    #[test]
    fn a_noisy_can_with_a_cap_is_round() {
        let pts = noisy(can(0.037, 3.5, true), 0.001);
        let r = round_surface(&pts).expect("round");
        assert!(r.axis.z.abs() > 0.99, "axis {:?}", r.axis);
        assert!((r.radius_m - 0.037).abs() < 0.003, "radius {}", r.radius_m);
        assert!(r.arc_deg >= 190.0, "arc {}", r.arc_deg);
        assert!(
            r.centre.truncate().length() < 0.003,
            "centre {:?}",
            r.centre
        );
        let d = r.directions(8);
        assert_eq!(d.len(), 10);
        for x in &d[..8] {
            assert!(x.dot(r.axis).abs() < 1e-9 && (x.length() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn rays_meet_the_side_or_its_outline() {
        let r = RoundSurface {
            axis: DVec3::Z,
            centre: DVec3::ZERO,
            radius_m: 0.04,
            rms_m: 0.0,
            arc_deg: 360.0,
            half_length_m: 0.05,
            side_points: 0,
        };
        let o = DVec3::new(0.5, 0.0, 0.0);
        let x = r.hit(o, -DVec3::X).expect("hits");
        assert!((x - DVec3::new(0.04, 0.0, 0.0)).length() < 1e-12);
        assert!((r.normal_at(x) - DVec3::X).length() < 1e-12);
        // Above the can: no hit on the side, the outline's top edge.
        let up = DVec3::new(-1.0, 0.0, 0.3).normalize();
        assert_eq!(r.hit(o, up), None);
        let e = r
            .hit_or_outline(o, DVec3::new(-1.0, 0.06, 0.0))
            .expect("outline");
        assert!((e.truncate().length() - 0.04).abs() < 1e-12 && e.y > 0.0);
        assert_eq!(r.hit(o, DVec3::X), None, "behind the ray");
        let a = r.azimuth(DVec3::new(0.0, 0.04, 0.0)) - r.azimuth(DVec3::new(0.04, 0.0, 0.0));
        assert!((a.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        // point_at inverts azimuth and the height along the axis.
        let p = r.point_at(1.0, 0.02);
        assert!((r.azimuth(p) - 1.0).abs() < 1e-12 && (p.z - 0.02).abs() < 1e-12);
        assert!((p.truncate().length() - 0.04).abs() < 1e-12);
    }

    #[test]
    fn a_densely_seen_end_does_not_outvote_the_axis() {
        // 150° of side and an end sampled seven times as densely (an end
        // held towards the camera): the end's normals and a strip of the
        // side share many axes square to them; the side's cylinder wins.
        let mut pts = can(0.033, 2.6, false);
        for i in -20..=20 {
            for j in -20..=20 {
                let (x, y) = (0.0015 * i as f32, 0.0015 * j as f32);
                if x.hypot(y) < 0.03 {
                    pts.push(Vec3::new(x, y, 0.0));
                }
            }
        }
        let r = round_surface(&noisy(pts, 0.0007)).expect("round");
        assert!(r.axis.z.abs() > 0.99, "axis {:?}", r.axis);
        assert!((r.radius_m - 0.033).abs() < 0.002, "radius {}", r.radius_m);
    }

    #[test]
    fn a_box_is_not_round() {
        // Three faces of a 60 x 40 x 100 mm box, 4 mm apart.
        let mut pts = Vec::new();
        for i in 0..=15 {
            for k in 0..=25 {
                pts.push(Vec3::new(-0.03 + 0.004 * i as f32, -0.02, 0.004 * k as f32));
            }
        }
        for j in 0..=10 {
            for k in 0..=25 {
                pts.push(Vec3::new(0.03, -0.02 + 0.004 * j as f32, 0.004 * k as f32));
                pts.push(Vec3::new(-0.03, -0.02 + 0.004 * j as f32, 0.004 * k as f32));
            }
        }
        assert_eq!(round_surface(&noisy(pts, 0.001)), None);
    }

    #[test]
    fn a_gently_bent_sheet_is_not_round() {
        // A magazine bent to a radius of 250 mm: 48° of arc.
        let pts = noisy(can(0.25, 0.84, false), 0.001);
        assert_eq!(round_surface(&pts), None);
    }

    #[test]
    fn too_few_or_bad_points_give_none() {
        assert_eq!(round_surface(&[]), None);
        assert_eq!(round_surface(&[Vec3::NAN; 100]), None);
        assert_eq!(round_surface(&[Vec3::ONE; 100]), None);
    }
}
