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
            let (sp, cp) = phi.sin_cos();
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
        out.drop_degenerate();
        if out.triangles.is_empty() {
            return Err(err("mesh has no triangles".into()));
        }
        Ok(out)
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
    fn missing_mesh_file_names_the_path() {
        let e = TriMesh::load(Path::new("/nonexistent/hand.stl"), Vec3::ONE).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/hand.stl"), "{e}");
    }
}
