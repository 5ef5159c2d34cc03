//! Printed objects (thesis Chapter 7): household packages whose faces carry
//! coloured artwork and lines of text, described in JSON ([`ObjectSpec`])
//! and built into textured meshes ([`PrintedObject`]) that the simulator's
//! cameras draw when the object is presented to or held by the robot
//! ([`crate::Sim::present_object`]).
//!
//! # Shapes and their faces
//!
//! Every shape is centred on its object frame's origin (metres). *Face
//! coordinates* are millimetres on the face as seen from outside it, held
//! upright: `x` to the right from the face's left edge, `y` down from its
//! top edge (like a page).
//!
//! | shape | faces | face size (mm) and orientation |
//! |---|---|---|
//! | `box {size_m: [x, y, z]}` | `+x -x +y -y +z -z` | sides (`±x`, `±y`) are upright with `+z` up: `-y` (the front) has `+x` to its right, `+x` has `+y`, `+y` has `−x`, `-x` has `−y`; `+z` (top) and `-z` (bottom) have `+x` and `−x` to their right and `+y` at their top edge |
//! | `cylinder {radius_m, height_m}` about `z` | `side top bottom` | `side` is the label unrolled, `2πr` wide and `h` high with `+z` up; its left and right edges meet at `+y`, so its middle (x = πr) faces `−y`; `top` and `bottom` are `2r` squares oriented as a box's `+z` and `-z` |
//! | `sheet {width_m, height_m, thickness_m, bend_radius_m}` | `front back` | a magazine in the `x`–`z` plane, front facing `−y`, `+z` up; `bend_radius_m > 0` curls it about the `z` axis (its front convex, its edges towards `+y`); the faces are the sheet before bending |
//! | `bag {size_m: [x, y, z], puff_m}` | `front back` | a pillow: a slab `y` thick at its seams whose front (`−y`) and back bulge by `puff_m` at their centres; faces as a sheet's, measured flat |
//!
//! Faces not listed, and the edges of sheets and bags, have the object's
//! `colour`.
//!
//! # Artwork and text
//!
//! Each face has a background `colour`, then `artwork` (filled rectangles,
//! ellipses, stripes) painted in order, then `text` lines. Colours are
//! `[r, g, b]` reflectances in `[0, 1]`. A text line's `size_mm` is its
//! **cap height** (the height of a capital H), its `at_mm` the anchor on its
//! baseline (the left end for `"align": "left"`, the default), and
//! `rotation_deg` turns it clockwise as seen on the face about the anchor:
//! 90 reads top to bottom, 180 is upside down. Text must lie wholly on its
//! face; artwork is clipped to it.
//!
//! Faces are rasterised at `texels_per_mm` (default 10: a 1.5 mm capital is
//! 15 texels high, enough for the zoom camera's tightest zoom at 0.35 m,
//! which sees about 30 pixels per mm, magnified bilinearly), lowered for
//! faces larger than [`MAX_FACE_TEXELS`] so that a face's texture with its
//! mip chain stays under 25 MB. Glyph outlines come from the vendored DejaVu
//! fonts (`assets/fonts`, embedded), rasterised with exact area coverage by
//! `ab_glyph_rasterizer` after rotation, so rotated text is as sharp as
//! upright text.
//!
//! ```
//! use amb_sim::printed::ObjectSpec;
//! let spec = ObjectSpec::from_json_str(r#"{
//!   "name": "tea",
//!   "shape": {"box": {"size_m": [0.12, 0.06, 0.08]}},
//!   "faces": [{"face": "-y", "colour": [0.1, 0.4, 0.2], "text": [
//!     {"text": "Breakfast Tea", "font": "sans-bold", "size_mm": 8,
//!      "at_mm": [60, 40], "align": "centre", "colour": [1, 1, 1]}
//!   ]}]
//! }"#, std::path::Path::new("<doc>"))?;
//! assert_eq!(spec.ground_truth_text(), ["Breakfast", "Tea"]);
//! let object = spec.build()?;
//! assert_eq!(object.parts().len(), 6); // one textured mesh per box face
//! # Ok::<(), amb_sim::SimError>(())
//! ```

use std::f32::consts::{PI, TAU};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ab_glyph::{Font as _, FontRef, GlyphId, OutlineCurve};
use ab_glyph_rasterizer::{Rasterizer, point};
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::mesh::TriMesh;
use crate::render::Gloss;
use crate::texture::{Texture, TexturedMesh};

/// Largest face texture, texels (full resolution; the mip chain adds a
/// third): 6 M texels is 18 MB of RGB8, 24 MB with mips. A face that would
/// exceed it at `texels_per_mm` is rasterised more coarsely.
pub const MAX_FACE_TEXELS: usize = 6_000_000;

/// The example objects of `assets/text_objects/` (file stem, JSON),
/// embedded: household packages like the thesis's test set (7.4, Fig. 7.5)
/// with invented texts. Load them with [`example_objects`].
pub const EXAMPLE_OBJECTS: [(&str, &str); 10] = [
    (
        "coffee_cup",
        include_str!("../assets/text_objects/coffee_cup.json"),
    ),
    (
        "crackers",
        include_str!("../assets/text_objects/crackers.json"),
    ),
    (
        "energy_drink",
        include_str!("../assets/text_objects/energy_drink.json"),
    ),
    ("gravy", include_str!("../assets/text_objects/gravy.json")),
    (
        "ibuprofen",
        include_str!("../assets/text_objects/ibuprofen.json"),
    ),
    (
        "magazine",
        include_str!("../assets/text_objects/magazine.json"),
    ),
    ("peas", include_str!("../assets/text_objects/peas.json")),
    ("tea", include_str!("../assets/text_objects/tea.json")),
    (
        "tomato_soup",
        include_str!("../assets/text_objects/tomato_soup.json"),
    ),
    (
        "toothpaste",
        include_str!("../assets/text_objects/toothpaste.json"),
    ),
];

/// The embedded example objects ([`EXAMPLE_OBJECTS`]), parsed and
/// validated, in that order.
///
/// # Errors
/// [`SimError::ObjectSpec`] naming the asset if one is invalid (a bug: a
/// test checks them all).
pub fn example_objects() -> Result<Vec<ObjectSpec>, SimError> {
    EXAMPLE_OBJECTS
        .iter()
        .map(|(stem, json)| {
            ObjectSpec::from_json_str(json, Path::new(&format!("assets/text_objects/{stem}.json")))
        })
        .collect()
}

const DEJAVU_SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
const DEJAVU_SANS_BOLD: &[u8] = include_bytes!("../assets/fonts/DejaVuSans-Bold.ttf");
const DEJAVU_SERIF: &[u8] = include_bytes!("../assets/fonts/DejaVuSerif.ttf");

/// Segments around a cylinder: the label's chord error is r(1 − cos(π/96)),
/// 0.02 mm on a 4 cm can.
const CYLINDER_SEGMENTS: usize = 96;

