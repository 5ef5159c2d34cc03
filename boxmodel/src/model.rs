//! The box model of thesis 6.4.1: a planar contour of edge points with
//! outward normals, hinges between edge points, and the faces the hinges
//! cut the box into, posed in 3-D from the box pose and the hinge angles.
//!
//! # Conventions (thesis 6.4.1)
//!
//! - **Canonical pose**: all edge points lie on z = 0, their mean position
//!   is the origin, and they are ordered **clockwise about +z viewed from
//!   above** (from +z looking down, with x right and y up): the signed
//!   (shoelace) area of the contour is negative. Units are metres.
//! - **Normals** `n̂(e_i)` lie in the box plane and point out of the box.
//!   They are perpendicular to the direction between the two neighbours of
//!   `e_i` (6.4.4: "a vector perpendicular to the direction to a
//!   neighbouring edge point"); for a clockwise contour that is the
//!   direction `t` turned left, `(−t_y, t_x)`.
//! - **Hinges** `h = (e_j, e_k)` with `j < k`; they may share edge points,
//!   must not cross, and must stay inside the contour.
//! - **Faces** `f_0 … f_L`: `f_0` is the root face, whose frame is the box
//!   frame (origin at the mean edge point); face `f_i` (i ≥ 1) belongs to
//!   hinge `h_i` (`hinges()[i − 1]`) and its frame sits on `e_j` with z
//!   parallel to the root's z and x along the hinge towards `e_k`.
//! - **Hinge angles** θ (rad): face `f_i` is rotated by `θ_i` about its
//!   frame's x axis (the hinge line, right-handed), relative to its parent
//!   face. A positive angle therefore lifts (towards +z of the parent) the
//!   side of the hinge that lies to the *left* of `e_j → e_k` seen from +z,
//!   and lowers a face to its right.
//!
//! # Example
//!
//! ```
//! use amb_boxmodel::model::{BoxModel, BoxModelConfig};
//! use glam::DVec2;
//! // A 0.4 m x 0.2 m card with a hinge across its middle.
//! let card = [DVec2::new(-0.2, -0.1), DVec2::new(0.2, -0.1), DVec2::new(0.2, 0.1), DVec2::new(-0.2, 0.1)];
//! let config = BoxModelConfig { root_point: DVec2::new(-0.1, 0.0), ..Default::default() };
//! let mut model = BoxModel::from_polygon(&card, &config)?;
//! let (a, b) = (model.nearest_edge_point(DVec2::new(0.0, -0.1)), model.nearest_edge_point(DVec2::new(0.0, 0.1)));
//! model.add_hinge(a.min(b), a.max(b))?;
//! assert_eq!(model.faces().len(), 2);
//! // Fold the right half by 90°: its far edge rises to 0.2 m above or below the plane.
//! let posed = model.posed_edge_points(&Default::default(), &[std::f64::consts::FRAC_PI_2])?;
//! let far = model.nearest_edge_point(DVec2::new(0.2, 0.0));
//! assert!((posed[far].position.z.abs() - 0.2).abs() < 1e-12);
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```

use std::collections::{BTreeMap, VecDeque};

use amb_screw::RigidTransform;
use glam::{DAffine3, DMat3, DVec2, DVec3};

use crate::BoxModelError;
use crate::geom::{point_in_polygon, point_segment_distance, signed_area};

/// The most edge points a model may have (a guard against a tiny spacing
/// on a large outline exhausting memory).
pub const MAX_EDGE_POINTS: usize = 1_000_000;

/// Geometric tolerance, relative to the outline's bounding-box diagonal:
/// closer than this counts as touching (dimensionless).
const RELATIVE_TOLERANCE: f64 = 1e-9;

/// Settings for building a [`BoxModel`].
///
/// ```
/// use amb_boxmodel::model::BoxModelConfig;
/// let c = BoxModelConfig::default();
/// assert_eq!(c.edge_spacing, 0.005);
/// assert_eq!(c.root_point, glam::DVec2::ZERO);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct BoxModelConfig {
    /// Largest distance between neighbouring edge points along the outline
    /// (m). Default 5 mm. The thesis takes the edge points straight from
    /// the outline's contour pixels (6.4.4, Suzuki & Abe contours), i.e.
    /// one pixel apart, and states no spacing in metres.
    pub edge_spacing: f64,
    /// The root face is the face containing this point (canonical
    /// coordinates, m); if it lies on a hinge or outside the outline, the
    /// face nearest to it, ties going to the larger face. Default: the
    /// origin, where the thesis puts the root frame (6.4.1).
    pub root_point: DVec2,
    /// A hinge must keep at least this far (m) from every edge point
    /// except those within 1.5 edge spacings of its ends (along the
    /// outline): a "hinge" that runs along a side of a measured outline,
    /// a fraction of a millimetre inside it, is not one. Default 1 mm.
    /// (Nor may the side at either end turn back along the hinge, within
    /// 10°.)
    pub hinge_clearance: f64,
}

