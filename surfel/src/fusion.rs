//! Merging an aligned point cloud into the surfel model: the rules of
//! thesis 4.2.3.2 (a simplified form of Weise et al. 2009, "In-hand
//! scanning with online loop closure", doi:10.1109/ICCVW.2009.5457479) and,
//! selectable beside them, the confidence-weighted rules of point-based
//! fusion (Keller et al. 2013, "Real-time 3D reconstruction in dynamic
//! scenes using point-based fusion", 3DV, doi:10.1109/3DV.2013.9, §4; as
//! used by ElasticFusion, Whelan et al. 2016, "ElasticFusion: Real-time
//! dense SLAM and light source estimation", IJRR,
//! doi:10.1177/0278364916669237, §3).

use amb_hw::Intrinsics;
use glam::{Affine3A, Quat, Vec2, Vec3};

use crate::association::{Associator, Match, ray_direction};
use crate::surfel::{Bookkeeping, check_pose, point_surfel, unit_rotation};
use crate::{OrganisedCloud, Surfel, SurfelError, SurfelModel};

/// Parameters of [`fuse`]: the distance threshold and which update rules
/// to apply.
///
/// `Default` is the thesis ([`FusionConfig::thesis`]); the confidence rules
/// are [`FusionConfig::confidence`].
///
/// ```
/// use amb_surfel::{FusionConfig, FusionRules};
/// let c = FusionConfig::default();
/// assert_eq!(c.d_max, 0.010); // metres
/// assert_eq!(c.rules, FusionRules::Thesis);
/// assert_eq!(c, FusionConfig::thesis());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FusionConfig {
    /// Distance threshold along the view ray between a surfel and its
    /// matched point, metres (d_max in 4.2.3.2). Default 0.010 m. Both
    /// rule sets use it: it separates "same surface" from "in front" and
    /// "behind" (free space).
    pub d_max: f32,
    /// Which update rules to apply. Default [`FusionRules::Thesis`].
    pub rules: FusionRules,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self::thesis()
    }
}

impl FusionConfig {
    /// The rules of thesis 4.2.3.2 with d_max = 10 mm.
    pub fn thesis() -> Self {
        Self {
            d_max: 0.010,
            rules: FusionRules::Thesis,
        }
    }

    /// The confidence rules ([`ConfidenceRules::default`]) with the
    /// thesis's d_max = 10 mm.
    ///
    /// ```
    /// use amb_surfel::{ConfidenceRules, FusionConfig, FusionRules};
    /// let c = FusionConfig::confidence();
    /// assert_eq!(c.d_max, 0.010); // metres
    /// assert_eq!(c.rules, FusionRules::Confidence(ConfidenceRules::default()));
    /// ```
    pub fn confidence() -> Self {
        Self {
            d_max: 0.010,
            rules: FusionRules::Confidence(ConfidenceRules::default()),
        }
    }

    /// Checks that `d_max` is finite and positive and that the rules'
    /// parameters are in range ([`ConfidenceRules::validate`]).
    ///
    /// # Errors
    /// [`SurfelError::InvalidConfig`] naming the first bad parameter.
    pub fn validate(&self) -> Result<(), SurfelError> {
        if !(self.d_max > 0.0 && self.d_max.is_finite()) {
            return Err(SurfelError::InvalidConfig {
                parameter: "d_max",
                value: f64::from(self.d_max),
                reason: "must be finite and positive (metres)",
            });
        }
        match &self.rules {
            FusionRules::Thesis => Ok(()),
            FusionRules::Confidence(rules) => rules.validate(),
        }
    }
}

/// Which update rules [`fuse`] applies.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum FusionRules {
    /// Thesis 4.2.3.2: every observation weighs 1 (running average), the
    /// z-buffer winner is replaced when its point is more than d_max behind
    /// it, nothing is ever removed.
    #[default]
    Thesis,
    /// Keller et al. 2013 / ElasticFusion: confidence-weighted average,
    /// merges gated by radius, culling of unconfirmed surfels and of
    /// free-space violators.
    Confidence(ConfidenceRules),
}

