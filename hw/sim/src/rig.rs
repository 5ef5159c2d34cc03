//! Rig files: which URDF, where the camera is, which joints are actuated,
//! power-on state, noise and scene. The format is documented in
//! `docs/RIG.md`; [`Rig::default_rig`] is the built-in BERT-like torso.

use std::path::{Path, PathBuf};

use amb_hw::Intrinsics;
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::board::MarkerBoard;
use crate::kinect::DepthNoise;

/// The built-in rig's TOML (its URDF is [`DEFAULT_URDF`]).
pub const DEFAULT_RIG: &str = include_str!("../assets/bert_rig.toml");
/// The built-in BERT-like upper torso: 2-DOF neck with an RGB-D camera, a
/// 7-DOF right arm, an asymmetric hand, a torso and a table.
pub const DEFAULT_URDF: &str = include_str!("../assets/bert.urdf");

/// A simulated robot set-up, as read from a rig TOML file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// Rig name, for reports.
    #[serde(default)]
    pub name: String,
    /// URDF path, relative to the rig file (`"<built-in>"` for the default
    /// robot).
    pub urdf: PathBuf,
    /// Directories searched for `package://NAME/...` mesh paths, relative to
    /// the rig file when relative.
    #[serde(default)]
    pub package_paths: Vec<PathBuf>,
    /// The link whose motion the camera should see: the hand.
    pub hand_link: String,
    /// Camera frame rate, Hz: each grab advances simulated time by one frame.
    #[serde(default = "default_frame_rate")]
    pub frame_rate_hz: f64,
    /// The RGB-D camera.
    pub camera: CameraMount,
    /// The high-resolution colour zoom camera (thesis 7.2: a Canon
    /// PowerShot beside the Kinect), if the robot has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zoom_camera: Option<ZoomMount>,
    /// Actuated joints, in command order.
    pub joints: Vec<RigJoint>,
    /// Noise sources.
    #[serde(default)]
    pub noise: Noise,
    /// Background scene.
    #[serde(default)]
    pub scene: Scene,
}

fn default_frame_rate() -> f64 {
    30.0
}

/// Where the camera is and what it sees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMount {
    /// Link the camera is fixed to, or `"world"` for a camera fixed in the
    /// URDF root frame.
    pub link: String,
    /// Origin of the camera's optical frame (x right, y down, z forward) in
    /// the mount frame, metres.
    pub xyz: [f64; 3],
    /// Orientation of the optical frame in the mount frame as URDF
    /// roll-pitch-yaw, degrees.
    pub rpy_deg: [f64; 3],
    /// Intrinsics of the registered depth and colour images (default: Kinect
    /// v1, 640x480, f = 525 px).
    #[serde(default = "Intrinsics::kinect_v1")]
    pub intrinsics: Intrinsics,
}

/// Where the zoom camera is and what its lens does (`[zoom_camera]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoomMount {
    /// Link the camera is fixed to, or `"world"`.
    pub link: String,
    /// Origin of the optical frame (x right, y down, z forward) in the mount
    /// frame, metres.
    pub xyz: [f64; 3],
    /// Orientation of the optical frame in the mount frame as URDF
    /// roll-pitch-yaw, degrees.
    pub rpy_deg: [f64; 3],
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length at the widest zoom (magnification 1), pixels; the
    /// principal point is the image centre.
    pub focal_px: f32,
    /// Zoom levels as magnifications of `focal_px`, increasing, the first
    /// `1.0` (thesis 7.3.1: four levels z₁…z₄).
    #[serde(default = "default_zoom_levels")]
    pub zoom_levels: Vec<f32>,
    /// Time a photo takes from the grab call to the exposure (shutter lag
    /// and settling), seconds: simulated time advances by this, rounded to
    /// whole frames of `frame_rate_hz` and at least one.
    #[serde(default = "default_capture_delay")]
    pub capture_delay_s: f64,
    /// Standard deviation of the lens's Gaussian blur, pixels (`0` for
    /// none). Optics, not noise: [`Noise::off`] leaves it.
    #[serde(default = "default_blur")]
    pub blur_sigma_px: f32,
}

fn default_zoom_levels() -> Vec<f32> {
    vec![1.0, 1.7, 2.9, 5.0]
}

fn default_capture_delay() -> f64 {
    0.2
}

fn default_blur() -> f32 {
    0.6
}

impl ZoomMount {
    /// Intrinsics at magnification 1: principal point at the image centre.
    pub fn base_intrinsics(&self) -> Intrinsics {
        Intrinsics {
            width: self.width,
            height: self.height,
            fx: self.focal_px,
            fy: self.focal_px,
            cx: 0.5 * (self.width as f32 - 1.0),
            cy: 0.5 * (self.height as f32 - 1.0),
        }
    }

    /// Intrinsics at zoom level `level` ([`Intrinsics::zoomed`]), `None`
    /// for a level out of range.
    pub fn intrinsics(&self, level: usize) -> Option<Intrinsics> {
        self.zoom_levels
            .get(level)
            .map(|&z| self.base_intrinsics().zoomed(z))
    }