impl Default for BoxModelConfig {
    fn default() -> Self {
        Self {
            edge_spacing: 0.005,
            root_point: DVec2::ZERO,
            hinge_clearance: 0.001,
        }
    }
}

/// A hinge `h = (e_j, e_k)`, `j < k`: indices into [`BoxModel::edge_points`]
/// (thesis 6.4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hinge {
    /// j, the edge point where the hinge's face frame sits.
    pub start: usize,
    /// k, the edge point the frame's x axis points to.
    pub end: usize,
}

/// One face `f_i` of the box (thesis 6.4.1).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Face {
    /// Its outline: edge-point indices in clockwise order, hinge ends
    /// included (consecutive indices that are not neighbours on the contour
    /// are hinges).
    pub boundary: Vec<usize>,
    /// The hinge joining it to its parent (`hinges()[h]`); `None` for the
    /// root face.
    pub hinge: Option<usize>,
    /// The face on the other side of that hinge; `None` for the root.
    pub parent: Option<usize>,
}

/// An edge point placed in 3-D by a box pose and hinge angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosedEdgePoint {
    /// Position `v(e_i)` (m) in the frame the box pose maps to.
    pub position: DVec3,
    /// Outward unit normal `n̂(e_i)` in the same frame (in the face plane).
    pub normal: DVec3,
    /// The face `f(e_i)` it belongs to.
    pub face: usize,
}

/// The articulated model of a flat-pack box (thesis 6.4.1): edge points
/// `E`, hinges `H`, faces `F` and the map `f: E → F`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxModel {
    config: BoxModelConfig,
    points: Vec<DVec2>,
    normals: Vec<DVec2>,
    /// Input vertex i → its edge point.
    vertex_points: Vec<usize>,
    /// The input coordinates of the canonical origin (m).
    centre_in_input: DVec2,
    tolerance: f64,
    hinges: Vec<Hinge>,
    /// Each hinge's axis (m): its end points' positions unless
    /// [`BoxModel::set_hinge_axis`] placed it between edge points.
    axes: Vec<(DVec2, DVec2)>,
    faces: Vec<Face>,
    /// Faces in parent-before-child order.
    order: Vec<usize>,
    point_face: Vec<usize>,
}