/// Parameters of the confidence rules ([`FusionRules::Confidence`]).
///
/// Keller et al. 2013 (§4.1–4.3) and ElasticFusion (Whelan et al. 2016,
/// §3) fuse every frame of a hand-held camera at 30 Hz and call a surfel
/// stable at c̄ ≥ 10. Here a cloud is merged once per φ_model = 5° of
/// wrist turn (4.2.3.2), about 36 merges for the 180° turn, and a surface
/// patch stays in view for only part of the turn, so the stability
/// threshold and the age limit are scaled to merges, not frames (see the
/// fields).
///
/// How the defaults were chosen: on a synthetic 180° turn (three spheres
/// at 0.6 m, 320x240 camera, Kinect-like depth noise, a 0.5° / 1 mm pose
/// error at each merge; the test
/// `confidence_defaults_remove_misplaced_surfels_of_a_noisy_turn_and_keep_coverage`),
/// c_stable = 2 with t_max = 8 cut the share of surfels more than 5 mm off
/// the surface from 2.2 % (thesis rules) to 1.4 % and the 95th-percentile
/// distance from 3.3 mm to 2.4 mm, for 7 % less coverage; (1.5, 8) and
/// (2, 10) were within noise of it, and ElasticFusion's (10, 20) lost a
/// quarter of the coverage. The radius gate made no measurable difference
/// between 1.5 and ∞ there (the object turns at constant depth); 1.0–1.2
/// refused ordinary oblique views and made the model worse. The hand-model
/// example is where the choice between these rules and the thesis's is to
/// be measured.
///
/// ```
/// let r = amb_surfel::ConfidenceRules::default();
/// assert_eq!(r.sigma, 0.6);             // Keller et al. 2013, §4.1
/// assert_eq!(r.radius_gate, 1.5);       // 1 + ε, Keller et al. 2013, §4.2
/// assert_eq!(r.stable_confidence, 2.0); // c_stable, dimensionless
/// assert_eq!(r.unstable_max_age, 8);    // t_max, merges (40° of turn)
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfidenceRules {
    /// Width σ of the radial confidence γ = exp(−ρ² / (2σ²)), with ρ the
    /// distance of the pixel from the principal point divided by the half
    /// image diagonal (dimensionless; Keller et al. 2013, §4.1). Default
    /// 0.6 (Keller et al.; ElasticFusion): γ ≈ 0.25 in the image corners.
    pub sigma: f32,
    /// Radius gate 1 + ε, dimensionless: an observation within d_max is
    /// averaged into its surfel only if its radius (eq. 4.8) is at most
    /// `radius_gate` × the surfel's radius (Keller et al. 2013, §4.2, and
    /// ElasticFusion use 1 + ε = 1.5). A coarser observation (farther, or
    /// more oblique: at the same depth a view more than ≈ 48° from head-on
    /// of a surfel first seen head-on) only adds its weight to the
    /// surfel's confidence, as in ElasticFusion: it is evidence that the
    /// surface is there, but averaging its blurrier sample in would smear
    /// the finer one. Must be ≥ 1 (a gate below 1 would refuse even a
    /// second view from the same place). Default 1.5.
    pub radius_gate: f32,
    /// Confidence c_stable at which a surfel counts as confirmed,
    /// dimensionless (a sum of weights α ≤ 1). ElasticFusion uses 10 at
    /// one fusion per frame; at one merge per 5°, a centred, head-on
    /// surfel gains about 1 per merge while it wins its pixel, and a
    /// spurious one (a noise spike, a misaligned edge) is seen once, so 2
    /// — "seen well about twice" — separates them without culling the
    /// surfels a 180° turn keeps in view for only a few merges. Default
    /// 2.0.
    pub stable_confidence: f32,
    /// Age t_max, in merges, after which a surfel still below
    /// `stable_confidence` is removed: removed after merge `n` if
    /// `n − created_at > unstable_max_age` and c̄ < c_stable (Keller et al.
    /// 2013, §4.3; ElasticFusion uses 20 frames). 0 removes an unconfirmed
    /// surfel at the first merge after it was created. Default 8 merges
    /// (40° of wrist turn at φ_model = 5°), long enough for a surface patch
    /// that comes into view to be seen again from a few directions.
    pub unstable_max_age: u32,
}

impl Default for ConfidenceRules {
    fn default() -> Self {
        Self {
            sigma: 0.6,
            radius_gate: 1.5,
            stable_confidence: 2.0,
            unstable_max_age: 8,
        }
    }
}

impl ConfidenceRules {
    /// Checks that `sigma` is finite and positive, `radius_gate` finite and
    /// ≥ 1, and `stable_confidence` finite and ≥ 0.
    ///
    /// # Errors
    /// [`SurfelError::InvalidConfig`] naming the first bad parameter.
    pub fn validate(&self) -> Result<(), SurfelError> {
        let bad = |parameter, value: f32, reason| {
            Err(SurfelError::InvalidConfig {
                parameter,
                value: f64::from(value),
                reason,
            })
        };
        if !(self.sigma > 0.0 && self.sigma.is_finite()) {
            return bad(
                "sigma",
                self.sigma,
                "must be finite and positive (fraction of the half image diagonal)",
            );
        }
        if !(self.radius_gate >= 1.0 && self.radius_gate.is_finite()) {
            return bad("radius_gate", self.radius_gate, "must be finite and >= 1");
        }
        if !(self.stable_confidence >= 0.0 && self.stable_confidence.is_finite()) {
            return bad(
                "stable_confidence",
                self.stable_confidence,
                "must be finite and non-negative",
            );
        }
        Ok(())
    }

