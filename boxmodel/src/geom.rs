//! Plane geometry shared by the modules (m or pixels alike).

use glam::DVec2;

/// Shoelace area: positive for counter-clockwise about +z (in image
/// coordinates, y down, clockwise on screen).
pub(crate) fn signed_area(p: &[DVec2]) -> f64 {
    let n = p.len();
    0.5 * (0..n).map(|i| p[i].perp_dot(p[(i + 1) % n])).sum::<f64>()
}

/// Even-odd crossing test (points on the boundary may go either way).
pub(crate) fn point_in_polygon(q: DVec2, poly: &[DVec2]) -> bool {
    let n = poly.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.y > q.y) != (b.y > q.y) {
            let x = a.x + (q.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if q.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Distance from `p` to the segment `a`–`b`.
pub(crate) fn point_segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + t * ab)
}

/// Total-least-squares line through `points`: their mean and the unit
/// principal direction, turned to point along `towards`. `None` for no
/// points.
pub(crate) fn fit_line(points: &[DVec2], towards: DVec2) -> Option<(DVec2, DVec2)> {
    if points.is_empty() {
        return None;
    }
    let mean = points.iter().copied().sum::<DVec2>() / points.len() as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let q = *p - mean;
        sxx += q.x * q.x;
        sxy += q.x * q.y;
        syy += q.y * q.y;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let dir = DVec2::new(angle.cos(), angle.sin());
    Some((mean, if dir.dot(towards) < 0.0 { -dir } else { dir }))
}

/// Whether segments `a0–a1` and `b0–b1` cross at a point inside both
/// (touching at an end does not count).
pub(crate) fn segments_cross(a0: DVec2, a1: DVec2, b0: DVec2, b1: DVec2) -> bool {
    let d1 = (a1 - a0).perp_dot(b0 - a0);
    let d2 = (a1 - a0).perp_dot(b1 - a0);
    let d3 = (b1 - b0).perp_dot(a0 - b0);
    let d4 = (b1 - b0).perp_dot(a1 - b0);
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_through_collinear_points_and_a_square_inside_out() {
        let pts: Vec<DVec2> = (0..5)
            .map(|i| DVec2::new(1.0 + i as f64, 2.0 * i as f64))
            .collect();
        let (c, d) = fit_line(&pts, DVec2::new(-1.0, -1.0)).unwrap();
        assert!((c - DVec2::new(3.0, 4.0)).length() < 1e-12);
        assert!((d - -DVec2::new(1.0, 2.0).normalize()).length() < 1e-12);
        assert!(fit_line(&[], DVec2::X).is_none());
        let sq = [DVec2::ZERO, DVec2::X, DVec2::ONE, DVec2::Y];
        assert_eq!(signed_area(&sq), 1.0);
        assert!(
            point_in_polygon(DVec2::splat(0.5), &sq) && !point_in_polygon(DVec2::splat(1.5), &sq)
        );
        assert_eq!(
            point_segment_distance(DVec2::new(0.5, 2.0), DVec2::ZERO, DVec2::X),
            2.0
        );
    }

    #[test]
    fn segments_cross_only_inside_both() {
        let (a, b) = (DVec2::new(0.0, 0.0), DVec2::new(1.0, 1.0));
        assert!(segments_cross(
            a,
            b,
            DVec2::new(0.0, 1.0),
            DVec2::new(1.0, 0.0)
        ));
        // Touching at an end, or apart: no.
        assert!(!segments_cross(
            a,
            b,
            DVec2::new(1.0, 1.0),
            DVec2::new(2.0, 0.0)
        ));
        assert!(!segments_cross(
            a,
            b,
            DVec2::new(2.0, 0.0),
            DVec2::new(3.0, 1.0)
        ));
    }
}
