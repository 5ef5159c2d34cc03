//! # amb-textsearch: a robot reads the text on an object in its hand
//!
//! Thesis Chapter 7. This crate holds the parts of the text-reading
//! pipeline:
//!
//! - [`mser`]: linear-time Maximally Stable Extremal Regions, the letter
//!   candidates;
//! - [`detect`]: letters grouped into lines and paragraphs, each a
//!   [`Quad`] (7.3.1.3).
//!
//! Errors are [`TextError`]; nothing here panics on input.

pub mod detect;
mod error;
pub mod mser;
mod quad;

pub use detect::{DetectConfig, Paragraph, TextDetector, TextLine};
pub use error::TextError;
pub use quad::Quad;