impl BoxModel {
    /// Build the hinge-less model of a box outline (6.4.4: "an initial model
    /// of the box using just the outline").
    ///
    /// # Arguments
    /// - `vertices`: the outline polygon (m), in either orientation, without
    ///   repeating the first vertex. It is reordered clockwise if needed.
    /// - `config`: edge-point spacing and root-face point.
    ///
    /// Every side is divided into equal steps no longer than
    /// `config.edge_spacing`, so every vertex is an edge point
    /// ([`BoxModel::vertex_edge_point`]); then all points are shifted so
    /// that their mean is the origin.
    ///
    /// # Errors
    /// [`BoxModelError::TooFewVertices`], [`BoxModelError::NonFiniteVertex`],
    /// [`BoxModelError::DegenerateSide`], [`BoxModelError::SelfIntersecting`],
    /// [`BoxModelError::ZeroArea`], [`BoxModelError::InvalidSpacing`],
    /// [`BoxModelError::TooManyEdgePoints`],
    /// [`BoxModelError::NonFiniteRootPoint`].
    pub fn from_polygon(
        vertices: &[DVec2],
        config: &BoxModelConfig,
    ) -> Result<Self, BoxModelError> {
        let spacing = config.edge_spacing;
        if !(spacing > 0.0 && spacing.is_finite()) {
            return Err(BoxModelError::InvalidSpacing { spacing });
        }
        if !(config.hinge_clearance.is_finite() && config.hinge_clearance >= 0.0) {
            return Err(BoxModelError::InvalidHingeClearance {
                clearance: config.hinge_clearance,
            });
        }
        if !config.root_point.is_finite() {
            return Err(BoxModelError::NonFiniteRootPoint {
                x: config.root_point.x,
                y: config.root_point.y,
            });
        }
        let tolerance = validate_polygon(vertices)?;
        let m = vertices.len();
        // Clockwise about +z: negative shoelace area.
        let clockwise = signed_area(vertices) < 0.0;
        let order: Vec<usize> = if clockwise {
            (0..m).collect()
        } else {
            (0..m).rev().collect()
        };
        let sides: Vec<(DVec2, DVec2)> = (0..m)
            .map(|s| (vertices[order[s]], vertices[order[(s + 1) % m]]))
            .collect();
        let perimeter: f64 = sides.iter().map(|(a, b)| a.distance(*b)).sum();
        // Steps per side; the 1e-9 keeps 0.04 / 0.005 = 8.000…01 at 8.
        let steps: Vec<f64> = sides
            .iter()
            .map(|(a, b)| (a.distance(*b) / spacing - 1e-9).ceil().max(1.0))
            .collect();
        let total: f64 = steps.iter().sum();
        if !(total <= MAX_EDGE_POINTS as f64) {
            return Err(BoxModelError::TooManyEdgePoints {
                perimeter,
                spacing,
                limit: MAX_EDGE_POINTS,
            });
        }
        let mut points = Vec::with_capacity(total as usize);
        let mut vertex_points = vec![0; m];
        for (s, ((a, b), &count)) in sides.iter().zip(&steps).enumerate() {
            vertex_points[order[s]] = points.len();
            let count = count as usize;
            for t in 0..count {
                points.push(a.lerp(*b, t as f64 / count as f64));
            }
        }
        let centre = points.iter().copied().sum::<DVec2>() / points.len() as f64;
        for p in &mut points {
            *p -= centre;
        }
        let normals = contour_normals(&points);
        let n = points.len();
        let mut model = Self {
            config: config.clone(),
            points,
            normals,
            vertex_points,
            centre_in_input: centre,
            tolerance,
            hinges: Vec::new(),
            axes: Vec::new(),
            faces: Vec::new(),
            order: Vec::new(),
            point_face: vec![0; n],
        };
        model.rebuild_faces();
        Ok(model)
    }

    /// [`BoxModel::from_polygon`] followed by [`BoxModel::add_hinge`] for
    /// each `(j, k)` of `hinges`, in order.
    ///
    /// # Errors
    /// Those of both.
    pub fn with_hinges(
        vertices: &[DVec2],
        hinges: &[(usize, usize)],
        config: &BoxModelConfig,
    ) -> Result<Self, BoxModelError> {
        let mut model = Self::from_polygon(vertices, config)?;
        for &(j, k) in hinges {
            model.add_hinge(j, k)?;
        }
        Ok(model)
    }

