//! Synthetic RGB-D frames for the tests.
#![allow(dead_code)]

use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
use glam::{Vec2, Vec3};

/// A small camera: 40x30 pixels, 40 px focal length.
pub fn small_camera() -> Intrinsics {
    Intrinsics {
        width: 40,
        height: 30,
        fx: 40.0,
        fy: 40.0,
        cx: 19.5,
        cy: 14.5,
    }
}

/// A frame whose depth at pixel (u, v) is `depth(u, v)` and whose colour
/// encodes the pixel.
pub fn frame_from(k: Intrinsics, depth: impl Fn(u32, u32) -> f32) -> RgbdFrame {
    let mut data = Vec::with_capacity(k.pixel_count());
    for v in 0..k.height {
        for u in 0..k.width {
            data.push(depth(u, v));
        }
    }
    let colour = RgbImage::from_fn(k.width, k.height, |u, v| {
        amb_hw::image::Rgb([(u * 5) as u8, (v * 7) as u8, 100])
    });
    RgbdFrame {
        depth: DepthImage::from_vec(k.width, k.height, data).expect("size"),
        colour,
        intrinsics: k,
        timestamp: 0.0,
        sequence: 0,
    }
}

/// Depth (z) at pixel (u, v) of the plane `n · x = d` (camera frame), or 0
/// where the ray misses it.
pub fn plane_depth(k: Intrinsics, n: Vec3, d: f32) -> impl Fn(u32, u32) -> f32 {
    move |u, v| {
        let ray = k.unproject(Vec2::new(u as f32, v as f32), 1.0);
        let t = d / n.dot(ray);
        if t > 0.0 { t } else { 0.0 }
    }
}

/// Depth at (u, v) of a sphere of radius `r` centred at `c`, 0 where missed.
pub fn sphere_depth(k: Intrinsics, c: Vec3, r: f32) -> impl Fn(u32, u32) -> f32 {
    move |u, v| {
        let ray = k.unproject(Vec2::new(u as f32, v as f32), 1.0);
        // |t ray - c|^2 = r^2
        let a = ray.length_squared();
        let b = -2.0 * ray.dot(c);
        let cc = c.length_squared() - r * r;
        let disc = b * b - 4.0 * a * cc;
        if disc < 0.0 {
            return 0.0;
        }
        let t = (-b - disc.sqrt()) / (2.0 * a);
        if t > 0.0 { t } else { 0.0 }
    }
}

/// A deterministic uniform generator on `[-0.5, 0.5)` (a linear
/// congruential generator seeded with `seed`), for reproducible test
/// motions.
pub fn centred_uniform(seed: u32) -> impl FnMut() -> f32 {
    let mut state = seed;
    move || {
        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
    }
}
