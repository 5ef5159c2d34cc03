//! Centring the hand in the image (thesis 4.2.2, Algorithm 1, eq. 4.6–4.7).
//!
//! With no kinematic model the image Jacobian `J` (pixels per encoder
//! unit) is estimated by moving each joint in turn by a small step and
//! measuring how the hand moves in the image; then
//! `Δθ = k J⁺ (x_c − x)` (eq. 4.7, `J⁺` the Moore–Penrose pseudo-inverse:
//! the smallest joint change that moves the hand to the centre) until
//! `|x_c − x| < ε_hand`.
//!
//! The hand is followed in the colour image (the thesis used LINE-MOD) by
//! a template: the patch the wave detection found, masked to the pixels
//! connected in depth to the hand. The followed point `x` is the hand
//! pixel nearest the patch's middle, so what the servo brings to the
//! target is a point of the hand's surface. Each search is
//! 1. zero-mean normalised cross-correlation ([`crate::zncc`]: `imageproc`
//!    only has the non-zero-mean form, which scores any texture of similar
//!    brightness above 0.9) over a window around where the hand is
//!    expected, at half then full resolution, with a parabola through the
//!    scores for sub-pixel position. Its mask reaches 4 px beyond the
//!    hand, so that it holds the hand's silhouette (a grey gripper's own
//!    pixels are nearly uniform), and only positions where the followed
//!    point and the hand's pixels lie at the hand's depth compete
//!    ([`CentringConfig::max_depth_change_m`]: a textured wall behind the
//!    hand can score higher than the hand); then
//! 2. an affine Lucas–Kanade refinement ([`crate::lk`]) on the hand's own
//!    pixels, which follows the point through the rotation and scaling of
//!    the hand's image that a large step brings (the worst true final
//!    error of the 6 centring trials on BERT: 5.84 → 4.53 px on seed 0,
//!    5.14 → 2.66 px on seed 2); where the unwarped template scores low,
//!    the refinement from there decides.
//!
//! After every step the template is taken again where the hand now is
//! ([`HandTemplate::recapture`]). A probe whose two sides disagree (a wrong
//! match) is made again at half and a quarter of its size; a joint with no
//! consistent probe is left out of that step's Jacobian.

use amb_hw::{Actuators, DepthCamera, JointKind, RgbdFrame};
use amb_icp::{Aligner, IcpConfig, Kernel, Status};
use amb_surfel::{CloudConfig, FusionConfig, OrganisedCloud, OrientedBox, SurfelModel, fuse};
use glam::{Affine3A, Vec2, Vec3};
use image::GrayImage;
use nalgebra::{DMatrix, Matrix2, Vector2};

use crate::KinidError;
use crate::lk::AffineTemplate;
use crate::robot::{command_all, settle};
use crate::zncc::ZnccTemplate;

/// Parameters of [`centre_hand`].
#[derive(Clone, Debug, PartialEq)]
pub struct CentringConfig {
    /// Gain `k` of eq. 4.7. Default 1 (the Jacobian is re-estimated every
    /// step, so a full step is safe).
    pub gain: f64,
    /// `ε_hand`: the hand counts as centred within this many pixels.
    /// Default 2 px.
    pub epsilon_px: f64,
    /// Most servo steps. Default 4.
    pub max_steps: usize,
    /// Largest final distance to the target that still counts as centred
    /// when `ε_hand` was not reached within `max_steps`, pixels. Default 5.
    pub accept_px: f64,
    /// Joint step used to estimate each Jacobian column, rad (revolute).
    /// Default 2°.
    pub probe_rad: f64,
    /// Same for prismatic joints, metres. Default 0.01.
    pub probe_m: f64,
    /// Largest change of any joint in one servo step, rad or m (the step
    /// is scaled down to it). Default 10°.
    pub max_step: f64,
    /// Distance kept from every joint limit, rad or m. Default 3°.
    pub limit_margin: f64,
    /// The joints to move; default `None`: every joint except the last
    /// three (the wrist, which turns the hand's appearance rather than
    /// moving it), or all of them on a robot with fewer than four.
    pub joints: Option<Vec<String>>,
    /// Half-width of the template search window around the predicted
    /// position, pixels. Default 80.
    pub search_px: u32,
    /// Lowest zero-mean normalised cross-correlation of a template match
    /// (and of its affine refinement). Default 0.45: the hand's own
    /// appearance changes as it moves (down to 0.55 after a 90 px step on
    /// the simulated 7-DOF arm); an unrelated texture scores below 0.8
    /// (`zncc`'s unit test), where the non-zero-mean form gave the wall
    /// behind arm7's gripper 0.97.
    pub min_score: f32,
    /// Where the hand should go, pixels; default `None`: the image centre
    /// `x_c`.
    pub target_px: Option<[f64; 2]>,
    /// Speed of every move as a fraction of each joint's maximum. Default
    /// 0.5.
    pub speed_fraction: f64,
    /// A step expected to move the hand farther than this in the image is
    /// made in stages, the hand found again at each stop, pixels; `0`
    /// makes every step in one move. Default 45 (each stop takes the
    /// template again, and each retake adds the last match's error: at 30
    /// the 7-DOF arm's 91 px centrings ended 5 px off, at 45 under 3 px).
    pub follow_px: f64,
    /// A template match is the hand only where the depth under the
    /// template's hand pixels is within this of the hand's depth when the
    /// template was taken, metres; otherwise the next-best match is tried.
    /// Texture alone can deceive: 15 px into a step, the simulated 7-DOF
    /// arm's gripper template matched the textured wall 2 m behind it at
    /// score 0.69, better than the gripper itself. Default 0.1.
    pub max_depth_change_m: f32,
}