    /// Weight α ∈ [0, 1] of one observation, dimensionless:
    /// α = γ · |n̂ · r̂|, the radial confidence γ of [`radial_weight`]
    /// (Keller et al. 2013, §4.1) times the view-angle factor of
    /// [`view_weight`].
    ///
    /// # Arguments
    /// - `intrinsics`: the camera of the observation;
    /// - `pixel`: pixel coordinates (px) of the observation;
    /// - `point_in_camera`: the observed point, metres, camera frame;
    /// - `normal_in_camera`: its unit normal, camera frame.
    pub fn observation_weight(
        &self,
        intrinsics: &Intrinsics,
        pixel: Vec2,
        point_in_camera: Vec3,
        normal_in_camera: Vec3,
    ) -> f32 {
        radial_weight(intrinsics, pixel, self.sigma)
            * view_weight(point_in_camera, normal_in_camera)
    }
}

/// Radial confidence of Keller et al. 2013, §4.1: γ = exp(−ρ² / (2σ²)),
/// dimensionless in (0, 1], with ρ = ‖u − c‖ / ‖(width/2, height/2)‖ the
/// distance of pixel `u` (px) from the principal point `c = (cx, cy)`
/// divided by the half image diagonal (as in ElasticFusion). Lenses are
/// worst and depth noisiest towards the image border. `sigma` must be
/// positive ([`ConfidenceRules::validate`]); otherwise γ = 1 everywhere.
///
/// ```
/// use amb_hw::Intrinsics;
/// use amb_surfel::fusion::radial_weight;
/// use glam::Vec2;
/// let k = Intrinsics { width: 640, height: 480, fx: 525.0, fy: 525.0, cx: 320.0, cy: 240.0 };
/// assert_eq!(radial_weight(&k, Vec2::new(320.0, 240.0), 0.6), 1.0);
/// // A corner is one half diagonal away: γ = exp(−1 / 0.72) ≈ 0.249.
/// assert!((radial_weight(&k, Vec2::new(0.0, 0.0), 0.6) - 0.2494).abs() < 1e-4);
/// ```
pub fn radial_weight(intrinsics: &Intrinsics, pixel: Vec2, sigma: f32) -> f32 {
    RadialWeight::new(intrinsics, sigma).at(pixel)
}

/// View-angle factor |n̂ · r̂| ∈ [0, 1], dimensionless: the cosine of the
/// angle between the observed normal `normal_in_camera` and the view ray
/// r̂ through `point_in_camera` (metres, camera frame). Depth from a
/// structured-light camera is noisier, and the normal from the height map
/// less reliable, the more grazing the view; the ray (not the optical
/// axis) gives the true angle of incidence for a pinhole camera. This is
/// this crate's choice: Keller et al. 2013 weigh by γ alone and mention the
/// incidence angle only as a possible extension.
///
/// ```
/// use amb_surfel::fusion::view_weight;
/// use glam::Vec3;
/// let p = Vec3::new(0.0, 0.0, 1.0);
/// assert_eq!(view_weight(p, Vec3::NEG_Z), 1.0);
/// let grazing = Vec3::new(0.0, -(80f32.to_radians().sin()), -(80f32.to_radians().cos()));
/// assert!((view_weight(p, grazing) - 0.1736).abs() < 1e-4); // cos 80°
/// ```
#[inline]
pub fn view_weight(point_in_camera: Vec3, normal_in_camera: Vec3) -> f32 {
    view_cosine(normal_in_camera, ray_direction(point_in_camera))
}

/// |n̂ · r̂| clamped to [0, 1] (0 for non-finite input), with `ray` unit.
#[inline]
fn view_cosine(normal: Vec3, ray: Vec3) -> f32 {
    let c = normal.dot(ray).abs();
    if c.is_finite() { c.min(1.0) } else { 0.0 }
}

/// The radial confidence with its constants folded. γ is separable,
/// exp(−(du² + dv²)s) = exp(−du²s) · exp(−dv²s), so [`RadialTable`] can
/// tabulate it per column and per row; both evaluate the same product.
#[derive(Clone, Copy)]
struct RadialWeight {
    centre: Vec2,
    /// 1 / (2σ² · R²), R the half image diagonal in pixels.
    scale: f32,
}

impl RadialWeight {
    fn new(k: &Intrinsics, sigma: f32) -> Self {
        let half_diagonal_sq = (k.width as f32 / 2.0).powi(2) + (k.height as f32 / 2.0).powi(2);
        let denom = 2.0 * sigma * sigma * half_diagonal_sq;
        Self {
            centre: Vec2::new(k.cx, k.cy),
            scale: if denom > 0.0 { 1.0 / denom } else { 0.0 },
        }
    }

