//! Finding the hand by waving it (thesis 4.2.1, eq. 4.1–4.5).
//!
//! A *detection episode* holds the hand still, plays a sine wave
//! `γ(t) = A sin(2πft)` (eq. 4.1) through one joint (the wrist in the
//! thesis), records a short tail, and computes the block-matching optical
//! flow ([`crate::flow`]) between frames. Every block's x and y flow series
//! is compared with delayed copies of the joint's motion by normalised cross
//! correlation (eq. 4.5); a block matches when both correlations exceed
//! `λ_hand`, and the hand is the largest connected set of matching blocks,
//! with its bounding box.
//!
//! Two departures from the thesis, both measured on the simulator and both
//! switchable: the flow spans [`WaveConfig::flow_gap`] = 8 frames rather
//! than one (under a 10°/s joint the wave moves the hand about 0.5 px a
//! frame, which the thesis rule barely sees: 5 blocks and IoU 0.06 with
//! one-frame flow on the simulated BERT, 64 blocks and IoU 0.81 with eight),
//! and regions bridge one-block gaps ([`WaveConfig::bridge_blocks`]: the
//! thin fingers of the arm7 tool; IoU 0.43 without, 0.88 with).
//!
//! [`find_hand`] runs episodes on a robot; [`detect_wave`] is the pure
//! detection step on recorded flows, shown here on a synthetic recording: a
//! 3x2-block "hand" whose flow follows the input with a delay of 5 frames,
//! in a field of static blocks.
//!
//! ```
//! use amb_kinid::{BlockFlow, WaveConfig, detect_wave};
//!
//! let config = WaveConfig::default(); // f = 0.5 Hz at 30 Hz: 60 frames a period
//! let frames = 200;
//! let omega = |t: i64| if (0..180).contains(&t) { (std::f64::consts::TAU * t as f64 / 60.0).cos() } else { 0.0 };
//! let input: Vec<f64> = (0..frames).map(omega).collect();
//! let flows: Vec<BlockFlow> = (0..frames)
//!     .map(|t| {
//!         let mut flow = vec![[0.0f32; 2]; 10 * 8];
//!         for by in 3..5 {
//!             for bx in 2..5 {
//!                 let v = omega(t - 5) as f32;
//!                 flow[by * 10 + bx] = [0.8 * v, 0.3 * v]; // the image moves along a slant
//!             }
//!         }
//!         BlockFlow { blocks_x: 10, blocks_y: 8, block: 8, valid: vec![true; 80], flow }
//!     })
//!     .collect();
//! let hand = detect_wave(&flows, &input, &config)?;
//! assert_eq!(hand.blocks.len(), 6);
//! assert_eq!(hand.bbox, [16, 24, 40, 40]); // pixels: u0, v0, u1, v1 (exclusive)
//! assert!(hand.best_correlation > 0.95);
//! # Ok::<(), amb_kinid::KinidError>(())
//! ```

use std::f64::consts::TAU;

use amb_hw::{Actuators, DepthCamera, HwError, JointInfo, JointKind, JointTarget};
use image::{GrayImage, Luma};
use imageproc::distance_transform::Norm;
use imageproc::morphology::dilate;
use imageproc::region_labelling::{Connectivity, connected_components};

use crate::KinidError;
use crate::flow::{BlockFlow, FlowConfig, block_flow, luma};

/// Which flow of a block is compared with the input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum MatchRule {
    /// The thesis rule (4.2.1): the x and the y flow series must each
    /// correlate with the input above `λ_hand`; a block's score is
    /// `min(ρx, ρy)`.
    BothAxes,
    /// The flow projected on the block's principal direction of motion (the
    /// major eigenvector of the 2x2 covariance of its flow series) must
    /// correlate above `λ_hand`. It keeps blocks whose image motion runs
    /// nearly along one image axis, where the other component is only noise
    /// and the thesis rule fails.
    PrincipalAxis,
}

/// Which neighbours join matching blocks into one region.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum BlockConnectivity {
    /// North, south, east and west.
    Four,
    /// The four and the diagonals: thin fingers crossing the grid on a slant
    /// stay one region.
    Eight,
}