impl Default for CentringConfig {
    fn default() -> Self {
        Self {
            gain: 1.0,
            epsilon_px: 2.0,
            max_steps: 4,
            accept_px: 5.0,
            probe_rad: 2f64.to_radians(),
            probe_m: 0.01,
            max_step: 10f64.to_radians(),
            limit_margin: 3f64.to_radians(),
            joints: None,
            search_px: 80,
            min_score: 0.45,
            target_px: None,
            speed_fraction: 0.5,
            follow_px: 45.0,
            max_depth_change_m: 0.1,
        }
    }
}

/// One servo step.
#[derive(Clone, Debug, PartialEq)]
pub struct CentringStep {
    /// The hand's image position before the step, pixels.
    pub position_px: [f64; 2],
    /// Its distance to the target, pixels.
    pub error_px: f64,
    /// The joint change commanded (the robot's joint order), rad or m.
    pub delta: Vec<f64>,
}

/// What [`centre_hand`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct Centring {
    /// The followed point's image position at the start, pixels: the pixel
    /// of the hand (connected in depth to the box's nearest return) nearest
    /// the middle of the wave's box.
    pub start_px: [f64; 2],
    /// The steps made, in order.
    pub steps: Vec<CentringStep>,
    /// The hand's final image position, pixels.
    pub final_px: [f64; 2],
    /// Its final distance to the target, pixels.
    pub final_error_px: f64,
    /// The hand's image box at the final position, `[u0, v0, u1, v1]`
    /// (the wave box moved with the template).
    pub bbox: [u32; 4],
    /// The last image Jacobian, 2 × (moved joints), pixels per encoder
    /// unit, row-major.
    pub jacobian: Vec<f64>,
    /// Names of the moved joints (the Jacobian's columns).
    pub joints: Vec<String>,
}

/// A template match: the centre, pixels, and the linear part of the
/// affine warp (row-major) when the refinement was accepted.
type Found = ([f64; 2], Option<[[f64; 2]; 2]>);

/// Fewest hand pixels for a depth-masked template.
const MIN_MASK_PIXELS: usize = 64;

/// How far the templates' mask reaches beyond the hand's pixels, pixels
/// (see `Parts::capture`).
const MASK_DILATION_PX: u8 = 4;

/// A template of the hand and its tracker in the colour image.
#[derive(Clone, Debug)]
pub struct HandTemplate {
    parts: Parts,
    /// Offset of the followed point from the patch's top-left corner,
    /// pixels.
    half: [f64; 2],
    last: [f64; 2],
    search: u32,
    min_score: f32,
    max_depth_change: f32,
    /// Linear part of the last affine warp of the template.
    linear: [[f64; 2]; 2],
    /// The followed point as a point of the hand's surface, placed by ICP
    /// (see [`HandTemplate::locate`]); `None` where the first frame had no
    /// depth for it.
    solid: Option<Solid>,
}

/// The followed point fixed to a surfel model of what the first frame saw
/// of the hand, and that model's pose, found by ICP at every stop.
#[derive(Clone, Debug)]
struct Solid {
    model: SurfelModel,
    /// The crop box in the model frame (the first frame's camera frame).
    crop: OrientedBox,
    /// The followed point in the model frame, metres.
    point: Vec3,
    camera_from_model: Affine3A,
}

impl Solid {
    /// The hand's patch `bbox` of `frame` as a surfel model (the returns
    /// connected in depth to its nearest, in the box's frustum), with the
    /// point of its surface seen at pixel `at`.
    fn new(frame: &RgbdFrame, bbox: [u32; 4], at: [f64; 2]) -> Option<Self> {
        let k = frame.intrinsics;
        let px = Vec2::new(at[0] as f32, at[1] as f32);
        let z = depth_around(frame, px)?;
        let crop = OrientedBox::from_image_box_connected(&frame.depth, &k, bbox, 0.03).ok()?;
        let cloud = OrganisedCloud::from_frame(frame, &CloudConfig::default(), Some(&crop)).ok()?;
        let mut model = SurfelModel::new();
        fuse(
            &mut model,
            &cloud,
            Affine3A::IDENTITY,
            &FusionConfig::default(),
        )
        .ok()?;
        (model.len() >= MIN_MASK_PIXELS).then(|| Self {
            model,
            crop,
            point: k.unproject(px, z),
            camera_from_model: Affine3A::IDENTITY,
        })
    }