    /// exp(−d²s) for an offset `d` (px) along one image axis.
    #[inline]
    fn factor(&self, d: f32) -> f32 {
        let f = (-(d * d) * self.scale).exp();
        if f.is_finite() { f } else { 0.0 }
    }

    #[inline]
    fn at(&self, pixel: Vec2) -> f32 {
        self.factor(pixel.x - self.centre.x) * self.factor(pixel.y - self.centre.y)
    }
}

/// γ of every pixel of a `width x height` image as one factor per column
/// and one per row: width + height `exp`s per frame instead of one per
/// observation.
struct RadialTable {
    columns: Vec<f32>,
    rows: Vec<f32>,
    width: usize,
}

impl RadialTable {
    fn new(k: &Intrinsics, sigma: f32) -> Self {
        let r = RadialWeight::new(k, sigma);
        Self {
            columns: (0..k.width)
                .map(|u| r.factor(u as f32 - r.centre.x))
                .collect(),
            rows: (0..k.height)
                .map(|v| r.factor(v as f32 - r.centre.y))
                .collect(),
            width: k.width as usize,
        }
    }

    /// γ at row-major slot `pix` (0 outside the image).
    #[inline]
    fn at(&self, pix: usize) -> f32 {
        let (u, v) = (pix % self.width.max(1), pix / self.width.max(1));
        match (self.columns.get(u), self.rows.get(v)) {
            (Some(c), Some(r)) => c * r,
            _ => 0.0,
        }
    }
}

/// Unit view ray through a valid cloud point (finite, z > 0, so never
/// zero: no check needed).
#[inline]
fn ray_of_valid(q: Vec3) -> Vec3 {
    q * q.length_recip()
}

/// What [`fuse`] did, per rule.
///
/// Every match falls in exactly one of `averaged`, `radius_gated`,
/// `replaced`, `ignored_in_front` and (confidence rules) the z-buffer
/// winners among `culled_free_space`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FusionReport {
    /// Surfels created from points that no surviving surfel claims (no
    /// visible surfel at the pixel; or, under the confidence rules, the
    /// pixel's surfels were culled as free-space violators).
    pub added: usize,
    /// Surfels updated by the (running or confidence-weighted) average
    /// (|Δ| ≤ d_max; confidence rules: and the radius passes the gate).
    pub averaged: usize,
    /// Confidence rules: matches within d_max whose observation is coarser
    /// than the radius gate allows; only the surfel's confidence was
    /// raised.
    pub radius_gated: usize,
    /// Thesis rules: surfels replaced by a point more than d_max behind
    /// them.
    pub replaced: usize,
    /// Matches ignored because the point is more than d_max in front of
    /// its surfel (a possible occluder).
    pub ignored_in_front: usize,
    /// Confidence rules: surfels removed because they stayed below
    /// c_stable for more than t_max merges (Keller et al. 2013, §4.3).
    pub culled_unstable: usize,
    /// Confidence rules: visible surfels removed because the point observed
    /// at their pixel is more than d_max behind them: the camera sees
    /// through them (free-space violation; ElasticFusion §3).
    pub culled_free_space: usize,
}