/// Parameters of wave detection (thesis 4.2.1).
///
/// ```
/// let c = amb_kinid::WaveConfig::default();
/// assert_eq!(c.amplitude, 3f64.to_radians());
/// assert_eq!((c.frequency, c.cycles), (0.5, 3));
/// assert_eq!(c.lambda_hand, 0.52);
/// assert_eq!(c.flow.block, 8);
/// assert_eq!((c.min_blocks, c.max_episodes), (3, 3));
/// assert_eq!(c.rule, amb_kinid::wave::MatchRule::BothAxes);
/// assert_eq!((c.flow_gap, c.bridge_blocks), (8, 1));
/// assert!(c.joint.is_none()); // the robot's last joint: the wrist
/// ```
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WaveConfig {
    /// The joint to wave; `None` waves the robot's last actuated joint (the
    /// wrist, thesis 4.2.1: joints are known in order from shoulder to hand).
    pub joint: Option<String>,
    /// Wave amplitude `A` (eq. 4.1), radians. Small, so that the fingers stay
    /// near the same blocks (thesis 4.2.1). 3° at 0.5 Hz peaks at
    /// `2πAf` = 9.4°/s, under a 10°/s joint; [`find_hand`] shrinks it where
    /// the joint is slower or its range narrower.
    pub amplitude: f64,
    /// Wave frequency `f` (eq. 4.1), hertz. 0.5 Hz is twice the simulated
    /// distractor's and keeps a 3-cycle episode at 6 s.
    pub frequency: f64,
    /// Number of wave periods per episode.
    pub cycles: u32,
    /// Hold before the wave, seconds: the hand is still while the camera
    /// records (thesis: "briefly holding its hand still").
    pub hold_s: f64,
    /// Tail after the wave, seconds, so that all the motion is recorded.
    pub tail_s: f64,
    /// Match threshold `λ_hand` on the correlation coefficient (eq. 4.5);
    /// thesis value 0.52.
    pub lambda_hand: f64,
    /// Block-matching flow (thesis: 8x8 blocks).
    pub flow: FlowConfig,
    /// Smallest region of matching blocks accepted as the hand.
    pub min_blocks: usize,
    /// Episodes tried before giving up with [`KinidError::HandNotFound`].
    pub max_episodes: usize,
    /// Margin kept from each joint limit, radians: the wave stays inside
    /// `[lower + margin, upper − margin]`.
    pub limit_margin: f64,
    /// Camera frame rate, hertz, for [`detect_wave`]: the lag search spans
    /// one wave period, `frame_rate_hz / frequency` frames. [`find_hand`]
    /// measures the rate from frame timestamps instead.
    pub frame_rate_hz: f64,
    /// Frames between the two images of each flow, `g`: the flow at frame
    /// `t` is from frame `t` to frame `t + g` and the input is
    /// `θ(t + g) − θ(t)`. The thesis uses consecutive frames (`g = 1`); a
    /// wrist wave under a 10°/s speed limit moves the hand only about 0.5 px
    /// a frame, about the matching noise, and a gap of `g` multiplies that
    /// displacement by `g` at the same noise. It smooths the velocity over
    /// `g` frames, which attenuates the wave by `sinc(g f / frame rate)`:
    /// 3% at `g = 8`, 0.5 Hz, 30 Hz. On the simulated BERT the thesis rule
    /// finds 3 hand blocks at `g = 1`, 24 at `g = 4`, 63 at `g = 8`.
    pub flow_gap: usize,
    /// Flow is computed on every `flow_stride`-th frame only (each still
    /// spanning `flow_gap` frames), so the flow series runs at the frame
    /// rate divided by the stride. Default 2: 15 Hz is 30 samples per
    /// 0.5 Hz period, and half the flow computations (≈ 12 ms each).
    pub flow_stride: usize,
    /// Which flow component(s) must match.
    pub rule: MatchRule,
    /// Neighbourhood of the connected regions.
    pub connectivity: BlockConnectivity,
    /// Bridging of gaps between matching blocks: the grid of matching blocks
    /// is dilated by this many blocks (L∞) before labelling, so that under
    /// 8-connectivity blocks with up to `2 · bridge_blocks` non-matching
    /// blocks between them join one region (which still holds only the
    /// matching blocks). 0 is strict adjacency. The thesis notes that thin fingers pass in and
    /// out of blocks, so a hand's matching blocks are patchy: on the
    /// simulated arm7 the thin tool fingers' blocks are separated from the
    /// flange's by single non-matching rows.
    pub bridge_blocks: u8,
    /// Longest wait for the joint to settle, seconds.
    pub settle_timeout_s: f64,
}

impl Default for WaveConfig {
    fn default() -> Self {
        Self {
            joint: None,
            amplitude: 3f64.to_radians(),
            frequency: 0.5,
            cycles: 3,
            hold_s: 0.5,
            tail_s: 0.5,
            lambda_hand: 0.52,
            flow: FlowConfig::default(),
            min_blocks: 3,
            max_episodes: 3,
            limit_margin: 1f64.to_radians(),
            frame_rate_hz: 30.0,
            flow_gap: 8,
            flow_stride: 2,
            rule: MatchRule::BothAxes,
            connectivity: BlockConnectivity::Eight,
            bridge_blocks: 1,
            settle_timeout_s: 10.0,
        }
    }
}

fn bad(field: &'static str, value: impl ToString, reason: &'static str) -> KinidError {
    KinidError::InvalidConfig {
        field,
        value: value.to_string(),
        reason,
    }
}

