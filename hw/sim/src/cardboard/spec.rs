//! What a flat-pack box is: its outline, true hinges, decoy lines, colours
//! and mechanical constants ([`BoxSpec`]), loadable from JSON and validated
//! with typed errors ([`BoxSpecError`]).
//!
//! # Card frame
//!
//! Every coordinate of a spec is in the *card frame*: the plane of the
//! flattened card, metres, z out of the printed (front) side, which lies up
//! on the table. The outline may be given in either winding and need not be
//! centred (the simulator keeps the spec's coordinates; the thesis' model of
//! 6.4.1, centred and clockwise, is the estimator's business).

use std::path::Path;

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::geometry::{
    point_in_polygon, point_segment_distance, polygon_area, segments_intersect_properly,
};

/// Shortest hinge or decoy line accepted, metres.
pub const MIN_LINE_LENGTH: f64 = 0.01;
/// Largest distance between a hinge end and the outline, metres (ends are
/// then snapped onto the outline).
pub const ON_OUTLINE_TOLERANCE: f64 = 1e-4;

/// A true hinge: a straight crease from one point of the outline to another
/// (thesis 6.4.1, the set H of hinges). The card bends only here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HingeSpec {
    /// First end on the outline, card frame (x, y), metres.
    pub a: [f64; 2],
    /// Second end on the outline, card frame (x, y), metres.
    pub b: [f64; 2],
}

/// What a decoy line is, for documentation and default looks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DecoyKind {
    /// A straight rule of the artwork (a band border, a panel frame).
    #[default]
    Printed,
    /// An internal cut edge the outline cannot reveal (thesis 6.5,
    /// Fig. 6.9): drawn as a dark hairline; the card does not separate there
    /// in the simulation.
    Cut,
}

/// A straight line that is seen on the printed side but is **not** a hinge:
/// an artwork rule or an internal cut. A hinge proposer that looks for
/// straight lines inside the outline finds these too (thesis 6.4.4.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecoyLine {
    /// First end, card frame (x, y), metres; inside the outline.
    pub a: [f64; 2],
    /// Second end, card frame (x, y), metres; inside the outline.
    pub b: [f64; 2],
    /// Printed rule or cut.
    #[serde(default)]
    pub kind: DecoyKind,
    /// Full width of the line, metres. Default 2.5 mm (printed), 1.0 mm (cut).
    #[serde(default)]
    pub width: Option<f64>,
    /// Reflectance at the line relative to the card, in `[0, 2]` (below 1
    /// darker). Default 0.45 (printed), 0.30 (cut).
    #[serde(default)]
    pub reflectance: Option<f64>,
}

impl DecoyLine {
    /// Full width, metres, with the kind's default.
    pub fn width_or_default(&self) -> f64 {
        self.width.unwrap_or(match self.kind {
            DecoyKind::Printed => 0.0025,
            DecoyKind::Cut => 0.0010,
        })
    }

    /// Reflectance ratio, with the kind's default.
    pub fn reflectance_or_default(&self) -> f64 {
        self.reflectance.unwrap_or(match self.kind {
            DecoyKind::Printed => 0.45,
            DecoyKind::Cut => 0.30,
        })
    }
}

/// How a crease looks: a line a few millimetres wide, slightly darker (or
/// lighter) than the card, on both sides (thesis 6.4.4.1: hinges "could be
/// detected using visual cues such as looking for lines").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CreaseLook {
    /// Full width of the crease line, metres (default 3 mm).
    pub width: f64,
    /// Reflectance at the crease on the printed side, relative to the card
    /// (default 0.75: a shadowed groove).
    pub front_reflectance: f64,
    /// Reflectance at the crease on the back (default 0.85).
    pub back_reflectance: f64,
}

impl Default for CreaseLook {
    fn default() -> Self {
        Self {
            width: 0.003,
            front_reflectance: 0.75,
            back_reflectance: 0.85,
        }
    }
}