    /// Add the hinge `(e_start, e_end)` (6.4.1; 6.4.4 adds a hinge once it is
    /// confirmed) and recompute the faces. Returns its index `i − 1`, its
    /// face being `f_i`. The model is unchanged on error.
    ///
    /// # Errors
    /// - [`BoxModelError::HingeIndexOutOfRange`], [`BoxModelError::HingeNotOrdered`]
    ///   (`start < end` is required), [`BoxModelError::DuplicateHinge`];
    /// - [`BoxModelError::HingeOutsideOutline`] if the segment leaves the
    ///   contour, touches it between its ends, or runs along it;
    /// - [`BoxModelError::HingesCross`] if it crosses, touches or overlaps
    ///   another hinge other than at a shared end point.
    pub fn add_hinge(&mut self, start: usize, end: usize) -> Result<usize, BoxModelError> {
        let n = self.points.len();
        if start >= n || end >= n {
            return Err(BoxModelError::HingeIndexOutOfRange {
                start,
                end,
                count: n,
            });
        }
        if start >= end {
            return Err(BoxModelError::HingeNotOrdered { start, end });
        }
        if let Some(other) = self
            .hinges
            .iter()
            .position(|h| (h.start, h.end) == (start, end))
        {
            return Err(BoxModelError::DuplicateHinge { start, end, other });
        }
        let outside = BoxModelError::HingeOutsideOutline { start, end };
        let (a, b) = (self.points[start], self.points[end]);
        let tol = self.tolerance;
        if end == start + 1 || (start == 0 && end == n - 1) {
            return Err(outside);
        }
        for i in 0..n {
            let (ci, cj) = (i, (i + 1) % n);
            let (p, q) = (self.points[ci], self.points[cj]);
            let shared = [ci, cj].iter().find(|&&c| c == start || c == end).copied();
            let touches = match shared {
                // A side ending on the hinge: they must only meet there.
                Some(c) => {
                    let (other_side, far_hinge) = if c == ci {
                        (q, far(c, start, a, b))
                    } else {
                        (p, far(c, start, a, b))
                    };
                    point_segment_distance(other_side, a, b) <= tol
                        || point_segment_distance(far_hinge, p, q) <= tol
                }
                None => segment_distance(a, b, p, q) <= tol,
            };
            if touches {
                return Err(outside);
            }
        }
        // The open segment meets no side, so it is inside iff its middle is.
        if !point_in_polygon(0.5 * (a + b), &self.points) {
            return Err(outside);
        }
        // Nor may a side at either end run back along it (a hinge ending
        // one edge point past a corner, on a side that continues its
        // line, is the hinge up to the corner plus a stretch of outline).
        let back_cos = 10f64.to_radians().cos();
        for (e, other) in [(start, b), (end, a)] {
            let here = self.points[e];
            let w = (other - here).normalize_or_zero();
            for q in [(e + 1) % n, (e + n - 1) % n] {
                let u = (self.points[q] - here).normalize_or_zero();
                if u.dot(w) > back_cos {
                    return Err(outside);
                }
            }
        }
        // Nor may it run along a side, just inside the outline.
        let clearance = self.config.hinge_clearance;
        if clearance > 0.0 {
            let near_end = 1.5 * self.config.edge_spacing;
            let arc = self.arc_lengths();
            let perimeter = arc[n];
            let along = |i: usize, e: usize| {
                let d = (arc[i] - arc[e]).abs();
                d.min(perimeter - d)
            };
            let runs_along = (0..n).any(|i| {
                along(i, start) > near_end
                    && along(i, end) > near_end
                    && point_segment_distance(self.points[i], a, b) < clearance
            });
            if runs_along {
                return Err(outside);
            }
        }
        for (other, h) in self.hinges.iter().enumerate() {
            let (c, d) = (self.points[h.start], self.points[h.end]);
            let shared = [h.start, h.end]
                .into_iter()
                .find(|&e| e == start || e == end);
            let touches = match shared {
                Some(e) => {
                    let other_far = if e == h.start { d } else { c };
                    let this_far = if e == start { b } else { a };
                    point_segment_distance(other_far, a, b) <= tol
                        || point_segment_distance(this_far, c, d) <= tol
                }
                None => segment_distance(a, b, c, d) <= tol,
            };
            if touches {
                return Err(BoxModelError::HingesCross {
                    start,
                    end,
                    other,
                    other_start: h.start,
                    other_end: h.end,
                });
            }
        }
        self.hinges.push(Hinge { start, end });
        self.axes.push((a, b));
        self.rebuild_faces();
        Ok(self.hinges.len() - 1)
    }

    /// The edge-point positions `v(e_i)` in the canonical pose (m, z = 0
    /// dropped), clockwise, mean at the origin.
    pub fn edge_points(&self) -> &[DVec2] {
        &self.points
    }

    /// The outward unit normals `n̂(e_i)` in the canonical pose.
    pub fn normals(&self) -> &[DVec2] {
        &self.normals
    }

    /// The number of edge points N.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a model has at least 3 edge points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The hinges `h_1 … h_L` (index 0 is `h_1`).
    pub fn hinges(&self) -> &[Hinge] {
        &self.hinges
    }

    /// The faces: `faces()[0]` is the root face `f_0`, `faces()[i]` belongs
    /// to hinge `hinges()[i − 1]`.
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// The face `f(e_i)` an edge point belongs to. An edge point at a hinge
    /// end belongs to several faces; it is given to the lowest-numbered one
    /// (the thesis assigns it arbitrarily). `None` if `point` ≥ N.
    pub fn face_of(&self, point: usize) -> Option<usize> {
        self.point_face.get(point).copied()
    }