impl WaveConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), KinidError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let non_negative = |x: f64| x.is_finite() && x >= 0.0;
        if !positive(self.amplitude) {
            return Err(bad(
                "WaveConfig::amplitude",
                self.amplitude,
                "must be finite and positive",
            ));
        }
        if !positive(self.frequency) {
            return Err(bad(
                "WaveConfig::frequency",
                self.frequency,
                "must be finite and positive",
            ));
        }
        if self.cycles == 0 {
            return Err(bad("WaveConfig::cycles", self.cycles, "must be at least 1"));
        }
        if !non_negative(self.hold_s) {
            return Err(bad(
                "WaveConfig::hold_s",
                self.hold_s,
                "must be finite and non-negative",
            ));
        }
        if !non_negative(self.tail_s) {
            return Err(bad(
                "WaveConfig::tail_s",
                self.tail_s,
                "must be finite and non-negative",
            ));
        }
        if !(self.lambda_hand > -1.0 && self.lambda_hand < 1.0) {
            return Err(bad(
                "WaveConfig::lambda_hand",
                self.lambda_hand,
                "must be in (-1, 1)",
            ));
        }
        if self.min_blocks == 0 {
            return Err(bad(
                "WaveConfig::min_blocks",
                self.min_blocks,
                "must be at least 1",
            ));
        }
        if self.max_episodes == 0 {
            return Err(bad(
                "WaveConfig::max_episodes",
                self.max_episodes,
                "must be at least 1",
            ));
        }
        if !non_negative(self.limit_margin) {
            return Err(bad(
                "WaveConfig::limit_margin",
                self.limit_margin,
                "must be finite and non-negative",
            ));
        }
        if !positive(self.frame_rate_hz) {
            return Err(bad(
                "WaveConfig::frame_rate_hz",
                self.frame_rate_hz,
                "must be finite and positive",
            ));
        }
        if !positive(self.settle_timeout_s) {
            return Err(bad(
                "WaveConfig::settle_timeout_s",
                self.settle_timeout_s,
                "must be finite and positive",
            ));
        }
        if self.flow_gap == 0 || self.flow_gap as f64 > 0.25 * self.frame_rate_hz / self.frequency {
            return Err(bad(
                "WaveConfig::flow_gap",
                self.flow_gap,
                "must be in 1..=a quarter of a wave period, in frames",
            ));
        }
        if self.frame_rate_hz / self.frequency < 4.0 {
            return Err(bad(
                "WaveConfig::frequency",
                self.frequency,
                "a period must span at least 4 frames",
            ));
        }
        self.flow.validate()
    }

    /// Lags searched by [`detect_wave`]: `0..=max_lag_frames()`, one period.
    pub fn max_lag_frames(&self) -> usize {
        (self.frame_rate_hz / self.frequency).round() as usize
    }
}

/// The hand found by a wave.
#[derive(Clone, Debug, PartialEq)]
pub struct WaveDetection {
    /// Pixel bounding box of the hand's blocks, `[u0, v0, u1, v1]` with
    /// `u1`, `v1` exclusive.
    pub bbox: [u32; 4],
    /// The hand's blocks `(bx, by)`, row-major.
    pub blocks: Vec<(u32, u32)>,
    /// Highest block score over the image (`min(ρx, ρy)` under
    /// [`MatchRule::BothAxes`]).
    pub best_correlation: f64,
    /// Mean score of the hand's blocks.
    pub hand_correlation: f64,
    /// Score of every block, row-major: the largest correlation (eq. 4.5)
    /// over the lag search, `min(ρx, ρy)` under [`MatchRule::BothAxes`],
    /// `ρ` of the principal-direction flow under
    /// [`MatchRule::PrincipalAxis`].
    pub correlation: Vec<f32>,
    /// Blocks per row of the flow grid.
    pub blocks_x: u32,
    /// Block rows of the flow grid.
    pub blocks_y: u32,
    /// Block side, pixels.
    pub block: u32,
    /// Detection episodes run, the successful one included (1 from
    /// [`detect_wave`]).
    pub episodes: usize,
}

/// Per-lag unit vectors of the delayed, centred input: `u_d[t] ∝ x[t − d] −
/// mean`, with `x[t] = 0` before the recording (the joint was still).
/// A lag whose delayed input has no variance gets an all-zero vector.
fn delayed_inputs(input: &[f64], max_lag: usize) -> Vec<Vec<f32>> {
    let n = input.len();
    (0..=max_lag)
        .map(|d| {
            let delayed: Vec<f64> = (0..n)
                .map(|t| if t >= d { input[t - d] } else { 0.0 })
                .collect();
            unit_centred(&delayed)
        })
        .collect()
}

/// `x − mean(x)` scaled to unit length, or zeros where `x` is constant.
fn unit_centred(x: &[f64]) -> Vec<f32> {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let norm = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>().sqrt();
    if !(norm > 1e-12 * (1.0 + mean.abs()) * x.len() as f64) {
        return vec![0.0; x.len()];
    }
    x.iter().map(|v| ((v - mean) / norm) as f32).collect()
}

