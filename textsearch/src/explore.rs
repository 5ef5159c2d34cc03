//! The exploration process (thesis 7.3.1, Fig. 7.2) and the search
//! strategies (7.3.2): the robot holds an object, moves it through a
//! sequence of (pose, zoom) pairs chosen by a [`Strategy`], photographs it
//! with the zoom camera at each, and reads the text found there.
//!
//! An [`Explorer`] owns the robot's devices (any `amb-hw` implementation)
//! and what the robot knows of itself: the Chapter 4 kinematic model and
//! hand model, and the zoom camera's mount. It offers the steps a strategy
//! is made of: move (every target checked against the joint limits
//! first), sense the object's points ([`crate::filter`]), gaze
//! ([`crate::gaze::gaze`], eq. 7.1), align a plane (eq. 7.2), photograph
//! and detect, photograph and read. Three strategies are built in:
//!
//! - [`PreprogrammedPoses`] (PP, 7.3.2.1): fixed poses, gaze at a fixed
//!   point in hand space, widest zoom.
//! - [`PlanarAlignment`] (PA, 7.3.2.2): at each PP pose, RANSAC planes of
//!   the object (≥ λ_r points), the most oblique turned to face the camera
//!   by the wrist (eq. 7.2) and gazed at; widest zoom.
//! - [`TextCentringZooming`] (TCZ, 7.3.2.3): at each PP pose, quadrilaterals
//!   found in a survey photograph (by default at the most zoomed level
//!   that still holds the whole object; the thesis used the widest); for
//!   each a plane under it (by default the object's RANSAC face that the
//!   ray from its centre meets; else, as the thesis does, a ray into the
//!   cloud, λ_ray, and PCA; else the thesis's fallback), a pose that faces
//!   and centres it and the largest zoom that holds it; the fewest of these
//!   (pose, zoom) pairs that see every quadrilateral, by greedy set cover
//!   ([`crate::cover`]); each visited and read. Beyond the thesis, the
//!   same again from a survey facing each of the object's faces that no
//!   PP survey showed ([`TextCentringZooming::unseen_faces`]).
//!
//! Photographs keep only the text on the held object, as every object
//! point sensed so far ([`Explorer::object_in_hand`]) places it
//! ([`ExploreConfig::mask_with_object`]).
//!
//! Users add their own by implementing [`Strategy`].

use std::collections::HashSet;

use amb_hw::{Actuators, ColourFrame, DepthCamera, Intrinsics, JointTarget, ZoomCamera};
use amb_kinid::{ChainSide, KinematicModel};
use amb_surfel::{CloudConfig, OrganisedCloud};
use glam::{DAffine3, DVec3, Vec2, Vec3};

use crate::TextError;
use crate::cover::greedy_cover;
use crate::detect::{DetectConfig, Paragraph, TextDetector};
use crate::filter::{FilterConfig, ObjectFilter, arm_capsules, sight_blocked};
use crate::gaze::{GazeConfig, align, gaze, zoom_from_hand};
use crate::ocr::Ocr;
use crate::plane::{Plane, RansacConfig, face_under_ray, plane_under_ray, ransac_planes};
use crate::quad::{Quad, in_convex_polygon};
use crate::read::{LineMap, LineReading, ReadConfig, read_lines_mapped};
use crate::round::{RoundSurface, round_surface};
use crate::spell::Speller;

/// What the robot knows of itself (Chapter 4 and its rig).
#[derive(Clone, Debug)]
pub struct SelfModel {
    /// The kinematic model from the depth camera to the hand.
    pub model: KinematicModel,
    /// The hand model's surfel positions in the model's hand frame.
    pub hand_in_hand: Vec<Vec3>,
    /// The zoom camera's optical frame in the depth camera's (rig
    /// calibration).
    pub depth_from_zoom: DAffine3,
    /// Model indices of the wrist joints that eq. 7.2 turns (the thesis:
    /// BERT's spherical wrist, roll, pitch and yaw).
    pub wrist: Vec<usize>,
}

impl SelfModel {
    /// The last three hand-side joints of `model` as the wrist.
    pub fn wrist_of(model: &KinematicModel) -> Vec<usize> {
        let hand: Vec<usize> = (0..model.len())
            .filter(|&i| model.joints[i].side == ChainSide::Hand)
            .collect();
        hand[hand.len().saturating_sub(3)..].to_vec()
    }
}

/// Parameters of the exploration.
#[derive(Clone, Debug, PartialEq)]
pub struct ExploreConfig {
    /// The depth camera's cloud.
    pub cloud: CloudConfig,
    /// Object filtering (λ_depth, λ_model).
    pub filter: FilterConfig,
    /// Planes of PA.
    pub ransac: RansacConfig,
    /// Gaze and alignment.
    pub gaze: GazeConfig,
    /// Text detection.
    pub detect: DetectConfig,
    /// Reading.
    pub read: ReadConfig,
    /// The PP poses: encoder readings of every model joint, in model order
    /// (the neck entries are replaced by the gaze).
    pub poses: Vec<Vec<f64>>,
    /// PP's gaze target t, hand frame, metres.
    pub target_in_hand: DVec3,
    /// Joint speed of every move, rad/s.
    pub speed: f64,
    /// Longest wait for a move to settle beyond twice its travel time at
    /// the joints' speeds, seconds of device time.
    pub settle_timeout_s: f64,
    /// Depth frames let go by after a move before sensing (motion blur,
    /// settling of the held object).
    pub settle_frames: usize,
    /// λ_ray of TCZ, metres (thesis: 1 cm).
    pub lambda_ray_m: f32,
    /// Fewest cloud points near a ray hit for its PCA plane; fewer and the
    /// thesis's fallback (a plane facing the camera at the hand's depth) is used.
    pub min_ray_points: usize,
    /// A quadrilateral is held by a zoom level when its corners lie inside
    /// this fraction of the image (centred).
    pub fit_fraction: f32,
    /// A view sees a quadrilateral only if the plane under it faces the
    /// camera within this angle, radians.
    pub max_view_angle: f32,
    /// Keep only text that lies on the held object: the object's points
    /// (7.3.1.1), every one sensed so far in the exploration
    /// ([`Explorer::object_in_hand`]), are projected into the photograph
    /// and text whose centre is not on them or their convex hull is
    /// dropped before it is read or planned for. Beyond the thesis, whose
    /// detector also fired on the robot and the room: the robot's fingers
    /// side by side look like a word.
    pub mask_with_object: bool,
    /// Drop the word at an end of a line that is cut off: by the image's
    /// border (its corners within `cut_margin` of it), or, on a round
    /// object ([`crate::round::round_surface`] of
    /// [`Explorer::object_in_hand`]), where the surface turns away from
    /// the camera by more than `cut_angle` (a label wrapping out of
    /// sight). The word there is often a piece of a word that the speller
    /// passes ("conte", "mended"); a view that sees it whole reads it.
    /// Beyond the thesis. Default on.
    pub drop_cut_words: bool,
    /// With `drop_cut_words`: radians, in (0, π/2]. Default 75°: on the
    /// example cans (4 × 4 grasps) 60° and 90° (the border only) read the
    /// same to ±0.01 of recall; 75° kept precision within 0.02 of 60°.
    pub cut_angle: f32,
    /// With `drop_cut_words`: how near the image's border a line's end must
    /// come to be cut off, in heights of its (padded) quadrilateral; finite
    /// and ≥ 0. Default 0.5. The detector drops letters that touch the
    /// border, so a line the border cuts ends at the last whole letter:
    /// within a letter's width and the padding (¼ of the text's height) of
    /// the border, about 0.5 of the quadrilateral's height (1.5 of the
    /// text's). TCZ's planner keeps the lines a view is chosen for this far
    /// inside the image. One height, the first rule, dropped whole words
    /// of short lines of large print ("Sunburst", "Coffee") that the
    /// planner had placed whole in the view.
    pub cut_margin: f32,
    /// Unroll each line printed on the side of a round object
    /// ([`crate::round::round_surface`] of [`Explorer::object_in_hand`])
    /// through the cylinder before it is read
    /// ([`crate::rectify::rectify_mapped`]), instead of warping it as if it
    /// were flat: a line round a can is curved in the photograph and its
    /// letters squeezed towards the outline, which the projective warp of
    /// the thesis leaves as they are. Beyond the thesis. Default on.
    pub unroll_round: bool,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        Self {
            cloud: CloudConfig::default(),
            filter: FilterConfig::default(),
            ransac: RansacConfig::default(),
            gaze: GazeConfig::default(),
            detect: DetectConfig::default(),
            read: ReadConfig::default(),
            poses: Vec::new(),
            target_in_hand: DVec3::ZERO,
            speed: 0.5,
            settle_timeout_s: 5.0,
            settle_frames: 2,
            lambda_ray_m: 0.01,
            min_ray_points: 20,
            fit_fraction: 0.9,
            max_view_angle: 50f32.to_radians(),
            drop_cut_words: true,
            cut_angle: 75f32.to_radians(),
            cut_margin: 0.5,
            unroll_round: true,
            mask_with_object: true,
        }
    }
}

/// A (pose, zoom) pair: encoder readings of every model joint and a zoom
/// level index.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Encoder readings, model order.
    pub q: Vec<f64>,
    /// Zoom level index.
    pub zoom: usize,
}

/// One photograph and what was made of it.
#[derive(Clone, Debug)]
pub struct Shot {
    /// Where it was taken.
    pub view: View,
    /// The image.
    pub frame: ColourFrame,
    /// Text found in it.
    pub paragraphs: Vec<Paragraph>,
    /// What was read (empty for detection-only shots).
    pub readings: Vec<LineReading>,
    /// Where the planner expected text in this image: the quadrilaterals a
    /// TCZ view was chosen to read, placed on the object and projected
    /// back through the kinematic model at this view (pixels). Empty for
    /// other shots. Far from the `paragraphs` found, they show an error
    /// of the placement or of the self-model.
    pub expected: Vec<Quad>,
}

impl Shot {
    /// The readable words of the shot.
    pub fn words(&self) -> impl Iterator<Item = &str> {
        self.readings
            .iter()
            .flat_map(|r| r.readable.iter().map(String::as_str))
    }
}