    fn validate(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, r: &str| Err((f.to_owned(), r.to_owned()));
        if self.width == 0 || self.height == 0 || self.width > 8192 || self.height > 8192 {
            return bad("width / height", "must be 1 to 8192 pixels");
        }
        if !(self.focal_px.is_finite() && self.focal_px > 0.0) {
            return bad("focal_px", "must be finite and positive");
        }
        let z = &self.zoom_levels;
        if z.first() != Some(&1.0) {
            return bad("zoom_levels", "must start with 1.0");
        }
        if !z.windows(2).all(|w| w[1] > w[0]) || !z.iter().all(|v| v.is_finite()) {
            return bad("zoom_levels", "must be finite and increasing");
        }
        if !(self.capture_delay_s >= 0.0 && self.capture_delay_s <= 60.0) {
            return bad("capture_delay_s", "must be in [0, 60] seconds");
        }
        if !(self.blur_sigma_px >= 0.0 && self.blur_sigma_px <= 5.0) {
            return bad("blur_sigma_px", "must be in [0, 5] pixels");
        }
        if !self.xyz.iter().chain(&self.rpy_deg).all(|v| v.is_finite()) {
            return bad("xyz / rpy_deg", "must be finite");
        }
        Ok(())
    }
}

/// One actuated joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigJoint {
    /// URDF joint name (revolute, continuous or prismatic).
    pub name: String,
    /// Largest speed, degrees per second (or mm/s for prismatic joints).
    #[serde(default = "default_speed")]
    pub max_speed_deg_s: f64,
    /// Where the joint truly is at power-on, degrees (mm for prismatic). The
    /// incremental encoder reads zero there, so this is also the encoder
    /// offset: encoder = true − power_on.
    #[serde(default)]
    pub power_on_deg: f64,
}

fn default_speed() -> f64 {
    10.0
}

/// Noise sources; each can be switched off and all are seeded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// Seed of every random stream of the simulator.
    pub seed: u64,
    /// Depth sensor model (axial noise, quantisation, dropouts).
    pub depth: DepthNoise,
    /// Colour noise per channel, standard deviation in 8-bit levels.
    pub colour_sigma: f32,
    /// Joint play: each commanded position settles within a Gaussian error of
    /// this standard deviation, degrees (mm for prismatic joints).
    pub joint_play_deg: f64,
    /// Zoom camera colour noise per channel, standard deviation in 8-bit
    /// levels.
    pub zoom_colour_sigma: f32,
    /// Sway of an object a person presents to the robot
    /// ([`crate::Sim::present_object`]): amplitude of its slow wander,
    /// metres (and `sway / 0.1 m` radians of turn).
    pub hand_sway_m: f64,
}

impl Default for Noise {
    fn default() -> Self {
        Self {
            seed: 0,
            depth: DepthNoise::default(),
            colour_sigma: 2.0,
            joint_play_deg: 0.009,
            zoom_colour_sigma: 1.5,
            hand_sway_m: 0.002,
        }
    }
}

impl Noise {
    /// No noise at all: exact depth (no quantisation or dropouts other than
    /// range), exact colour, no joint play. For exact-recovery tests.
    pub fn off() -> Self {
        Self {
            seed: 0,
            depth: DepthNoise::exact(),
            colour_sigma: 0.0,
            joint_play_deg: 0.0,
            zoom_colour_sigma: 0.0,
            hand_sway_m: 0.0,
        }
    }
}

/// The background scene, in the URDF root frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// A textured wall facing the robot at this distance along +x, metres;
    /// `None` for no wall.
    pub wall_distance: Option<f64>,
    /// A textured floor at this height (z), metres; `None` for no floor.
    pub floor_height: Option<f64>,
    /// A box moving back and forth behind the workspace (distractor motion
    /// for wave detection).
    pub distractor: bool,
    /// Centre of the distractor's path, metres.
    pub distractor_centre: [f64; 3],
    /// Half-length of the distractor's path along y, metres.
    pub distractor_amplitude: f64,
    /// Period of the distractor's motion, seconds.
    pub distractor_period_s: f64,
    /// Extra static objects.
    pub objects: Vec<SceneObject>,
    /// A fiducial marker board fixed in the URDF root frame, for neck
    /// homing (5.1.2); `None` (the default) for no board.
    pub marker_board: Option<MarkerBoard>,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            wall_distance: Some(1.9),
            floor_height: Some(-0.75),
            distractor: true,
            distractor_centre: [1.35, 0.0, 0.25],
            distractor_amplitude: 0.35,
            distractor_period_s: 4.3,
            objects: Vec::new(),
            marker_board: None,
        }
    }
}

/// A static box in the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    /// Full side lengths, metres.
    pub size: [f64; 3],
    /// Centre in the URDF root frame, metres.
    pub xyz: [f64; 3],
    /// Orientation as roll-pitch-yaw, degrees.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// Linear RGB albedo in `[0, 1]`.
    #[serde(default = "default_colour")]
    pub colour: [f32; 3],
}

fn default_colour() -> [f32; 3] {
    [0.7, 0.7, 0.7]
}

