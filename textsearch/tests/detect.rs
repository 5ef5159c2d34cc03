//! The text detector on rendered pages: every line found once, in place and
//! in direction, at any orientation; nothing found in artwork and noise.

mod support;

use amb_textsearch::detect::{DetectConfig, TextDetector};
use amb_textsearch::mser::Polarity;
use support::{Line, Truth, page};

fn angle_diff_mod_180(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

/// Checks that each truth is matched by exactly one detected line.
fn check(lines: &[amb_textsearch::TextLine], truths: &[Truth]) {
    for t in truths {
        let hits: Vec<_> = lines
            .iter()
            .filter(|l| {
                let c = l.quad.centre();
                let d = ((c[0] - t.centre[0]).powi(2) + (c[1] - t.centre[1]).powi(2)).sqrt();
                d < 0.5 * t.height
            })
            .collect();
        assert_eq!(
            hits.len(),
            1,
            "line at {:?}: {} detections {hits:?}",
            t.centre,
            hits.len()
        );
        let l = hits[0];
        let angle = l.quad.angle().to_degrees();
        assert!(
            angle_diff_mod_180(angle, t.angle_deg) < 3.0,
            "line at {:?}: angle {angle} against {}",
            t.centre,
            t.angle_deg
        );
        // The padded quad holds the whole ink box and is not much larger.
        let len = l.quad.length();
        assert!(
            len > t.length && len < t.length + 1.2 * t.height,
            "line at {:?}: length {len} against ink {} (height {})",
            t.centre,
            t.length,
            t.height
        );
    }
}

#[test]
fn lines_at_any_orientation_are_found_once_each() {
    let lines = [
        Line {
            text: "Organic Porridge Oats",
            size_px: 48.0,
            centre: [420.0, 120.0],
            angle_deg: 0.0,
            ink: [20, 30, 90],
        },
        Line {
            text: "best before end",
            size_px: 30.0,
            centre: [420.0, 260.0],
            angle_deg: 180.0,
            ink: [30, 30, 30],
        },
        Line {
            text: "wholegrain",
            size_px: 36.0,
            centre: [90.0, 330.0],
            angle_deg: 90.0,
            ink: [110, 20, 20],
        },
        Line {
            text: "store in a cool dry place",
            size_px: 24.0,
            centre: [470.0, 420.0],
            angle_deg: -30.0,
            ink: [20, 60, 20],
        },
    ];
    let bg = |x: u32, y: u32| {
        // Cream packaging with a yellow band and a red disc of artwork.
        let disc = (x as f32 - 700.0).powi(2) + (y as f32 - 500.0).powi(2) < 60.0f32.powi(2);
        if disc {
            [200, 40, 40]
        } else if (180..220).contains(&y) {
            [230, 200, 60]
        } else {
            [240, 232, 210]
        }
    };
    let (img, truths) = page(800, 600, bg, &lines, 2.0, 7);
    let mut det = TextDetector::new(DetectConfig::default()).unwrap();
    let paragraphs = det.detect(&img).unwrap();
    let all: Vec<_> = paragraphs.iter().flat_map(|p| p.lines.clone()).collect();
    check(&all, &truths);
    // Nothing else: every detected line is one of the four.
    for l in &all {
        let c = l.quad.centre();
        assert!(
            truths.iter().any(
                |t| ((c[0] - t.centre[0]).powi(2) + (c[1] - t.centre[1]).powi(2)).sqrt() < t.height
            ),
            "spurious line {l:?}"
        );
        assert_eq!(l.polarity, Polarity::DarkOnLight);
    }
}

#[test]
fn a_paragraph_holds_its_lines_and_light_print_is_found() {
    let lines = [
        Line {
            text: "Serving suggestion",
            size_px: 28.0,
            centre: [300.0, 100.0],
            angle_deg: 0.0,
            ink: [250, 250, 250],
        },
        Line {
            text: "Made with real cream",
            size_px: 28.0,
            centre: [300.0, 136.0],
            angle_deg: 0.0,
            ink: [250, 250, 250],
        },
        Line {
            text: "and Madagascan vanilla",
            size_px: 28.0,
            centre: [300.0, 172.0],
            angle_deg: 0.0,
            ink: [250, 250, 250],
        },
    ];
    let (img, truths) = page(600, 300, |_, _| [30, 40, 120], &lines, 2.0, 11);
    let paragraphs = TextDetector::new(DetectConfig::default())
        .unwrap()
        .detect(&img)
        .unwrap();
    assert_eq!(paragraphs.len(), 1, "{paragraphs:#?}");
    let p = &paragraphs[0];
    assert_eq!(p.lines.len(), 3);
    assert!(p.lines.iter().all(|l| l.polarity == Polarity::LightOnDark));
    check(&p.lines, &truths);
    for t in &truths {
        assert!(p.quad.contains(t.centre));
    }
}

#[test]
fn artwork_and_noise_alone_hold_no_text() {
    let bg = |x: u32, y: u32| {
        let stripe = (x / 40).is_multiple_of(2);
        let disc = (x as f32 - 300.0).powi(2) + (y as f32 - 200.0).powi(2) < 80.0f32.powi(2);
        if disc {
            [250, 210, 0]
        } else if stripe {
            [200, 60, 60]
        } else {
            [240, 240, 235]
        }
    };
    let (img, _) = page(640, 480, bg, &[], 3.0, 3);
    let paragraphs = TextDetector::new(DetectConfig::default())
        .unwrap()
        .detect(&img)
        .unwrap();
    assert!(paragraphs.is_empty(), "{paragraphs:#?}");
    let blank = image::RgbImage::new(1, 1);
    assert!(
        TextDetector::new(DetectConfig::default())
            .unwrap()
            .detect(&blank)
            .unwrap()
            .is_empty()
    );
}

#[test]
fn a_line_over_a_darker_stripe_of_artwork_is_found_whole() {
    // A can's red stripe crosses the middle of a black line at a slant.
    // Black ink over red merges with the stripe into one large region,
    // which held the letters there and once hid them: the line came out
    // as two pieces with a gap where the stripe is.
    let lines = [Line {
        text: "Shake gently before opening",
        size_px: 30.0,
        centre: [320.0, 200.0],
        angle_deg: 0.0,
        ink: [20, 20, 20],
    }];
    let bg = |x: u32, y: u32| {
        let u = x as f32 - 0.6 * y as f32;
        if (170.0..230.0).contains(&u) {
            [200, 30, 25]
        } else {
            [235, 190, 20]
        }
    };
    let (img, truths) = page(640, 400, bg, &lines, 2.0, 5);
    let paragraphs = TextDetector::new(DetectConfig::default())
        .unwrap()
        .detect(&img)
        .unwrap();
    let all: Vec<_> = paragraphs.iter().flat_map(|p| p.lines.clone()).collect();
    check(&all, &truths);
}