/// The result of one strategy's exploration.
#[derive(Clone, Debug)]
pub struct Exploration {
    /// The strategy's name.
    pub strategy: String,
    /// Every photograph, in order (detection-only ones included).
    pub shots: Vec<Shot>,
    /// Quadrilaterals that a strategy planned views for (TCZ), 0 otherwise.
    pub quads_planned: usize,
    /// Photographs taken only to plan from (TCZ's surveys), 0 otherwise.
    pub surveys: usize,
    /// What did not go to plan and how the strategy carried on (a gaze
    /// out of the neck's reach, a view not planned), for the report.
    pub notes: Vec<String>,
}

impl Exploration {
    /// The readable words found, in order, with repeats.
    pub fn words(&self) -> Vec<String> {
        self.shots
            .iter()
            .flat_map(|s| s.words().map(str::to_owned))
            .collect()
    }

    /// Photographs taken.
    pub fn images(&self) -> usize {
        self.shots.len()
    }
}

/// The robot's devices and self-knowledge, and the steps strategies use.
pub struct Explorer<'a, R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized> {
    /// The arm, neck and depth camera.
    pub robot: &'a mut R,
    /// The zoom camera.
    pub zoom: &'a mut Z,
    /// What the robot knows of itself.
    pub me: &'a SelfModel,
    /// The OCR engine.
    pub ocr: &'a mut dyn Ocr,
    /// The spell-checker.
    pub speller: &'a dyn Speller,
    /// Parameters.
    pub cfg: &'a ExploreConfig,
    detector: TextDetector,
    /// Intrinsics of the zoom camera at level 0, from its first frame.
    base: Option<Intrinsics>,
    /// Robot joint index of each model joint.
    robot_index: Vec<usize>,
    /// Every object point sensed so far by [`Explorer::object_points`],
    /// hand frame, metres, one per [`OBJECT_VOXEL_M`] voxel.
    seen_in_hand: Vec<Vec3>,
    /// The voxels of `seen_in_hand`.
    seen_voxels: HashSet<(i32, i32, i32)>,
    /// [`round_surface`] of `seen_in_hand` when it held this many points
    /// (the points only grow until forgotten, so the count keys it).
    round: Option<(usize, Option<RoundSurface>)>,
}

/// Voxel side of the object points an [`Explorer`] keeps in the hand
/// frame, metres: finer than the photograph mask's cells at any zoom the
/// object fills, coarse enough that a whole object is a few thousand.
pub const OBJECT_VOXEL_M: f32 = 0.004;

