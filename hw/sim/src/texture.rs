//! Image textures for meshes: an RGB8 image with its mip-map chain, a mesh
//! whose vertices carry texture coordinates and normals, and the filtered
//! lookup the renderer does per pixel ([`crate::render::Renderer::rasterise_textured`]).
//!
//! The zoom camera sees one printed face from about 0.2 texels per pixel
//! (magnified, at its tightest zoom) to 4 or more (minified, at its widest,
//! or in the Kinect), so a lookup is *anisotropic trilinear*: the pixel's
//! footprint in the texture is the parallelogram spanned by the derivatives
//! of the texture coordinates along the image rows and columns; up to
//! [`MAX_ANISOTROPY`] trilinear probes (one per 1.25 units of aspect ratio,
//! rounded up) are spread along its longer side, each at the mip level
//! whose texels match the footprint's longer side divided by the probe
//! count (or its shorter side, if that is larger). Magnified
//! texels are interpolated bilinearly. The mip chain is built by 2x2 box
//! averaging, so a minified pattern converges to its mean rather than to a
//! moiré of samples.

use std::sync::Arc;

use glam::Vec3;

use crate::SimError;
use crate::mesh::TriMesh;

/// Most trilinear probes per pixel along the footprint's longer side.
pub const MAX_ANISOTROPY: usize = 8;

/// One level of a mip chain: row-major RGB8.
#[derive(Clone, Debug, PartialEq)]
struct Level {
    width: usize,
    height: usize,
    /// `width / width₀`, the texel scale of this level relative to level 0.
    scale_x: f32,
    /// `height / height₀`.
    scale_y: f32,
    rgb: Vec<u8>,
}

/// An RGB8 texture image with its mip-map chain (each level half the size
/// of the one before, by 2x2 box averaging, down to 1x1).
///
/// Texture coordinates `(u, v)` are in `[0, 1]` across the whole image:
/// `u` along the columns (left to right), `v` along the rows (top to
/// bottom); texel `(i, j)` has its centre at `((i + ½)/width, (j + ½)/height)`.
/// Lookups outside `[0, 1]` repeat the edge texels (clamp to edge).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    levels: Vec<Level>,
}

impl Texture {
    /// A texture from row-major RGB8 data (`3 · width · height` bytes).
    ///
    /// # Errors
    /// [`SimError::InvalidArgument`] for a zero size or a data length that
    /// does not match it.
    pub fn from_rgb8(width: u32, height: u32, rgb: Vec<u8>) -> Result<Self, SimError> {
        let (w, h) = (width as usize, height as usize);
        if w == 0 || h == 0 {
            return Err(SimError::InvalidArgument(format!(
                "texture size {width}x{height} is empty"
            )));
        }
        if rgb.len() != 3 * w * h {
            return Err(SimError::InvalidArgument(format!(
                "texture {width}x{height} needs {} bytes of RGB8, got {}",
                3 * w * h,
                rgb.len()
            )));
        }
        let mut levels = vec![Level {
            width: w,
            height: h,
            scale_x: 1.0,
            scale_y: 1.0,
            rgb,
        }];
        while let Some(last) = levels.last()
            && (last.width > 1 || last.height > 1)
        {
            let next = downsample(last, w, h);
            levels.push(next);
        }
        Ok(Self { levels })
    }

    /// A 1x1 texture of one colour (linear RGB in `[0, 1]`).
    pub fn uniform(colour: Vec3) -> Self {
        let c = (colour.clamp(Vec3::ZERO, Vec3::ONE) * 255.0 + Vec3::splat(0.5)).to_array();
        Self {
            levels: vec![Level {
                width: 1,
                height: 1,
                scale_x: 1.0,
                scale_y: 1.0,
                rgb: c.iter().map(|&v| v as u8).collect(),
            }],
        }
    }

    /// Width of the full-resolution image, texels.
    pub fn width(&self) -> u32 {
        self.levels[0].width as u32
    }

    /// Height of the full-resolution image, texels.
    pub fn height(&self) -> u32 {
        self.levels[0].height as u32
    }