/// Largest correlation coefficient (eq. 4.5) of `y` with any of the unit
/// delayed inputs. Signs need no care: a delay of half a period turns an
/// inverted response into a matching one, and the lags span a full period.
fn best_over_lags(y: &[f64], delayed: &[Vec<f32>]) -> f64 {
    let y = unit_centred(y);
    if y.iter().all(|&v| v == 0.0) {
        return 0.0;
    }
    delayed
        .iter()
        .map(|u| u.iter().zip(&y).map(|(a, b)| a * b).sum::<f32>() as f64)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Detects the waving hand in recorded flows (thesis 4.2.1, eq. 4.5).
///
/// # Arguments
/// - `flows`: the flow from frame `t` to frame `t + g`, for each `t`, all
///   on one block grid (`g` = 1 in the thesis, [`WaveConfig::flow_gap`] in
///   [`find_hand`]).
/// - `input`: the joint's motion over the same frame pairs, any unit (the
///   correlation is scale-free): [`find_hand`] passes the encoder change
///   `θ(t+g) − θ(t)`, the measured angular velocity ω of eq. 4.3 integrated
///   over the gap. The measured rather than the commanded motion, because
///   it is what the camera sees: it includes servo lag, speed clipping and
///   play, and it is exactly aligned with the frames it was read with.
///
/// For every block the x and y flow series are correlated with the input
/// delayed by `0..=`[`WaveConfig::max_lag_frames`] frames (zero before the
/// recording), keeping the best lag of each; blocks whose score exceeds
/// `λ_hand` match, and the hand is the largest connected region of matching
/// blocks (imageproc's connected-component labelling on the block grid).
///
/// # Errors
/// [`KinidError::InvalidInput`] when the flows are empty, on different
/// grids, not as many as the input samples, not longer than one period, or
/// the input does not move; [`KinidError::HandNotFound`] (`episodes: 1`, the
/// joint from the config) when no region reaches
/// [`WaveConfig::min_blocks`].
///
/// # Performance
/// `2 · blocks · (lags + 1) · frames` multiply-adds: about 0.1 G for a
/// 640x480 episode of 200 frames with 61 lags.
pub fn detect_wave(
    flows: &[BlockFlow],
    input: &[f64],
    config: &WaveConfig,
) -> Result<WaveDetection, KinidError> {
    config.validate()?;
    let invalid = |reason: String| KinidError::InvalidInput {
        stage: "wave detection",
        reason,
    };
    let Some(first) = flows.first() else {
        return Err(invalid("no flow frames".into()));
    };
    if input.len() != flows.len() {
        return Err(invalid(format!(
            "{} flow frames but {} input samples",
            flows.len(),
            input.len()
        )));
    }
    let (bw, bh, block) = (first.blocks_x, first.blocks_y, first.block);
    let n_blocks = bw as usize * bh as usize;
    if let Some(t) = flows.iter().position(|f| {
        (f.blocks_x, f.blocks_y, f.block) != (bw, bh, block) || f.flow.len() != n_blocks
    }) {
        return Err(invalid(format!(
            "flow frame {t} is not on the grid of frame 0"
        )));
    }
    if let Some(t) = input.iter().position(|v| !v.is_finite()) {
        return Err(invalid(format!("input sample {t} is not finite")));
    }
    let max_lag = config.max_lag_frames();
    let frames = flows.len();
    if frames <= max_lag + 1 {
        return Err(invalid(format!(
            "{frames} frames do not exceed one wave period ({max_lag} frames)"
        )));
    }
    if unit_centred(input).iter().all(|&v| v == 0.0) {
        return Err(invalid("the input signal does not move".into()));
    }

    let delayed = delayed_inputs(input, max_lag);
    let mut correlation = vec![0f32; n_blocks];
    let (mut sx, mut sy) = (vec![0f64; frames], vec![0f64; frames]);
    for (i, score) in correlation.iter_mut().enumerate() {
        for (t, f) in flows.iter().enumerate() {
            sx[t] = f.flow[i][0] as f64;
            sy[t] = f.flow[i][1] as f64;
        }
        *score = match config.rule {
            MatchRule::BothAxes => {
                best_over_lags(&sx, &delayed).min(best_over_lags(&sy, &delayed)) as f32
            }
            MatchRule::PrincipalAxis => {
                best_over_lags(&principal_projection(&sx, &sy), &delayed) as f32
            }
        };
    }

    let best_correlation = correlation
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, f32::max) as f64;
    let blocks = largest_region(&correlation, bw, bh, config);
    if blocks.len() < config.min_blocks {
        return Err(KinidError::HandNotFound {
            joint: config
                .joint
                .clone()
                .unwrap_or_else(|| "(last joint)".into()),
            episodes: 1,
            best_correlation,
        });
    }
    let (mut u0, mut v0, mut u1, mut v1) = (u32::MAX, u32::MAX, 0, 0);
    for &(bx, by) in &blocks {
        u0 = u0.min(bx * block);
        v0 = v0.min(by * block);
        u1 = u1.max((bx + 1) * block);
        v1 = v1.max((by + 1) * block);
    }
    let hand_correlation = blocks
        .iter()
        .map(|&(bx, by)| correlation[(by * bw + bx) as usize] as f64)
        .sum::<f64>()
        / blocks.len() as f64;
    Ok(WaveDetection {
        bbox: [u0, v0, u1, v1],
        blocks,
        best_correlation,
        hand_correlation,
        correlation,
        blocks_x: bw,
        blocks_y: bh,
        block,
        episodes: 1,
    })
}

/// The flow series projected on its principal direction: the major
/// eigenvector of the 2x2 covariance of `(x, y)`.
fn principal_projection(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (a, b) = (a - mx, b - my);
        cxx += a * a;
        cxy += a * b;
        cyy += b * b;
    }
    // Major-axis angle of the covariance ellipse.
    let angle = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let (s, c) = angle.sin_cos();
    x.iter().zip(y).map(|(a, b)| c * a + s * b).collect()
}

/// The largest connected region of blocks scoring above `λ_hand`, row-major;
/// ties go to the region with the higher total score. Regions are labelled
/// on the matching grid dilated by [`WaveConfig::bridge_blocks`] and
/// contain only matching blocks; their size is their number of matching
/// blocks.
fn largest_region(correlation: &[f32], bw: u32, bh: u32, config: &WaveConfig) -> Vec<(u32, u32)> {
    let lambda = config.lambda_hand as f32;
    let matching = |x: u32, y: u32| correlation[(y * bw + x) as usize] > lambda;
    let grid = GrayImage::from_fn(bw, bh, |x, y| Luma([if matching(x, y) { 255 } else { 0 }]));
    let grid = if config.bridge_blocks > 0 {
        dilate(&grid, Norm::LInf, config.bridge_blocks)
    } else {
        grid
    };
    let connectivity = match config.connectivity {
        BlockConnectivity::Four => Connectivity::Four,
        BlockConnectivity::Eight => Connectivity::Eight,
    };
    let labels = connected_components(&grid, connectivity, Luma([0u8]));
    let regions = labels.pixels().map(|p| p[0]).max().unwrap_or(0) as usize;
    let mut size = vec![(0usize, 0f32); regions + 1];
    for (x, y, label) in labels.enumerate_pixels() {
        let l = label[0] as usize;
        if l > 0 && matching(x, y) {
            size[l].0 += 1;
            size[l].1 += correlation[(y * bw + x) as usize];
        }
    }
    let Some(best) = (1..=regions).max_by(|&a, &b| {
        size[a]
            .0
            .cmp(&size[b].0)
            .then(size[a].1.total_cmp(&size[b].1))
    }) else {
        return Vec::new();
    };
    labels
        .enumerate_pixels()
        .filter(|&(x, y, l)| l[0] as usize == best && matching(x, y))
        .map(|(x, y, _)| (x, y))
        .collect()
}