/// A printed object: shape, surface and print (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Name, for reports and classification (e.g. `"ibuprofen"`).
    pub name: String,
    /// Geometry.
    pub shape: Shape,
    /// Specular highlight of the whole surface (default matte).
    #[serde(default)]
    pub gloss: Gloss,
    /// Colour of faces not listed and of sheet and bag edges, reflectance
    /// `[r, g, b]` in `[0, 1]` (default off-white card).
    #[serde(default = "default_colour")]
    pub colour: [f32; 3],
    /// Texture resolution of the faces, texels per millimetre, in
    /// `[1, 40]` (default 10).
    #[serde(default = "default_texels_per_mm")]
    pub texels_per_mm: f32,
    /// Printed faces.
    pub faces: Vec<FaceSpec>,
}

fn default_colour() -> [f32; 3] {
    [0.92, 0.91, 0.88]
}

fn default_texels_per_mm() -> f32 {
    10.0
}

fn black() -> [f32; 3] {
    [0.05, 0.05, 0.05]
}

/// An object's geometry (metres). JSON: `{"box": {"size_m": [..]}}` etc.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// A rectangular carton.
    Box {
        /// Full side lengths along x, y, z, metres.
        size_m: [f32; 3],
    },
    /// A can, tube or cup about the z axis.
    Cylinder {
        /// Radius, metres.
        radius_m: f32,
        /// Height along z, metres.
        height_m: f32,
    },
    /// A magazine or leaflet, optionally curled about the z axis.
    Sheet {
        /// Width along x before bending, metres.
        width_m: f32,
        /// Height along z, metres.
        height_m: f32,
        /// Thickness, metres.
        thickness_m: f32,
        /// Radius of the curl, metres; `0` (the default) for a flat sheet.
        /// The curl may wrap at most half a circle (`width ≤ π · radius`).
        #[serde(default)]
        bend_radius_m: f32,
    },
    /// A pillow-shaped bag (crisps, frozen peas).
    Bag {
        /// Width (x), thickness at the seams (y, may be 0) and height (z),
        /// metres.
        size_m: [f32; 3],
        /// How far the front and back bulge out at their centres, metres.
        puff_m: f32,
    },
}

/// One printed face.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaceSpec {
    /// Which face (see the module docs: `+x`…`-z`, `side`/`top`/`bottom`,
    /// `front`/`back`).
    pub face: String,
    /// Background colour, reflectance `[r, g, b]` in `[0, 1]` (default
    /// the object's `colour`).
    #[serde(default)]
    pub colour: Option<[f32; 3]>,
    /// Shapes painted over the background, in order.
    #[serde(default)]
    pub artwork: Vec<Artwork>,
    /// Lines of text painted over the artwork, in order.
    #[serde(default)]
    pub text: Vec<TextLine>,
}

/// A filled shape on a face, anti-aliased (face coordinates, mm).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Artwork {
    /// A rectangle.
    Rect {
        /// Top-left corner before rotation, mm.
        at_mm: [f32; 2],
        /// Width and height, mm.
        size_mm: [f32; 2],
        /// Clockwise rotation about the rectangle's centre, degrees.
        #[serde(default)]
        rotation_deg: f32,
        /// Fill colour.
        colour: [f32; 3],
    },
    /// An axis-aligned ellipse.
    Ellipse {
        /// Centre, mm.
        centre_mm: [f32; 2],
        /// Half-width and half-height, mm.
        radii_mm: [f32; 2],
        /// Fill colour.
        colour: [f32; 3],
    },
    /// Parallel stripes across the whole face.
    Stripes {
        /// Direction of the stripes, degrees clockwise from the face's x
        /// axis (0: horizontal bands).
        #[serde(default)]
        angle_deg: f32,
        /// Width of each stripe, mm.
        width_mm: f32,
        /// Distance between stripe centres, mm (more than `width_mm`).
        period_mm: f32,
        /// Offset of the first stripe's centre from the face's origin
        /// across the stripes, mm.
        #[serde(default)]
        offset_mm: f32,
        /// Stripe colour.
        colour: [f32; 3],
    },
}

/// Typefaces (vendored DejaVu, embedded in the crate).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Font {
    /// DejaVu Sans.
    #[default]
    Sans,
    /// DejaVu Sans Bold.
    SansBold,
    /// DejaVu Serif.
    Serif,
}

impl Font {
    fn face(self) -> Result<FontRef<'static>, String> {
        let data = match self {
            Font::Sans => DEJAVU_SANS,
            Font::SansBold => DEJAVU_SANS_BOLD,
            Font::Serif => DEJAVU_SERIF,
        };
        FontRef::try_from_slice(data).map_err(|e| format!("embedded font {self:?}: {e}"))
    }
}

/// Where a text line's anchor is along the line.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Align {
    /// The anchor is the line's start.
    #[default]
    Left,
    /// The anchor is the line's middle.
    Centre,
    /// The anchor is the line's end.
    Right,
}

/// One line of text on a face.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextLine {
    /// The text (one line; words separated by spaces).
    pub text: String,
    /// Typeface (default `sans`).
    #[serde(default)]
    pub font: Font,
    /// Cap height (height of a capital H), mm, `> 0`.
    pub size_mm: f32,
    /// Anchor on the baseline, face coordinates, mm.
    pub at_mm: [f32; 2],
    /// How the line sits on its anchor (default `left`).
    #[serde(default)]
    pub align: Align,
    /// Clockwise rotation about the anchor as seen on the face, degrees.
    #[serde(default)]
    pub rotation_deg: f32,
    /// Ink colour (default near-black).
    #[serde(default = "black")]
    pub colour: [f32; 3],
}

/// A built object: one textured mesh per face (and per edge strip), in the
/// object frame, metres, with the spec it came from.
#[derive(Clone, Debug)]
pub struct PrintedObject {
    spec: ObjectSpec,
    parts: Vec<TexturedMesh>,
    names: Vec<String>,
}

impl PrintedObject {
    /// The description it was built from.
    pub fn spec(&self) -> &ObjectSpec {
        &self.spec
    }

    /// Its textured meshes, object frame (metres).
    pub fn parts(&self) -> &[TexturedMesh] {
        &self.parts
    }

    /// The face each part shows (`"+x"`, `"side"`, `"front"`, …; `"edge"`
    /// for edge strips), parallel to [`PrintedObject::parts`].
    pub fn part_names(&self) -> &[String] {
        &self.names
    }

    /// The part showing face `name`, if the shape has it.
    pub fn face(&self, name: &str) -> Option<&TexturedMesh> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| &self.parts[i])
    }

    /// All parts as one untextured mesh (object frame), e.g. for collision
    /// or point-cloud ground truth.
    pub fn mesh(&self) -> TriMesh {
        let mut out = TriMesh {
            closed: true,
            ..Default::default()
        };
        for p in &self.parts {
            out.append_transformed(p.mesh(), |v| v);
        }
        out
    }

    /// Radius of the smallest sphere about the object's origin that holds
    /// it, metres.
    pub fn bounding_radius(&self) -> f32 {
        self.parts
            .iter()
            .flat_map(|p| &p.mesh().positions)
            .map(|v| v.length())
            .fold(0.0, f32::max)
    }

    /// Bytes held by the textures.
    pub fn texture_bytes(&self) -> usize {
        self.parts.iter().map(|p| p.texture().memory_bytes()).sum()
    }
}