    /// Aligns the model to `frame`, starting from its last pose moved so
    /// that the followed point lies on the ray through `seen` (where the
    /// template found it) at the depth measured there; the followed
    /// point's pixel and the model's pose, if ICP converged with a third of
    /// the model matched (the caller keeps the pose if it takes the pixel).
    fn place(
        &self,
        frame: &RgbdFrame,
        seen: [f64; 2],
        max_depth_change: f32,
    ) -> Option<([f64; 2], Affine3A)> {
        let k = frame.intrinsics;
        let px = Vec2::new(seen[0] as f32, seen[1] as f32);
        let now = self.camera_from_model.transform_point3(self.point);
        let z = depth_around(frame, px)
            .filter(|z| (z - now.z).abs() <= max_depth_change)
            .unwrap_or(now.z);
        let guess = Affine3A::from_translation(k.unproject(px, z) - now) * self.camera_from_model;
        let placed = OrientedBox::new(
            guess * self.crop.camera_from_box(),
            self.crop.half_extents(),
        )
        .ok()?;
        let cloud =
            OrganisedCloud::from_frame(frame, &CloudConfig::default(), Some(&placed)).ok()?;
        let config = IcpConfig {
            kernel: Kernel::Tukey { c: 0.005 },
            ..IcpConfig::default()
        };
        let r = Aligner::new()
            .align(&self.model, &cloud, guess, &config)
            .ok()?;
        let matched = r.inliers as f64 >= 0.3 * self.model.len() as f64;
        if !(matches!(r.status, Status::Converged | Status::MaxIterations) && matched) {
            return None;
        }
        let p = k.project(r.camera_from_model.transform_point3(self.point))?;
        Some(([f64::from(p.x), f64::from(p.y)], r.camera_from_model))
    }
}

/// Median valid depth in the 3×3 pixels around `px`, metres.
fn depth_around(frame: &RgbdFrame, px: Vec2) -> Option<f32> {
    let (u, v) = (px.x.floor() as i64, px.y.floor() as i64);
    median_valid(
        (-1..=1)
            .flat_map(|dv| (-1..=1).map(move |du| (u + du, v + dv)))
            .filter(|&(a, b)| a >= 0 && b >= 0)
            .filter_map(|(a, b)| frame.depth.get(a as u32, b as u32)),
    )
}

/// Median of the valid depths among `depths`, metres; `None` without any.
fn median_valid(depths: impl Iterator<Item = f32>) -> Option<f32> {
    let mut zs: Vec<f32> = depths.filter(|z| amb_hw::is_valid_depth(*z)).collect();
    if zs.is_empty() {
        return None;
    }
    let mid = zs.len() / 2;
    let (_, m, _) = zs.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*m)
}

/// What a template is matched with, taken from one frame.
#[derive(Clone, Debug)]
struct Parts {
    template: GrayImage,
    /// Zero-mean NCC of the masked template at full and half resolution.
    zncc: ZnccTemplate,
    half_zncc: ZnccTemplate,
    /// The template for affine refinement (none if it has too little
    /// texture).
    affine: Option<AffineTemplate>,
    /// The hand's pixels in the patch (every other one of each row and
    /// column, for the depth test) and their median depth, metres; empty
    /// and `None` without a depth mask.
    hand_pixels: Vec<(u32, u32)>,
    depth: Option<f32>,
    /// The followed point's own depth (median of its 3×3 pixels), metres.
    point_depth: Option<f32>,
}

impl Parts {
    /// The patch `bbox` of `frame` (inside the image), masked to the
    /// hand's pixels: those connected in depth to the nearest return of
    /// the box (what is behind it does not move with it; a thin tool's box
    /// is mostly background). `centre` is the followed point in the patch;
    /// `None` chooses the hand pixel nearest the patch's middle (the middle
    /// itself without a mask). Returns the parts and the centre.
    fn capture(
        frame: &RgbdFrame,
        bbox: [u32; 4],
        centre: Option<[f64; 2]>,
    ) -> Result<(Self, [f64; 2]), KinidError> {
        let [u0, v0, u1, v1] = bbox;
        let gray = image::imageops::grayscale(&frame.colour);
        let template = image::imageops::crop_imm(&gray, u0, v0, u1 - u0, v1 - v0).to_image();
        let zs: Vec<f32> = (v0..v1)
            .flat_map(|v| (u0..u1).map(move |u| (u, v)))
            .filter_map(|(u, v)| frame.depth.get(u, v))
            .filter(|z| amb_hw::is_valid_depth(*z))
            .collect();
        let far = amb_surfel::connected_depth_end(zs, 0.03);
        let mask = GrayImage::from_fn(u1 - u0, v1 - v0, |x, y| {
            let z = frame.depth.get(u0 + x, v0 + y).unwrap_or(f32::NAN);
            image::Luma([
                if far.is_some_and(|f| amb_hw::is_valid_depth(z) && z <= f) {
                    255
                } else {
                    0
                },
            ])
        });
        // However few the hand's pixels, the mask stays: without it a thin
        // tool's template is mostly the static background, which it then
        // matches where it was. Only a box with almost no depth goes
        // unmasked.
        let masked = mask.pixels().filter(|p| p.0[0] > 0).count();
        let mask = (masked >= MIN_MASK_PIXELS).then_some(mask);
        let middle = [f64::from(u1 - u0) / 2.0, f64::from(v1 - v0) / 2.0];
        let centre = centre.unwrap_or_else(|| {
            // A point on the hand, so that it is a point of the hand's
            // surface that the servo brings to the target.
            mask.as_ref()
                .and_then(|m| {
                    m.enumerate_pixels()
                        .filter(|(_, _, p)| p.0[0] > 0)
                        .map(|(x, y, _)| [f64::from(x) + 0.5, f64::from(y) + 0.5])
                        .min_by(|a, b| {
                            let d = |p: &[f64; 2]| (p[0] - middle[0]).hypot(p[1] - middle[1]);
                            d(a).total_cmp(&d(b))
                        })
                })
                .unwrap_or(middle)
        });
        // The search's mask reaches MASK_DILATION_PX beyond the hand, so
        // that it holds its silhouette against what is behind it: the
        // hand's own pixels are often nearly uniform (the simulated 7-DOF
        // arm's grey gripper, whose masked zero-mean NCC fell to 0.12 at
        // its true place 15 px on while the textured wall scored 0.68;
        // with the silhouette, 0.77 against 0.40).
        let dilated = mask.as_ref().map(|m| {
            imageproc::morphology::dilate(
                m,
                imageproc::distance_transform::Norm::LInf,
                MASK_DILATION_PX,
            )
        });
        // The affine refinement, which places the followed point, uses the
        // hand's pixels only: a silhouette ring would tie it to the static
        // background.
        let affine = AffineTemplate::new(&template, mask.as_ref(), centre);
        let hand_pixels: Vec<(u32, u32)> = mask
            .as_ref()
            .map(|m| {
                m.enumerate_pixels()
                    .filter(|(x, y, p)| p.0[0] > 0 && x % 2 == 0 && y % 2 == 0)
                    .map(|(x, y, _)| (x, y))
                    .collect()
            })
            .unwrap_or_default();
        let depth = median_depth(frame, [u0, v0], &hand_pixels);
        let point_depth = depth_around(
            frame,
            Vec2::new(
                (f64::from(u0) + centre[0]) as f32,
                (f64::from(v0) + centre[1]) as f32,
            ),
        );
        let untextured = || KinidError::InvalidInput {
            stage: "centring",
            reason: format!("the hand box {bbox:?} has no texture to follow"),
        };
        let zncc = ZnccTemplate::new(&template, dilated.as_ref()).ok_or_else(untextured)?;
        let half_mask = dilated.as_ref().map(half_size);
        let half_zncc =
            ZnccTemplate::new(&half_size(&template), half_mask.as_ref()).ok_or_else(untextured)?;
        Ok((
            Self {
                template,
                zncc,
                half_zncc,
                affine,
                hand_pixels,
                depth,
                point_depth,
            },
            centre,
        ))
    }
}

