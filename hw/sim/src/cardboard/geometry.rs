//! The card's faces, computed by the simulator itself from a [`BoxSpec`]:
//! the outline cut along every true hinge (thesis 6.4.1: L hinges make
//! L + 1 faces), the faces' adjacency tree, and their triangulation for the
//! rasteriser.
//!
//! This code deliberately shares nothing with `amb-boxmodel` (DESIGN.md:
//! the simulator and the estimator it checks must not share a bug).
//!
//! Triangulation is ear clipping written here rather than the `spade`
//! crate: faces have tens of vertices at most, are simple polygons whose
//! only awkward feature is collinear vertices where hinge ends split an
//! outline edge, and O(n³) on 30 vertices is microseconds, once per box.

use glam::{DVec2, Vec3};

use super::spec::{BoxSpec, BoxSpecError, ON_OUTLINE_TOLERANCE};
use crate::mesh::TriMesh;

/// Signed area of a polygon, m²: positive for counter-clockwise vertices
/// (x right, y up).
pub fn polygon_area(p: &[DVec2]) -> f64 {
    let n = p.len();
    0.5 * (0..n).map(|i| p[i].perp_dot(p[(i + 1) % n])).sum::<f64>()
}

/// Area centroid of a polygon (either winding); the vertex mean for a
/// polygon without area.
pub fn polygon_centroid(p: &[DVec2]) -> DVec2 {
    let n = p.len();
    let a = polygon_area(p);
    if a.abs() < 1e-15 {
        return p.iter().copied().sum::<DVec2>() / n.max(1) as f64;
    }
    let mut c = DVec2::ZERO;
    for i in 0..n {
        let (p0, p1) = (p[i], p[(i + 1) % n]);
        c += (p0 + p1) * p0.perp_dot(p1);
    }
    c / (6.0 * a)
}

/// Whether `q` is inside polygon `poly` (even-odd rule; points exactly on
/// the boundary may go either way).
pub fn point_in_polygon(q: DVec2, poly: &[DVec2]) -> bool {
    let n = poly.len();
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (pi, pj) = (poly[i], poly[j]);
        if (pi.y > q.y) != (pj.y > q.y) {
            let x = pj.x + (q.y - pj.y) / (pi.y - pj.y) * (pi.x - pj.x);
            if q.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Distance from `p` to segment `a`–`b`, metres.
pub fn point_segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    p.distance(closest_on_segment(p, a, b))
}

/// The point of segment `a`–`b` nearest to `p`.
pub fn closest_on_segment(p: DVec2, a: DVec2, b: DVec2) -> DVec2 {
    let d = b - a;
    let l2 = d.length_squared();
    if l2 == 0.0 {
        return a;
    }
    a + d * ((p - a).dot(d) / l2).clamp(0.0, 1.0)
}

/// Whether segments `a0`–`a1` and `b0`–`b1` cross at one point interior to
/// both (touching at an end or collinear overlap is not a proper crossing).
pub fn segments_intersect_properly(a0: DVec2, a1: DVec2, b0: DVec2, b1: DVec2) -> bool {
    let orient = |p: DVec2, q: DVec2, r: DVec2| {
        let v = (q - p).perp_dot(r - p);
        let scale = (q - p).length() * (r - p).length();
        if v.abs() <= 1e-12 * scale {
            0
        } else {
            v.signum() as i32
        }
    };
    let (d1, d2) = (orient(a0, a1, b0), orient(a0, a1, b1));
    let (d3, d4) = (orient(b0, b1, a0), orient(b0, b1, a1));
    d1 * d2 < 0 && d3 * d4 < 0
}

/// Triangulates a simple polygon by ear clipping. Returns index triples
/// into `poly`, each counter-clockwise whatever the polygon's winding;
/// degenerate (collinear) vertices are clipped without a triangle.
pub fn triangulate(poly: &[DVec2]) -> Vec<[usize; 3]> {
    let n = poly.len();
    let mut idx: Vec<usize> = (0..n).collect();
    if polygon_area(poly) < 0.0 {
        idx.reverse();
    }
    let cross = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    let scale = poly
        .iter()
        .fold(0.0f64, |m, p| m.max(p.abs().max_element()))
        .max(1e-6);
    let eps = 1e-12 * scale * scale;
    let mut out = Vec::with_capacity(n.saturating_sub(2));
    while idx.len() > 3 {
        let m = idx.len();
        let mut clipped = false;
        // A real ear first.
        for k in 0..m {
            let (ip, ic, inx) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
            let (a, b, c) = (poly[ip], poly[ic], poly[inx]);
            if cross(a, b, c) <= eps {
                continue;
            }
            let blocked = idx.iter().any(|&j| {
                if j == ip || j == ic || j == inx {
                    return false;
                }
                let p = poly[j];
                if p == a || p == b || p == c {
                    return false;
                }
                cross(a, b, p) >= -eps && cross(b, c, p) >= -eps && cross(c, a, p) >= -eps
            });
            if !blocked {
                out.push([ip, ic, inx]);
                idx.remove(k);
                clipped = true;
                break;
            }
        }
        if clipped {
            continue;
        }
        // No ear: drop a collinear vertex (no area lost), or as a last
        // resort the most convex vertex (never reached on a simple polygon).
        let k = (0..m)
            .find(|&k| {
                let (a, b, c) = (
                    poly[idx[(k + m - 1) % m]],
                    poly[idx[k]],
                    poly[idx[(k + 1) % m]],
                );
                cross(a, b, c).abs() <= eps
            })
            .unwrap_or_else(|| {
                (0..m)
                    .max_by(|&x, &y| {
                        let c = |k: usize| {
                            cross(
                                poly[idx[(k + m - 1) % m]],
                                poly[idx[k]],
                                poly[idx[(k + 1) % m]],
                            )
                        };
                        c(x).total_cmp(&c(y))
                    })
                    .unwrap_or(0)
            });
        let (a, b, c) = (
            poly[idx[(k + m - 1) % m]],
            poly[idx[k]],
            poly[idx[(k + 1) % m]],
        );
        if cross(a, b, c) > eps {
            out.push([idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]]);
        }
        idx.remove(k);
    }
    if idx.len() == 3 && cross(poly[idx[0]], poly[idx[1]], poly[idx[2]]) > eps {
        out.push([idx[0], idx[1], idx[2]]);
    }
    out
}

