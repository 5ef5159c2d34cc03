//! Robots from URDF: the link tree, its geometry and forward kinematics.
//!
//! URDF is parsed by `urdf-rs`; this module turns it into a tree with
//! tessellated visual meshes and convex collision hulls, resolving mesh
//! `filename`s that are relative to the URDF, absolute, `file://` or
//! `package://` (through a search path, as ROS does).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DAffine3, DQuat, DVec3, EulerRot, Vec3};
use parry3d::shape::ConvexPolyhedron;

use crate::SimError;
use crate::mesh::TriMesh;

/// How a URDF joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Rigid.
    Fixed,
    /// Rotation about the axis within limits (radians).
    Revolute,
    /// Rotation about the axis without limits (radians).
    Continuous,
    /// Translation along the axis (metres).
    Prismatic,
}

/// One URDF joint.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Name as in the URDF.
    pub name: String,
    /// Motion type.
    pub kind: JointType,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// `<origin>`: the joint frame in the parent link's frame.
    pub parent_from_joint: DAffine3,
    /// Unit axis in the joint frame.
    pub axis: DVec3,
    /// Lower limit (rad or m); `-inf` for continuous joints.
    pub lower: f64,
    /// Upper limit (rad or m); `+inf` for continuous joints.
    pub upper: f64,
    /// URDF `<limit velocity>` (rad/s or m/s); infinite when absent.
    pub max_velocity: f64,
}

impl Joint {
    /// The child link frame in the parent link frame at joint position `q`.
    pub fn parent_from_child(&self, q: f64) -> DAffine3 {
        match self.kind {
            JointType::Fixed => self.parent_from_joint,
            JointType::Revolute | JointType::Continuous => {
                self.parent_from_joint * DAffine3::from_axis_angle(self.axis, q)
            }
            JointType::Prismatic => {
                self.parent_from_joint * DAffine3::from_translation(self.axis * q)
            }
        }
    }

    /// Whether the joint moves at all.
    pub fn is_movable(&self) -> bool {
        self.kind != JointType::Fixed
    }
}

/// A visual element: a mesh with a colour, placed in its link.
#[derive(Clone, Debug)]
pub struct Visual {
    /// Pose of the mesh in the link frame.
    pub link_from_mesh: DAffine3,
    /// The mesh (shared between elements that use the same file).
    pub mesh: Arc<TriMesh>,
    /// Linear RGB albedo in `[0, 1]`.
    pub colour: Vec3,
}

/// A collision element: the convex hull of a URDF `<collision>` geometry.
#[derive(Clone)]
pub struct Collider {
    /// Pose of the hull in the link frame.
    pub link_from_hull: DAffine3,
    /// Convex hull (metres, hull frame).
    pub hull: Arc<ConvexPolyhedron>,
    /// Centre of a sphere bounding the hull, hull frame (metres).
    pub bound_centre: DVec3,
    /// Radius of that sphere (metres): a cheap first test before GJK.
    pub bound_radius: f64,
}

impl std::fmt::Debug for Collider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Collider")
            .field("link_from_hull", &self.link_from_hull)
            .field("vertices", &self.hull.points().len())
            .finish()
    }
}

/// One URDF link.
#[derive(Clone, Debug)]
pub struct Link {
    /// Name as in the URDF.
    pub name: String,
    /// Index of the joint whose child this link is; `None` for the root.
    pub parent_joint: Option<usize>,
    /// Visual elements.
    pub visuals: Vec<Visual>,
    /// Collision hulls (from `<collision>`, or from `<visual>` when a link
    /// has no collision elements).
    pub colliders: Vec<Collider>,
}

/// A robot's link tree with geometry, read from URDF.
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// Robot name from the URDF.
    pub name: String,
    /// Links; index 0 is not necessarily the root (see [`RobotModel::root`]).
    pub links: Vec<Link>,
    /// Joints in URDF order.
    pub joints: Vec<Joint>,
    /// Joint indices with every parent before its children.
    topo: Vec<usize>,
    root: usize,
}