impl HandTemplate {
    /// The patch `bbox` (`[u0, v0, u1, v1]`, right/bottom exclusive) of
    /// `frame`'s colour image. The point it follows is the hand pixel
    /// nearest the box's middle (see [`Centring::start_px`]). The search
    /// window, the lowest score and the depth test are `config`'s.
    ///
    /// # Errors
    /// [`KinidError::InvalidInput`] for an empty box or one leaving the
    /// image, [`KinidError::InvalidConfig`] for a depth test that is not
    /// positive.
    pub fn new(
        frame: &RgbdFrame,
        bbox: [u32; 4],
        config: &CentringConfig,
    ) -> Result<Self, KinidError> {
        if !(config.max_depth_change_m > 0.0) {
            return Err(KinidError::InvalidConfig {
                field: "CentringConfig::max_depth_change_m",
                value: config.max_depth_change_m.to_string(),
                reason: "must be positive (metres; infinity turns the depth test off)",
            });
        }
        let [u0, v0, u1, v1] = bbox;
        let (w, h) = frame.colour.dimensions();
        if !(u0 < u1 && v0 < v1 && u1 <= w && v1 <= h) {
            return Err(KinidError::InvalidInput {
                stage: "centring",
                reason: format!("hand box {bbox:?} is empty or leaves the {w}x{h} image"),
            });
        }
        let (parts, half) = Parts::capture(frame, bbox, None)?;
        let solid = Solid::new(
            frame,
            bbox,
            [f64::from(u0) + half[0], f64::from(v0) + half[1]],
        );
        Ok(Self {
            parts,
            solid,
            linear: [[1.0, 0.0], [0.0, 1.0]],
            half,
            last: [f64::from(u0) + half[0], f64::from(v0) + half[1]],
            search: config.search_px,
            min_score: config.min_score,
            max_depth_change: config.max_depth_change_m,
        })
    }

    /// Takes the template again from `frame`, a patch of the same size
    /// around where the hand was last found: the point followed stays the
    /// same (to the accuracy of the last match), its appearance becomes the
    /// current one. The centring servo does this after every step, since
    /// the hand's image changes as the arm moves (zero-mean NCC of the
    /// first template fell to 0.6 after a 60 px move on the simulated
    /// 7-DOF arm).
    ///
    /// # Errors
    /// [`KinidError::InvalidInput`] when the patch would leave the image
    /// or has no texture; the template is then unchanged.
    pub fn recapture(&mut self, frame: &RgbdFrame) -> Result<(), KinidError> {
        let (tw, th) = self.parts.template.dimensions();
        let (w, h) = frame.colour.dimensions();
        let u0 = (self.last[0] - f64::from(tw) / 2.0).round();
        let v0 = (self.last[1] - f64::from(th) / 2.0).round();
        if !(u0 >= 0.0
            && v0 >= 0.0
            && u0 + f64::from(tw) <= f64::from(w)
            && v0 + f64::from(th) <= f64::from(h))
        {
            return Err(KinidError::InvalidInput {
                stage: "centring",
                reason: format!("the hand's patch at {:?} leaves the image", self.last),
            });
        }
        let (u0, v0) = (u0 as u32, v0 as u32);
        let half = [self.last[0] - f64::from(u0), self.last[1] - f64::from(v0)];
        (self.parts, _) = Parts::capture(frame, [u0, v0, u0 + tw, v0 + th], Some(half))?;
        self.half = half;
        self.linear = [[1.0, 0.0], [0.0, 1.0]];
        Ok(())
    }