/// Merges `cloud` into `model`, with `camera_from_model` the aligned pose
/// (e.g. from ICP, eq. 4.9), by the rules `config.rules` select.
///
/// Both rule sets match surfels and points by projective association
/// ([`associate`](crate::associate)) and measure Δ = (𝐯_c(𝔰) − 𝐯(𝔭)) · r̂, the signed
/// distance of a surfel from a point along the point's view ray r̂ (the
/// thesis writes Δ = v_z(𝔰) − v_z(𝔭); along the ray is the same test for
/// points off the optical axis). Positive Δ: the surfel is behind the
/// point.
///
/// # Thesis rules (4.2.3.2), [`FusionRules::Thesis`]
///
/// For each match (the z-buffer winner at a pixel with a valid point):
/// - Δ < −d_max: the point is far behind the surfel; the surfel is wrong
///   and is replaced by a new surfel made from the point;
/// - Δ > d_max: the point is far in front (an occluder); ignored;
/// - otherwise the point is a new observation: position and normal
///   become the running average over the observations, the radius
///   (eq. 4.8) the smaller of the two, and the colour the point's if the
///   point's normal is closer to the camera axis than every earlier
///   observation's (`|n̂_c · ẑ|` larger).
///
/// Then every valid point whose pixel no visible surfel covers becomes a
/// new surfel. Each observation weighs 1 (confidence += 1); the model's
/// merge counter is left alone.
///
/// # Confidence rules (Keller et al. 2013 §4; ElasticFusion §3), [`FusionRules::Confidence`]
///
/// The merge counter advances to `n = merge_count + 1`. Each observation
/// weighs α = γ · |n̂ · r̂| ([`ConfidenceRules::observation_weight`]). In
/// one order-preserving pass over the surfels:
/// - a match with |Δ| ≤ d_max whose point's radius is at most
///   `radius_gate` × the surfel's is averaged in with weight α against
///   the surfel's confidence c̄: 𝐯 ← (c̄𝐯 + α𝐯_obs)/(c̄ + α),
///   n̂ ← normalise(c̄n̂ + αn̂_obs), c̄ ← c̄ + α; radius and colour follow
///   the thesis rules (smaller radius, most head-on colour);
/// - a match with |Δ| ≤ d_max but a coarser point only raises c̄ by α;
/// - a match with Δ > d_max (occluder in front) is ignored;
/// - every visible surfel — facing the camera and projecting into the
///   image, the winner or not — whose pixel's point is more than d_max
///   behind it (Δ < −d_max) is removed: the camera sees through it;
/// - every surfel with c̄ < c_stable and `n − created_at > t_max` is
///   removed.
///
/// Then every valid point whose pixel no surviving surfel claims (the
/// surviving winner, or a surviving visible surfel within d_max of the
/// point) becomes a new surfel with c̄ = α, created at merge `n`.
///
/// To start a model under the confidence rules, fuse the first cloud into
/// [`SurfelModel::new`]: every point becomes a surfel with its weight as
/// confidence ([`SurfelModel::from_cloud`] gives confidence 1).
///
/// # Performance
/// O(M + width·height): one association, one pass over the surfels (the
/// confidence rules transform each surfel once more to test every visible
/// one for free space), one pass over the pixels; no allocation per surfel.
/// See `benches/fusion.rs`.
///
/// # Errors
/// [`SurfelError::InvalidConfig`] for a bad `config`,
/// [`SurfelError::InvalidPose`] for a non-finite or singular pose.
pub fn fuse(
    model: &mut SurfelModel,
    cloud: &OrganisedCloud,
    camera_from_model: Affine3A,
    config: &FusionConfig,
) -> Result<FusionReport, SurfelError> {
    config.validate()?;
    let assoc = Assoc::new(model, cloud, camera_from_model)?;
    let model_from_camera = camera_from_model.inverse();
    check_pose(model_from_camera, "model_from_camera")?;
    let poses = Poses {
        camera_from_model,
        model_from_camera,
    };
    // The inputs are valid: the surfels change from here on.
    model.touch();
    Ok(match &config.rules {
        FusionRules::Thesis => fuse_thesis(model, cloud, poses, config.d_max, &assoc),
        FusionRules::Confidence(rules) => {
            fuse_confidence(model, cloud, poses, config.d_max, rules, assoc)
        }
    })
}

#[derive(Clone, Copy)]
struct Poses {
    camera_from_model: Affine3A,
    model_from_camera: Affine3A,
}

/// The rules of 4.2.3.2, exactly as before the confidence rules existed.
fn fuse_thesis(
    model: &mut SurfelModel,
    cloud: &OrganisedCloud,
    poses: Poses,
    d_max: f32,
    assoc: &Assoc,
) -> FusionReport {
    let now = model.merge_count();
    let view = unit_rotation(poses.camera_from_model);
    let mut report = FusionReport::default();
    for m in &assoc.matches {
        if m.surfel >= model.len() {
            continue;
        }
        let (s, b) = model.read(m.surfel);
        let p_c = cloud.points()[m.point];
        let s_c = poses.camera_from_model.transform_point3(s.position);
        let delta = (s_c - p_c).dot(ray_direction(p_c));
        let obs = point_surfel(cloud, m.point, poses.model_from_camera);
        if delta < -d_max {
            let fresh = Bookkeeping {
                confidence: 1.0,
                colour_view: view,
                created_at: now,
                updated_at: now,
            };
            model.write(m.surfel, obs, fresh);
            report.replaced += 1;
        } else if delta > d_max {
            report.ignored_in_front += 1;
        } else {
            // `average` takes the observation's colour when it is more
            // head-on; it is then read where the averaged surfel projects.
            let recoloured = obs.view_cos > s.view_cos;
            let b = Bookkeeping {
                confidence: b.confidence + 1.0,
                updated_at: now,
                colour_view: if recoloured { view } else { b.colour_view },
                ..b
            };
            let mut updated = average(s, obs);
            if recoloured {
                let p = poses.camera_from_model.transform_point3(updated.position);
                updated.colour = colour_at(cloud, p, m.point);
            }
            model.write(m.surfel, updated, b);
            report.averaged += 1;
        }
    }
    for_each_valid(cloud.valid(), |i| {
        if !assoc.is_covered(i) {
            model.push(point_surfel(cloud, i, poses.model_from_camera), view);
            report.added += 1;
        }
    });
    report
}

