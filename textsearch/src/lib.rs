//! # amb-textsearch: a robot reads the text on an object in its hand
//!
//! Thesis Chapter 7. This crate holds the parts of the text-reading
//! pipeline:
//!
//! - [`mser`]: linear-time Maximally Stable Extremal Regions, the
//!   character candidates.
//!
//! Errors are [`TextError`]; nothing here panics on input.

mod error;
pub mod mser;

pub use error::TextError;