    /// The patch centre where it was last found, pixels.
    pub fn position(&self) -> [f64; 2] {
        self.last
    }

    /// The patch's box at its last position.
    pub fn bbox(&self) -> [u32; 4] {
        let u0 = (self.last[0] - self.half[0]).round().max(0.0) as u32;
        let v0 = (self.last[1] - self.half[1]).round().max(0.0) as u32;
        [
            u0,
            v0,
            u0 + self.parts.template.width(),
            v0 + self.parts.template.height(),
        ]
    }

    /// Finds the patch in `frame` near `predicted` (its expected centre,
    /// pixels) and returns the followed point's position, sub-pixel: where
    /// the template match puts it, or, when ICP of the first frame's
    /// surfels of the hand from there converges within a quarter of the
    /// template of it, where that puts it. Remembers where it was found
    /// (the next search starts from its warp and the model's pose).
    ///
    /// # Errors
    /// [`KinidError::TrackingLost`] when the best match scores below
    /// `min_score`, no match lies at the hand's depth, or the window
    /// leaves the image entirely.
    pub fn locate(
        &mut self,
        frame: &RgbdFrame,
        predicted: [f64; 2],
    ) -> Result<[f64; 2], KinidError> {
        let (found, linear) = self.find(frame, predicted)?;
        if let Some(linear) = linear {
            self.linear = linear;
        }
        // The image match says where the hand is; ICP of the first frame's
        // model of it from there says where the followed point is. A
        // template taken again at every stop follows the point only as
        // well as each match placed it, and the errors add up (7 px over a
        // 96 px centring of the simulated 7-DOF arm); the model's do not.
        let (tw, th) = self.parts.template.dimensions();
        let reach = 0.25 * f64::from(tw.min(th));
        let mut centre = found;
        if let Some(solid) = self.solid.as_mut()
            && let Some((c, pose)) = solid.place(frame, found, self.max_depth_change)
            && (c[0] - found[0]).hypot(c[1] - found[1]) < reach
        {
            centre = c;
            solid.camera_from_model = pose;
        }
        self.last = centre;
        Ok(centre)
    }

    /// As [`HandTemplate::locate`] without remembering the result: the
    /// centre, and the linear part of the affine warp when the refinement
    /// was accepted.
    fn find(&self, frame: &RgbdFrame, predicted: [f64; 2]) -> Result<Found, KinidError> {
        let gray = image::imageops::grayscale(&frame.colour);
        let (w, h) = gray.dimensions();
        let (tw, th) = self.parts.template.dimensions();
        let lost = |reason: String| KinidError::TrackingLost {
            stage: "centring",
            joint: String::new(),
            reason,
        };
        // Window of top-left corners to search, clipped to the image.
        let cx = predicted[0] - self.half[0];
        let cy = predicted[1] - self.half[1];
        let s = f64::from(self.search);
        let x0 = (cx - s).max(0.0) as u32;
        let y0 = (cy - s).max(0.0) as u32;
        let x1 = ((cx + s).max(0.0) as u32 + tw).min(w);
        let y1 = ((cy + s).max(0.0) as u32 + th).min(h);
        if x1 < x0 + tw + 2 || y1 < y0 + th + 2 {
            return Err(lost(format!(
                "search window at {predicted:?} leaves the image"
            )));
        }
        // Coarse to fine: the whole window at half resolution, then the
        // full resolution within −3..+4 px of the coarse best (the cost of
        // normalised cross-correlation grows with window × template area:
        // a quarter of each at half resolution).
        let window = image::imageops::crop_imm(&gray, x0, y0, x1 - x0, y1 - y0).to_image();
        let (coarse, cw) = self
            .parts
            .half_zncc
            .scores(&half_size(&window))
            .ok_or_else(|| lost("search window smaller than the template".into()))?;
        // The best coarse match, refined at full resolution; if the depth
        // under it is not the hand's, the next best away from it (up to 3).
        // Only positions whose followed point (a hand pixel when the
        // template was taken) has a return near the hand's depth compete.
        // A position competes unless the followed point there has a return
        // at another depth than the followed point had (no return at all
        // is no evidence: dark or shiny hands have holes).
        let near = |x: u32, y: u32| -> bool {
            let Some(z) = self.parts.point_depth else {
                return true;
            };
            let u = f64::from(x0 + 2 * x) + self.half[0];
            let v = f64::from(y0 + 2 * y) + self.half[1];
            depth_around(frame, Vec2::new(u as f32, v as f32))
                .is_none_or(|d| (d - z).abs() <= self.max_depth_change)
        };
        let mut tried: Vec<(u32, u32)> = Vec::new();
        let exclude = (tw.min(th) / 2).max(2);
        let (mut found, mut deceived, mut low) = (None, false, f32::NEG_INFINITY);
        for _ in 0..3 {
            let (mut cbx, mut cby, mut cbest) = (0u32, 0u32, f32::NEG_INFINITY);
            for (i, &p) in coarse.iter().enumerate() {
                let (x, y) = (i as u32 % cw, i as u32 / cw);
                if p > cbest
                    && tried
                        .iter()
                        .all(|&(a, b)| 2 * x.abs_diff(a) > exclude || 2 * y.abs_diff(b) > exclude)
                    && near(x, y)
                {
                    (cbest, cbx, cby) = (p, x, y);
                }
            }
            if !(cbest > f32::NEG_INFINITY) {
                break;
            }
            tried.push((cbx, cby));
            let Some(fine) = self.refine_coarse(&window, (cbx, cby)) else {
                continue;
            };
            let (best, corner) = fine;
            let (ux, uy) = (f64::from(x0) + corner[0], f64::from(y0) + corner[1]);
            let centre = [ux + self.half[0], uy + self.half[1]];
            if best >= self.min_score {
                if self.at_hand_depth(frame, centre) {
                    found = Some(centre);
                    break;
                }
                deceived = true;
                continue;
            }
            // A hand whose image turned or scaled since the template was
            // taken can score low unwarped and still be where it is: the
            // affine refinement from there decides.
            if let Some(fit) = self.affine_at(&gray, centre)
                && self.at_hand_depth(frame, fit.centre)
            {
                return Ok((fit.centre, Some(fit.linear)));
            }
            low = low.max(best);
        }
        let Some(found) = found else {
            return Err(lost(if deceived {
                format!(
                    "no template match at the hand's depth (within {:.2} m)",
                    self.max_depth_change
                )
            } else {
                format!("best template score {low:.2} < {:.2}", self.min_score)
            }));
        };
        // Affine refinement: where the template's centre point went, not
        // where the unwarped template fits best.
        Ok(match self.affine_at(&gray, found) {
            Some(fit) => (fit.centre, Some(fit.linear)),
            None => (found, None),
        })
    }