/// The confidence rules (Keller et al. 2013 §4; ElasticFusion §3).
fn fuse_confidence(
    model: &mut SurfelModel,
    cloud: &OrganisedCloud,
    poses: Poses,
    d_max: f32,
    rules: &ConfidenceRules,
    mut assoc: Assoc,
) -> FusionReport {
    let now = model.advance_merge_count();
    let view = unit_rotation(poses.camera_from_model);
    let k = *cloud.intrinsics();
    let (w, h) = (k.width as usize, k.height as usize);
    let radial = RadialTable::new(&k, rules.sigma);
    let (points, normals, radii, colours, valid) = (
        cloud.points(),
        cloud.normals(),
        cloud.radii(),
        cloud.colours(),
        cloud.valid(),
    );
    // The matches are documented to come in increasing surfel order; walk
    // them with a cursor (sort only if that ever stops being true).
    if !assoc.matches.is_sorted_by_key(|m| m.surfel) {
        assoc.matches.sort_unstable_by_key(|m| m.surfel);
    }
    let mut matches = assoc.matches.iter().peekable();
    let mut claimed = PixelSet::new(w * h);
    let mut report = FusionReport::default();
    let n = model.len();
    let mut kept = 0;
    for i in 0..n {
        let (mut s, mut b) = model.read(i);
        let mut changed = false;
        while matches.next_if(|m| m.surfel < i).is_some() {}
        let matched = matches.next_if(|m| m.surfel == i).map(|m| m.point);
        let p_c = poses.camera_from_model.transform_point3(s.position);
        let mut keep = true;
        if let Some(pix) = matched {
            let q = points[pix];
            let ray = ray_of_valid(q);
            let delta = (p_c - q).dot(ray);
            if delta < -d_max {
                keep = false;
                report.culled_free_space += 1;
            } else {
                claimed.insert(pix);
                if delta > d_max {
                    report.ignored_in_front += 1;
                } else {
                    let n_q = normals[pix];
                    let alpha = radial.at(pix) * view_cosine(n_q, ray);
                    if radii[pix] <= rules.radius_gate * s.radius {
                        let obs = Observation {
                            position: poses.model_from_camera.transform_point3(q),
                            // A rotation of a unit normal: the blend is
                            // normalised below, so no normalisation here.
                            normal: poses.model_from_camera.transform_vector3(n_q),
                            radius: radii[pix],
                            colour: colours[pix],
                            view_cos: n_q.z.abs(),
                        };
                        // `weighted_update` takes the observation's colour
                        // when it is more head-on; it is then read where
                        // the updated surfel projects.
                        let recoloured = obs.view_cos > s.view_cos;
                        weighted_update(&mut s, b.confidence, &obs, alpha);
                        if recoloured {
                            b.colour_view = view;
                            let p = poses.camera_from_model.transform_point3(s.position);
                            s.colour = colour_at(cloud, p, pix);
                        }
                        report.averaged += 1;
                    } else {
                        report.radius_gated += 1;
                    }
                    b.confidence += alpha;
                    b.updated_at = now;
                    changed = true;
                }
            }
        } else if let Some(pix) = visible_pixel(&k, w, h, poses.camera_from_model, p_c, s.normal) {
            // Visible but not the z-buffer winner. `owner` says whether the
            // association saw anything at this pixel at all.
            if valid[pix] && assoc.is_covered(pix) {
                let q = points[pix];
                let delta = (p_c - q).dot(ray_of_valid(q));
                if delta < -d_max {
                    keep = false;
                    report.culled_free_space += 1;
                } else if delta <= d_max {
                    claimed.insert(pix);
                }
            }
        }
        if keep
            && b.confidence < rules.stable_confidence
            && now.saturating_sub(b.created_at) > rules.unstable_max_age
        {
            keep = false;
            report.culled_unstable += 1;
        }
        if keep {
            if changed || kept != i {
                model.write(kept, s, b);
            }
            kept += 1;
        }
    }
    model.truncate(kept);
    for_each_valid(valid, |pix| {
        if !claimed.contains(pix) {
            let q = points[pix];
            let fresh = Bookkeeping {
                confidence: radial.at(pix) * view_cosine(normals[pix], ray_of_valid(q)),
                colour_view: view,
                created_at: now,
                updated_at: now,
            };
            model.push_with(point_surfel(cloud, pix, poses.model_from_camera), fresh);
            report.added += 1;
        }
    });
    report
}

