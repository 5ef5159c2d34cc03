//! Triangle meshes: URDF primitives tessellated here, STL / OBJ / Collada
//! files read by `mesh-loader`.

use std::path::Path;

use glam::Vec3;

use crate::SimError;

/// An indexed triangle mesh in its own frame, metres.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions (metres).
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`, counter-clockwise seen from
    /// outside when [`TriMesh::closed`] is true.
    pub triangles: Vec<[u32; 3]>,
    /// Whether the mesh is closed and consistently wound outwards, so the
    /// renderer may cull back faces. Meshes read from files are not trusted to
    /// be and are drawn two-sided.
    pub closed: bool,
}

/// Segments around the circumference of tessellated cylinders, capsules and
/// spheres: the chord error is r(1 − cos(π/16)) = 2% of the radius, 0.17 mm
/// on a finger, well under the depth noise.
const ROUND_SEGMENTS: u32 = 16;

/// Crease angle of [`TriMesh::corner_normals`], degrees: neighbouring
/// triangles closer than this are shaded as one smooth surface. Round
/// primitives' facets are 22.5° apart (16 segments), so at most
/// about 32° across a quad's diagonal; a box's faces meet at 90°.
pub const SMOOTH_CREASE_DEG: f32 = 40.0;

/// Reusable buffers of [`TriMesh::corner_normals`].
#[derive(Clone, Debug, Default)]
pub struct CornerScratch {
    face: Vec<Vec3>,
    weighted: Vec<Vec3>,
    start: Vec<u32>,
    adj: Vec<u32>,
}

impl TriMesh {
    /// An axis-aligned box centred on the origin with full side lengths
    /// `size` (metres), as URDF `<box size>`.
    pub fn cuboid(size: Vec3) -> Self {
        let h = size * 0.5;
        let mut m = TriMesh {
            closed: true,
            ..Default::default()
        };
        // Each face gets its own four vertices (flat normals, clean texture axes).
        let faces: [(Vec3, Vec3, Vec3); 6] = [
            (Vec3::X, Vec3::Y, Vec3::Z),
            (Vec3::NEG_X, Vec3::NEG_Y, Vec3::Z),
            (Vec3::Y, Vec3::Z, Vec3::X),
            (Vec3::NEG_Y, Vec3::NEG_Z, Vec3::X),
            (Vec3::Z, Vec3::X, Vec3::Y),
            (Vec3::NEG_Z, Vec3::NEG_X, Vec3::Y),
        ];
        for (n, a, b) in faces {
            let base = m.positions.len() as u32;
            let c = n * h;
            let (ea, eb) = (a * h, b * h);
            m.positions
                .extend([c - ea - eb, c + ea - eb, c + ea + eb, c - ea + eb]);
            m.triangles.push([base, base + 1, base + 2]);
            m.triangles.push([base, base + 2, base + 3]);
        }
        m
    }

    /// A cylinder about the z axis centred on the origin, as URDF
    /// `<cylinder radius length>` (metres).
    pub fn cylinder(radius: f32, length: f32) -> Self {
        let mut m = TriMesh {
            closed: true,
            ..Default::default()
        };
        let n = ROUND_SEGMENTS;
        let hz = length * 0.5;
        for i in 0..n {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            let (s, c) = a.sin_cos();
            m.positions.push(Vec3::new(radius * c, radius * s, -hz));
            m.positions.push(Vec3::new(radius * c, radius * s, hz));
        }
        let bottom = m.positions.len() as u32;
        m.positions.push(Vec3::new(0.0, 0.0, -hz));
        m.positions.push(Vec3::new(0.0, 0.0, hz));
        let top = bottom + 1;
        for i in 0..n {
            let j = (i + 1) % n;
            let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
            m.triangles.push([b0, b1, t1]);
            m.triangles.push([b0, t1, t0]);
            m.triangles.push([bottom, b1, b0]);
            m.triangles.push([top, t0, t1]);
        }
        m
    }

    /// A sphere centred on the origin (metres).
    pub fn sphere(radius: f32) -> Self {
        Self::capsule(radius, 0.0)
    }

    /// A capsule about the z axis: a cylinder of `length` between two
    /// hemispheres of `radius` (metres), as URDF `<capsule>`.
    pub fn capsule(radius: f32, length: f32) -> Self {
        let mut m = TriMesh {
            closed: true,
            ..Default::default()
        };
        let n = ROUND_SEGMENTS;
        let rings = n / 2; // latitude bands per hemisphere pair
        let hz = length * 0.5;
        // Latitudes from south pole (k = 0) to north pole (k = rings).
        for k in 0..=rings {
            let phi = -std::f32::consts::FRAC_PI_2 + std::f32::consts::PI * k as f32 / rings as f32;
            // The poles exactly, so that their copies weld into one vertex.
            let (sp, cp) = match k {
                0 => (-1.0, 0.0),
                k if k == rings => (1.0, 0.0),
                _ => phi.sin_cos(),
            };
            let zc = if k * 2 < rings {
                -hz
            } else if k * 2 > rings {
                hz
            } else {
                0.0
            };
            for i in 0..n {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                let (s, c) = a.sin_cos();
                m.positions.push(Vec3::new(
                    radius * cp * c,
                    radius * cp * s,
                    radius * sp + zc,
                ));
            }
            if k * 2 == rings && length > 0.0 {
                // The equator is doubled so that the straight part has length.
                let start = m.positions.len() - n as usize;
                for idx in start..start + n as usize {
                    let p = m.positions[idx];
                    m.positions[idx] = p - Vec3::Z * hz;
                    m.positions.push(p + Vec3::Z * hz);
                }
            }
        }
        let bands = if length > 0.0 { rings + 1 } else { rings };
        for k in 0..bands {
            for i in 0..n {
                let j = (i + 1) % n;
                let (a0, a1) = (k * n + i, k * n + j);
                let (b0, b1) = ((k + 1) * n + i, (k + 1) * n + j);
                m.triangles.push([a0, a1, b1]);
                m.triangles.push([a0, b1, b0]);
            }
        }
        m.weld_exact();
        m.drop_degenerate();
        m
    }

    /// Reads an STL, OBJ or Collada (DAE) file with `mesh-loader`, merging its
    /// meshes and multiplying positions by `scale`.
    ///
    /// # Errors
    /// [`SimError::Mesh`] naming the path when the file is missing, of an
    /// unknown format, malformed or empty.
    pub fn load(path: &Path, scale: Vec3) -> Result<Self, SimError> {
        let err = |reason: String| SimError::Mesh {
            path: path.to_owned(),
            reason,
        };
        if !path.is_file() {
            return Err(err("file not found".into()));
        }
        let scene = mesh_loader::Loader::default()
            .merge_meshes(true)
            .load(path)
            .map_err(|e| err(e.to_string()))?;
        let mut out = TriMesh::default();
        for mesh in &scene.meshes {
            let base = out.positions.len() as u32;
            let count = mesh.vertices.len() as u32;
            out.positions
                .extend(mesh.vertices.iter().map(|v| Vec3::from_array(*v) * scale));
            for f in &mesh.faces {
                if f.iter().any(|&i| i >= count) {
                    return Err(err(format!(
                        "face index {:?} out of range ({count} vertices)",
                        f
                    )));
                }
                out.triangles.push([base + f[0], base + f[1], base + f[2]]);
            }
        }
        if out.positions.iter().any(|p| !p.is_finite()) {
            return Err(err("non-finite vertex".into()));
        }
        out.weld_exact();
        out.drop_degenerate();
        if out.triangles.is_empty() {
            return Err(err("mesh has no triangles".into()));
        }
        Ok(out)
    }

    /// Merges vertices at bit-identical positions (a sphere's pole copies,
    /// an STL file's per-triangle corners), so that triangles which meet
    /// there share the vertex and [`TriMesh::corner_normals`] can smooth
    /// across them. Unused vertices are kept; geometry is unchanged.
    fn weld_exact(&mut self) {
        // `+ 0.0` makes −0 and +0 one key.
        let key = |p: Vec3| {
            let p = p + Vec3::ZERO;
            [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
        };
        let mut order: Vec<u32> = (0..self.positions.len() as u32).collect();
        order.sort_unstable_by_key(|&i| key(self.positions[i as usize]));
        let mut remap: Vec<u32> = (0..self.positions.len() as u32).collect();
        for w in order.windows(2) {
            let (a, b) = (w[0] as usize, w[1] as usize);
            if key(self.positions[a]) == key(self.positions[b]) {
                remap[b] = remap[a];
            }
        }
        for t in &mut self.triangles {
            *t = t.map(|i| remap[i as usize]);
        }
    }

    /// Unit shading normals at the corners of every triangle, in the mesh
    /// frame, into `out` (one `[Vec3; 3]` per triangle, in triangle order):
    /// at corner `k` of triangle `t`, the mean of the normals of the
    /// triangles around vertex `t[k]` that lie within
    /// [`SMOOTH_CREASE_DEG`] of `t`'s own, each weighted by its interior
    /// angle at the vertex (crease-angle smoothing with angle weights,
    /// Thürmer & Wüthrich 1998, which unlike area weights stays radial on
    /// a latitude–longitude sphere). A tessellated cylinder, capsule or sphere is
    /// then shaded as the round solid it stands for, while a box's edges,
    /// a cylinder's rim and a folded flap stay sharp. The normals follow
    /// each triangle's winding (counter-clockwise seen from the side they
    /// point to); a zero-area triangle gets zero normals.
    pub fn corner_normals(&self, out: &mut Vec<[Vec3; 3]>, scratch: &mut CornerScratch) {
        let p = &self.positions;
        let cos_crease = SMOOTH_CREASE_DEG.to_radians().cos();
        let CornerScratch {
            face,
            weighted,
            start,
            adj,
        } = scratch;
        // Unit face normals, and at each corner (index 3t + k) the face
        // normal times the corner's interior angle.
        face.clear();
        weighted.clear();
        for t in &self.triangles {
            let v = t.map(|i| p[i as usize]);
            let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize_or_zero();
            face.push(n);
            for k in 0..3 {
                let o = v[k];
                let angle = (v[(k + 1) % 3] - o).angle_between(v[(k + 2) % 3] - o);
                weighted.push(if angle.is_finite() {
                    n * angle
                } else {
                    Vec3::ZERO
                });
            }
        }
        // The corners at each vertex, compressed rows.
        start.clear();
        start.resize(p.len() + 1, 0);
        for t in &self.triangles {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
        for v in 0..p.len() {
            start[v + 1] += start[v];
        }
        adj.clear();
        adj.resize(3 * self.triangles.len(), 0);
        let mut fill = start.clone();
        for (corner, &v) in self.triangles.iter().flatten().enumerate() {
            adj[fill[v as usize] as usize] = corner as u32;
            fill[v as usize] += 1;
        }
        out.clear();
        out.extend(self.triangles.iter().zip(face.iter()).map(|(t, &own)| {
            t.map(|v| {
                let around = &adj[start[v as usize] as usize..start[v as usize + 1] as usize];
                let sum: Vec3 = around
                    .iter()
                    .filter(|&&c| face[c as usize / 3].dot(own) >= cos_crease)
                    .map(|&c| weighted[c as usize])
                    .sum();
                sum.normalize_or(own)
            })
        }));
    }

    /// A 64-bit fingerprint of the positions, triangles and closedness
    /// (FxHash-style), with which a renderer caches what it derives from
    /// a mesh ([`TriMesh::corner_normals`]) across frames.
    pub fn fingerprint(&self) -> u64 {
        let mut h = (self.positions.len() as u64) << 32 | self.triangles.len() as u64;
        let mut mix = |x: u64| h = (h.rotate_left(5) ^ x).wrapping_mul(0x517c_c1b7_2722_0a95);
        mix(self.closed as u64);
        for q in &self.positions {
            mix(u64::from(q.x.to_bits()) | u64::from(q.y.to_bits()) << 32);
            mix(u64::from(q.z.to_bits()));
        }
        for t in &self.triangles {
            mix(u64::from(t[0]) | u64::from(t[1]) << 32);
            mix(u64::from(t[2]));
        }
        h
    }

    /// Removes triangles of zero area (poles of spheres, collapsed faces).
    fn drop_degenerate(&mut self) {
        let p = &self.positions;
        self.triangles.retain(|t| {
            let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
            (b - a).cross(c - a).length_squared() > 1e-18
        });
    }

    /// Axis-aligned bounds `(min, max)` of the vertices, metres; `None` for
    /// a mesh without vertices.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))),
        )
    }

    /// Appends `other` transformed by `f` (e.g. a visual's origin).
    pub fn append_transformed(&mut self, other: &TriMesh, f: impl Fn(Vec3) -> Vec3) {
        let base = self.positions.len() as u32;
        self.positions.extend(other.positions.iter().map(|&p| f(p)));
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        self.closed = self.closed && other.closed;
    }

    /// Total surface area, square metres.
    pub fn area(&self) -> f32 {
        self.triangles
            .iter()
            .map(|t| {
                let p = |i: u32| self.positions[i as usize];
                0.5 * (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0])).length()
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed volume by the divergence theorem: positive iff wound outwards.
    fn volume(m: &TriMesh) -> f32 {
        m.triangles
            .iter()
            .map(|t| {
                let p = |i: u32| m.positions[i as usize];
                p(t[0]).dot(p(t[1]).cross(p(t[2]))) / 6.0
            })
            .sum()
    }

    #[test]
    fn primitives_are_closed_outward_and_of_the_right_volume() {
        let b = TriMesh::cuboid(Vec3::new(0.1, 0.2, 0.3));
        assert!((volume(&b) - 0.006).abs() < 1e-7);
        // A cylinder tessellated with n segments is an n-gon prism.
        let c = TriMesh::cylinder(0.05, 0.2);
        let n = ROUND_SEGMENTS as f32;
        let prism = 0.5 * n * 0.05 * 0.05 * (std::f32::consts::TAU / n).sin() * 0.2;
        assert!((volume(&c) - prism).abs() / prism < 1e-5, "{}", volume(&c));
        // Inscribed polyhedra: a little less than the round solid.
        let s = TriMesh::sphere(0.1);
        let exact = 4.0 / 3.0 * std::f32::consts::PI * 1e-3;
        assert!(
            volume(&s) < exact && volume(&s) > 0.93 * exact,
            "{}",
            volume(&s)
        );
        let cap = TriMesh::capsule(0.02, 0.1);
        let exact = std::f32::consts::PI * 4e-4 * 0.1 + 4.0 / 3.0 * std::f32::consts::PI * 8e-6;
        assert!(
            volume(&cap) < exact && volume(&cap) > 0.95 * exact,
            "{}",
            volume(&cap)
        );
        let zmax = cap.positions.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        assert!((zmax - 0.07).abs() < 1e-6);
    }

    #[test]
    fn corner_normals_are_smooth_on_round_solids_and_sharp_at_creases() {
        let (mut out, mut scratch) = (Vec::new(), CornerScratch::default());
        // A sphere: every corner within the facets' half-angle of radial,
        // and its poles welded into one vertex each.
        let s = TriMesh::sphere(0.1);
        s.corner_normals(&mut out, &mut scratch);
        assert_eq!(out.len(), s.triangles.len());
        for (t, n) in s.triangles.iter().zip(&out) {
            for (&v, n) in t.iter().zip(n) {
                let radial = s.positions[v as usize].normalize();
                let angle = radial.dot(*n).clamp(-1.0, 1.0).acos().to_degrees();
                assert!(angle < 6.0, "corner {v}: {angle}° from radial");
            }
        }
        let poles = s
            .triangles
            .iter()
            .flatten()
            .filter(|&&v| s.positions[v as usize].z.abs() > 0.0999);
        let mut poles: Vec<u32> = poles.copied().collect();
        poles.sort_unstable();
        poles.dedup();
        assert_eq!(poles.len(), 2, "one vertex per pole");
        // A box: each corner takes its own face's normal.
        let b = TriMesh::cuboid(Vec3::new(0.1, 0.2, 0.3));
        b.corner_normals(&mut out, &mut scratch);
        for (t, n) in b.triangles.iter().zip(&out) {
            let p = |i: usize| b.positions[t[i] as usize];
            let face = (p(1) - p(0)).cross(p(2) - p(0)).normalize();
            assert!(
                n.iter().all(|n| n.dot(face) > 0.99999),
                "{n:?} against {face}"
            );
        }
        // A cylinder: the rim is a crease; the side is smooth (horizontal,
        // radial) and the caps flat.
        let c = TriMesh::cylinder(0.05, 0.2);
        c.corner_normals(&mut out, &mut scratch);
        for (t, n) in c.triangles.iter().zip(&out) {
            let p = |i: usize| c.positions[t[i] as usize];
            let face = (p(1) - p(0)).cross(p(2) - p(0)).normalize();
            for (k, n) in n.iter().enumerate() {
                if face.z.abs() > 0.99 {
                    assert!(n.dot(face) > 0.99999, "cap corner {n}");
                } else {
                    let radial = (p(k) * Vec3::new(1.0, 1.0, 0.0)).normalize();
                    assert!(
                        n.z.abs() < 1e-5 && n.dot(radial) > 0.99999,
                        "side corner {n}"
                    );
                }
            }
        }
    }

    #[test]
    fn missing_mesh_file_names_the_path() {
        let e = TriMesh::load(Path::new("/nonexistent/hand.stl"), Vec3::ONE).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/hand.stl"), "{e}");
    }
}
