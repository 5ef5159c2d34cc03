//! # The box outline from an image (thesis 6.4.4)
//!
//! The box lies opened and flattened on a background of one solid colour,
//! seen by a calibrated camera whose image plane is parallel to it. The
//! thesis thresholds the box off the background, applies a Canny filter to
//! the binary mask and follows the outline's contour (Suzuki & Abe 1985),
//! rejecting boxes for which more than one contour is found; the contour
//! pixels become the edge points, converted from pixels to metres with the
//! focal length.
//!
//! [`extract_outline`] does the same with `imageproc`, with these choices:
//!
//! 1. *Threshold.* The background colour is the per-channel median of a
//!    strip along the image border (the box must not touch the border:
//!    [`BoxModelError::OutlineTouchesBorder`]); every pixel's RGB distance
//!    to it is thresholded by Otsu's method (or a fixed level), and the mask
//!    is cleaned by a morphological opening and closing.
//! 2. *Contours.* Suzuki–Abe border following (`imageproc::contours`)
//!    directly on the mask, which is what a Canny filter of a binary mask
//!    prepares and which also labels hole borders. More than one outer
//!    contour larger than [`OutlineConfig::min_area_px`] is
//!    [`BoxModelError::SeveralContours`]; a hole border inside the box
//!    larger than that is [`BoxModelError::OutlineHasHole`] (the model of
//!    6.4.1 is simply connected).
//! 3. *Polygon.* The contour (the centres of the box's border pixels) is
//!    simplified by Douglas–Peucker (`imageproc::geometry`) to
//!    [`OutlineConfig::simplify_px`]; a least-squares line is fitted to the
//!    contour pixels of each side and the corners are where neighbouring
//!    lines meet, then moved half a pixel outwards to the border between box
//!    and background pixels. Beyond the thesis's one edge point per contour
//!    pixel: straight sides are placed to a fraction of a pixel and stay
//!    straight, so edge normals are not quantised to the 8 pixel
//!    directions; [`crate::model::BoxModel::from_polygon`] then places edge
//!    points along the polygon at its spacing.
//! 4. *Metres.* Each vertex's viewing ray is intersected with the table
//!    plane `z = 0` of `camera_from_table` (more general than dividing by
//!    the focal length: the camera may be slightly tilted).
//!
//! ```
//! use amb_boxmodel::outline::{extract_outline, OutlineConfig};
//! use amb_hw::Intrinsics;
//! use glam::{DAffine3, DVec3};
//! // A camera 0.6 m above the table, looking straight down; a 200x120 px
//! // light rectangle on a dark background.
//! let k = Intrinsics::kinect_v1();
//! let mut image = image::RgbImage::from_pixel(k.width, k.height, image::Rgb([40, 70, 50]));
//! for v in 180..300 {
//!     for u in 220..420 {
//!         image.put_pixel(u, v, image::Rgb([200, 170, 120]));
//!     }
//! }
//! let camera_from_table = DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.6))
//!     * DAffine3::from_rotation_x(std::f64::consts::PI);
//! let outline = extract_outline(&image, &k, &camera_from_table, &OutlineConfig::default())?;
//! assert_eq!(outline.polygon_px.len(), 4);
//! // 200 px at 0.6 m with f = 525 px is 0.2286 m.
//! let width = outline.polygon_m.iter().map(|p| p.x).fold(f64::MIN, f64::max)
//!     - outline.polygon_m.iter().map(|p| p.x).fold(f64::MAX, f64::min);
//! assert!((width - 200.0 * 0.6 / 525.0).abs() < 1e-3);
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```

use amb_hw::Intrinsics;
use glam::{DAffine3, DVec2, DVec3};
use image::{GrayImage, Luma, RgbImage};
use imageproc::contours::{BorderType, find_contours};
use imageproc::distance_transform::Norm;
use imageproc::geometry::{approximate_polygon_dp, contour_area};
use imageproc::point::Point;

use crate::BoxModelError;
use crate::geom::{fit_line, signed_area};

/// Settings of [`extract_outline`].
#[derive(Debug, Clone, PartialEq)]
pub struct OutlineConfig {
    /// Width of the image-border strip whose median colour is the
    /// background (pixels).
    pub border_px: u32,
    /// Threshold on the RGB distance to the background colour (0–255
    /// scale); `None` chooses it by Otsu's method.
    pub threshold: Option<u8>,
    /// Radius of the opening and closing that clean the mask (pixels, L∞);
    /// 0 skips them.
    pub clean_radius_px: u8,
    /// Regions and holes smaller than this are noise (pixels²).
    pub min_area_px: f64,
    /// Douglas–Peucker tolerance of the outline polygon (pixels).
    pub simplify_px: f64,
}

impl Default for OutlineConfig {
    fn default() -> Self {
        Self {
            border_px: 4,
            threshold: None,
            clean_radius_px: 1,
            min_area_px: 200.0,
            simplify_px: 1.5,
        }
    }
}

/// The outline [`extract_outline`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Outline {
    /// The outline polygon in the table frame (m, `z = 0` dropped), in the
    /// order the contour was followed; feed it to
    /// [`BoxModel::from_polygon`](crate::model::BoxModel::from_polygon).
    pub polygon_m: Vec<DVec2>,
    /// The same vertices in the image (pixels, continuous coordinates: the
    /// top-left pixel covers `[0, 1)²`).
    pub polygon_px: Vec<DVec2>,
    /// The box mask (255 = box).
    pub mask: GrayImage,
    /// The background colour found (RGB).
    pub background: [u8; 3],
    /// The threshold used (RGB distance, 0–255).
    pub threshold: u8,
    /// Area of the outline polygon (m²).
    pub area_m2: f64,
}

/// Finds the outline of a flat box lying on a single-colour table (see the
/// module docs; thesis 6.4.4).
///
/// # Arguments
/// - `image`: the colour image, rectified, `intrinsics.width` ×
///   `intrinsics.height`.
/// - `camera_from_table`: pose of the table frame (table plane `z = 0`) in
///   the camera frame (m).
///
/// # Errors
/// [`BoxModelError::EmptyImage`] for an image with no pixels or not the
/// intrinsics' size; [`BoxModelError::InvalidOutlineConfig`];
/// [`BoxModelError::NoBoxFound`] when nothing stands out from the
/// background; [`BoxModelError::OutlineTouchesBorder`];
/// [`BoxModelError::SeveralContours`]; [`BoxModelError::OutlineHasHole`];
/// [`BoxModelError::RayMissesTable`] when a vertex's ray does not meet the
/// table in front of the camera.
pub fn extract_outline(
    image: &RgbImage,
    intrinsics: &Intrinsics,
    camera_from_table: &DAffine3,
    config: &OutlineConfig,
) -> Result<Outline, BoxModelError> {
    let (w, h) = image.dimensions();
    if w == 0 || h == 0 || w != intrinsics.width || h != intrinsics.height {
        return Err(BoxModelError::EmptyImage {
            width: w,
            height: h,
            expected_width: intrinsics.width,
            expected_height: intrinsics.height,
        });
    }
    validate(config, w, h)?;
    let background = border_median(image, config.border_px);
    let distance = GrayImage::from_fn(w, h, |u, v| {
        let p = image.get_pixel(u, v).0;
        let d2: f32 = (0..3)
            .map(|c| (p[c] as f32 - background[c] as f32).powi(2))
            .sum();
        Luma([d2.sqrt().min(255.0) as u8])
    });
    let threshold = config
        .threshold
        .unwrap_or_else(|| imageproc::contrast::otsu_level(&distance));
    let mut mask = imageproc::contrast::threshold(
        &distance,
        threshold,
        imageproc::contrast::ThresholdType::Binary,
    );
    if config.clean_radius_px > 0 {
        mask = imageproc::morphology::open(&mask, Norm::LInf, config.clean_radius_px);
        mask = imageproc::morphology::close(&mask, Norm::LInf, config.clean_radius_px);
    }
    let contours = find_contours::<i32>(&mask);
    let big: Vec<usize> = (0..contours.len())
        .filter(|&i| {
            contours[i].border_type == BorderType::Outer
                && region_area(&contours[i].points) >= config.min_area_px
        })
        .collect();
    let outer = match big.as_slice() {
        [] => {
            return Err(BoxModelError::NoBoxFound {
                threshold,
                min_area_px: config.min_area_px,
            });
        }
        [one] => *one,
        many => {
            return Err(BoxModelError::SeveralContours {
                count: many.len(),
                min_area_px: config.min_area_px,
            });
        }
    };
    if let Some(hole) = contours.iter().find(|c| {
        c.border_type == BorderType::Hole
            && c.parent == Some(outer)
            && hole_area(&c.points) >= config.min_area_px
    }) {
        return Err(BoxModelError::OutlineHasHole {
            area_px: hole_area(&hole.points),
        });
    }
    let points = &contours[outer].points;
    let b = config.border_px as i32;
    if points
        .iter()
        .any(|p| p.x < b || p.y < b || p.x >= w as i32 - b || p.y >= h as i32 - b)
    {
        return Err(BoxModelError::OutlineTouchesBorder {
            border_px: config.border_px,
        });
    }
    let coarse = offset_outwards(&fit_sides(points, config.simplify_px), 0.5);
    let polygon_px = refine_subpixel(&coarse, &distance);
    let table_from_camera = camera_from_table.inverse();
    let polygon_m = polygon_px
        .iter()
        .map(|p| {
            let ray = DVec3::new(
                (p.x - intrinsics.cx as f64) / intrinsics.fx as f64,
                (p.y - intrinsics.cy as f64) / intrinsics.fy as f64,
                1.0,
            );
            let origin = table_from_camera.translation;
            let dir = table_from_camera.transform_vector3(ray);
            let t = -origin.z / dir.z;
            if !(t.is_finite() && t > 0.0) {
                return Err(BoxModelError::RayMissesTable { u: p.x, v: p.y });
            }
            let hit = origin + t * dir;
            Ok(DVec2::new(hit.x, hit.y))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let area_m2 = signed_area(&polygon_m).abs();
    Ok(Outline {
        polygon_m,
        polygon_px,
        mask,
        background,
        threshold,
        area_m2,
    })
}

fn validate(config: &OutlineConfig, w: u32, h: u32) -> Result<(), BoxModelError> {
    let bad = |field: &'static str, value: f64, reason: &'static str| {
        Err(BoxModelError::InvalidOutlineConfig {
            field,
            value,
            reason,
        })
    };
    if config.border_px == 0 || 2 * config.border_px >= w.min(h) {
        return bad(
            "border_px",
            config.border_px as f64,
            "must be ≥ 1 and leave an interior",
        );
    }
    if !(config.min_area_px.is_finite() && config.min_area_px >= 0.0) {
        return bad("min_area_px", config.min_area_px, "must be finite and ≥ 0");
    }
    if !(config.simplify_px.is_finite() && config.simplify_px > 0.0) {
        return bad("simplify_px", config.simplify_px, "must be finite and > 0");
    }
    Ok(())
}

/// Per-channel median of the pixels within `border` of the image edge.
fn border_median(image: &RgbImage, border: u32) -> [u8; 3] {
    let (w, h) = image.dimensions();
    let mut hist = [[0u32; 256]; 3];
    let mut count = 0u32;
    for (u, v, p) in image.enumerate_pixels() {
        if u < border || v < border || u >= w - border || v >= h - border {
            for c in 0..3 {
                hist[c][p.0[c] as usize] += 1;
            }
            count += 1;
        }
    }
    let mut out = [0u8; 3];
    for c in 0..3 {
        let mut acc = 0;
        for (level, &n) in hist[c].iter().enumerate() {
            acc += n;
            if 2 * acc >= count {
                out[c] = level as u8;
                break;
            }
        }
    }
    out
}

/// Area covered by the pixels of a region whose outer border is `points`
/// (pixel centres): the polygon's area plus the half-pixel rim.
fn region_area(points: &[Point<i32>]) -> f64 {
    contour_area(points).abs() + 0.5 * perimeter(points) + 1.0
}

/// Area of the background region inside a hole border of pixel centres
/// (the border pixels belong to the box).
fn hole_area(points: &[Point<i32>]) -> f64 {
    (contour_area(points).abs() - 0.5 * perimeter(points)).max(0.0)
}

fn perimeter(points: &[Point<i32>]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            (((a.x - b.x).pow(2) + (a.y - b.y).pow(2)) as f64).sqrt()
        })
        .sum()
}

/// The polygon of a closed contour of pixel centres: Douglas–Peucker
/// corners (`imageproc`), then a least-squares line through the contour
/// points of each side (2 px from its ends left out) and the corners where
/// neighbouring lines meet, which places straight sides to a fraction of a
/// pixel. Neighbouring sides within 3° of each other whose shared corner
/// lies within `tolerance` of both lines are one side (a noise bump).
fn fit_sides(points: &[Point<i32>], tolerance: f64) -> Vec<DVec2> {
    let centre = |p: &Point<i32>| DVec2::new(p.x as f64 + 0.5, p.y as f64 + 0.5);
    let n = points.len();
    let corners = approximate_polygon_dp(points, tolerance, true);
    // Contour index of each corner, in contour order.
    let mut idx: Vec<usize> = Vec::with_capacity(corners.len());
    let mut from = 0;
    for c in &corners {
        match (from..n).chain(0..from).find(|&i| points[i] == *c) {
            Some(i) => {
                idx.push(i);
                from = i;
            }
            None => return corners.iter().map(centre).collect(),
        }
    }
    idx.dedup();
    if idx.len() < 3 {
        return corners.iter().map(centre).collect();
    }
    // Line (point, unit direction) through the contour points of side i,
    // from corner i to corner i + 1.
    let line = |a: usize, b: usize| -> Option<(DVec2, DVec2)> {
        let len = (b + n - a) % n;
        let pts: Vec<DVec2> = (0..=len).map(|t| centre(&points[(a + t) % n])).collect();
        let (pa, pb) = (pts[0], pts[len]);
        let inner: Vec<DVec2> = pts
            .iter()
            .copied()
            .filter(|p| p.distance(pa) > 2.0 && p.distance(pb) > 2.0)
            .collect();
        let use_pts = if inner.len() >= 3 { inner } else { pts };
        // Along the side's direction of travel.
        let (mean, dir) = fit_line(&use_pts, pb - pa)?;
        (dir.is_finite() && (pb - pa).length() > 0.0).then_some((mean, dir))
    };
    loop {
        let m = idx.len();
        let lines: Vec<Option<(DVec2, DVec2)>> =
            (0..m).map(|i| line(idx[i], idx[(i + 1) % m])).collect();
        // Merge the first pair of nearly collinear sides, if any.
        let merge = (0..m).find(|&i| {
            let (prev, next) = (lines[(i + m - 1) % m], lines[i]);
            match (prev, next) {
                (Some((p0, d0)), Some((p1, d1))) => {
                    let c = centre(&points[idx[i]]);
                    d0.perp_dot(d1).abs() < 3f64.to_radians().sin()
                        && d0.dot(d1) > 0.0
                        && d0.perp_dot(c - p0).abs() <= tolerance
                        && d1.perp_dot(c - p1).abs() <= tolerance
                }
                _ => false,
            }
        });
        if let Some(i) = merge
            && m > 3
        {
            idx.remove(i);
            continue;
        }
        return (0..m)
            .map(|i| {
                let dp = centre(&points[idx[i]]);
                match (lines[(i + m - 1) % m], lines[i]) {
                    (Some((p0, d0)), Some((p1, d1))) if d0.perp_dot(d1).abs() > 0.2 => {
                        // p0 + s d0 = p1 + t d1.
                        let s = (p1 - p0).perp_dot(d1) / d0.perp_dot(d1);
                        let x = p0 + s * d0;
                        // A corner far from the contour's own is a bad fit.
                        if x.distance(dp) <= 3.0 { x } else { dp }
                    }
                    _ => dp,
                }
            })
            .collect();
    }
}

/// Places each side of `polygon` (pixels, from [`fit_sides`]) to a
/// fraction of a pixel: across the side, every pixel along it, the RGB
/// distance to the background (`distance`, linear in the box's coverage of
/// a pixel for an anti-aliased edge) is sampled bilinearly and the point
/// where it crosses halfway between its values 3 px inside and 3 px
/// outside is an edge point; a least-squares line through them is the side,
/// and the corners are where neighbouring sides meet. A side with fewer
/// than 4 edge points, or a corner that would move more than 1.5 px, keeps
/// the coarse one.
fn refine_subpixel(polygon: &[DVec2], distance: &GrayImage) -> Vec<DVec2> {
    let m = polygon.len();
    let sign = if signed_area(polygon) > 0.0 {
        1.0
    } else {
        -1.0
    };
    let (w, h) = distance.dimensions();
    // Bilinear sample at continuous coordinates (pixel centres at +0.5).
    let sample = |p: DVec2| -> Option<f64> {
        let (x, y) = (p.x - 0.5, p.y - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= w as f64 || y0 + 1.0 >= h as f64 {
            return None;
        }
        let (fx, fy) = (x - x0, y - y0);
        let g = |u: f64, v: f64| distance.get_pixel(u as u32, v as u32).0[0] as f64;
        Some(
            (1.0 - fy) * ((1.0 - fx) * g(x0, y0) + fx * g(x0 + 1.0, y0))
                + fy * ((1.0 - fx) * g(x0, y0 + 1.0) + fx * g(x0 + 1.0, y0 + 1.0)),
        )
    };
    let lines: Vec<Option<(DVec2, DVec2)>> = (0..m)
        .map(|i| {
            let (a, b) = (polygon[i], polygon[(i + 1) % m]);
            let len = a.distance(b);
            let dir = (b - a) / len;
            let out = sign * DVec2::new(dir.y, -dir.x);
            let mut edge = Vec::new();
            let mut t = 3.0;
            while t <= len - 3.0 {
                let base = a + t * dir;
                t += 1.0;
                let (Some(inside), Some(outside)) =
                    (sample(base - 3.0 * out), sample(base + 3.0 * out))
                else {
                    continue;
                };
                if inside - outside < 20.0 {
                    continue; // no contrast here (an occluder, glare)
                }
                let level = 0.5 * (inside + outside);
                // First crossing from inside to outside, 0.25 px steps.
                let mut prev = (-2.5, inside);
                let mut found = None;
                let mut s = -2.25;
                while s <= 2.5 {
                    let Some(v) = sample(base + s * out) else {
                        break;
                    };
                    if prev.1 >= level && v < level {
                        let f = (prev.1 - level) / (prev.1 - v);
                        found = Some(prev.0 + f * (s - prev.0));
                        break;
                    }
                    prev = (s, v);
                    s += 0.25;
                }
                if let Some(s) = found {
                    edge.push(base + s * out);
                }
            }
            if edge.len() < 4 {
                return None;
            }
            fit_line(&edge, dir)
        })
        .collect();
    (0..m)
        .map(|i| match (lines[(i + m - 1) % m], lines[i]) {
            (Some((p0, d0)), Some((p1, d1))) if d0.perp_dot(d1).abs() > 0.2 => {
                let s = (p1 - p0).perp_dot(d1) / d0.perp_dot(d1);
                let x = p0 + s * d0;
                if x.distance(polygon[i]) <= 1.5 {
                    x
                } else {
                    polygon[i]
                }
            }
            _ => polygon[i],
        })
        .collect()
}

/// Moves each vertex of a closed polygon by `d` outwards (mitred: both
/// adjacent sides move by `d`), whichever its orientation.
fn offset_outwards(p: &[DVec2], d: f64) -> Vec<DVec2> {
    let n = p.len();
    if n < 3 {
        return p.to_vec();
    }
    // In image coordinates (y down) a positive shoelace area is clockwise
    // on screen; the outward normal of side a→b is then (−dy, dx)·sign.
    let sign = if signed_area(p) > 0.0 { 1.0 } else { -1.0 };
    let normal = |a: DVec2, b: DVec2| {
        let t = (b - a).normalize_or_zero();
        sign * DVec2::new(t.y, -t.x)
    };
    (0..n)
        .map(|i| {
            let prev = p[(i + n - 1) % n];
            let next = p[(i + 1) % n];
            let (n1, n2) = (normal(prev, p[i]), normal(p[i], next));
            let denom = 1.0 + n1.dot(n2);
            if denom < 1e-6 {
                // A hairpin: push along one normal only.
                p[i] + d * n1
            } else {
                p[i] + d * (n1 + n2) / denom
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_grows_by_half_a_pixel_on_every_side_in_either_orientation() {
        let square = [
            DVec2::new(0.0, 0.0),
            DVec2::new(10.0, 0.0),
            DVec2::new(10.0, 10.0),
            DVec2::new(0.0, 10.0),
        ];
        for poly in [square.to_vec(), square.iter().rev().copied().collect()] {
            let out = offset_outwards(&poly, 0.5);
            assert!((signed_area(&out).abs() - 121.0).abs() < 1e-9, "{out:?}");
        }
    }
}
