//! The explorer's photograph mask on mock devices: text on the held object
//! is kept and text off it dropped, also when the depth camera no longer
//! sees the object (nearer than its least range), because the object's
//! points sensed before are remembered in the hand frame.

mod arm;
mod support;

use amb_hw::{
    Actuators, ColourFrame, DepthCamera, DepthImage, HwError, Intrinsics, JointInfo, JointState,
    JointTarget, RgbdFrame, ZoomCamera,
};
use amb_kinid::KinematicModel;
use amb_textsearch::TextError;
use amb_textsearch::explore::{ExploreConfig, Explorer, SelfModel};
use amb_textsearch::filter::FilterConfig;
use amb_textsearch::ocr::{Ocr, OcrWord};
use amb_textsearch::spell::WordList;
use arm::zoom_intrinsics;
use glam::{DAffine3, DVec3};
use image::{GrayImage, RgbImage};
use support::{Line, page};

const NAMES: [&str; 7] = [
    "neck_pan",
    "neck_tilt",
    "shoulder",
    "elbow",
    "wrist_roll",
    "wrist_pitch",
    "wrist_yaw",
];

/// The held object: a 12 cm square plate facing the camera, 8 cm in
/// front of the hand (hand frame: centre (0, 0, −0.08)).
const PLATE_HALF_M: f64 = 0.06;
const PLATE_IN_HAND: DVec3 = DVec3::new(0.0, 0.0, -0.08);

/// A robot that is where it is told at once, with a depth camera that
/// sees the plate, or nothing when `blind` (the object nearer than the
/// camera's least range).
struct Bench {
    joints: Vec<JointInfo>,
    q: Vec<f64>,
    model: KinematicModel,
    blind: bool,
    t: f64,
}

impl Bench {
    fn new() -> Self {
        // The hand at (0.15, 0.05, 0.6), camera frame.
        let model = arm::model(1.5);
        Self {
            joints: model
                .joints
                .iter()
                .map(|j| JointInfo {
                    name: j.name.clone(),
                    kind: j.kind,
                    limits: j.limits,
                })
                .collect(),
            q: vec![0.0; NAMES.len()],
            model,
            blind: false,
            t: 0.0,
        }
    }
}

impl Actuators for Bench {
    fn joints(&self) -> &[JointInfo] {
        &self.joints
    }
    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError> {
        for t in targets {
            let i = self.joint_index(&t.joint)?;
            self.q[i] = t.position;
        }
        Ok(())
    }
    fn read_positions(&mut self) -> Result<JointState, HwError> {
        Ok(JointState {
            positions: self.q.clone(),
            timestamp: self.t,
        })
    }
    fn is_settled(&mut self) -> Result<bool, HwError> {
        Ok(true)
    }
}

fn depth_intrinsics() -> Intrinsics {
    Intrinsics {
        width: 320,
        height: 240,
        fx: 300.0,
        fy: 300.0,
        cx: 159.5,
        cy: 119.5,
    }
}

impl DepthCamera for Bench {
    fn intrinsics(&self) -> Intrinsics {
        depth_intrinsics()
    }
    fn grab(&mut self) -> Result<RgbdFrame, HwError> {
        self.t += 1.0 / 30.0;
        let k = depth_intrinsics();
        let mut depth = DepthImage::new(k.width, k.height);
        if !self.blind {
            // The plate's plane, camera frame; each pixel's ray cut by it.
            let camera_from_hand = self.model.forward(&self.q).unwrap();
            let centre = camera_from_hand.transform_point3(PLATE_IN_HAND);
            let hand_from_camera = camera_from_hand.inverse();
            let n = camera_from_hand.transform_vector3(DVec3::Z);
            let data = depth.as_mut_slice();
            for v in 0..k.height {
                for u in 0..k.width {
                    let ray = k
                        .unproject(glam::Vec2::new(u as f32, v as f32), 1.0)
                        .as_dvec3();
                    let t = centre.dot(n) / ray.dot(n);
                    let local = hand_from_camera.transform_point3(ray * t) - PLATE_IN_HAND;
                    if t > 0.0 && local.x.abs() <= PLATE_HALF_M && local.y.abs() <= PLATE_HALF_M {
                        data[(v * k.width + u) as usize] = (ray * t).z as f32;
                    }
                }
            }
        }
        Ok(RgbdFrame {
            depth,
            colour: RgbImage::new(k.width, k.height),
            intrinsics: k,
            timestamp: self.t,
            sequence: (self.t * 30.0).round() as u64,
        })
    }
}

/// A zoom camera (one level, at the depth camera) whose photograph has a
/// line printed on the plate and one on the wall behind, far from it.
struct Zoom {
    image: RgbImage,
}

/// Where the plate's centre is in the zoom image at q = 0: (0.15, 0.05,
/// 0.52) in the camera frame.
const ON_PLATE_PX: [f32; 2] = [1023.5 + 2200.0 * 0.15 / 0.52, 767.5 + 2200.0 * 0.05 / 0.52];
const OFF_PLATE_PX: [f32; 2] = [420.0, 380.0];

impl Zoom {
    fn new() -> Self {
        let line = |text, centre| Line {
            text,
            size_px: 44.0,
            centre,
            angle_deg: 0.0,
            ink: [20, 20, 20],
        };
        let (image, _) = page(
            2048,
            1536,
            |_, _| [225, 220, 205],
            &[
                line("printed on the box", ON_PLATE_PX),
                line("a poster on the wall", OFF_PLATE_PX),
            ],
            1.5,
            7,
        );
        Self { image }
    }
}

