//! Projective association of surfels with the points of an organised cloud
//! (thesis 4.2.3.1, after Rusinkiewicz & Levoy 2001, "Efficient variants of
//! the ICP algorithm", doi:10.1109/IM.2001.924423).

use glam::{Affine3A, Vec3};

use crate::surfel::check_pose;
use crate::{OrganisedCloud, SurfelError, SurfelModel};

/// One surfel–point match.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Match {
    /// Index of the surfel in the model.
    pub surfel: usize,
    /// Slot index of the point in the organised cloud (`v * width + u`).
    pub point: usize,
}

/// Result of [`associate`], with diagnostics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Association {
    /// Matches, in increasing surfel order; each surfel and each point
    /// appears at most once.
    pub matches: Vec<Match>,
    /// Surfels that face the camera and project inside the image.
    pub visible: usize,
    /// Per pixel (row-major), the surfel that won the z-buffer, or `None`.
    pub owner: Vec<Option<u32>>,
}

impl Association {
    /// Whether cloud slot `point` is covered by a visible surfel (matched
    /// or not).
    pub fn is_covered(&self, point: usize) -> bool {
        self.owner.get(point).is_some_and(|o| o.is_some())
    }
}

/// Projective association, O(M) in the number of surfels (plus clearing a
/// width·height z-buffer).
///
/// Each surfel is placed in the camera frame with `camera_from_model`;
/// it is visible if its normal faces the camera along its view ray
/// (`n̂_c · 𝐯_c < 0`: the ray, not the optical axis, decides, which is
/// exact for a pinhole camera) and it projects inside the image. Its
/// pixel is the nearest pixel centre. A z-buffer keeps, per pixel, the
/// visible surfel with the smallest depth (ties to the lower index); the
/// winner is matched to the cloud point of that pixel when that point is
/// valid.
///
/// # Errors
/// [`SurfelError::InvalidPose`] if `camera_from_model` is not finite.
pub fn associate(
    model: &SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
) -> Result<Association, SurfelError> {
    check_pose(camera_from_model, "camera_from_model")?;
    let k = cloud.intrinsics();
    let (w, h) = (k.width as usize, k.height as usize);
    let mut depth = vec![f32::INFINITY; w * h];
    let mut owner: Vec<Option<u32>> = vec![None; w * h];
    // Pixel of each visible surfel, for the second pass.
    let mut pixel_of = vec![u32::MAX; model.len()];
    let mut visible = 0;
    for (i, (&p, &n)) in model.positions().iter().zip(model.normals()).enumerate() {
        let p_c = camera_from_model.transform_point3(p);
        let n_c = camera_from_model.transform_vector3(n);
        if !(n_c.dot(p_c) < 0.0) {
            continue;
        }
        let Some(px) = k.project(p_c) else { continue };
        if !k.contains(px) {
            continue;
        }
        let (u, v) = (px.x.round() as usize, px.y.round() as usize);
        if u >= w || v >= h {
            continue;
        }
        visible += 1;
        let pix = v * w + u;
        pixel_of[i] = pix as u32;
        if p_c.z < depth[pix] {
            depth[pix] = p_c.z;
            owner[pix] = Some(i as u32);
        }
    }
    let valid = cloud.valid();
    let matches = pixel_of
        .iter()
        .enumerate()
        .filter(|&(_, &pix)| pix != u32::MAX)
        .filter_map(|(i, &pix)| {
            let pix = pix as usize;
            (owner[pix] == Some(i as u32) && valid[pix]).then_some(Match {
                surfel: i,
                point: pix,
            })
        })
        .collect();
    Ok(Association {
        matches,
        visible,
        owner,
    })
}

/// Brute-force reference: for each surfel facing the camera (same test as
/// [`associate`]), the valid cloud point nearest to it in 3D, O(N·M).
/// For tests and benchmarks of [`associate`].
pub fn nearest_neighbours(
    model: &SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
) -> Result<Vec<Match>, SurfelError> {
    check_pose(camera_from_model, "camera_from_model")?;
    let valid: Vec<usize> = cloud.valid_indices().collect();
    let mut out = Vec::new();
    for (i, (&p, &n)) in model.positions().iter().zip(model.normals()).enumerate() {
        let p_c = camera_from_model.transform_point3(p);
        let n_c = camera_from_model.transform_vector3(n);
        if !(n_c.dot(p_c) < 0.0) {
            continue;
        }
        let best = valid.iter().copied().min_by(|&a, &b| {
            let da = cloud.points()[a].distance_squared(p_c);
            let db = cloud.points()[b].distance_squared(p_c);
            da.total_cmp(&db)
        });
        if let Some(point) = best {
            out.push(Match { surfel: i, point });
        }
    }
    Ok(out)
}

/// The view-ray direction (unit, camera frame) through a point, for signed
/// distances along the ray.
#[inline]
pub(crate) fn ray_direction(point_in_camera: Vec3) -> Vec3 {
    point_in_camera.try_normalize().unwrap_or(Vec3::Z)
}