impl ObjectSpec {
    /// Reads and validates a JSON spec file.
    ///
    /// # Errors
    /// [`SimError::ObjectSpec`] naming the file and the field: unreadable
    /// file, bad JSON, unknown field or font, non-positive size, text off
    /// its face, a face the shape does not have.
    pub fn from_json_file(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::ObjectSpec {
            file: path.to_owned(),
            field: "(file)".into(),
            reason: format!("cannot read: {e}"),
        })?;
        Self::from_json_str(&text, path)
    }

    /// Parses and validates JSON; `file` only names the source in errors.
    ///
    /// # Errors
    /// As [`ObjectSpec::from_json_file`].
    pub fn from_json_str(text: &str, file: &Path) -> Result<Self, SimError> {
        let spec: ObjectSpec = serde_json::from_str(text).map_err(|e| SimError::ObjectSpec {
            file: file.to_owned(),
            field: format!("line {}, column {}", e.line(), e.column()),
            reason: e.to_string(),
        })?;
        spec.validate_in(file)?;
        Ok(spec)
    }

    /// The spec as pretty JSON.
    pub fn to_json(&self) -> String {
        // Plain data with string keys: serialisation cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Every word printed on the object, face by face and line by line,
    /// with punctuation trimmed from each end — the ground truth that read
    /// text is scored against (thesis 7.4). For evaluation only.
    pub fn ground_truth_text(&self) -> Vec<String> {
        self.faces
            .iter()
            .flat_map(|f| &f.text)
            .flat_map(|l| l.text.split_whitespace())
            .map(|w| w.trim_matches(|c: char| !c.is_alphanumeric()))
            .filter(|w| !w.is_empty())
            .map(str::to_owned)
            .collect()
    }

    /// Checks everything serde cannot (see [`ObjectSpec::from_json_file`]).
    ///
    /// # Errors
    /// [`SimError::ObjectSpec`] with file `<memory>`.
    pub fn validate(&self) -> Result<(), SimError> {
        self.validate_in(Path::new("<memory>"))
    }

    fn validate_in(&self, file: &Path) -> Result<(), SimError> {
        let bad = |field: String, reason: String| SimError::ObjectSpec {
            file: file.to_owned(),
            field,
            reason,
        };
        let positive = |field: &str, v: f32| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(
                    field.to_owned(),
                    format!("{v} must be finite and positive"),
                ))
            }
        };
        let colour_ok = |field: String, c: &[f32; 3]| {
            if c.iter().all(|v| (0.0..=1.0).contains(v)) {
                Ok(())
            } else {
                Err(bad(field, format!("{c:?}: reflectances must be in [0, 1]")))
            }
        };
        if self.name.trim().is_empty() {
            return Err(bad("name".into(), "must not be empty".into()));
        }
        match self.shape {
            Shape::Box { size_m } => {
                for (i, v) in size_m.iter().enumerate() {
                    positive(&format!("shape.box.size_m[{i}]"), *v)?;
                }
            }
            Shape::Cylinder { radius_m, height_m } => {
                positive("shape.cylinder.radius_m", radius_m)?;
                positive("shape.cylinder.height_m", height_m)?;
            }
            Shape::Sheet {
                width_m,
                height_m,
                thickness_m,
                bend_radius_m,
            } => {
                positive("shape.sheet.width_m", width_m)?;
                positive("shape.sheet.height_m", height_m)?;
                positive("shape.sheet.thickness_m", thickness_m)?;
                if bend_radius_m != 0.0 {
                    positive("shape.sheet.bend_radius_m", bend_radius_m)?;
                    if width_m > PI * bend_radius_m || thickness_m >= bend_radius_m {
                        return Err(bad(
                            "shape.sheet.bend_radius_m".into(),
                            format!(
                                "{bend_radius_m} m is too tight: needs width ≤ π·radius and \
                                 thickness < radius"
                            ),
                        ));
                    }
                }
            }
            Shape::Bag { size_m, puff_m } => {
                positive("shape.bag.size_m[0]", size_m[0])?;
                positive("shape.bag.size_m[2]", size_m[2])?;
                if !(size_m[1] >= 0.0 && size_m[1].is_finite()) {
                    return Err(bad(
                        "shape.bag.size_m[1]".into(),
                        "seam thickness must be finite and non-negative".into(),
                    ));
                }
                positive("shape.bag.puff_m", puff_m)?;
            }
        }
        let g = self.gloss;
        if !(g.strength >= 0.0 && g.strength.is_finite() && g.exponent >= 1.0) {
            return Err(bad(
                "gloss".into(),
                "needs strength >= 0 and exponent >= 1".into(),
            ));
        }
        if !(self.texels_per_mm >= 1.0 && self.texels_per_mm <= 40.0) {
            return Err(bad(
                "texels_per_mm".into(),
                format!("{} is outside [1, 40]", self.texels_per_mm),
            ));
        }
        colour_ok("colour".into(), &self.colour)?;
        let faces = self.shape.faces();
        for (i, f) in self.faces.iter().enumerate() {
            let Some(size) = self.shape.face_size_mm(&f.face) else {
                return Err(bad(
                    format!("faces[{i}].face"),
                    format!(
                        "{:?} is not a face of this shape (it has {faces:?})",
                        f.face
                    ),
                ));
            };
            if self.faces[..i].iter().any(|g| g.face == f.face) {
                return Err(bad(
                    format!("faces[{i}].face"),
                    format!("{:?} listed twice", f.face),
                ));
            }
            if let Some(c) = &f.colour {
                colour_ok(format!("faces[{i}].colour"), c)?;
            }
            for (j, a) in f.artwork.iter().enumerate() {
                let field = |name: &str| format!("faces[{i}].artwork[{j}].{name}");
                match a {
                    Artwork::Rect {
                        at_mm,
                        size_mm,
                        rotation_deg,
                        colour,
                    } => {
                        positive(&field("size_mm[0]"), size_mm[0])?;
                        positive(&field("size_mm[1]"), size_mm[1])?;
                        if !(at_mm.iter().all(|v| v.is_finite()) && rotation_deg.is_finite()) {
                            return Err(bad(field("at_mm"), "must be finite".into()));
                        }
                        colour_ok(field("colour"), colour)?;
                    }
                    Artwork::Ellipse {
                        centre_mm,
                        radii_mm,
                        colour,
                    } => {
                        positive(&field("radii_mm[0]"), radii_mm[0])?;
                        positive(&field("radii_mm[1]"), radii_mm[1])?;
                        if !centre_mm.iter().all(|v| v.is_finite()) {
                            return Err(bad(field("centre_mm"), "must be finite".into()));
                        }
                        colour_ok(field("colour"), colour)?;
                    }
                    Artwork::Stripes {
                        angle_deg,
                        width_mm,
                        period_mm,
                        offset_mm,
                        colour,
                    } => {
                        positive(&field("width_mm"), *width_mm)?;
                        positive(&field("period_mm"), *period_mm)?;
                        if !(period_mm > width_mm) {
                            return Err(bad(
                                field("period_mm"),
                                "must exceed width_mm (stripes would fill the face)".into(),
                            ));
                        }
                        if !(angle_deg.is_finite() && offset_mm.is_finite()) {
                            return Err(bad(field("angle_deg"), "must be finite".into()));
                        }
                        colour_ok(field("colour"), colour)?;
                    }
                }
            }
            for (j, l) in f.text.iter().enumerate() {
                let field = |name: &str| format!("faces[{i}].text[{j}].{name}");
                positive(&field("size_mm"), l.size_mm)?;
                colour_ok(field("colour"), &l.colour)?;
                if !(l.at_mm.iter().all(|v| v.is_finite()) && l.rotation_deg.is_finite()) {
                    return Err(bad(field("at_mm"), "must be finite".into()));
                }
                if l.text.trim().is_empty() || l.text.contains(['\n', '\r', '\t']) {
                    return Err(bad(
                        field("text"),
                        "must be one non-empty line (no tabs or newlines)".into(),
                    ));
                }
                let layout = LineLayout::new(l).map_err(|reason| bad(field("text"), reason))?;
                let (lo, hi) = layout.ink_bounds_mm();
                const TOL: f32 = 0.01; // mm
                if lo.x < -TOL || lo.y < -TOL || hi.x > size[0] + TOL || hi.y > size[1] + TOL {
                    return Err(bad(
                        field("at_mm"),
                        format!(
                            "{:?} runs off the face: its ink spans x {:.1}..{:.1} mm, \
                             y {:.1}..{:.1} mm on a {:.1} x {:.1} mm face",
                            l.text, lo.x, hi.x, lo.y, hi.y, size[0], size[1]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Builds the textured meshes: validates, rasterises every face and
    /// tessellates the shape.
    ///
    /// # Errors
    /// As [`ObjectSpec::validate`].
    pub fn build(&self) -> Result<PrintedObject, SimError> {
        self.validate()?;
        let mut parts = Vec::new();
        let mut names = Vec::new();
        let plain = Arc::new(Texture::uniform(Vec3::from(self.colour)));
        for face in self.shape.faces() {
            let tex = self.face_texture(face)?;
            for mesh in self.shape.face_meshes(face, tex) {
                parts.push(mesh?);
                names.push((*face).to_owned());
            }
        }
        for mesh in self.shape.edge_meshes(plain) {
            parts.push(mesh?);
            names.push("edge".into());
        }
        Ok(PrintedObject {
            spec: self.clone(),
            parts,
            names,
        })
    }

    /// The texture of face `name`: the object's colour if it is not listed.
    fn face_texture(&self, name: &str) -> Result<Arc<Texture>, SimError> {
        let Some(f) = self.faces.iter().find(|f| f.face == name) else {
            return Ok(Arc::new(Texture::uniform(Vec3::from(self.colour))));
        };
        let [w_mm, h_mm] = self.shape.face_size_mm(name).unwrap_or([1.0, 1.0]);
        let mut density = self.texels_per_mm;
        let area = w_mm * h_mm * density * density;
        if area > MAX_FACE_TEXELS as f32 {
            density *= (MAX_FACE_TEXELS as f32 / area).sqrt();
        }
        let (w, h) = (
            ((w_mm * density).ceil() as usize).max(1),
            ((h_mm * density).ceil() as usize).max(1),
        );
        let mut canvas = Canvas {
            w,
            h,
            scale: Vec2::new(w as f32 / w_mm, h as f32 / h_mm),
            rgb: Vec::with_capacity(3 * w * h),
        };
        let bg = rgb8(f.colour.unwrap_or(self.colour));
        for _ in 0..w * h {
            canvas.rgb.extend_from_slice(&bg);
        }
        for a in &f.artwork {
            canvas.paint(a);
        }
        for l in &f.text {
            let layout = LineLayout::new(l).map_err(|reason| SimError::ObjectSpec {
                file: PathBuf::from("<memory>"),
                field: format!("faces[{name}].text"),
                reason,
            })?;
            canvas.print(&layout, l.colour);
        }
        Texture::from_rgb8(w as u32, h as u32, canvas.rgb).map(Arc::new)
    }
}

fn rgb8(c: [f32; 3]) -> [u8; 3] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
}

impl Shape {
    /// Names of this shape's faces.
    pub fn faces(&self) -> &'static [&'static str] {
        match self {
            Shape::Box { .. } => &["+x", "-x", "+y", "-y", "+z", "-z"],
            Shape::Cylinder { .. } => &["side", "top", "bottom"],
            Shape::Sheet { .. } | Shape::Bag { .. } => &["front", "back"],
        }
    }

    /// Width and height of face `name` in face coordinates, mm, or `None`
    /// if the shape has no such face.
    pub fn face_size_mm(&self, name: &str) -> Option<[f32; 2]> {
        let mm = |v: f32| v * 1000.0;
        Some(match (self, name) {
            (Shape::Box { size_m: [x, y, z] }, _) => match name {
                "+x" | "-x" => [mm(*y), mm(*z)],
                "+y" | "-y" => [mm(*x), mm(*z)],
                "+z" | "-z" => [mm(*x), mm(*y)],
                _ => return None,
            },
            (Shape::Cylinder { radius_m, height_m }, "side") => [mm(TAU * radius_m), mm(*height_m)],
            (Shape::Cylinder { radius_m, .. }, "top" | "bottom") => {
                [mm(2.0 * radius_m), mm(2.0 * radius_m)]
            }
            (
                Shape::Sheet {
                    width_m, height_m, ..
                },
                "front" | "back",
            ) => [mm(*width_m), mm(*height_m)],
            (Shape::Bag { size_m, .. }, "front" | "back") => [mm(size_m[0]), mm(size_m[2])],
            _ => return None,
        })
    }

    /// The meshes showing face `name` (object frame), with UVs into `tex`.
    fn face_meshes(&self, name: &str, tex: Arc<Texture>) -> Vec<Result<TexturedMesh, SimError>> {
        let [w_mm, h_mm] = self.face_size_mm(name).unwrap_or([1.0, 1.0]);
        let to_uv = |mm: Vec2| [mm.x / w_mm, mm.y / h_mm];
        match *self {
            Shape::Box { size_m } => {
                let h = Vec3::from(size_m) * 0.5;
                let (n, right, down) = match name {
                    "+x" => (Vec3::X, Vec3::Y, Vec3::NEG_Z),
                    "-x" => (Vec3::NEG_X, Vec3::NEG_Y, Vec3::NEG_Z),
                    "+y" => (Vec3::Y, Vec3::NEG_X, Vec3::NEG_Z),
                    "-y" => (Vec3::NEG_Y, Vec3::X, Vec3::NEG_Z),
                    "+z" => (Vec3::Z, Vec3::X, Vec3::NEG_Y),
                    _ => (Vec3::NEG_Z, Vec3::NEG_X, Vec3::NEG_Y),
                };
                let (w, hh) = (w_mm * 1e-3, h_mm * 1e-3);
                let centre = n * h;
                vec![patch(1, 1, tex, |u, v| {
                    let p = centre + right * (u - 0.5) * w + down * (v - 0.5) * hh;
                    (p, [u, v], n)
                })]
            }
            Shape::Cylinder {
                radius_m: r,
                height_m,
            } => {
                let hz = 0.5 * height_m;
                let n = CYLINDER_SEGMENTS;
                match name {
                    "side" => vec![patch(n, 1, tex, |u, v| {
                        let a = 0.5 * PI + TAU * u;
                        let radial = Vec3::new(a.cos(), a.sin(), 0.0);
                        (radial * r + Vec3::Z * (hz - v * height_m), [u, v], radial)
                    })],
                    _ => {
                        let (z, out) = if name == "top" {
                            (hz, Vec3::Z)
                        } else {
                            (-hz, Vec3::NEG_Z)
                        };
                        vec![patch(n, 1, tex, |u, v| {
                            let a = TAU * u;
                            let rho = r * (1.0 - v);
                            let p = Vec3::new(rho * a.cos(), rho * a.sin(), z);
                            // Face x along +x (top) or −x (bottom), y down = −y.
                            let fx = if out.z > 0.0 { p.x + r } else { r - p.x };
                            let mm = Vec2::new(fx, r - p.y) * 1000.0;
                            (p, to_uv(mm), out)
                        })]
                    }
                }
            }
            Shape::Sheet {
                width_m,
                height_m,
                thickness_m,
                bend_radius_m,
            } => {
                let sheet = SheetGeom::new(width_m, bend_radius_m);
                let ht = 0.5 * thickness_m;
                let front = name == "front";
                vec![patch(sheet.segments, 1, tex, |u, v| {
                    // Face x runs along +s on the front, −s on the back.
                    let s = if front { u - 0.5 } else { 0.5 - u } * width_m;
                    let (m, n) = sheet.at(s);
                    let z = 0.5 * height_m - v * height_m;
                    let (off, out) = if front { (ht, n) } else { (-ht, -n) };
                    (m + n * off + Vec3::Z * z, [u, v], out)
                })]
            }
            Shape::Bag { size_m, puff_m } => {
                let [x, y, z] = size_m;
                let front = name == "front";
                vec![patch(24, 24, tex, |u, v| {
                    let bump = (1.0 - (2.0 * u - 1.0).powi(2)) * (1.0 - (2.0 * v - 1.0).powi(2));
                    let depth = 0.5 * y + puff_m * bump;
                    let px = if front { u - 0.5 } else { 0.5 - u } * x;
                    let p = Vec3::new(px, if front { -depth } else { depth }, 0.5 * z - v * z);
                    (p, [u, v], if front { Vec3::NEG_Y } else { Vec3::Y })
                })]
            }
        }
    }

    /// Untextured edge strips (object colour): the four edges of a sheet,
    /// the seams of a bag thicker than zero.
    fn edge_meshes(&self, tex: Arc<Texture>) -> Vec<Result<TexturedMesh, SimError>> {
        match *self {
            Shape::Sheet {
                width_m,
                height_m,
                thickness_m,
                bend_radius_m,
            } => {
                let sheet = SheetGeom::new(width_m, bend_radius_m);
                let (ht, hz) = (0.5 * thickness_m, 0.5 * height_m);
                let mut out = Vec::new();
                // Top and bottom edges: along s, across the thickness.
                for zs in [hz, -hz] {
                    out.push(patch(sheet.segments, 1, tex.clone(), |u, v| {
                        let (m, n) = sheet.at((u - 0.5) * width_m);
                        let p = m + n * (ht - 2.0 * ht * v) + Vec3::Z * zs;
                        (p, [0.5, 0.5], Vec3::Z * zs.signum())
                    }));
                }
                // Left and right edges: across the thickness, along z.
                for side in [-0.5f32, 0.5] {
                    let (m, n) = sheet.at(side * width_m);
                    let t = sheet.tangent(side * width_m) * side.signum();
                    out.push(patch(1, 1, tex.clone(), |u, v| {
                        let p = m + n * (ht - 2.0 * ht * u) + Vec3::Z * (hz - 2.0 * hz * v);
                        (p, [0.5, 0.5], t)
                    }));
                }
                out
            }
            Shape::Bag { size_m, .. } if size_m[1] > 0.0 => {
                let [x, y, z] = size_m.map(|v| 0.5 * v);
                let mut out = Vec::new();
                for (a, b, out_dir) in [
                    (Vec3::new(-x, 0.0, z), Vec3::new(x, 0.0, z), Vec3::Z),
                    (Vec3::new(-x, 0.0, -z), Vec3::new(x, 0.0, -z), Vec3::NEG_Z),
                    (Vec3::new(-x, 0.0, -z), Vec3::new(-x, 0.0, z), Vec3::NEG_X),
                    (Vec3::new(x, 0.0, -z), Vec3::new(x, 0.0, z), Vec3::X),
                ] {
                    out.push(patch(1, 1, tex.clone(), |u, v| {
                        let p = a.lerp(b, u) + Vec3::Y * (y - 2.0 * y * v);
                        (p, [0.5, 0.5], out_dir)
                    }));
                }
                out
            }
            _ => Vec::new(),
        }
    }
}

/// The mid surface of a sheet: arc length `s` from its centre line maps to
/// a point on a circle of the bend radius (or a straight line).
struct SheetGeom {
    radius: f32,
    segments: usize,
}

impl SheetGeom {
    fn new(width: f32, radius: f32) -> Self {
        let segments = if radius > 0.0 {
            // About 3° of bend per segment.
            ((width / radius).to_degrees() / 3.0)
                .ceil()
                .clamp(4.0, 64.0) as usize
        } else {
            1
        };
        Self { radius, segments }
    }

    /// Mid-surface point and outward front normal at arc length `s`.
    fn at(&self, s: f32) -> (Vec3, Vec3) {
        if self.radius > 0.0 {
            let (sn, cs) = (s / self.radius).sin_cos();
            (
                Vec3::new(self.radius * sn, self.radius * (1.0 - cs), 0.0),
                Vec3::new(sn, -cs, 0.0),
            )
        } else {
            (Vec3::new(s, 0.0, 0.0), Vec3::NEG_Y)
        }
    }

    /// Unit tangent along increasing `s`.
    fn tangent(&self, s: f32) -> Vec3 {
        if self.radius > 0.0 {
            let (sn, cs) = (s / self.radius).sin_cos();
            Vec3::new(cs, sn, 0.0)
        } else {
            Vec3::X
        }
    }
}

/// A `nu` x `nv` grid patch: `f(u, v)` gives a vertex position, its
/// texture coordinates and the outward direction there (to wind each
/// triangle counter-clockwise seen from outside; the smooth normals come
/// from the triangles).
fn patch(
    nu: usize,
    nv: usize,
    tex: Arc<Texture>,
    f: impl Fn(f32, f32) -> (Vec3, [f32; 2], Vec3),
) -> Result<TexturedMesh, SimError> {
    let mut mesh = TriMesh {
        closed: true,
        ..Default::default()
    };
    let mut uv = Vec::new();
    let mut outward = Vec::new();
    for j in 0..=nv {
        for i in 0..=nu {
            let (p, t, o) = f(i as f32 / nu as f32, j as f32 / nv as f32);
            mesh.positions.push(p);
            uv.push(t);
            outward.push(o);
        }
    }
    let at = |i: usize, j: usize| (j * (nu + 1) + i) as u32;
    for j in 0..nv {
        for i in 0..nu {
            let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
            for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                let [a, b, c] = tri.map(|k| mesh.positions[k as usize]);
                let n = (b - a).cross(c - a);
                if n.length_squared() < 1e-20 {
                    continue; // degenerate (the centre of a disc)
                }
                let out: Vec3 = tri.iter().map(|&k| outward[k as usize]).sum();
                mesh.triangles.push(if n.dot(out) >= 0.0 {
                    tri
                } else {
                    [tri[0], tri[2], tri[1]]
                });
            }
        }
    }
    TexturedMesh::new(mesh, uv, None, tex)
}

/// A text line laid out along its baseline: glyphs with their pen
/// positions (font units), and the map from font units to face mm.
struct LineLayout {
    font: FontRef<'static>,
    glyphs: Vec<(GlyphId, f32)>,
    /// mm per font unit.
    scale: f32,
    /// Anchor, face mm, shifted for the alignment.
    origin: Vec2,
    /// Unit vector along the baseline, face coordinates.
    dir: Vec2,
    /// Unit vector towards the glyphs' tops, face coordinates.
    up: Vec2,
}

impl LineLayout {
    fn new(line: &TextLine) -> Result<Self, String> {
        let font = line.font.face()?;
        let cap = font
            .outline(font.glyph_id('H'))
            .map(|o| o.bounds.min.y)
            .filter(|&c| c > 0.0)
            .unwrap_or(0.7 * font.height_unscaled());
        let scale = line.size_mm / cap;
        let mut glyphs = Vec::new();
        let mut pen = 0.0;
        let mut prev: Option<GlyphId> = None;
        for c in line.text.chars() {
            let id = font.glyph_id(c);
            if id.0 == 0 && !c.is_whitespace() {
                return Err(format!(
                    "font {:?} has no glyph for {c:?} in {:?}",
                    line.font, line.text
                ));
            }
            if let Some(p) = prev {
                pen += font.kern_unscaled(p, id);
            }
            glyphs.push((id, pen));
            pen += font.h_advance_unscaled(id);
            prev = Some(id);
        }
        let width = pen;
        let shift = match line.align {
            Align::Left => 0.0,
            Align::Centre => 0.5 * width,
            Align::Right => width,
        };
        let (sn, cs) = line.rotation_deg.to_radians().sin_cos();
        let dir = Vec2::new(cs, sn);
        let up = Vec2::new(sn, -cs);
        Ok(Self {
            font,
            glyphs,
            scale,
            origin: Vec2::from(line.at_mm) - dir * shift * scale,
            dir,
            up,
        })
    }

    /// Face mm of a point in font units relative to the line's start.
    fn to_face(&self, x: f32, y: f32) -> Vec2 {
        self.origin + (self.dir * x + self.up * y) * self.scale
    }

    /// Axis-aligned bounds of the ink on the face, mm.
    fn ink_bounds_mm(&self) -> (Vec2, Vec2) {
        let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
        for &(id, pen) in &self.glyphs {
            if let Some(o) = self.font.outline(id) {
                let b = o.bounds; // min = (x_min, y_max), max = (x_max, y_min)
                for (x, y) in [
                    (b.min.x, b.min.y),
                    (b.max.x, b.min.y),
                    (b.min.x, b.max.y),
                    (b.max.x, b.max.y),
                ] {
                    let p = self.to_face(pen + x, y);
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
        }
        if lo.x > hi.x {
            (self.origin, self.origin)
        } else {
            (lo, hi)
        }
    }
}

/// A face's RGB8 image while it is painted.
struct Canvas {
    w: usize,
    h: usize,
    /// Texels per mm along x and y.
    scale: Vec2,
    rgb: Vec<u8>,
}

impl Canvas {
    fn blend(&mut self, x: usize, y: usize, colour: [u8; 3], alpha: f32) {
        let a = alpha.clamp(0.0, 1.0);
        if a <= 0.0 {
            return;
        }
        let i = 3 * (y * self.w + x);
        for (c, &t) in self.rgb[i..i + 3].iter_mut().zip(&colour) {
            *c = (*c as f32 + (t as f32 - *c as f32) * a + 0.5) as u8;
        }
    }

    /// Texel range covering face-mm bounds `lo..hi` (plus one texel),
    /// clipped to the canvas.
    fn texel_range(&self, lo: Vec2, hi: Vec2) -> Option<[usize; 4]> {
        let a = (lo * self.scale).floor() - Vec2::ONE;
        let b = (hi * self.scale).ceil() + Vec2::ONE;
        let x0 = a.x.max(0.0) as usize;
        let y0 = a.y.max(0.0) as usize;
        let x1 = (b.x.min(self.w as f32)).max(0.0) as usize;
        let y1 = (b.y.min(self.h as f32)).max(0.0) as usize;
        (x0 < x1 && y0 < y1).then_some([x0, y0, x1, y1])
    }

    /// Paints a shape by its signed distance (mm, negative inside):
    /// coverage of each texel is `½ − d` in texels, clamped.
    fn fill_sdf(&mut self, lo: Vec2, hi: Vec2, colour: [f32; 3], sdf: impl Fn(Vec2) -> f32) {
        let Some([x0, y0, x1, y1]) = self.texel_range(lo, hi) else {
            return;
        };
        let c = rgb8(colour);
        let texel_mm = 1.0 / self.scale.min_element();
        for y in y0..y1 {
            for x in x0..x1 {
                let p = (Vec2::new(x as f32, y as f32) + 0.5) / self.scale;
                let d = sdf(p) / texel_mm;
                self.blend(x, y, c, 0.5 - d);
            }
        }
    }

    fn paint(&mut self, a: &Artwork) {
        let face = Vec2::new(self.w as f32, self.h as f32) / self.scale;
        match *a {
            Artwork::Rect {
                at_mm,
                size_mm,
                rotation_deg,
                colour,
            } => {
                let half = Vec2::from(size_mm) * 0.5;
                let centre = Vec2::from(at_mm) + half;
                let (sn, cs) = rotation_deg.to_radians().sin_cos();
                let reach = Vec2::splat(half.length());
                self.fill_sdf(centre - reach, centre + reach, colour, |p| {
                    let d = p - centre;
                    // Into the rectangle's frame (rotated clockwise on the face).
                    let q = Vec2::new(cs * d.x + sn * d.y, -sn * d.x + cs * d.y);
                    let e = q.abs() - half;
                    e.max(Vec2::ZERO).length() + e.max_element().min(0.0)
                });
            }
            Artwork::Ellipse {
                centre_mm,
                radii_mm,
                colour,
            } => {
                let (c, r) = (Vec2::from(centre_mm), Vec2::from(radii_mm));
                self.fill_sdf(c - r, c + r, colour, |p| {
                    let q = (p - c) / r;
                    let k = q.length();
                    let grad = ((p - c) / (r * r)).length();
                    if grad > 1e-9 {
                        (k - 1.0) * k / grad
                    } else {
                        -r.min_element()
                    }
                });
            }
            Artwork::Stripes {
                angle_deg,
                width_mm,
                period_mm,
                offset_mm,
                colour,
            } => {
                let (sn, cs) = angle_deg.to_radians().sin_cos();
                let across = Vec2::new(-sn, cs);
                self.fill_sdf(Vec2::ZERO, face, colour, |p| {
                    let t = (p.dot(across) - offset_mm) / period_mm;
                    (t - t.round()).abs() * period_mm - 0.5 * width_mm
                });
            }
        }
    }

    /// Rasterises a laid-out line's glyph outlines, transformed to texels,
    /// with exact area coverage.
    fn print(&mut self, line: &LineLayout, colour: [f32; 3]) {
        let c = rgb8(colour);
        for &(id, pen) in &line.glyphs {
            let Some(outline) = line.font.outline(id) else {
                continue; // a space
            };
            let to_texel = |x: f32, y: f32| line.to_face(pen + x, y) * self.scale;
            let b = outline.bounds;
            let corners = [
                to_texel(b.min.x, b.min.y),
                to_texel(b.max.x, b.min.y),
                to_texel(b.min.x, b.max.y),
                to_texel(b.max.x, b.max.y),
            ];
            let lo = corners.iter().fold(Vec2::MAX, |m, p| m.min(*p)).floor();
            let hi = corners.iter().fold(Vec2::MIN, |m, p| m.max(*p)).ceil();
            let (w, h) = ((hi.x - lo.x) as usize + 1, (hi.y - lo.y) as usize + 1);
            if w * h > 64 << 20 {
                continue; // validated sizes never get here
            }
            let mut r = Rasterizer::new(w, h);
            let pt = |p: &ab_glyph::Point| {
                let q = to_texel(p.x, p.y) - lo;
                point(q.x, q.y)
            };
            for curve in &outline.curves {
                match curve {
                    OutlineCurve::Line(a, b) => r.draw_line(pt(a), pt(b)),
                    OutlineCurve::Quad(a, b, c) => r.draw_quad(pt(a), pt(b), pt(c)),
                    OutlineCurve::Cubic(a, b, c, d) => r.draw_cubic(pt(a), pt(b), pt(c), pt(d)),
                }
            }
            let (ox, oy) = (lo.x as i64, lo.y as i64);
            let (cw, ch) = (self.w as i64, self.h as i64);
            r.for_each_pixel_2d(|x, y, alpha| {
                let (tx, ty) = (ox + x as i64, oy + y as i64);
                if tx >= 0 && ty >= 0 && tx < cw && ty < ch {
                    self.blend(tx as usize, ty as usize, c, alpha);
                }
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cereal() -> ObjectSpec {
        ObjectSpec::from_json_str(
            r#"{
              "name": "oats",
              "shape": {"box": {"size_m": [0.19, 0.07, 0.25]}},
              "gloss": {"strength": 0.3, "exponent": 30},
              "faces": [
                {"face": "-y", "colour": [0.95, 0.85, 0.3],
                 "artwork": [
                   {"rect": {"at_mm": [0, 200], "size_mm": [190, 50], "colour": [0.6, 0.1, 0.1]}},
                   {"ellipse": {"centre_mm": [95, 120], "radii_mm": [60, 40], "colour": [1, 1, 1]}},
                   {"stripes": {"width_mm": 2, "period_mm": 10, "colour": [0.8, 0.6, 0.2]}}
                 ],
                 "text": [
                   {"text": "Golden Oats", "font": "sans-bold", "size_mm": 12,
                    "at_mm": [95, 40], "align": "centre"},
                   {"text": "Whole grain porridge", "font": "serif", "size_mm": 4,
                    "at_mm": [20, 225], "colour": [1, 1, 1]}
                 ]},
                {"face": "+x", "text": [
                   {"text": "Ingredients: rolled oats.", "size_mm": 2, "at_mm": [60, 20],
                    "rotation_deg": 180},
                   {"text": "Keep dry", "size_mm": 3, "at_mm": [10, 20], "rotation_deg": 90}
                 ]}
              ]
            }"#,
            Path::new("<test>"),
        )
        .unwrap()
    }

    #[test]
    fn json_round_trips_and_lists_its_words() {
        let spec = cereal();
        let again = ObjectSpec::from_json_str(&spec.to_json(), Path::new("<again>")).unwrap();
        assert_eq!(spec, again);
        assert_eq!(
            spec.ground_truth_text(),
            [
                "Golden",
                "Oats",
                "Whole",
                "grain",
                "porridge",
                "Ingredients",
                "rolled",
                "oats",
                "Keep",
                "dry"
            ]
        );
    }

    fn err_of(json: &str) -> (String, String) {
        match ObjectSpec::from_json_str(json, Path::new("x.json")) {
            Err(SimError::ObjectSpec {
                file,
                field,
                reason,
            }) => {
                assert_eq!(file, Path::new("x.json"));
                (field, reason)
            }
            other => panic!("expected an ObjectSpec error, got {other:?}"),
        }
    }

    #[test]
    fn bad_specs_are_typed_errors_naming_the_field() {
        let base = |face: &str| {
            format!(
                r#"{{"name": "t", "shape": {{"box": {{"size_m": [0.1, 0.05, 0.1]}}}},
                    "faces": [{face}]}}"#
            )
        };
        let (field, reason) = err_of(&base(
            r#"{"face": "-y", "text": [{"text": "Hi", "font": "comic", "size_mm": 5, "at_mm": [5, 20]}]}"#,
        ));
        assert!(field.starts_with("line"), "{field}");
        assert!(reason.contains("comic"), "{reason}");
        let (field, reason) = err_of(&base(
            r#"{"face": "-y", "text": [{"text": "Far too long a line", "size_mm": 8, "at_mm": [5, 20]}]}"#,
        ));
        assert_eq!(field, "faces[0].text[0].at_mm");
        assert!(reason.contains("runs off"), "{reason}");
        let (field, _) = err_of(&base(
            r#"{"face": "-y", "text": [{"text": "Hi", "size_mm": 0, "at_mm": [5, 20]}]}"#,
        ));
        assert_eq!(field, "faces[0].text[0].size_mm");
        let (field, _) = err_of(&base(r#"{"face": "front"}"#));
        assert_eq!(field, "faces[0].face");
        let (field, _) = err_of(&base(r#"{"face": "-y", "colour": [2, 0, 0]}"#));
        assert_eq!(field, "faces[0].colour");
        let (_, reason) = err_of(&base(r#"{"face": "-y", "colur": [1, 0, 0]}"#));
        assert!(reason.contains("unknown field"), "{reason}");
        let (field, _) = err_of(
            r#"{"name": "t", "shape": {"cylinder": {"radius_m": -1, "height_m": 0.1}}, "faces": []}"#,
        );
        assert_eq!(field, "shape.cylinder.radius_m");
        // Upside-down text whose anchor is near the top runs off the top.
        let (field, _) = err_of(&base(
            r#"{"face": "-y", "text": [{"text": "Hi", "size_mm": 5, "at_mm": [50, 2], "rotation_deg": 0}]}"#,
        ));
        assert_eq!(field, "faces[0].text[0].at_mm");
        match ObjectSpec::from_json_file(Path::new("/nonexistent/obj.json")) {
            Err(SimError::ObjectSpec { field, .. }) => assert_eq!(field, "(file)"),
            other => panic!("{other:?}"),
        }
    }

    /// Fraction of dark texels (all channels below 90) in a face-mm box.
    fn ink_fraction(tex: &Texture, spec: &ObjectSpec, face: &str, lo: Vec2, hi: Vec2) -> f32 {
        let [w_mm, h_mm] = spec.shape.face_size_mm(face).unwrap();
        let s = Vec2::new(tex.width() as f32 / w_mm, tex.height() as f32 / h_mm);
        let (a, b) = ((lo * s).as_uvec2(), (hi * s).as_uvec2());
        let (mut dark, mut n) = (0, 0);
        for y in a.y..b.y {
            for x in a.x..b.x {
                n += 1;
                dark += tex.texel(x, y).iter().all(|&c| c < 90) as u32;
            }
        }
        dark as f32 / n as f32
    }

    #[test]
    fn text_is_inked_where_its_line_is_and_nowhere_else() {
        let spec = cereal();
        let obj = spec.build().unwrap();
        let front = obj.face("-y").unwrap().texture().clone();
        assert_eq!(front.width(), 1900);
        // "Golden Oats", 12 mm caps centred on x = 95 mm with its baseline
        // at y = 40: ink between y = 28 and 40.
        let on = ink_fraction(
            &front,
            &spec,
            "-y",
            Vec2::new(40.0, 29.0),
            Vec2::new(150.0, 39.5),
        );
        assert!(on > 0.15, "{on}");
        let above = ink_fraction(
            &front,
            &spec,
            "-y",
            Vec2::new(40.0, 5.0),
            Vec2::new(150.0, 25.0),
        );
        assert_eq!(above, 0.0);
        // The side face: a sideways line at x = 10 going down from y = 20
        // (glyph tops towards +x: ink in x 10..13), an upside-down line
        // whose ink hangs below its baseline at y = 20 (y 20..22),
        // extending to the left of x = 60.
        let side = obj.face("+x").unwrap().texture().clone();
        let sideways = ink_fraction(
            &side,
            &spec,
            "+x",
            Vec2::new(10.2, 21.0),
            Vec2::new(12.8, 40.0),
        );
        assert!(sideways > 0.1, "{sideways}");
        let upside = ink_fraction(
            &side,
            &spec,
            "+x",
            Vec2::new(25.0, 20.2),
            Vec2::new(59.0, 21.8),
        );
        assert!(upside > 0.1, "{upside}");
        let blank = ink_fraction(
            &side,
            &spec,
            "+x",
            Vec2::new(20.0, 40.0),
            Vec2::new(60.0, 200.0),
        );
        assert_eq!(blank, 0.0);
        // Artwork: the red band at the bottom, the white ellipse.
        assert_eq!(front.texel(950, 2450), [153, 26, 26]);
        assert_eq!(front.texel(950, 1450), [255, 255, 255]);
    }

    #[test]
    fn every_shape_builds_closed_outward_meshes() {
        let shapes = [
            Shape::Box {
                size_m: [0.1, 0.2, 0.3],
            },
            Shape::Cylinder {
                radius_m: 0.04,
                height_m: 0.12,
            },
            Shape::Sheet {
                width_m: 0.2,
                height_m: 0.28,
                thickness_m: 0.004,
                bend_radius_m: 0.0,
            },
            Shape::Bag {
                size_m: [0.2, 0.01, 0.3],
                puff_m: 0.03,
            },
        ];
        for shape in shapes {
            let spec = ObjectSpec {
                name: "t".into(),
                shape: shape.clone(),
                gloss: Gloss::MATTE,
                colour: default_colour(),
                texels_per_mm: 1.0,
                faces: Vec::new(),
            };
            let obj = spec.build().unwrap();
            let m = obj.mesh();
            assert!(!m.triangles.is_empty());
            // Convex (or nearly): every triangle faces away from the centre.
            for t in &m.triangles {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                let n = (b - a).cross(c - a);
                assert!(n.dot((a + b + c) / 3.0) > 0.0, "{shape:?}: inward triangle");
            }
            // Texture coordinates stay in [0, 1].
            for p in obj.parts() {
                assert!(
                    p.uv()
                        .iter()
                        .flatten()
                        .all(|v| (-1e-6..=1.0 + 1e-6).contains(v))
                );
            }
        }
        // No face is mirrored: face x (texture u) and face y (texture v)
        // seen from outside are right and down, so ∂p/∂u × ∂p/∂v points
        // into the object, against the outward triangle normal.
        for shape in [
            Shape::Box {
                size_m: [0.1, 0.2, 0.3],
            },
            Shape::Cylinder {
                radius_m: 0.04,
                height_m: 0.12,
            },
            Shape::Sheet {
                width_m: 0.2,
                height_m: 0.28,
                thickness_m: 0.004,
                bend_radius_m: 0.2,
            },
            Shape::Bag {
                size_m: [0.2, 0.0, 0.3],
                puff_m: 0.03,
            },
        ] {
            let spec = ObjectSpec {
                name: "t".into(),
                shape: shape.clone(),
                gloss: Gloss::MATTE,
                colour: default_colour(),
                texels_per_mm: 1.0,
                faces: Vec::new(),
            };
            let obj = spec.build().unwrap();
            for (part, name) in obj.parts().iter().zip(obj.part_names()) {
                if name == "edge" {
                    continue;
                }
                let (m, uv) = (part.mesh(), part.uv());
                let mut checked = 0;
                for t in &m.triangles {
                    let [p0, p1, p2] = t.map(|i| m.positions[i as usize]);
                    let [u0, u1, u2] = t.map(|i| Vec2::from(uv[i as usize]));
                    let (e1, e2, d1, d2) = (p1 - p0, p2 - p0, u1 - u0, u2 - u0);
                    let det = d1.x * d2.y - d2.x * d1.y;
                    if det.abs() < 1e-9 {
                        continue;
                    }
                    let pu = (e1 * d2.y - e2 * d1.y) / det;
                    let pv = (e2 * d1.x - e1 * d2.x) / det;
                    let outward = e1.cross(e2);
                    assert!(
                        pu.cross(pv).dot(outward) < 0.0,
                        "{shape:?} {name}: mirrored"
                    );
                    checked += 1;
                }
                assert!(checked > 0, "{shape:?} {name}");
            }
        }
        // A bent sheet: the front's normals face −y at its middle and turn
        // towards ±x at its edges.
        let spec = ObjectSpec {
            name: "mag".into(),
            shape: Shape::Sheet {
                width_m: 0.2,
                height_m: 0.28,
                thickness_m: 0.004,
                bend_radius_m: 0.15,
            },
            gloss: Gloss::MATTE,
            colour: default_colour(),
            texels_per_mm: 1.0,
            faces: Vec::new(),
        };
        let obj = spec.build().unwrap();
        let front = obj.face("front").unwrap();
        let n: Vec<Vec3> = front.normals().to_vec();
        let uv = front.uv();
        let mid = (0..n.len())
            .find(|&i| (uv[i][0] - 0.5).abs() < 1e-3)
            .unwrap();
        assert!(n[mid].y < -0.99, "{}", n[mid]);
        let left = (0..n.len()).find(|&i| uv[i][0] < 1e-3).unwrap();
        assert!(n[left].x < -0.5, "{}", n[left]);
    }
}