    /// Number of mip levels, including the full-resolution image.
    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// The full-resolution texel at column `x`, row `y` (clamped to the
    /// image).
    pub fn texel(&self, x: u32, y: u32) -> [u8; 3] {
        let l = &self.levels[0];
        let (x, y) = (
            (x as usize).min(l.width - 1),
            (y as usize).min(l.height - 1),
        );
        let i = 3 * (y * l.width + x);
        [l.rgb[i], l.rgb[i + 1], l.rgb[i + 2]]
    }

    /// Bytes held by all levels.
    pub fn memory_bytes(&self) -> usize {
        self.levels.iter().map(|l| l.rgb.len()).sum()
    }

    /// Bilinear lookup in level `level` at level-0 texel coordinates
    /// `(x, y)` (texel centres at `i + ½`), RGB in 8-bit levels.
    #[inline]
    fn bilinear(&self, level: usize, x: f32, y: f32) -> Vec3 {
        let l = &self.levels[level];
        let fx = (x * l.scale_x - 0.5).clamp(0.0, (l.width - 1) as f32);
        let fy = (y * l.scale_y - 0.5).clamp(0.0, (l.height - 1) as f32);
        let (x0, y0) = (fx as usize, fy as usize);
        let (tx, ty) = (fx - x0 as f32, fy - y0 as f32);
        // The 2x2 neighbourhood as offsets from the first texel (0 at the
        // last column or row: clamp to edge), fetched from one slice.
        let dx = if x0 + 1 < l.width { 3 } else { 0 };
        let dy = if y0 + 1 < l.height { 3 * l.width } else { 0 };
        let i = 3 * (y0 * l.width + x0);
        let Some(p) = l.rgb.get(i..i + dx + dy + 3) else {
            return Vec3::ZERO; // unreachable: the clamps keep i in range
        };
        let at = |o: usize| Vec3::new(p[o] as f32, p[o + 1] as f32, p[o + 2] as f32);
        let top = at(0).lerp(at(dx), tx);
        let bottom = at(dy).lerp(at(dy + dx), tx);
        top.lerp(bottom, ty)
    }

    /// Trilinear lookup: bilinear in the two levels around `lod` (log2 of
    /// the footprint in level-0 texels), blended.
    #[inline]
    fn trilinear(&self, lod: f32, x: f32, y: f32) -> Vec3 {
        let top = (self.levels.len() - 1) as f32;
        let lod = lod.clamp(0.0, top);
        let l0 = lod as usize;
        let t = lod - l0 as f32;
        let a = self.bilinear(l0, x, y);
        if t <= 1e-3 || l0 + 1 >= self.levels.len() {
            return a;
        }
        a.lerp(self.bilinear(l0 + 1, x, y), t)
    }

    /// Filtered colour (8-bit levels, `[0, 255]` per channel) of the pixel
    /// whose centre maps to level-0 texel coordinates `(x, y)`, with texel
    /// derivatives `d_dx` along the image row and `d_dy` down the column
    /// (see the module docs).
    pub fn sample(&self, x: f32, y: f32, d_dx: [f32; 2], d_dy: [f32; 2]) -> Vec3 {
        let lx = (d_dx[0] * d_dx[0] + d_dx[1] * d_dx[1]).sqrt();
        let ly = (d_dy[0] * d_dy[0] + d_dy[1] * d_dy[1]).sqrt();
        let (major, minor, axis) = if lx >= ly {
            (lx, ly, d_dx)
        } else {
            (ly, lx, d_dy)
        };
        if !(major > 1.0) {
            // Magnified (or degenerate): bilinear on the full image.
            return self.bilinear(0, x, y);
        }
        // A footprint up to 1.25 times longer than wide takes one probe
        // (its long side sets the level): a nearly isotropic footprint is
        // not worth twice the lookups.
        let probes = ((major / minor.max(1e-6) - 0.25).ceil() as usize).clamp(1, MAX_ANISOTROPY);
        let footprint = (major / probes as f32).max(minor);
        let lod = fast_log2(footprint.max(1.0));
        if probes == 1 {
            return self.trilinear(lod, x, y);
        }
        let mut sum = Vec3::ZERO;
        for i in 0..probes {
            let s = (i as f32 + 0.5) / probes as f32 - 0.5;
            sum += self.trilinear(lod, x + s * axis[0], y + s * axis[1]);
        }
        sum / probes as f32
    }
}

