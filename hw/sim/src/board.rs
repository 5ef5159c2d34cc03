//! A fiducial marker board fixed in the scene: AprilTag tag36h11 tags on a
//! white board, rendered in colour and depth (thesis 5.1.2 homes the neck on
//! such a board, Fig. 5.2).
//!
//! # Board frame
//!
//! Origin at the centre of the printed (front) face; x to the right and y up
//! as seen by someone facing the print; z out of the print, towards that
//! viewer. Tags are in `rows` x `cols`, row 0 at the top (largest y), column
//! 0 at the left; the tag at row `r`, column `c` has id
//! `first_id + r * cols + c` and its centre at
//! `((c − (cols − 1)/2) · spacing, ((rows − 1)/2 − r) · spacing, 0)`.
//!
//! # Tag layout
//!
//! A tag36h11 tag is 10 x 10 cells: a 1-cell white border, a 1-cell black
//! border and 6 x 6 data cells. `tag_size` is the side of the black square
//! (8 cells), as in the AprilTag 3 library. Data bit `i` (the most
//! significant of the 36 first) is cell `(TAG36H11_BIT_X[i],
//! TAG36H11_BIT_Y[i])` of the 8 x 8 black square, x to the right and y down
//! as printed, and is white where the code's bit is 1; this is exactly how
//! `apriltag_to_image` in AprilTag 3 (`apriltag.c`) draws a tag and how its
//! detector samples one.

use glam::{DAffine3, DQuat, DVec3, EulerRot};
use serde::{Deserialize, Serialize};

use crate::render::Print;

/// The first 64 codes of the tag36h11 family (ids 0–63), copied from
/// `codedata` in `tag36h11.c` of the AprilTag 3 library (AprilRobotics,
/// BSD-2-Clause; the copy bundled with the `apriltag-sys` 0.3 crate).
pub const TAG36H11_CODES: [u64; 64] = [
    0xd7e00984b,
    0xdda664ca7,
    0xdc4a1c821,
    0xe17b470e9,
    0xef91d01b1,
    0xf429cdd73,
    0x05da29225,
    0x1106cba43,
    0x223bed79d,
    0x21f51213c,
    0x33eb19ca6,
    0x3f76eb0f8,
    0x469a97414,
    0x45dcfe0b0,
    0x4a6465f72,
    0x51801db96,
    0x5eb946b4e,
    0x68a7cc2ec,
    0x6f0ba2652,
    0x78765559d,
    0x87b83d129,
    0x86cc4a5c5,
    0x8b64df90f,
    0x9c577b611,
    0xa3810f2f5,
    0xaf4d75b83,
    0xb59a03fef,
    0xbb1096f85,
    0xd1b92fc76,
    0xd0dd509d2,
    0xe2cfda160,
    0x2ff497c63,
    0x47240671b,
    0x5047a2e55,
    0x635ca87c7,
    0x691254166,
    0x68f43d94a,
    0x6ef24bdb6,
    0x8cdd8f886,
    0x9de96b718,
    0xaff6e5a8a,
    0xbae46f029,
    0xd225b6d59,
    0xdf8ba8c01,
    0xe3744a22f,
    0xfbb59375d,
    0x18a916828,
    0x22f29c1ba,
    0x286887d58,
    0x41392322e,
    0x75d18ecd1,
    0x87c302743,
    0x8c6317ba9,
    0x9e40f36d7,
    0xc0e5a806a,
    0xcc78cb87c,
    0x12d2f2d01,
    0x379f36a21,
    0x6973f59ac,
    0x7789ea9f4,
    0x8f1c73e84,
    0x8dd287a20,
    0x94a4eee4c,
    0xa455379b5,
];

/// Column (x, to the right as printed) of each tag36h11 data bit in the 8 x 8
/// black square, most significant bit first (`bit_x` in `tag36h11.c`).
pub const TAG36H11_BIT_X: [u8; 36] = [
    1, 2, 3, 4, 5, 2, 3, 4, 3, 6, 6, 6, 6, 6, 5, 5, 5, 4, 6, 5, 4, 3, 2, 5, 4, 3, 4, 1, 1, 1, 1, 1,
    2, 2, 2, 3,
];

/// Row (y, down as printed) of each tag36h11 data bit in the 8 x 8 black
/// square, most significant bit first (`bit_y` in `tag36h11.c`).
pub const TAG36H11_BIT_Y: [u8; 36] = [
    1, 1, 1, 1, 1, 2, 2, 2, 3, 1, 2, 3, 4, 5, 2, 3, 4, 3, 6, 6, 6, 6, 6, 5, 5, 5, 4, 6, 5, 4, 3, 2,
    5, 4, 3, 4,
];

