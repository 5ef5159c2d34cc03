//! Building a surfel model of the robot's hand by turning the wrist in
//! front of the camera (thesis 4.2.3, 4.3.2): track by ICP from the last
//! pose, fuse every φ_model of rotation. Shared by the `hand_model` and
//! `icp_bench --built` examples.
//!
//! The only ground truth read here is the hand's pose and mesh bounds at
//! the start, to place the crop box: the stand-in for the hand finding and
//! centring of issue 4 ("place it from the rig's known start pose for
//! now"). Everything after the first frame comes from the camera.

use std::time::Instant;

use amb_hw::{Actuators, DepthCamera, JointTarget};
use amb_icp::{Aligner, IcpConfig, IcpResult, Status};
use amb_sim::Sim;
use amb_sim::stage::affine_f32;
use amb_surfel::{
    CloudConfig, FusionConfig, MergeConfig, MergeTrigger, OrganisedCloud, OrientedBox, SurfelModel,
    fuse,
};
use glam::{Affine3A, Vec3};

/// Parameters of [`scan_hand`].
#[derive(Clone, Debug)]
pub struct ScanConfig {
    /// The joint that turns the hand (a wrist roll).
    pub joint: String,
    /// First and last joint positions of the turn, radians (encoder).
    pub from: f64,
    /// Last joint position, radians.
    pub to: f64,
    /// Rotation between processed frames, radians (default 1°). The joint
    /// turns at its rig speed; every k-th frame is processed, with k the
    /// smallest whole number of frames that turn the joint this far (the
    /// thesis tracked at 15 Hz for the same reason).
    pub step: f64,
    /// Margin added around the hand mesh's bounding box for the crop box,
    /// metres.
    pub crop_margin: f32,
    /// Cloud parameters for tracking.
    pub cloud: CloudConfig,
    /// Cloud parameters for fusion: by default erosion radius 1 instead of
    /// 2. ICP is more accurate without the pixels next to depth
    /// discontinuities, but the model needs them: on `hand_model`, erosion
    /// 2 leaves the finger sides thin (RMS 3.1 mm against the visible
    /// mesh), erosion 1 does not (1.7 mm).
    pub fusion_cloud: CloudConfig,
    /// ICP parameters.
    pub icp: IcpConfig,
    /// Fusion rules.
    pub fusion: FusionConfig,
    /// Merge schedule (φ_model).
    pub merge: MergeConfig,
}

impl Default for ScanConfig {
    fn default() -> Self {
        Self {
            joint: "r_wrist_roll".into(),
            from: (-90f64).to_radians(),
            to: 90f64.to_radians(),
            step: 1f64.to_radians(),
            crop_margin: 0.01,
            cloud: CloudConfig::default(),
            fusion_cloud: CloudConfig {
                erosion_radius: 1,
                ..CloudConfig::default()
            },
            icp: IcpConfig::default(),
            fusion: FusionConfig::default(),
            merge: MergeConfig::default(),
        }
    }
}

/// What [`scan_hand`] produced.
#[derive(Clone, Debug)]
pub struct HandScan {
    /// The model, in the model frame (= the camera frame of the first scan
    /// frame).
    pub model: SurfelModel,
    /// The crop box in the model frame.
    pub crop_in_model: OrientedBox,
    /// Estimated `camera_from_model` of each scan frame (the first is the
    /// identity).
    pub poses: Vec<Affine3A>,
    /// True `camera_from_hand` of each scan frame (for scoring only).
    pub true_camera_from_hand: Vec<Affine3A>,
    /// Frames whose ICP did not converge (the pose was still used).
    pub unconverged: usize,
    /// Merges into the model (including the initial frame).
    pub merges: usize,
    /// Frames grabbed per processed frame.
    pub frames_per_step: usize,
    /// Compute time of each processed frame: cloud + ICP + fusion (when
    /// merging), milliseconds.
    pub frame_ms: Vec<f64>,
    /// Time of each fusion alone, milliseconds.
    pub fusion_ms: Vec<f64>,
    /// ICP results of each tracked frame.
    pub icp: Vec<IcpResult>,
}