/// `log2(x)` for finite `x > 0` to within 0.005 (exponent bits plus a
/// quadratic in the mantissa): plenty for choosing a mip level, without a
/// libm call per pixel.
#[inline]
fn fast_log2(x: f32) -> f32 {
    let bits = x.to_bits();
    let exponent = ((bits >> 23) & 0xff) as f32 - 127.0;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000); // [1, 2)
    exponent + (-0.344_845 * m + 2.024_658) * m - 1.674_873
}

/// The next mip level of `l` (2x2 box average; an odd last row or column
/// is averaged with itself), for a level-0 image `w0 x h0`.
fn downsample(l: &Level, w0: usize, h0: usize) -> Level {
    let (w, h) = (l.width.div_ceil(2), l.height.div_ceil(2));
    let mut rgb = vec![0u8; 3 * w * h];
    for y in 0..h {
        let (y0, y1) = (2 * y, (2 * y + 1).min(l.height - 1));
        for x in 0..w {
            let (x0, x1) = (2 * x, (2 * x + 1).min(l.width - 1));
            for c in 0..3 {
                let at = |x: usize, y: usize| l.rgb[3 * (y * l.width + x) + c] as u32;
                let s = at(x0, y0) + at(x1, y0) + at(x0, y1) + at(x1, y1);
                rgb[3 * (y * w + x) + c] = ((s + 2) / 4) as u8;
            }
        }
    }
    Level {
        width: w,
        height: h,
        scale_x: w as f32 / w0 as f32,
        scale_y: h as f32 / h0 as f32,
        rgb,
    }
}

/// A triangle mesh with texture coordinates and a normal at every vertex,
/// and the texture they index. The texture's colours act as albedo (8-bit
/// level / 255); the vertex normals are interpolated across each triangle
/// for smooth shading of curved surfaces (a can, a bent magazine).
#[derive(Clone, Debug)]
pub struct TexturedMesh {
    mesh: TriMesh,
    uv: Vec<[f32; 2]>,
    normals: Vec<Vec3>,
    texture: Arc<Texture>,
}

impl TexturedMesh {
    /// A textured mesh. `uv` has one `(u, v)` in `[0, 1]` per vertex (see
    /// [`Texture`]); `normals` one unit normal per vertex in the mesh frame,
    /// pointing out of the surface, or `None` for each vertex to take the
    /// area-weighted mean of its triangles' normals.
    ///
    /// # Errors
    /// [`SimError::InvalidArgument`] when `uv` or `normals` do not have one
    /// entry per vertex, a triangle indexes a missing vertex, or a value is
    /// not finite.
    pub fn new(
        mesh: TriMesh,
        uv: Vec<[f32; 2]>,
        normals: Option<Vec<Vec3>>,
        texture: Arc<Texture>,
    ) -> Result<Self, SimError> {
        let n = mesh.positions.len();
        let bad = |what: String| Err(SimError::InvalidArgument(format!("textured mesh: {what}")));
        if uv.len() != n {
            return bad(format!("{} texture coordinates for {n} vertices", uv.len()));
        }
        if mesh.triangles.iter().flatten().any(|&i| i as usize >= n) {
            return bad("a triangle indexes a missing vertex".into());
        }
        if !uv.iter().flatten().all(|v| v.is_finite())
            || !mesh.positions.iter().all(|p| p.is_finite())
        {
            return bad("positions and texture coordinates must be finite".into());
        }
        let normals = match normals {
            Some(v) if v.len() != n => {
                return bad(format!("{} normals for {n} vertices", v.len()));
            }
            Some(v) => {
                if !v.iter().all(|p| p.is_finite()) {
                    return bad("normals must be finite".into());
                }
                v.iter().map(|p| p.normalize_or_zero()).collect()
            }
            None => smooth_normals(&mesh),
        };
        Ok(Self {
            mesh,
            uv,
            normals,
            texture,
        })
    }

    /// The geometry.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// Texture coordinates, one per vertex.
    pub fn uv(&self) -> &[[f32; 2]] {
        &self.uv
    }

    /// Unit vertex normals in the mesh frame, one per vertex.
    pub fn normals(&self) -> &[Vec3] {
        &self.normals
    }