/// A flat-pack cardboard box (thesis 6.4.1, 6.5): outline, true hinges,
/// decoy lines, colours and mechanics.
///
/// ```
/// use amb_sim::cardboard::BoxSpec;
/// let b = BoxSpec::box_b();
/// b.validate()?;
/// assert_eq!(b.hinges.len(), 3);
/// let json = b.to_json()?;
/// assert_eq!(BoxSpec::from_json_str(&json)?, b);
/// # Ok::<(), amb_sim::cardboard::BoxSpecError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Name for reports.
    #[serde(default)]
    pub name: String,
    /// Outline polygon, card frame (x, y), metres: simple, at least 3
    /// vertices, either winding, not closed (the last vertex is not the
    /// first repeated).
    pub outline: Vec<[f64; 2]>,
    /// True hinges: ends on the outline, inside it, not crossing each other
    /// (they may share ends). `L` hinges cut the card into `L + 1` faces.
    #[serde(default)]
    pub hinges: Vec<HingeSpec>,
    /// Straight lines that are not hinges (printed rules, internal cuts).
    #[serde(default)]
    pub decoys: Vec<DecoyLine>,
    /// Linear RGB albedo of the printed (front, up) side, each in `[0, 1]`.
    pub front_colour: [f64; 3],
    /// Linear RGB albedo of the back (unprinted) side, each in `[0, 1]`.
    pub back_colour: [f64; 3],
    /// Seed of the card's procedural texture offset.
    #[serde(default)]
    pub texture_seed: u32,
    /// Crease appearance.
    #[serde(default)]
    pub crease: CreaseLook,
    /// Torsional stiffness of every crease, N·m/rad (default 0.05: a
    /// cereal-box crease pushes back about 0.08 N·m at 90°).
    #[serde(default = "default_crease_stiffness")]
    pub crease_stiffness: f64,
    /// Bending stiffness of the card where it has no hinge, as a linear
    /// spring at the test finger's contact, N/m (default 1200; see
    /// `docs/SIMULATOR.md`, "The cardboard world").
    #[serde(default = "default_card_stiffness")]
    pub card_stiffness: f64,
    /// Mass per area, kg/m² (default 0.35: 350 g/m² folding boxboard).
    #[serde(default = "default_areal_mass")]
    pub areal_mass: f64,
}

fn default_crease_stiffness() -> f64 {
    0.05
}
fn default_card_stiffness() -> f64 {
    1200.0
}
fn default_areal_mass() -> f64 {
    0.35
}

/// Why a [`BoxSpec`] was rejected. Indices count from 0.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BoxSpecError {
    /// The JSON could not be read or parsed.
    #[error("box spec {source_name}: {reason}")]
    Json {
        /// File name or `<string>`.
        source_name: String,
        /// What the reader or parser said.
        reason: String,
    },
    /// Fewer than 3 outline vertices.
    #[error("outline has {count} vertices, needs at least 3")]
    TooFewVertices {
        /// Number given.
        count: usize,
    },
    /// A number is NaN or infinite.
    #[error("{field} is not finite")]
    NotFinite {
        /// Which field (e.g. `outline[3]`).
        field: String,
    },
    /// Two consecutive outline vertices coincide.
    #[error("outline vertices {index} and the next coincide")]
    RepeatedVertex {
        /// First of the two.
        index: usize,
    },
    /// Two outline edges cross or touch away from their shared vertex.
    #[error("outline edges {a} and {b} intersect: the outline is not simple")]
    SelfIntersecting {
        /// First edge (from vertex `a` to `a + 1`).
        a: usize,
        /// Second edge.
        b: usize,
    },
    /// The outline encloses no area.
    #[error("outline has zero area")]
    ZeroArea,
    /// A hinge end is not on the outline.
    #[error("hinge {hinge} end {end} is {distance} m from the outline")]
    HingeEndOffOutline {
        /// Hinge index.
        hinge: usize,
        /// 0 for `a`, 1 for `b`.
        end: usize,
        /// Distance to the outline, metres.
        distance: f64,
    },
    /// A hinge (or decoy) is shorter than [`MIN_LINE_LENGTH`].
    #[error("{what} {index} is {length} m long, shorter than the minimum")]
    TooShort {
        /// `"hinge"` or `"decoy"`.
        what: &'static str,
        /// Index.
        index: usize,
        /// Length, metres.
        length: f64,
    },
    /// A hinge leaves the outline, or runs along it.
    #[error("hinge {hinge} is not inside the outline")]
    HingeOutside {
        /// Hinge index.
        hinge: usize,
    },
    /// Two hinges cross (or overlap).
    #[error("hinges {a} and {b} cross")]
    HingesCross {
        /// First hinge.
        a: usize,
        /// Second hinge.
        b: usize,
    },
    /// A decoy line is not inside the outline.
    #[error("decoy {decoy} is not inside the outline")]
    DecoyOutside {
        /// Decoy index.
        decoy: usize,
    },
    /// A colour, width, reflectance or mechanical constant is out of range.
    #[error("{field} = {value} is out of range ({expected})")]
    OutOfRange {
        /// Which field.
        field: String,
        /// The value.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
}