/// The wave an episode will play: centre and amplitude inside the limits.
#[derive(Clone, Copy, Debug, PartialEq)]
struct WavePlan {
    /// Wave centre, encoder radians.
    centre: f64,
    /// Amplitude actually used, radians.
    amplitude: f64,
}

/// Fits the wave about `theta0` into the joint's range less the margin and
/// under its speed limit: the amplitude shrinks to the half-range if the
/// range is narrower than `2A`, and to 95% of `max_speed / (2πf)` if the
/// joint cannot follow the sine (eq. 4.3: the peak speed is `2πAf`); the
/// centre moves from `theta0` just far enough for `centre ± A` to fit.
fn plan_wave(joint: &JointInfo, theta0: f64, config: &WaveConfig) -> Result<WavePlan, KinidError> {
    let l = joint.limits;
    let violation = |position: f64| KinidError::LimitViolation {
        joint: joint.name.clone(),
        position,
        lower: l.lower,
        upper: l.upper,
    };
    if !l.contains(theta0) {
        return Err(violation(theta0));
    }
    let (lo, hi) = (l.lower + config.limit_margin, l.upper - config.limit_margin);
    if !(hi > lo) {
        return Err(violation(theta0));
    }
    let speed_cap = 0.95 * l.max_speed / (TAU * config.frequency);
    let amplitude = config.amplitude.min(0.5 * (hi - lo)).min(speed_cap);
    if !(amplitude > 0.0) {
        return Err(bad(
            "WaveConfig::amplitude",
            amplitude,
            "no wave fits the joint's range and speed",
        ));
    }
    // (Not `clamp`: at a half-range amplitude rounding can order the bounds
    // the wrong way.)
    let centre = theta0.max(lo + amplitude).min(hi - amplitude);
    Ok(WavePlan { centre, amplitude })
}

/// A position target for the wave joint, refused with
/// [`KinidError::LimitViolation`] if it is outside the joint's limits.
fn checked_target(joint: &JointInfo, position: f64) -> Result<JointTarget, KinidError> {
    let l = joint.limits;
    if !l.contains(position) {
        return Err(KinidError::LimitViolation {
            joint: joint.name.clone(),
            position,
            lower: l.lower,
            upper: l.upper,
        });
    }
    Ok(JointTarget::new(joint.name.clone(), position, l.max_speed))
}

/// Commands `position` and grabs frames until the robot settles.
fn move_and_settle<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    joint: &JointInfo,
    position: f64,
    config: &WaveConfig,
) -> Result<(), KinidError> {
    robot.command(&[checked_target(joint, position)?])?;
    let frames = (config.settle_timeout_s * config.frame_rate_hz).ceil() as usize;
    for _ in 0..frames {
        if robot.is_settled()? {
            return Ok(());
        }
        robot.skip()?;
    }
    if robot.is_settled()? {
        return Ok(());
    }
    Err(KinidError::NotSettled {
        stage: "wave",
        frames,
    })
}

/// What one episode recorded.
struct Recording {
    flows: Vec<BlockFlow>,
    input: Vec<f64>,
    frame_rate_hz: f64,
}

