//! # The exploratory joint space (thesis 5.1.1)
//!
//! At power-on each joint is within `αᵢ` of its true zero, so its encoder
//! reads `e = θ − oᵢ` with an unknown offset `|oᵢ| ≤ αᵢ`. A joint whose true
//! range is `[θ_low, θ_high]` (with `θ_low ≤ 0 ≤ θ_high`) can then only be
//! commanded safely inside
//!
//! ```text
//! [min(θ_low + α, 0), max(θ_high − α, 0)]
//! ```
//!
//! (the interval always keeps 0, where the joint already is). Every target
//! inside it lands inside the true range whatever the offset, and since each
//! joint moves monotonically between its start and its target, so does the
//! whole path.
//!
//! [`ExploratorySpace`] computes the ranges; [`Guarded`] wraps a robot so
//! that its [`Actuators::joints`] report the exploratory ranges (every
//! Chapter 4 stage of `amb-kinid` then plans inside them without knowing
//! it) and its [`Actuators::command`] refuses, before anything is sent, any
//! target outside them. After homing, [`Homed`] restores the full range in
//! true joint angles.
//!
//! ```
//! use amb_hw::{JointInfo, JointKind, JointLimits};
//! use amb_homing::ExploratorySpace;
//! let elbow = JointInfo {
//!     name: "elbow".into(),
//!     kind: JointKind::Revolute,
//!     limits: JointLimits { lower: -0.5, upper: 1.9, max_speed: 1.0 },
//! };
//! let space = ExploratorySpace::new(&[elbow], &[0.4])?;
//! let (lo, hi) = space.range(0);
//! assert!((lo + 0.1).abs() < 1e-12 && (hi - 1.5).abs() < 1e-12);
//! assert!(space.contains(&[1.2]) && !space.contains(&[1.6]));
//! # Ok::<(), amb_homing::HomingError>(())
//! ```

use amb_hw::{
    Actuators, DepthCamera, HwError, Intrinsics, JointInfo, JointState, JointTarget, RgbdFrame,
};

use crate::HomingError;

/// The exploratory joint space of 5.1.1: per joint, the encoder range that
/// is safe whatever the power-on offset within `±αᵢ`.
#[derive(Clone, Debug, PartialEq)]
pub struct ExploratorySpace {
    full: Vec<JointInfo>,
    exploratory: Vec<JointInfo>,
    alpha: Vec<f64>,
}

impl ExploratorySpace {
    /// The space for `joints` (their full allowed ranges, as the homed robot
    /// reports them) with power-on uncertainty `alpha[i]` (rad or m, ≥ 0)
    /// per joint.
    ///
    /// # Errors
    /// [`HomingError::InvalidInput`] if the lengths differ, an `α` is
    /// negative or not finite, or a joint's range does not contain 0 (the
    /// formula of 5.1.1 assumes `θ_low ≤ 0 ≤ θ_high`).
    pub fn new(joints: &[JointInfo], alpha: &[f64]) -> Result<Self, HomingError> {
        let bad = |reason: String| HomingError::InvalidInput {
            stage: "exploratory space",
            reason,
        };
        if joints.len() != alpha.len() {
            return Err(bad(format!(
                "{} joints but {} power-on uncertainties α",
                joints.len(),
                alpha.len()
            )));
        }
        let mut exploratory = Vec::with_capacity(joints.len());
        for (j, &a) in joints.iter().zip(alpha) {
            if !(a.is_finite() && a >= 0.0) {
                return Err(bad(format!(
                    "joint {:?}: α = {a} must be finite and ≥ 0",
                    j.name
                )));
            }
            let (lo, hi) = (j.limits.lower, j.limits.upper);
            if !(lo <= 0.0 && hi >= 0.0) {
                return Err(bad(format!(
                    "joint {:?}: range [{lo}, {hi}] does not contain its zero",
                    j.name
                )));
            }
            let mut e = j.clone();
            e.limits.lower = (lo + a).min(0.0);
            e.limits.upper = (hi - a).max(0.0);
            exploratory.push(e);
        }
        Ok(Self {
            full: joints.to_vec(),
            exploratory,
            alpha: alpha.to_vec(),
        })
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.full.len()
    }