/// Calls `f` with the index of every `true` in `valid`, in order, skipping
/// runs of `false` (most pixels of a masked hand frame) 64 at a time.
#[inline]
fn for_each_valid(valid: &[bool], mut f: impl FnMut(usize)) {
    const CHUNK: usize = 64;
    for (c, chunk) in valid.chunks(CHUNK).enumerate() {
        // A branch-free OR over the chunk vectorises; most chunks are empty.
        if !chunk.iter().fold(false, |any, &v| any | v) {
            continue;
        }
        for (j, &v) in chunk.iter().enumerate() {
            if v {
                f(c * CHUNK + j);
            }
        }
    }
}

/// The colour of `cloud` at the projection of `p` (camera frame, metres):
/// bilinear between the four pixel centres around it when all four are
/// valid points, else the colour of slot `fallback`.
///
/// A surfel's colour is read where the surfel itself projects, not at the
/// centre of the pixel it was matched to: after averaging, the surfel lies
/// up to half a pixel's footprint from that pixel's ray, and on a textured
/// surface the difference is as large as the texture's gradient times
/// that offset (several grey levels on the simulated hand), which a
/// photometric alignment against the model would read as misalignment.
fn colour_at(cloud: &OrganisedCloud, p: Vec3, fallback: usize) -> [u8; 3] {
    let colours = cloud.colours();
    let Some((cell, weights)) = cloud.bilinear_cell(p) else {
        return colours[fallback];
    };
    std::array::from_fn(|ch| {
        let v: f32 = cell
            .iter()
            .zip(weights)
            .map(|(&c, wt)| wt * f32::from(colours[c][ch]))
            .sum();
        v.round().clamp(0.0, 255.0) as u8
    })
}

/// What a matched point contributes to its surfel, in the model frame.
struct Observation {
    position: Vec3,
    /// Unit up to rounding.
    normal: Vec3,
    radius: f32,
    colour: [u8; 3],
    /// `|n̂_c · ẑ|` of the point (decides colour, 4.2.3.2).
    view_cos: f32,
}

/// The pixel (row-major slot) a surfel projects to if it is visible, by
/// the same test as [`associate`](crate::associate): its normal faces the camera along its
/// view ray and it projects inside the image (nearest pixel centre).
#[inline]
fn visible_pixel(
    k: &Intrinsics,
    w: usize,
    h: usize,
    camera_from_model: Affine3A,
    p_c: Vec3,
    normal: Vec3,
) -> Option<usize> {
    let n_c = camera_from_model.transform_vector3(normal);
    if !(n_c.dot(p_c) < 0.0) {
        return None;
    }
    let px = k.project(p_c)?;
    if !k.contains(px) {
        return None;
    }
    let (u, v) = (px.x.round() as usize, px.y.round() as usize);
    (u < w && v < h).then_some(v * w + u)
}

/// A set of pixels, one bit each.
struct PixelSet(Vec<u64>);

impl PixelSet {
    fn new(len: usize) -> Self {
        Self(vec![0; len.div_ceil(64)])
    }

    #[inline]
    fn insert(&mut self, i: usize) {
        if let Some(word) = self.0.get_mut(i / 64) {
            *word |= 1 << (i % 64);
        }
    }

    #[inline]
    fn contains(&self, i: usize) -> bool {
        self.0
            .get(i / 64)
            .is_some_and(|word| word & (1 << (i % 64)) != 0)
    }
}

/// The running-average update of a surfel `s` by an observation `obs`
/// (4.2.3.2, the |Δ| ≤ d_max case).
fn average(s: Surfel, obs: Surfel) -> Surfel {
    let k = s.observations as f32;
    let k1 = k + 1.0;
    let (colour, view_cos) = if obs.view_cos > s.view_cos {
        (obs.colour, obs.view_cos)
    } else {
        (s.colour, s.view_cos)
    };
    Surfel {
        // The running mean (k𝐯 + 𝐯_obs)/(k + 1), written as an increment so
        // that it cannot overflow for extreme positions.
        position: s.position + (obs.position - s.position) / k1,
        normal: (s.normal * k + obs.normal)
            .try_normalize()
            .unwrap_or(obs.normal),
        radius: s.radius.min(obs.radius),
        colour,
        observations: s.observations.saturating_add(1),
        view_cos,
    }
}

/// The confidence-weighted update of surfel `s` (confidence `c`) by an
/// observation `obs` of weight `alpha` (Keller et al. 2013, §4.2):
/// 𝐯 ← (c𝐯 + α𝐯_obs)/(c + α), n̂ ← normalise(cn̂ + αn̂_obs); radius and
/// colour follow the thesis rules (the smaller radius; the colour of the
/// most head-on view), and the observation count goes up by one. Computed
/// with the observation's share t = α/(c + α), which is the same mean but
/// does not lose precision when both weights are tiny; with c + α = 0
/// there is nothing to weigh and position and normal stay.
#[inline]
fn weighted_update(s: &mut Surfel, c: f32, obs: &Observation, alpha: f32) {
    let total = c + alpha;
    let t = if total > 0.0 { alpha / total } else { 0.0 };
    s.position += (obs.position - s.position) * t;
    s.normal = (s.normal * (1.0 - t) + obs.normal * t)
        .try_normalize()
        .unwrap_or(s.normal);
    s.radius = s.radius.min(obs.radius);
    if obs.view_cos > s.view_cos {
        s.colour = obs.colour;
        s.view_cos = obs.view_cos;
    }
    s.observations = s.observations.saturating_add(1);
}