impl Rig {
    /// The built-in BERT-like rig (Chapter 3), needing no files.
    pub fn default_rig() -> Self {
        // The built-in TOML is part of the crate and covered by tests.
        Self::from_toml_str(DEFAULT_RIG, Path::new("<built-in>"))
            .unwrap_or_else(|e| panic!("built-in rig is invalid: {e}"))
    }

    /// Reads a rig file. Relative paths inside it are relative to its folder.
    pub fn from_file(path: &Path) -> Result<(Self, PathBuf), SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Rig {
            file: path.to_owned(),
            field: "(file)".into(),
            reason: format!("cannot read: {e}"),
        })?;
        let rig = Self::from_toml_str(&text, path)?;
        let dir = path.parent().map(Path::to_owned).unwrap_or_default();
        Ok((rig, dir))
    }

    /// Parses rig TOML; `file` only names the source in errors.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, SimError> {
        let rig: Rig = toml::from_str(text).map_err(|e| {
            let field = e
                .span()
                .and_then(|s| text.get(..s.start))
                .map(|before| {
                    let line = before.lines().count().max(1);
                    let key = text
                        .lines()
                        .nth(line - 1)
                        .map(|l| l.split('=').next().unwrap_or(l).trim().to_owned())
                        .unwrap_or_default();
                    format!("line {line}: {key}")
                })
                .unwrap_or_else(|| "(syntax)".into());
            SimError::Rig {
                file: file.to_owned(),
                field,
                reason: e.message().to_owned(),
            }
        })?;
        rig.validate(file)?;
        Ok(rig)
    }

    /// Checks values that TOML types cannot (positivity, finiteness).
    fn validate(&self, file: &Path) -> Result<(), SimError> {
        let bad = |field: String, reason: String| SimError::Rig {
            file: file.to_owned(),
            field,
            reason,
        };
        if !(self.frame_rate_hz.is_finite() && self.frame_rate_hz > 0.0) {
            return Err(bad(
                "frame_rate_hz".into(),
                "must be finite and positive".into(),
            ));
        }
        if self.joints.is_empty() {
            return Err(bad("joints".into(), "no actuated joints".into()));
        }
        for (i, j) in self.joints.iter().enumerate() {
            if !(j.max_speed_deg_s.is_finite() && j.max_speed_deg_s > 0.0) {
                return Err(bad(
                    format!("joints[{i}].max_speed_deg_s"),
                    format!("{} must be finite and positive", j.max_speed_deg_s),
                ));
            }
            if !j.power_on_deg.is_finite() {
                return Err(bad(
                    format!("joints[{i}].power_on_deg"),
                    "must be finite".into(),
                ));
            }
            if self.joints[..i].iter().any(|k| k.name == j.name) {
                return Err(bad(
                    format!("joints[{i}].name"),
                    format!("{:?} listed twice", j.name),
                ));
            }
        }
        self.camera
            .intrinsics
            .validate()
            .map_err(|e| bad("camera.intrinsics".into(), e.to_string()))?;
        if !self
            .camera
            .xyz
            .iter()
            .chain(&self.camera.rpy_deg)
            .all(|v| v.is_finite())
        {
            return Err(bad(
                "camera.xyz / camera.rpy_deg".into(),
                "must be finite".into(),
            ));
        }
        let n = &self.noise;
        if !(n.joint_play_deg >= 0.0
            && n.colour_sigma >= 0.0
            && n.depth.sigma_at_1m >= 0.0
            && n.zoom_colour_sigma >= 0.0
            && n.hand_sway_m >= 0.0)
        {
            return Err(bad(
                "noise".into(),
                "standard deviations must be non-negative".into(),
            ));
        }
        if !(n.depth.disparity_step_px >= 0.0 && n.depth.disparity_step_px.is_finite()) {
            return Err(bad(
                "noise.depth.disparity_step_px".into(),
                "must be 0 (off) or a positive number of pixels".into(),
            ));
        }
        if !(n.depth.focal_baseline > 0.0 && n.depth.focal_baseline.is_finite()) {
            return Err(bad(
                "noise.depth.focal_baseline".into(),
                "must be positive".into(),
            ));
        }
        if !(n.depth.min_range > 0.0 && n.depth.min_range < n.depth.max_range) {
            return Err(bad(
                "noise.depth.min_range / max_range".into(),
                "need 0 < min_range < max_range".into(),
            ));
        }
        if self.scene.distractor && !(self.scene.distractor_period_s > 0.0) {
            return Err(bad(
                "scene.distractor_period_s".into(),
                "must be positive".into(),
            ));
        }
        for (i, o) in self.scene.objects.iter().enumerate() {
            if !o.size.iter().all(|s| s.is_finite() && *s > 0.0) {
                return Err(bad(
                    format!("scene.objects[{i}].size"),
                    "must be positive".into(),
                ));
            }
        }
        if let Some(z) = &self.zoom_camera {
            z.validate()
                .map_err(|(field, reason)| bad(format!("zoom_camera.{field}"), reason))?;
        }
        if let Some(b) = &self.scene.marker_board {
            b.validate()
                .map_err(|(field, reason)| bad(format!("scene.marker_board.{field}"), reason))?;
        }
        Ok(())
    }
}
