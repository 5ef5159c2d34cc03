//! The crate's error type.

/// Why a frame, cloud, model or file could not be used. Each variant says
/// which input was wrong and how.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SurfelError {
    /// The depth image has no pixels.
    #[error("empty frame: depth image is {width}x{height}")]
    EmptyFrame {
        /// Width of the depth image, pixels.
        width: u32,
        /// Height of the depth image, pixels.
        height: u32,
    },
    /// Two images (or an image and the intrinsics) that must share one pixel
    /// grid have different sizes.
    #[error(
        "size mismatch: {what} is {found_width}x{found_height}, expected {expected_width}x{expected_height}"
    )]
    SizeMismatch {
        /// Which image or grid disagrees (e.g. `"colour image"`).
        what: &'static str,
        /// Expected width, pixels.
        expected_width: u32,
        /// Expected height, pixels.
        expected_height: u32,
        /// Actual width, pixels.
        found_width: u32,
        /// Actual height, pixels.
        found_height: u32,
    },
    /// A depth pixel is NaN. `amb-hw` reports "no return" as
    /// [`amb_hw::INVALID_DEPTH`]; a NaN is a driver bug and is rejected.
    #[error("depth pixel ({u}, {v}) is NaN (no return must be reported as INVALID_DEPTH = 0)")]
    NanDepth {
        /// Column of the first NaN pixel.
        u: u32,
        /// Row of the first NaN pixel.
        v: u32,
    },
    /// No pixel of the frame carries a usable depth (all zero, negative or
    /// infinite).
    #[error("no valid depth in a {width}x{height} frame")]
    NoValidDepth {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// Valid depth existed, but no point survived a processing stage.
    #[error("no point left after {stage}")]
    NoPointsLeft {
        /// The stage that removed the last point (`"box filter"`,
        /// `"normal estimation"`, `"erosion"`).
        stage: &'static str,
    },
    /// The intrinsics are unusable (zero size, non-finite or non-positive
    /// focal length).
    #[error("invalid intrinsics: {reason}")]
    InvalidIntrinsics {
        /// What `amb_hw::Intrinsics::validate` reported.
        reason: String,
    },
    /// A configuration parameter is outside its allowed range.
    #[error("invalid config: {parameter} = {value} ({reason})")]
    InvalidConfig {
        /// Field name, e.g. `"d_max"`.
        parameter: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range.
        reason: &'static str,
    },
    /// A pose is not finite or not invertible.
    #[error("invalid pose {name}: {reason}")]
    InvalidPose {
        /// Which pose (e.g. `"camera_from_model"`).
        name: &'static str,
        /// What was wrong.
        reason: &'static str,
    },
    /// Reading or writing a PLY file failed.
    #[error("PLY {operation} failed: {reason}")]
    Ply {
        /// `"read"` or `"write"`.
        operation: &'static str,
        /// What went wrong (I/O or format error, missing property).
        reason: String,
    },
}
