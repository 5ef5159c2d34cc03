//! The crate's error type.

/// Why an input is not a rigid transform, a screw or a twist this crate can
/// work with. Each variant says which quantity was wrong and by how much.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScrewError {
    /// A component is NaN or infinite.
    #[error("{what}[{index}] is {value}, not a finite number")]
    NonFinite {
        /// The quantity (e.g. `"matrix (row-major)"`, `"translation"`,
        /// `"twist"`, `"screw axis"`).
        what: &'static str,
        /// Index of the component inside `what` (row-major for matrices,
        /// `[ω, v]` order for twists).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A component is finite but larger in magnitude than
    /// [`MAX_MAGNITUDE`](crate::MAX_MAGNITUDE), where the arithmetic of this
    /// crate could overflow.
    #[error("{what}[{index}] = {value:e} exceeds the supported magnitude {limit:e}")]
    OutOfRange {
        /// The quantity (e.g. `"translation"`).
        what: &'static str,
        /// Index of the component inside `what`.
        index: usize,
        /// The offending value (m or rad).
        value: f64,
        /// The largest supported magnitude (m or rad).
        limit: f64,
    },
    /// The bottom row of a 4x4 matrix is not `[0, 0, 0, 1]`.
    #[error(
        "bottom row is {bottom_row:?}, not [0, 0, 0, 1] (largest deviation {max_deviation:.3e} > tolerance {tolerance:e})"
    )]
    NotHomogeneous {
        /// The bottom row as given.
        bottom_row: [f64; 4],
        /// max |bottom_row − [0, 0, 0, 1]| over the four entries.
        max_deviation: f64,
        /// The tolerance it was checked against.
        tolerance: f64,
    },
    /// The 3x3 block is not orthonormal: some entry of RᵀR − I is too large
    /// (a scaled, sheared or noisy matrix).
    #[error(
        "rotation block is not orthonormal: max |RᵀR − I| entry is {max_deviation:.3e} > tolerance {tolerance:e}"
    )]
    NotOrthonormal {
        /// max over the nine entries of |RᵀR − I|.
        max_deviation: f64,
        /// The tolerance it was checked against.
        tolerance: f64,
    },
    /// The 3x3 block is orthonormal but has determinant −1: a reflection,
    /// not a rotation.
    #[error("rotation block has determinant {determinant}, not +1 (a reflection)")]
    NotProperRotation {
        /// det(R) as computed.
        determinant: f64,
    },
    /// A quaternion given as a rotation is not of unit length.
    #[error("quaternion has norm {norm}, not 1 (|norm − 1| > tolerance {tolerance:e})")]
    NotUnitQuaternion {
        /// Its Euclidean norm.
        norm: f64,
        /// The tolerance it was checked against.
        tolerance: f64,
    },
    /// A screw axis direction has zero (or denormal) length, so it has no
    /// direction.
    #[error("screw axis has length {norm:e}: it has no direction")]
    ZeroAxis {
        /// Its length.
        norm: f64,
    },
    /// A tolerance or threshold is negative, NaN or infinite.
    #[error("{what} is {value}: it must be finite and non-negative")]
    InvalidTolerance {
        /// Which tolerance (e.g. `"DecomposeConfig::min_angle"`).
        what: &'static str,
        /// The value given.
        value: f64,
    },
}