impl BoxSpec {
    /// Reads and validates a spec from JSON text.
    pub fn from_json_str(text: &str) -> Result<Self, BoxSpecError> {
        Self::parse(text, "<string>")
    }

    /// Reads and validates a spec from a JSON file.
    pub fn from_json_file(path: &Path) -> Result<Self, BoxSpecError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| BoxSpecError::Json {
            source_name: name.clone(),
            reason: e.to_string(),
        })?;
        Self::parse(&text, &name)
    }

    fn parse(text: &str, name: &str) -> Result<Self, BoxSpecError> {
        let spec: Self = serde_json::from_str(text).map_err(|e| BoxSpecError::Json {
            source_name: name.to_owned(),
            reason: e.to_string(),
        })?;
        spec.validate()?;
        Ok(spec)
    }

    /// The spec as pretty-printed JSON.
    pub fn to_json(&self) -> Result<String, BoxSpecError> {
        serde_json::to_string_pretty(self).map_err(|e| BoxSpecError::Json {
            source_name: "<serialise>".into(),
            reason: e.to_string(),
        })
    }

    /// Outline vertices as vectors (card frame, metres).
    pub fn outline_points(&self) -> Vec<DVec2> {
        self.outline.iter().map(|&p| DVec2::from_array(p)).collect()
    }

    /// Area of the outline, m².
    pub fn area(&self) -> f64 {
        polygon_area(&self.outline_points()).abs()
    }

    /// Checks everything [`BoxSpec`] documents: a simple outline of at
    /// least 3 vertices with area, hinges with both ends on the outline
    /// (within [`ON_OUTLINE_TOLERANCE`]), inside it and not crossing, decoys
    /// inside, colours and constants in range.
    pub fn validate(&self) -> Result<(), BoxSpecError> {
        let n = self.outline.len();
        if n < 3 {
            return Err(BoxSpecError::TooFewVertices { count: n });
        }
        let finite = |p: &[f64; 2], field: String| {
            if p.iter().all(|v| v.is_finite()) {
                Ok(())
            } else {
                Err(BoxSpecError::NotFinite { field })
            }
        };
        for (i, p) in self.outline.iter().enumerate() {
            finite(p, format!("outline[{i}]"))?;
        }
        for (i, h) in self.hinges.iter().enumerate() {
            finite(&h.a, format!("hinges[{i}].a"))?;
            finite(&h.b, format!("hinges[{i}].b"))?;
        }
        for (i, d) in self.decoys.iter().enumerate() {
            finite(&d.a, format!("decoys[{i}].a"))?;
            finite(&d.b, format!("decoys[{i}].b"))?;
        }
        let poly = self.outline_points();
        for i in 0..n {
            if poly[i].distance(poly[(i + 1) % n]) < 1e-9 {
                return Err(BoxSpecError::RepeatedVertex { index: i });
            }
        }
        // Simple: no two non-adjacent edges meet; adjacent edges meet only
        // at their shared vertex (no fold-back).
        for i in 0..n {
            for j in i + 1..n {
                let (a0, a1) = (poly[i], poly[(i + 1) % n]);
                let (b0, b1) = (poly[j], poly[(j + 1) % n]);
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                let bad = if adjacent {
                    // Shared vertex: collinear overlap means a fold-back.
                    let (shared, p, q) = if j == i + 1 {
                        (a1, a0, b1)
                    } else {
                        (a0, a1, b0)
                    };
                    let (u, v) = (p - shared, q - shared);
                    u.perp_dot(v).abs() < 1e-12 * u.length() * v.length() && u.dot(v) > 0.0
                } else {
                    segments_meet(a0, a1, b0, b1)
                };
                if bad {
                    return Err(BoxSpecError::SelfIntersecting { a: i, b: j });
                }
            }
        }
        if polygon_area(&poly).abs() < 1e-9 {
            return Err(BoxSpecError::ZeroArea);
        }
        let on_outline = |p: DVec2| {
            (0..n)
                .map(|i| point_segment_distance(p, poly[i], poly[(i + 1) % n]))
                .fold(f64::INFINITY, f64::min)
        };
        let hinges: Vec<(DVec2, DVec2)> = self
            .hinges
            .iter()
            .map(|h| (DVec2::from_array(h.a), DVec2::from_array(h.b)))
            .collect();
        for (i, &(a, b)) in hinges.iter().enumerate() {
            for (end, p) in [a, b].into_iter().enumerate() {
                let distance = on_outline(p);
                if distance > ON_OUTLINE_TOLERANCE {
                    return Err(BoxSpecError::HingeEndOffOutline {
                        hinge: i,
                        end,
                        distance,
                    });
                }
            }
            let length = a.distance(b);
            if length < MIN_LINE_LENGTH {
                return Err(BoxSpecError::TooShort {
                    what: "hinge",
                    index: i,
                    length,
                });
            }
            // Inside: no outline edge crosses it properly, and points along
            // it (away from its ends) are strictly inside.
            let crosses =
                (0..n).any(|k| segments_intersect_properly(a, b, poly[k], poly[(k + 1) % n]));
            let inside = [0.25, 0.5, 0.75].iter().all(|&t| {
                let p = a.lerp(b, t);
                point_in_polygon(p, &poly) && on_outline(p) > ON_OUTLINE_TOLERANCE
            });
            if crosses || !inside {
                return Err(BoxSpecError::HingeOutside { hinge: i });
            }
        }
        for i in 0..hinges.len() {
            for j in i + 1..hinges.len() {
                let ((a0, a1), (b0, b1)) = (hinges[i], hinges[j]);
                if hinges_cross(a0, a1, b0, b1) {
                    return Err(BoxSpecError::HingesCross { a: i, b: j });
                }
            }
        }
        for (i, d) in self.decoys.iter().enumerate() {
            let (a, b) = (DVec2::from_array(d.a), DVec2::from_array(d.b));
            let length = a.distance(b);
            if length < MIN_LINE_LENGTH {
                return Err(BoxSpecError::TooShort {
                    what: "decoy",
                    index: i,
                    length,
                });
            }
            let crosses =
                (0..n).any(|k| segments_intersect_properly(a, b, poly[k], poly[(k + 1) % n]));
            let inside = [0.0, 0.5, 1.0]
                .iter()
                .all(|&t| point_in_polygon(a.lerp(b, t), &poly));
            if crosses || !inside {
                return Err(BoxSpecError::DecoyOutside { decoy: i });
            }
            range(
                &format!("decoys[{i}].width"),
                d.width_or_default(),
                1e-4,
                0.02,
                "1e-4..0.02 m",
            )?;
            range(
                &format!("decoys[{i}].reflectance"),
                d.reflectance_or_default(),
                0.0,
                2.0,
                "0..2",
            )?;
        }
        for (name, c) in [
            ("front_colour", &self.front_colour),
            ("back_colour", &self.back_colour),
        ] {
            for (k, &v) in c.iter().enumerate() {
                range(&format!("{name}[{k}]"), v, 0.0, 1.0, "0..1")?;
            }
        }
        range(
            "crease.width",
            self.crease.width,
            1e-4,
            0.02,
            "1e-4..0.02 m",
        )?;
        range(
            "crease.front_reflectance",
            self.crease.front_reflectance,
            0.0,
            2.0,
            "0..2",
        )?;
        range(
            "crease.back_reflectance",
            self.crease.back_reflectance,
            0.0,
            2.0,
            "0..2",
        )?;
        range(
            "crease_stiffness",
            self.crease_stiffness,
            0.0,
            100.0,
            "0..100 N·m/rad",
        )?;
        positive("card_stiffness", self.card_stiffness, "> 0 N/m")?;
        positive("areal_mass", self.areal_mass, "> 0 kg/m²")?;
        Ok(())
    }

    /// Box A of thesis 6.5 (Fig. 6.8a), as a cereal-box blank 0.37 x 0.32 m:
    /// a glue flap, front, side and back panels in a row (three vertical
    /// hinges, one of them ending in the middle of an outline edge), a top
    /// flap on the front and on the side and a bottom flap on the back
    /// (three horizontal hinges): 6 hinges, 7 faces. Three decoys: a printed
    /// band rule across the front panel, a printed vertical rule on the back
    /// panel parallel to the hinges, and an internal tuck cut on the front
    /// flap (Fig. 6.9's "internal edges"). Red-orange print, kraft back.
    pub fn box_a() -> Self {
        let outline = vec![
            [-0.155, -0.100],
            [0.048, -0.100],
            [0.048, -0.150],
            [0.058, -0.160],
            [0.172, -0.160],
            [0.182, -0.150],
            [0.182, -0.100],
            [0.185, -0.100],
            [0.185, 0.100],
            [0.042, 0.100],
            [0.042, 0.145],
            [0.032, 0.150],
            [-0.002, 0.150],
            [-0.012, 0.145],
            [-0.012, 0.100],
            [-0.015, 0.100],
            [-0.015, 0.150],
            [-0.025, 0.160],
            [-0.145, 0.160],
            [-0.155, 0.150],
            [-0.155, 0.100],
            [-0.195, 0.080],
            [-0.195, -0.080],
        ];
        let h = |a: [f64; 2], b: [f64; 2]| HingeSpec { a, b };
        Self {
            name: "Box A".into(),
            outline,
            hinges: vec![
                h([-0.155, -0.100], [-0.155, 0.100]), // glue flap | front
                h([-0.015, -0.100], [-0.015, 0.100]), // front | side
                h([0.045, -0.100], [0.045, 0.100]),   // side | back
                h([-0.155, 0.100], [-0.015, 0.100]),  // front | top flap
                h([-0.012, 0.100], [0.042, 0.100]),   // side | side flap
                h([0.048, -0.100], [0.182, -0.100]),  // back | bottom flap
            ],
            decoys: vec![
                DecoyLine {
                    a: [-0.145, 0.020],
                    b: [-0.025, 0.020],
                    kind: DecoyKind::Printed,
                    width: None,
                    reflectance: None,
                },
                DecoyLine {
                    a: [0.115, -0.090],
                    b: [0.115, 0.090],
                    kind: DecoyKind::Printed,
                    width: None,
                    reflectance: None,
                },
                DecoyLine {
                    a: [-0.135, 0.135],
                    b: [-0.035, 0.135],
                    kind: DecoyKind::Cut,
                    width: None,
                    reflectance: None,
                },
            ],
            front_colour: [0.62, 0.16, 0.05],
            back_colour: [0.46, 0.37, 0.26],
            texture_seed: 11,
            crease: CreaseLook::default(),
            crease_stiffness: default_crease_stiffness(),
            card_stiffness: default_card_stiffness(),
            areal_mass: default_areal_mass(),
        }
    }

    /// Box B of thesis 6.5 (Fig. 6.8b): an irregular cross 0.33 x 0.31 m, a
    /// 0.12 m square centre with four arms of different lengths and widths,
    /// three of them on hinges and the fourth (towards −y) solid card with
    /// no hinge, so it can be tested for a hinge that is not there. Blue
    /// print, kraft back, no decoys.
    pub fn box_b() -> Self {
        let outline = vec![
            [-0.06, -0.06],
            [-0.05, -0.06],
            [-0.05, -0.16],
            [0.05, -0.16],
            [0.05, -0.06],
            [0.06, -0.06],
            [0.06, -0.05],
            [0.16, -0.05],
            [0.16, 0.05],
            [0.06, 0.05],
            [0.06, 0.06],
            [0.04, 0.06],
            [0.04, 0.15],
            [-0.06, 0.15],
            [-0.06, 0.06],
            [-0.06, 0.04],
            [-0.17, 0.04],
            [-0.17, -0.04],
            [-0.06, -0.04],
        ];
        let h = |a: [f64; 2], b: [f64; 2]| HingeSpec { a, b };
        Self {
            name: "Box B".into(),
            outline,
            hinges: vec![
                h([0.06, -0.05], [0.06, 0.05]),   // +x arm
                h([-0.06, 0.06], [0.04, 0.06]),   // +y arm
                h([-0.06, -0.04], [-0.06, 0.04]), // -x arm
            ],
            decoys: Vec::new(),
            front_colour: [0.07, 0.20, 0.58],
            back_colour: [0.46, 0.37, 0.26],
            texture_seed: 23,
            crease: CreaseLook::default(),
            crease_stiffness: default_crease_stiffness(),
            card_stiffness: default_card_stiffness(),
            areal_mass: default_areal_mass(),
        }
    }
}

