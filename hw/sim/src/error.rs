//! The simulator's error type.

use std::path::PathBuf;

/// What went wrong building or running a simulated robot. Every variant names
/// the file, field, joint or link involved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The URDF could not be read or does not describe a usable robot.
    #[error("URDF {file}: {reason}")]
    Urdf {
        /// The URDF file (or `<built-in>`).
        file: PathBuf,
        /// What was wrong, naming the element or field.
        reason: String,
    },
    /// The rig file could not be read or is inconsistent with its URDF.
    #[error("rig {file}: {field}: {reason}")]
    Rig {
        /// The rig file (or `<built-in>`).
        file: PathBuf,
        /// The offending field (e.g. `joints[2].name`).
        field: String,
        /// What was wrong.
        reason: String,
    },
    /// A mesh file could not be found or read.
    #[error("mesh {path}: {reason}")]
    Mesh {
        /// The resolved path (or the URDF `filename` if it could not be
        /// resolved).
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// A printed object's description ([`crate::printed::ObjectSpec`]) could
    /// not be read or is invalid.
    #[error("object spec {file}: {field}: {reason}")]
    ObjectSpec {
        /// The JSON file (or `<memory>` for a spec built in code).
        file: PathBuf,
        /// The offending field (e.g. `faces[1].text[0].font`), or
        /// `line L, column C` for a syntax or type error.
        field: String,
        /// What was wrong.
        reason: String,
    },
    /// An object cannot be presented, grasped or released
    /// ([`crate::Sim::grasp_presented`]).
    #[error("held object: {reason}")]
    HeldObject {
        /// What was wrong (nothing presented, the hand too far away...).
        reason: String,
    },
    /// The rig has no `[zoom_camera]` section.
    #[error("rig {rig:?} has no [zoom_camera]")]
    NoZoomCamera {
        /// The rig's name.
        rig: String,
    },
    /// An argument was unusable (e.g. an empty list of measurements).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A flat-pack box description is invalid.
    #[error(transparent)]
    BoxSpec(#[from] crate::cardboard::BoxSpecError),
    /// An error from the device layer (e.g. a rejected joint command).
    #[error(transparent)]
    Hw(#[from] amb_hw::HwError),
}