/// Turns `config.joint` from `config.from` to `config.to`, tracking the hand
/// and fusing it into a surfel model (see the module docs). The sim is left
/// at the end of the turn.
///
/// # Errors
/// Device errors, an unknown joint, a turn outside the joint's limits, or
/// a first frame with no hand points.
pub fn scan_hand(
    sim: &mut Sim,
    config: &ScanConfig,
) -> Result<HandScan, Box<dyn std::error::Error>> {
    let index = sim.joint_index(&config.joint)?;
    let limits = sim.joints()[index].limits;
    if !(limits.contains(config.from) && limits.contains(config.to)) {
        return Err(format!(
            "turn {:.1}°..{:.1}° of {} leaves its limits {:.1}°..{:.1}°",
            config.from.to_degrees(),
            config.to.to_degrees(),
            config.joint,
            limits.lower.to_degrees(),
            limits.upper.to_degrees()
        )
        .into());
    }
    // Go to the start of the turn and wait until the arm has settled.
    sim.command(&[JointTarget::new(
        &config.joint,
        config.from,
        limits.max_speed,
    )])?;
    for _ in 0..600 {
        sim.grab()?;
        if sim.is_settled()? {
            break;
        }
    }
    // The crop box from the rig's known start pose (see the module docs).
    let truth = sim.ground_truth();
    let (lo, hi) = truth
        .hand_mesh()
        .bounds()
        .ok_or("the rig's hand link has no visual geometry")?;
    let camera_from_hand = affine_f32(&truth.camera_from_hand());
    let crop_in_model = OrientedBox::new(
        camera_from_hand * Affine3A::from_translation(0.5 * (lo + hi)),
        0.5 * (hi - lo) + Vec3::splat(config.crop_margin),
    )?;

    let frame = sim.grab()?;
    let t0 = Instant::now();
    let mut fusion_cloud =
        OrganisedCloud::from_frame(&frame, &config.fusion_cloud, Some(&crop_in_model))?;
    // The first cloud fused into an empty model (every point becomes a
    // surfel, with the weight of the chosen rules).
    let mut model = SurfelModel::new();
    fuse(
        &mut model,
        &fusion_cloud,
        Affine3A::IDENTITY,
        &config.fusion,
    )?;
    let mut cloud = OrganisedCloud::from_frame(&frame, &config.cloud, Some(&crop_in_model))?;
    let mut frame_ms = vec![t0.elapsed().as_secs_f64() * 1e3];
    let mut true_camera_from_hand = vec![affine_f32(&sim.ground_truth().camera_from_hand())];
    let mut poses = vec![Affine3A::IDENTITY];
    let mut trigger = MergeTrigger::new(config.merge, Affine3A::IDENTITY)?;
    let mut aligner = Aligner::new();
    let (mut unconverged, mut merges) = (0, 1);
    let mut fusion_ms = Vec::new();
    let mut icp = Vec::new();

    let rate = sim.rig().frame_rate_hz;
    let per_frame = limits.max_speed / rate;
    let frames_per_step = (config.step / per_frame).ceil().max(1.0) as usize;
    sim.command(&[JointTarget::new(&config.joint, config.to, limits.max_speed)])?;
    // At most twice the nominal frame count, in case the joint stops early.
    let nominal = ((config.to - config.from).abs() / per_frame).ceil() as usize;
    for _ in 0..(2 * nominal + 30) / frames_per_step {
        let settled = sim.is_settled()?;
        for _ in 1..frames_per_step {
            sim.grab()?;
        }
        let frame = sim.grab()?;
        true_camera_from_hand.push(affine_f32(&sim.ground_truth().camera_from_hand()));
        let t0 = Instant::now();
        // Constant-velocity prediction from the last two poses.
        let last = poses[poses.len() - 1];
        let guess = match poses.len() {
            1 => last,
            n => last * poses[n - 2].inverse() * last,
        };
        let crop = OrientedBox::new(
            guess * crop_in_model.camera_from_box(),
            crop_in_model.half_extents(),
        )?;
        cloud.update(&frame, &config.cloud, Some(&crop))?;
        let result = aligner.align(&model, &cloud, guess, &config.icp)?;
        let pose = match result.status {
            Status::Converged | Status::MaxIterations => result.camera_from_model,
            _ => guess,
        };
        if result.status != Status::Converged {
            unconverged += 1;
        }
        if trigger.should_merge(pose)? {
            let tf = Instant::now();
            let crop = OrientedBox::new(
                pose * crop_in_model.camera_from_box(),
                crop_in_model.half_extents(),
            )?;
            fusion_cloud.update(&frame, &config.fusion_cloud, Some(&crop))?;
            fuse(&mut model, &fusion_cloud, pose, &config.fusion)?;
            fusion_ms.push(tf.elapsed().as_secs_f64() * 1e3);
            merges += 1;
        }
        frame_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        poses.push(pose);
        icp.push(result);
        if settled {
            break;
        }
    }
    Ok(HandScan {
        model,
        crop_in_model,
        poses,
        true_camera_from_hand,
        unconverged,
        merges,
        frames_per_step,
        frame_ms,
        fusion_ms,
        icp,
    })
}