    /// The texture.
    pub fn texture(&self) -> &Arc<Texture> {
        &self.texture
    }
}

/// Area-weighted mean of the normals of the triangles around each vertex
/// (zero for a vertex no triangle uses).
pub fn smooth_normals(mesh: &TriMesh) -> Vec<Vec3> {
    let mut acc = vec![Vec3::ZERO; mesh.positions.len()];
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let n = (b - a).cross(c - a); // |n| = twice the area
        for &i in t {
            acc[i as usize] += n;
        }
    }
    acc.iter().map(|n| n.normalize_or_zero()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker(size: usize, square: usize) -> Texture {
        let mut rgb = vec![0u8; 3 * size * size];
        for y in 0..size {
            for x in 0..size {
                let white = ((x / square) + (y / square)).is_multiple_of(2);
                let v = if white { 255 } else { 0 };
                rgb[3 * (y * size + x)..3 * (y * size + x) + 3].fill(v);
            }
        }
        Texture::from_rgb8(size as u32, size as u32, rgb).unwrap()
    }

    #[test]
    fn fast_log2_is_within_a_few_thousandths() {
        for i in 0..2000 {
            let x = 1.0 + i as f32 * 0.731;
            assert!((fast_log2(x) - x.log2()).abs() < 0.005, "{x}");
        }
    }

    #[test]
    fn mip_chain_halves_down_to_one_texel_and_keeps_the_mean() {
        let t = checker(64, 1);
        assert_eq!(t.level_count(), 7);
        let last = &t.levels[6];
        assert_eq!((last.width, last.height), (1, 1));
        // A one-texel checker is grey from level 1 on.
        assert!(t.levels[1].rgb.iter().all(|&v| (127..=128).contains(&v)));
        // Odd sizes: 5 -> 3 -> 2 -> 1.
        let t = Texture::from_rgb8(5, 3, vec![90; 45]).unwrap();
        let sizes: Vec<_> = t.levels.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, [(5, 3), (3, 2), (2, 1), (1, 1)]);
        assert!(t.levels.iter().all(|l| l.rgb.iter().all(|&v| v == 90)));
    }

    #[test]
    fn bad_texture_and_mesh_inputs_are_typed_errors() {
        assert!(Texture::from_rgb8(0, 4, vec![]).is_err());
        assert!(Texture::from_rgb8(2, 2, vec![0; 11]).is_err());
        let mesh = TriMesh::cuboid(Vec3::ONE);
        let tex = Arc::new(Texture::uniform(Vec3::ONE));
        assert!(TexturedMesh::new(mesh.clone(), vec![[0.0; 2]; 3], None, tex.clone()).is_err());
        let n = mesh.positions.len();
        assert!(
            TexturedMesh::new(mesh.clone(), vec![[f32::NAN; 2]; n], None, tex.clone()).is_err()
        );
        let ok = TexturedMesh::new(mesh, vec![[0.5; 2]; n], None, tex).unwrap();
        // Cuboid faces have their own vertices: normals are the face normals.
        assert!((ok.normals()[0] - Vec3::X).length() < 1e-6);
    }

    #[test]
    fn sampling_minified_checker_gives_its_mean_and_magnified_interpolates() {
        let t = checker(256, 1);
        // Footprint of 4 texels: grey, wherever it is.
        for k in 0..50 {
            let (x, y) = (10.0 + k as f32 * 3.7, 20.0 + k as f32 * 1.3);
            let c = t.sample(x, y, [4.0, 0.0], [0.0, 4.0]);
            assert!((c.x - 127.5).abs() < 2.0, "{c}");
        }
        // Anisotropic footprint 8 x 1 texels along a 1-texel checker: grey too.
        let c = t.sample(100.3, 50.5, [8.0, 0.0], [0.0, 1.0]);
        assert!((c.x - 127.5).abs() < 20.0, "{c}");
        // Magnified: halfway between the centres of a black and a white texel.
        let t = checker(2, 1);
        let c = t.sample(1.0, 0.5, [0.1, 0.0], [0.0, 0.1]);
        assert!((c.x - 127.5).abs() < 0.01, "{c}");
        let c = t.sample(0.5, 0.5, [0.1, 0.0], [0.0, 0.1]);
        assert_eq!(c.x, 255.0);
    }
}