/// Where mesh files are looked up.
#[derive(Clone, Debug, Default)]
pub struct MeshPaths {
    /// Directory that relative `filename`s are relative to (the URDF's).
    pub base_dir: PathBuf,
    /// Directories searched for `package://NAME/...`, used as given (a rig's
    /// relative `package_paths` are made relative to the rig file first): a
    /// directory `D` matches when `D/NAME` exists, or when `D` itself is
    /// named `NAME`.
    pub package_dirs: Vec<PathBuf>,
}

impl MeshPaths {
    /// Resolves a URDF mesh `filename` to a path on disk.
    pub fn resolve(&self, filename: &str) -> Result<PathBuf, SimError> {
        if let Some(rest) = filename.strip_prefix("package://") {
            let (package, rel) = rest.split_once('/').unwrap_or((rest, ""));
            for dir in &self.package_dirs {
                let candidate = dir.join(package).join(rel);
                if candidate.exists() {
                    return Ok(candidate);
                }
                if dir.file_name().is_some_and(|n| n == package) && dir.join(rel).exists() {
                    return Ok(dir.join(rel));
                }
            }
            return Err(SimError::Mesh {
                path: PathBuf::from(filename),
                reason: format!(
                    "package {package:?} not found in the package search path {:?}",
                    self.package_dirs
                ),
            });
        }
        let path = filename.strip_prefix("file://").unwrap_or(filename);
        let path = Path::new(path);
        Ok(if path.is_absolute() {
            path.to_owned()
        } else {
            self.base_dir.join(path)
        })
    }
}

fn pose_to_affine(p: &urdf_rs::Pose) -> DAffine3 {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    DAffine3::from_rotation_translation(
        DQuat::from_euler(EulerRot::ZYX, yaw, pitch, roll),
        DVec3::new(x, y, z),
    )
}

