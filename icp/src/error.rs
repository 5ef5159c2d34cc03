//! The crate's error type.

use amb_surfel::SurfelError;

/// Why an alignment or tracking call could not run. Ordinary outcomes of a
/// run (degenerate geometry, too few correspondences, lost track) are not
/// errors: they are reported in [`crate::Status`] and
/// [`crate::TrackOutcome`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IcpError {
    /// The surfel model has no surfels, so there is nothing to align.
    #[error("empty model: the surfel model has no surfels")]
    EmptyModel,
    /// A configuration parameter is outside its allowed range.
    #[error("invalid config: {parameter} = {value} ({reason})")]
    InvalidConfig {
        /// Field name, e.g. `"max_distance"`.
        parameter: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range.
        reason: &'static str,
    },
    /// A stage of `amb-surfel` failed (cloud construction, association).
    #[error("{stage} failed: {source}")]
    Surfel {
        /// Which call failed (`"association"`, `"cloud"`).
        stage: &'static str,
        /// The underlying error.
        #[source]
        source: SurfelError,
    },
}