impl ZoomCamera for Zoom {
    fn zoom_levels(&self) -> &[f32] {
        &[1.0]
    }
    fn set_zoom(&mut self, level: usize) -> Result<(), HwError> {
        if level == 0 {
            Ok(())
        } else {
            Err(HwError::InvalidArgument {
                what: format!("no zoom level {level}"),
            })
        }
    }
    fn zoom(&self) -> usize {
        0
    }
    fn grab(&mut self) -> Result<ColourFrame, HwError> {
        Ok(ColourFrame {
            image: self.image.clone(),
            intrinsics: zoom_intrinsics(),
            timestamp: 0.0,
        })
    }
}

struct NoOcr;

impl Ocr for NoOcr {
    fn read_line(&mut self, _: &GrayImage) -> Result<Vec<OcrWord>, TextError> {
        Ok(Vec::new())
    }
}

/// The centres of the paragraphs found.
fn centres(shot: &amb_textsearch::explore::Shot) -> Vec<[f32; 2]> {
    shot.paragraphs.iter().map(|p| p.quad.centre()).collect()
}

fn near(a: [f32; 2], b: [f32; 2], px: f32) -> bool {
    (a[0] - b[0]).hypot(a[1] - b[1]) < px
}

/// The bench's self-model. No hand model: nothing of the plate is dropped
/// as hand, and no cluster needs to touch it (with `touch_distance_m` 0).
fn self_model(robot: &Bench) -> SelfModel {
    SelfModel {
        model: robot.model.clone(),
        hand_in_hand: Vec::new(),
        depth_from_zoom: DAffine3::IDENTITY,
        wrist: vec![4, 5, 6],
    }
}

#[test]
fn text_on_the_held_object_is_kept_even_where_the_depth_camera_cannot_see_it() {
    let mut robot = Bench::new();
    let mut zoom = Zoom::new();
    let me = self_model(&robot);
    let cfg = ExploreConfig {
        filter: FilterConfig {
            touch_distance_m: 0.0,
            ..FilterConfig::default()
        },
        settle_frames: 0,
        ..ExploreConfig::default()
    };
    let mut ocr = NoOcr;
    let speller = WordList::new(["printed", "box", "poster", "wall"]);

    // Without the mask, both lines are found: the test's images hold them.
    let unmasked = ExploreConfig {
        mask_with_object: false,
        ..cfg.clone()
    };
    let mut ex = Explorer::new(&mut robot, &mut zoom, &me, &mut ocr, &speller, &unmasked).unwrap();
    let all = centres(&ex.photograph(0, false).unwrap());
    assert_eq!(all.len(), 2, "{all:?}");
    drop(ex);

    let mut ex = Explorer::new(&mut robot, &mut zoom, &me, &mut ocr, &speller, &cfg).unwrap();
    // The depth camera sees the plate: only its line is kept.
    let seen = centres(&ex.photograph(0, false).unwrap());
    assert_eq!(seen.len(), 1, "{seen:?}");
    assert!(near(seen[0], ON_PLATE_PX, 60.0), "{seen:?}");
    // The plate's points are remembered in the hand frame, where it is.
    let object = ex.object_in_hand().to_vec();
    assert!(object.len() > 100, "{} points", object.len());
    assert!(
        object
            .iter()
            .all(|p| (p.z as f64 - PLATE_IN_HAND.z).abs() < 0.01
                && p.x.abs() as f64 <= PLATE_HALF_M + 0.01),
        "a remembered point off the plate"
    );
    // Now the depth camera sees nothing; the remembered points still place
    // the plate, so its line is still kept and the wall's still dropped.
    ex.robot.blind = true;
    let blind = centres(&ex.photograph(0, false).unwrap());
    assert_eq!(blind.len(), 1, "{blind:?}");
    assert!(near(blind[0], ON_PLATE_PX, 60.0), "{blind:?}");
    // Forgotten, and still blind: nothing is known to be the object, so
    // nothing is kept.
    ex.forget_object();
    assert!(ex.object_in_hand().is_empty());
    let forgotten = centres(&ex.photograph(0, false).unwrap());
    assert!(forgotten.is_empty(), "{forgotten:?}");
}

#[test]
fn a_cut_angle_or_margin_out_of_range_is_a_config_error() {
    let mut robot = Bench::new();
    let mut zoom = Zoom::new();
    let me = self_model(&robot);
    let mut ocr = NoOcr;
    let speller = WordList::new(["box"]);
    for (cfg, field) in [
        (
            ExploreConfig {
                cut_angle: 2.0,
                ..ExploreConfig::default()
            },
            "ExploreConfig::cut_angle",
        ),
        (
            ExploreConfig {
                cut_margin: -0.5,
                ..ExploreConfig::default()
            },
            "ExploreConfig::cut_margin",
        ),
        (
            ExploreConfig {
                cut_margin: f32::NAN,
                ..ExploreConfig::default()
            },
            "ExploreConfig::cut_margin",
        ),
    ] {
        match Explorer::new(&mut robot, &mut zoom, &me, &mut ocr, &speller, &cfg) {
            Err(TextError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
            Err(e) => panic!("{field}: wrong error {e}"),
            Ok(_) => panic!("{field}: accepted"),
        }
    }
}