/// Cells along the side of a tag36h11 black square (6 data + 2 border).
pub const TAG36H11_CELLS: u32 = 8;

/// Reflectance of the printed black relative to the white board.
const INK_RATIO: f32 = 0.06;

/// A fiducial tag family.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum TagFamily {
    /// AprilTag 36h11: 6 x 6 data bits, minimum Hamming distance 11.
    #[default]
    Tag36h11,
}

/// A flat board of fiducial tags, fixed in the URDF root frame (it never
/// moves). See the [module docs](self) for its frame and tag layout.
///
/// It is rendered as a box `thickness` deep behind its printed face, white
/// with black tags on the front (no texture there, the scene's lighting and
/// the camera's colour noise as on any surface) and textured elsewhere, and
/// is a collision obstacle like every scene box (as is its post).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerBoard {
    /// Tag family (`"tag36h11"`, the default and only one).
    #[serde(default)]
    pub family: TagFamily,
    /// Rows of tags.
    pub rows: u32,
    /// Columns of tags.
    pub cols: u32,
    /// Side of each tag's black square (8 of tag36h11's 10 cells), metres.
    pub tag_size: f64,
    /// Distance between neighbouring tag centres, metres; at least
    /// `1.25 · tag_size`, so that each tag keeps its 1-cell white border.
    pub spacing: f64,
    /// Id of the top-left tag; ids increase along rows.
    #[serde(default)]
    pub first_id: u32,
    /// White board beyond the outer tags' black squares, metres (at least
    /// one cell, `tag_size / 8`).
    #[serde(default = "default_margin")]
    pub margin: f64,
    /// Depth of the board behind its printed face, metres.
    #[serde(default = "default_thickness")]
    pub thickness: f64,
    /// Centre of the printed face in the URDF root frame, metres.
    pub xyz: [f64; 3],
    /// Orientation of the board frame in the URDF root frame as URDF
    /// roll-pitch-yaw, degrees.
    pub rpy_deg: [f64; 3],
    /// A square post holding the board, from just behind its lower edge
    /// down to this height (URDF root z, metres: the table top is 0 on
    /// BERT); `None` for a board without a post.
    #[serde(default)]
    pub post_to_z: Option<f64>,
}

fn default_margin() -> f64 {
    0.0125
}

fn default_thickness() -> f64 {
    0.005
}

/// Side of the post's square section, metres.
const POST_SIDE: f64 = 0.02;

impl MarkerBoard {
    /// The board for the built-in BERT rig: 3 x 4 tags (ids 0–11) of 50 mm
    /// at 65 mm spacing on a 270 x 205 mm board, on a post on the far right
    /// of the table, its centre at (0.903, −0.365, 0.410) m, 0.41 m above the
    /// table top and facing the camera.
    ///
    /// At true neck angles pan 0°, tilt −20° (positive tilt turns the camera
    /// down; −20° looks 15° below the horizon, and is the one tilt every
    /// power-on offset within ±20° can reach inside the exploratory range
    /// [−40°, 0°]) the board faces the camera 0.95 m away with its centre on
    /// the principal point, and its tags are 27–28 px wide. All of it stays
    /// in view over true tilt [−36°, −4°] at pan 0° and pan [−20°, 20°] at
    /// tilt −20° (`tests/board.rs` checks the corners). It is about 0.87 m
    /// from the right shoulder, beyond the arm's reach (about 0.72 m), and
    /// behind the hand's working volume 0.4–0.8 m in front of the camera.
    pub fn bert() -> Self {
        Self {
            family: TagFamily::Tag36h11,
            rows: 3,
            cols: 4,
            tag_size: 0.050,
            spacing: 0.065,
            first_id: 0,
            margin: default_margin(),
            thickness: default_thickness(),
            xyz: [0.903, -0.365, 0.410],
            rpy_deg: [75.0, 0.0, -112.0],
            post_to_z: Some(0.0),
        }
    }

    /// Number of tags.
    pub fn tag_count(&self) -> u32 {
        self.rows * self.cols
    }

    /// Id of the tag at `row`, `col`.
    pub fn tag_id(&self, row: u32, col: u32) -> u32 {
        self.first_id + row * self.cols + col
    }

