//! Pinhole camera intrinsics, depth images and registered RGB-D frames.
//!
//! Conventions (DESIGN.md): the camera frame has x right, y down and z
//! forward (OpenCV); pixel `(u, v)` has its centre at integer coordinates, so
//! the principal point of a 640x480 camera is `(319.5, 239.5)`.

use glam::{Vec2, Vec3};
use image::RgbImage;

use crate::HwError;

/// Depth value (metres) of a pixel with no return: out of range, shadowed,
/// at a depth discontinuity or at a grazing angle.
///
/// `0.0`, as Kinect drivers report it. NaN is never a valid depth value: a
/// NaN in a [`DepthImage`] is bad input and consumers reject it.
pub const INVALID_DEPTH: f32 = 0.0;

/// Pinhole camera intrinsics without distortion (thesis 3.1: the Kinect's
/// 640x480 depth camera).
///
/// `fx`, `fy`, `cx`, `cy` are in pixels; the image is `width` x `height`.
///
/// ```
/// use amb_hw::Intrinsics;
/// use glam::Vec3;
/// let k = Intrinsics::kinect_v1();
/// let p = Vec3::new(0.1, -0.05, 1.2); // metres, camera frame
/// let px = k.project(p).unwrap();
/// let back = k.unproject(px, p.z);
/// assert!((back - p).length() < 1e-6);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels.
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
}

impl Intrinsics {
    /// The Kinect v1 defaults used throughout the thesis: 640x480,
    /// fx = fy = 525 px, principal point (319.5, 239.5).
    pub const fn kinect_v1() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 525.0,
            fy: 525.0,
            cx: 319.5,
            cy: 239.5,
        }
    }

    /// Checks that the intrinsics describe a usable camera: non-zero size,
    /// finite positive focal lengths, finite principal point.
    pub fn validate(&self) -> Result<(), HwError> {
        let bad = |what: &str| {
            Err(HwError::InvalidArgument {
                what: format!("camera intrinsics: {what}"),
            })
        };
        if self.width == 0 || self.height == 0 {
            return bad("width and height must be non-zero");
        }
        if !(self.fx.is_finite() && self.fy.is_finite() && self.fx > 0.0 && self.fy > 0.0) {
            return bad("focal lengths must be finite and positive");
        }
        if !(self.cx.is_finite() && self.cy.is_finite()) {
            return bad("principal point must be finite");
        }
        Ok(())
    }

    /// Projects a point in the camera frame (metres) to pixel coordinates.
    ///
    /// Returns `None` for points not in front of the camera (`z <= 0`) or
    /// not finite. The result may lie outside the image; see
    /// [`Intrinsics::contains`].
    #[inline]
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        if !(p.z > 0.0) || !p.is_finite() {
            return None;
        }
        let inv_z = 1.0 / p.z;
        Some(Vec2::new(
            self.fx * p.x * inv_z + self.cx,
            self.fy * p.y * inv_z + self.cy,
        ))
    }

    /// Back-projects pixel `px` at depth `z` (metres along the optical axis,
    /// not along the ray) to a point in the camera frame.
    #[inline]
    pub fn unproject(&self, px: Vec2, z: f32) -> Vec3 {
        Vec3::new(
            (px.x - self.cx) * z / self.fx,
            (px.y - self.cy) * z / self.fy,
            z,
        )
    }

    /// Whether pixel coordinates fall inside the image (pixel centres are at
    /// integers, so the image spans `[-0.5, width - 0.5)`).
    #[inline]
    pub fn contains(&self, px: Vec2) -> bool {
        px.x >= -0.5
            && px.y >= -0.5
            && px.x < self.width as f32 - 0.5
            && px.y < self.height as f32 - 0.5
    }

    /// Number of pixels, `width * height`.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Intrinsics of the same camera with every focal length multiplied by
    /// `zoom` about the principal point (a zoom lens at magnification
    /// `zoom`).
    pub fn zoomed(&self, zoom: f32) -> Self {
        Self {
            fx: self.fx * zoom,
            fy: self.fy * zoom,
            ..*self
        }
    }
}

/// A depth image: row-major `f32` depths in metres along the optical axis,
/// [`INVALID_DEPTH`] where there is no return.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    data: Vec<f32>,
}