    /// The edge point at input vertex `vertex` of the polygon given to
    /// [`BoxModel::from_polygon`] (vertices are always edge points).
    pub fn vertex_edge_point(&self, vertex: usize) -> Option<usize> {
        self.vertex_points.get(vertex).copied()
    }

    /// Where the canonical origin (the mean edge point) is in the input
    /// polygon's coordinates (m): canonical = input − this.
    pub fn centre_in_input(&self) -> DVec2 {
        self.centre_in_input
    }

    /// The edge point nearest to `point` (canonical coordinates, m); the
    /// lowest index on ties, 0 for a non-finite point.
    pub fn nearest_edge_point(&self, point: DVec2) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, p) in self.points.iter().enumerate() {
            let d = p.distance_squared(point);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// The settings the model was built with.
    pub fn config(&self) -> &BoxModelConfig {
        &self.config
    }

    /// Removes every hinge: the outline's model, one face.
    pub fn clear_hinges(&mut self) {
        self.hinges.clear();
        self.axes.clear();
        self.rebuild_faces();
    }

    /// Hinge `hinge`'s axis, the line its face turns about (canonical
    /// frame, m): from its start to its end edge point, unless
    /// [`BoxModel::set_hinge_axis`] moved it.
    ///
    /// # Errors
    /// [`BoxModelError::NoSuchHinge`].
    pub fn hinge_axis(&self, hinge: usize) -> Result<(DVec2, DVec2), BoxModelError> {
        self.axes
            .get(hinge)
            .copied()
            .ok_or(BoxModelError::NoSuchHinge {
                index: hinge,
                hinges: self.hinges.len(),
            })
    }

    /// Places hinge `hinge`'s axis through `a` and `b` (canonical frame,
    /// m) instead of through its end edge points, so that a hinge can lie
    /// between edge points (the refinement of eq. 6.15 places it to a
    /// fraction of the spacing). Which edge points belong to which face
    /// stays as the end points say, so each of `a`, `b` must lie within
    /// one [`BoxModelConfig::edge_spacing`] of the hinge's start and end
    /// edge point respectively.
    ///
    /// # Errors
    /// [`BoxModelError::NoSuchHinge`];
    /// [`BoxModelError::HingeAxisTooFar`] for an end further than the
    /// spacing or not finite.
    pub fn set_hinge_axis(
        &mut self,
        hinge: usize,
        a: DVec2,
        b: DVec2,
    ) -> Result<(), BoxModelError> {
        let Some(h) = self.hinges.get(hinge).copied() else {
            return Err(BoxModelError::NoSuchHinge {
                index: hinge,
                hinges: self.hinges.len(),
            });
        };
        let limit = self.config.edge_spacing;
        for (end, at) in [(h.start, a), (h.end, b)] {
            let distance = at.distance(self.points[end]);
            if !(distance <= limit) {
                return Err(BoxModelError::HingeAxisTooFar {
                    hinge,
                    distance,
                    limit,
                });
            }
        }
        self.axes[hinge] = (a, b);
        Ok(())
    }

    /// Cumulative length along the contour up to each edge point (m);
    /// entry `n` is the perimeter.
    fn arc_lengths(&self) -> Vec<f64> {
        let n = self.points.len();
        let mut arc = Vec::with_capacity(n + 1);
        arc.push(0.0);
        for i in 0..n {
            let d = self.points[i].distance(self.points[(i + 1) % n]);
            arc.push(arc[i] + d);
        }
        arc
    }

    /// The area of face `face` (m², the flat outline of its boundary;
    /// `None` for an index out of range).
    pub fn face_area(&self, face: usize) -> Option<f64> {
        let f = self.faces.get(face)?;
        Some(signed_area(&self.polygon(&f.boundary)).abs())
    }

    /// Makes the face containing `point` (canonical frame, m) the root
    /// face, as [`BoxModelConfig::root_point`] does at construction: e.g.
    /// the face a gripper holds, which stays put while the others turn.
    /// The faces and their order are recomputed; edge points and hinges
    /// are unchanged.
    ///
    /// # Errors
    /// [`BoxModelError::NonFiniteRootPoint`].
    pub fn set_root_point(&mut self, point: DVec2) -> Result<(), BoxModelError> {
        if !point.is_finite() {
            return Err(BoxModelError::NonFiniteRootPoint {
                x: point.x,
                y: point.y,
            });
        }
        self.config.root_point = point;
        self.rebuild_faces();
        Ok(())
    }

    /// `T(f_i)` for every face (6.4.1): the pose of face `f_i`'s frame in
    /// the root face's frame for hinge angles `angles` (rad, one per hinge,
    /// `angles[i − 1]` for `f_i`). `T(f_0)` is the identity; a face frame
    /// sits on its hinge's start point with x along the hinge.
    ///
    /// # Errors
    /// [`BoxModelError::HingeAngleCount`], [`BoxModelError::NonFiniteAngle`].
    pub fn face_poses(&self, angles: &[f64]) -> Result<Vec<DAffine3>, BoxModelError> {
        let motions = self.face_motions(angles)?;
        Ok(motions
            .iter()
            .enumerate()
            .map(|(f, m)| match self.faces[f].hinge {
                Some(h) => *m * self.hinge_frame(h),
                None => DAffine3::IDENTITY,
            })
            .collect())
    }

    /// The rigid motion of every face's points: `face_motions(θ)[i]` maps a
    /// point of face `f_i` from the canonical (flat) pose to its place in
    /// the root frame, i.e. `T(f_i) · T_flat(f_i)⁻¹`. Each face turns by
    /// its angle about its hinge line, carried along by its parent's motion.
    ///
    /// # Errors
    /// [`BoxModelError::HingeAngleCount`], [`BoxModelError::NonFiniteAngle`].
    pub fn face_motions(&self, angles: &[f64]) -> Result<Vec<DAffine3>, BoxModelError> {
        if angles.len() != self.hinges.len() {
            return Err(BoxModelError::HingeAngleCount {
                expected: self.hinges.len(),
                got: angles.len(),
            });
        }
        if let Some((index, &value)) = angles.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(BoxModelError::NonFiniteAngle { index, value });
        }
        let mut motions = vec![DAffine3::IDENTITY; self.faces.len()];
        for &f in &self.order {
            let face = &self.faces[f];
            if let (Some(h), Some(parent)) = (face.hinge, face.parent) {
                let frame = self.hinge_frame(h);
                let turn = DAffine3::from_mat3(DMat3::from_rotation_x(angles[h]));
                motions[f] = motions[parent] * frame * turn * frame.inverse();
            }
        }
        Ok(motions)
    }

    /// The 3-D edge points and normals of the whole box (6.4.2: the model
    /// the tracker projects), for the box pose `world_from_box` (the root
    /// face's frame, e.g. `E_t` of eq. 6.11) and hinge angles `angles`
    /// (rad). Index i is edge point `e_i`.
    ///
    /// # Errors
    /// [`BoxModelError::HingeAngleCount`], [`BoxModelError::NonFiniteAngle`].
    pub fn posed_edge_points(
        &self,
        world_from_box: &RigidTransform,
        angles: &[f64],
    ) -> Result<Vec<PosedEdgePoint>, BoxModelError> {
        let world_from_box = world_from_box.to_affine();
        let motions: Vec<DAffine3> = self
            .face_motions(angles)?
            .into_iter()
            .map(|m| world_from_box * m)
            .collect();
        Ok(self
            .points
            .iter()
            .zip(&self.normals)
            .zip(&self.point_face)
            .map(|((p, n), &face)| PosedEdgePoint {
                position: motions[face].transform_point3(p.extend(0.0)),
                normal: motions[face].transform_vector3(n.extend(0.0)),
                face,
            })
            .collect())
    }

    /// The flat pose of hinge h's face frame in the root frame: origin at
    /// `e_j`, x towards `e_k`, z = root z.
    fn hinge_frame(&self, h: usize) -> DAffine3 {
        let (a, b) = self.axes[h];
        let d = b - a;
        DAffine3::from_rotation_translation(
            glam::DQuat::from_rotation_z(d.y.atan2(d.x)),
            a.extend(0.0),
        )
    }

    /// Split the outline along the hinges into faces, pick the root and
    /// number the faces by hinge (face h + 1 for hinge h).
    fn rebuild_faces(&mut self) {
        let n = self.points.len();
        let mut regions: Vec<Vec<usize>> = vec![(0..n).collect()];
        for h in &self.hinges {
            let (j, k) = (h.start, h.end);
            let mid = 0.5 * (self.points[j] + self.points[k]);
            let candidates: Vec<usize> = (0..regions.len())
                .filter(|&r| regions[r].contains(&j) && regions[r].contains(&k))
                .collect();
            let chosen = candidates
                .iter()
                .copied()
                .find(|&r| point_in_polygon(mid, &self.polygon(&regions[r])))
                .or(candidates.first().copied());
            let Some(r) = chosen else { continue };
            let region = std::mem::take(&mut regions[r]);
            let (Some(pj), Some(pk)) = (
                region.iter().position(|&e| e == j),
                region.iter().position(|&e| e == k),
            ) else {
                regions[r] = region;
                continue;
            };
            let (lo, hi) = (pj.min(pk), pj.max(pk));
            let first: Vec<usize> = region[lo..=hi].to_vec();
            let second: Vec<usize> = region[hi..].iter().chain(&region[..=lo]).copied().collect();
            regions[r] = first;
            regions.push(second);
        }
        // Which hinge each region edge is.
        let hinge_of: BTreeMap<(usize, usize), usize> = self
            .hinges
            .iter()
            .enumerate()
            .map(|(i, h)| ((h.start, h.end), i))
            .collect();
        let mut sides: Vec<Vec<usize>> = vec![Vec::new(); self.hinges.len()];
        for (r, region) in regions.iter().enumerate() {
            for (s, &u) in region.iter().enumerate() {
                let v = region[(s + 1) % region.len()];
                if let Some(&h) = hinge_of.get(&(u.min(v), u.max(v))) {
                    sides[h].push(r);
                }
            }
        }
        let root = self.root_region(&regions);
        // Breadth-first from the root over the hinges (a tree: L + 1 faces,
        // L hinges).
        let mut face_of_region = vec![usize::MAX; regions.len()];
        let mut faces: Vec<Option<Face>> = vec![None; self.hinges.len() + 1];
        face_of_region[root] = 0;
        let mut queue = VecDeque::from([root]);
        let mut order = Vec::with_capacity(faces.len());
        while let Some(r) = queue.pop_front() {
            let f = face_of_region[r];
            order.push(f);
            for (h, s) in sides.iter().enumerate() {
                if !s.contains(&r) {
                    continue;
                }
                for &other in s {
                    if other != r && face_of_region[other] == usize::MAX {
                        face_of_region[other] = h + 1;
                        faces[h + 1] = Some(Face {
                            boundary: Vec::new(),
                            hinge: Some(h),
                            parent: Some(f),
                        });
                        queue.push_back(other);
                    }
                }
            }
        }
        faces[0] = Some(Face {
            boundary: Vec::new(),
            hinge: None,
            parent: None,
        });
        let mut faces: Vec<Face> = faces
            .into_iter()
            .enumerate()
            .map(|(i, f)| {
                f.unwrap_or(Face {
                    boundary: Vec::new(),
                    hinge: i.checked_sub(1),
                    parent: None,
                })
            })
            .collect();
        for (r, region) in regions.into_iter().enumerate() {
            if let Some(face) = faces.get_mut(face_of_region[r]) {
                face.boundary = region;
            }
        }
        let mut point_face = vec![usize::MAX; n];
        for (f, face) in faces.iter().enumerate() {
            for &e in &face.boundary {
                point_face[e] = point_face[e].min(f);
            }
        }
        for pf in &mut point_face {
            if *pf == usize::MAX {
                *pf = 0;
            }
        }
        self.faces = faces;
        self.order = order;
        self.point_face = point_face;
    }

    fn polygon(&self, region: &[usize]) -> Vec<DVec2> {
        region.iter().map(|&e| self.points[e]).collect()
    }

    /// The region containing the root point, else the nearest (then the
    /// largest, then the first).
    fn root_region(&self, regions: &[Vec<usize>]) -> usize {
        let q = self.config.root_point;
        let mut best = (f64::INFINITY, f64::NEG_INFINITY, 0);
        for (r, region) in regions.iter().enumerate() {
            let poly = self.polygon(region);
            let dist = (0..poly.len())
                .map(|i| point_segment_distance(q, poly[i], poly[(i + 1) % poly.len()]))
                .fold(f64::INFINITY, f64::min);
            let dist = if dist > self.tolerance && point_in_polygon(q, &poly) {
                0.0
            } else {
                dist.max(self.tolerance)
            };
            let area = signed_area(&poly).abs();
            if dist < best.0 || (dist == best.0 && area > best.1) {
                best = (dist, area, r);
            }
        }
        best.2
    }
}

