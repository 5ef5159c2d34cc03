//! The flat-pack cardboard box world of thesis Chapter 6.

pub mod geometry;
pub mod spec;

pub use geometry::{CardGeometry, Face, Hinge, TreeLink};
pub use spec::{BoxSpec, BoxSpecError, CreaseLook, DecoyKind, DecoyLine, HingeSpec};