    /// The affine refinement from `start` (the followed point's position,
    /// pixels), if it scores at least `min_score` and moves the point less
    /// than a quarter of the template.
    fn affine_at(&self, gray: &GrayImage, start: [f64; 2]) -> Option<crate::lk::AffineFit> {
        let (tw, th) = self.parts.template.dimensions();
        let reach = 0.25 * f64::from(tw.min(th));
        self.parts
            .affine
            .as_ref()
            .and_then(|a| a.align(gray, self.linear, start, 40))
            .filter(|fit| {
                fit.ncc >= f64::from(self.min_score)
                    && (fit.centre[0] - start[0]).hypot(fit.centre[1] - start[1]) < reach
            })
    }

    /// Whether the median depth under the template's hand pixels, with the
    /// followed point at `centre`, is within the depth test of the hand's
    /// (always, without a depth mask or without any return there).
    fn at_hand_depth(&self, frame: &RgbdFrame, centre: [f64; 2]) -> bool {
        let Some(z) = self.parts.depth else {
            return true;
        };
        let (u, v) = (centre[0] - self.half[0], centre[1] - self.half[1]);
        u >= 0.0
            && v >= 0.0
            && median_depth(
                frame,
                [u.round() as u32, v.round() as u32],
                &self.parts.hand_pixels,
            )
            .is_none_or(|d| (d - z).abs() <= self.max_depth_change)
    }
}

