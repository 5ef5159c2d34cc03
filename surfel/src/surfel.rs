//! The surfel model 𝔖 = {𝔰₁, …, 𝔰_M} of thesis 4.2.3: position, normal,
//! radius and colour per surfel, stored as a struct of arrays.

use glam::{Affine3A, Vec3};

use crate::{OrganisedCloud, SurfelError};

/// A surfel model in its own (model) frame, as a struct of arrays: surfel
/// `i` is `positions()[i]`, `normals()[i]`, …
///
/// Per surfel: position 𝐯(𝔰) (metres, model frame), unit normal n̂(𝔰)
/// (model frame), radius r(𝔰) (metres, eq. 4.8), colour c(𝔰) (RGB), the
/// number of observations averaged into it, and the best view cosine
/// `|n̂_point · n̂_image|` seen so far (which decides colour updates,
/// 4.2.3.2).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfelModel {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    radii: Vec<f32>,
    colours: Vec<[u8; 3]>,
    observations: Vec<u32>,
    view_cos: Vec<f32>,
}

/// One surfel, by value (for building models and reading them back).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surfel {
    /// Position, metres, model frame.
    pub position: Vec3,
    /// Unit normal, model frame.
    pub normal: Vec3,
    /// Radius, metres.
    pub radius: f32,
    /// RGB colour.
    pub colour: [u8; 3],
    /// Number of observations averaged into the surfel (≥ 1).
    pub observations: u32,
    /// Best `|n̂ · n̂_image|` of the observations that set the colour, in [0, 1].
    pub view_cos: f32,
}

impl SurfelModel {
    /// An empty model.
    pub fn new() -> Self {
        Self::default()
    }

    /// Initialises a model from the first cloud (thesis 4.2.3): one surfel
    /// per valid point, with the point's position and normal mapped into the
    /// model frame by `model_from_camera`, its colour, and the radius of
    /// eq. 4.8 ([`crate::surfel_radius`]). Use `Affine3A::IDENTITY` to make
    /// the first camera frame the model frame.
    ///
    /// # Errors
    /// [`SurfelError::InvalidPose`] if `model_from_camera` is not finite.
    pub fn from_cloud(
        cloud: &OrganisedCloud,
        model_from_camera: Affine3A,
    ) -> Result<Self, SurfelError> {
        check_pose(model_from_camera, "model_from_camera")?;
        let mut model = Self::new();
        for i in cloud.valid_indices() {
            model.push(point_surfel(cloud, i, model_from_camera));
        }
        Ok(model)
    }

    /// Number of surfels M.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the model has no surfels.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Appends a surfel. Its normal is normalised; a surfel whose position,
    /// normal or radius is unusable (non-finite, zero normal, radius ≤ 0)
    /// is rejected with [`SurfelError::InvalidConfig`] naming the field.
    pub fn try_push(&mut self, s: Surfel) -> Result<(), SurfelError> {
        let bad = |parameter, value: f32, reason| SurfelError::InvalidConfig {
            parameter,
            value: f64::from(value),
            reason,
        };
        if !s.position.is_finite() {
            return Err(bad(
                "position",
                s.position.max_element(),
                "must be finite (metres)",
            ));
        }
        let Some(normal) = s.normal.try_normalize() else {
            return Err(bad(
                "normal",
                s.normal.length(),
                "must be finite and non-zero",
            ));
        };
        if !(s.radius > 0.0 && s.radius.is_finite()) {
            return Err(bad(
                "radius",
                s.radius,
                "must be finite and positive (metres)",
            ));
        }
        self.push(Surfel { normal, ..s });
        Ok(())
    }

    pub(crate) fn push(&mut self, s: Surfel) {
        self.positions.push(s.position);
        self.normals.push(s.normal);
        self.radii.push(s.radius);
        self.colours.push(s.colour);
        self.observations.push(s.observations.max(1));
        self.view_cos.push(s.view_cos.clamp(0.0, 1.0));
    }

    pub(crate) fn set(&mut self, i: usize, s: Surfel) {
        self.positions[i] = s.position;
        self.normals[i] = s.normal;
        self.radii[i] = s.radius;
        self.colours[i] = s.colour;
        self.observations[i] = s.observations;
        self.view_cos[i] = s.view_cos;
    }

    /// Surfel `i` by value, or `None` if `i >= len()`.
    pub fn get(&self, i: usize) -> Option<Surfel> {
        (i < self.len()).then(|| Surfel {
            position: self.positions[i],
            normal: self.normals[i],
            radius: self.radii[i],
            colour: self.colours[i],
            observations: self.observations[i],
            view_cos: self.view_cos[i],
        })
    }

    /// Positions 𝐯(𝔰), metres, model frame.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Unit normals n̂(𝔰), model frame.
    pub fn normals(&self) -> &[Vec3] {
        &self.normals
    }

    /// Radii r(𝔰), metres (eq. 4.8).
    pub fn radii(&self) -> &[f32] {
        &self.radii
    }

    /// Colours c(𝔰), RGB.
    pub fn colours(&self) -> &[[u8; 3]] {
        &self.colours
    }

    /// Observations averaged into each surfel.
    pub fn observations(&self) -> &[u32] {
        &self.observations
    }

    /// Best view cosine `|n̂ · n̂_image|` behind each surfel's colour.
    pub fn view_cos(&self) -> &[f32] {
        &self.view_cos
    }

    /// Moves every surfel by the rigid `new_from_model` (positions and
    /// normals), e.g. to re-express the model in another frame.
    ///
    /// # Errors
    /// [`SurfelError::InvalidPose`] if the transform is not finite.
    pub fn transform(&mut self, new_from_model: Affine3A) -> Result<(), SurfelError> {
        check_pose(new_from_model, "new_from_model")?;
        for (p, n) in self.positions.iter_mut().zip(&mut self.normals) {
            *p = new_from_model.transform_point3(*p);
            *n = new_from_model
                .transform_vector3(*n)
                .try_normalize()
                .unwrap_or(*n);
        }
        Ok(())
    }
}

/// The surfel that point `i` of `cloud` would become (4.2.3), in the model
/// frame.
pub(crate) fn point_surfel(
    cloud: &OrganisedCloud,
    i: usize,
    model_from_camera: Affine3A,
) -> Surfel {
    let n_c = cloud.normals()[i];
    Surfel {
        position: model_from_camera.transform_point3(cloud.points()[i]),
        normal: model_from_camera
            .transform_vector3(n_c)
            .try_normalize()
            .unwrap_or(n_c),
        radius: cloud.radii()[i],
        colour: cloud.colours()[i],
        observations: 1,
        view_cos: n_c.z.abs(),
    }
}

/// Rejects non-finite or singular poses.
pub(crate) fn check_pose(pose: Affine3A, name: &'static str) -> Result<(), SurfelError> {
    if !pose.is_finite() {
        return Err(SurfelError::InvalidPose {
            name,
            reason: "not finite",
        });
    }
    if pose.matrix3.determinant().abs() < 1e-6 {
        return Err(SurfelError::InvalidPose {
            name,
            reason: "rotation part is singular",
        });
    }
    Ok(())
}
