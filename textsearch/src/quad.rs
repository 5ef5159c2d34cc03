//! Quadrilaterals in an image: where text lies (thesis 7.3.1.3's `Q`).

/// A quadrilateral in image coordinates (pixels, x right, y down), corners
/// in order around it: `corners[0]` → `corners[1]` runs along the text line
/// (its reading direction up to a half turn), `corners[3]` is below
/// `corners[0]` in the line's own frame. The text detector makes
/// rectangles (rotated to the line); a quadrilateral from a projection of
/// one need not be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quad {
    /// The corners, pixels.
    pub corners: [[f32; 2]; 4],
}

impl Quad {
    /// The rectangle with centre `centre`, unit direction `along` of its
    /// length `length` and its height `height` across (pixels).
    pub fn from_frame(centre: [f32; 2], along: [f32; 2], length: f32, height: f32) -> Self {
        let (ux, uy) = (along[0], along[1]);
        // Across: the along vector turned a quarter towards +y (image down).
        let (vx, vy) = (-uy, ux);
        let (hl, hh) = (0.5 * length, 0.5 * height);
        let c = |a: f32, b: f32| [centre[0] + a * ux + b * vx, centre[1] + a * uy + b * vy];
        Self {
            corners: [c(-hl, -hh), c(hl, -hh), c(hl, hh), c(-hl, hh)],
        }
    }

    /// The mean of the corners, pixels.
    pub fn centre(&self) -> [f32; 2] {
        let s = self
            .corners
            .iter()
            .fold([0.0, 0.0], |a, c| [a[0] + c[0], a[1] + c[1]]);
        [0.25 * s[0], 0.25 * s[1]]
    }

    /// Mean length of the two sides along the line, pixels.
    pub fn length(&self) -> f32 {
        let [a, b, c, d] = self.corners;
        0.5 * (dist(a, b) + dist(d, c))
    }

    /// Mean length of the two sides across the line, pixels.
    pub fn height(&self) -> f32 {
        let [a, b, c, d] = self.corners;
        0.5 * (dist(a, d) + dist(b, c))
    }

    /// Direction of the line, radians in `(−π, π]` from image +x towards +y.
    pub fn angle(&self) -> f32 {
        let [a, b, c, d] = self.corners;
        let (dx, dy) = (b[0] - a[0] + c[0] - d[0], b[1] - a[1] + c[1] - d[1]);
        dy.atan2(dx)
    }

    /// Area, pixels² (shoelace formula).
    pub fn area(&self) -> f32 {
        let mut s = 0.0;
        for i in 0..4 {
            let (p, q) = (self.corners[i], self.corners[(i + 1) % 4]);
            s += p[0] * q[1] - q[0] * p[1];
        }
        0.5 * s.abs()
    }

    /// Whether `p` lies inside (or on) the quadrilateral, which must be
    /// convex.
    pub fn contains(&self, p: [f32; 2]) -> bool {
        let corners = self.corners.map(|c| c.map(f64::from));
        in_convex_polygon(&corners, p.map(f64::from))
    }

    /// Axis-aligned bounds `[x_min, y_min, x_max, y_max]`, pixels.
    pub fn bounds(&self) -> [f32; 4] {
        let mut b = [
            f32::INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NEG_INFINITY,
        ];
        for c in &self.corners {
            b[0] = b[0].min(c[0]);
            b[1] = b[1].min(c[1]);
            b[2] = b[2].max(c[0]);
            b[3] = b[3].max(c[1]);
        }
        b
    }

    /// The same quadrilateral read the other way round (turned a half turn):
    /// corners `[2, 3, 0, 1]`.
    pub fn turned(&self) -> Self {
        let [a, b, c, d] = self.corners;
        Self {
            corners: [c, d, a, b],
        }
    }

    /// Whether every corner is finite.
    pub fn is_finite(&self) -> bool {
        self.corners.iter().flatten().all(|v| v.is_finite())
    }
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Whether `p` is inside or on the convex polygon `vertices` (in order,
/// either way round); never for fewer than 3 vertices.
pub(crate) fn in_convex_polygon(vertices: &[[f64; 2]], p: [f64; 2]) -> bool {
    if vertices.len() < 3 {
        return false;
    }
    let mut sign = 0.0f64;
    for (i, a) in vertices.iter().enumerate() {
        let b = vertices[(i + 1) % vertices.len()];
        let cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
        if cross != 0.0 {
            if sign != 0.0 && cross.signum() != sign {
                return false;
            }
            sign = cross.signum();
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rotated_rectangle_has_its_size_angle_and_area() {
        let a = 30f32.to_radians();
        let q = Quad::from_frame([100.0, 50.0], [a.cos(), a.sin()], 40.0, 10.0);
        assert!((q.length() - 40.0).abs() < 1e-4 && (q.height() - 10.0).abs() < 1e-4);
        assert!((q.angle() - a).abs() < 1e-5);
        assert!((q.area() - 400.0).abs() < 1e-2);
        let c = q.centre();
        assert!((c[0] - 100.0).abs() < 1e-4 && (c[1] - 50.0).abs() < 1e-4);
        assert!(q.contains([100.0, 50.0]));
        assert!(q.contains([100.0 + 19.0 * a.cos(), 50.0 + 19.0 * a.sin()]));
        assert!(!q.contains([100.0 + 21.0 * a.cos(), 50.0 + 21.0 * a.sin()]));
        assert!(!q.contains([100.0 - 6.0 * a.sin(), 50.0 + 6.0 * a.cos()]));
        let t = q.turned();
        assert!((t.angle() - (a - std::f32::consts::PI)).abs() < 1e-5);
        // Below corner 0 in the line's frame: +y for an unrotated line.
        let h = Quad::from_frame([0.0, 0.0], [1.0, 0.0], 4.0, 2.0);
        assert_eq!(
            h.corners,
            [[-2.0, -1.0], [2.0, -1.0], [2.0, 1.0], [-2.0, 1.0]]
        );
    }

    #[test]
    fn points_inside_a_convex_hull_either_way_round() {
        let square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        let mut reversed = square;
        reversed.reverse();
        for hull in [&square[..], &reversed[..]] {
            assert!(in_convex_polygon(hull, [5.0, 5.0]));
            assert!(in_convex_polygon(hull, [10.0, 3.0]), "on an edge");
            assert!(!in_convex_polygon(hull, [11.0, 5.0]));
            assert!(!in_convex_polygon(hull, [-0.1, -0.1]));
        }
        assert!(!in_convex_polygon(&square[..2], [5.0, 0.0]));
    }
}
