//! # amb-textsearch: a robot reads the text on an object in its hand
//!
//! Thesis Chapter 7. The text-reading pipeline, each stage its own module:
//!
//! - [`mser`]: linear-time Maximally Stable Extremal Regions, the letter
//!   candidates;
//! - [`detect`]: letters grouped into lines and paragraphs, each a
//!   [`Quad`] (7.3.1.3);
//! - [`rectify`]: each line mapped to a horizontal rectangle;
//! - [`ocr`]: the [`Ocr`] interface, and Tesseract behind the `tesseract`
//!   feature;
//! - [`spell`]: the spell-checker that decides which words are readable;
//! - [`read`]: a line read both ways round and spell-checked;
//! - [`filter`]: the held object's points, without background, arm and
//!   hand (7.3.1.1);
//! - [`gaze`]: neck angles that centre a target (eq. 7.1) and wrist angles
//!   that turn a plane to the camera (eq. 7.2);
//! - [`plane`]: RANSAC planes, and the plane under a text quadrilateral;
//! - [`round`]: whether the held object is round (a can, a cup), and its
//!   axis;
//! - [`cover`]: greedy set cover of quadrilaterals by (pose, zoom) pairs
//!   (7.3.2.3);
//! - [`classify`]: multinomial Naive Bayes over the words read (Table 7.2);
//! - [`explore`]: the exploration process on a robot, with the [`Strategy`]
//!   trait and the thesis's three strategies, PP, PA and TCZ (7.3.2).
//!
//! ```
//! use amb_textsearch::{TextDetector, DetectConfig};
//! use image::{GrayImage, Luma};
//! // Three dark rings in a row read as a line of three letters.
//! let img = GrayImage::from_fn(160, 80, |x, y| {
//!     let (u, v) = ((x as i32 - 30) % 24, y as i32 - 25);
//!     let in_box = (30..100).contains(&x) && (0..16).contains(&u) && (0..30).contains(&v);
//!     let hole = (4..12).contains(&u) && (4..26).contains(&v);
//!     Luma([if in_box && !hole { 30 } else { 220 }])
//! });
//! let found = TextDetector::new(DetectConfig::default())?.detect_grey(&img)?;
//! assert_eq!(found.len(), 1);
//! assert_eq!(found[0].lines[0].letters, 3);
//! # Ok::<(), amb_textsearch::TextError>(())
//! ```
//!
//! Errors are [`TextError`]; nothing here panics on input.

pub mod classify;
pub mod cover;
pub mod detect;
mod error;
pub mod explore;
pub mod filter;
pub mod gaze;
pub mod mser;
pub mod ocr;
pub mod plane;
mod quad;
pub mod read;
pub mod rectify;
pub mod round;
pub mod spell;

pub use detect::{DetectConfig, Paragraph, TextDetector, TextLine};
pub use error::TextError;
pub use explore::{Explorer, PlanarAlignment, PreprogrammedPoses, Strategy, TextCentringZooming};
pub use ocr::{Ocr, OcrWord};
pub use quad::Quad;