/// One detection episode: hold, wave, tail, flow. Leaves the joint where
/// the wave's centre is; the caller brings it back.
fn record_episode<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    index: usize,
    joint: &JointInfo,
    plan: WavePlan,
    config: &WaveConfig,
) -> Result<Recording, KinidError> {
    let mut flows = Vec::new();
    let mut input = Vec::new();
    let gap = config.flow_gap;
    let stride = config.flow_stride.max(1);
    // Frame k is the newer end of a flow when k is a multiple of the stride
    // (and k ≥ gap), and the older end of one when k + gap is; the frames
    // that are neither are let go by without being looked at.
    let older_end = |k: usize| (k + gap).is_multiple_of(stride);
    // Older ends still to be used (frame index, grey, encoder), oldest first.
    let mut past: std::collections::VecDeque<(usize, GrayImage, f64)> =
        std::collections::VecDeque::with_capacity(gap / stride + 2);
    let frame = robot.grab()?;
    if older_end(0) {
        past.push_back((
            0,
            luma(&frame.colour),
            robot.read_positions()?.positions[index],
        ));
    }
    let mut count = 0usize;
    // Advances one frame; the timestamp of the frame if it was grabbed.
    let mut record = |robot: &mut R,
                      flows: &mut Vec<BlockFlow>,
                      input: &mut Vec<f64>|
     -> Result<Option<(usize, f64)>, KinidError> {
        count += 1;
        let k = count;
        let newer_end = k >= gap && k.is_multiple_of(stride);
        if !newer_end && !older_end(k) {
            robot.skip()?;
            return Ok(None);
        }
        let frame = robot.grab()?;
        let next = luma(&frame.colour);
        let now = robot.read_positions()?.positions[index];
        while past.front().is_some_and(|(i, ..)| i + gap < k) {
            past.pop_front();
        }
        if newer_end
            && past.front().is_some_and(|(i, ..)| i + gap == k)
            && let Some((_, old, theta)) = past.pop_front()
        {
            flows.push(block_flow(&old, &next, &config.flow)?);
            input.push(now - theta);
        }
        if older_end(k) {
            past.push_back((k, next, now));
        }
        Ok(Some((k, frame.timestamp)))
    };

    // Hold still; the hold frames also measure the frame rate.
    let t_start = frame.timestamp;
    let hold = ((config.hold_s * config.frame_rate_hz).round() as usize).max(2 * stride);
    let (mut k_last, mut t_last) = (0, t_start);
    for _ in 0..hold {
        if let Some((k, t)) = record(robot, &mut flows, &mut input)? {
            (k_last, t_last) = (k, t);
        }
    }
    let measured = k_last as f64 / (t_last - t_start);
    let rate = if measured.is_finite() && measured > 0.0 {
        measured
    } else {
        config.frame_rate_hz
    };

    // The wave, eq. 4.1, one position target per frame.
    let wave_frames = (config.cycles as f64 * rate / config.frequency).round() as usize;
    for k in 1..=wave_frames {
        let t = k as f64 / rate;
        let gamma = plan.amplitude * (TAU * config.frequency * t).sin();
        robot.command(&[checked_target(joint, plan.centre + gamma)?])?;
        record(robot, &mut flows, &mut input)?;
    }

    // The tail: back to the centre, keep recording.
    robot.command(&[checked_target(joint, plan.centre)?])?;
    let tail = (config.tail_s * rate).round() as usize;
    for _ in 0..tail {
        record(robot, &mut flows, &mut input)?;
    }
    Ok(Recording {
        flows,
        input,
        frame_rate_hz: rate / stride as f64,
    })
}