impl DepthImage {
    /// An image of the given size with every pixel invalid.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![INVALID_DEPTH; width as usize * height as usize],
        }
    }

    /// Wraps row-major data; errors if its length is not `width * height`.
    pub fn from_vec(width: u32, height: u32, data: Vec<f32>) -> Result<Self, HwError> {
        if data.len() != width as usize * height as usize {
            return Err(HwError::InvalidArgument {
                what: format!(
                    "depth image data has {} values, {}x{} needs {}",
                    data.len(),
                    width,
                    height,
                    width as usize * height as usize
                ),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Row-major depths (metres).
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    /// Mutable row-major depths (metres).
    pub fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// Depth at pixel `(u, v)` in metres, or `None` outside the image or
    /// where the pixel is invalid.
    #[inline]
    pub fn get(&self, u: u32, v: u32) -> Option<f32> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let z = self.data[v as usize * self.width as usize + u as usize];
        is_valid_depth(z).then_some(z)
    }

    /// Number of valid pixels.
    pub fn valid_count(&self) -> usize {
        self.data.iter().filter(|&&z| is_valid_depth(z)).count()
    }
}

/// Whether a depth value is a real return: finite and positive.
#[inline]
pub fn is_valid_depth(z: f32) -> bool {
    z > 0.0 && z.is_finite()
}

/// A registered RGB-D frame: depth and colour share one pixel grid and one
/// set of intrinsics (the depth is expressed in the colour camera's frame).
#[derive(Clone, Debug)]
pub struct RgbdFrame {
    /// Depth in metres, [`INVALID_DEPTH`] where there is no return.
    pub depth: DepthImage,
    /// Colour image, same size as `depth`.
    pub colour: RgbImage,
    /// Intrinsics of both images.
    pub intrinsics: Intrinsics,
    /// Capture time in seconds since the device started.
    pub timestamp: f64,
    /// Frame counter of the device, increasing by one per frame it produced,
    /// including frames let go by with [`crate::DepthCamera::skip`].
    pub sequence: u64,
}

/// A colour frame from a (zoom) camera, with the intrinsics of the zoom level
/// it was taken at.
#[derive(Clone, Debug)]
pub struct ColourFrame {
    /// The image.
    pub image: RgbImage,
    /// Intrinsics at the zoom level of this frame.
    pub intrinsics: Intrinsics,
    /// Capture time in seconds since the device started.
    pub timestamp: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn project_unproject_round_trip(
            x in -2.0f32..2.0, y in -2.0f32..2.0, z in 0.3f32..5.0,
        ) {
            let k = Intrinsics::kinect_v1();
            let p = Vec3::new(x, y, z);
            let px = k.project(p).unwrap();
            let q = k.unproject(px, z);
            prop_assert!((q - p).length() < 1e-5 * (1.0 + p.length()));
        }

        #[test]
        fn unproject_project_round_trip(u in 0.0f32..640.0, v in 0.0f32..480.0, z in 0.3f32..5.0) {
            let k = Intrinsics::kinect_v1();
            let px = k.project(k.unproject(Vec2::new(u, v), z)).unwrap();
            prop_assert!((px - Vec2::new(u, v)).length() < 1e-3);
        }
    }

    #[test]
    fn principal_point_projects_the_optical_axis() {
        let k = Intrinsics::kinect_v1();
        let px = k.project(Vec3::new(0.0, 0.0, 2.0)).unwrap();
        assert_eq!(px, Vec2::new(319.5, 239.5));
        // x right, y down: a point to the right and below lands right and below.
        let px = k.project(Vec3::new(0.1, 0.1, 1.0)).unwrap();
        assert!(px.x > 319.5 && px.y > 239.5);
        assert_eq!(k.project(Vec3::new(0.0, 0.0, -1.0)), None);
        assert_eq!(k.project(Vec3::new(f32::NAN, 0.0, 1.0)), None);
    }

    #[test]
    fn contains_uses_pixel_centres() {
        let k = Intrinsics::kinect_v1();
        assert!(k.contains(Vec2::new(-0.5, -0.5)));
        assert!(k.contains(Vec2::new(639.4, 479.4)));
        assert!(!k.contains(Vec2::new(639.5, 0.0)));
        assert!(!k.contains(Vec2::new(0.0, -0.6)));
    }

    #[test]
    fn invalid_intrinsics_are_rejected() {
        let mut k = Intrinsics::kinect_v1();
        assert!(k.validate().is_ok());
        k.fx = f32::NAN;
        assert!(k.validate().is_err());
        let k = Intrinsics {
            width: 0,
            ..Intrinsics::kinect_v1()
        };
        assert!(k.validate().is_err());
    }

    #[test]
    fn depth_image_rejects_wrong_length_and_reports_validity() {
        assert!(DepthImage::from_vec(2, 2, vec![1.0; 3]).is_err());
        let img = DepthImage::from_vec(2, 2, vec![1.0, INVALID_DEPTH, f32::NAN, 2.5]).unwrap();
        assert_eq!(img.valid_count(), 2);
        assert_eq!(img.get(0, 0), Some(1.0));
        assert_eq!(img.get(1, 0), None);
        assert_eq!(img.get(0, 1), None);
        assert_eq!(img.get(1, 1), Some(2.5));
        assert_eq!(img.get(2, 0), None);
    }
}