/// Whether two segments share any point (touching counts).
fn segments_meet(a0: DVec2, a1: DVec2, b0: DVec2, b1: DVec2) -> bool {
    if segments_intersect_properly(a0, a1, b0, b1) {
        return true;
    }
    let eps = 1e-12;
    point_segment_distance(a0, b0, b1) < eps
        || point_segment_distance(a1, b0, b1) < eps
        || point_segment_distance(b0, a0, a1) < eps
        || point_segment_distance(b1, a0, a1) < eps
}

/// Whether two hinges cross: they may share an end, nothing else.
fn hinges_cross(a0: DVec2, a1: DVec2, b0: DVec2, b1: DVec2) -> bool {
    if segments_intersect_properly(a0, a1, b0, b1) {
        return true;
    }
    let eps = ON_OUTLINE_TOLERANCE;
    let shared = |p: DVec2| p.distance(b0) < eps || p.distance(b1) < eps;
    // An end of one lying on the other, other than a shared end.
    let touches = |p: DVec2, q0: DVec2, q1: DVec2, shared_end: bool| {
        !shared_end && point_segment_distance(p, q0, q1) < eps
    };
    touches(a0, b0, b1, shared(a0))
        || touches(a1, b0, b1, shared(a1))
        || touches(b0, a0, a1, a0.distance(b0) < eps || a1.distance(b0) < eps)
        || touches(b1, a0, a1, a0.distance(b1) < eps || a1.distance(b1) < eps)
        || {
            // Collinear overlap beyond a shared end.
            let (u, v) = (a1 - a0, b1 - b0);
            u.perp_dot(v).abs() < 1e-12 * u.length() * v.length()
                && point_segment_distance(a0.lerp(a1, 0.5), b0, b1) < eps
        }
}

fn range(
    field: &str,
    value: f64,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<(), BoxSpecError> {
    if value >= lo && value <= hi {
        Ok(())
    } else {
        Err(BoxSpecError::OutOfRange {
            field: field.to_owned(),
            value,
            expected,
        })
    }
}

fn positive(field: &str, value: f64, expected: &'static str) -> Result<(), BoxSpecError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(BoxSpecError::OutOfRange {
            field: field.to_owned(),
            value,
            expected,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_sized_like_cereal_box_blanks() {
        for b in [BoxSpec::box_a(), BoxSpec::box_b()] {
            b.validate().unwrap();
            let p = b.outline_points();
            let (lo, hi) = p.iter().fold(
                (DVec2::splat(f64::MAX), DVec2::splat(f64::MIN)),
                |(lo, hi), q| (lo.min(*q), hi.max(*q)),
            );
            let size = hi - lo;
            assert!(
                size.max_element() <= 0.45 && size.min_element() >= 0.25,
                "{size}"
            );
        }
        assert_eq!(BoxSpec::box_a().hinges.len(), 6);
        assert_eq!(BoxSpec::box_a().decoys.len(), 3);
    }
}
