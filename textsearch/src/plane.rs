//! Planes on the held object (thesis 7.3.2.2 and 7.3.2.3): RANSAC planes
//! of the object cloud for Planar Alignment, and the plane under a text
//! quadrilateral, found by a ray into the cloud and PCA, for Text
//! Centring and Zooming.

use glam::Vec3;

use crate::TextError;

/// A plane through `point` with unit `normal`, facing the camera
/// (`normal · point < 0`), camera frame, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// v(r): the mean of the points assigned to it.
    pub point: Vec3,
    /// n(r), unit, towards the camera.
    pub normal: Vec3,
    /// Points supporting it.
    pub support: usize,
}

impl Plane {
    /// The angle between the normal and the direction back to the camera
    /// along its optical axis (−z), radians: 0 for a plane seen head on.
    pub fn obliquity(&self) -> f32 {
        (-self.normal.z).clamp(-1.0, 1.0).acos()
    }
}

/// Parameters of [`ransac_planes`].
#[derive(Clone, Debug, PartialEq)]
pub struct RansacConfig {
    /// Largest distance of an inlier from the plane, metres.
    pub inlier_m: f32,
    /// λ_r: fewest supporting points of a plane (thesis: 100).
    pub min_support: usize,
    /// Most planes to extract.
    pub max_planes: usize,
    /// Random samples per plane.
    pub iterations: usize,
    /// Seed of the sampling.
    pub seed: u64,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            inlier_m: 0.004,
            min_support: 100,
            max_planes: 4,
            iterations: 300,
            seed: 0x7e47,
        }
    }
}

/// Planes of `points` by sequential RANSAC: the plane with most inliers,
/// refined by PCA of its inliers, whose inliers are then removed, while a
/// plane has at least `min_support` points. Best supported first.
///
/// # Errors
/// [`TextError::InvalidConfig`] for a non-positive inlier distance or no
/// iterations.
pub fn ransac_planes(points: &[Vec3], cfg: &RansacConfig) -> Result<Vec<Plane>, TextError> {
    if !(cfg.inlier_m > 0.0) || cfg.iterations == 0 || cfg.min_support < 3 {
        return Err(TextError::InvalidConfig {
            field: "RansacConfig".into(),
            reason: "inlier_m must be > 0, iterations ≥ 1, min_support ≥ 3".into(),
        });
    }
    let mut left: Vec<Vec3> = points.iter().copied().filter(|p| p.is_finite()).collect();
    let mut next = xorshift(cfg.seed);
    let mut planes = Vec::new();
    while planes.len() < cfg.max_planes && left.len() >= cfg.min_support {
        let mut best: Option<(usize, Vec3, Vec3)> = None;
        for _ in 0..cfg.iterations {
            let (a, b, c) = (
                left[next(left.len())],
                left[next(left.len())],
                left[next(left.len())],
            );
            let n = (b - a).cross(c - a);
            if n.length_squared() < 1e-12 {
                continue;
            }
            let n = n.normalize();
            let count = left
                .iter()
                .filter(|p| (**p - a).dot(n).abs() <= cfg.inlier_m)
                .count();
            if best.is_none_or(|(k, _, _)| count > k) {
                best = Some((count, a, n));
            }
        }
        let Some((count, a, n)) = best else { break };
        if count < cfg.min_support {
            break;
        }
        let inliers: Vec<Vec3> = left
            .iter()
            .copied()
            .filter(|p| (*p - a).dot(n).abs() <= cfg.inlier_m)
            .collect();
        let Some(mut plane) = pca_plane(&inliers) else {
            break;
        };
        // Re-gather with the refined plane.
        let (keep, take): (Vec<Vec3>, Vec<Vec3>) = left
            .iter()
            .partition(|p| (**p - plane.point).dot(plane.normal).abs() > cfg.inlier_m);
        if take.len() < cfg.min_support {
            break;
        }
        if let Some(p) = pca_plane(&take) {
            plane = p;
        }
        planes.push(plane);
        left = keep;
    }
    Ok(planes)
}

/// A seeded xorshift64 stream of indices below `n` (each call's
/// argument), for the RANSAC samplers: reproducible runs without a
/// random-number dependency. An even `seed` is made odd (0 would stick).
pub(crate) fn xorshift(seed: u64) -> impl FnMut(usize) -> usize {
    let mut state = seed | 1;
    move |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    }
}