impl RobotModel {
    /// Reads a URDF file; mesh paths resolve against its directory and
    /// `package_dirs`.
    pub fn from_urdf_file(path: &Path, package_dirs: &[PathBuf]) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Urdf {
            file: path.to_owned(),
            reason: format!("cannot read: {e}"),
        })?;
        let base_dir = path.parent().map(Path::to_owned).unwrap_or_default();
        Self::from_urdf_str(
            &text,
            path,
            &MeshPaths {
                base_dir,
                package_dirs: package_dirs.to_vec(),
            },
        )
    }

    /// Parses URDF text; `file` only names the source in errors.
    pub fn from_urdf_str(text: &str, file: &Path, paths: &MeshPaths) -> Result<Self, SimError> {
        let err = |reason: String| SimError::Urdf {
            file: file.to_owned(),
            reason,
        };
        let urdf = urdf_rs::read_from_string(text).map_err(|e| err(format!("parse error: {e}")))?;
        if urdf.links.is_empty() {
            return Err(err("no <link> elements".into()));
        }
        let materials: HashMap<&str, Vec3> = urdf
            .materials
            .iter()
            .filter_map(|m| {
                m.color
                    .as_ref()
                    .map(|c| (m.name.as_str(), rgba_to_vec3(&c.rgba.0)))
            })
            .collect();
        let mut link_index = HashMap::new();
        for (i, l) in urdf.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), i).is_some() {
                return Err(err(format!("link {:?} is defined twice", l.name)));
            }
        }
        let mut cache: HashMap<PathBuf, Arc<TriMesh>> = HashMap::new();
        let mut load = |g: &urdf_rs::Geometry, what: &str| -> Result<Arc<TriMesh>, SimError> {
            let mesh = match g {
                urdf_rs::Geometry::Box { size } => {
                    let s = size.0;
                    check_positive(&s, &err, what, "box size")?;
                    TriMesh::cuboid(Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32))
                }
                urdf_rs::Geometry::Cylinder { radius, length } => {
                    check_positive(&[*radius, *length], &err, what, "cylinder radius/length")?;
                    TriMesh::cylinder(*radius as f32, *length as f32)
                }
                urdf_rs::Geometry::Capsule { radius, length } => {
                    check_positive(&[*radius], &err, what, "capsule radius")?;
                    TriMesh::capsule(*radius as f32, length.max(0.0) as f32)
                }
                urdf_rs::Geometry::Sphere { radius } => {
                    check_positive(&[*radius], &err, what, "sphere radius")?;
                    TriMesh::sphere(*radius as f32)
                }
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let path = paths.resolve(filename)?;
                    let s = scale.map(|s| s.0).unwrap_or([1.0; 3]);
                    let scale = Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32);
                    if let Some(m) = cache.get(&path).filter(|_| scale == Vec3::ONE) {
                        return Ok(m.clone());
                    }
                    let m = Arc::new(TriMesh::load(&path, scale)?);
                    if scale == Vec3::ONE {
                        cache.insert(path, m.clone());
                    }
                    return Ok(m);
                }
            };
            Ok(Arc::new(mesh))
        };

        let mut links = Vec::with_capacity(urdf.links.len());
        for l in &urdf.links {
            let mut visuals = Vec::new();
            for (k, v) in l.visual.iter().enumerate() {
                let what = format!("link {:?} visual {k}", l.name);
                let colour = v
                    .material
                    .as_ref()
                    .and_then(|m| {
                        m.color
                            .as_ref()
                            .map(|c| rgba_to_vec3(&c.rgba.0))
                            .or_else(|| materials.get(m.name.as_str()).copied())
                    })
                    .unwrap_or(Vec3::splat(0.6));
                visuals.push(Visual {
                    link_from_mesh: pose_to_affine(&v.origin),
                    mesh: load(&v.geometry, &what)?,
                    colour,
                });
            }
            let mut colliders = Vec::new();
            let sources: Vec<(DAffine3, Arc<TriMesh>)> = if l.collision.is_empty() {
                visuals
                    .iter()
                    .map(|v| (v.link_from_mesh, v.mesh.clone()))
                    .collect()
            } else {
                let mut s = Vec::new();
                for (k, c) in l.collision.iter().enumerate() {
                    let what = format!("link {:?} collision {k}", l.name);
                    s.push((pose_to_affine(&c.origin), load(&c.geometry, &what)?));
                }
                s
            };
            for (pose, mesh) in sources {
                let hull =
                    ConvexPolyhedron::from_convex_hull(&mesh.positions).ok_or_else(|| {
                        err(format!(
                            "link {:?}: collision geometry is flat or degenerate, no convex hull",
                            l.name
                        ))
                    })?;
                let (lo, hi) = mesh.positions.iter().fold(
                    (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
                    |(lo, hi), &p| (lo.min(p), hi.max(p)),
                );
                let centre = (lo + hi) * 0.5;
                let radius = mesh
                    .positions
                    .iter()
                    .map(|p| p.distance(centre))
                    .fold(0.0, f32::max);
                colliders.push(Collider {
                    link_from_hull: pose,
                    hull: Arc::new(hull),
                    bound_centre: centre.as_dvec3(),
                    bound_radius: radius as f64 + 1e-6,
                });
            }
            links.push(Link {
                name: l.name.clone(),
                parent_joint: None,
                visuals,
                colliders,
            });
        }

        let mut joints = Vec::with_capacity(urdf.joints.len());
        let mut names = HashMap::new();
        for (ji, j) in urdf.joints.iter().enumerate() {
            if names.insert(j.name.as_str(), ji).is_some() {
                return Err(err(format!("joint {:?} is defined twice", j.name)));
            }
            let find = |name: &str, role: &str| {
                link_index.get(name).copied().ok_or_else(|| {
                    err(format!(
                        "joint {:?}: {role} link {name:?} does not exist",
                        j.name
                    ))
                })
            };
            let parent = find(&j.parent.link, "parent")?;
            let child = find(&j.child.link, "child")?;
            if let Some(prev) = links[child].parent_joint {
                return Err(err(format!(
                    "link {:?} is the child of two joints ({:?} and {:?})",
                    j.child.link, urdf.joints[prev].name, j.name
                )));
            }
            links[child].parent_joint = Some(ji);
            let kind = match j.joint_type {
                urdf_rs::JointType::Fixed => JointType::Fixed,
                urdf_rs::JointType::Revolute => JointType::Revolute,
                urdf_rs::JointType::Continuous => JointType::Continuous,
                urdf_rs::JointType::Prismatic => JointType::Prismatic,
                ref other => {
                    return Err(err(format!(
                        "joint {:?}: type {other:?} is not supported (fixed, revolute, continuous, prismatic)",
                        j.name
                    )));
                }
            };
            let axis = DVec3::from_array(j.axis.xyz.0);
            let axis = if kind == JointType::Fixed {
                axis.try_normalize().unwrap_or(DVec3::X)
            } else {
                axis.try_normalize().ok_or_else(|| {
                    err(format!(
                        "joint {:?}: <axis xyz> {:?} has zero length",
                        j.name, j.axis.xyz.0
                    ))
                })?
            };
            let (lower, upper) = match kind {
                JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                JointType::Fixed => (0.0, 0.0),
                _ => (j.limit.lower, j.limit.upper),
            };
            if kind != JointType::Continuous && !(lower <= upper) {
                return Err(err(format!(
                    "joint {:?}: <limit lower={lower} upper={upper}> is not an interval",
                    j.name
                )));
            }
            let max_velocity = if j.limit.velocity > 0.0 {
                j.limit.velocity
            } else {
                f64::INFINITY
            };
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child,
                parent_from_joint: pose_to_affine(&j.origin),
                axis,
                lower,
                upper,
                max_velocity,
            });
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&i| links[i].parent_joint.is_none())
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => return Err(err("the joints form a cycle: no root link".into())),
            many => {
                return Err(err(format!(
                    "the links do not form one tree: {} roots ({})",
                    many.len(),
                    many.iter()
                        .map(|&i| links[i].name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        };
        // Topological order by breadth-first search from the root.
        let mut topo = Vec::with_capacity(joints.len());
        let mut frontier = vec![root];
        while let Some(l) = frontier.pop() {
            for (ji, j) in joints.iter().enumerate() {
                if j.parent == l {
                    topo.push(ji);
                    frontier.push(j.child);
                }
            }
        }
        if topo.len() != joints.len() {
            return Err(err("the joints form a cycle".into()));
        }
        Ok(Self {
            name: urdf.name,
            links,
            joints,
            topo,
            root,
        })
    }

    /// Index of the root link.
    pub fn root(&self) -> usize {
        self.root
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Pose of every link in the root frame (`root_from_link`, indexed like
    /// [`RobotModel::links`]) for joint positions `q`, indexed like
    /// [`RobotModel::joints`] (entries of fixed joints are ignored).
    pub fn link_poses(&self, q: &[f64]) -> Vec<DAffine3> {
        let mut poses = vec![DAffine3::IDENTITY; self.links.len()];
        self.link_poses_into(q, &mut poses);
        poses
    }

    /// [`RobotModel::link_poses`] into a caller's buffer (no allocation).
    pub fn link_poses_into(&self, q: &[f64], poses: &mut [DAffine3]) {
        poses[self.root] = DAffine3::IDENTITY;
        for &ji in &self.topo {
            let j = &self.joints[ji];
            poses[j.child] = poses[j.parent] * j.parent_from_child(q[ji]);
        }
    }

    /// Whether link `a` is the parent or child of link `b` through one joint.
    pub fn adjacent(&self, a: usize, b: usize) -> bool {
        let parent_of = |l: usize| self.links[l].parent_joint.map(|j| self.joints[j].parent);
        parent_of(a) == Some(b) || parent_of(b) == Some(a)
    }
}

fn rgba_to_vec3(c: &[f64; 4]) -> Vec3 {
    Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32).clamp(Vec3::ZERO, Vec3::ONE)
}

fn check_positive(
    values: &[f64],
    err: &impl Fn(String) -> SimError,
    what: &str,
    field: &str,
) -> Result<(), SimError> {
    if values.iter().all(|v| v.is_finite() && *v > 0.0) {
        Ok(())
    } else {
        Err(err(format!(
            "{what}: {field} {values:?} must be finite and positive"
        )))
    }
}
