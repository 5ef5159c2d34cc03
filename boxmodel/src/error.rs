//! The crate's error type.

/// Why an input to this crate was refused. Each variant says which quantity
/// was wrong (which coordinate, vertex, edge or hinge) and its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BoxModelError {
    // ---- DIRECT-L (`direct`) ----
    /// The search box has no coordinates (n = 0).
    #[error("the search box has no dimensions (n = 0)")]
    EmptyBounds,
    /// `lower` and `upper` have different lengths.
    #[error("lower bounds have {lower} entries but upper bounds have {upper}")]
    BoundsLengthMismatch {
        /// Length of `lower`.
        lower: usize,
        /// Length of `upper`.
        upper: usize,
    },
    /// A bound is NaN or infinite.
    #[error("bound {index} is [{lower}, {upper}], which is not finite")]
    NonFiniteBound {
        /// The coordinate.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// A coordinate's interval is empty or a single point (lower ≥ upper),
    /// or so wide that its width overflows.
    #[error("bound {index} is [{lower}, {upper}]: DIRECT needs lower < upper with a finite width")]
    EmptyInterval {
        /// The coordinate.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// The evaluation budget is 0: DIRECT needs at least the centre.
    #[error("the evaluation budget is 0; DIRECT needs at least one evaluation")]
    ZeroBudget,
    /// A field of [`DirectConfig`](crate::direct::DirectConfig) is out of
    /// its documented range.
    #[error("DirectConfig::{field} = {value} is invalid: {reason}")]
    InvalidConfig {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        reason: &'static str,
    },
    /// Every evaluation of the objective returned NaN or ±∞, so there is no
    /// best point to report.
    #[error("all {evaluations} evaluations of the objective were NaN or infinite")]
    NoFiniteValue {
        /// How many evaluations were made.
        evaluations: usize,
    },

    // ---- box model (`model`) ----
    /// The outline polygon has fewer than 3 vertices.
    #[error("the outline has {count} vertices; a polygon needs at least 3")]
    TooFewVertices {
        /// The number of vertices given.
        count: usize,
    },
    /// An outline vertex has a NaN or infinite coordinate.
    #[error("outline vertex {index} is ({x}, {y}), which is not finite")]
    NonFiniteVertex {
        /// The vertex index in the input.
        index: usize,
        /// Its x (m).
        x: f64,
        /// Its y (m).
        y: f64,
    },
    /// Two consecutive outline vertices coincide (a zero-length side).
    #[error("outline vertices {index} and {next} coincide (zero-length side)")]
    DegenerateSide {
        /// The vertex index in the input.
        index: usize,
        /// The next vertex index (cyclically).
        next: usize,
    },
    /// Two sides of the outline intersect or overlap: the polygon is not
    /// simple.
    #[error("outline sides {first} and {second} intersect: the outline is not a simple polygon")]
    SelfIntersecting {
        /// The first side (from input vertex `first` to `first + 1`).
        first: usize,
        /// The second side.
        second: usize,
    },
    /// The outline encloses no area.
    #[error("the outline encloses an area of {area:e} m², not a face")]
    ZeroArea {
        /// The absolute signed area (m²).
        area: f64,
    },
    /// The edge-point spacing is not a positive finite length.
    #[error("edge-point spacing {spacing} m is not a positive finite length")]
    InvalidSpacing {
        /// The spacing given (m).
        spacing: f64,
    },
    /// [`BoxModelConfig::hinge_clearance`](crate::model::BoxModelConfig::hinge_clearance)
    /// is negative or not finite.
    #[error("hinge clearance {clearance} m is not a finite length ≥ 0")]
    InvalidHingeClearance {
        /// The clearance given (m).
        clearance: f64,
    },
    /// Sampling the outline at the given spacing would give more edge
    /// points than [`MAX_EDGE_POINTS`](crate::model::MAX_EDGE_POINTS).
    #[error(
        "sampling the outline ({perimeter} m) every {spacing} m gives more than {limit} edge points"
    )]
    TooManyEdgePoints {
        /// The outline's perimeter (m).
        perimeter: f64,
        /// The spacing (m).
        spacing: f64,
        /// The limit.
        limit: usize,
    },
    /// A hinge names an edge point that does not exist.
    #[error("hinge ({start}, {end}) names an edge point beyond the {count} of the outline")]
    HingeIndexOutOfRange {
        /// The start index given.
        start: usize,
        /// The end index given.
        end: usize,
        /// The number of edge points.
        count: usize,
    },
    /// A hinge (j, k) does not have j < k (thesis 6.4.1).
    #[error("hinge ({start}, {end}) is not an ordered pair j < k (thesis 6.4.1)")]
    HingeNotOrdered {
        /// The start index given.
        start: usize,
        /// The end index given.
        end: usize,
    },
    /// A hinge's segment leaves the outline, touches it between its ends,
    /// or runs along it (so it would cut nothing off).
    #[error("hinge ({start}, {end}) does not stay inside the outline")]
    HingeOutsideOutline {
        /// The start edge point.
        start: usize,
        /// The end edge point.
        end: usize,
    },
    /// Two hinges cross or overlap (they may only share an end point).
    #[error("hinge ({start}, {end}) crosses hinge {other} ({other_start}, {other_end})")]
    HingesCross {
        /// The new hinge's start edge point.
        start: usize,
        /// The new hinge's end edge point.
        end: usize,
        /// The index of the hinge it crosses.
        other: usize,
        /// That hinge's start edge point.
        other_start: usize,
        /// That hinge's end edge point.
        other_end: usize,
    },
    /// The same hinge was given twice.
    #[error("hinge ({start}, {end}) is already hinge {other}")]
    DuplicateHinge {
        /// The start edge point.
        start: usize,
        /// The end edge point.
        end: usize,
        /// The existing hinge's index.
        other: usize,
    },
    /// The number of hinge angles does not match the number of hinges.
    #[error("{got} hinge angles given for {expected} hinges")]
    HingeAngleCount {
        /// The number of hinges L.
        expected: usize,
        /// The number of angles given.
        got: usize,
    },
    /// A hinge angle is NaN or infinite.
    #[error("hinge angle {index} is {value}, not a finite angle (rad)")]
    NonFiniteAngle {
        /// The hinge index.
        index: usize,
        /// The value given (rad).
        value: f64,
    },
    /// The root-face reference point is NaN or infinite.
    #[error("root-face reference point ({x}, {y}) is not finite")]
    NonFiniteRootPoint {
        /// Its x (m).
        x: f64,
        /// Its y (m).
        y: f64,
    },

    // ---- outline extraction (`outline`) ----
    /// The image has no pixels, or not the size the intrinsics say.
    #[error("image is {width}x{height}, expected {expected_width}x{expected_height} (non-empty)")]
    EmptyImage {
        /// Its width (pixels).
        width: u32,
        /// Its height (pixels).
        height: u32,
        /// The intrinsics' width (pixels).
        expected_width: u32,
        /// The intrinsics' height (pixels).
        expected_height: u32,
    },
    /// A field of [`OutlineConfig`](crate::outline::OutlineConfig) is out
    /// of its documented range.
    #[error("OutlineConfig::{field} = {value} is invalid: {reason}")]
    InvalidOutlineConfig {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        reason: &'static str,
    },
    /// No region stands out from the background colour.
    #[error(
        "no region of at least {min_area_px} px differs from the background by more than {threshold}"
    )]
    NoBoxFound {
        /// The colour-distance threshold used (0–255).
        threshold: u8,
        /// The smallest region counted (pixels²).
        min_area_px: f64,
    },
    /// More than one region stands out (6.4.4: such boxes are rejected).
    #[error(
        "{count} separate regions of at least {min_area_px} px differ from the background; a box outline is one contour"
    )]
    SeveralContours {
        /// Regions found.
        count: usize,
        /// The smallest region counted (pixels²).
        min_area_px: f64,
    },
    /// The box region has a hole (the model of 6.4.1 is simply connected).
    #[error("the box outline has a hole of {area_px:.0} px")]
    OutlineHasHole {
        /// The hole's area (pixels²).
        area_px: f64,
    },
    /// The box touches the image border strip whose colour is taken as the
    /// background, so its outline may be cut off.
    #[error("the box reaches within {border_px} px of the image border")]
    OutlineTouchesBorder {
        /// The border strip's width (pixels).
        border_px: u32,
    },
    /// A pixel's viewing ray does not meet the table plane in front of the
    /// camera.
    #[error(
        "the ray of pixel ({u:.1}, {v:.1}) does not meet the table plane in front of the camera"
    )]
    RayMissesTable {
        /// Its column (pixels).
        u: f64,
        /// Its row (pixels).
        v: f64,
    },

    // ---- fitness (`fitness`) ----
    /// A field of [`FitnessConfig`](crate::fitness::FitnessConfig) is out
    /// of its documented range.
    #[error("FitnessConfig::{field} = {value} is invalid: {reason}")]
    InvalidFitnessConfig {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        reason: &'static str,
    },
    /// A colour histogram has no positive count (or a negative or
    /// non-finite one).
    #[error(
        "the colour histogram is empty (no positive count) or has a negative or non-finite bin"
    )]
    EmptyHistogram,
    /// A colour model's histogram has a different number of bins than the
    /// fitness settings.
    #[error("the colour model has {got} bins, the settings {expected}")]
    HistogramSize {
        /// Bins the settings make.
        expected: usize,
        /// Bins the model has.
        got: usize,
    },
    /// A box pose has a NaN or infinite entry.
    #[error("the box pose is not finite")]
    NonFinitePose,
    /// A frame's size differs from the camera's.
    #[error(
        "frame is {width}x{height}, the camera's intrinsics {expected_width}x{expected_height}"
    )]
    FrameSize {
        /// Frame width (pixels).
        width: u32,
        /// Frame height (pixels).
        height: u32,
        /// The intrinsics' width (pixels).
        expected_width: u32,
        /// The intrinsics' height (pixels).
        expected_height: u32,
    },

    // ---- tracking (`track`) ----
    /// A field of [`TrackerConfig`](crate::track::TrackerConfig) is out of
    /// its documented range.
    #[error("TrackerConfig::{field} = {value} is invalid: {reason}")]
    InvalidTrackerConfig {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        reason: &'static str,
    },
    /// A hinge index the model does not have.
    #[error("hinge {index} does not exist: the model has {hinges} hinges")]
    NoSuchHinge {
        /// The index given.
        index: usize,
        /// Hinges in the model.
        hinges: usize,
    },

    // ---- hinge tests (`hinge`) ----
    /// A field of [`HapticConfig`](crate::hinge::HapticConfig) is out of
    /// its documented range.
    #[error("HapticConfig::{field} = {value} is invalid: {reason}")]
    InvalidHapticConfig {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        reason: &'static str,
    },
    /// A recorded effort run cannot make a profile.
    #[error("effort run unusable: {reason}")]
    InvalidEffortRun {
        /// What was wrong.
        reason: String,
    },
    /// The test motion did not come back within the frames allowed.
    #[error("the hinge-test motion did not finish within {frames} frames")]
    TestMotionTimeout {
        /// Frames waited.
        frames: usize,
    },
    /// An error from the robot (arm, camera or effort sensor).
    #[error(transparent)]
    Device(#[from] amb_hw::HwError),

    /// Eq. 6.15 was given no frames of a test motion to refine a hinge on.
    #[error("no frames of the test motion to refine the hinge on")]
    NoTestFrames,
    /// A potential hinge cannot be placed for a test.
    #[error("the hinge cannot be aligned for a test: {reason}")]
    DegenerateHinge {
        /// Why.
        reason: String,
    },

    // ---- initialising tracking (`init`) ----
    /// A field of [`InitConfig`](crate::init::InitConfig) is out of its
    /// documented range.
    #[error("InitConfig::{field} = {value} is invalid: {reason}")]
    InvalidInitConfig {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        reason: &'static str,
    },
    /// The exhaustive search of 6.4.3 found no state whose `boxfit`
    /// reaches c_min: the box is not in the search range (or not in the
    /// image).
    #[error("no box state reaches boxfit c_min = {c_min}; the best found was {best_boxfit:.3}")]
    InitNotFound {
        /// The best `boxfit` found (after the tracking round if it ran).
        best_boxfit: f64,
        /// The threshold c_min.
        c_min: f64,
    },

    // ---- hinge proposals (`propose`) ----
    /// A field of [`ProposeConfig`](crate::propose::ProposeConfig) is out
    /// of its documented range.
    #[error("ProposeConfig::{field} = {value} is invalid: {reason}")]
    InvalidProposeConfig {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        reason: &'static str,
    },
    /// An edge point of the model does not project into the image (the
    /// pose or the image is not the model's).
    #[error("edge point {point} projects to ({u:.1}, {v:.1}), outside the image")]
    OutlineOutsideImage {
        /// The edge point.
        point: usize,
        /// Its column (pixels; NaN behind the camera).
        u: f64,
        /// Its row (pixels; NaN behind the camera).
        v: f64,
    },

    // ---- building a model by testing hinges (`explore`) ----
    /// A field of [`ExploreConfig`](crate::explore::ExploreConfig) is out
    /// of its documented range.
    #[error("ExploreConfig::{field} = {value} is invalid: {reason}")]
    InvalidExploreConfig {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        reason: &'static str,
    },
    /// The holding arm did not reach its targets within the frames allowed.
    #[error("the holding arm did not settle within {frames} camera frames")]
    ArmNotSettled {
        /// Frames waited.
        frames: usize,
    },
    /// The box was not found from above where the arm's motion put it: its
    /// best boxfit after tracking was below the tracker's `lost_below`.
    #[error("the box was lost from the top camera (best boxfit {boxfit:.3})")]
    BoxLost {
        /// The best boxfit found.
        boxfit: f64,
    },

    /// A hinge axis end is further from its edge point than the model's
    /// edge spacing (or not finite).
    #[error("hinge {hinge}'s axis end is {distance} m from its edge point, more than {limit} m")]
    HingeAxisTooFar {
        /// The hinge.
        hinge: usize,
        /// The distance (m).
        distance: f64,
        /// The edge spacing (m).
        limit: f64,
    },
}