/// One face of the card: a simple polygon bounded by outline edges and
/// hinges.
#[derive(Clone, Debug, PartialEq)]
pub struct Face {
    /// Vertices, card frame (metres), counter-clockwise seen from the
    /// printed side (+z).
    pub polygon: Vec<DVec2>,
    /// Area, m².
    pub area: f64,
    /// Area centroid, card frame, metres.
    pub centroid: DVec2,
    /// Hinges on this face's boundary (indices into [`CardGeometry::hinges`]).
    pub hinges: Vec<usize>,
}

/// A true hinge as the simulator uses it.
#[derive(Clone, Debug, PartialEq)]
pub struct Hinge {
    /// First end (snapped onto the outline), card frame, metres.
    pub a: DVec2,
    /// Second end, card frame, metres.
    pub b: DVec2,
    /// The face to the left of `a → b` (seen from +z) and the face to its
    /// right.
    pub faces: [usize; 2],
}

impl Hinge {
    /// The face across this hinge from `face`, or `None` if `face` does
    /// not border it.
    pub fn other(&self, face: usize) -> Option<usize> {
        if self.faces[0] == face {
            Some(self.faces[1])
        } else if self.faces[1] == face {
            Some(self.faces[0])
        } else {
            None
        }
    }
}

/// The card cut into faces along its true hinges.
#[derive(Clone, Debug, PartialEq)]
pub struct CardGeometry {
    /// Outline, card frame, counter-clockwise.
    pub outline: Vec<DVec2>,
    /// Faces; `hinges.len() + 1` of them.
    pub faces: Vec<Face>,
    /// Hinges in the order of [`BoxSpec::hinges`].
    pub hinges: Vec<Hinge>,
}

/// How a face hangs off the root of the face tree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TreeLink {
    /// The neighbouring face nearer the root.
    pub parent: usize,
    /// The hinge between them.
    pub hinge: usize,
}

