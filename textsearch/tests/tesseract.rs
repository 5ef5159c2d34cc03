//! The whole reading pipeline with the real Tesseract and Debian's US
//! English dictionary (feature `tesseract`; apt `libtesseract-dev
//! libleptonica-dev tesseract-ocr-eng hunspell-en-us`): rendered lines at
//! several orientations, sizes and inks, with noise, are detected and read.
#![cfg(feature = "tesseract")]

mod support;

use amb_textsearch::ocr::TesseractOcr;
use amb_textsearch::read::{ReadConfig, read_lines};
use amb_textsearch::spell::Hunspell;
use amb_textsearch::{DetectConfig, TextDetector};
use support::{Line, page};

#[test]
fn tesseract_reads_detected_lines_at_any_orientation() {
    let lines = [
        Line {
            text: "Organic Porridge Oats",
            size_px: 44.0,
            centre: [450.0, 90.0],
            angle_deg: 0.0,
            ink: [20, 30, 90],
        },
        Line {
            text: "best before end of month",
            size_px: 30.0,
            centre: [450.0, 210.0],
            angle_deg: 180.0,
            ink: [30, 30, 30],
        },
        Line {
            text: "wholegrain goodness",
            size_px: 30.0,
            centre: [70.0, 330.0],
            angle_deg: 90.0,
            ink: [110, 20, 20],
        },
        Line {
            text: "store in a cool dry place",
            size_px: 26.0,
            centre: [480.0, 400.0],
            angle_deg: -25.0,
            ink: [20, 60, 20],
        },
        Line {
            text: "delicious with honey",
            size_px: 28.0,
            centre: [820.0, 330.0],
            angle_deg: -90.0,
            ink: [250, 250, 240],
        },
    ];
    let bg = |x: u32, _y: u32| {
        if x > 760 {
            [40, 50, 130]
        } else {
            [238, 230, 212]
        }
    };
    let (img, _) = page(900, 600, bg, &lines, 2.0, 9);
    let grey = support::grey(&img);
    let found = TextDetector::new(DetectConfig::default())
        .unwrap()
        .detect_grey(&grey)
        .unwrap();
    let detected: Vec<_> = found.iter().flat_map(|p| p.lines.clone()).collect();
    let mut ocr = TesseractOcr::new(None, "eng").expect("Tesseract with English data");
    let speller = Hunspell::debian_en_us().expect("hunspell-en-us");
    let readings =
        read_lines(&grey, &detected, &mut ocr, &speller, &ReadConfig::default()).unwrap();
    let read: Vec<String> = readings.iter().flat_map(|r| r.readable.clone()).collect();
    let truth: Vec<String> = lines
        .iter()
        .flat_map(|l| l.text.split_whitespace())
        .map(str::to_lowercase)
        .filter(|w| w.len() >= 3)
        .collect();
    let correct = read.iter().filter(|w| truth.contains(w)).count();
    let found_truth = truth.iter().filter(|w| read.contains(w)).count();
    let precision = correct as f64 / read.len().max(1) as f64;
    let recall = found_truth as f64 / truth.len() as f64;
    eprintln!("read {read:?}: precision {precision:.2}, recall {recall:.2}");
    assert!(recall >= 0.9, "recall {recall}: {read:?}");
    assert!(precision >= 0.9, "precision {precision}: {read:?}");
}
