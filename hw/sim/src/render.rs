//! Software z-buffer rasteriser: ideal depth and shaded colour.
//!
//! Two passes over a 640x480 grid, both single-threaded:
//!
//! 1. *Visibility*: every triangle is moved into the camera frame, clipped
//!    against the near plane, projected, and scan-converted row by row (the
//!    span of each row is solved from the three edge equations, so large
//!    triangles cost only the pixels they cover). The z-buffer holds `1/z`,
//!    which is affine in screen space, and the id of the nearest triangle.
//! 2. *Shading*: each covered pixel is back-projected to its camera-frame
//!    point; the incidence angle between the viewing ray and the triangle's
//!    normal is kept for the sensor model's grazing-angle dropout, and the
//!    colour is albedo × procedural texture × (ambient + Lambert) from a
//!    light fixed in the world.
//!
//! The Lambert term is *smooth*: computed at each triangle corner from the
//! mesh's crease-smoothed corner normals ([`TriMesh::corner_normals`]) and
//! interpolated across the triangle (Gouraud), so a tessellated finger or
//! sphere is lit as the round solid it stands for while a box's faces stay
//! flat. Flat facets would put a brightness step every 22.5° of a capsule
//! (every 2–3 px on a finger at 0.7 m) that no camera sees and that moves
//! with the light, not with the surface: colour-aided tracking against a
//! model with smooth normals was biased by them (docs/BENCHMARKS.md).
//!
//! The texture is a tileable value-noise image sampled by *planar projection*
//! in the mesh's own frame along the triangle's dominant normal axis, so it
//! moves rigidly with each object, as block matching and edge detection need.
//! Where a texel spans a pixel or more somewhere on the triangle (the
//! texture is magnified: a hand at 0.7 m sees 1.9 px per texel), it is
//! interpolated bilinearly between texel centres, as a camera's optics and
//! pixel area smooth a printed pattern; nearest-texel lookup put steps in
//! the image that jumped from pixel to pixel as the object moved. Flat
//! faces whose texels are all smaller than a pixel (a wall at 1.5 m) take
//! the nearest texel, which costs half as much and, the texture being
//! minified there, aliases no worse (the magnification and minification
//! filters of a GPU's texture unit, without mipmaps).
//!
//! A *print* ([`Print`], drawn with [`Renderer::rasterise_printed`]) puts a
//! black-and-white pattern (fiducial tags) on a mesh's `+z` face instead of
//! the texture: each pixel there is shaded by the fraction of its footprint
//! that is ink, found exactly where the footprint lies in one cell and by
//! supersampling on an 89-point Fibonacci lattice where it straddles cell
//! edges (every sample on its own sub-row and sub-column, so even an
//! axis-aligned edge is placed to 1/89 px), so that edges and corners are
//! anti-aliased and sub-pixel accurate.
//!
//! A *textured* mesh ([`TexturedItem`], drawn with
//! [`Renderer::rasterise_textured`]) carries texture coordinates and normals
//! at its vertices and an RGB image ([`crate::texture`]): printed packaging.
//! Each pixel's texture coordinates are found perspective-correctly from its
//! ray and the triangle's plane (both `u` and `v` are ratios `a·r / n·r` of
//! functions affine in the ray `r`), as are their derivatives along the row
//! and the column, which give the footprint for the anisotropic trilinear
//! lookup; the interpolated vertex normal lights it (texture × (ambient +
//! Lambert)) and adds an optional Blinn–Phong highlight ([`Gloss`]) that can
//! saturate, as glossy card and cans glare.
//!
//! Nothing here is physically exact; it is what the sensor model in
//! [`crate::kinect`] needs: exact geometry, per-pixel incidence, texture.

use amb_hw::Intrinsics;
use glam::{Affine3A, Vec3, Vec3A};

use crate::mesh::{CornerScratch, TriMesh};
use crate::texture::{Texture, TexturedMesh};

/// Near clipping plane, metres along the optical axis. Closer geometry still
/// occludes in colour down to this distance; the depth sensor's own minimum
/// range is applied later.
pub const NEAR_PLANE: f32 = 0.02;

/// Meshes whose corner normals a [`Renderer`] keeps between frames (a
/// scene's static meshes hit; a folding box's changing ones miss).
const NORMAL_CACHE_SIZE: usize = 64;

/// Side of the square texture tile, texels (a power of two).
const TEX_SIZE: usize = 256;
/// Texel pitch on a surface, metres: 256 texels tile every 0.64 m.
const TEXEL_M: f32 = 0.0025;

/// One mesh to draw.
#[derive(Clone, Copy, Debug)]
pub struct DrawItem<'a> {
    /// The mesh, in its own frame.
    pub mesh: &'a TriMesh,
    /// Pose of the mesh in the camera frame.
    pub camera_from_mesh: Affine3A,
    /// Linear albedo in `[0, 1]`.
    pub albedo: Vec3,
    /// Offsets the texture so that different objects do not share a pattern.
    pub texture_seed: u32,
}

/// A black-and-white print on the `+z` face of a mesh (a fiducial marker
/// board): a regular lattice of square tags, each a grid of ink or paper
/// cells, on paper. Everything outside the squares is paper.
///
/// Coordinates are the mesh frame's x and y, metres; rows of the lattice go
/// towards −y and columns towards +x, and inside a square cell rows go
/// towards −y and cell columns towards +x (as read by someone facing the
/// face from +z).
#[derive(Clone, Debug, PartialEq)]
pub struct Print {
    /// z of the printed face in the mesh frame, metres: triangles facing +z
    /// in this plane carry the print.
    pub face_z: f32,
    /// Centre of the square at row 0, column 0 (x, y), metres.
    pub first_centre: [f32; 2],
    /// Rows of squares.
    pub rows: u32,
    /// Columns of squares.
    pub cols: u32,
    /// Centre-to-centre distance of neighbouring squares, metres.
    pub pitch: f32,
    /// Side of each square, metres (at most `pitch`).
    pub side: f32,
    /// Cells along a square's side (1 to 8).
    pub cells: u32,
    /// One entry per square, row-major: bit `row * cells + col` is set where
    /// that cell is ink.
    pub ink: Vec<u64>,
    /// Reflectance of ink relative to paper, in `[0, 1]`.
    pub ink_ratio: f32,
}

impl Print {
    /// Whether the face point `(x, y)` (mesh frame, metres) is ink.
    pub fn is_ink(&self, x: f32, y: f32) -> bool {
        let (fc, fr) = (
            (x - self.first_centre[0]) / self.pitch,
            (self.first_centre[1] - y) / self.pitch,
        );
        let (c, r) = (fc.round(), fr.round());
        if !(c >= 0.0 && r >= 0.0 && c < self.cols as f32 && r < self.rows as f32) {
            return false;
        }
        let half = 0.5 * self.side;
        let dx = (fc - c) * self.pitch + half; // from the square's left edge
        let dy = (fr - r) * self.pitch + half; // from its top edge
        if !(dx >= 0.0 && dy >= 0.0 && dx < self.side && dy < self.side) {
            return false;
        }
        let n = self.cells as f32;
        let col = ((dx / self.side * n) as u32).min(self.cells - 1);
        let row = ((dy / self.side * n) as u32).min(self.cells - 1);
        let square = r as usize * self.cols as usize + c as usize;
        self.ink
            .get(square)
            .is_some_and(|bits| bits >> (row * self.cells + col) & 1 == 1)
    }

    /// The value of the whole axis-aligned face rectangle `[lo, hi]` if it
    /// is uniform (all paper, or inside one cell), `None` if it may contain
    /// an edge.
    fn uniform(&self, lo: [f32; 2], hi: [f32; 2]) -> Option<bool> {
        let half = 0.5 * self.side;
        let p = self.pitch;
        // Squares whose extent overlaps the rectangle, by lattice index.
        let c_lo = ((lo[0] - half - self.first_centre[0]) / p).floor() + 1.0;
        let c_hi = ((hi[0] + half - self.first_centre[0]) / p).ceil() - 1.0;
        let r_lo = ((self.first_centre[1] - half - hi[1]) / p).floor() + 1.0;
        let r_hi = ((self.first_centre[1] + half - lo[1]) / p).ceil() - 1.0;
        let (c_lo, r_lo) = (c_lo.max(0.0), r_lo.max(0.0));
        let (c_hi, r_hi) = (
            c_hi.min(self.cols as f32 - 1.0),
            r_hi.min(self.rows as f32 - 1.0),
        );
        if c_lo > c_hi || r_lo > r_hi {
            return Some(false); // no square touches it: paper
        }
        if c_lo != c_hi || r_lo != r_hi {
            return None;
        }
        // One square: uniform if both corners are inside it, in one cell.
        let (cx, cy) = (
            self.first_centre[0] + c_lo * p - half,
            self.first_centre[1] - r_lo * p + half,
        );
        let cell = self.side / self.cells as f32;
        let (x0, x1) = ((lo[0] - cx) / cell, (hi[0] - cx) / cell);
        let (y0, y1) = ((cy - hi[1]) / cell, (cy - lo[1]) / cell);
        let n = self.cells as f32;
        if !(x0 > 0.0 && y0 > 0.0 && x1 < n && y1 < n) {
            return None;
        }
        if x0.floor() != x1.floor() || y0.floor() != y1.floor() {
            return None;
        }
        let square = r_lo as usize * self.cols as usize + c_lo as usize;
        let bit = y0 as u32 * self.cells + x0 as u32;
        Some(self.ink.get(square).is_some_and(|b| b >> bit & 1 == 1))
    }
}

/// A mesh to draw with a [`Print`] on its `+z` face.
#[derive(Clone, Copy, Debug)]
pub struct PrintedItem<'a> {
    /// The mesh, its pose and its albedo (the paper's colour).
    pub item: DrawItem<'a>,
    /// What is printed on it.
    pub print: &'a Print,
}

/// One straight line of a [`LineArt`]: a strip `width` wide centred on the
/// segment `a`–`b` of a face, drawn by scaling the face's shaded colour by
/// `reflectance` where the strip covers a pixel (anti-aliased by the exact
/// coverage of the pixel's footprint across and along the line).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArtLine {
    /// First end, mesh frame (x, y), metres.
    pub a: [f32; 2],
    /// Second end, mesh frame (x, y), metres.
    pub b: [f32; 2],
    /// Full width of the strip, metres.
    pub width: f32,
    /// Reflectance of the line relative to the face, `>= 0` (below 1
    /// darker, above 1 lighter).
    pub reflectance: f32,
}