impl CardGeometry {
    /// Cuts a spec's outline along its hinges. The spec is validated first.
    pub fn new(spec: &BoxSpec) -> Result<Self, BoxSpecError> {
        spec.validate()?;
        let mut outline = spec.outline_points();
        if polygon_area(&outline) < 0.0 {
            outline.reverse();
        }
        let n = outline.len();
        // Every hinge end becomes an outline vertex.
        let mut verts: Vec<DVec2> = outline.clone();
        let mut boundary: Vec<usize> = (0..n).collect();
        let mut ends = Vec::with_capacity(spec.hinges.len());
        for h in &spec.hinges {
            let mut pair = [0usize; 2];
            for (e, p) in [h.a, h.b].into_iter().enumerate() {
                pair[e] = insert_on_boundary(DVec2::from_array(p), &mut verts, &mut boundary);
            }
            ends.push(pair);
        }
        let outline_full: Vec<DVec2> = boundary.iter().map(|&i| verts[i]).collect();
        // Split faces one hinge at a time (order does not matter: hinges
        // do not cross, so each lies inside exactly one current face).
        let mut faces: Vec<Vec<usize>> = vec![boundary];
        for (hi, &[ia, ib]) in ends.iter().enumerate() {
            let mid = verts[ia].lerp(verts[ib], 0.5);
            let found = faces.iter().position(|f| {
                f.contains(&ia) && f.contains(&ib) && {
                    let poly: Vec<DVec2> = f.iter().map(|&i| verts[i]).collect();
                    point_in_polygon(mid, &poly)
                }
            });
            let Some(fi) = found else {
                return Err(BoxSpecError::HingeOutside { hinge: hi });
            };
            let f = faces.swap_remove(fi);
            let pa = f.iter().position(|&i| i == ia).unwrap_or(0);
            let pb = f.iter().position(|&i| i == ib).unwrap_or(0);
            let (lo, hi_) = (pa.min(pb), pa.max(pb));
            let first: Vec<usize> = f[lo..=hi_].to_vec();
            let second: Vec<usize> = f[hi_..].iter().chain(&f[..=lo]).copied().collect();
            if first.len() < 3 || second.len() < 3 {
                return Err(BoxSpecError::HingeOutside { hinge: hi });
            }
            faces.push(first);
            faces.push(second);
        }
        // Hinge sides: the face with a → b as a boundary edge is on its left.
        let edge_in = |f: &[usize], p: usize, q: usize| {
            let m = f.len();
            (0..m).any(|k| f[k] == p && f[(k + 1) % m] == q)
        };
        let mut hinges = Vec::with_capacity(ends.len());
        for (hi, &[ia, ib]) in ends.iter().enumerate() {
            let left = faces.iter().position(|f| edge_in(f, ia, ib));
            let right = faces.iter().position(|f| edge_in(f, ib, ia));
            let (Some(left), Some(right)) = (left, right) else {
                return Err(BoxSpecError::HingeOutside { hinge: hi });
            };
            hinges.push(Hinge {
                a: verts[ia],
                b: verts[ib],
                faces: [left, right],
            });
        }
        let faces = faces
            .iter()
            .enumerate()
            .map(|(fi, f)| {
                let polygon: Vec<DVec2> = f.iter().map(|&i| verts[i]).collect();
                Face {
                    area: polygon_area(&polygon),
                    centroid: polygon_centroid(&polygon),
                    polygon,
                    hinges: (0..hinges.len())
                        .filter(|&h| hinges[h].faces.contains(&fi))
                        .collect(),
                }
            })
            .collect();
        Ok(Self {
            outline: outline_full,
            faces,
            hinges,
        })
    }

    /// The face containing card-frame point `p`, or `None` outside the card.
    pub fn face_at(&self, p: DVec2) -> Option<usize> {
        self.faces
            .iter()
            .position(|f| point_in_polygon(p, &f.polygon))
    }

    /// Whether card-frame point `p` is on the card.
    pub fn contains(&self, p: DVec2) -> bool {
        point_in_polygon(p, &self.outline)
    }

    /// The face of largest area (the one that stays down when nothing
    /// holds the card).
    pub fn largest_face(&self) -> usize {
        (0..self.faces.len())
            .max_by(|&a, &b| self.faces[a].area.total_cmp(&self.faces[b].area))
            .unwrap_or(0)
    }

