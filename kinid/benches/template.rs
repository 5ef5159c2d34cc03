//! The centring servo's template search, side by side with `imageproc`.
//!
//! One coarse search of the servo: a 132×128 window (±80 px at half
//! resolution around a 104×96 wave box) and the 52×48 half-resolution
//! template, masked to 40% of its pixels (a gripper in its box), on a
//! value-noise texture. `amb_kinid::zncc` (zero-mean, over the masked
//! pixels only) against `imageproc::template_matching` with a mask
//! (`CrossCorrelationNormalized`, not zero-mean: the method the servo used
//! before), and the affine Lucas–Kanade refinement at full resolution.
//!
//! Run with `cargo bench -p amb-kinid --bench template`.

use amb_kinid::lk::AffineTemplate;
use amb_kinid::zncc::ZnccTemplate;
use criterion::{Criterion, criterion_group, criterion_main};
use image::{GrayImage, Luma};
use imageproc::template_matching::{MatchTemplateMethod, match_template_with_mask};
use std::hint::black_box;

fn texture(w: u32, h: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        let (x, y) = (f64::from(x), f64::from(y));
        let v = 128.0
            + 50.0 * (0.21 * x).sin() * (0.17 * y).cos()
            + 30.0 * (0.09 * (x + 1.7 * y)).sin()
            + 20.0 * (0.43 * x - 0.31 * y).cos();
        Luma([v.clamp(0.0, 255.0) as u8])
    })
}

/// A mask over 40% of the template: a bar and a block, as a gripper.
fn mask(w: u32, h: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        let bar = y > h / 3 && y < h / 2;
        let block = x > w / 4 && x < (3 * w) / 4 && y > h / 2;
        Luma([if bar || block { 255 } else { 0 }])
    })
}

fn bench(c: &mut Criterion) {
    let window = texture(132, 128);
    let template = image::imageops::crop_imm(&window, 40, 40, 52, 48).to_image();
    let m = mask(52, 48);
    let zncc = ZnccTemplate::new(&template, Some(&m)).unwrap();
    let mut group = c.benchmark_group("template_search_132x128");
    group.bench_function("amb_zncc_masked", |b| {
        b.iter(|| black_box(zncc.scores(black_box(&window))))
    });
    group.bench_function("imageproc_ccorr_normed_masked", |b| {
        b.iter(|| {
            black_box(match_template_with_mask(
                black_box(&window),
                &template,
                MatchTemplateMethod::CrossCorrelationNormalized,
                &m,
            ))
        })
    });
    group.finish();

    // Full resolution: a 104×96 template and a 1.5 px, 3° offset.
    let image = texture(320, 240);
    let full = image::imageops::crop_imm(&image, 100, 70, 104, 96).to_image();
    let full_mask = mask(104, 96);
    let lk = AffineTemplate::new(&full, Some(&full_mask), [52.0, 48.0]).unwrap();
    let (s, co) = 3f64.to_radians().sin_cos();
    c.bench_function("affine_lk_104x96", |b| {
        b.iter(|| black_box(lk.align(black_box(&image), [[co, -s], [s, co]], [153.5, 119.0], 40)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
