//! The surfel model 𝔖 = {𝔰₁, …, 𝔰_M} of thesis 4.2.3: position, normal,
//! radius and colour per surfel, stored as a struct of arrays, with the
//! confidence and merge bookkeeping of the confidence fusion rules
//! ([`crate::FusionRules::Confidence`], after Keller et al. 2013).

use glam::{Affine3A, Quat, Vec3};

use crate::{OrganisedCloud, SurfelError};

/// A surfel model in its own (model) frame, as a struct of arrays: surfel
/// `i` is `positions()[i]`, `normals()[i]`, …
///
/// Per surfel: position 𝐯(𝔰) (metres, model frame), unit normal n̂(𝔰)
/// (model frame), radius r(𝔰) (metres, eq. 4.8), colour c(𝔰) (RGB), the
/// number of observations averaged into it, the best view cosine
/// `|n̂_point · n̂_image|` seen so far (which decides colour updates,
/// 4.2.3.2), and the rotation of the view that took its colour
/// ([`SurfelModel::colour_views`], beyond the thesis: it says how the
/// colour was lit).
///
/// # Confidence and merge bookkeeping
///
/// Each surfel also carries an accumulated confidence c̄ (dimensionless,
/// Keller et al. 2013 §4.2: the sum of the weights α of the observations
/// behind it; [`SurfelModel::confidences`]) and the merge indices at which
/// it was created and last updated ([`SurfelModel::created_at`],
/// [`SurfelModel::updated_at`]).
///
/// The model keeps its own merge counter ([`SurfelModel::merge_count`]):
/// every [`crate::fuse`] under [`crate::FusionRules::Confidence`] advances
/// it by one before it touches the surfels, so a surfel created by merge
/// `k` has `created_at == k`, and its age after merge `n` is `n − k`
/// merges. The thesis rules ([`crate::FusionRules::Thesis`]) have no notion
/// of age and leave the counter alone; they give every observation weight
/// 1, so a model built by them alone has `confidence == observations`.
/// Surfels pushed by hand or read from a file are stamped with the current
/// counter.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfelModel {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    radii: Vec<f32>,
    colours: Vec<[u8; 3]>,
    observations: Vec<u32>,
    view_cos: Vec<f32>,
    colour_views: Vec<Quat>,
    confidences: Vec<f32>,
    created_at: Vec<u32>,
    updated_at: Vec<u32>,
    merge_count: u32,
    revision: Revision,
}

/// The identity of a model's contents ([`SurfelModel::revision`]): drawn
/// from a process-wide counter when a model is made and whenever its
/// surfels change, and copied by `clone`, so that two models with the
/// same revision hold the same surfels. Ignored by `==`, which compares
/// the surfels themselves.
#[derive(Clone, Copy, Debug)]
struct Revision(u64);

impl Revision {
    fn fresh() -> Self {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        Self(NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed))
    }
}

impl Default for Revision {
    fn default() -> Self {
        Self::fresh()
    }
}