/// Straight lines drawn into the shading of a planar face of a mesh: the
/// creases, printed rules and cuts of a cardboard box
/// ([`crate::cardboard`]). They apply to every triangle of the mesh lying
/// in the plane `z = face_z` of the mesh frame, whichever way it faces, on
/// top of the albedo, lighting and texture.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LineArt {
    /// z of the face in the mesh frame, metres.
    pub face_z: f32,
    /// The lines.
    pub lines: Vec<ArtLine>,
}

/// A mesh to draw with [`LineArt`] on a planar face.
#[derive(Clone, Copy, Debug)]
pub struct DecoratedItem<'a> {
    /// The mesh, its pose, albedo and texture.
    pub item: DrawItem<'a>,
    /// The lines on it.
    pub art: &'a LineArt,
}

/// Specular reflection of a textured surface: a Blinn–Phong highlight
/// `255 · strength · max(0, n·h)^exponent` added to every channel (white
/// light; `h` the unit half-vector between the directions to the light and
/// to the camera), clipped at 255 with the rest of the colour. Matte card is
/// `strength = 0`; laminated packaging about 0.3–0.6 with exponents 20–60;
/// a glossy can up to 1 with 80 or more.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gloss {
    /// Peak highlight as a fraction of full scale, `>= 0` (0 turns it off).
    pub strength: f32,
    /// Blinn–Phong exponent, `>= 1`: larger is a smaller, sharper highlight.
    pub exponent: f32,
}

impl Gloss {
    /// No highlight (matte).
    pub const MATTE: Gloss = Gloss {
        strength: 0.0,
        exponent: 1.0,
    };
}

impl Default for Gloss {
    fn default() -> Self {
        Self::MATTE
    }
}

/// A textured mesh to draw ([`Renderer::rasterise_textured`]).
#[derive(Clone, Copy, Debug)]
pub struct TexturedItem<'a> {
    /// The mesh with its texture coordinates, normals and image.
    pub mesh: &'a TexturedMesh,
    /// Pose of the mesh in the camera frame.
    pub camera_from_mesh: Affine3A,
    /// Its specular highlight.
    pub gloss: Gloss,
}

/// A textured triangle's attributes as ratios of functions affine in the
/// camera ray `r = (rx, ry, 1)`: level-0 texel coordinates
/// `x = a·r / n·r`, `y = b·r / n·r`, and the interpolated normal
/// `∝ (nx·r, ny·r, nz·r)` (`n·r > 0` for rays that see the triangle).
#[derive(Clone, Copy, Debug)]
struct TexPlane {
    a: Vec3A,
    b: Vec3A,
    n: Vec3A,
    nx: Vec3A,
    ny: Vec3A,
    nz: Vec3A,
    /// Index into `Renderer::textures`.
    texture: u32,
    gloss: Gloss,
    /// Smallest `n·h` whose highlight reaches half an 8-bit level
    /// (`(0.5 / (255 · strength))^(1/exponent)`): below it `powf` is skipped.
    gloss_min_nh: f32,
}

/// What a textured mesh adds to [`Renderer::draw`]: its texture index,
/// gloss, texel-unit coordinates and camera-frame normals per vertex.
struct TexSource<'a> {
    texture: u32,
    gloss: Gloss,
    size: [f32; 2],
    uv: &'a [[f32; 2]],
    normals: &'a [Vec3],
}

/// One line of a decorated plane, as functions of the camera ray
/// `r = (rx, ry, 1)`: signed distance across the line `d = g·r / n·r` and
/// position along it `t = h·r / n·r` (metres, `n·r > 0`).
#[derive(Clone, Copy, Debug)]
struct ArtRay {
    g: Vec3A,
    h: Vec3A,
    half_width: f32,
    length: f32,
    reflectance: f32,
}

/// A decorated plane: its normal (oriented so that `n·r > 0` for rays that
/// see it) and its lines, `art_rays[first..first + count]`.
#[derive(Clone, Copy, Debug)]
struct ArtPlane {
    n: Vec3A,
    /// z of the decorated face in the mesh frame.
    face_z: f32,
    first: u32,
    count: u32,
}

/// No print on a triangle.
const NO_PRINT: u32 = u32::MAX;
/// No line art on a triangle.
const NO_ART: u32 = u32::MAX;
/// No image texture on a triangle.
const NO_TEX: u32 = u32::MAX;

/// Sub-samples of a printed pixel that straddles a cell edge: a Fibonacci
/// lattice, sample `i` at `((i + ½) / N, frac(i · G / N + ½ / N))` of the
/// pixel (N = 34 and G = 21 consecutive Fibonacci numbers). With them
/// amb-homing's board fit puts the noise-free board centre within 0.010 px
/// of its projection (corners 0.020 px; `tests/board_sim.rs`); 89 samples
/// gave 0.003 px but made a frame with the board 6× slower to render
/// (27 ms against 4.4 ms without it) instead of 3× (13 ms).
const PRINT_SAMPLES: usize = 34;
/// Generator of the sample lattice.
const PRINT_LATTICE_G: usize = 21;

/// A printed triangle's plane, as the map from a camera ray
/// `r = (rx, ry, 1)` to face coordinates: `x = a·r / n·r`, `y = b·r / n·r`.
#[derive(Clone, Copy, Debug)]
struct PrintPlane {
    a: Vec3A,
    b: Vec3A,
    n: Vec3A,
    /// Index into `Renderer::prints`.
    print: u32,
}

/// `(a, b)` of the linear function `x ↦ a·x + b` that `f(p) = c · p`
/// becomes along the image row at `ry` (for `p` on the ray `(x, ry, 1)`
/// scaled by depth): `a = c.x`, `b = c.y·ry + c.z`.
#[inline(always)]
fn on_row(c: Vec3A, ry: f32) -> (f32, f32) {
    (c.x, c.y * ry + c.z)
}

/// Per-triangle data gathered in the visibility pass.
#[derive(Clone, Copy, Debug)]
struct TriInfo {
    /// Unit normal in the camera frame, facing the camera.
    normal: Vec3A,
    /// Albedo × flat lighting (the face normal's) as 8-bit levels.
    base_rgb: [u16; 3],
    /// Albedo × 256 per channel (0–256).
    albedo_rgb: [u32; 3],
    /// Smooth lighting `ambient + (1 − ambient)·max(0, n·l)` interpolated
    /// from the corners, as `shade · p + shade0` at a camera-frame point
    /// `p` of the triangle.
    shade: Vec3A,
    shade0: f32,
    /// Flat shading and texels smaller than a pixel everywhere on the
    /// triangle: shaded by the nearest texel and the face's constant
    /// colour (see [`Renderer::shade_row`]).
    point_sampled: bool,
    /// Rows of mesh_from_camera that give texture u and v (metres).
    tex_u: Vec3A,
    tex_u0: f32,
    tex_v: Vec3A,
    tex_v0: f32,
    /// Index into `Renderer::print_planes`, or `NO_PRINT`.
    print: u32,
    /// Index into `Renderer::art_planes`, or `NO_ART`.
    art: u32,
    /// Index into `Renderer::tex_planes`, or `NO_TEX`.
    tex: u32,
}

/// Output of one render: ideal (noise-free) depth, incidence and colour.
#[derive(Clone, Debug)]
pub struct IdealFrame {
    /// Inverse depth `1/z` along the optical axis (1/metres); `0.0` where
    /// nothing was hit. (Inverse depth is what the z-buffer holds and what a
    /// disparity sensor measures: disparity = f·b / z.)
    pub inv_depth: Vec<f32>,
    /// `cos²` of the angle between the viewing ray and the surface normal,
    /// `0.0` where nothing was hit.
    pub cos2_incidence: Vec<f32>,
    /// Row-major RGB8 colour.
    pub colour: Vec<u8>,
}

/// A reusable rasteriser for one camera. Buffers are kept between frames.
#[derive(Clone, Debug)]
pub struct Renderer {
    intrinsics: Intrinsics,
    inv_z: Vec<f32>,
    tri_id: Vec<u32>,
    tris: Vec<TriInfo>,
    cam_verts: Vec<Vec3A>,
    prints: Vec<Print>,
    print_planes: Vec<PrintPlane>,
    art_planes: Vec<ArtPlane>,
    art_rays: Vec<ArtRay>,
    tex_planes: Vec<TexPlane>,
    textures: Vec<std::sync::Arc<Texture>>,
    /// The procedural texture, each entry the 2x2 block of texels whose
    /// top-left is that texel (wrapping): `t00 | t01 << 8 | t10 << 16 |
    /// t11 << 24`, so that a bilinear lookup is one load.
    texture: Box<[u32; TEX_SIZE * TEX_SIZE]>,
    /// `(u − cx) / fx` for every column `u`.
    ray_x: Vec<f32>,
    /// Direction towards the light, camera frame (set per frame).
    light_in_camera: Vec3A,
    /// Ambient light fraction.
    pub ambient: f32,
    /// Corner normals of recently drawn meshes: (fingerprint, last use,
    /// normals), at most `NORMAL_CACHE_SIZE`; and their scratch buffers.
    normal_cache: Vec<(u64, u64, Vec<[Vec3; 3]>)>,
    draws: u64,
    corner_scratch: CornerScratch,
    /// Colour of pixels where nothing is hit (RGB8).
    pub background: [u8; 3],
}

impl Renderer {
    /// A renderer for a camera with these intrinsics.
    pub fn new(intrinsics: Intrinsics) -> Self {
        let n = intrinsics.pixel_count();
        Self {
            intrinsics,
            inv_z: vec![0.0; n],
            tri_id: vec![u32::MAX; n],
            tris: Vec::new(),
            cam_verts: Vec::new(),
            prints: Vec::new(),
            print_planes: Vec::new(),
            art_planes: Vec::new(),
            art_rays: Vec::new(),
            tex_planes: Vec::new(),
            textures: Vec::new(),
            texture: texel_quads(&value_noise_texture(0x5eed_7e47)),
            ray_x: (0..intrinsics.width)
                .map(|u| (u as f32 - intrinsics.cx) / intrinsics.fx)
                .collect(),
            light_in_camera: Vec3A::Z,
            ambient: 0.35,
            normal_cache: Vec::new(),
            draws: 0,
            corner_scratch: CornerScratch::default(),
            background: [24, 24, 28],
        }
    }