    /// Whether there are no joints.
    pub fn is_empty(&self) -> bool {
        self.full.is_empty()
    }

    /// The joints with their exploratory ranges (encoder readings, rad or m).
    pub fn joints(&self) -> &[JointInfo] {
        &self.exploratory
    }

    /// The joints with their full ranges.
    pub fn full_joints(&self) -> &[JointInfo] {
        &self.full
    }

    /// The power-on uncertainties `αᵢ` (rad or m).
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// Exploratory range `(lower, upper)` of joint `i` (rad or m).
    ///
    /// # Panics
    /// If `i >= self.len()` (like slice indexing).
    pub fn range(&self, i: usize) -> (f64, f64) {
        let l = &self.exploratory[i].limits;
        (l.lower, l.upper)
    }

    /// Whether every reading of `q` (robot joint order) is finite and inside
    /// its exploratory range; false for a length mismatch.
    pub fn contains(&self, q: &[f64]) -> bool {
        q.len() == self.len()
            && q.iter()
                .zip(&self.exploratory)
                .all(|(&x, j)| x.is_finite() && j.limits.contains(x))
    }

    /// `q` moved to the nearest point of the space (each reading clamped to
    /// its range). For planning only: commands are checked, never clamped.
    pub fn clamp(&self, q: &mut [f64]) {
        for (x, j) in q.iter_mut().zip(&self.exploratory) {
            *x = x.clamp(j.limits.lower, j.limits.upper);
        }
    }

    /// Checks one target against the exploratory range of its joint.
    ///
    /// # Errors
    /// [`HomingError::OutsideExploratorySpace`] for a target outside it (or
    /// not finite), [`HomingError::InvalidInput`] for an unknown joint.
    pub fn check(&self, target: &JointTarget) -> Result<(), HomingError> {
        let j = self
            .exploratory
            .iter()
            .find(|j| j.name == target.joint)
            .ok_or_else(|| HomingError::InvalidInput {
                stage: "exploratory space",
                reason: format!("unknown joint {:?}", target.joint),
            })?;
        if target.position.is_finite() && j.limits.contains(target.position) {
            Ok(())
        } else {
            Err(HomingError::OutsideExploratorySpace {
                joint: j.name.clone(),
                position: target.position,
                lower: j.limits.lower,
                upper: j.limits.upper,
            })
        }
    }
}

/// The robot's encoder readings clamped into the ranges its `joints()`
/// report (for a [`Guarded`] robot, the exploratory ranges). Raw readings
/// carry joint play and may sit a hair outside a range that a stage then
/// commands back; planning from the clamped values keeps every target
/// inside.
///
/// # Errors
/// The robot's.
pub(crate) fn clamped_readings<R: Actuators + ?Sized>(robot: &mut R) -> Result<Vec<f64>, HwError> {
    let mut q = robot.read_positions()?.positions;
    for (x, j) in q.iter_mut().zip(robot.joints()) {
        *x = x.clamp(j.limits.lower, j.limits.upper);
    }
    Ok(q)
}

/// A robot whose joints are confined to an [`ExploratorySpace`]: it reports
/// the exploratory ranges as its joint limits and refuses (with
/// [`HwError::LimitViolation`], sending nothing) any command that has a
/// target outside them. Every motion amb-homing makes goes through one.
#[derive(Debug)]
pub struct Guarded<R> {
    inner: R,
    space: ExploratorySpace,
    refused: usize,
}

impl<R: Actuators> Guarded<R> {
    /// Wraps `robot`, whose joints must be those of `space` in the same
    /// order.
    ///
    /// # Errors
    /// [`HomingError::InvalidInput`] if the robot's joints differ from the
    /// space's (names, order or full ranges).
    pub fn new(robot: R, space: ExploratorySpace) -> Result<Self, HomingError> {
        if robot.joints() != space.full_joints() {
            return Err(HomingError::InvalidInput {
                stage: "exploratory space",
                reason: "the robot's joints (names, order, ranges) differ from the space's".into(),
            });
        }
        Ok(Self {
            inner: robot,
            space,
            refused: 0,
        })
    }

    /// The exploratory space.
    pub fn space(&self) -> &ExploratorySpace {
        &self.space
    }

    /// Commands refused so far because a target left the space.
    pub fn refused(&self) -> usize {
        self.refused
    }

