//! Synthetic RGB-D frames for the tests: analytic shapes ray-cast into a
//! pinhole camera, written independently of the code under test.
#![allow(dead_code)]

use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
use amb_icp::IcpResult;
use glam::{Affine3A, Quat, Vec2, Vec3};

/// 320x240 camera, 300 px focal length.
pub fn camera() -> Intrinsics {
    Intrinsics {
        width: 320,
        height: 240,
        fx: 300.0,
        fy: 300.0,
        cx: 159.5,
        cy: 119.5,
    }
}

/// An analytic surface in the scene (model/world) frame.
#[derive(Clone, Copy, Debug)]
pub enum Shape {
    /// Points x with `n · x = d` (n unit).
    Plane { n: Vec3, d: f32 },
    /// Sphere of radius `r` about `c`.
    Sphere { c: Vec3, r: f32 },
    /// Infinite cylinder of radius `r` about the line through `p` along
    /// the unit `axis`.
    Cylinder { p: Vec3, axis: Vec3, r: f32 },
}

impl Shape {
    /// Smallest positive ray parameter t of `o + t d`, if hit.
    fn hit(&self, o: Vec3, d: Vec3) -> Option<f32> {
        let smallest_root = |a: f32, b: f32, c: f32| {
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 || a <= 0.0 {
                return None;
            }
            let s = disc.sqrt();
            [(-b - s) / (2.0 * a), (-b + s) / (2.0 * a)]
                .into_iter()
                .find(|&t| t > 1e-6)
        };
        match *self {
            Shape::Plane { n, d: dist } => {
                let den = n.dot(d);
                if den.abs() < 1e-9 {
                    return None;
                }
                let t = (dist - n.dot(o)) / den;
                (t > 1e-6).then_some(t)
            }
            Shape::Sphere { c, r } => {
                let oc = o - c;
                smallest_root(
                    d.length_squared(),
                    2.0 * d.dot(oc),
                    oc.length_squared() - r * r,
                )
            }
            Shape::Cylinder { p, axis, r } => {
                let dp = d - axis * axis.dot(d);
                let op = (o - p) - axis * axis.dot(o - p);
                smallest_root(
                    dp.length_squared(),
                    2.0 * dp.dot(op),
                    op.length_squared() - r * r,
                )
            }
        }
    }
}

/// Renders `shapes` (scene frame) seen from a camera at `camera_from_scene`.
pub fn render(k: Intrinsics, shapes: &[Shape], camera_from_scene: Affine3A) -> RgbdFrame {
    let scene_from_camera = camera_from_scene.inverse();
    let o = scene_from_camera.transform_point3(Vec3::ZERO);
    let mut data = Vec::with_capacity(k.pixel_count());
    for v in 0..k.height {
        for u in 0..k.width {
            // z = 1 in the camera, so the ray parameter is the depth.
            let ray = k.unproject(Vec2::new(u as f32, v as f32), 1.0);
            let d = scene_from_camera.transform_vector3(ray);
            let t = shapes
                .iter()
                .filter_map(|s| s.hit(o, d))
                .fold(f32::INFINITY, f32::min);
            data.push(if t.is_finite() && t < 10.0 { t } else { 0.0 });
        }
    }
    frame(k, data)
}

/// Renders `shapes` as [`render`] does, with the grey level
/// `gain · texture(p)` at each hit point `p` (scene frame, metres): a
/// texture fixed to the scene, for the photometric term.
pub fn render_textured(
    k: Intrinsics,
    shapes: &[Shape],
    camera_from_scene: Affine3A,
    texture: impl Fn(Vec3) -> f32,
    gain: f32,
) -> RgbdFrame {
    let mut f = render(k, shapes, camera_from_scene);
    let scene_from_camera = camera_from_scene.inverse();
    for v in 0..k.height {
        for u in 0..k.width {
            let Some(z) = f.depth.get(u, v) else {
                continue;
            };
            let p =
                scene_from_camera.transform_point3(k.unproject(Vec2::new(u as f32, v as f32), z));
            let g = (gain * texture(p)).round().clamp(0.0, 255.0) as u8;
            f.colour.put_pixel(u, v, amb_hw::image::Rgb([g, g, g]));
        }
    }
    f
}