/// The plane of least squares through `points` (PCA: the eigenvector of
/// the smallest eigenvalue of their covariance), facing the camera.
/// `None` for fewer than 3 points or points on a line.
pub fn pca_plane(points: &[Vec3]) -> Option<Plane> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points
        .iter()
        .fold(glam::DVec3::ZERO, |a, p| a + p.as_dvec3())
        / n;
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for p in points {
        let d = p.as_dvec3() - mean;
        let d = nalgebra::Vector3::new(d.x, d.y, d.z);
        cov += d * d.transpose();
    }
    cov /= n;
    let eig = nalgebra::SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    // On a line the two smallest eigenvalues vanish: no plane.
    if eig.eigenvalues[order[1]] <= 1e-12 * eig.eigenvalues[order[2]].max(1e-300) {
        return None;
    }
    let v = eig.eigenvectors.column(order[0]);
    let mut normal = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32).normalize();
    let point = mean.as_vec3();
    if normal.dot(point) > 0.0 {
        normal = -normal;
    }
    normal.is_finite().then_some(Plane {
        point,
        normal,
        support: points.len(),
    })
}

/// Where a text quadrilateral lies (7.3.2.3): the ray from `origin` along
/// `direction` (camera frame) meets the cloud at the point of smallest
/// depth within `lambda_ray` of the ray; the plane is PCA of the points
/// within `lambda_ray` of that point. `None` when no point is near the ray
/// or fewer than `min_points` are near the hit (the caller then falls back
/// to a plane facing the camera at the hand's depth, as the thesis does).
pub fn plane_under_ray(
    points: &[Vec3],
    origin: Vec3,
    direction: Vec3,
    lambda_ray: f32,
    min_points: usize,
) -> Option<Plane> {
    let d = direction.try_normalize()?;
    let hit = points
        .iter()
        .filter(|p| p.is_finite())
        .filter(|p| {
            let r = **p - origin;
            let t = r.dot(d);
            t > 0.0 && (r - t * d).length_squared() <= lambda_ray * lambda_ray
        })
        .min_by(|a, b| a.z.total_cmp(&b.z))?;
    let near: Vec<Vec3> = points
        .iter()
        .copied()
        .filter(|p| (*p - *hit).length_squared() <= lambda_ray * lambda_ray)
        .collect();
    if near.len() < min_points.max(3) {
        return None;
    }
    pca_plane(&near).map(|p| Plane { point: *hit, ..p })
}