    /// Centre of the tag at `row`, `col` in the board frame, metres.
    pub fn tag_centre(&self, row: u32, col: u32) -> DVec3 {
        DVec3::new(
            (col as f64 - 0.5 * (self.cols as f64 - 1.0)) * self.spacing,
            (0.5 * (self.rows as f64 - 1.0) - row as f64) * self.spacing,
            0.0,
        )
    }

    /// Corners of the black square of the tag at `row`, `col` in the board
    /// frame (metres): top-left, top-right, bottom-right, bottom-left as
    /// printed.
    pub fn tag_corners(&self, row: u32, col: u32) -> [DVec3; 4] {
        let c = self.tag_centre(row, col);
        let h = 0.5 * self.tag_size;
        [
            c + DVec3::new(-h, h, 0.0),
            c + DVec3::new(h, h, 0.0),
            c + DVec3::new(h, -h, 0.0),
            c + DVec3::new(-h, -h, 0.0),
        ]
    }

    /// Width (along x) and height (along y) of the board, metres.
    pub fn size(&self) -> (f64, f64) {
        let side = |n: u32| (n as f64 - 1.0) * self.spacing + self.tag_size + 2.0 * self.margin;
        (side(self.cols), side(self.rows))
    }

    /// Pose of the board frame in the URDF root frame.
    pub fn world_from_board(&self) -> DAffine3 {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        DAffine3::from_rotation_translation(
            DQuat::from_euler(EulerRot::ZYX, y, p, r),
            DVec3::from_array(self.xyz),
        )
    }

    /// Whether a point `(x, y)` of the printed face (board frame, metres)
    /// is black.
    pub fn is_black(&self, x: f64, y: f64) -> bool {
        self.print().is_ink(x as f32, y as f32)
    }

    /// The board box as the simulator draws it: full side lengths (metres)
    /// and the pose of its centre in the URDF root frame (its `+z` face is
    /// the printed face).
    pub fn box_pose(&self) -> (DVec3, DAffine3) {
        let (w, h) = self.size();
        let pose = self.world_from_board()
            * DAffine3::from_translation(DVec3::new(0.0, 0.0, -0.5 * self.thickness));
        (DVec3::new(w, h, self.thickness), pose)
    }

    /// The post (if any) as the simulator draws it: full side lengths
    /// (metres) and the pose of its centre in the URDF root frame; vertical, from `post_to_z` up to the board's lower edge,
    /// just behind the board. `None` without a post or when the board's
    /// lower edge is not above `post_to_z`.
    pub fn post_pose(&self) -> Option<(DVec3, DAffine3)> {
        let z0 = self.post_to_z?;
        let (_, h) = self.size();
        let top = self.world_from_board().transform_point3(DVec3::new(
            0.0,
            -0.5 * h + POST_SIDE,
            -self.thickness - 0.5 * POST_SIDE - 0.001,
        ));
        let length = top.z - z0;
        if !(length > 0.0) {
            return None;
        }
        let yaw = self.world_from_board().matrix3.x_axis;
        let pose = DAffine3::from_rotation_translation(
            DQuat::from_rotation_z(yaw.y.atan2(yaw.x)),
            DVec3::new(top.x, top.y, z0 + 0.5 * length),
        );
        Some((DVec3::new(POST_SIDE, POST_SIDE, length), pose))
    }

    /// The print on the board box's front face, in the box mesh's frame
    /// (the board frame moved by half the thickness along −z).
    pub(crate) fn print(&self) -> Print {
        let ink = (0..self.tag_count())
            .map(|k| {
                let code = TAG36H11_CODES[(self.first_id + k) as usize];
                tag_ink_cells(code)
            })
            .collect();
        let first = self.tag_centre(0, 0);
        Print {
            face_z: (0.5 * self.thickness) as f32,
            first_centre: [first.x as f32, first.y as f32],
            rows: self.rows,
            cols: self.cols,
            pitch: self.spacing as f32,
            side: self.tag_size as f32,
            cells: TAG36H11_CELLS,
            ink,
            ink_ratio: INK_RATIO,
        }
    }