    /// The face tree rooted at `root` (thesis 6.4.1: faces form a tree
    /// through the hinges): entry `f` links face `f` to its parent, `None`
    /// for the root.
    pub fn tree(&self, root: usize) -> Vec<Option<TreeLink>> {
        let mut links = vec![None; self.faces.len()];
        let mut seen = vec![false; self.faces.len()];
        let mut queue = std::collections::VecDeque::from([root]);
        if root < seen.len() {
            seen[root] = true;
        }
        while let Some(f) = queue.pop_front() {
            for &h in &self.faces[f].hinges {
                if let Some(g) = self.hinges[h].other(f)
                    && !seen[g]
                {
                    seen[g] = true;
                    links[g] = Some(TreeLink {
                        parent: f,
                        hinge: h,
                    });
                    queue.push_back(g);
                }
            }
        }
        links
    }

    /// Faces in the subtree of `face` when the tree is rooted at `root`
    /// (`face` itself included): everything that turns with `face` about
    /// its parent hinge.
    pub fn subtree(&self, root: usize, face: usize) -> Vec<usize> {
        let links = self.tree(root);
        (0..self.faces.len())
            .filter(|&g| {
                let mut cur = g;
                loop {
                    if cur == face {
                        return true;
                    }
                    match links[cur] {
                        Some(l) => cur = l.parent,
                        None => return false,
                    }
                }
            })
            .collect()
    }

    /// The face's two render meshes in the card frame (z = 0): the printed
    /// side facing +z and the back facing −z, both closed (one-sided), so
    /// the renderer shows whichever side faces the camera.
    pub fn face_meshes(&self, face: usize) -> (TriMesh, TriMesh) {
        let poly = &self.faces[face].polygon;
        let tris = triangulate(poly);
        let positions: Vec<Vec3> = poly
            .iter()
            .map(|p| Vec3::new(p.x as f32, p.y as f32, 0.0))
            .collect();
        let front = TriMesh {
            positions: positions.clone(),
            triangles: tris
                .iter()
                .map(|t| [t[0] as u32, t[1] as u32, t[2] as u32])
                .collect(),
            closed: true,
        };
        let back = TriMesh {
            positions,
            triangles: tris
                .iter()
                .map(|t| [t[0] as u32, t[2] as u32, t[1] as u32])
                .collect(),
            closed: true,
        };
        (front, back)
    }
}

