//! Reading lines through the OCR interface with scripted engines: the
//! better of the two readings is kept, garbage gives no readable words, a
//! failing engine is recorded per line, and nothing panics.

mod support;

use amb_textsearch::ocr::{Ocr, OcrWord};
use amb_textsearch::read::{ReadConfig, read_lines};
use amb_textsearch::spell::WordList;
use amb_textsearch::{DetectConfig, TextDetector, TextError};
use image::GrayImage;
use support::{Line, page};

/// An engine that reads upright text only: it reads "Porridge Oats," when
/// the line's ink mass is in its left half (the longer word comes first)
/// and mirror-garbage otherwise.
struct UprightOnly {
    calls: usize,
}

impl Ocr for UprightOnly {
    fn read_line(&mut self, line: &GrayImage) -> Result<Vec<OcrWord>, TextError> {
        self.calls += 1;
        let (w, h) = line.dimensions();
        let dark = |x0: u32, x1: u32| -> u64 {
            (x0..x1)
                .flat_map(|x| (0..h).map(move |y| (x, y)))
                .map(|(x, y)| 255 - u64::from(line.get_pixel(x, y)[0]))
                .sum()
        };
        let words = if dark(0, w / 2) > dark(w / 2, w) {
            vec![
                OcrWord {
                    text: "Porridge".into(),
                    confidence: 90.0,
                },
                OcrWord {
                    text: "Oats,".into(),
                    confidence: 85.0,
                },
            ]
        } else {
            vec![
                OcrWord {
                    text: "sI".into(),
                    confidence: 60.0,
                },
                OcrWord {
                    text: "egp!rrod".into(),
                    confidence: 30.0,
                },
            ]
        };
        Ok(words)
    }
}

struct Failing;
impl Ocr for Failing {
    fn read_line(&mut self, _: &GrayImage) -> Result<Vec<OcrWord>, TextError> {
        Err(TextError::Ocr("engine crashed".into()))
    }
}

fn lines_of(angle_deg: f32) -> (GrayImage, Vec<amb_textsearch::TextLine>) {
    let (img, _) = page(
        500,
        200,
        |_, _| [235, 230, 220],
        &[Line {
            text: "Porridge Oats",
            size_px: 40.0,
            centre: [250.0, 100.0],
            angle_deg,
            ink: [20, 20, 60],
        }],
        2.0,
        5,
    );
    let grey = support::grey(&img);
    let found = TextDetector::new(DetectConfig::default())
        .unwrap()
        .detect_grey(&grey)
        .unwrap();
    assert_eq!(found.len(), 1);
    (grey, found[0].lines.clone())
}

#[test]
fn the_better_reading_is_kept_whichever_way_up_the_line_is() {
    let speller = WordList::new(["porridge", "oats", "is"]);
    let always_both = ReadConfig {
        accept_upright_confidence: 101.0,
        ..ReadConfig::default()
    };
    let mut skipped = 0;
    for angle in [0.0, 180.0, 90.0, -90.0] {
        for cfg in [ReadConfig::default(), always_both.clone()] {
            let (grey, lines) = lines_of(angle);
            let mut ocr = UprightOnly { calls: 0 };
            let r = read_lines(&grey, &lines, &mut ocr, &speller, &cfg).unwrap();
            assert_eq!(r.len(), 1);
            assert_eq!(
                r[0].readable,
                vec!["porridge", "oats"],
                "at {angle}°: {r:?}"
            );
            assert!(r[0].error.is_none());
            // A convincing upright reading (every word spelt, confidence
            // ≥ 85) is not read turned; anything else is read both ways.
            let expected = if r[0].turned || cfg.accept_upright_confidence > 100.0 {
                2
            } else {
                1
            };
            assert_eq!(ocr.calls, expected, "at {angle}°, {cfg:?}");
            skipped += 2 - ocr.calls;
        }
    }
    // Some of the four angles come out of rectification upright, some not.
    assert!((1..4).contains(&skipped), "{skipped}");
}

#[test]
fn garbage_and_failures_give_no_words_and_no_panic() {
    let (grey, lines) = lines_of(0.0);
    let speller = WordList::new(["porridge"]);
    let r = read_lines(
        &grey,
        &lines,
        &mut Failing,
        &speller,
        &ReadConfig::default(),
    )
    .unwrap();
    assert_eq!(r.len(), 1);
    assert!(r[0].readable.is_empty());
    assert!(r[0].error.as_deref().unwrap().contains("engine crashed"));
    // Garbage only: nothing readable (and "sI" is too short anyway).
    struct Garbage;
    impl Ocr for Garbage {
        fn read_line(&mut self, _: &GrayImage) -> Result<Vec<OcrWord>, TextError> {
            Ok(vec![
                OcrWord {
                    text: "~~%$#".into(),
                    confidence: 99.0,
                },
                OcrWord {
                    text: "".into(),
                    confidence: 99.0,
                },
            ])
        }
    }
    let r = read_lines(
        &grey,
        &lines,
        &mut Garbage,
        &speller,
        &ReadConfig::default(),
    )
    .unwrap();
    assert!(r[0].readable.is_empty() && r[0].error.is_none());
    // A degenerate line is recorded, not fatal.
    let mut bad = lines[0].clone();
    bad.quad.corners = [[f32::NAN; 2]; 4];
    let r = read_lines(
        &grey,
        &[bad],
        &mut Garbage,
        &speller,
        &ReadConfig::default(),
    )
    .unwrap();
    assert!(r[0].error.as_deref().unwrap().contains("degenerate"));
    assert!(matches!(
        read_lines(
            &GrayImage::new(0, 0),
            &lines,
            &mut Garbage,
            &speller,
            &ReadConfig::default()
        ),
        Err(TextError::InvalidInput(_))
    ));
}