    /// Checks values the types cannot; `Err((field, reason))`.
    pub(crate) fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.rows == 0 || self.cols == 0 {
            return Err(("rows / cols", "need at least one tag".into()));
        }
        let last = self.first_id as u64 + self.tag_count() as u64;
        if last > TAG36H11_CODES.len() as u64 {
            return Err((
                "first_id",
                format!(
                    "ids {}..{last} exceed the {} tag36h11 codes built in",
                    self.first_id,
                    TAG36H11_CODES.len()
                ),
            ));
        }
        if !(self.tag_size.is_finite() && self.tag_size > 0.0) {
            return Err(("tag_size", "must be finite and positive".into()));
        }
        if !(self.spacing.is_finite() && self.spacing >= 1.25 * self.tag_size) {
            return Err((
                "spacing",
                format!(
                    "{} leaves no 1-cell white border between tags of {} (need >= {})",
                    self.spacing,
                    self.tag_size,
                    1.25 * self.tag_size
                ),
            ));
        }
        if !(self.margin.is_finite() && self.margin >= self.tag_size / 8.0) {
            return Err(("margin", "must be at least one cell (tag_size / 8)".into()));
        }
        if !(self.thickness.is_finite() && self.thickness > 0.0) {
            return Err(("thickness", "must be finite and positive".into()));
        }
        if !self.xyz.iter().chain(&self.rpy_deg).all(|v| v.is_finite()) {
            return Err(("xyz / rpy_deg", "must be finite".into()));
        }
        if self.post_to_z.is_some_and(|z| !z.is_finite()) {
            return Err(("post_to_z", "must be finite".into()));
        }
        Ok(())
    }
}

/// The ink cells of one tag36h11 tag as the bits of a `u64`: bit
/// `row * 8 + col` of the 8 x 8 black square (row down, column to the right
/// as printed) is set where the cell is black. The border is black; a data
/// cell is black where its code bit is 0.
fn tag_ink_cells(code: u64) -> u64 {
    let n = TAG36H11_CELLS as usize;
    let mut ink = u64::MAX >> (64 - n * n);
    for i in 0..36 {
        if code >> (35 - i) & 1 == 1 {
            let (x, y) = (TAG36H11_BIT_X[i] as usize, TAG36H11_BIT_Y[i] as usize);
            ink &= !(1u64 << (y * n + x));
        }
    }
    ink
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tag_zero_has_a_black_border_and_its_code_inside() {
        let ink = tag_ink_cells(TAG36H11_CODES[0]);
        for k in 0..8 {
            for (x, y) in [(k, 0), (k, 7), (0, k), (7, k)] {
                assert_eq!(ink >> (y * 8 + x) & 1, 1, "border cell ({x}, {y})");
            }
        }
        // Reading the data cells back in bit order gives the code again.
        let mut code = 0u64;
        for i in 0..36 {
            let (x, y) = (TAG36H11_BIT_X[i] as u64, TAG36H11_BIT_Y[i] as u64);
            code = code << 1 | (!(ink >> (y * 8 + x)) & 1);
        }
        assert_eq!(code, TAG36H11_CODES[0]);
        // The bit positions cover the 6 x 6 data cells once each.
        let mut seen = 0u64;
        for i in 0..36 {
            seen |= 1 << (TAG36H11_BIT_Y[i] * 8 + TAG36H11_BIT_X[i]);
        }
        assert_eq!(seen.count_ones(), 36);
    }

    #[test]
    fn bert_board_is_valid_and_its_corners_are_black_inside_white_outside() {
        let b = MarkerBoard::bert();
        b.validate().unwrap();
        assert_eq!(b.size().0, 3.0 * 0.065 + 0.05 + 0.025);
        let cell = b.tag_size / 8.0;
        for r in 0..b.rows {
            for c in 0..b.cols {
                let centre = b.tag_centre(r, c);
                for corner in b.tag_corners(r, c) {
                    let inward = (centre - corner).normalize() * 0.1 * cell;
                    let inside = corner + inward;
                    let outside = corner - inward;
                    assert!(b.is_black(inside.x, inside.y));
                    assert!(!b.is_black(outside.x, outside.y));
                }
            }
        }
        // Outside every tag: white board.
        assert!(!b.is_black(0.0, 0.0)); // between the middle row's two central tags
    }

    #[test]
    fn invalid_boards_are_refused() {
        let ok = MarkerBoard::bert();
        let bad = [
            MarkerBoard {
                rows: 0,
                ..ok.clone()
            },
            MarkerBoard {
                first_id: 60,
                ..ok.clone()
            },
            MarkerBoard {
                spacing: 0.055,
                ..ok.clone()
            },
            MarkerBoard {
                tag_size: f64::NAN,
                ..ok.clone()
            },
            MarkerBoard {
                margin: 0.001,
                ..ok.clone()
            },
        ];
        for b in bad {
            assert!(b.validate().is_err(), "{b:?}");
        }
    }
}