    /// The wrapped robot.
    pub fn inner(&self) -> &R {
        &self.inner
    }

    /// The wrapped robot, mutably. Commands sent through it are not
    /// checked: use it for sensing only.
    pub fn inner_mut(&mut self) -> &mut R {
        &mut self.inner
    }

    /// Unwraps the robot.
    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R: Actuators> Actuators for Guarded<R> {
    fn joints(&self) -> &[JointInfo] {
        self.space.joints()
    }

    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError> {
        for t in targets {
            t.validate()?;
            if let Err(e) = self.space.check(t) {
                self.refused += 1;
                return Err(match e {
                    HomingError::OutsideExploratorySpace {
                        joint,
                        position,
                        lower,
                        upper,
                    } => HwError::LimitViolation {
                        joint,
                        value: position,
                        lower,
                        upper,
                    },
                    _ => HwError::UnknownJoint {
                        name: t.joint.clone(),
                    },
                });
            }
        }
        self.inner.command(targets)
    }

    fn read_positions(&mut self) -> Result<JointState, HwError> {
        self.inner.read_positions()
    }

    fn is_settled(&mut self) -> Result<bool, HwError> {
        self.inner.is_settled()
    }
}

impl<R: DepthCamera> DepthCamera for Guarded<R> {
    fn intrinsics(&self) -> Intrinsics {
        self.inner.intrinsics()
    }

    fn grab(&mut self) -> Result<RgbdFrame, HwError> {
        self.inner.grab()
    }

    fn skip(&mut self) -> Result<(), HwError> {
        self.inner.skip()
    }
}

/// A homed robot: readings are true joint angles `e + o` and commands are
/// true angles, sent as `target − o`, checked against the full range.
/// This is how the full range is restored after homing (5.1.1).
#[derive(Debug)]
pub struct Homed<R> {
    inner: R,
    offsets: Vec<f64>,
}

impl<R: Actuators> Homed<R> {
    /// Wraps `robot` with the homing `offsets` (rad or m, robot joint order;
    /// true = encoder + offset).
    ///
    /// # Errors
    /// [`HomingError::InvalidInput`] for a length mismatch or a non-finite
    /// offset.
    pub fn new(robot: R, offsets: Vec<f64>) -> Result<Self, HomingError> {
        if offsets.len() != robot.joints().len() || offsets.iter().any(|o| !o.is_finite()) {
            return Err(HomingError::InvalidInput {
                stage: "homed robot",
                reason: format!(
                    "{} offsets (all must be finite) for {} joints",
                    offsets.len(),
                    robot.joints().len()
                ),
            });
        }
        Ok(Self {
            inner: robot,
            offsets,
        })
    }

    /// The offsets (true = encoder + offset).
    pub fn offsets(&self) -> &[f64] {
        &self.offsets
    }

    /// Unwraps the robot.
    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R: Actuators> Actuators for Homed<R> {
    fn joints(&self) -> &[JointInfo] {
        self.inner.joints()
    }

    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError> {
        let mut shifted = Vec::with_capacity(targets.len());
        for t in targets {
            t.validate()?;
            let i = self.inner.joint_index(&t.joint)?;
            let l = self.inner.joints()[i].limits;
            if !l.contains(t.position) {
                return Err(HwError::LimitViolation {
                    joint: t.joint.clone(),
                    value: t.position,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
            shifted.push(JointTarget::new(
                &t.joint,
                t.position - self.offsets[i],
                t.speed,
            ));
        }
        self.inner.command(&shifted)
    }

    fn read_positions(&mut self) -> Result<JointState, HwError> {
        let mut s = self.inner.read_positions()?;
        for (p, o) in s.positions.iter_mut().zip(&self.offsets) {
            *p += o;
        }
        Ok(s)
    }

    fn is_settled(&mut self) -> Result<bool, HwError> {
        self.inner.is_settled()
    }
}

impl<R: DepthCamera> DepthCamera for Homed<R> {
    fn intrinsics(&self) -> Intrinsics {
        self.inner.intrinsics()
    }

    fn grab(&mut self) -> Result<RgbdFrame, HwError> {
        self.inner.grab()
    }

    fn skip(&mut self) -> Result<(), HwError> {
        self.inner.skip()
    }
}
