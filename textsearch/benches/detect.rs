//! Text detection on a 2048x1536 zoom-camera image, one core: MSER of one
//! polarity, and the whole detector (both polarities, letters, lines,
//! paragraphs). The page is rendered with the test support's font
//! rasteriser: 24 lines of 12–60 px text at several orientations over
//! coloured artwork, with noise. With `AMB_TEXT_BENCH_PAGE=page.png` the
//! page is also written there, for `bench/compare_mser.py`.

#[path = "../tests/support/mod.rs"]
mod support;

use amb_textsearch::mser::{Mser, MserConfig, Polarity};
use amb_textsearch::{DetectConfig, TextDetector};
use criterion::{Criterion, criterion_group, criterion_main};
use support::{Line, page};

const WORDS: [&str; 8] = [
    "Organic Porridge Oats",
    "best before end",
    "store in a cool dry place",
    "wholegrain goodness",
    "serving suggestion",
    "made with real cream",
    "ingredients sugar salt",
    "recycle this packaging",
];

fn bench(c: &mut Criterion) {
    let mut lines = Vec::new();
    for (k, text) in WORDS.iter().cycle().take(24).enumerate() {
        let (col, row) = (k % 3, k / 3);
        let angle = [0.0, 0.0, 180.0, 90.0, -20.0, 0.0][k % 6];
        lines.push(Line {
            text,
            size_px: 12.0 + 6.0 * (k % 9) as f32,
            centre: [350.0 + 680.0 * col as f32, 120.0 + 180.0 * row as f32],
            angle_deg: angle,
            ink: [[20, 20, 40], [120, 20, 20], [20, 70, 20]][k % 3],
        });
    }
    let bg = |x: u32, y: u32| {
        let disc = (x as f32 - 1500.0).powi(2) + (y as f32 - 800.0).powi(2) < 250.0f32.powi(2);
        if disc {
            [230, 190, 60]
        } else if (y / 200).is_multiple_of(2) {
            [240, 232, 215]
        } else {
            [215, 225, 240]
        }
    };
    let (img, _) = page(2048, 1536, bg, &lines, 2.0, 1);
    let grey = image::imageops::grayscale(&img);
    // The same page for bench/compare_mser.py (OpenCV's MSER beside ours).
    if let Some(path) = std::env::var_os("AMB_TEXT_BENCH_PAGE") {
        grey.save(&path).expect("write the page");
    }
    let mut mser = Mser::new(MserConfig::default());
    let mut detector = TextDetector::new(DetectConfig::default()).expect("default config");
    let found = detector.detect_grey(&grey).expect("detect");
    eprintln!(
        "{} paragraphs, {} lines on the page",
        found.len(),
        found.iter().map(|p| p.lines.len()).sum::<usize>()
    );
    eprintln!(
        "MSER regions: {} dark, {} light",
        mser.detect(&grey, Polarity::DarkOnLight)
            .expect("mser")
            .len(),
        mser.detect(&grey, Polarity::LightOnDark)
            .expect("mser")
            .len()
    );
    let mut g = c.benchmark_group("text_2048x1536");
    g.sample_size(20);
    g.bench_function("mser_dark", |b| {
        b.iter(|| mser.detect(&grey, Polarity::DarkOnLight).expect("mser"))
    });
    g.bench_function("mser_both", |b| {
        b.iter(|| {
            (
                mser.detect(&grey, Polarity::DarkOnLight).expect("mser"),
                mser.detect(&grey, Polarity::LightOnDark).expect("mser"),
            )
        })
    });
    g.bench_function("detect_both_polarities", |b| {
        b.iter(|| detector.detect_grey(&grey).expect("detect"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