impl PartialEq for Revision {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// The per-surfel bookkeeping of the confidence rules that [`Surfel`] does
/// not carry (a new public field in `Surfel` would break every struct
/// literal of it in users' code).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Bookkeeping {
    /// Accumulated confidence c̄ (Keller et al. 2013 §4.2).
    pub(crate) confidence: f32,
    /// Rotation `camera_from_model` of the view whose colour the surfel
    /// holds; [`NO_VIEW`] when unknown.
    pub(crate) colour_view: Quat,
    /// Merge index at which the surfel was created.
    pub(crate) created_at: u32,
    /// Merge index at which the surfel was last updated.
    pub(crate) updated_at: u32,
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
        let view = unit_rotation(model_from_camera.inverse());
        for i in cloud.valid_indices() {
            model.push(point_surfel(cloud, i, model_from_camera), view);
        }
        model.touch();
        Ok(model)
    }

    /// An identifier of the model's contents, for caches keyed on a model
    /// (such as [`crate::FacingSet`]): a new value whenever the surfels
    /// change (push, retain, transform, [`crate::fuse`]), kept by `clone`,
    /// so that equal revisions mean equal surfels. Not an ordering and not
    /// stable across runs.
    ///
    /// ```
    /// use amb_surfel::{Surfel, SurfelModel};
    /// use glam::Vec3;
    /// let mut m = SurfelModel::new();
    /// let empty = m.revision();
    /// m.try_push(Surfel { position: Vec3::Z, normal: -Vec3::Z, radius: 0.001,
    ///                     colour: [0; 3], observations: 1, view_cos: 1.0 })?;
    /// assert_ne!(m.revision(), empty);
    /// assert_eq!(m.clone().revision(), m.revision());
    /// # Ok::<(), amb_surfel::SurfelError>(())
    /// ```
    pub fn revision(&self) -> u64 {
        self.revision.0
    }

    /// Marks the surfels changed (a new [`SurfelModel::revision`]). The
    /// crate-internal writers (`push`, `push_with`, `write`, `truncate`)
    /// leave it to their callers, once per batch, rather than take a
    /// fresh value from the shared atomic counter for every surfel that
    /// [`crate::fuse`] writes.
    pub(crate) fn touch(&mut self) {
        self.revision = Revision::fresh();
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
    ///
    /// Its confidence is its observation count (weight 1 per observation,
    /// as under the thesis rules), and it is stamped as created and updated
    /// at the current [`SurfelModel::merge_count`]. Use
    /// [`SurfelModel::try_push_with_confidence`] to give another confidence.
    pub fn try_push(&mut self, s: Surfel) -> Result<(), SurfelError> {
        let confidence = s.observations.max(1) as f32;
        self.try_push_with_confidence(s, confidence)
    }

    /// Appends a surfel with accumulated confidence `confidence` (c̄ of
    /// Keller et al. 2013 §4.2, dimensionless, finite and ≥ 0), stamped as
    /// created and updated at the current [`SurfelModel::merge_count`].
    /// The surfel is checked as by [`SurfelModel::try_push`].
    ///
    /// # Errors
    /// [`SurfelError::InvalidConfig`] naming the field (`position`,
    /// `normal`, `radius` or `confidence`).
    pub fn try_push_with_confidence(
        &mut self,
        s: Surfel,
        confidence: f32,
    ) -> Result<(), SurfelError> {
        let bad = |parameter, value: f32, reason| SurfelError::InvalidConfig {
            parameter,
            value: f64::from(value),
            reason,
        };
        if !(confidence >= 0.0 && confidence.is_finite()) {
            return Err(bad(
                "confidence",
                confidence,
                "must be finite and non-negative",
            ));
        }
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
        let now = self.merge_count;
        self.touch();
        self.push_with(
            Surfel { normal, ..s },
            Bookkeeping {
                confidence,
                colour_view: NO_VIEW,
                created_at: now,
                updated_at: now,
            },
        );
        Ok(())
    }

    /// Every `stride`-th surfel (0, stride, 2·stride, …) as a new model
    /// with the same merge count: a coarse model for the first iterations
    /// of a coarse-to-fine alignment. `stride` 0 is taken as 1.
    ///
    /// ```
    /// use amb_surfel::{Surfel, SurfelModel};
    /// use glam::Vec3;
    /// let mut m = SurfelModel::new();
    /// for i in 0..10 {
    ///     let s = Surfel { position: Vec3::X * i as f32, normal: Vec3::Z, radius: 0.001,
    ///                      colour: [0; 3], observations: 1, view_cos: 1.0 };
    ///     m.try_push(s)?;
    /// }
    /// let coarse = m.every_nth(4);
    /// assert_eq!(coarse.len(), 3); // surfels 0, 4, 8
    /// assert_eq!(coarse.positions()[2], Vec3::X * 8.0);
    /// # Ok::<(), amb_surfel::SurfelError>(())
    /// ```
    pub fn every_nth(&self, stride: usize) -> SurfelModel {
        fn pick<T: Copy>(v: &[T], stride: usize) -> Vec<T> {
            v.iter().step_by(stride).copied().collect()
        }
        let stride = stride.max(1);
        SurfelModel {
            positions: pick(&self.positions, stride),
            normals: pick(&self.normals, stride),
            radii: pick(&self.radii, stride),
            colours: pick(&self.colours, stride),
            observations: pick(&self.observations, stride),
            view_cos: pick(&self.view_cos, stride),
            colour_views: pick(&self.colour_views, stride),
            confidences: pick(&self.confidences, stride),
            created_at: pick(&self.created_at, stride),
            updated_at: pick(&self.updated_at, stride),
            merge_count: self.merge_count,
            revision: Revision::fresh(),
        }
    }

    /// Keeps the surfels `i` for which `keep[i]` is true, in order (e.g. to
    /// drop the surfels a motion test found not to belong to the object).
    ///
    /// ```
    /// use amb_surfel::{Surfel, SurfelModel};
    /// use glam::Vec3;
    /// let mut m = SurfelModel::new();
    /// for i in 0..4 {
    ///     let s = Surfel { position: Vec3::X * i as f32, normal: Vec3::Z, radius: 0.001,
    ///                      colour: [0; 3], observations: 1, view_cos: 1.0 };
    ///     m.try_push(s)?;
    /// }
    /// m.retain(&[true, false, false, true])?;
    /// assert_eq!(m.positions(), &[Vec3::ZERO, Vec3::X * 3.0]);
    /// # Ok::<(), amb_surfel::SurfelError>(())
    /// ```
    ///
    /// # Errors
    /// [`SurfelError::InvalidConfig`] if `keep` is not one flag per surfel
    /// (the model is unchanged then).
    pub fn retain(&mut self, keep: &[bool]) -> Result<(), SurfelError> {
        if keep.len() != self.len() {
            return Err(SurfelError::InvalidConfig {
                parameter: "keep",
                value: keep.len() as f64,
                reason: "must hold one flag per surfel",
            });
        }
        fn pick<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut i = 0;
            v.retain(|_| {
                i += 1;
                keep[i - 1]
            });
        }
        pick(&mut self.positions, keep);
        pick(&mut self.normals, keep);
        pick(&mut self.radii, keep);
        pick(&mut self.colours, keep);
        pick(&mut self.observations, keep);
        pick(&mut self.view_cos, keep);
        pick(&mut self.colour_views, keep);
        pick(&mut self.confidences, keep);
        pick(&mut self.created_at, keep);
        pick(&mut self.updated_at, keep);
        self.touch();
        Ok(())
    }

    /// Appends a surfel with confidence = observations, stamped now, whose
    /// colour was seen from a camera rotated by `colour_view`
    /// (`camera_from_model`). Leaves the revision to the caller
    /// ([`SurfelModel::touch`]).
    pub(crate) fn push(&mut self, s: Surfel, colour_view: Quat) {
        let now = self.merge_count;
        self.push_with(
            s,
            Bookkeeping {
                confidence: s.observations.max(1) as f32,
                colour_view,
                created_at: now,
                updated_at: now,
            },
        );
    }

    /// Appends a surfel with its bookkeeping. Leaves the revision to the
    /// caller ([`SurfelModel::touch`]).
    pub(crate) fn push_with(&mut self, s: Surfel, b: Bookkeeping) {
        self.positions.push(s.position);
        self.normals.push(s.normal);
        self.radii.push(s.radius);
        self.colours.push(s.colour);
        self.observations.push(s.observations.max(1));
        self.view_cos.push(s.view_cos.clamp(0.0, 1.0));
        self.colour_views.push(b.colour_view);
        self.confidences.push(b.confidence);
        self.created_at.push(b.created_at);
        self.updated_at.push(b.updated_at);
    }

    /// Surfel `i` and its bookkeeping. `i < len()` (a bug otherwise).
    #[inline(always)]
    pub(crate) fn read(&self, i: usize) -> (Surfel, Bookkeeping) {
        (
            Surfel {
                position: self.positions[i],
                normal: self.normals[i],
                radius: self.radii[i],
                colour: self.colours[i],
                observations: self.observations[i],
                view_cos: self.view_cos[i],
            },
            Bookkeeping {
                confidence: self.confidences[i],
                colour_view: self.colour_views[i],
                created_at: self.created_at[i],
                updated_at: self.updated_at[i],
            },
        )
    }

    /// Overwrites surfel `i` and its bookkeeping. `i < len()`. Leaves the
    /// revision to the caller ([`SurfelModel::touch`]).
    #[inline(always)]
    pub(crate) fn write(&mut self, i: usize, s: Surfel, b: Bookkeeping) {
        self.positions[i] = s.position;
        self.normals[i] = s.normal;
        self.radii[i] = s.radius;
        self.colours[i] = s.colour;
        self.observations[i] = s.observations;
        self.view_cos[i] = s.view_cos;
        self.colour_views[i] = b.colour_view;
        self.confidences[i] = b.confidence;
        self.created_at[i] = b.created_at;
        self.updated_at[i] = b.updated_at;
    }

    /// Keeps the first `len` surfels of every array (after an in-place,
    /// order-preserving compaction). Leaves the revision to the caller
    /// ([`SurfelModel::touch`]).
    pub(crate) fn truncate(&mut self, len: usize) {
        self.positions.truncate(len);
        self.normals.truncate(len);
        self.radii.truncate(len);
        self.colours.truncate(len);
        self.observations.truncate(len);
        self.view_cos.truncate(len);
        self.colour_views.truncate(len);
        self.confidences.truncate(len);
        self.created_at.truncate(len);
        self.updated_at.truncate(len);
    }

    /// Advances the merge counter by one (saturating) and returns the new
    /// merge index.
    pub(crate) fn advance_merge_count(&mut self) -> u32 {
        self.merge_count = self.merge_count.saturating_add(1);
        self.merge_count
    }

    /// Surfel `i` by value, or `None` if `i >= len()`.
    pub fn get(&self, i: usize) -> Option<Surfel> {
        (i < self.len()).then(|| self.read(i).0)
    }

    /// Positions 𝐯(𝔰), metres, model frame.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Mean of the surfels' positions, metres, model frame; `None` for an
    /// empty model.
    ///
    /// ```
    /// use amb_surfel::SurfelModel;
    /// assert_eq!(SurfelModel::new().centroid(), None);
    /// ```
    pub fn centroid(&self) -> Option<Vec3> {
        (!self.positions.is_empty())
            .then(|| self.positions.iter().copied().sum::<Vec3>() / self.positions.len() as f32)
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

    /// Per surfel, the rotation `camera_from_model` of the view whose
    /// colour it holds (the view that set c(𝔰): the most head-on so far),
    /// or [`NO_VIEW`] (the zero quaternion) where it is not known (surfels
    /// pushed with [`SurfelModel::try_push`] or read from a PLY file).
    ///
    /// With a light fixed relative to the camera it says how the surfel was
    /// lit when its colour was taken: its normal in that camera is
    /// `colour_views()[i] * normals()[i]`. `amb-icp`'s photometric term
    /// relights colours with it. [`SurfelModel::transform`] keeps it
    /// consistent with the moved normals.
    pub fn colour_views(&self) -> &[Quat] {
        &self.colour_views
    }

    /// Accumulated confidence c̄ of each surfel, dimensionless: the sum of
    /// the weights α of the observations fused into it (Keller et al. 2013,
    /// "Real-time 3D reconstruction in dynamic scenes using point-based
    /// fusion", 3DV, doi:10.1109/3DV.2013.9, §4.2; see
    /// [`crate::ConfidenceRules::observation_weight`]). Under the thesis
    /// rules every observation weighs 1.
    pub fn confidences(&self) -> &[f32] {
        &self.confidences
    }

    /// Merge index ([`SurfelModel::merge_count`]) at which each surfel was
    /// created (or last replaced by the thesis rules).
    pub fn created_at(&self) -> &[u32] {
        &self.created_at
    }

    /// Merge index at which each surfel was last updated by an observation
    /// (averaged in, or confirmed by a coarser view).
    pub fn updated_at(&self) -> &[u32] {
        &self.updated_at
    }

    /// Number of merges under the confidence rules so far (the model's
    /// clock; 0 for a new, initialised or loaded model). See the type docs.
    pub fn merge_count(&self) -> u32 {
        self.merge_count
    }

    /// Moves every surfel by the rigid `new_from_model` (positions and
    /// normals), e.g. to re-express the model in another frame.
    ///
    /// # Errors
    /// [`SurfelError::InvalidPose`] if the transform is not finite.
    pub fn transform(&mut self, new_from_model: Affine3A) -> Result<(), SurfelError> {
        check_pose(new_from_model, "new_from_model")?;
        self.touch();
        for (p, n) in self.positions.iter_mut().zip(&mut self.normals) {
            *p = new_from_model.transform_point3(*p);
            *n = new_from_model
                .transform_vector3(*n)
                .try_normalize()
                .unwrap_or(*n);
        }
        // camera_from_new = camera_from_model · model_from_new.
        let model_from_new = unit_rotation(new_from_model).inverse();
        for q in &mut self.colour_views {
            if *q != NO_VIEW {
                *q = (*q * model_from_new).normalize();
            }
        }
        Ok(())
    }
}

/// The colour view of a surfel whose capturing view is not known (see
/// [`SurfelModel::colour_views`]): the zero quaternion.
pub const NO_VIEW: Quat = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);

/// The rotation of a rigid `a_from_b` as a unit quaternion.
pub(crate) fn unit_rotation(a_from_b: Affine3A) -> Quat {
    Quat::from_mat3a(&a_from_b.matrix3).normalize()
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