/// Finds the robot's hand in the camera image by waving a joint (thesis
/// 4.2.1).
///
/// Each detection episode reads the joint's position `θ0`, fits the wave
/// inside the joint's limits less [`WaveConfig::limit_margin`] (shrinking
/// `A` to the range or the speed limit, or moving the centre off `θ0` just
/// enough), holds still for `hold_s`, plays `centre + A sin(2πft)` for
/// `cycles` periods by commanding a position target every frame at the
/// joint's `max_speed`, records a `tail_s` tail, then returns the joint to
/// `θ0` and waits until it settles. The flow between colour frames
/// [`WaveConfig::flow_gap`] apart (computed as the frames arrive, keeping
/// only the last `gap`) and the encoder change over the same frames go to
/// [`detect_wave`], with the frame rate measured from the hold frames'
/// timestamps in place of [`WaveConfig::frame_rate_hz`].
///
/// Every target is checked against the joint's limits before it is sent;
/// none can leave them by construction.
///
/// # Returns
/// The first episode's detection with at least
/// [`WaveConfig::min_blocks`] blocks, with [`WaveDetection::episodes`] set.
///
/// # Errors
/// [`KinidError::HandNotFound`] after [`WaveConfig::max_episodes`]
/// episodes without a hand, with the best block score seen;
/// [`KinidError::UnknownJoint`] for a joint name the robot does not have;
/// [`KinidError::InvalidInput`] for a robot without joints or a prismatic
/// wave joint; [`KinidError::LimitViolation`] when `θ0` is outside the
/// limits or the range is narrower than twice the margin;
/// [`KinidError::NotSettled`]; [`KinidError::Hw`] from the robot or camera
/// (after an attempt to bring the joint back to `θ0`).
pub fn find_hand<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    config: &WaveConfig,
) -> Result<WaveDetection, KinidError> {
    config.validate()?;
    let index = match &config.joint {
        Some(name) => robot.joint_index(name).map_err(|e| match e {
            HwError::UnknownJoint { name } => KinidError::UnknownJoint {
                stage: "wave",
                joint: name,
            },
            other => KinidError::Hw(other),
        })?,
        None => robot
            .joints()
            .len()
            .checked_sub(1)
            .ok_or_else(|| KinidError::InvalidInput {
                stage: "wave",
                reason: "the robot has no actuated joints".into(),
            })?,
    };
    let joint = robot.joints()[index].clone();
    if joint.kind != JointKind::Revolute {
        return Err(KinidError::InvalidInput {
            stage: "wave",
            reason: format!(
                "joint {:?} is not revolute; the wave needs a rotation",
                joint.name
            ),
        });
    }
    let mut best_correlation = f64::NEG_INFINITY;
    for episode in 1..=config.max_episodes {
        let theta0 = robot.read_positions()?.positions[index];
        let plan = plan_wave(&joint, theta0, config)?;
        if plan.centre != theta0 {
            move_and_settle(robot, &joint, plan.centre, config)?;
        }
        let recording = record_episode(robot, index, &joint, plan, config);
        // Back to θ0 whatever happened; a recording error wins.
        let back = move_and_settle(robot, &joint, theta0, config);
        let recording = recording?;
        back?;
        // The series runs at the strided rate; the gap in its samples.
        let detect_config = WaveConfig {
            frame_rate_hz: recording.frame_rate_hz,
            flow_gap: config.flow_gap.div_ceil(config.flow_stride.max(1)),
            flow_stride: 1,
            joint: Some(joint.name.clone()),
            ..config.clone()
        };
        match detect_wave(&recording.flows, &recording.input, &detect_config) {
            Ok(mut hand) => {
                hand.episodes = episode;
                return Ok(hand);
            }
            Err(KinidError::HandNotFound {
                best_correlation: c,
                ..
            }) => best_correlation = best_correlation.max(c),
            Err(e) => return Err(e),
        }
    }
    Err(KinidError::HandNotFound {
        joint: joint.name,
        episodes: config.max_episodes,
        best_correlation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A standard normal sample (Box–Muller).
    fn gauss(rng: &mut Xoshiro256PlusPlus) -> f32 {
        let (u, v): (f32, f32) = (rng.random(), rng.random());
        (-2.0 * (1.0 - u).ln()).sqrt() * (TAU as f32 * v).cos()
    }

    /// The input of a default episode: hold 15 frames, 3 periods of 60
    /// frames of `cos` (the velocity of eq. 4.3), tail 15 frames.
    fn velocity(t: i64) -> f64 {
        if (15..195).contains(&t) {
            (TAU * (t - 15) as f64 / 60.0).cos()
        } else {
            0.0
        }
    }

    /// A 12x10-block recording of 210 frames: `region` follows the input
    /// delayed by `lag` frames along `direction` (px per frame), blocks
    /// `distractor` move with a 0.23 Hz sine (the simulated distractor's
    /// frequency) throughout, and every block has flow noise of `sigma` px.
    fn recording(
        region: &[(u32, u32)],
        lag: i64,
        direction: [f32; 2],
        distractor: &[(u32, u32)],
        sigma: f32,
        seed: u64,
    ) -> (Vec<BlockFlow>, Vec<f64>) {
        let (bw, bh) = (12u32, 10u32);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let frames = 210;
        let flows = (0..frames)
            .map(|t| {
                let mut flow: Vec<[f32; 2]> = (0..bw * bh)
                    .map(|_| [sigma * gauss(&mut rng), sigma * gauss(&mut rng)])
                    .collect();
                let v = velocity(t - lag) as f32;
                for &(bx, by) in region {
                    let f = &mut flow[(by * bw + bx) as usize];
                    f[0] += direction[0] * v;
                    f[1] += direction[1] * v;
                }
                let d = (TAU * 0.23 * t as f64 / 30.0).cos() as f32 * 2.0;
                for &(bx, by) in distractor {
                    let f = &mut flow[(by * bw + bx) as usize];
                    f[0] += 0.7 * d;
                    f[1] += -0.7 * d;
                }
                BlockFlow {
                    blocks_x: bw,
                    blocks_y: bh,
                    block: 8,
                    flow,
                    valid: vec![true; (bw * bh) as usize],
                }
            })
            .collect();
        let input = (0..frames).map(velocity).collect();
        (flows, input)
    }

    fn rect(x: std::ops::Range<u32>, y: std::ops::Range<u32>) -> Vec<(u32, u32)> {
        y.flat_map(|by| x.clone().map(move |bx| (bx, by))).collect()
    }

    #[test]
    fn finds_exactly_the_waving_region_among_noise_and_a_distractor() {
        let hand = rect(3..6, 2..6);
        let distractor = rect(8..11, 5..9);
        // Delays of a quarter and three quarters of a period, and an
        // inverted response (a delay of half a period matches it).
        for (lag, direction) in [(7, [0.5f32, 0.4]), (45, [-0.3, 0.6]), (0, [-0.4, -0.4])] {
            let (flows, input) = recording(&hand, lag, direction, &distractor, 0.15, lag as u64);
            let found = detect_wave(&flows, &input, &WaveConfig::default()).unwrap();
            assert_eq!(found.blocks, hand, "lag {lag}");
            assert_eq!(found.bbox, [24, 16, 48, 48]);
            assert!(
                found.hand_correlation > 0.6,
                "lag {lag}: {}",
                found.hand_correlation
            );
            for &(bx, by) in &distractor {
                let c = found.correlation[(by * 12 + bx) as usize];
                assert!(c < 0.52, "distractor block ({bx}, {by}) scores {c}");
            }
        }
    }

    #[test]
    fn no_matching_blocks_is_hand_not_found() {
        // Only noise and the distractor move.
        let (flows, input) = recording(&[], 0, [0.0, 0.0], &rect(2..8, 2..8), 0.3, 3);
        match detect_wave(&flows, &input, &WaveConfig::default()) {
            Err(KinidError::HandNotFound {
                episodes,
                best_correlation,
                ..
            }) => {
                assert_eq!(episodes, 1);
                assert!(best_correlation < 0.52, "{best_correlation}");
            }
            other => panic!("expected HandNotFound, got {other:?}"),
        }
        // A region of two blocks is below min_blocks.
        let (flows, input) = recording(&rect(4..6, 4..5), 3, [0.5, 0.5], &[], 0.1, 4);
        assert!(matches!(
            detect_wave(&flows, &input, &WaveConfig::default()),
            Err(KinidError::HandNotFound { .. })
        ));
    }

    #[test]
    fn motion_along_one_axis_needs_the_principal_axis_rule() {
        // The hand's image motion is purely horizontal: its y flow is noise.
        let hand = rect(3..6, 2..6);
        let (flows, input) = recording(&hand, 10, [0.6, 0.0], &[], 0.15, 5);
        assert!(matches!(
            detect_wave(&flows, &input, &WaveConfig::default()),
            Err(KinidError::HandNotFound { .. })
        ));
        let principal = WaveConfig {
            rule: MatchRule::PrincipalAxis,
            ..WaveConfig::default()
        };
        let found = detect_wave(&flows, &input, &principal).unwrap();
        assert_eq!(found.blocks, hand);
        // And the principal rule still finds a slanted wave.
        let (flows, input) = recording(&hand, 10, [0.4, -0.4], &rect(8..11, 5..9), 0.15, 6);
        assert_eq!(
            detect_wave(&flows, &input, &principal).unwrap().blocks,
            hand
        );
    }

    #[test]
    fn connectivity_and_bridging_decide_which_blocks_join() {
        // Two 2x2 squares touching at a corner, a 3x1 bar one empty row
        // below the second, and a far 3x1 bar.
        let mut region = rect(1..3, 1..3);
        region.extend(rect(3..5, 3..5));
        region.extend(rect(3..6, 6..7));
        region.extend(rect(9..12, 9..10));
        let (flows, input) = recording(&region, 4, [0.5, 0.5], &[], 0.1, 7);
        let strict = |connectivity| WaveConfig {
            connectivity,
            bridge_blocks: 0,
            ..WaveConfig::default()
        };
        let eight = detect_wave(&flows, &input, &strict(BlockConnectivity::Eight)).unwrap();
        assert_eq!(eight.blocks.len(), 8);
        assert_eq!(eight.bbox, [8, 8, 40, 40]);
        let four = detect_wave(&flows, &input, &strict(BlockConnectivity::Four)).unwrap();
        assert_eq!(four.blocks.len(), 4);
        // Bridging (one block: gaps of up to two blocks) joins the near bar,
        // not the far one three blocks away.
        let bridged = detect_wave(&flows, &input, &WaveConfig::default()).unwrap();
        assert_eq!(bridged.blocks.len(), 11);
        assert_eq!(bridged.bbox, [8, 8, 48, 56]);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let (flows, input) = recording(&rect(3..6, 2..6), 0, [0.5, 0.5], &[], 0.1, 8);
        let c = WaveConfig::default();
        let short = &input[..input.len() - 1];
        assert!(matches!(
            detect_wave(&flows, short, &c),
            Err(KinidError::InvalidInput { .. })
        ));
        assert!(matches!(
            detect_wave(&[], &[], &c),
            Err(KinidError::InvalidInput { .. })
        ));
        let still = vec![0.0; input.len()];
        assert!(matches!(
            detect_wave(&flows, &still, &c),
            Err(KinidError::InvalidInput { .. })
        ));
        assert!(matches!(
            detect_wave(&flows[..50], &input[..50], &c),
            Err(KinidError::InvalidInput { .. })
        ));
        let mut mixed = flows.clone();
        mixed[3].blocks_x = 11;
        assert!(matches!(
            detect_wave(&mixed, &input, &c),
            Err(KinidError::InvalidInput { .. })
        ));
        let bad = WaveConfig {
            lambda_hand: 1.5,
            ..WaveConfig::default()
        };
        assert!(matches!(
            detect_wave(&flows, &input, &bad),
            Err(KinidError::InvalidConfig { .. })
        ));
    }

    fn wrist(lower: f64, upper: f64, max_speed: f64) -> JointInfo {
        JointInfo {
            name: "wrist".into(),
            kind: JointKind::Revolute,
            limits: amb_hw::JointLimits {
                lower,
                upper,
                max_speed,
            },
        }
    }

    #[test]
    fn the_wave_is_fitted_inside_the_limits() {
        let c = WaveConfig::default();
        let (a, m) = (c.amplitude, c.limit_margin);
        let fast = 10f64.to_radians();
        // Room on both sides: centred on θ0, full amplitude.
        let p = plan_wave(&wrist(-1.0, 1.0, fast), 0.2, &c).unwrap();
        assert_eq!(
            p,
            WavePlan {
                centre: 0.2,
                amplitude: a
            }
        );
        // Near the upper limit: the centre moves down just enough.
        let p = plan_wave(&wrist(-1.0, 1.0, fast), 0.99, &c).unwrap();
        assert!((p.centre + p.amplitude - (1.0 - m)).abs() < 1e-12 && p.amplitude == a);
        // A range narrower than 2A: the amplitude shrinks to fit.
        let p = plan_wave(&wrist(0.0, 0.08, fast), 0.01, &c).unwrap();
        assert!((p.amplitude - (0.04 - m)).abs() < 1e-12);
        assert!((p.centre - 0.04).abs() < 1e-12);
        // A slow joint: the amplitude keeps the peak speed 2πAf under 95% of
        // max_speed.
        let slow = 4f64.to_radians();
        let p = plan_wave(&wrist(-1.0, 1.0, slow), 0.0, &c).unwrap();
        assert!((TAU * p.amplitude * c.frequency - 0.95 * slow).abs() < 1e-12);
        // Outside the limits, or a range narrower than the margins: refused.
        assert!(matches!(
            plan_wave(&wrist(-1.0, 1.0, fast), 1.2, &c),
            Err(KinidError::LimitViolation { .. })
        ));
        assert!(matches!(
            plan_wave(&wrist(0.0, 0.01, fast), 0.005, &c),
            Err(KinidError::LimitViolation { .. })
        ));
        assert!(matches!(
            checked_target(&wrist(-1.0, 1.0, fast), 1.0001),
            Err(KinidError::LimitViolation { .. })
        ));
        assert!(checked_target(&wrist(-1.0, 1.0, fast), 1.0).is_ok());
    }
}