/// The hinge end other than `shared` (`a` is `e_start`, `b` is `e_end`).
fn far(shared: usize, start: usize, a: DVec2, b: DVec2) -> DVec2 {
    if shared == start { b } else { a }
}

/// Check the outline polygon; returns the geometric tolerance (m).
fn validate_polygon(v: &[DVec2]) -> Result<f64, BoxModelError> {
    let m = v.len();
    if m < 3 {
        return Err(BoxModelError::TooFewVertices { count: m });
    }
    if let Some((index, p)) = v.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(BoxModelError::NonFiniteVertex {
            index,
            x: p.x,
            y: p.y,
        });
    }
    let (lo, hi) = v
        .iter()
        .fold((v[0], v[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let diagonal = lo.distance(hi);
    if !diagonal.is_finite() {
        // Finite coordinates whose spread overflows: treat as not a face.
        return Err(BoxModelError::ZeroArea {
            area: f64::INFINITY,
        });
    }
    let tol = RELATIVE_TOLERANCE * diagonal;
    for i in 0..m {
        let next = (i + 1) % m;
        if v[i].distance(v[next]) <= tol {
            return Err(BoxModelError::DegenerateSide { index: i, next });
        }
    }
    for i in 0..m {
        let (a, b) = (v[i], v[(i + 1) % m]);
        for j in i + 1..m {
            let (c, d) = (v[j], v[(j + 1) % m]);
            let bad = if j == i + 1 {
                // Consecutive sides share b = c: they must not fold back.
                point_segment_distance(a, c, d) <= tol || point_segment_distance(d, a, b) <= tol
            } else if i == 0 && j == m - 1 {
                // The last side ends at a = v[0].
                point_segment_distance(b, c, d) <= tol || point_segment_distance(c, a, b) <= tol
            } else {
                segment_distance(a, b, c, d) <= tol
            };
            if bad {
                return Err(BoxModelError::SelfIntersecting {
                    first: i,
                    second: j,
                });
            }
        }
    }
    let area = signed_area(v).abs();
    if !(area > tol * diagonal) {
        return Err(BoxModelError::ZeroArea { area });
    }
    Ok(tol)
}

/// Normals perpendicular to the neighbour-to-neighbour direction, turned
/// left (outward for a clockwise contour).
fn contour_normals(points: &[DVec2]) -> Vec<DVec2> {
    let n = points.len();
    (0..n)
        .map(|i| {
            let prev = points[(i + n - 1) % n];
            let next = points[(i + 1) % n];
            let t = (next - prev)
                .try_normalize()
                .or_else(|| (next - points[i]).try_normalize())
                .unwrap_or(DVec2::X);
            DVec2::new(-t.y, t.x)
        })
        .collect()
}

/// Distance between segments ab and cd (0 if they cross).
fn segment_distance(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> f64 {
    let o1 = (b - a).perp_dot(c - a);
    let o2 = (b - a).perp_dot(d - a);
    let o3 = (d - c).perp_dot(a - c);
    let o4 = (d - c).perp_dot(b - c);
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return 0.0;
    }
    point_segment_distance(a, c, d)
        .min(point_segment_distance(b, c, d))
        .min(point_segment_distance(c, a, b))
        .min(point_segment_distance(d, a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helpers() {
        let sq = [DVec2::ZERO, DVec2::X, DVec2::ONE, DVec2::Y];
        assert_eq!(signed_area(&sq), 1.0);
        assert!(point_in_polygon(DVec2::splat(0.5), &sq));
        assert!(!point_in_polygon(DVec2::new(1.5, 0.5), &sq));
        assert_eq!(
            segment_distance(DVec2::ZERO, DVec2::ONE, DVec2::X, DVec2::Y),
            0.0
        );
        assert!(
            (segment_distance(
                DVec2::ZERO,
                DVec2::X,
                DVec2::new(0.0, 2.0),
                DVec2::new(1.0, 2.0)
            ) - 2.0)
                .abs()
                < 1e-15
        );
        assert!(
            (point_segment_distance(DVec2::new(2.0, 1.0), DVec2::ZERO, DVec2::X) - 2f64.sqrt())
                .abs()
                < 1e-15
        );
    }
}