/// Index of the boundary vertex at `p`, inserting it into the edge it lies
/// on if it is not a vertex yet.
fn insert_on_boundary(p: DVec2, verts: &mut Vec<DVec2>, boundary: &mut Vec<usize>) -> usize {
    if let Some(&i) = boundary
        .iter()
        .find(|&&i| verts[i].distance(p) <= ON_OUTLINE_TOLERANCE)
    {
        return i;
    }
    let m = boundary.len();
    let k = (0..m)
        .min_by(|&x, &y| {
            let d = |k: usize| {
                point_segment_distance(p, verts[boundary[k]], verts[boundary[(k + 1) % m]])
            };
            d(x).total_cmp(&d(y))
        })
        .unwrap_or(0);
    let snapped = closest_on_segment(p, verts[boundary[k]], verts[boundary[(k + 1) % m]]);
    verts.push(snapped);
    let id = verts.len() - 1;
    boundary.insert(k + 1, id);
    id
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<DVec2> {
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
            .map(DVec2::from_array)
            .to_vec()
    }

    #[test]
    fn area_centroid_and_containment_of_a_square() {
        let s = square();
        assert_eq!(polygon_area(&s), 1.0);
        let mut cw = s.clone();
        cw.reverse();
        assert_eq!(polygon_area(&cw), -1.0);
        assert!((polygon_centroid(&cw) - DVec2::splat(0.5)).length() < 1e-12);
        assert!(point_in_polygon(DVec2::new(0.3, 0.7), &s));
        assert!(!point_in_polygon(DVec2::new(1.3, 0.7), &s));
    }

    #[test]
    fn ear_clipping_covers_a_nonconvex_polygon_exactly() {
        // An L with a collinear vertex on its long side, both windings.
        let l: Vec<DVec2> = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 3.0],
            [0.0, 3.0],
            [0.0, 1.5],
        ]
        .map(DVec2::from_array)
        .to_vec();
        for poly in [l.clone(), l.iter().rev().copied().collect::<Vec<_>>()] {
            let tris = triangulate(&poly);
            let total: f64 = tris
                .iter()
                .map(|t| {
                    let a = polygon_area(&[poly[t[0]], poly[t[1]], poly[t[2]]]);
                    assert!(a > 0.0, "triangle {t:?} is not counter-clockwise");
                    a
                })
                .sum();
            assert!((total - 4.0).abs() < 1e-12, "{total}");
            // Every triangle's centroid is inside the polygon.
            for t in &tris {
                let c = (poly[t[0]] + poly[t[1]] + poly[t[2]]) / 3.0;
                assert!(point_in_polygon(c, &poly));
            }
        }
    }

    #[test]
    fn box_b_splits_into_four_faces_whose_areas_add_up() {
        let spec = BoxSpec::box_b();
        let g = CardGeometry::new(&spec).unwrap();
        assert_eq!(g.faces.len(), 4);
        let total: f64 = g.faces.iter().map(|f| f.area).sum();
        assert!((total - spec.area()).abs() < 1e-12);
        // The centre square (with the solid -y arm) holds all three hinges.
        let centre = g.face_at(DVec2::ZERO).unwrap();
        assert_eq!(g.faces[centre].hinges.len(), 3);
        assert_eq!(g.face_at(DVec2::new(0.0, -0.15)), Some(centre));
        assert!(g.face_at(DVec2::new(0.3, 0.0)).is_none());
        // Each arm is a rectangle of the expected area.
        let arm = g.face_at(DVec2::new(0.1, 0.0)).unwrap();
        assert!((g.faces[arm].area - 0.10 * 0.10).abs() < 1e-12);
        for h in &g.hinges {
            let [l, r] = h.faces;
            // The left face's centroid is on the left of a -> b.
            assert!((h.b - h.a).perp_dot(g.faces[l].centroid - h.a) > 0.0);
            assert!((h.b - h.a).perp_dot(g.faces[r].centroid - h.a) < 0.0);
        }
    }

    #[test]
    fn box_a_hinge_ending_mid_edge_is_inserted_and_tree_spans_all_faces() {
        let g = CardGeometry::new(&BoxSpec::box_a()).unwrap();
        assert_eq!(g.faces.len(), 7);
        let total: f64 = g.faces.iter().map(|f| f.area).sum();
        assert!((total - BoxSpec::box_a().area()).abs() < 1e-12);
        let front = g.face_at(DVec2::new(-0.08, 0.0)).unwrap();
        let tree = g.tree(front);
        assert_eq!(tree.iter().filter(|l| l.is_none()).count(), 1);
        // The back's bottom flap hangs off the back, which hangs off the side.
        let flap = g.face_at(DVec2::new(0.1, -0.13)).unwrap();
        let back = g.face_at(DVec2::new(0.1, 0.0)).unwrap();
        let side = g.face_at(DVec2::new(0.015, 0.0)).unwrap();
        assert_eq!(tree[flap].unwrap().parent, back);
        assert_eq!(tree[back].unwrap().parent, side);
        let mut sub = g.subtree(front, side);
        sub.sort();
        let side_flap = g.face_at(DVec2::new(0.015, 0.12)).unwrap();
        let mut expect = vec![side, back, flap, side_flap];
        expect.sort();
        assert_eq!(sub, expect);
        for f in 0..g.faces.len() {
            let (front_mesh, back_mesh) = g.face_meshes(f);
            let a: f32 = front_mesh
                .triangles
                .iter()
                .map(|t| {
                    let [p, q, r] = t.map(|i| front_mesh.positions[i as usize]);
                    0.5 * (q - p).cross(r - p).z
                })
                .sum();
            assert!((a as f64 - g.faces[f].area).abs() < 1e-6);
            assert_eq!(back_mesh.triangles.len(), front_mesh.triangles.len());
        }
    }
}