impl HandTemplate {
    /// The full-resolution match within ±3 px of the coarse match `coarse`
    /// (top-left corner at half resolution in `window`): its score and
    /// sub-pixel top-left corner in `window`; `None` when the refinement
    /// window does not fit.
    fn refine_coarse(&self, window: &GrayImage, (cbx, cby): (u32, u32)) -> Option<(f32, [f64; 2])> {
        let (tw, th) = self.parts.template.dimensions();
        let (ww, wh) = window.dimensions();
        let fx0 = (2 * cbx).saturating_sub(3);
        let fy0 = (2 * cby).saturating_sub(3);
        let fx1 = (2 * cbx + 4 + tw).min(ww);
        let fy1 = (2 * cby + 4 + th).min(wh);
        if fx1 < fx0 + tw || fy1 < fy0 + th {
            return None;
        }
        let fine = image::imageops::crop_imm(window, fx0, fy0, fx1 - fx0, fy1 - fy0).to_image();
        let (scores, sw) = self.parts.zncc.scores(&fine)?;
        let sh = scores.len() as u32 / sw;
        let (mut best, mut bx, mut by) = (f32::NEG_INFINITY, 0, 0);
        for (i, &p) in scores.iter().enumerate() {
            if p > best {
                (best, bx, by) = (p, i as u32 % sw, i as u32 / sw);
            }
        }
        let at = |x: u32, y: u32| f64::from(scores[(y * sw + x) as usize]);
        let parabola = |m: f64, c: f64, p: f64| {
            let d = m - 2.0 * c + p;
            if d < 0.0 {
                (0.5 * (m - p) / d).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        };
        let dx = if bx > 0 && bx + 1 < sw {
            parabola(at(bx - 1, by), at(bx, by), at(bx + 1, by))
        } else {
            0.0
        };
        let dy = if by > 0 && by + 1 < sh {
            parabola(at(bx, by - 1), at(bx, by), at(bx, by + 1))
        } else {
            0.0
        };
        Some((best, [f64::from(fx0 + bx) + dx, f64::from(fy0 + by) + dy]))
    }
}

/// Median valid depth of `frame` at the `pixels` of a patch whose top-left
/// corner is `corner`, metres; `None` without any.
fn median_depth(frame: &RgbdFrame, corner: [u32; 2], pixels: &[(u32, u32)]) -> Option<f32> {
    median_valid(
        pixels
            .iter()
            .filter_map(|&(x, y)| frame.depth.get(corner[0] + x, corner[1] + y)),
    )
}

/// `image` at half resolution (2×2 box average).
fn half_size(image: &GrayImage) -> GrayImage {
    let (w, h) = (image.width() / 2, image.height() / 2);
    GrayImage::from_fn(w.max(1), h.max(1), |x, y| {
        let p = |dx: u32, dy: u32| {
            u16::from(
                image
                    .get_pixel(
                        (2 * x + dx).min(image.width() - 1),
                        (2 * y + dy).min(image.height() - 1),
                    )
                    .0[0],
            )
        };
        image::Luma([((p(0, 0) + p(1, 0) + p(0, 1) + p(1, 1) + 2) / 4) as u8])
    })
}

/// The joints [`CentringConfig::joints`] selects, as indices.
fn servo_joints<R: Actuators + ?Sized>(
    robot: &R,
    config: &CentringConfig,
) -> Result<Vec<usize>, KinidError> {
    let joints = robot.joints();
    match &config.joints {
        Some(names) => names
            .iter()
            .map(|n| {
                joints
                    .iter()
                    .position(|j| &j.name == n)
                    .ok_or_else(|| KinidError::UnknownJoint {
                        stage: "centring",
                        joint: n.clone(),
                    })
            })
            .collect(),
        None if joints.len() < 4 => Ok((0..joints.len()).collect()),
        None => Ok((0..joints.len() - 3).collect()),
    }
}

/// Centres the hand (Algorithm 1): `bbox` is the hand's image box (from
/// [`find_hand`](crate::wave::find_hand)) in the robot's current pose. The
/// robot is left at the centred pose, settled.
///
/// # Errors
/// [`KinidError::CentringFailed`] if the hand is farther than `accept_px`
/// from the target after `max_steps` (or the Jacobian is singular);
/// [`KinidError::TrackingLost`] if the template is lost; device errors.
pub fn centre_hand<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    bbox: [u32; 4],
    config: &CentringConfig,
) -> Result<Centring, KinidError> {
    let moved = servo_joints(robot, config)?;
    let infos = robot.joints().to_vec();
    let frame = settle(robot, 600, "centring")?;
    let k = frame.intrinsics;
    let target = config
        .target_px
        .unwrap_or([f64::from(k.cx), f64::from(k.cy)]);
    let mut template = HandTemplate::new(&frame, bbox, config)?;
    let mut x = template.locate(&frame, template.position())?;
    let start_px = x;
    let mut steps = Vec::new();
    let mut jac = DMatrix::<f64>::zeros(2, moved.len());
    let err = |x: [f64; 2]| ((target[0] - x[0]).powi(2) + (target[1] - x[1]).powi(2)).sqrt();
    for _ in 0..config.max_steps {
        if err(x) < config.epsilon_px {
            break;
        }
        let q = robot.read_positions()?.positions;
        // BuildJacobian: each joint in turn, a probe step to each side and
        // back. The two sides must agree (a central difference whose
        // one-sided halves differ by more than 3 px or a quarter of the
        // motion measured a wrong match: on the 7-DOF arm a probe found the
        // gripper 70 px off, next to the arm's upright link); a joint with
        // no consistent measurement is left out of this step (a zero
        // column, not a stale one).
        for (c, &j) in moved.iter().enumerate() {
            let info = &infos[j];
            let probe = match info.kind {
                JointKind::Revolute => config.probe_rad,
                JointKind::Prismatic => config.probe_m,
            };
            // A probe that moves the hand too far for the template to
            // follow (a shoulder joint's 2° moved the 7-DOF arm's gripper
            // 80 px and changed its look) is made again at half, then a
            // quarter, of its size.
            let mut column = None;
            for scale in [1.0, 0.5, 0.25] {
                let probe = probe * scale;
                let mut seen: Vec<(f64, [f64; 2])> = Vec::with_capacity(2);
                for signed in [probe, -probe] {
                    let t = q[j] + signed;
                    if !(t <= info.limits.upper - config.limit_margin
                        && t >= info.limits.lower + config.limit_margin)
                    {
                        continue;
                    }
                    let mut p = q.clone();
                    p[j] = t;
                    command_all(robot, &p, config.speed_fraction)?;
                    let f = settle(robot, 600, "centring")?;
                    // A probe that loses the hand (it turned away or was
                    // hidden) gives nothing.
                    if let Ok((xj, _)) = template.find(&f, x) {
                        seen.push((signed, xj));
                    }
                    command_all(robot, &q, config.speed_fraction)?;
                    let f = settle(robot, 600, "centring")?;
                    x = template.locate(&f, x)?;
                }
                column = match seen.as_slice() {
                    [(s1, a), (s2, b)] => {
                        let (da, db) = ([a[0] - x[0], a[1] - x[1]], [b[0] - x[0], b[1] - x[1]]);
                        let spread = (da[0] - db[0]).hypot(da[1] - db[1]);
                        let mismatch = (da[0] + db[0]).hypot(da[1] + db[1]);
                        (mismatch <= (0.25 * spread).max(3.0))
                            .then(|| [(da[0] - db[0]) / (s1 - s2), (da[1] - db[1]) / (s1 - s2)])
                    }
                    [(s1, a)] => Some([(a[0] - x[0]) / s1, (a[1] - x[1]) / s1]),
                    _ => None,
                };
                if column.is_some() {
                    break;
                }
            }
            let [cu, cv] = column.unwrap_or([0.0, 0.0]);
            jac[(0, c)] = cu;
            jac[(1, c)] = cv;
        }
        // Δθ = k J⁺ (x_c − x), J⁺ = Jᵀ (J Jᵀ)⁻¹ (slightly damped).
        let e = Vector2::new(target[0] - x[0], target[1] - x[1]);
        let jjt: Matrix2<f64> = (&jac * jac.transpose())
            .fixed_view::<2, 2>(0, 0)
            .into_owned();
        let damp = 1e-6 * jjt.trace().max(1e-12);
        let Some(inv) = (jjt + Matrix2::identity() * damp).try_inverse() else {
            return Err(KinidError::CentringFailed {
                steps: steps.len(),
                error_px: err(x),
            });
        };
        let mut dq = jac.transpose() * (inv * e) * config.gain;
        let largest = dq.amax();
        if largest > config.max_step {
            dq *= config.max_step / largest;
        }
        let mut p = q.clone();
        let mut delta = vec![0.0; q.len()];
        for (c, &j) in moved.iter().enumerate() {
            let lim = infos[j].limits;
            let (lo, hi) = crate::robot::inner_range(&infos[j], config.limit_margin)?;
            let t = (q[j] + dq[c]).clamp(lo, hi);
            // A joint already inside the margin is not pushed further out.
            p[j] = if lim.contains(t) { t } else { q[j] };
            delta[j] = p[j] - q[j];
        }
        steps.push(CentringStep {
            position_px: x,
            error_px: err(x),
            delta,
        });
        // The step, halved up to twice if it moved the hand away from the
        // target (the image motion is linear in the joints only nearby; a
        // far start can overshoot or lose the template).
        let before = err(x);
        // A long step is made in stages of at most `follow_px` of expected
        // image motion; at each stop the hand is found and its template
        // taken again, so the point is followed through small changes of
        // appearance rather than one large one (after a 120 px step in one
        // go the followed point had slipped 4 px on the simulated BERT).
        let expected = e.norm() * config.gain;
        let stages = if config.follow_px > 0.0 {
            (expected / config.follow_px).ceil().clamp(1.0, 16.0) as usize
        } else {
            1
        };
        let (mut followed, mut at) = (x, 0.0);
        // Moves `fraction` of the way from q to p and settles; the frame,
        // and where the hand should be in it from where it was last found.
        let move_to = |robot: &mut R, fraction: f64, followed: [f64; 2], at: f64| {
            let target: Vec<f64> = q
                .iter()
                .zip(&p)
                .map(|(a, b)| a + fraction * (b - a))
                .collect();
            command_all(robot, &target, config.speed_fraction)?;
            let f = settle(robot, 600, "centring")?;
            let predicted = [
                followed[0] + e[0] * config.gain * (fraction - at),
                followed[1] + e[1] * config.gain * (fraction - at),
            ];
            Ok::<_, KinidError>((f, predicted))
        };
        for i in 1..stages {
            let fraction = i as f64 / stages as f64;
            let (f, predicted) = move_to(robot, fraction, followed, at)?;
            match template.locate(&f, predicted) {
                Ok(new) => {
                    (followed, at) = (new, fraction);
                    let _kept_old = template.recapture(&f).is_err();
                }
                // Lost on the way: the last stage finds it again or halves.
                Err(_) => break,
            }
        }
        let mut fraction = 1.0;
        loop {
            let (f, predicted) = move_to(robot, fraction, followed, at)?;
            // A rejected move must not leave its match behind.
            let before_move = template.clone();
            let found = template
                .locate(&f, predicted)
                .or_else(|_| template.locate(&f, followed));
            match found {
                Ok(new) if err(new) < before || fraction < 0.3 => {
                    x = new;
                    // The hand's current appearance from here on; where the
                    // patch would leave the image the old one serves.
                    let _kept_old = template.recapture(&f).is_err();
                    break;
                }
                Err(e) if fraction < 0.3 => return Err(e),
                _ => {
                    template = before_move;
                    fraction *= 0.5;
                }
            }
        }
    }
    let final_error_px = err(x);
    if final_error_px > config.accept_px.max(config.epsilon_px) {
        return Err(KinidError::CentringFailed {
            steps: steps.len(),
            error_px: final_error_px,
        });
    }
    Ok(Centring {
        start_px,
        steps,
        final_px: x,
        final_error_px,
        bbox: template.bbox(),
        jacobian: (0..2)
            .flat_map(|r| (0..moved.len()).map(move |c| (r, c)))
            .map(|(r, c)| jac[(r, c)])
            .collect(),
        joints: moved.iter().map(|&j| infos[j].name.clone()).collect(),
    })
}