/// Where a text quadrilateral lies, among the object's `planes` (its
/// RANSAC faces, [`ransac_planes`]): the first plane along the ray from
/// `origin` along `direction` (camera frame) whose surface is there, i.e.
/// at least `min_points` of `points` belong to it (it is the nearest face
/// to them, within `inlier_m`) and lie within `lambda_ray` of where the
/// ray cuts it, centred on the cut (their mean within `lambda_ray / 2` of
/// it: the cut is inside the face, not beside its edge). The plane's point
/// is moved to that cut. `None` when the ray meets no supported face.
///
/// Near an edge this gives the face the ray meets, where PCA of a
/// `lambda_ray` ball ([`plane_under_ray`]) mixes the two faces' normals.
pub fn face_under_ray(
    planes: &[Plane],
    points: &[Vec3],
    origin: Vec3,
    direction: Vec3,
    lambda_ray: f32,
    inlier_m: f32,
    min_points: usize,
) -> Option<Plane> {
    let d = direction.try_normalize()?;
    // Each point belongs to its nearest face, if any is within inlier_m.
    let owner: Vec<Option<usize>> = points
        .iter()
        .map(|p| {
            planes
                .iter()
                .enumerate()
                .map(|(i, f)| (i, (*p - f.point).dot(f.normal).abs()))
                .filter(|(_, e)| *e <= inlier_m)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i)
        })
        .collect();
    planes
        .iter()
        .enumerate()
        .filter_map(|(i, plane)| {
            let den = d.dot(plane.normal);
            if den.abs() < 1e-6 {
                return None;
            }
            let t = (plane.point - origin).dot(plane.normal) / den;
            if !(t > 0.0) {
                return None;
            }
            let cut = origin + t * d;
            let (support, sum) = points
                .iter()
                .zip(&owner)
                .filter(|(p, o)| {
                    **o == Some(i) && (**p - cut).length_squared() <= lambda_ray * lambda_ray
                })
                .map(|(p, _)| p)
                .fold((0usize, Vec3::ZERO), |(n, s), p| (n + 1, s + *p));
            // Inside the face, not just beside it: its points round the
            // cut are centred on it.
            let inside = support >= min_points.max(1)
                && (sum / support as f32 - cut).length() <= 0.5 * lambda_ray;
            inside.then_some((
                t,
                Plane {
                    point: cut,
                    ..*plane
                },
            ))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, p)| p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_on_plane(centre: Vec3, u: Vec3, v: Vec3, n: usize, step: f32) -> Vec<Vec3> {
        let mut out = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (a, b) = (i as f32 - n as f32 / 2.0, j as f32 - n as f32 / 2.0);
                out.push(centre + a * step * u + b * step * v);
            }
        }
        out
    }

    #[test]
    fn two_faces_of_a_box_are_found_and_face_the_camera() {
        let c = Vec3::new(0.0, 0.0, 0.6);
        // A face seen head on and one turned 60° away, 400 points each, plus clutter.
        let a = 60f32.to_radians();
        let mut pts = grid_on_plane(c, Vec3::X, Vec3::Y, 20, 0.004);
        let tilted_u = Vec3::new(a.cos(), 0.0, a.sin());
        pts.extend(grid_on_plane(
            c + Vec3::new(0.1, 0.0, 0.05),
            tilted_u,
            Vec3::Y,
            20,
            0.004,
        ));
        pts.extend(
            (0..50).map(|k| Vec3::new(0.3 + 0.001 * k as f32, 0.2, 0.7 + 0.01 * (k % 7) as f32)),
        );
        let planes = ransac_planes(&pts, &RansacConfig::default()).unwrap();
        assert_eq!(planes.len(), 2, "{planes:?}");
        for p in &planes {
            assert_eq!(p.support, 400);
            assert!(p.normal.dot(p.point) < 0.0);
        }
        let mut ob: Vec<f32> = planes.iter().map(|p| p.obliquity().to_degrees()).collect();
        ob.sort_by(f32::total_cmp);
        assert!(ob[0] < 0.1 && (ob[1] - 60.0).abs() < 0.1, "{ob:?}");
        assert!(
            ransac_planes(&[], &RansacConfig::default())
                .unwrap()
                .is_empty()
        );
        assert!(
            ransac_planes(
                &pts,
                &RansacConfig {
                    inlier_m: 0.0,
                    ..RansacConfig::default()
                }
            )
            .is_err()
        );
    }

    #[test]
    fn the_ray_finds_the_nearest_surface_and_its_normal() {
        // Two parallel sheets; the ray must stop at the nearer one.
        let near = grid_on_plane(Vec3::new(0.0, 0.0, 0.5), Vec3::X, Vec3::Y, 30, 0.002);
        let far = grid_on_plane(Vec3::new(0.0, 0.0, 0.7), Vec3::X, Vec3::Y, 30, 0.002);
        let pts: Vec<Vec3> = near.into_iter().chain(far).collect();
        let p = plane_under_ray(&pts, Vec3::ZERO, Vec3::new(0.01, 0.0, 1.0), 0.01, 10).unwrap();
        assert!((p.point.z - 0.5).abs() < 1e-6);
        assert!((p.normal - Vec3::NEG_Z).length() < 1e-4);
        assert!(plane_under_ray(&pts, Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), 0.01, 10).is_none());
        assert!(plane_under_ray(&pts, Vec3::ZERO, Vec3::ZERO, 0.01, 10).is_none());
        let line: Vec<Vec3> = (0..10)
            .map(|k| Vec3::new(0.01 * k as f32, 0.0, 0.5))
            .collect();
        assert!(pca_plane(&line).is_none());
    }

    #[test]
    fn near_an_edge_the_face_the_ray_meets_is_chosen_whole() {
        // A box edge along y at x = 0: a face seen head on (x < 0) and a
        // side turned 70° away (x > 0), 2 mm grids.
        let a = 70f32.to_radians();
        let side_u = Vec3::new(a.cos(), 0.0, a.sin());
        let corner = Vec3::new(0.0, 0.0, 0.5);
        let mut pts = Vec::new();
        for i in 1..40 {
            for j in -20..20 {
                let (s, y) = (0.002 * i as f32, 0.002 * j as f32);
                pts.push(corner + Vec3::new(-s, y, 0.0));
                pts.push(corner + s * side_u + Vec3::new(0.0, y, 0.0));
            }
        }
        let planes = ransac_planes(&pts, &RansacConfig::default()).unwrap();
        assert_eq!(planes.len(), 2, "{planes:?}");
        // A ray onto the side 8 mm from the edge, which passes 5 mm from
        // the front face's last points.
        let target = corner + 0.008 * side_u;
        let side_normal = Vec3::new(-a.sin(), 0.0, a.cos()).normalize();
        let side_normal = if side_normal.dot(target) > 0.0 {
            -side_normal
        } else {
            side_normal
        };
        let face = face_under_ray(&planes, &pts, Vec3::ZERO, target, 0.01, 0.004, 5).unwrap();
        let err = face.normal.angle_between(side_normal).to_degrees();
        assert!(err < 1.0, "face normal off by {err}°");
        assert!((face.point - target).length() < 1e-3, "{:?}", face.point);
        // PCA of the 1 cm ball round the hit mixes in the front face.
        let ball = plane_under_ray(&pts, Vec3::ZERO, target, 0.01, 5).unwrap();
        let mixed = ball.normal.angle_between(side_normal).to_degrees();
        assert!(mixed > 10.0, "PCA normal off by only {mixed}°");
        // A ray past the object meets no face.
        let past = corner + Vec3::new(0.0, 0.2, 0.0);
        assert!(face_under_ray(&planes, &pts, Vec3::ZERO, past, 0.01, 0.004, 5).is_none());
        assert!(face_under_ray(&[], &pts, Vec3::ZERO, target, 0.01, 0.004, 5).is_none());
    }
}