    /// The camera's intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Changes the camera's intrinsics (a zoom lens, a new image size);
    /// buffers are resized on the next rasterisation.
    pub fn set_intrinsics(&mut self, intrinsics: Intrinsics) {
        self.intrinsics = intrinsics;
        self.ray_x = (0..intrinsics.width)
            .map(|u| (u as f32 - intrinsics.cx) / intrinsics.fx)
            .collect();
        self.tri_id.clear();
        self.inv_z.clear();
        let n = intrinsics.pixel_count();
        self.inv_z.resize(n, 0.0);
        self.tri_id.resize(n, u32::MAX);
    }

    /// Renders `items` seen by a camera whose light direction (unit, towards
    /// the light) in the camera frame is `light_in_camera`, into `out`:
    /// [`Renderer::rasterise`] then [`Renderer::shade_row`] for every row.
    pub fn render(&mut self, items: &[DrawItem<'_>], light_in_camera: Vec3, out: &mut IdealFrame) {
        self.rasterise(items, light_in_camera);
        let n = self.intrinsics.pixel_count();
        let w = self.intrinsics.width as usize;
        out.inv_depth.resize(n, 0.0);
        out.cos2_incidence.resize(n, 0.0);
        out.colour.resize(3 * n, 0);
        let rows = out
            .inv_depth
            .chunks_exact_mut(w)
            .zip(out.cos2_incidence.chunks_exact_mut(w))
            .zip(out.colour.chunks_exact_mut(3 * w));
        for (v, ((iz, c2), rgb)) in rows.enumerate() {
            self.shade_row(v, iz, c2, rgb);
        }
    }

    /// Visibility pass: fills the z-buffer with the nearest triangle of
    /// `items` at every pixel. Follow with [`Renderer::shade_row`].
    pub fn rasterise(&mut self, items: &[DrawItem<'_>], light_in_camera: Vec3) {
        self.rasterise_printed(items, &[], light_in_camera);
    }

    /// [`Renderer::rasterise`] with `printed` items as well, whose `+z`
    /// faces show their [`Print`] instead of the texture.
    pub fn rasterise_printed(
        &mut self,
        items: &[DrawItem<'_>],
        printed: &[PrintedItem<'_>],
        light_in_camera: Vec3,
    ) {
        self.rasterise_decorated(items, printed, &[], light_in_camera);
    }

    /// [`Renderer::rasterise_printed`] with `decorated` items as well, whose
    /// planar faces carry [`LineArt`] over their texture.
    pub fn rasterise_decorated(
        &mut self,
        items: &[DrawItem<'_>],
        printed: &[PrintedItem<'_>],
        decorated: &[DecoratedItem<'_>],
        light_in_camera: Vec3,
    ) {
        self.rasterise_textured(items, printed, decorated, &[], light_in_camera);
    }

    /// [`Renderer::rasterise_decorated`] with `textured` items as well,
    /// shaded from their image textures (see the module docs).
    pub fn rasterise_textured(
        &mut self,
        items: &[DrawItem<'_>],
        printed: &[PrintedItem<'_>],
        decorated: &[DecoratedItem<'_>],
        textured: &[TexturedItem<'_>],
        light_in_camera: Vec3,
    ) {
        let n = self.intrinsics.pixel_count();
        self.light_in_camera = Vec3A::from(light_in_camera.normalize_or(Vec3::Z));
        self.inv_z.clear();
        self.inv_z.resize(n, 0.0);
        self.tri_id.clear();
        self.tri_id.resize(n, u32::MAX);
        self.tris.clear();
        self.prints.clear();
        self.print_planes.clear();
        self.art_planes.clear();
        self.art_rays.clear();
        self.tex_planes.clear();
        self.textures.clear();
        for item in items {
            self.draw(item, None, NO_ART, None);
        }
        for p in printed {
            self.prints.push(p.print.clone());
            self.draw(&p.item, Some(self.prints.len() as u32 - 1), NO_ART, None);
        }
        for d in decorated {
            let art = self.add_art_plane(d);
            self.draw(&d.item, None, art, None);
        }
        for t in textured {
            let m = t.mesh;
            self.textures.push(m.texture().clone());
            let item = DrawItem {
                mesh: m.mesh(),
                camera_from_mesh: t.camera_from_mesh,
                albedo: Vec3::ONE,
                texture_seed: 0,
            };
            let tex = m.texture();
            let source = TexSource {
                texture: self.textures.len() as u32 - 1,
                gloss: t.gloss,
                size: [tex.width() as f32, tex.height() as f32],
                uv: m.uv(),
                normals: m.normals(),
            };
            self.draw(&item, None, NO_ART, Some(&source));
        }
    }

    /// Precomputes the ray functions of a decorated item's lines; returns
    /// the index of its plane, or `NO_ART` if it has no lines.
    fn add_art_plane(&mut self, d: &DecoratedItem<'_>) -> u32 {
        if d.art.lines.is_empty() {
            return NO_ART;
        }
        let m = d.item.camera_from_mesh;
        let mesh_from_camera = m.inverse();
        let rot_t = mesh_from_camera.matrix3.transpose();
        let (row0, row1) = (rot_t.x_axis, rot_t.y_axis);
        let tr = mesh_from_camera.translation;
        // Plane n·p = dist in the camera frame; p = r·dist / (n·r) on it, so
        // face x = (row0·p + tr.x) = ((row0·dist + n·tr.x)·r) / (n·r).
        let mut n = m.matrix3 * Vec3A::Z;
        let mut dist = n.dot(m.transform_point3a(Vec3A::new(0.0, 0.0, d.art.face_z)));
        if dist < 0.0 {
            // Orient n so that n·r > 0 for rays that reach the plane.
            n = -n;
            dist = -dist;
        }
        let fa = row0 * dist + n * tr.x;
        let fb = row1 * dist + n * tr.y;
        let first = self.art_rays.len() as u32;
        for l in &d.art.lines {
            let (a, b) = (glam::Vec2::from(l.a), glam::Vec2::from(l.b));
            let length = a.distance(b);
            let Some(dir) = (b - a).try_normalize() else {
                continue;
            };
            let normal = dir.perp();
            self.art_rays.push(ArtRay {
                g: fa * normal.x + fb * normal.y - n * normal.dot(a),
                h: fa * dir.x + fb * dir.y - n * dir.dot(a),
                half_width: 0.5 * l.width.max(0.0),
                length,
                reflectance: l.reflectance.max(0.0),
            });
        }
        self.art_planes.push(ArtPlane {
            n,
            face_z: d.art.face_z,
            first,
            count: self.art_rays.len() as u32 - first,
        });
        self.art_planes.len() as u32 - 1
    }

    /// Adds one mesh's triangles to the z-buffer; `print` indexes
    /// `self.prints` for a printed mesh, `tex` describes a textured one.
    fn draw(
        &mut self,
        item: &DrawItem<'_>,
        print: Option<u32>,
        art: u32,
        tex: Option<&TexSource<'_>>,
    ) {
        let m = item.mesh;
        self.cam_verts.clear();
        self.cam_verts.extend(
            m.positions
                .iter()
                .map(|&p| item.camera_from_mesh.transform_point3a(Vec3A::from(p))),
        );
        let mesh_from_camera = item.camera_from_mesh.inverse();
        let rot_t = mesh_from_camera.matrix3.transpose(); // rows of mesh_from_camera
        let rows = [rot_t.x_axis, rot_t.y_axis, rot_t.z_axis];
        let tr = mesh_from_camera.translation;
        let albedo = Vec3A::from(item.albedo);
        let seed_off = (item.texture_seed % 97) as f32 * 0.173;
        let (k, far) = (self.intrinsics, 1e4f32);
        let (w, h) = (k.width as f32, k.height as f32);
        let art_z = self
            .art_planes
            .get(art as usize)
            .map_or(f32::NAN, |p| p.face_z);
        let slot = self.corner_normals_of(m);
        let corner_n = std::mem::take(&mut self.normal_cache[slot].2);
        let albedo_rgb = (albedo.clamp(Vec3A::ZERO, Vec3A::ONE) * 256.0 + Vec3A::splat(0.5))
            .as_uvec3()
            .to_array();
        for (t, cn) in m.triangles.iter().zip(&corner_n) {
            let a = self.cam_verts[t[0] as usize];
            let b = self.cam_verts[t[1] as usize];
            let c = self.cam_verts[t[2] as usize];
            // Cheap frustum rejection (all behind the near plane or beyond far).
            if a.z < NEAR_PLANE && b.z < NEAR_PLANE && c.z < NEAR_PLANE {
                continue;
            }
            if a.z > far && b.z > far && c.z > far {
                continue;
            }
            // Outside one side of the view frustum: every vertex beyond the
            // same image border (no division needed).
            let outside = |f: &dyn Fn(Vec3A) -> bool| f(a) && f(b) && f(c);
            if outside(&|p| k.fx * p.x + (k.cx + 0.5) * p.z < 0.0)
                || outside(&|p| k.fx * p.x + (k.cx + 0.5 - w) * p.z > 0.0)
                || outside(&|p| k.fy * p.y + (k.cy + 0.5) * p.z < 0.0)
                || outside(&|p| k.fy * p.y + (k.cy + 0.5 - h) * p.z > 0.0)
            {
                continue;
            }
            let mut normal = (b - a).cross(c - a);
            let facing = normal.dot(a);
            if facing >= 0.0 {
                if m.closed {
                    continue; // back face of a closed mesh
                }
                normal = -normal;
            }
            let flip = facing >= 0.0;
            let Some(normal) = normal.try_normalize() else {
                continue;
            };
            // Lambert shading with the light fixed in the world: flat with
            // the face normal for prints, smooth (Gouraud, from the corner
            // normals) for the procedural texture.
            let light = self.light_in_camera;
            let (ambient, diffuse) = (self.ambient, 1.0 - self.ambient);
            let lambert = normal.dot(light).max(0.0);
            let base = (albedo * (ambient + diffuse * lambert) * 255.0)
                .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
            let base_rgb = [base.x as u16, base.y as u16, base.z as u16];
            let corner_shade = cn.map(|n| {
                let n = item.camera_from_mesh.matrix3 * Vec3A::from(n);
                let n = if flip { -n } else { n };
                ambient + diffuse * n.dot(light).max(0.0)
            });
            let flat = ambient + diffuse * lambert;
            let (lo, hi) = corner_shade
                .iter()
                .fold((f32::MAX, f32::MIN), |(l, h), &x| (l.min(x), h.max(x)));
            let smooth = (hi - lo >= 1e-4)
                .then(|| Barycentric::of([a, b, c]))
                .flatten();
            let (shade, shade0) = match smooth {
                Some(plane) => plane.linear(corner_shade),
                None => (Vec3A::ZERO, flat), // a flat face: its corners agree
            };
            // Planar texture projection along the dominant mesh-frame normal axis.
            let n_mesh = mesh_from_camera.matrix3 * normal;
            let an = n_mesh.abs();
            let (iu, iv) = if an.x >= an.y && an.x >= an.z {
                (1, 2)
            } else if an.y >= an.z {
                (0, 2)
            } else {
                (0, 1)
            };
            let print_plane = match print {
                Some(pi)
                    if n_mesh.z > 0.999
                        && (m.positions[t[0] as usize].z - self.prints[pi as usize].face_z)
                            .abs()
                            < 1e-5 =>
                {
                    // p = r · d / (n·r) on the plane n·p = d; the face
                    // coordinates are rows 0 and 1 of mesh_from_camera · p.
                    let d = normal.dot(a);
                    self.print_planes.push(PrintPlane {
                        a: rows[0] * d + normal * tr.x,
                        b: rows[1] * d + normal * tr.y,
                        n: normal,
                        print: pi,
                    });
                    self.print_planes.len() as u32 - 1
                }
                _ => NO_PRINT,
            };
            let tex_plane = match tex {
                Some(src) => self.add_tex_plane(src, item, t, [a, b, c], normal),
                None => NO_TEX,
            };
            // A texel's width in pixels where the triangle is nearest
            // (the magnification of the texture).
            let texel_px = k.fx * TEXEL_M / a.z.min(b.z).min(c.z).max(NEAR_PLANE);
            let tri_index = self.tris.len() as u32;
            self.tris.push(TriInfo {
                normal,
                base_rgb,
                albedo_rgb,
                shade,
                shade0,
                point_sampled: shade == Vec3A::ZERO && texel_px < 1.0,
                tex_u: rows[iu] / TEXEL_M,
                tex_u0: tr[iu] / TEXEL_M + seed_off * 37.0,
                tex_v: rows[iv] / TEXEL_M,
                tex_v0: tr[iv] / TEXEL_M + seed_off * 61.0,
                print: print_plane,
                art: if art != NO_ART
                    && n_mesh.z.abs() > 0.999
                    && (m.positions[t[0] as usize].z - art_z).abs() < 1e-5
                {
                    art
                } else {
                    NO_ART
                },
                tex: tex_plane,
            });
            // Near-plane clipping (Sutherland–Hodgman against z = NEAR_PLANE).
            let verts = [a, b, c];
            if verts.iter().all(|v| v.z >= NEAR_PLANE) {
                self.raster(verts, tri_index, w, h);
            } else {
                let mut poly: [Vec3A; 4] = [Vec3A::ZERO; 4];
                let mut np = 0;
                for i in 0..3 {
                    let (p, q) = (verts[i], verts[(i + 1) % 3]);
                    let (pin, qin) = (p.z >= NEAR_PLANE, q.z >= NEAR_PLANE);
                    if pin {
                        poly[np] = p;
                        np += 1;
                    }
                    if pin != qin {
                        let s = (NEAR_PLANE - p.z) / (q.z - p.z);
                        poly[np] = p + (q - p) * s;
                        np += 1;
                    }
                }
                for i in 1..np.saturating_sub(1) {
                    self.raster([poly[0], poly[i], poly[i + 1]], tri_index, w, h);
                }
            }
        }
        self.normal_cache[slot].2 = corner_n;
    }

    /// Index into `normal_cache` of `m`'s corner normals, computed on a
    /// miss; the least recently used entry makes room.
    fn corner_normals_of(&mut self, m: &TriMesh) -> usize {
        let key = m.fingerprint();
        self.draws += 1;
        let now = self.draws;
        if let Some(i) = self.normal_cache.iter().position(|e| e.0 == key) {
            self.normal_cache[i].1 = now;
            return i;
        }
        let mut normals = Vec::new();
        m.corner_normals(&mut normals, &mut self.corner_scratch);
        if self.normal_cache.len() < NORMAL_CACHE_SIZE {
            self.normal_cache.push((key, now, normals));
            self.normal_cache.len() - 1
        } else {
            let i = (0..self.normal_cache.len())
                .min_by_key(|&i| self.normal_cache[i].1)
                .unwrap_or(0);
            self.normal_cache[i] = (key, now, normals);
            i
        }
    }

    /// Precomputes a textured triangle's ray functions (see [`TexPlane`]);
    /// `v` are its camera-frame vertices and `normal` its unit normal
    /// facing the camera.
    fn add_tex_plane(
        &mut self,
        src: &TexSource<'_>,
        item: &DrawItem<'_>,
        t: &[u32; 3],
        v: [Vec3A; 3],
        normal: Vec3A,
    ) -> u32 {
        // n·r > 0 for the rays that see the face; p = r·d / (n·r) on it.
        let n = -normal;
        let d = n.dot(v[0]);
        let Some(plane) = Barycentric::of(v) else {
            return NO_TEX;
        };
        // A vertex attribute f, linear on the plane (g·p + h), as a ratio.
        let row = |f: [f32; 3]| {
            let (g, h) = plane.linear(f);
            g * d + n * h
        };
        let idx = t.map(|i| i as usize);
        let uv = idx.map(|i| src.uv[i]);
        let rot = item.camera_from_mesh.matrix3;
        let nrm = idx.map(|i| rot * Vec3A::from(src.normals[i]));
        self.tex_planes.push(TexPlane {
            a: row(uv.map(|q| q[0] * src.size[0])),
            b: row(uv.map(|q| q[1] * src.size[1])),
            n,
            nx: row(nrm.map(|q| q.x)),
            ny: row(nrm.map(|q| q.y)),
            nz: row(nrm.map(|q| q.z)),
            texture: src.texture,
            gloss: src.gloss,
            gloss_min_nh: if src.gloss.strength > 0.0 {
                (0.5 / (255.0 * src.gloss.strength)).powf(1.0 / src.gloss.exponent.max(1.0))
            } else {
                f32::INFINITY
            },
        });
        self.tex_planes.len() as u32 - 1
    }

    /// Scan-converts one triangle (camera frame, all z ≥ near).
    #[inline]
    fn raster(&mut self, v: [Vec3A; 3], id: u32, w: f32, h: f32) {
        let k = &self.intrinsics;
        let proj = |p: Vec3A| {
            let iz = 1.0 / p.z;
            (k.fx * p.x * iz + k.cx, k.fy * p.y * iz + k.cy, iz)
        };
        let (mut x0, mut y0, mut w0) = proj(v[0]);
        let (mut x1, mut y1, mut w1) = proj(v[1]);
        let (x2, y2, w2) = proj(v[2]);
        let mut area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0);
        if area.abs() < 1e-12 || !area.is_finite() {
            return;
        }
        if area < 0.0 {
            std::mem::swap(&mut x0, &mut x1);
            std::mem::swap(&mut y0, &mut y1);
            std::mem::swap(&mut w0, &mut w1);
            area = -area;
        }
        // Clamp before rounding: projected coordinates can be huge.
        let ymin = ceil_f(y0.min(y1).min(y2).max(0.0));
        let ymax = floor_f(y0.max(y1).max(y2).min(h - 1.0));
        let xmin_t = ceil_f(x0.min(x1).min(x2).max(0.0));
        let xmax_t = floor_f(x0.max(x1).max(x2).min(w - 1.0));
        if ymin > ymax || xmin_t > xmax_t {
            return;
        }
        // 1/z as an affine function of the pixel: iz = A x + B y + C.
        let inv_area = 1.0 / area;
        let (d1x, d1y, d2x, d2y) = (x1 - x0, y1 - y0, x2 - x0, y2 - y0);
        let (dw1, dw2) = (w1 - w0, w2 - w0);
        let ga = (dw1 * d2y - dw2 * d1y) * inv_area;
        let gb = (dw2 * d1x - dw1 * d2x) * inv_area;
        let gc = w0 - ga * x0 - gb * y0;
        // Edge i: E(x, y) = ex * (y - py) - ey * (x - px) >= 0 inside.
        let edges = [
            (x0, y0, x1 - x0, y1 - y0),
            (x1, y1, x2 - x1, y2 - y1),
            (x2, y2, x0 - x2, y0 - y2),
        ];
        let width = self.intrinsics.width as usize;
        let mut y = ymin;
        while y <= ymax {
            let (mut lo, mut hi) = (xmin_t, xmax_t);
            let mut empty = false;
            for &(px, py, ex, ey) in &edges {
                // ex*(y-py) - ey*(x-px) >= 0  <=>  ey*x <= ex*(y-py) + ey*px
                let rhs = ex * (y - py) + ey * px;
                // Bounds are clamped to the image before rounding (they can
                // be huge for slivers).
                if ey > 0.0 {
                    hi = hi.min(floor_f((rhs / ey + 1e-4).clamp(-1.0, w)));
                } else if ey < 0.0 {
                    lo = lo.max(ceil_f((rhs / ey - 1e-4).clamp(-1.0, w)));
                } else if ex * (y - py) < -1e-6 {
                    empty = true;
                }
            }
            if !empty && lo <= hi {
                let row = y as usize * width;
                let (s, e) = (lo as usize, hi as usize);
                let iz0 = ga * lo + gb * y + gc;
                let zb = &mut self.inv_z[row + s..=row + e];
                let ids = &mut self.tri_id[row + s..=row + e];
                // Branch-free depth test, so that the span vectorises.
                for (j, (z, t)) in zb.iter_mut().zip(ids.iter_mut()).enumerate() {
                    let iz = iz0 + j as i32 as f32 * ga;
                    let mask = ((iz > *z) as u32).wrapping_neg();
                    *z = f32::from_bits((iz.to_bits() & mask) | (z.to_bits() & !mask));
                    *t = (id & mask) | (*t & !mask);
                }
            }
            y += 1.0;
        }
    }

    /// Shading pass for image row `v` after [`Renderer::rasterise`]: writes
    /// the row's inverse depth, cos² of incidence and RGB8 colour (slices of
    /// `width`, `width` and `3 * width`). Rows are independent, so a sensor
    /// model can consume them while they are still in cache.
    pub fn shade_row(&self, v: usize, inv_depth: &mut [f32], cos2: &mut [f32], rgb: &mut [u8]) {
        let k = &self.intrinsics;
        let width = k.width as usize;
        let row = v * width;
        let ids = &self.tri_id[row..row + width];
        inv_depth.copy_from_slice(&self.inv_z[row..row + width]);
        let ray_x = &self.ray_x[..width];
        let ry = (v as f32 - k.cy) / k.fy;
        let mut lanes_buf = Lanes::default();
        let mut u = 0;
        while u < width {
            // A run of pixels showing the same triangle: its data are loaded
            // once and the inner loop has no branches on the id.
            let id = ids[u];
            let end = u + 1 + ids[u + 1..].iter().take_while(|&&i| i == id).count();
            if id == u32::MAX {
                cos2[u..end].fill(0.0);
                for px in rgb[3 * u..3 * end].chunks_exact_mut(3) {
                    px.copy_from_slice(&self.background);
                }
                u = end;
                continue;
            }
            let t = &self.tris[id as usize];
            // Per run: the ray-dependent parts are affine in rx.
            let (na, nb) = on_row(t.normal, ry);
            let rr0 = ry * ry + 1.0;
            if t.tex != NO_TEX {
                // Image-textured: cos² here, the colour from the texture.
                for (c2, &rx) in cos2[u..end].iter_mut().zip(&ray_x[u..end]) {
                    let nr = na * rx + nb;
                    *c2 = nr * nr / (rx * rx + rr0);
                }
                self.shade_textured(t, v, u..end, rgb);
                u = end;
                continue;
            }
            if t.point_sampled {
                self.shade_point_sampled(t, ry, u..end, inv_depth, cos2, rgb);
            } else {
                self.shade_smooth(t, ry, u..end, inv_depth, cos2, rgb, &mut lanes_buf);
            }
            if t.print != NO_PRINT {
                self.shade_printed(t, v, u..end, rgb);
            }
            if t.art != NO_ART {
                self.shade_art(t.art, v, u..end, rgb);
            }
            u = end;
        }
    }

    /// Colour and cos² of the pixels `us` of the row at `ry` that show the
    /// procedural triangle `t` when it is [`TriInfo::point_sampled`]: the
    /// face's constant colour times the nearest texel.
    fn shade_point_sampled(
        &self,
        t: &TriInfo,
        ry: f32,
        us: std::ops::Range<usize>,
        inv_depth: &[f32],
        cos2: &mut [f32],
        rgb: &mut [u8],
    ) {
        let (na, nb) = on_row(t.normal, ry);
        let rr0 = ry * ry + 1.0;
        let mask = (TEX_SIZE - 1) as i32;
        let ray_x = &self.ray_x;
        let (u, end) = (us.start, us.end);
        let (ua, ub) = on_row(t.tex_u, ry);
        let (va, vb) = on_row(t.tex_v, ry);
        let base =
            t.base_rgb[0] as u64 | (t.base_rgb[1] as u64) << 16 | (t.base_rgb[2] as u64) << 32;
        let (u0, v0) = (t.tex_u0, t.tex_v0);
        // Chunks of up to 64 pixels: first the arithmetic, with no
        // gathers so that it vectorises, then the texture lookups.
        let mut x = u;
        while x < end {
            let n = (end - x).min(64);
            let mut texel = [0u16; 64];
            let lanes = cos2[x..x + n]
                .iter_mut()
                .zip(&inv_depth[x..x + n])
                .zip(texel[..n].iter_mut())
                .enumerate();
            for (j, ((c2, &iz), tex_index)) in lanes {
                let rx = ray_x[x + j];
                // Ray r = (rx, ry, 1); point p = r / iz. One division
                // gives both cos² = (n·r)²/|r|² and z = 1/iz.
                let nr = na * rx + nb;
                let rr = rx * rx + rr0;
                let inv = 1.0 / (rr * iz);
                *c2 = nr * nr * iz * inv;
                let z = rr * inv;
                let tu = round_bits(z * (ua * rx + ub) + u0) & mask;
                let tv = round_bits(z * (va * rx + vb) + v0) & mask;
                *tex_index = (tv * TEX_SIZE as i32 + tu) as u16;
            }
            for (px, &ti) in rgb[3 * x..3 * (x + n)].chunks_exact_mut(3).zip(&texel[..n]) {
                // All three channels in one multiply: 16-bit lanes of a
                // u64 cannot carry into each other (255 · 255 < 2^16).
                let p = base * (self.texture[ti as usize] & 0xff) as u64;
                px[0] = (p >> 8) as u8;
                px[1] = (p >> 24) as u8;
                px[2] = (p >> 40) as u8;
            }
            x += n;
        }
    }

    /// Colour and cos² of the pixels `us` of the row at `ry` that show the
    /// procedural triangle `t` otherwise: the smooth shading times the
    /// bilinear texture, with the working arrays `lanes`.
    #[allow(clippy::too_many_arguments)]
    fn shade_smooth(
        &self,
        t: &TriInfo,
        ry: f32,
        us: std::ops::Range<usize>,
        inv_depth: &[f32],
        cos2: &mut [f32],
        rgb: &mut [u8],
        lanes_buf: &mut Lanes,
    ) {
        let (na, nb) = on_row(t.normal, ry);
        let rr0 = ry * ry + 1.0;
        let mask = (TEX_SIZE - 1) as i32;
        let ray_x = &self.ray_x;
        let (u, end) = (us.start, us.end);
        let (ua, ub) = on_row(t.tex_u, ry);
        let (va, vb) = on_row(t.tex_v, ry);
        let (sa, sb) = on_row(t.shade, ry);
        let (u0, v0, s0) = (t.tex_u0, t.tex_v0, t.shade0);
        let albedo = t.albedo_rgb;
        // Chunks of up to 64 pixels: first the arithmetic, with no
        // gathers so that it vectorises, then the bilinear texture
        // lookups (texel centres at integer coordinates).
        let mut x = u;
        while x < end {
            let n = (end - x).min(64);
            // 64-lane arrays, processed in whole groups of 8 lanes
            // (lanes past `n` are computed and dropped), so that the
            // loop vectorises; runs are often a few pixels long.
            let lanes = ((n + 7) & !7).min(64);
            // (The lanes hold what an earlier run left, or zeros.)
            let Lanes {
                rx,
                iz,
                c2,
                index,
                wu,
                wv,
                shade,
            } = lanes_buf;
            rx[..n].copy_from_slice(&ray_x[x..x + n]);
            iz[..n].copy_from_slice(&inv_depth[x..x + n]);
            for j in 0..lanes {
                let (rx, iz) = (rx[j], iz[j]);
                // Ray r = (rx, ry, 1); point p = r / iz. One division
                // gives both cos² = (n·r)²/|r|² and z = 1/iz.
                let nr = na * rx + nb;
                let rr = rx * rx + rr0;
                let inv = 1.0 / (rr * iz);
                c2[j] = nr * nr * iz * inv;
                let z = rr * inv;
                let (cu, cv) = (z * (ua * rx + ub) + u0, z * (va * rx + vb) + v0);
                // floor(c) up to a tie, where either neighbour gives
                // the same interpolant; the fractions in 1/256.
                let (iu, iv) = (round_bits(cu - 0.5), round_bits(cv - 0.5));
                index[j] = ((iv & mask) << 8) | (iu & mask);
                // (Clamped as floats: baseline x86-64 has no packed
                // 32-bit integer min and max.)
                wu[j] = round_bits(((cu - iu as f32) * 256.0).clamp(0.0, 256.0));
                wv[j] = round_bits(((cv - iv as f32) * 256.0).clamp(0.0, 256.0));
                // albedo ≤ 1 and shade ≤ 1: every channel ends ≤ 255.
                shade[j] = round_bits(((z * (sa * rx + sb) + s0) * 256.0).clamp(0.0, 256.0));
            }
            cos2[x..x + n].copy_from_slice(&c2[..n]);
            // The four texels of each pixel in one load (a packed quad),
            // blended in the 16-bit lanes of one integer: t00 and t10 in
            // `a`, t01 and t11 in `b`, each lane ≤ 255 · 256.
            let tex = &self.texture;
            let out = rgb[3 * x..3 * (x + n)].chunks_exact_mut(3).enumerate();
            for (j, px) in out {
                let q = tex[index[j] as usize & (TEX_SIZE * TEX_SIZE - 1)];
                let (a, b) = (q & 0x00ff_00ff, (q >> 8) & 0x00ff_00ff);
                let (u1, v1) = (wu[j] as u32, wv[j] as u32);
                let rows = a * (256 - u1) + b * u1;
                let level = (rows & 0xffff) * (256 - v1) + (rows >> 16) * v1; // ≤ 255 · 2^16
                // Texture × shade in 1/256 levels (≤ 255 · 256), then
                // × albedo (≤ 255) rounded to a level.
                // (255 · 2^16 · 256 < 2^32.)
                let lit = (level * shade[j] as u32) >> 16;
                px[0] = ((albedo[0] * lit + (1 << 15)) >> 16) as u8;
                px[1] = ((albedo[1] * lit + (1 << 15)) >> 16) as u8;
                px[2] = ((albedo[2] * lit + (1 << 15)) >> 16) as u8;
            }
            x += n;
        }
    }

    /// Scales the colour of pixels `us` of row `v` (showing a triangle on
    /// art plane `plane`) by each line's reflectance, weighted by the
    /// fraction of the pixel's footprint the line's strip covers.
    ///
    /// Along a row, `g·r` and `n·r` are affine in `rx`, so the pixels a
    /// strip can touch are found by solving two linear inequalities per
    /// line; only those (plus two pixels either side for the footprint)
    /// are shaded, so a run costs O(lines) plus the pixels on lines.
    fn shade_art(&self, plane: u32, v: usize, us: std::ops::Range<usize>, rgb: &mut [u8]) {
        let k = &self.intrinsics;
        let p = &self.art_planes[plane as usize];
        let ry = (v as f32 - k.cy) / k.fy;
        let (n_a, n_b) = (p.n.x, p.n.y * ry + p.n.z);
        let (inv_fx, inv_fy) = (1.0 / k.fx, 1.0 / k.fy);
        let rays = &self.art_rays[p.first as usize..(p.first + p.count) as usize];
        for l in rays {
            let (g_a, g_b) = (l.g.x, l.g.y * ry + l.g.z);
            let (h_a, h_b) = (l.h.x, l.h.y * ry + l.h.z);
            // |g·r| <= w n·r and -w n·r <= h·r <= (L + w) n·r, each affine
            // in rx: intersect the half-lines.
            let w = l.half_width;
            let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
            let mut clip = |a: f32, b: f32| {
                // a·rx + b <= 0
                if a > 0.0 {
                    hi = hi.min(-b / a);
                } else if a < 0.0 {
                    lo = lo.max(-b / a);
                } else if b > 0.0 {
                    lo = f32::INFINITY;
                }
            };
            clip(g_a - w * n_a, g_b - w * n_b);
            clip(-g_a - w * n_a, -g_b - w * n_b);
            clip(-h_a - w * n_a, -h_b - w * n_b);
            clip(h_a - (l.length + w) * n_a, h_b - (l.length + w) * n_b);
            if !(lo <= hi) {
                continue;
            }
            let x_lo = (lo * k.fx + k.cx - 2.0).max(us.start as f32);
            let x_hi = (hi * k.fx + k.cx + 2.0).min(us.end as f32 - 1.0);
            if !(x_lo <= x_hi) {
                continue;
            }
            let (s, e) = (ceil_f(x_lo) as usize, floor_f(x_hi) as usize);
            for u in s..=e {
                let rx = self.ray_x[u];
                let nr = n_a * rx + n_b;
                if !(nr > 0.0) {
                    continue;
                }
                let inv = 1.0 / nr;
                let (gr, hr) = (g_a * rx + g_b, h_a * rx + h_b);
                let (d, t) = (gr * inv, hr * inv);
                // Footprint of the pixel across (d) and along (t) the line:
                // |∂/∂u| + |∂/∂v| of each, metres.
                let inv2 = inv * inv;
                let sd = ((l.g.x * nr - p.n.x * gr) * inv2 * inv_fx).abs()
                    + ((l.g.y * nr - p.n.y * gr) * inv2 * inv_fy).abs();
                let st = ((l.h.x * nr - p.n.x * hr) * inv2 * inv_fx).abs()
                    + ((l.h.y * nr - p.n.y * hr) * inv2 * inv_fy).abs();
                let cover = overlap(d, sd, -w, w) * overlap(t, st, 0.0, l.length);
                if cover <= 0.0 {
                    continue;
                }
                let f = 1.0 + cover * (l.reflectance - 1.0);
                for c in &mut rgb[3 * u..3 * u + 3] {
                    *c = (*c as f32 * f + 0.5).min(255.0) as u8;
                }
            }
        }
    }

    /// Overwrites the colour of pixels `us` of row `v`, which show the
    /// textured triangle `t`: filtered texture × (ambient + Lambert) with
    /// the interpolated normal, plus the Blinn–Phong highlight.
    fn shade_textured(&self, t: &TriInfo, v: usize, us: std::ops::Range<usize>, rgb: &mut [u8]) {
        let p = &self.tex_planes[t.tex as usize];
        let tex = &self.textures[p.texture as usize];
        let k = &self.intrinsics;
        let ry = (v as f32 - k.cy) / k.fy;
        let (inv_fx, inv_fy) = (1.0 / k.fx, 1.0 / k.fy);
        let light = self.light_in_camera;
        let (ambient, diffuse) = (self.ambient, 1.0 - self.ambient);
        let gloss = p.gloss;
        for u in us {
            let r = Vec3A::new(self.ray_x[u], ry, 1.0);
            let nr = p.n.dot(r);
            if !(nr > 0.0) {
                continue;
            }
            let inv = 1.0 / nr;
            let (ar, br) = (p.a.dot(r), p.b.dot(r));
            let (x, y) = (ar * inv, br * inv);
            // Texel derivatives along the row (x) and down the column (y).
            let inv2 = inv * inv;
            let d_dx = [
                (p.a.x * nr - p.n.x * ar) * inv2 * inv_fx,
                (p.b.x * nr - p.n.x * br) * inv2 * inv_fx,
            ];
            let d_dy = [
                (p.a.y * nr - p.n.y * ar) * inv2 * inv_fy,
                (p.b.y * nr - p.n.y * br) * inv2 * inv_fy,
            ];
            let albedo = tex.sample(x, y, d_dx, d_dy);
            let normal = Vec3A::new(p.nx.dot(r), p.ny.dot(r), p.nz.dot(r)).normalize_or(t.normal);
            let lambert = normal.dot(light).max(0.0);
            let mut c = Vec3A::from(albedo) * (ambient + diffuse * lambert);
            if lambert > 0.0 && p.gloss_min_nh < 1.0 {
                let half = (light - r.normalize()).normalize_or_zero();
                let nh = normal.dot(half);
                if nh > p.gloss_min_nh {
                    c += Vec3A::splat(255.0 * gloss.strength * nh.powf(gloss.exponent));
                }
            }
            let c = c.clamp(Vec3A::ZERO, Vec3A::splat(255.0)) + Vec3A::splat(0.5);
            let px = &mut rgb[3 * u..3 * u + 3];
            px[0] = c.x as u8;
            px[1] = c.y as u8;
            px[2] = c.z as u8;
        }
    }

    /// Overwrites the colour of pixels `us` of row `v`, which show the
    /// printed triangle `t`: paper × lighting, darkened by the ink fraction
    /// of each pixel's footprint.
    fn shade_printed(&self, t: &TriInfo, v: usize, us: std::ops::Range<usize>, rgb: &mut [u8]) {
        let plane = &self.print_planes[t.print as usize];
        let print = &self.prints[plane.print as usize];
        let k = &self.intrinsics;
        let face = |x: f32, y: f32| {
            let r = Vec3A::new((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0);
            let nr = plane.n.dot(r);
            [plane.a.dot(r) / nr, plane.b.dot(r) / nr]
        };
        let base =
            t.base_rgb[0] as u64 | (t.base_rgb[1] as u64) << 16 | (t.base_rgb[2] as u64) << 32;
        let y = v as f32;
        let n = PRINT_SAMPLES;
        let offset = |i: usize| (i as f32 + 0.5) / n as f32 - 0.5;
        for u in us {
            let x = u as f32;
            let corners = [
                face(x - 0.5, y - 0.5),
                face(x + 0.5, y - 0.5),
                face(x - 0.5, y + 0.5),
                face(x + 0.5, y + 0.5),
            ];
            let lo = corners
                .iter()
                .fold([f32::MAX; 2], |m, c| [m[0].min(c[0]), m[1].min(c[1])]);
            let hi = corners
                .iter()
                .fold([f32::MIN; 2], |m, c| [m[0].max(c[0]), m[1].max(c[1])]);
            let ink = match print.uniform(lo, hi) {
                Some(ink) => ink as u32 as f32,
                None => {
                    let count: u32 = (0..n)
                        .map(|i| {
                            let j = i * PRINT_LATTICE_G % n;
                            let [fx, fy] = face(x + offset(i), y + offset(j));
                            print.is_ink(fx, fy) as u32
                        })
                        .sum();
                    count as f32 / n as f32
                }
            };
            let level = ((1.0 - ink * (1.0 - print.ink_ratio)) * 255.0 + 0.5) as u64;
            let p = base * level;
            let px = &mut rgb[3 * u..3 * u + 3];
            px[0] = (p >> 8) as u8;
            px[1] = (p >> 24) as u8;
            px[2] = (p >> 40) as u8;
        }
    }
}

impl IdealFrame {
    /// An empty frame (buffers are sized by the first render).
    pub fn new() -> Self {
        Self {
            inv_depth: Vec::new(),
            cos2_incidence: Vec::new(),
            colour: Vec::new(),
        }
    }
}

impl Default for IdealFrame {
    fn default() -> Self {
        Self::new()
    }
}

/// A tileable three-octave value-noise texture with values in `[0.55, 1.0]`
/// (as 8-bit levels, 140–255):
/// blotches of several sizes, so that 8x8 block matching has structure at
/// any distance and no period within a block's search window.
fn value_noise_texture(seed: u64) -> Box<[u8; TEX_SIZE * TEX_SIZE]> {
    let mut state = seed | 1;
    let mut next = || {
        // splitmix64
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut tex = vec![0.0f32; TEX_SIZE * TEX_SIZE];
    let mut total = 0.0;
    for (cells, weight) in [(8usize, 0.5f32), (32, 0.3), (128, 0.2)] {
        total += weight;
        let grid: Vec<f32> = (0..cells * cells).map(|_| next()).collect();
        let step = TEX_SIZE as f32 / cells as f32;
        for y in 0..TEX_SIZE {
            for x in 0..TEX_SIZE {
                let (fx, fy) = (x as f32 / step, y as f32 / step);
                let (ix, iy) = (fx as usize, fy as usize);
                let (sx, sy) = (smooth(fx - ix as f32), smooth(fy - iy as f32));
                let g = |i: usize, j: usize| grid[(j % cells) * cells + (i % cells)];
                let top = g(ix, iy) * (1.0 - sx) + g(ix + 1, iy) * sx;
                let bot = g(ix, iy + 1) * (1.0 - sx) + g(ix + 1, iy + 1) * sx;
                tex[y * TEX_SIZE + x] += weight * (top * (1.0 - sy) + bot * sy);
            }
        }
    }
    let mut out = Box::new([0u8; TEX_SIZE * TEX_SIZE]);
    for (o, t) in out.iter_mut().zip(&tex) {
        *o = ((0.55 + 0.45 * (t / total)) * 255.0) as u8;
    }
    out
}

/// Per-pixel working arrays of [`Renderer::shade_row`]'s smooth path, one
/// chunk of up to 64 pixels, allocated once per row.
struct Lanes {
    rx: [f32; 64],
    iz: [f32; 64],
    c2: [f32; 64],
    index: [i32; 64],
    wu: [i32; 64],
    wv: [i32; 64],
    shade: [i32; 64],
}

impl Default for Lanes {
    fn default() -> Self {
        Self {
            rx: [0.0; 64],
            iz: [1.0; 64],
            c2: [0.0; 64],
            index: [0; 64],
            wu: [0; 64],
            wv: [0; 64],
            shade: [0; 64],
        }
    }
}

/// Barycentric coordinates on a camera-frame triangle `a, b, c`: a point
/// `p` of its plane is `a + s (b − a) + t (c − a)` with `s = sv · (p − a)`
/// and `t = tv · (p − a)`.
struct Barycentric {
    a: Vec3A,
    sv: Vec3A,
    tv: Vec3A,
}

impl Barycentric {
    /// `None` for a degenerate (or non-finite) triangle.
    fn of([a, b, c]: [Vec3A; 3]) -> Option<Self> {
        let (e1, e2) = (b - a, c - a);
        let cross = e1.cross(e2);
        let nn = cross.length_squared();
        if !(nn > 0.0) || !nn.is_finite() {
            return None;
        }
        Some(Self {
            a,
            sv: e2.cross(cross) / nn,
            tv: cross.cross(e1) / nn,
        })
    }

    /// The function `g·p + h` of a point `p` of the plane that takes the
    /// values `f` at the vertices (barycentric interpolation), as `(g, h)`.
    fn linear(&self, f: [f32; 3]) -> (Vec3A, f32) {
        let g = self.sv * (f[1] - f[0]) + self.tv * (f[2] - f[0]);
        (g, f[0] - g.dot(self.a))
    }
}

/// Packs each texel's 2x2 block (itself, right, below, below-right,
/// wrapping) into one `u32`, low byte first.
fn texel_quads(tex: &[u8; TEX_SIZE * TEX_SIZE]) -> Box<[u32; TEX_SIZE * TEX_SIZE]> {
    let mut out = Box::new([0u32; TEX_SIZE * TEX_SIZE]);
    let m = TEX_SIZE - 1;
    for y in 0..TEX_SIZE {
        for x in 0..TEX_SIZE {
            let at = |dx: usize, dy: usize| tex[((y + dy) & m) * TEX_SIZE + ((x + dx) & m)] as u32;
            out[y * TEX_SIZE + x] = at(0, 0) | at(1, 0) << 8 | at(0, 1) << 16 | at(1, 1) << 24;
        }
    }
    out
}

/// `round(x)` for `|x| < 2^22` without a float-to-int conversion (which
/// Rust saturates, at the cost of compares and moves in the hottest loop):
/// adding 1.5·2^23 leaves the rounded value in the low mantissa bits.
#[inline(always)]
pub(crate) fn round_bits(x: f32) -> i32 {
    ((x + 12_582_912.0).to_bits() as i32).wrapping_sub(0x4B40_0000)
}

/// `floor(x)` for `|x| < 2^22`, without libm's `floorf` (a call on
/// baseline x86-64).
#[inline(always)]
fn floor_f(x: f32) -> f32 {
    let r = round_bits(x) as f32;
    if r > x { r - 1.0 } else { r }
}

/// `ceil(x)` for `|x| < 2^22`.
#[inline(always)]
fn ceil_f(x: f32) -> f32 {
    let r = round_bits(x) as f32;
    if r < x { r + 1.0 } else { r }
}

/// Fraction of the interval `[x − s/2, x + s/2]` inside `[lo, hi]` (1 or 0
/// for a zero-width interval inside or outside).
#[inline]
fn overlap(x: f32, s: f32, lo: f32, hi: f32) -> f32 {
    if !(s > 1e-9) {
        return (x >= lo && x <= hi) as u32 as f32;
    }
    let (a, b) = (x - 0.5 * s, x + 0.5 * s);
    ((b.min(hi) - a.max(lo)) / s).clamp(0.0, 1.0)
}

fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane_at(z: f32) -> TriMesh {
        TriMesh::cuboid(Vec3::new(4.0, 4.0, 0.01)).clone_translated(Vec3::new(0.0, 0.0, z + 0.005))
    }

    impl TriMesh {
        fn clone_translated(&self, t: Vec3) -> TriMesh {
            let mut m = TriMesh {
                closed: self.closed,
                ..Default::default()
            };
            m.append_transformed(self, |p| p + t);
            m
        }
    }

    #[test]
    fn round_bits_rounds_to_nearest() {
        for x in [
            -3.7f32,
            -2.5,
            -0.2,
            0.0,
            0.49,
            0.51,
            1.5,
            255.4,
            4_000_000.6,
        ] {
            assert_eq!(round_bits(x), x.round_ties_even() as i32, "{x}");
            assert_eq!(floor_f(x), x.floor(), "{x}");
            assert_eq!(ceil_f(x), x.ceil(), "{x}");
        }
    }

    #[test]
    fn fronto_parallel_plane_has_exact_depth_everywhere() {
        let mesh = plane_at(1.0);
        let mut r = Renderer::new(Intrinsics::kinect_v1());
        let mut out = IdealFrame::new();
        let item = DrawItem {
            mesh: &mesh,
            camera_from_mesh: Affine3A::IDENTITY,
            albedo: Vec3::ONE,
            texture_seed: 0,
        };
        r.render(&[item], Vec3::NEG_Z, &mut out);
        for (i, &iz) in out.inv_depth.iter().enumerate() {
            assert!((1.0 / iz - 1.0).abs() < 1e-6, "pixel {i}: {}", 1.0 / iz);
        }
        assert!(out.cos2_incidence[240 * 640 + 320] > 0.9999);
        // Corner pixels see the plane obliquely: cos = z / |p|.
        let c2 = out.cos2_incidence[0];
        let p = Vec3::new(-319.5 / 525.0, -239.5 / 525.0, 1.0);
        assert!((c2 - 1.0 / p.length_squared()).abs() < 1e-5);
    }

    /// Renders `items` under light direction `light`, colour only.
    fn colour_of(r: &mut Renderer, items: &[DrawItem<'_>], light: Vec3) -> Vec<u8> {
        let mut out = IdealFrame::new();
        r.render(items, light, &mut out);
        out.colour
    }

    #[test]
    fn round_meshes_are_shaded_smoothly_and_box_faces_flat() {
        // The ratio of two renders under different lights cancels albedo and
        // texture and leaves the shading: smooth over a sphere (its facets
        // are 22.5° apart, which flat shading would show as steps of about
        // 0.1), constant on a face of a box.
        let sphere = TriMesh::sphere(0.1);
        let cube = TriMesh::cuboid(Vec3::splat(0.12));
        let items = [
            DrawItem {
                mesh: &sphere,
                camera_from_mesh: Affine3A::from_translation(Vec3::new(-0.12, 0.0, 0.6)),
                albedo: Vec3::splat(0.9),
                texture_seed: 0,
            },
            DrawItem {
                mesh: &cube,
                camera_from_mesh: Affine3A::from_translation(Vec3::new(0.12, 0.0, 0.6)),
                albedo: Vec3::splat(0.9),
                texture_seed: 1,
            },
        ];
        let mut r = Renderer::new(Intrinsics::kinect_v1());
        let a = colour_of(&mut r, &items, Vec3::NEG_Z);
        let b = colour_of(&mut r, &items, Vec3::new(0.5, 0.3, -1.0));
        let ratio = |u: usize, v: usize| {
            let i = 3 * (v * 640 + u) + 1;
            f32::from(b[i]) / f32::from(a[i])
        };
        // The sphere's centre projects to u = 320 − 0.12 / 0.6 · 525 = 215,
        // its radius to about 88 px: look inside 60 px.
        let mut worst = 0.0f32;
        for v in 180..300 {
            for u in 155..275 {
                let (du, dv) = (u as f32 - 215.0, v as f32 - 239.5);
                if du * du + dv * dv < 60.0 * 60.0 {
                    worst = worst.max((ratio(u + 1, v) - ratio(u, v)).abs());
                }
            }
        }
        assert!(
            worst < 0.03,
            "shading steps of {worst} between neighbours on the sphere"
        );
        // The cube's front face spans u = 320 + (0.06..0.18) / 0.54 · 525.
        let face: Vec<f32> = (200..280)
            .flat_map(|v| (390..480).map(move |u| (u, v)))
            .map(|(u, v)| ratio(u, v))
            .collect();
        // Ambient 0.35 plus Lambert: 1 under the first light, 0.35 + 0.65 ·
        // n·l = 0.9115 under the second; 8-bit rounding of levels of
        // 126–230 moves each ratio by less than 0.008.
        let expected = 0.35 + 0.65 / Vec3::new(0.5, 0.3, -1.0).length();
        for x in face {
            assert!(
                (x - expected).abs() < 0.008,
                "a flat face's shading ratio {x}, not {expected}"
            );
        }
    }

    #[test]
    fn procedural_texture_is_interpolated_between_texels() {
        // At 0.5 m a pixel spans 0.95 mm of a plane and a texel 2.5 mm:
        // nearest-texel lookup would step by whole texel differences
        // between neighbouring pixels, bilinear by about 0.4 of them.
        let mesh = plane_at(0.5);
        let mut r = Renderer::new(Intrinsics::kinect_v1());
        r.ambient = 1.0; // texture only
        let item = DrawItem {
            mesh: &mesh,
            camera_from_mesh: Affine3A::IDENTITY,
            albedo: Vec3::ONE,
            texture_seed: 0,
        };
        let c = colour_of(&mut r, &[item], Vec3::NEG_Z);
        let tex = value_noise_texture(0x5eed_7e47);
        let texel_step = (0..TEX_SIZE * TEX_SIZE)
            .map(|i| {
                let right = (i / TEX_SIZE) * TEX_SIZE + (i + 1) % TEX_SIZE;
                let below = (i + TEX_SIZE) % (TEX_SIZE * TEX_SIZE);
                tex[i].abs_diff(tex[right]).max(tex[i].abs_diff(tex[below]))
            })
            .max()
            .unwrap();
        let mut pixel_step = 0u8;
        for v in 100..380 {
            for u in 100..540 {
                let i = 3 * (v * 640 + u);
                pixel_step = pixel_step
                    .max(c[i].abs_diff(c[i + 3]))
                    .max(c[i].abs_diff(c[i + 3 * 640]));
            }
        }
        assert!(
            texel_step >= 8,
            "texture too flat for the test: {texel_step}"
        );
        assert!(
            f32::from(pixel_step) <= 0.5 * f32::from(texel_step) + 1.0,
            "neighbouring pixels differ by up to {pixel_step} levels, texels by {texel_step}"
        );
    }

    #[test]
    fn nearer_surface_wins_and_back_faces_are_culled() {
        let far = plane_at(2.0);
        let near = TriMesh::cuboid(Vec3::new(0.2, 0.2, 0.2)); // centred at z = 1
        let mut r = Renderer::new(Intrinsics::kinect_v1());
        let mut out = IdealFrame::new();
        let items = [
            DrawItem {
                mesh: &far,
                camera_from_mesh: Affine3A::IDENTITY,
                albedo: Vec3::ONE,
                texture_seed: 0,
            },
            DrawItem {
                mesh: &near,
                camera_from_mesh: Affine3A::from_translation(Vec3::new(0.0, 0.0, 1.0)),
                albedo: Vec3::ONE,
                texture_seed: 1,
            },
        ];
        r.render(&items, Vec3::NEG_Z, &mut out);
        // The cube's front face at z = 0.9 covers the centre, not its back face at 1.1.
        assert!((1.0 / out.inv_depth[240 * 640 + 320] - 0.9).abs() < 1e-6);
        // The cube spans ±0.1 m at 0.9 m: ±58 px; beyond it the far plane.
        assert!((1.0 / out.inv_depth[240 * 640 + 320 + 70] - 2.0).abs() < 1e-6);
        // Order of drawing does not matter.
        let mut out2 = IdealFrame::new();
        r.render(&[items[1], items[0]], Vec3::NEG_Z, &mut out2);
        assert_eq!(out.inv_depth, out2.inv_depth);
    }

    #[test]
    fn geometry_behind_the_camera_is_clipped_not_wrapped() {
        // A plane passing through the camera (tilted floor): nothing at z < near.
        let floor = TriMesh::cuboid(Vec3::new(10.0, 0.01, 10.0));
        let mut r = Renderer::new(Intrinsics::kinect_v1());
        let mut out = IdealFrame::new();
        let item = DrawItem {
            mesh: &floor,
            camera_from_mesh: Affine3A::from_translation(Vec3::new(0.0, 0.5, 0.0)),
            albedo: Vec3::ONE,
            texture_seed: 0,
        };
        r.render(&[item], Vec3::NEG_Y, &mut out);
        // Upper half sees nothing (floor is below), lower rows see the floor at
        // z = fy * 0.5 / (v - cy) (top of the slab at y = 0.495).
        assert_eq!(out.inv_depth[100 * 640 + 320], 0.0);
        let v = 400usize;
        let expect = 525.0 * 0.495 / (v as f32 - 239.5);
        let z = 1.0 / out.inv_depth[v * 640 + 320];
        assert!((z - expect).abs() < 1e-4, "{z}");
    }

    /// A `side` x `side` m square facing the camera (normal −z) at depth
    /// `z`, textured with `tex` (u along +x, v along +y).
    fn textured_square(side: f32, tex: Texture) -> TexturedMesh {
        let h = 0.5 * side;
        let mesh = TriMesh {
            positions: vec![
                Vec3::new(-h, -h, 0.0),
                Vec3::new(h, -h, 0.0),
                Vec3::new(h, h, 0.0),
                Vec3::new(-h, h, 0.0),
            ],
            // Counter-clockwise seen from the camera at −z.
            triangles: vec![[0, 2, 1], [0, 3, 2]],
            closed: true,
        };
        let uv = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let normals = vec![Vec3::NEG_Z; 4];
        TexturedMesh::new(mesh, uv, Some(normals), std::sync::Arc::new(tex)).unwrap()
    }

    fn checker(size: usize, square: usize) -> Texture {
        let mut rgb = vec![0u8; 3 * size * size];
        for y in 0..size {
            for x in 0..size {
                if ((x / square) + (y / square)).is_multiple_of(2) {
                    rgb[3 * (y * size + x)..3 * (y * size + x) + 3].fill(255);
                }
            }
        }
        Texture::from_rgb8(size as u32, size as u32, rgb).unwrap()
    }

    fn render_textured(r: &mut Renderer, items: &[TexturedItem<'_>], light: Vec3) -> IdealFrame {
        let mut out = IdealFrame::new();
        r.rasterise_textured(&[], &[], &[], items, light);
        let k = *r.intrinsics();
        let (w, h) = (k.width as usize, k.height as usize);
        out.inv_depth.resize(w * h, 0.0);
        out.cos2_incidence.resize(w * h, 0.0);
        out.colour.resize(3 * w * h, 0);
        for v in 0..h {
            r.shade_row(
                v,
                &mut out.inv_depth[v * w..(v + 1) * w],
                &mut out.cos2_incidence[v * w..(v + 1) * w],
                &mut out.colour[3 * v * w..3 * (v + 1) * w],
            );
        }
        out
    }

    #[test]
    fn textured_square_shows_its_checker_edges_where_they_project() {
        // 0.2 m square, 8 x 8 checker squares of 2.5 cm, turned 20° about
        // the vertical axis at 0.8 m: perspective-correct or not shows.
        let mesh = textured_square(0.2, checker(256, 32));
        let k = Intrinsics::kinect_v1();
        let mut r = Renderer::new(k);
        r.ambient = 1.0; // texture only
        let pose = Affine3A::from_translation(Vec3::new(0.0, 0.0, 0.8))
            * Affine3A::from_rotation_y(20f32.to_radians());
        let item = TexturedItem {
            mesh: &mesh,
            camera_from_mesh: pose,
            gloss: Gloss::MATTE,
        };
        let out = render_textured(&mut r, &[item], Vec3::NEG_Z);
        // Row through the middle of checker row 3 (y = −0.0125 m on the square).
        let p = pose.transform_point3(Vec3::new(0.0, -0.0125, 0.0));
        let v = k.project(p).unwrap().y.round() as usize;
        let lum = |u: usize| out.colour[3 * (v * 640 + u)] as f32;
        let mut checked = 0;
        for col in 1..8 {
            // Vertical edge between checker columns col − 1 and col.
            let x = -0.1 + 0.025 * col as f32;
            // The ray of row v meets the square at some y; the edge is the
            // line x = const on the square, projected.
            let e0 = k
                .project(pose.transform_point3(Vec3::new(x, -0.05, 0.0)))
                .unwrap();
            let e1 = k
                .project(pose.transform_point3(Vec3::new(x, 0.05, 0.0)))
                .unwrap();
            let expect = e0.x + (e1.x - e0.x) * (v as f32 - e0.y) / (e1.y - e0.y);
            // Sub-pixel crossing of the 50% level around it.
            let u0 = expect.floor() as usize - 2;
            let crossing = (u0..u0 + 4).find_map(|u| {
                let (a, b) = (lum(u) - 127.5, lum(u + 1) - 127.5);
                (a * b < 0.0).then(|| u as f32 + a / (a - b))
            });
            let found = crossing.unwrap_or_else(|| panic!("no edge near {expect}"));
            assert!(
                (found - expect).abs() < 0.5,
                "edge {col}: {found} vs {expect}"
            );
            checked += 1;
        }
        assert_eq!(checked, 7);
        // Inside a checker square the colour is the texel's.
        let c = k
            .project(pose.transform_point3(Vec3::new(-0.0875, -0.0875, 0.0)))
            .unwrap();
        assert_eq!(
            out.colour[3 * (c.y.round() as usize * 640 + c.x.round() as usize)],
            255
        );
    }

    #[test]
    fn far_minified_checker_averages_to_grey_without_moire() {
        // A one-texel checker of 1024² texels over 0.5 m at 3 m: about 0.085
        // px per texel. Point sampling would alias it into blotches of 0 and
        // 255; filtered, every pixel is grey.
        let mesh = textured_square(0.5, checker(1024, 1));
        let k = Intrinsics::kinect_v1();
        let mut r = Renderer::new(k);
        r.ambient = 1.0;
        let pose = Affine3A::from_translation(Vec3::new(0.0, 0.0, 3.0))
            * Affine3A::from_rotation_y(30f32.to_radians());
        let item = TexturedItem {
            mesh: &mesh,
            camera_from_mesh: pose,
            gloss: Gloss::MATTE,
        };
        let out = render_textured(&mut r, &[item], Vec3::NEG_Z);
        let mut n = 0;
        let mut worst = 0.0f32;
        for v in 220..260 {
            for u in 300..340 {
                if out.inv_depth[v * 640 + u] > 0.0 {
                    let c = out.colour[3 * (v * 640 + u)] as f32;
                    worst = worst.max((c - 127.5).abs());
                    n += 1;
                }
            }
        }
        assert!(n > 1000, "{n} pixels on the square");
        assert!(worst < 6.0, "a pixel is {worst} levels from grey");
    }

    #[test]
    fn gloss_brightens_only_near_the_mirror_direction() {
        let grey = Texture::from_rgb8(4, 4, vec![100; 48]).unwrap();
        let mesh = textured_square(1.0, grey);
        let k = Intrinsics::kinect_v1();
        let mut r = Renderer::new(k);
        // Light from up-left of the camera: the mirror point of a plane at
        // z = 1 facing the camera lies where the half-vector is the normal.
        let light = Vec3::new(-0.3, -0.2, -1.0).normalize();
        let pose = Affine3A::from_translation(Vec3::new(0.0, 0.0, 1.0));
        let mut item = TexturedItem {
            mesh: &mesh,
            camera_from_mesh: pose,
            gloss: Gloss::MATTE,
        };
        let matte = render_textured(&mut r, &[item], light);
        item.gloss = Gloss {
            strength: 0.8,
            exponent: 200.0,
        };
        let glossy = render_textured(&mut r, &[item], light);
        // Mirror point: the half-vector of the light and the view
        // direction −p/|p| is the normal −z there, so p ∝ (lx, ly, −lz).
        let m = k.project(Vec3::new(-0.3, -0.2, 1.0)).unwrap();
        let at = |f: &IdealFrame, u: f32, v: f32| {
            f.colour[3 * (v.round() as usize * 640 + u.round() as usize)] as i32
        };
        assert!(at(&glossy, m.x, m.y) >= 250, "{}", at(&glossy, m.x, m.y)); // saturates
        assert!(at(&glossy, m.x, m.y) - at(&matte, m.x, m.y) > 100);
        // Far from it, nothing changes.
        for (u, v) in [(620.0, 20.0), (620.0, 460.0), (20.0, 460.0)] {
            assert!((at(&glossy, u, v) - at(&matte, u, v)).abs() <= 1, "{u},{v}");
        }
    }
}