/// Projective association kept for the fusion rules: the matches and the
/// z-buffer that says which pixels a visible surfel covers.
struct Assoc {
    associator: Associator,
    matches: Vec<Match>,
}

impl Assoc {
    fn new(
        model: &SurfelModel,
        cloud: &OrganisedCloud,
        camera_from_model: Affine3A,
    ) -> Result<Self, SurfelError> {
        let mut associator = Associator::new();
        let mut matches = Vec::new();
        associator.associate(model, cloud, camera_from_model, &mut matches)?;
        Ok(Self {
            associator,
            matches,
        })
    }

    fn is_covered(&self, pixel: usize) -> bool {
        self.associator.is_covered(pixel)
    }
}

/// Parameters of [`MergeTrigger`].
///
/// ```
/// let c = amb_surfel::MergeConfig::default();
/// assert!((c.phi_model - 5f32.to_radians()).abs() < 1e-7); // radians
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergeConfig {
    /// Model rotation between merges, radians (φ_model in 4.2.3.2).
    /// Default 5° = 0.0873 rad.
    pub phi_model: f32,
}

impl Default for MergeConfig {
    fn default() -> Self {
        Self {
            phi_model: 5f32.to_radians(),
        }
    }
}

/// Says when to merge a cloud into the model (4.2.3.2): whenever the model
/// has turned by at least φ_model relative to the camera since the last
/// merge. The angle is that of the relative rotation between the current
/// pose and the pose at the last merge, so tracking jitter does not
/// accumulate into spurious merges.
///
/// ```
/// use amb_surfel::{MergeConfig, MergeTrigger};
/// use glam::{Affine3A, Vec3};
/// let mut t = MergeTrigger::new(MergeConfig::default(), Affine3A::IDENTITY)?;
/// assert!(!t.should_merge(Affine3A::from_rotation_z(3f32.to_radians()))?);
/// assert!(t.should_merge(Affine3A::from_rotation_z(5.5f32.to_radians()))?);
/// assert!(!t.should_merge(Affine3A::from_rotation_z(7f32.to_radians()))?);
/// # Ok::<(), amb_surfel::SurfelError>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergeTrigger {
    config: MergeConfig,
    rotation_at_last_merge: Quat,
}

impl MergeTrigger {
    /// Starts counting from `camera_from_model` at the last merge (usually
    /// the pose at which the model was initialised).
    pub fn new(config: MergeConfig, camera_from_model: Affine3A) -> Result<Self, SurfelError> {
        if !(config.phi_model >= 0.0 && config.phi_model.is_finite()) {
            return Err(SurfelError::InvalidConfig {
                parameter: "phi_model",
                value: f64::from(config.phi_model),
                reason: "must be finite and non-negative (radians)",
            });
        }
        Ok(Self {
            config,
            rotation_at_last_merge: rotation_of(camera_from_model, "camera_from_model")?,
        })
    }

    /// Rotation angle of `camera_from_model` relative to the pose at the
    /// last merge, radians in [0, π].
    pub fn rotation_since_last_merge(
        &self,
        camera_from_model: Affine3A,
    ) -> Result<f32, SurfelError> {
        let q = rotation_of(camera_from_model, "camera_from_model")?;
        Ok(q.angle_between(self.rotation_at_last_merge))
    }

    /// Whether to merge at `camera_from_model`; if so, this pose becomes the
    /// pose of the last merge.
    pub fn should_merge(&mut self, camera_from_model: Affine3A) -> Result<bool, SurfelError> {
        let angle = self.rotation_since_last_merge(camera_from_model)?;
        if angle >= self.config.phi_model {
            self.rotation_at_last_merge = rotation_of(camera_from_model, "camera_from_model")?;
            return Ok(true);
        }
        Ok(false)
    }
}

fn rotation_of(pose: Affine3A, name: &'static str) -> Result<Quat, SurfelError> {
    check_pose(pose, name)?;
    let q = Quat::from_mat3a(&pose.matrix3);
    let len = q.length();
    if !(len > 1e-6 && len.is_finite()) {
        return Err(SurfelError::InvalidPose {
            name,
            reason: "rotation part is not a rotation",
        });
    }
    Ok(q * (1.0 / len))
}
