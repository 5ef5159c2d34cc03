//! The fast Canny of `amb_boxmodel::edges` against imageproc's on a
//! rendered, noisy image of a printed card: the same edgels, to a pixel.

use amb_boxmodel::edges::canny;
use glam::DAffine3;
use image::{GrayImage, Luma};

mod scene;

#[test]
fn the_fast_canny_finds_imageprocs_edgels_to_within_a_pixel() {
    let colour = scene::render(DAffine3::from_rotation_z(0.2), 0.4, 5.0, 3);
    let grey = GrayImage::from_fn(colour.width(), colour.height(), |u, v| {
        let p = colour.get_pixel(u, v).0;
        Luma([((77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32 + 128) >> 8) as u8])
    });
    let (low, high) = (15.0, 40.0);
    let ours = canny(&grey, 1.4, low, high);
    let theirs = imageproc::edges::canny(&grey, low, high);
    let (w, h) = grey.dimensions();
    let near = |is: &dyn Fn(u32, u32) -> bool, u: u32, v: u32| {
        (u.saturating_sub(1)..=(u + 1).min(w - 1))
            .any(|x| (v.saturating_sub(1)..=(v + 1).min(h - 1)).any(|y| is(x, y)))
    };
    let is_theirs = |u: u32, v: u32| theirs.get_pixel(u, v).0[0] > 0;
    let is_ours = |u: u32, v: u32| ours.is_edge(u, v);
    let (mut n_ours, mut matched_ours, mut n_theirs, mut matched_theirs) = (0, 0, 0, 0);
    for v in 2..h - 2 {
        for u in 2..w - 2 {
            if is_ours(u, v) {
                n_ours += 1;
                matched_ours += near(&is_theirs, u, v) as usize;
            }
            if is_theirs(u, v) {
                n_theirs += 1;
                matched_theirs += near(&is_ours, u, v) as usize;
            }
        }
    }
    assert!(n_theirs > 2000, "{n_theirs} edgels: the scene has edges");
    let a = matched_ours as f64 / n_ours as f64;
    let b = matched_theirs as f64 / n_theirs as f64;
    assert!(
        a > 0.97 && b > 0.97,
        "ours {n_ours} ({:.1}% near theirs), theirs {n_theirs} ({:.1}% near ours)",
        100.0 * a,
        100.0 * b
    );
    eprintln!(
        "ours {n_ours} ({:.2}% near theirs), theirs {n_theirs} ({:.2}% near ours)",
        100.0 * a,
        100.0 * b
    );
    let ratio = n_ours as f64 / n_theirs as f64;
    assert!((0.9..1.1).contains(&ratio), "{n_ours} against {n_theirs}");
}

#[test]
fn tiny_and_flat_images_have_no_edgels() {
    assert!(
        !canny(&GrayImage::new(2, 2), 1.4, 10.0, 20.0)
            .edgels()
            .iter()
            .any(|e| *e)
    );
    let flat = GrayImage::from_pixel(50, 40, Luma([90]));
    assert!(!canny(&flat, 1.4, 10.0, 20.0).edgels().iter().any(|e| *e));
}