impl<'a, R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized> Explorer<'a, R, Z> {
    /// An explorer.
    ///
    /// # Errors
    /// [`TextError::InvalidInput`] if a model joint is not one of the
    /// robot's or a PP pose does not fit the model or its limits;
    /// [`TextError::InvalidConfig`] for a bad detector configuration, or a
    /// `cut_angle` or `cut_margin` out of range.
    pub fn new(
        robot: &'a mut R,
        zoom: &'a mut Z,
        me: &'a SelfModel,
        ocr: &'a mut dyn Ocr,
        speller: &'a dyn Speller,
        cfg: &'a ExploreConfig,
    ) -> Result<Self, TextError> {
        let robot_index = me
            .model
            .joints
            .iter()
            .map(|j| {
                robot.joint_index(&j.name).map_err(|_| {
                    TextError::InvalidInput(format!(
                        "model joint {:?} is not one of the robot's",
                        j.name
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        for (k, p) in cfg.poses.iter().enumerate() {
            check_limits(&me.model, p)
                .map_err(|e| TextError::InvalidInput(format!("PP pose {k}: {e}")))?;
        }
        if !(cfg.cut_angle > 0.0 && cfg.cut_angle <= std::f32::consts::FRAC_PI_2) {
            return Err(TextError::InvalidConfig {
                field: "ExploreConfig::cut_angle".into(),
                reason: format!("{} rad is not in (0, π/2]", cfg.cut_angle),
            });
        }
        if !(cfg.cut_margin >= 0.0 && cfg.cut_margin.is_finite()) {
            return Err(TextError::InvalidConfig {
                field: "ExploreConfig::cut_margin".into(),
                reason: format!("{} is not finite and ≥ 0", cfg.cut_margin),
            });
        }
        Ok(Self {
            detector: TextDetector::new(cfg.detect.clone())?,
            robot,
            zoom,
            me,
            ocr,
            speller,
            cfg,
            base: None,
            robot_index,
            seen_in_hand: Vec::new(),
            seen_voxels: HashSet::new(),
            round: None,
        })
    }

    /// The encoder readings of the model's joints now.
    ///
    /// # Errors
    /// Device errors.
    pub fn current(&mut self) -> Result<Vec<f64>, TextError> {
        let s = self.robot.read_positions()?;
        Ok(self.robot_index.iter().map(|&i| s.positions[i]).collect())
    }

    /// Moves to `q` (model order) and waits for it to settle; every target
    /// is checked against the model's joint limits before anything moves.
    ///
    /// # Errors
    /// [`TextError::InvalidInput`] for a target outside the limits (nothing
    /// moves); device errors; [`TextError::Hw`] timeout if it does not settle.
    pub fn move_to(&mut self, q: &[f64]) -> Result<(), TextError> {
        check_limits(&self.me.model, q)?;
        let targets: Vec<JointTarget> = self
            .me
            .model
            .joints
            .iter()
            .zip(q)
            .map(|(j, &v)| JointTarget::new(j.name.clone(), v, self.cfg.speed))
            .collect();
        // The longest the move should take at the joints' speeds, doubled,
        // plus the settling allowance.
        let now = self.current()?;
        let infos = self.robot.joints();
        let travel_s = self
            .robot_index
            .iter()
            .zip(q.iter().zip(&now))
            .map(|(&i, (a, b))| {
                (a - b).abs() / self.cfg.speed.min(infos[i].limits.max_speed).max(1e-6)
            })
            .fold(0.0, f64::max);
        let deadline = 2.0 * travel_s + self.cfg.settle_timeout_s;
        self.robot.command(&targets)?;
        let frame_s = 1.0 / 30.0;
        let mut waited = 0.0;
        while !self.robot.is_settled()? {
            self.robot.skip()?;
            waited += frame_s;
            if waited > deadline {
                return Err(TextError::Hw(amb_hw::HwError::Timeout {
                    device: "arm".into(),
                    after_s: waited,
                }));
            }
        }
        for _ in 0..self.cfg.settle_frames {
            self.robot.skip()?;
        }
        Ok(())
    }

    /// The object's points now (depth camera frame): a depth frame,
    /// filtered of background, arm and hand (7.3.1.1). They are also kept,
    /// in the hand frame, in [`Explorer::object_in_hand`].
    ///
    /// # Errors
    /// Device and cloud errors.
    pub fn object_points(&mut self) -> Result<Vec<Vec3>, TextError> {
        let q = self.current()?;
        let frame = self.robot.grab()?;
        if frame.depth.valid_count() == 0 {
            // Nothing in range at all (e.g. all nearer than the least
            // range): no object point now, which is not an error.
            return Ok(Vec::new());
        }
        let cloud = OrganisedCloud::from_frame(&frame, &self.cfg.cloud, None)
            .map_err(|e| TextError::InvalidInput(format!("depth frame: {e}")))?;
        let filter =
            ObjectFilter::new(&self.me.model, &q, &self.me.hand_in_hand, &self.cfg.filter)?;
        let pts = cloud.points();
        let points: Vec<Vec3> = filter
            .object_points(&cloud)
            .into_iter()
            .map(|i| pts[i])
            .collect();
        let hand_from_depth = self.hand_from_depth(&q)?;
        for p in &points {
            let h = hand_from_depth.transform_point3(p.as_dvec3()).as_vec3();
            let v = (h / OBJECT_VOXEL_M).floor();
            if self
                .seen_voxels
                .insert((v.x as i32, v.y as i32, v.z as i32))
            {
                self.seen_in_hand.push(h);
            }
        }
        Ok(points)
    }

    /// Every object point sensed so far in this exploration by
    /// [`Explorer::object_points`], in the hand frame (metres), one per
    /// [`OBJECT_VOXEL_M`] voxel. The held object is rigid in the hand, so
    /// these say where it is at any pose, through the kinematic model,
    /// even where the depth camera cannot see it (nearer than its least
    /// range, as the zoomed views often are).
    pub fn object_in_hand(&self) -> &[Vec3] {
        &self.seen_in_hand
    }

    /// Forgets [`Explorer::object_in_hand`]: call it when the hand takes
    /// another object or the grasp changes. The built-in strategies call it
    /// as they start, so each rests on its own sensing only.
    pub fn forget_object(&mut self) {
        self.seen_in_hand.clear();
        self.seen_voxels.clear();
        self.round = None;
    }

    /// The circular cylinder that [`Explorer::object_in_hand`] lies on, if
    /// it does ([`round_surface`]); computed again only when points were
    /// added since the last call.
    pub fn object_round(&mut self) -> Option<RoundSurface> {
        let n = self.seen_in_hand.len();
        match self.round {
            Some((k, r)) if k == n => r,
            _ => {
                let r = round_surface(&self.seen_in_hand);
                self.round = Some((n, r));
                r
            }
        }
    }

    /// `q` with the neck turned to centre `target_in_hand` in the zoom image
    /// at level 0 (eq. 7.1).
    ///
    /// # Errors
    /// As [`crate::gaze::gaze`].
    pub fn gaze(&mut self, q: &[f64], target_in_hand: DVec3) -> Result<Vec<f64>, TextError> {
        let k = self.intrinsics(0)?;
        Ok(gaze(
            &self.me.model,
            &self.me.depth_from_zoom,
            &k,
            q,
            target_in_hand,
            &self.cfg.gaze,
        )?
        .q)
    }

    /// The zoom camera's intrinsics at `level`.
    ///
    /// # Errors
    /// [`TextError::InvalidInput`] for a level the camera does not have;
    /// device errors (the first call photographs once to learn them).
    pub fn intrinsics(&mut self, level: usize) -> Result<Intrinsics, TextError> {
        let m = *self.zoom.zoom_levels().get(level).ok_or_else(|| {
            TextError::InvalidInput(format!(
                "zoom level {level} of {}",
                self.zoom.zoom_levels().len()
            ))
        })?;
        let base = match self.base {
            Some(b) => b,
            None => {
                let keep = self.zoom.zoom();
                self.zoom.set_zoom(0)?;
                let b = self.zoom.grab()?.intrinsics;
                self.zoom.set_zoom(keep)?;
                self.base = Some(b);
                b
            }
        };
        Ok(base.zoomed(m / self.zoom.zoom_levels()[0]))
    }

    /// Photographs at zoom `level` from where the robot stands and detects
    /// text; reads it too if `read`.
    ///
    /// # Errors
    /// Device errors; [`TextError::InvalidInput`] for a bad level.
    pub fn photograph(&mut self, level: usize, read: bool) -> Result<Shot, TextError> {
        self.zoom.set_zoom(level)?;
        let q = self.current()?;
        let frame = self.zoom.grab()?;
        if self.base.is_none() && level == 0 {
            self.base = Some(frame.intrinsics);
        }
        let grey = image::imageops::grayscale(&frame.image);
        let mut paragraphs = self.detector.detect_grey(&grey)?;
        if self.cfg.mask_with_object && !paragraphs.is_empty() {
            // The object as sensed now and before, where it is now.
            self.object_points()?;
            let depth_from_hand = self.hand_from_depth(&q)?.inverse();
            let points: Vec<Vec3> = self
                .seen_in_hand
                .iter()
                .map(|h| depth_from_hand.transform_point3(h.as_dvec3()).as_vec3())
                .collect();
            let mask = ObjectMask::new(
                &points,
                &self.me.depth_from_zoom,
                &frame.intrinsics,
                self.robot.intrinsics().fx,
            );
            paragraphs.retain(|p| mask.contains(p.quad.centre()));
        }
        let lines: Vec<_> = if read {
            paragraphs
                .iter()
                .flat_map(|p| p.lines.iter().cloned())
                .collect()
        } else {
            Vec::new()
        };
        // The held object's shape, for lines printed round it.
        let round = if !lines.is_empty() && (self.cfg.drop_cut_words || self.cfg.unroll_round) {
            self.object_round()
        } else {
            None
        };
        let hand_from_zoom = self.hand_from_depth(&q)? * self.me.depth_from_zoom;
        let maps: Vec<Option<LineMap>> = match (&round, self.cfg.unroll_round) {
            (Some(r), true) => lines
                .iter()
                .map(|l| unroll(&l.quad, &frame.intrinsics, &hand_from_zoom, r))
                .collect(),
            _ => Vec::new(),
        };
        let mut readings = if read {
            read_lines_mapped(&grey, &lines, &maps, self.ocr, self.speller, &self.cfg.read)?
        } else {
            Vec::new()
        };
        if self.cfg.drop_cut_words && !readings.is_empty() {
            for r in &mut readings {
                let [start, end] = cut_ends(
                    &r.quad,
                    &frame.intrinsics,
                    &hand_from_zoom,
                    round.as_ref(),
                    f64::from(self.cfg.cut_angle),
                    f64::from(self.cfg.cut_margin),
                );
                r.drop_end_words(start, end, self.speller, &self.cfg.read);
            }
        }
        Ok(Shot {
            view: View { q, zoom: level },
            frame,
            paragraphs,
            readings,
            expected: Vec::new(),
        })
    }

    /// `(hand_from_camera)` at `q`: the inverse of forward kinematics.
    fn hand_from_depth(&self, q: &[f64]) -> Result<DAffine3, TextError> {
        Ok(self
            .me
            .model
            .forward(q)
            .map_err(|e| TextError::InvalidInput(format!("forward kinematics: {e}")))?
            .inverse())
    }
}

/// The line `quad` (pixels of an image of intrinsics `k`, the zoom camera
/// at `hand_from_zoom`) unrolled from the side of the round object
/// `round` (hand frame): its corners' rays meet the side
/// ([`RoundSurface::hit_or_outline`]); in the side's unrolled plane
/// (arc length round the axis, height along it) the printed line is a
/// rectangle, mapped back through the cylinder and the camera pixel by
/// pixel. `None` when the line's centre ray does not meet the side (print
/// on an end, or off the object) or the line is degenerate there.
fn unroll(
    quad: &Quad,
    k: &Intrinsics,
    hand_from_zoom: &DAffine3,
    round: &RoundSurface,
) -> Option<LineMap> {
    let origin = hand_from_zoom.translation;
    let ray = |px: [f32; 2]| {
        let d = k.unproject(Vec2::new(px[0], px[1]), 1.0);
        hand_from_zoom.transform_vector3(d.as_dvec3())
    };
    let centre = round.hit(origin, ray(quad.centre()))?;
    let a0 = round.azimuth(centre);
    let r = round.radius_m;
    // Unrolled coordinates: arc length from the centre's azimuth, height.
    let mut unrolled = [[0.0f64; 2]; 4];
    for (u, c) in unrolled.iter_mut().zip(quad.corners) {
        let x = round.hit_or_outline(origin, ray(c))?;
        let da = (round.azimuth(x) - a0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        *u = [r * da, (x - round.centre).dot(round.axis)];
    }
    let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let [u0, u1, u2, u3] = unrolled;
    let length = 0.5 * (dist(u0, u1) + dist(u3, u2));
    let height = 0.5 * (dist(u0, u3) + dist(u1, u2));
    if !(length > 1e-5 && height > 1e-5) {
        return None;
    }
    let h_px = quad.height();
    let size_px = [(f64::from(h_px) * length / height) as f32, h_px];
    let zoom_from_hand = hand_from_zoom.inverse();
    let round = *round;
    let k = *k;
    let map = move |s: f32, t: f32| -> (f32, f32) {
        let (s, t) = (f64::from(s), f64::from(t));
        let w = [(1.0 - s) * (1.0 - t), s * (1.0 - t), s * t, (1.0 - s) * t];
        let (mut x, mut y) = (0.0, 0.0);
        for (w, u) in w.iter().zip(&unrolled) {
            x += w * u[0];
            y += w * u[1];
        }
        let p = zoom_from_hand.transform_point3(round.point_at(a0 + x / r, y));
        if p.z <= 1e-6 {
            return (-1.0, -1.0);
        }
        (
            (f64::from(k.fx) * p.x / p.z + f64::from(k.cx)) as f32,
            (f64::from(k.fy) * p.y / p.z + f64::from(k.cy)) as f32,
        )
    };
    Some(LineMap {
        size_px,
        map: Box::new(map),
    })
}

/// Whether each end of the line `quad` (its start, at corners 0 and 3,
/// and its end, at 1 and 2) in an image of intrinsics `k` is cut off: a
/// corner there within `margin` of the quad's heights of the image's
/// border, or, on the
/// round object `round` (hand frame; the zoom camera at `hand_from_zoom`)
/// when the line's centre lies on its side, the side there seen more
/// obliquely than `cut_angle` radians (or not at all: the ray passes
/// beside it).
fn cut_ends(
    quad: &Quad,
    k: &Intrinsics,
    hand_from_zoom: &DAffine3,
    round: Option<&RoundSurface>,
    cut_angle: f64,
    margin: f64,
) -> [bool; 2] {
    let h = margin * f64::from(quad.height()).max(1.0);
    let (w, hh) = (f64::from(k.width), f64::from(k.height));
    let near_border = |c: [f32; 2]| {
        let (x, y) = (f64::from(c[0]), f64::from(c[1]));
        x < h || y < h || x > w - 1.0 - h || y > hh - 1.0 - h
    };
    let [c0, c1, c2, c3] = quad.corners;
    let mut cut = [
        near_border(c0) || near_border(c3),
        near_border(c1) || near_border(c2),
    ];
    if let Some(round) = round {
        let origin = hand_from_zoom.translation;
        let ray = |px: [f32; 2]| {
            let d = k.unproject(Vec2::new(px[0], px[1]), 1.0);
            hand_from_zoom
                .transform_vector3(d.as_dvec3())
                .normalize_or_zero()
        };
        let mid = |a: [f32; 2], b: [f32; 2]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        if round.hit(origin, ray(quad.centre())).is_some() {
            let cos_cut = cut_angle.cos();
            let turned_away = |px: [f32; 2]| {
                let d = ray(px);
                match round.hit(origin, d) {
                    Some(x) => -round.normal_at(x).dot(d) < cos_cut,
                    None => true,
                }
            };
            cut[0] |= turned_away(mid(c0, c3));
            cut[1] |= turned_away(mid(c1, c2));
        }
    }
    cut
}

/// Where the held object is in a photograph: the cells of a coarse grid
/// over the image that its points (depth camera frame) project into,
/// grown by one cell, and the convex hull of those projections. The cell
/// is 8 depth-camera pixels' footprint, so the sparse projection of the
/// depth image covers the object without holes. The hull adds the faces
/// the zoom camera sees but the depth camera, 6 cm away, sees edge-on or
/// not at all: without it their text is dropped.
struct ObjectMask {
    cell: f32,
    cols: usize,
    rows: usize,
    on: Vec<bool>,
    hull: Vec<[f64; 2]>,
}

impl ObjectMask {
    fn new(points: &[Vec3], depth_from_zoom: &DAffine3, k: &Intrinsics, depth_fx: f32) -> Self {
        let cell = (8.0 * k.fx / depth_fx.max(1.0)).max(4.0);
        let cols = (k.width as f32 / cell).ceil() as usize + 1;
        let rows = (k.height as f32 / cell).ceil() as usize + 1;
        let mut hit = vec![false; cols * rows];
        let zoom_from_depth = depth_from_zoom.inverse();
        let mut projected: Vec<imageproc::point::Point<i32>> = Vec::new();
        for p in points {
            let z = zoom_from_depth.transform_point3(p.as_dvec3()).as_vec3();
            if let Some(px) = k.project(z) {
                if px.x.abs() < 1e6 && px.y.abs() < 1e6 {
                    projected.push(imageproc::point::Point::new(
                        px.x.round() as i32,
                        px.y.round() as i32,
                    ));
                }
                if k.contains(px) {
                    let (c, r) = ((px.x / cell) as usize, (px.y / cell) as usize);
                    hit[r.min(rows - 1) * cols + c.min(cols - 1)] = true;
                }
            }
        }
        // Distinct points only: imageproc's Graham scan orders equal
        // points inconsistently.
        projected.sort_by_key(|p| (p.x, p.y));
        projected.dedup();
        let hull = if projected.len() >= 3 {
            imageproc::geometry::convex_hull(projected)
                .into_iter()
                .map(|p| [f64::from(p.x), f64::from(p.y)])
                .collect()
        } else {
            Vec::new()
        };
        let mut on = hit.clone();
        for r in 0..rows {
            for c in 0..cols {
                if hit[r * cols + c] {
                    for (dr, dc) in [
                        (0, 1),
                        (2, 1),
                        (1, 0),
                        (1, 2),
                        (0, 0),
                        (0, 2),
                        (2, 0),
                        (2, 2),
                    ] {
                        let (rr, cc) = ((r + dr).wrapping_sub(1), (c + dc).wrapping_sub(1));
                        if rr < rows && cc < cols {
                            on[rr * cols + cc] = true;
                        }
                    }
                }
            }
        }
        Self {
            cell,
            cols,
            rows,
            on,
            hull,
        }
    }

    fn contains(&self, p: [f32; 2]) -> bool {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return false;
        }
        self.in_cells(p) || in_convex_polygon(&self.hull, [f64::from(p[0]), f64::from(p[1])])
    }

    fn in_cells(&self, p: [f32; 2]) -> bool {
        if !(p[0] >= 0.0 && p[1] >= 0.0) {
            return false;
        }
        let (c, r) = ((p[0] / self.cell) as usize, (p[1] / self.cell) as usize);
        c < self.cols && r < self.rows && self.on[r * self.cols + c]
    }
}

/// Checks `q` against the model's joint limits.
fn check_limits(model: &KinematicModel, q: &[f64]) -> Result<(), TextError> {
    if q.len() != model.len() {
        return Err(TextError::InvalidInput(format!(
            "{} readings for a {}-joint model",
            q.len(),
            model.len()
        )));
    }
    for (j, &v) in model.joints.iter().zip(q) {
        if !(v >= j.limits.lower && v <= j.limits.upper) {
            return Err(TextError::InvalidInput(format!(
                "joint {} at {v} is outside its limits [{}, {}]",
                j.name, j.limits.lower, j.limits.upper
            )));
        }
    }
    Ok(())
}

/// A search strategy: which (pose, zoom) pairs to photograph and read.
pub trait Strategy {
    /// A short name for reports ("PP", "PA", "TCZ").
    fn name(&self) -> &str;

    /// Explores the held object with `explorer`.
    ///
    /// # Errors
    /// Device errors and unreachable poses the strategy cannot do without.
    fn explore<R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized>(
        &mut self,
        explorer: &mut Explorer<'_, R, Z>,
    ) -> Result<Exploration, TextError>;
}

/// PP (7.3.2.1): each preprogrammed pose, gazing at the fixed hand-space
/// target, photographed and read at the widest zoom.
#[derive(Clone, Copy, Debug, Default)]
pub struct PreprogrammedPoses;

impl Strategy for PreprogrammedPoses {
    fn name(&self) -> &str {
        "PP"
    }

    fn explore<R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized>(
        &mut self,
        ex: &mut Explorer<'_, R, Z>,
    ) -> Result<Exploration, TextError> {
        // What this strategy makes of the object rests on its own sensing.
        ex.forget_object();
        let mut shots = Vec::new();
        let mut notes = Vec::new();
        for (k, pose) in ex.cfg.poses.clone().into_iter().enumerate() {
            let q = gaze_or_stay(ex, pose, ex.cfg.target_in_hand, k, &mut notes);
            ex.move_to(&q)?;
            shots.push(ex.photograph(0, true)?);
        }
        Ok(Exploration {
            strategy: self.name().into(),
            shots,
            quads_planned: 0,
            surveys: 0,
            notes,
        })
    }
}

/// PA (7.3.2.2): at each PP pose, the object's most oblique RANSAC plane
/// (support ≥ λ_r) is turned by the wrist to face the camera (eq. 7.2) and
/// gazed at, then photographed and read at the widest zoom. Where no
/// plane is found the PP view is used.
#[derive(Clone, Copy, Debug, Default)]
pub struct PlanarAlignment;

impl Strategy for PlanarAlignment {
    fn name(&self) -> &str {
        "PA"
    }

    fn explore<R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized>(
        &mut self,
        ex: &mut Explorer<'_, R, Z>,
    ) -> Result<Exploration, TextError> {
        // What this strategy makes of the object rests on its own sensing.
        ex.forget_object();
        let mut shots = Vec::new();
        let mut notes = Vec::new();
        for (k, pose) in ex.cfg.poses.clone().into_iter().enumerate() {
            let q0 = gaze_or_stay(ex, pose, ex.cfg.target_in_hand, k, &mut notes);
            ex.move_to(&q0)?;
            let points = ex.object_points()?;
            let planes = ransac_planes(&points, &ex.cfg.ransac)?;
            let chosen = planes
                .iter()
                .max_by(|a, b| a.obliquity().total_cmp(&b.obliquity()));
            if let Some(plane) = chosen {
                let hand_from_depth = ex.hand_from_depth(&q0)?;
                let n = hand_from_depth.transform_vector3(plane.normal.as_dvec3());
                let v = hand_from_depth.transform_point3(plane.point.as_dvec3());
                let aligned = align(
                    &ex.me.model,
                    &ex.me.depth_from_zoom,
                    &q0,
                    &ex.me.wrist,
                    n,
                    &ex.cfg.gaze,
                )?;
                let q = gaze_or_stay(ex, aligned.q, v, k, &mut notes);
                ex.move_to(&q)?;
            } else {
                notes.push(format!(
                    "pose {k}: no plane of {} points",
                    ex.cfg.ransac.min_support
                ));
            }
            shots.push(ex.photograph(0, true)?);
        }
        Ok(Exploration {
            strategy: self.name().into(),
            shots,
            quads_planned: 0,
            surveys: 0,
            notes,
        })
    }
}

/// `pose` with the neck gazing at `target` (hand frame), or `pose` as it
/// is (noted) when the gaze is out of reach.
fn gaze_or_stay<R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized>(
    ex: &mut Explorer<'_, R, Z>,
    pose: Vec<f64>,
    target: DVec3,
    k: usize,
    notes: &mut Vec<String>,
) -> Vec<f64> {
    match ex.gaze(&pose, target) {
        Ok(q) => q,
        Err(e) => {
            notes.push(format!("pose {k}: {e}; neck left as posed"));
            pose
        }
    }
}

/// TCZ (7.3.2.3); see the module docs.
#[derive(Clone, Copy, Debug)]
pub struct TextCentringZooming {
    /// Also read the survey photographs (the thesis only detects in them).
    /// They are taken anyway, so this costs OCR time, not photographs. Off
    /// by default: on the example objects it added no correct word that
    /// the zoomed views missed, and some wrong ones (crackers, one
    /// presentation: recall 0.76 either way, precision 0.92 without, 0.85
    /// with).
    pub read_survey: bool,
    /// Survey each pose at the most zoomed level whose image still holds
    /// the whole object, judged from its depth points (at least
    /// `survey_fraction` of them inside `fit_fraction` of the image),
    /// instead of at the widest zoom as the thesis does. The object fills
    /// more of the survey photograph, so text too small to detect at the
    /// widest zoom is found and planned. Default on.
    pub zoom_survey: bool,
    /// Share of the object's points the survey photograph must hold when
    /// `zoom_survey` is on, in (0, 1]. Default 0.98 (stray points at the
    /// filter's edges do not force the widest zoom).
    pub survey_fraction: f32,
    /// Place each quadrilateral on the object's RANSAC face that its
    /// centre ray meets ([`crate::plane::face_under_ray`]) before trying
    /// the thesis's PCA of a `lambda_ray` ball round the ray's hit, which
    /// near an edge mixes two faces' normals and turns the wrong face to
    /// the camera. Default on.
    pub faces_first: bool,
    /// Reject views in which the arm model lies on the line of sight to a
    /// quadrilateral ([`crate::filter::sight_blocked`]). Default on. A
    /// quadrilateral that the arm hides from its own view (faced and
    /// gazed at) at every zoom is planned without this check, as in the
    /// thesis, rather than not at all: a bag held flat on the palm has its
    /// forearm lying beside the text on that face, and the check (with the
    /// filter's arm radius, 5 cm) had left the face's text unread.
    pub arm_occludes: bool,
    /// After the PP surveys, survey the object's faces that none of them
    /// showed squarely: the six directions of the object's frame
    /// ([`face_directions`], from the faces of every point sensed so far)
    /// that no survey showed within `survey_angle` and that are not held
    /// against the hand, each turned to the camera by the wrist (eq. 7.2)
    /// if it can be (within `max_view_angle`, and 10° more squarely than
    /// any survey did), surveyed, and planned for like a PP survey. The
    /// six PP poses can leave a face unseen, or seen too obliquely to
    /// detect its print, for a grasp; the thesis then never reads it.
    /// Default on.
    pub unseen_faces: bool,
    /// With `unseen_faces`: a face counts as seen when a survey looked at
    /// it within this angle, radians, in (0, π/2]. Default 30°: small
    /// print on a face seen more obliquely is often not detected, so it
    /// is never planned for.
    pub survey_angle: f32,
    /// With `unseen_faces`: when the points sensed of the object lie on a
    /// cylinder ([`crate::round::round_surface`]: a can, a cup), look for
    /// its label from this many directions evenly round the axis (and its
    /// two ends) instead of from the six of [`face_directions`], which a
    /// curved label does not have. 0 treats every object as a box.
    /// Default 8 (45° apart: with `survey_angle` 30° no strip of label
    /// goes unsurveyed). Needs `round_objects`.
    pub round_steps: usize,
    /// Treat a held object whose points lie on a cylinder
    /// ([`crate::round::round_surface`]) as round: its unseen-face surveys
    /// step round the axis (`round_steps`), and each quadrilateral is
    /// placed on the cylinder instead of a plane and cut into pieces
    /// spanning at most `round_piece_angle` of it, each its own target of
    /// the set cover, faced squarely by a view that holds the whole line
    /// (so the border cuts none of its words). A line of print wrapped a
    /// third of the way round a can is then read facing each part of it
    /// instead of foreshortened at both ends from one view. Default on.
    pub round_objects: bool,
    /// With `round_objects`: the largest arc round the axis of one piece
    /// of a quadrilateral, radians, in (0, π]. Default 30°.
    pub round_piece_angle: f32,
    /// Do not plan for text that a zoomed view taken after an earlier
    /// survey already holds (by the same test as the set cover's: facing
    /// within `max_view_angle`, inside the image, not behind the arm): the
    /// set cover of the thesis is per survey, so a line that several
    /// surveys find is otherwise photographed again from each. Default
    /// off: the views again read what one view misses (glare, a line
    /// found only in part), so they are worth their cost. On the four
    /// round example objects, 4 grasps each, on: TCZ recall 0.56 at 23
    /// images; off: 0.68 at 38 (docs/CHAPTER7.md).
    pub skip_seen: bool,
}

impl Default for TextCentringZooming {
    fn default() -> Self {
        Self {
            read_survey: false,
            zoom_survey: true,
            survey_fraction: 0.98,
            faces_first: true,
            arm_occludes: true,
            unseen_faces: true,
            survey_angle: 30f32.to_radians(),
            round_steps: 8,
            round_objects: true,
            round_piece_angle: 30f32.to_radians(),
            skip_seen: false,
        }
    }
}

/// The survey level for `points` (depth camera frame) seen from where the
/// robot stands: see [`tightest_level_holding`].
fn survey_level<R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized>(
    ex: &mut Explorer<'_, R, Z>,
    points: &[Vec3],
    fraction: f32,
) -> Result<usize, TextError> {
    let zoom_from_depth = ex.me.depth_from_zoom.inverse();
    let in_zoom: Vec<DVec3> = points
        .iter()
        .map(|p| zoom_from_depth.transform_point3(p.as_dvec3()))
        .collect();
    let levels = (0..ex.zoom.zoom_levels().len())
        .map(|z| ex.intrinsics(z))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(tightest_level_holding(
        &in_zoom,
        &levels,
        ex.cfg.fit_fraction,
        fraction,
    ))
}

/// The most zoomed of `levels` (intrinsics, widest first) at which at
/// least `fraction` of `points` (zoom camera frame, metres) project inside
/// the central `fit_fraction` of the image; 0 (the widest) when none does
/// or there are no points.
fn tightest_level_holding(
    points: &[DVec3],
    levels: &[Intrinsics],
    fit_fraction: f32,
    fraction: f32,
) -> usize {
    if points.is_empty() {
        return 0;
    }
    let need = (f64::from(fraction) * points.len() as f64).ceil() as usize;
    let f = f64::from(fit_fraction);
    for (level, k) in levels.iter().enumerate().skip(1).rev() {
        let (cx, cy) = (
            0.5 * f64::from(k.width) - 0.5,
            0.5 * f64::from(k.height) - 0.5,
        );
        let (hw, hh) = (0.5 * f64::from(k.width) * f, 0.5 * f64::from(k.height) * f);
        let inside = points
            .iter()
            .filter(|x| {
                x.z > 0.0 && {
                    let u = f64::from(k.fx) * x.x / x.z + f64::from(k.cx);
                    let v = f64::from(k.fy) * x.y / x.z + f64::from(k.cy);
                    (u - cx).abs() <= hw && (v - cy).abs() <= hh
                }
            })
            .count();
        if inside >= need {
            return level;
        }
    }
    0
}

/// A quadrilateral placed on the object, hand frame.
#[derive(Clone, Debug)]
struct PlacedQuad {
    corners: [DVec3; 4],
    normal: DVec3,
    centre: DVec3,
    /// A piece of a line on a round object: the whole line's corners,
    /// which a view must hold in its image (so that no word of the line is
    /// cut by the border) while it faces this piece.
    line: Option<[DVec3; 4]>,
}

impl Strategy for TextCentringZooming {
    fn name(&self) -> &str {
        "TCZ"
    }

    fn explore<R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized>(
        &mut self,
        ex: &mut Explorer<'_, R, Z>,
    ) -> Result<Exploration, TextError> {
        // What this strategy makes of the object rests on its own sensing.
        ex.forget_object();
        let mut shots = Vec::new();
        let mut notes = Vec::new();
        if !(self.survey_fraction > 0.0 && self.survey_fraction <= 1.0) {
            return Err(TextError::InvalidConfig {
                field: "TextCentringZooming::survey_fraction".into(),
                reason: format!("{} is not in (0, 1]", self.survey_fraction),
            });
        }
        if !(self.round_piece_angle > 0.0 && self.round_piece_angle <= std::f32::consts::PI) {
            return Err(TextError::InvalidConfig {
                field: "TextCentringZooming::round_piece_angle".into(),
                reason: format!("{} rad is not in (0, π]", self.round_piece_angle),
            });
        }
        if !(self.survey_angle > 0.0 && self.survey_angle <= std::f32::consts::FRAC_PI_2) {
            return Err(TextError::InvalidConfig {
                field: "TextCentringZooming::survey_angle".into(),
                reason: format!("{} rad is not in (0, π/2]", self.survey_angle),
            });
        }
        let mut planned = 0;
        // Where each survey was taken from, for the unseen faces.
        let mut surveyed: Vec<Vec<f64>> = Vec::new();
        // The zoomed views taken so far.
        let mut zoomed: Vec<View> = Vec::new();
        for (k, pose) in ex.cfg.poses.clone().into_iter().enumerate() {
            let q0 = gaze_or_stay(ex, pose, ex.cfg.target_in_hand, k, &mut notes);
            ex.move_to(&q0)?;
            planned += self.survey_and_zoom(ex, &q0, &mut shots, &mut zoomed)?;
            surveyed.push(q0);
        }
        let mut surveys = surveyed.len();
        if self.unseen_faces {
            let (p, n) = self.survey_unseen(ex, &surveyed, &mut shots, &mut zoomed, &mut notes)?;
            planned += p;
            surveys += n;
        }
        Ok(Exploration {
            strategy: self.name().into(),
            shots,
            quads_planned: planned,
            surveys,
            notes,
        })
    }
}

impl TextCentringZooming {
    /// At `q0`, where the robot stands: a survey photograph, the views that
    /// face, centre and zoom on each quadrilateral found in it, and the
    /// fewest of them that see all (greedy set cover), each photographed
    /// and read. Appends to `shots`; returns the quadrilaterals planned.
    fn survey_and_zoom<R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized>(
        &self,
        ex: &mut Explorer<'_, R, Z>,
        q0: &[f64],
        shots: &mut Vec<Shot>,
        zoomed: &mut Vec<View>,
    ) -> Result<usize, TextError> {
        let levels = ex.zoom.zoom_levels().len();
        let points = ex.object_points()?;
        let survey = if self.zoom_survey {
            survey_level(ex, &points, self.survey_fraction)?
        } else {
            0
        };
        let shot = ex.photograph(survey, self.read_survey)?;
        let quads: Vec<Quad> = shot.paragraphs.iter().map(|p| p.quad).collect();
        shots.push(shot);
        if quads.is_empty() {
            return Ok(0);
        }
        let k0 = ex.intrinsics(survey)?;
        let hand_from_depth = ex.hand_from_depth(q0)?;
        let faces = if self.faces_first {
            ransac_planes(&points, &ex.cfg.ransac)?
        } else {
            Vec::new()
        };
        let round = if self.round_objects {
            ex.object_round()
        } else {
            None
        };
        let mut placed: Vec<PlacedQuad> = quads
            .iter()
            .flat_map(|q| {
                round
                    .and_then(|r| {
                        place_on_round(
                            q,
                            &k0,
                            &ex.me.depth_from_zoom,
                            &hand_from_depth,
                            &r,
                            f64::from(self.round_piece_angle),
                        )
                    })
                    .unwrap_or_else(|| {
                        vec![place_quad(
                            q,
                            &k0,
                            &ex.me.depth_from_zoom,
                            &hand_from_depth,
                            &points,
                            &faces,
                            ex.cfg,
                        )]
                    })
            })
            .collect();
        // Text that a zoomed view of an earlier survey already held
        // squarely is not photographed again (another survey often finds
        // the same line).
        if self.skip_seen {
            let mut keep = Vec::with_capacity(placed.len());
            'next: for p in placed {
                for v in zoomed.iter() {
                    let k = ex.intrinsics(v.zoom)?;
                    if sees(
                        &ex.me.model,
                        &ex.me.depth_from_zoom,
                        &k,
                        &v.q,
                        &p,
                        ex.cfg,
                        self.arm_occludes,
                    )? {
                        continue 'next;
                    }
                }
                keep.push(p);
            }
            placed = keep;
        }
        // One view per quadrilateral: faced, centred, most zoomed that holds
        // it. A quadrilateral that the arm hides from its own view at every
        // zoom is judged without the arm (the thesis's rule), here and in
        // the cover: the arm check is there to choose between views, and
        // dropping the text would read none of it.
        let mut views: Vec<View> = Vec::new();
        let mut judge_arm = vec![self.arm_occludes; placed.len()];
        for (i, p) in placed.iter().enumerate() {
            let Ok(aligned) = align(
                &ex.me.model,
                &ex.me.depth_from_zoom,
                q0,
                &ex.me.wrist,
                p.normal,
                &ex.cfg.gaze,
            ) else {
                continue;
            };
            let Ok(q) = ex.gaze(&aligned.q, p.centre) else {
                continue;
            };
            let mut best = None;
            for arm in [self.arm_occludes, false] {
                for z in 0..levels {
                    let k = ex.intrinsics(z)?;
                    if sees(&ex.me.model, &ex.me.depth_from_zoom, &k, &q, p, ex.cfg, arm)? {
                        best = Some(z);
                    }
                }
                if best.is_some() || !arm {
                    judge_arm[i] = arm;
                    break;
                }
            }
            if let Some(zoom) = best {
                views.push(View { q, zoom });
            }
        }
        // Which quadrilaterals each view sees, then the fewest views.
        let mut sets = Vec::with_capacity(views.len());
        for v in &views {
            let k = ex.intrinsics(v.zoom)?;
            let mut set = Vec::new();
            for (i, p) in placed.iter().enumerate() {
                if sees(
                    &ex.me.model,
                    &ex.me.depth_from_zoom,
                    &k,
                    &v.q,
                    p,
                    ex.cfg,
                    judge_arm[i],
                )? {
                    set.push(i);
                }
            }
            sets.push(set);
        }
        let cover = greedy_cover(placed.len(), &sets)?;
        for &i in &cover.chosen {
            zoomed.push(views[i].clone());
            ex.move_to(&views[i].q)?;
            let mut shot = ex.photograph(views[i].zoom, true)?;
            let k = ex.intrinsics(views[i].zoom)?;
            let zoom_from_hand = zoom_from_hand(&ex.me.model, &ex.me.depth_from_zoom, &views[i].q)?;
            shot.expected = sets[i]
                .iter()
                .filter_map(|&j| project_quad(&zoom_from_hand, &k, &placed[j]))
                .collect();
            shots.push(shot);
        }
        Ok(quads.len())
    }

    /// The unseen-faces surveys (see [`TextCentringZooming::unseen_faces`]):
    /// each direction of [`face_directions`] that no survey of `surveyed`
    /// (and no survey made here) showed within `survey_angle` and that
    /// does not point into the hand model is turned to the camera from the
    /// survey pose that showed it best, gazed at and surveyed. Returns the
    /// quadrilaterals planned and the surveys taken.
    fn survey_unseen<R: Actuators + DepthCamera + ?Sized, Z: ZoomCamera + ?Sized>(
        &self,
        ex: &mut Explorer<'_, R, Z>,
        surveyed: &[Vec<f64>],
        shots: &mut Vec<Shot>,
        zoomed: &mut Vec<View>,
        notes: &mut Vec<String>,
    ) -> Result<(usize, usize), TextError> {
        let object: Vec<Vec3> = ex.object_in_hand().to_vec();
        let round = (self.round_objects && self.round_steps > 0)
            .then(|| ex.object_round())
            .flatten();
        let directions = match round {
            Some(r) => {
                notes.push(format!(
                    "round: radius {:.1} mm, axis {:.2?} (hand frame), {:.0}° of arc seen, RMS {:.1} mm",
                    r.radius_m * 1e3,
                    r.axis.to_array(),
                    r.arc_deg,
                    r.rms_m * 1e3
                ));
                r.directions(self.round_steps)
            }
            None => face_directions(&object, &ex.cfg.ransac)?,
        };
        if directions.is_empty() {
            return Ok((0, 0));
        }
        let n = object.len() as f64;
        // A round object's centre is on its axis (the points sensed are of
        // the side facing the cameras, so their mean is not).
        let centre = round.map_or_else(
            || object.iter().fold(DVec3::ZERO, |a, p| a + p.as_dvec3()) / n,
            |r| r.centre,
        );
        let cos_max = f64::from(ex.cfg.max_view_angle.cos());
        let cos_seen = f64::from(self.survey_angle.cos());
        // How squarely the zoom camera at q faces direction d: the cosine
        // between d and the way back along the optical axis.
        let facing = |ex: &Explorer<'_, R, Z>, q: &[f64], d: DVec3| -> Result<f64, TextError> {
            let m = zoom_from_hand(&ex.me.model, &ex.me.depth_from_zoom, q)?.matrix3;
            Ok(-(m * d).z)
        };
        let mut from: Vec<Vec<f64>> = surveyed.to_vec();
        let mut planned = 0;
        for d in directions {
            let mut best: Option<(f64, &Vec<f64>)> = None;
            for q in &from {
                let f = facing(ex, q, d)?;
                if best.is_none_or(|(b, _)| f > b) {
                    best = Some((f, q));
                }
            }
            let Some((f, start)) = best else { continue };
            if f >= cos_seen || points_into_hand(&ex.me.hand_in_hand, centre, d) {
                continue;
            }
            let start = start.clone();
            let Ok(aligned) = align(
                &ex.me.model,
                &ex.me.depth_from_zoom,
                &start,
                &ex.me.wrist,
                d,
                &ex.cfg.gaze,
            ) else {
                continue;
            };
            // Worth a photograph if the wrist turns it within
            // max_view_angle and at least 10° more squarely than before.
            let angle = |c: f64| c.clamp(-1.0, 1.0).acos().to_degrees();
            if -aligned.cost < cos_max || angle(-aligned.cost) > angle(f) - 10.0 {
                notes.push(format!(
                    "face towards {:.2?} (hand frame): seen at best {:.0}° from the camera; the wrist turns it to {:.0}°",
                    d.to_array(),
                    angle(f),
                    angle(-aligned.cost)
                ));
                continue;
            }
            // Gaze at where the face is: the object's extent along d.
            let reach = object
                .iter()
                .map(|p| (p.as_dvec3() - centre).dot(d))
                .fold(0.0, f64::max);
            let k = from.len();
            let q = gaze_or_stay(ex, aligned.q, centre + d * reach, k, notes);
            ex.move_to(&q)?;
            planned += self.survey_and_zoom(ex, &q, shots, zoomed)?;
            from.push(q);
        }
        Ok((planned, from.len() - surveyed.len()))
    }
}

/// The six directions (hand frame, unit) of the held object's frame: the
/// normal of the largest face of the points `object` (hand frame, e.g.
/// [`Explorer::object_in_hand`]; RANSAC, `ransac`), the component of the
/// next face's normal across it, and their cross product, each both ways.
/// On a box these are its six face normals whichever faces were seen;
/// with one face only the other two axes come from PCA of the points.
/// Empty when no face has `ransac.min_support` points.
///
/// # Errors
/// As [`ransac_planes`].
pub fn face_directions(object: &[Vec3], ransac: &RansacConfig) -> Result<Vec<DVec3>, TextError> {
    let planes = ransac_planes(object, ransac)?;
    let Some(first) = planes.first() else {
        return Ok(Vec::new());
    };
    let a = first.normal.as_dvec3().normalize_or(DVec3::Z);
    let across = |n: DVec3| {
        let t = n - a * n.dot(a);
        (t.length() > 0.5).then(|| t.normalize())
    };
    let b = planes
        .iter()
        .skip(1)
        .find_map(|p| across(p.normal.as_dvec3()))
        .or_else(|| {
            // PCA's largest axis, across the face.
            let pts: Vec<DVec3> = object.iter().map(|p| p.as_dvec3()).collect();
            let c = pts.iter().fold(DVec3::ZERO, |s, p| s + *p) / pts.len() as f64;
            let mut cov = nalgebra::Matrix3::<f64>::zeros();
            for p in &pts {
                let d = *p - c;
                let d = nalgebra::Vector3::new(d.x, d.y, d.z);
                cov += d * d.transpose();
            }
            let eig = nalgebra::SymmetricEigen::new(cov);
            let i = eig.eigenvalues.imax();
            let v = eig.eigenvectors.column(i);
            across(DVec3::new(v[0], v[1], v[2]))
        })
        .unwrap_or_else(|| a.any_orthonormal_vector());
    let c = a.cross(b);
    Ok(vec![a, -a, b, -b, c, -c])
}

/// Whether the line from the object's centre `centre` along `d` (hand
/// frame) passes through the hand model `hand` (hand frame): at least
/// [`HAND_HITS`] of its points on that side within [`HAND_LINE_M`] of the
/// line. That face is held against the palm or fingers and cannot be seen.
fn points_into_hand(hand: &[Vec3], centre: DVec3, d: DVec3) -> bool {
    hand.iter()
        .filter(|h| {
            let r = h.as_dvec3() - centre;
            let along = r.dot(d);
            along > 0.0 && (r - d * along).length() < HAND_LINE_M
        })
        .count()
        >= HAND_HITS
}

/// See [`points_into_hand`]: metres.
const HAND_LINE_M: f64 = 0.02;
/// See [`points_into_hand`].
const HAND_HITS: usize = 10;

/// The plane under `quad`: the face of `faces` that a ray from the zoom
/// camera through its centre meets, else (the thesis) PCA within λ_ray of
/// that ray's hit on the object's points, else the thesis's fallback (a
/// plane facing the camera at the hand's depth); its corners are the image
/// corners' rays cut by that plane. Returned in the hand frame.
#[allow(clippy::too_many_arguments)]
fn place_quad(
    quad: &Quad,
    k: &Intrinsics,
    depth_from_zoom: &DAffine3,
    hand_from_depth: &DAffine3,
    points: &[Vec3],
    faces: &[Plane],
    cfg: &ExploreConfig,
) -> PlacedQuad {
    let origin = depth_from_zoom.translation.as_vec3();
    let ray = |px: [f32; 2]| -> Vec3 {
        let d = k.unproject(Vec2::new(px[0], px[1]), 1.0);
        depth_from_zoom.transform_vector3(d.as_dvec3()).as_vec3()
    };
    let centre_ray = ray(quad.centre());
    let plane = face_under_ray(
        faces,
        points,
        origin,
        centre_ray,
        cfg.lambda_ray_m,
        cfg.ransac.inlier_m,
        cfg.min_ray_points,
    )
    .or_else(|| {
        plane_under_ray(
            points,
            origin,
            centre_ray,
            cfg.lambda_ray_m,
            cfg.min_ray_points,
        )
    })
    .unwrap_or_else(|| {
        // Fallback: at the hand's depth, facing the zoom camera.
        let hand_depth = hand_from_depth.inverse().translation.z as f32;
        let t = (hand_depth - origin.z) / centre_ray.z.max(1e-6);
        Plane {
            point: origin + t * centre_ray,
            normal: -depth_from_zoom.transform_vector3(DVec3::Z).as_vec3(),
            support: 0,
        }
    });
    let cut = |d: Vec3| -> Vec3 {
        let den = d.dot(plane.normal);
        let t = if den.abs() < 1e-6 {
            0.0
        } else {
            (plane.point - origin).dot(plane.normal) / den
        };
        origin + t.max(0.0) * d
    };
    let corners = quad
        .corners
        .map(|c| hand_from_depth.transform_point3(cut(ray(c)).as_dvec3()));
    PlacedQuad {
        line: None,
        corners,
        normal: hand_from_depth
            .transform_vector3(plane.normal.as_dvec3())
            .normalize_or(DVec3::Z),
        centre: hand_from_depth.transform_point3(plane.point.as_dvec3()),
    }
}

/// Most pieces of a quadrilateral on a round object, each way.
const MAX_PIECES: usize = 6;

/// `quad` (in the image of `k`) placed on the round object `round` (hand
/// frame) and cut into pieces along and across it, each spanning at most
/// `piece` radians round the axis: every image point's ray meets the
/// cylinder ([`RoundSurface::hit_or_outline`]), and each piece faces along
/// the cylinder's normal at its centre. `None` when the quadrilateral's
/// centre ray does not meet the side (print on an end, or not on the
/// object); the caller then places it on a plane.
fn place_on_round(
    quad: &Quad,
    k: &Intrinsics,
    depth_from_zoom: &DAffine3,
    hand_from_depth: &DAffine3,
    round: &RoundSurface,
    piece: f64,
) -> Option<Vec<PlacedQuad>> {
    let hand_from_zoom = *hand_from_depth * *depth_from_zoom;
    let origin = hand_from_zoom.translation;
    let ray = |px: [f64; 2]| -> DVec3 {
        let d = k.unproject(Vec2::new(px[0] as f32, px[1] as f32), 1.0);
        hand_from_zoom.transform_vector3(d.as_dvec3())
    };
    let c = quad.corners.map(|c| [f64::from(c[0]), f64::from(c[1])]);
    // Bilinear: s along the line (corner 0 → 1), t across (0 → 3).
    let at = |s: f64, t: f64| -> [f64; 2] {
        let w = [(1.0 - s) * (1.0 - t), s * (1.0 - t), s * t, (1.0 - s) * t];
        [
            w.iter().zip(&c).map(|(w, c)| w * c[0]).sum(),
            w.iter().zip(&c).map(|(w, c)| w * c[1]).sum(),
        ]
    };
    let centre = round.hit(origin, ray(at(0.5, 0.5)))?;
    let on = |s: f64, t: f64| round.hit_or_outline(origin, ray(at(s, t)));
    // The cumulative arc round the axis along a path through the quad,
    // sampled, to cut it at equal arcs (equal steps in the image are not:
    // the side foreshortens towards the outline).
    const STEPS: usize = 32;
    let arcs = |path: &dyn Fn(f64) -> (f64, f64)| -> Option<Vec<f64>> {
        let mut acc = vec![0.0];
        let mut last = round.azimuth(on(path(0.0).0, path(0.0).1)?);
        for i in 1..=STEPS {
            let (s, t) = path(i as f64 / STEPS as f64);
            let a = round.azimuth(on(s, t)?);
            let d = (a - last + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            acc.push(acc[i - 1] + d);
            last = a;
        }
        Some(acc)
    };
    // The path parameter where the arc reaches `share` of its total.
    let at_share = |acc: &[f64], share: f64| -> f64 {
        let goal = share * acc[STEPS];
        for i in 0..STEPS {
            let (a, b) = (acc[i], acc[i + 1]);
            if (goal - a) * (goal - b) <= 0.0 && a != b {
                return (i as f64 + (goal - a) / (b - a)) / STEPS as f64;
            }
        }
        share
    };
    // Pieces of at most `piece` (1% over is one piece: rounding).
    let cuts = |acc: &[f64]| -> Vec<f64> {
        let n = ((acc[STEPS].abs() / piece - 0.01).ceil() as usize).clamp(1, MAX_PIECES);
        (0..=2 * n)
            .map(|j| at_share(acc, j as f64 / (2 * n) as f64))
            .collect()
    };
    // Along the line: cuts at equal arcs, with each piece's middle between.
    let along = cuts(&arcs(&|x| (x, 0.5))?);
    let across = cuts(&arcs(&|x| (0.5, x))?);
    let (ns, nt) = ((along.len() - 1) / 2, (across.len() - 1) / 2);
    let whole = [on(0.0, 0.0)?, on(1.0, 0.0)?, on(1.0, 1.0)?, on(0.0, 1.0)?];
    let mut out = Vec::with_capacity(ns * nt);
    for i in 0..ns {
        for j in 0..nt {
            let (s0, sm, s1) = (along[2 * i], along[2 * i + 1], along[2 * i + 2]);
            let (t0, tm, t1) = (across[2 * j], across[2 * j + 1], across[2 * j + 2]);
            let corners = [on(s0, t0)?, on(s1, t0)?, on(s1, t1)?, on(s0, t1)?];
            let mid = if ns * nt == 1 { centre } else { on(sm, tm)? };
            out.push(PlacedQuad {
                corners,
                normal: round.normal_at(mid),
                centre: mid,
                line: Some(whole),
            });
        }
    }
    Some(out)
}

/// `p`'s corners projected into the zoom image (`k`), or `None` if one
/// is behind the camera.
fn project_quad(zoom_from_hand: &DAffine3, k: &Intrinsics, p: &PlacedQuad) -> Option<Quad> {
    let mut corners = [[0f32; 2]; 4];
    for (c, x) in corners.iter_mut().zip(&p.corners) {
        let x = zoom_from_hand.transform_point3(*x);
        if x.z <= 0.0 {
            return None;
        }
        *c = [
            (f64::from(k.fx) * x.x / x.z + f64::from(k.cx)) as f32,
            (f64::from(k.fy) * x.y / x.z + f64::from(k.cy)) as f32,
        ];
    }
    Some(Quad { corners })
}

/// Whether the zoom camera at `q` with intrinsics `k` sees all of `p`
/// (corners, or for a piece of a line its whole line's, inside
/// `fit_fraction` of the image and, with `drop_cut_words`, `cut_margin`
/// of its height in from the border) facing it within
/// `max_view_angle`, and, if `arm_occludes`, with no capsule of the arm
/// (all but the last, which ends at the hand;
/// [`crate::filter::arm_capsules`] at the filter's arm radius) on the line
/// of sight to its centre or a corner.
#[allow(clippy::too_many_arguments)]
fn sees(
    model: &KinematicModel,
    depth_from_zoom: &DAffine3,
    k: &Intrinsics,
    q: &[f64],
    p: &PlacedQuad,
    cfg: &ExploreConfig,
    arm_occludes: bool,
) -> Result<bool, TextError> {
    let zoom_from_hand = zoom_from_hand(model, depth_from_zoom, q)?;
    let n = zoom_from_hand.transform_vector3(p.normal);
    let c = zoom_from_hand.transform_point3(p.centre);
    // Facing: the normal points back along the viewing ray.
    if c.z <= 0.0 || -n.dot(c.normalize()) < f64::from(cfg.max_view_angle.cos()) {
        return Ok(false);
    }
    if arm_occludes && arm_blocks(model, depth_from_zoom, q, p, cfg.filter.arm_radius_m)? {
        return Ok(false);
    }
    let corners = p.line.as_ref().unwrap_or(&p.corners);
    let mut px = [[0.0f64; 2]; 4];
    for (uv, corner) in px.iter_mut().zip(corners) {
        let x = zoom_from_hand.transform_point3(*corner);
        if x.z <= 0.0 {
            return Ok(false);
        }
        *uv = [
            f64::from(k.fx) * x.x / x.z + f64::from(k.cx),
            f64::from(k.fy) * x.y / x.z + f64::from(k.cy),
        ];
    }
    // Inside the central `fit_fraction`, and, when cut words are dropped,
    // far enough in from the border that neither end reads as cut
    // (`cut_ends`).
    let f = f64::from(cfg.fit_fraction);
    let (w, h) = (f64::from(k.width), f64::from(k.height));
    let margin = if cfg.drop_cut_words {
        let projected = Quad {
            corners: px.map(|[u, v]| [u as f32, v as f32]),
        };
        f64::from(cfg.cut_margin) * f64::from(projected.height())
    } else {
        0.0
    };
    let (hw, hh) = (
        (0.5 * w * f).min(0.5 * w - 0.5 - margin),
        (0.5 * h * f).min(0.5 * h - 0.5 - margin),
    );
    let (cx, cy) = (0.5 * w - 0.5, 0.5 * h - 0.5);
    Ok(px
        .iter()
        .all(|&[u, v]| (u - cx).abs() <= hw && (v - cy).abs() <= hh))
}

/// Whether the arm at `q` (its capsules but the last, which ends at the
/// hand, of `radius`; [`arm_capsules`]) cuts a line of sight from the zoom
/// camera to `p`'s centre or corners ([`sight_blocked`]).
fn arm_blocks(
    model: &KinematicModel,
    depth_from_zoom: &DAffine3,
    q: &[f64],
    p: &PlacedQuad,
    radius: f32,
) -> Result<bool, TextError> {
    let capsules = arm_capsules(model, q, radius)?;
    let Some((_, arm)) = capsules.split_last() else {
        return Ok(false);
    };
    let depth_from_hand = model
        .forward(q)
        .map_err(|e| TextError::InvalidInput(format!("arm pose: {e}")))?;
    let targets: Vec<Vec3> = std::iter::once(p.centre)
        .chain(p.corners)
        .map(|x| depth_from_hand.transform_point3(x).as_vec3())
        .collect();
    Ok(sight_blocked(
        arm,
        depth_from_zoom.translation.as_vec3(),
        &targets,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn levels() -> Vec<Intrinsics> {
        let base = Intrinsics {
            width: 2048,
            height: 1536,
            fx: 2196.0,
            fy: 2196.0,
            cx: 1023.5,
            cy: 767.5,
        };
        [1.0, 1.7, 2.9, 5.0].map(|m| base.zoomed(m)).to_vec()
    }

    /// A square object `half` metres across each way, `depth` ahead, off
    /// the optical axis by `offset` along x.
    fn object(half: f64, depth: f64, offset: f64) -> Vec<DVec3> {
        let mut pts = Vec::new();
        for i in -10..=10 {
            for j in -10..=10 {
                let (x, y) = (f64::from(i) / 10.0 * half, f64::from(j) / 10.0 * half);
                pts.push(DVec3::new(offset + x, y, depth));
            }
        }
        pts
    }

    #[test]
    fn the_survey_zooms_as_far_as_the_object_still_fits() {
        let ks = levels();
        // 10 cm across at 0.5 m: 439 px at level 0, 2196 px at level 3
        // (too wide for 0.9 of 1536), 1274 px at level 2 (fits).
        assert_eq!(
            tightest_level_holding(&object(0.05, 0.5, 0.0), &ks, 0.9, 1.0),
            2
        );
        // A small object fits even the tightest zoom.
        assert_eq!(
            tightest_level_holding(&object(0.01, 0.5, 0.0), &ks, 0.9, 1.0),
            3
        );
        // A large one only the widest.
        assert_eq!(
            tightest_level_holding(&object(0.2, 0.5, 0.0), &ks, 0.9, 1.0),
            0
        );
        // 10 cm off the axis, the small object leaves the two tightest
        // zooms' views (their fitting half-widths at 0.5 m are 4.2 and
        // 7.2 cm) but not level 1's (12.3 cm).
        assert_eq!(
            tightest_level_holding(&object(0.01, 0.5, 0.1), &ks, 0.9, 1.0),
            1
        );
        // Nothing seen: the widest zoom.
        assert_eq!(tightest_level_holding(&[], &ks, 0.9, 1.0), 0);
        // A few stray points behind the camera do not force the widest
        // zoom when the fraction allows for them.
        let mut pts = object(0.01, 0.5, 0.0);
        pts.extend([DVec3::new(0.0, 0.0, -1.0); 5]);
        assert_eq!(tightest_level_holding(&pts, &ks, 0.9, 1.0), 0);
        assert_eq!(tightest_level_holding(&pts, &ks, 0.9, 0.98), 3);
    }

    /// Points on the faces of a box of half-sides `h`, rotated by `r`
    /// about its centre `c`, only on the faces whose outward normals (box
    /// frame) are in `faces`, every 4 mm.
    fn box_faces(h: DVec3, r: glam::DQuat, c: DVec3, faces: &[DVec3]) -> Vec<Vec3> {
        let mut pts = Vec::new();
        for &n in faces {
            let (u, v) = (
                n.any_orthonormal_vector(),
                n.cross(n.any_orthonormal_vector()),
            );
            let (hu, hv) = ((u * h).abs().element_sum(), (v * h).abs().element_sum());
            let d = (n * h).abs().element_sum();
            let steps = |half: f64| (half / 0.004) as i32;
            for i in -steps(hu)..=steps(hu) {
                for j in -steps(hv)..=steps(hv) {
                    let p = n * d + u * (f64::from(i) * 0.004) + v * (f64::from(j) * 0.004);
                    pts.push((c + r * p).as_vec3());
                }
            }
        }
        pts
    }

    #[test]
    fn face_directions_include_the_faces_never_seen() {
        let r = glam::DQuat::from_euler(glam::EulerRot::ZYX, 0.4, -0.3, 0.2);
        let c = DVec3::new(0.01, -0.02, -0.12);
        let h = DVec3::new(0.065, 0.035, 0.0375);
        // Three faces seen (+x, +y, -z): the unseen -x, -y, +z must be
        // among the six directions, each within 3°.
        let seen = box_faces(h, r, c, &[DVec3::X, DVec3::Y, DVec3::NEG_Z]);
        let dirs = face_directions(&seen, &RansacConfig::default()).unwrap();
        assert_eq!(dirs.len(), 6);
        for n in [
            DVec3::X,
            DVec3::Y,
            DVec3::Z,
            DVec3::NEG_X,
            DVec3::NEG_Y,
            DVec3::NEG_Z,
        ] {
            let want = r * n;
            let best = dirs.iter().map(|d| d.dot(want)).fold(-1.0, f64::max);
            assert!(best > 3f64.to_radians().cos(), "{n}: best cos {best}");
        }
        // One face only: still six orthonormal directions, two of them
        // its normal both ways.
        let one = box_faces(h, r, c, &[DVec3::Y]);
        let dirs = face_directions(&one, &RansacConfig::default()).unwrap();
        assert_eq!(dirs.len(), 6);
        assert!(dirs[0].dot(r * DVec3::Y).abs() > 0.999);
        assert!(dirs[2].dot(dirs[0]).abs() < 1e-9 && dirs[4].dot(dirs[0]).abs() < 1e-9);
        // Too few points for a face: none.
        let few = &one[..50];
        assert!(
            face_directions(few, &RansacConfig::default())
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn a_face_held_against_the_hand_is_not_looked_for() {
        // A palm: an 8 x 8 cm plate of points at z = -0.085 (hand frame),
        // the object's centre 6 cm beyond it along -z.
        let palm: Vec<Vec3> = (0..40)
            .flat_map(|i| (0..40).map(move |j| (i, j)))
            .map(|(i, j)| Vec3::new(-0.04 + 0.002 * i as f32, -0.04 + 0.002 * j as f32, -0.085))
            .collect();
        let centre = DVec3::new(0.0, 0.0, -0.145);
        assert!(points_into_hand(&palm, centre, DVec3::Z));
        assert!(!points_into_hand(&palm, centre, DVec3::NEG_Z));
        assert!(!points_into_hand(&palm, centre, DVec3::X));
        // Off to the side of the palm, the line misses it.
        assert!(!points_into_hand(
            &palm,
            centre + DVec3::new(0.08, 0.0, 0.0),
            DVec3::Z
        ));
    }

    /// A can of radius 33 mm, axis along the image's y, 0.5 m in front of
    /// the zoom camera (hand frame = depth frame = zoom frame).
    fn can() -> RoundSurface {
        RoundSurface {
            axis: DVec3::Y,
            centre: DVec3::new(0.0, 0.0, 0.5),
            radius_m: 0.033,
            rms_m: 0.0,
            arc_deg: 360.0,
            half_length_m: 0.06,
            side_points: 0,
        }
    }

    /// The pixel (image `k`, camera frame) of the can's side at azimuth
    /// `a` (radians from facing the camera, towards +x) and height `y`.
    fn on_can(k: &Intrinsics, a: f64, y: f64) -> [f32; 2] {
        let p = DVec3::new(0.033 * a.sin(), y, 0.5 - 0.033 * a.cos());
        [
            (f64::from(k.fx) * p.x / p.z + f64::from(k.cx)) as f32,
            (f64::from(k.fy) * p.y / p.z + f64::from(k.cy)) as f32,
        ]
    }

    #[test]
    fn a_line_round_a_can_is_placed_in_pieces_that_face_out() {
        let k = levels()[1];
        let a = 60f64.to_radians();
        let quad = Quad {
            corners: [
                on_can(&k, -a, -0.004),
                on_can(&k, a, -0.004),
                on_can(&k, a, 0.004),
                on_can(&k, -a, 0.004),
            ],
        };
        let id = DAffine3::IDENTITY;
        let r = can();
        let pieces = place_on_round(&quad, &k, &id, &id, &r, 30f64.to_radians()).expect("on it");
        // 120° of arc in pieces of at most 30°; across, 8 mm is one piece.
        assert_eq!(pieces.len(), 4);
        for p in &pieces {
            let radial = r.normal_at(p.centre);
            assert!(p.normal.dot(radial) > 0.9999);
            assert!(((p.centre - r.centre).with_y(0.0).length() - 0.033).abs() < 1e-6);
            for c in &p.corners {
                assert!(((*c - r.centre).with_y(0.0).length() - 0.033).abs() < 1e-6);
            }
        }
        // The pieces step round the can from one end of the line to the other.
        let az: Vec<f64> = pieces
            .iter()
            .map(|p| p.normal.x.atan2(-p.normal.z))
            .collect();
        for w in az.windows(2) {
            assert!(
                (w[1] - w[0] - 30f64.to_radians()).abs() < 1f64.to_radians(),
                "{az:?}"
            );
        }
        // A quad beside the can is not on it.
        let beside = Quad::from_frame([100.0, 100.0], [1.0, 0.0], 80.0, 20.0);
        assert!(place_on_round(&beside, &k, &id, &id, &r, 0.5).is_none());
    }

    #[test]
    fn a_line_cut_by_the_outline_or_the_border_is_cut_at_that_end() {
        let k = levels()[1];
        let id = DAffine3::IDENTITY;
        let r = can();
        let line = |a0: f64, a1: f64| Quad {
            corners: [
                on_can(&k, a0, -0.003),
                on_can(&k, a1, -0.003),
                on_can(&k, a1, 0.003),
                on_can(&k, a0, 0.003),
            ],
        };
        let cut = 60f64.to_radians();
        let cut_ends = |q: &Quad, k: &Intrinsics, z: &DAffine3, r: Option<&RoundSurface>, a| {
            cut_ends(q, k, z, r, a, 0.5)
        };
        // Facing the camera, both ends within 40°: whole.
        let d = |x: f64| x.to_radians();
        assert_eq!(
            cut_ends(&line(d(-40.0), d(40.0)), &k, &id, Some(&r), cut),
            [false, false]
        );
        // Running round to 80° on the right: cut there only.
        assert_eq!(
            cut_ends(&line(d(-20.0), d(80.0)), &k, &id, Some(&r), cut),
            [false, true]
        );
        // Without the round model only the border cuts.
        assert_eq!(
            cut_ends(&line(d(-20.0), d(80.0)), &k, &id, None, cut),
            [false, false]
        );
        let at_left = Quad::from_frame([30.0, 700.0], [1.0, 0.0], 200.0, 30.0);
        assert_eq!(cut_ends(&at_left, &k, &id, None, cut), [true, false]);
        // The margin is in heights of the quad: an end 20 px in from the
        // border is whole at half of a 30 px height, cut at one height.
        let near_left = Quad::from_frame([120.0, 700.0], [1.0, 0.0], 200.0, 30.0);
        assert_eq!(cut_ends(&near_left, &k, &id, None, cut), [false, false]);
        assert_eq!(
            super::cut_ends(&near_left, &k, &id, None, cut, 1.0),
            [true, false]
        );
    }

    #[test]
    fn a_line_round_a_can_unrolls_at_equal_arcs() {
        let k = levels()[1];
        let id = DAffine3::IDENTITY;
        let r = can();
        let d = |x: f64| x.to_radians();
        let quad = Quad {
            corners: [
                on_can(&k, d(-60.0), -0.003),
                on_can(&k, d(60.0), -0.003),
                on_can(&k, d(60.0), 0.003),
                on_can(&k, d(-60.0), 0.003),
            ],
        };
        let m = unroll(&quad, &k, &id, &r).expect("on the side");
        // 120° of a 33 mm radius against 6 mm of height.
        let aspect = m.size_px[0] / m.size_px[1];
        let want = (0.033 * d(120.0) / 0.006) as f32;
        assert!(
            (aspect - want).abs() < 0.02 * want,
            "{aspect} against {want}"
        );
        // Equal steps along the unrolled line are equal arcs of the can,
        // however foreshortened in the image.
        for (s, a) in [
            (0.5, 0.0),
            (0.25, -30.0),
            (0.75, 30.0),
            (0.0, -60.0),
            (1.0, 60.0),
        ] {
            let got = (m.map)(s, 0.5);
            let want = on_can(&k, d(a), 0.0);
            assert!(
                (got.0 - want[0]).abs() < 0.5 && (got.1 - want[1]).abs() < 0.5,
                "s {s}: {got:?} against {want:?}"
            );
        }
        // A line beside the can is not unrolled.
        let beside = Quad::from_frame([100.0, 100.0], [1.0, 0.0], 80.0, 20.0);
        assert!(unroll(&beside, &k, &id, &r).is_none());
    }
}