/// A frame with the given depths and a grey colour image.
pub fn frame(k: Intrinsics, depth: Vec<f32>) -> RgbdFrame {
    RgbdFrame {
        depth: DepthImage::from_vec(k.width, k.height, depth).expect("size"),
        colour: RgbImage::from_pixel(k.width, k.height, amb_hw::image::Rgb([128, 128, 128])),
        intrinsics: k,
        timestamp: 0.0,
        sequence: 0,
    }
}

/// Centre of the test scenes, scene frame, metres.
pub const CENTRE: Vec3 = Vec3::new(0.0, 0.0, 0.9);

/// A non-degenerate scene: a tilted back plane and four spheres of
/// different radii in front of it.
pub fn spheres_and_plane() -> Vec<Shape> {
    let n = Vec3::new(0.3, -0.25, -1.0).normalize();
    vec![
        Shape::Plane {
            n,
            d: n.dot(Vec3::new(0.0, 0.0, 1.1)),
        },
        Shape::Sphere {
            c: Vec3::new(-0.15, -0.06, 0.88),
            r: 0.1,
        },
        Shape::Sphere {
            c: Vec3::new(0.14, 0.08, 0.84),
            r: 0.08,
        },
        Shape::Sphere {
            c: Vec3::new(0.06, -0.13, 0.92),
            r: 0.07,
        },
        Shape::Sphere {
            c: Vec3::new(-0.08, 0.14, 0.95),
            r: 0.06,
        },
    ]
}

/// A rigid motion of `angle_deg` about the unit `axis` through `centre`,
/// followed by `translation` (metres).
pub fn motion(axis: Vec3, angle_deg: f32, translation: Vec3, centre: Vec3) -> Affine3A {
    Affine3A::from_translation(centre + translation)
        * Affine3A::from_quat(Quat::from_axis_angle(
            axis.normalize(),
            angle_deg.to_radians(),
        ))
        * Affine3A::from_translation(-centre)
}

/// Rotation error (degrees) and translation error at `CENTRE` (metres) of
/// `estimate` against `truth`.
pub fn pose_error(estimate: Affine3A, truth: Affine3A) -> (f32, f32) {
    let e = estimate * truth.inverse();
    let q = Quat::from_mat3a(&e.matrix3).normalize();
    // 2·asin(|q_xyz|): accurate for small angles, unlike acos(w) in f32.
    let angle = 2.0 * q.xyz().length().min(1.0).asin();
    let t = (estimate.transform_point3(CENTRE) - truth.transform_point3(CENTRE)).length();
    (angle.to_degrees(), t)
}

/// Prints a result's error for the test log and returns it.
pub fn report(name: &str, r: &IcpResult, truth: Affine3A) -> (f32, f32) {
    let (rot, t) = pose_error(r.camera_from_model, truth);
    println!(
        "{name}: status {:?}, iterations {}, inliers {}, rms {:.3e} m, conditioning {:.3e}, rotation error {:.2e} deg, translation error {:.2e} m",
        r.status, r.iterations, r.inliers, r.rms_residual, r.conditioning, rot, t
    );
    (rot, t)
}

/// Replaces about `fraction` of the valid pixels, in 6x6-pixel blocks, by
/// points 1.0–1.8 cm behind the surface (gross outliers that survive the
/// cloud's depth-jump test; behind, because points in front of a surfel by
/// as much are dropped as occluding by ICP's occlusion gate once it is
/// close); seeded xorshift, deterministic.
pub fn inject_outliers(frame: &mut RgbdFrame, fraction: f32, seed: u64) -> usize {
    let (w, h) = (frame.depth.width() as usize, frame.depth.height() as usize);
    let mut state = seed.max(1);
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f32 / (1u64 << 53) as f32
    };
    let valid = frame.depth.valid_count();
    let target = (fraction * valid as f32) as usize;
    let mut hit = vec![false; w * h];
    let mut changed = 0;
    let data = frame.depth.as_mut_slice();
    while changed < target {
        let (u0, v0) = (
            (next() * (w - 6) as f32) as usize,
            (next() * (h - 6) as f32) as usize,
        );
        let offset = 0.010 + 0.008 * next();
        for v in v0..v0 + 6 {
            for u in u0..u0 + 6 {
                let i = v * w + u;
                if !hit[i] && data[i] > 0.0 {
                    data[i] += offset;
                    hit[i] = true;
                    changed += 1;
                }
            }
        }
    }
    changed
}
