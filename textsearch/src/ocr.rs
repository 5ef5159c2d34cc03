//! The OCR interface (thesis 7.3.1.3: Tesseract reads each rectified line)
//! and, behind the `tesseract` feature, its Tesseract backend.
//!
//! An [`Ocr`] engine reads one horizontal line image of dark text on light
//! paper ([`crate::rectify`]) and returns its words with confidences. Any
//! engine can be plugged in; amb's own tests use scripted engines, the
//! `text` example uses `TesseractOcr` (feature `tesseract`).

use image::GrayImage;

use crate::TextError;

/// One word read by an OCR engine.
#[derive(Clone, Debug, PartialEq)]
pub struct OcrWord {
    /// The characters read.
    pub text: String,
    /// The engine's confidence, 0 to 100.
    pub confidence: f32,
}

/// An OCR engine that reads a single line of text.
pub trait Ocr {
    /// Reads `line`: one horizontal line of dark text on light paper.
    /// Returns the words in reading order (empty if it read nothing).
    ///
    /// # Errors
    /// [`TextError::Ocr`] if the engine failed.
    fn read_line(&mut self, line: &GrayImage) -> Result<Vec<OcrWord>, TextError>;
}

/// Parses Tesseract's TSV output: one row per word at level 5, columns
/// `level page block par line word left top width height conf text`.
/// Rows with an empty text or a negative confidence are skipped.
pub fn parse_tsv(tsv: &str) -> Vec<OcrWord> {
    tsv.lines()
        .filter_map(|row| {
            let cols: Vec<&str> = row.split('\t').collect();
            if cols.len() < 12 || cols[0] != "5" {
                return None;
            }
            let confidence: f32 = cols[10].trim().parse().ok()?;
            let text = cols[11..].join("\t").trim().to_string();
            (confidence >= 0.0 && !text.is_empty()).then_some(OcrWord { text, confidence })
        })
        .collect()
}

#[cfg(feature = "tesseract")]
pub use self::tess::TesseractOcr;

#[cfg(feature = "tesseract")]
mod tess {
    use image::GrayImage;
    use tesseract::{PageSegMode, Tesseract};

    use super::{Ocr, OcrWord, parse_tsv};
    use crate::TextError;

    /// Tesseract (Smith 2007, the engine of the thesis), through the
    /// `tesseract` crate against the system's libtesseract (Debian:
    /// `libtesseract-dev libleptonica-dev tesseract-ocr-eng`). Lines are
    /// read in page segmentation mode 7 (a single text line) with the LSTM
    /// engine; one call takes some 20–90 ms.
    pub struct TesseractOcr {
        engine: Option<Tesseract>,
        datapath: Option<String>,
        language: String,
    }

    impl std::fmt::Debug for TesseractOcr {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("TesseractOcr")
                .field("language", &self.language)
                .field("datapath", &self.datapath)
                .finish()
        }
    }

    impl TesseractOcr {
        /// An engine for `language` (e.g. `"eng"`) with the trained data in
        /// `datapath` (`None`: Tesseract's default, `/usr/share/tesseract-ocr/5/tessdata`
        /// on Debian).
        ///
        /// # Errors
        /// [`TextError::Ocr`] if Tesseract cannot start (no trained data
        /// for the language, say).
        pub fn new(datapath: Option<&str>, language: &str) -> Result<Self, TextError> {
            let mut ocr = Self {
                engine: None,
                datapath: datapath.map(str::to_owned),
                language: language.to_owned(),
            };
            ocr.engine = Some(ocr.start()?);
            Ok(ocr)
        }

        fn start(&self) -> Result<Tesseract, TextError> {
            let mut t =
                Tesseract::new(self.datapath.as_deref(), Some(&self.language)).map_err(|e| {
                    TextError::Ocr(format!(
                        "Tesseract could not start ({}): {e}",
                        self.language
                    ))
                })?;
            t.set_page_seg_mode(PageSegMode::PsmSingleLine);
            Ok(t)
        }
    }

    impl Ocr for TesseractOcr {
        fn read_line(&mut self, line: &GrayImage) -> Result<Vec<OcrWord>, TextError> {
            let (w, h) = line.dimensions();
            if w < 3 || h < 3 {
                return Ok(Vec::new());
            }
            // The builder API consumes the engine; a failure loses it, so a
            // fresh one is started for the next call.
            let engine = match self.engine.take() {
                Some(e) => e,
                None => self.start()?,
            };
            let engine = engine
                .set_frame(line.as_raw(), w as i32, h as i32, 1, w as i32)
                .map_err(|e| TextError::Ocr(format!("set image: {e}")))?;
            let mut engine = engine
                .recognize()
                .map_err(|e| TextError::Ocr(format!("recognise: {e}")))?;
            let tsv = engine
                .get_tsv_text(0)
                .map_err(|e| TextError::Ocr(format!("TSV: {e}")));
            self.engine = Some(engine);
            Ok(parse_tsv(&tsv?))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tsv_words_are_parsed_and_junk_rows_skipped() {
        let tsv = "level\tpage_num\tblock_num\tpar_num\tline_num\tword_num\tleft\ttop\twidth\theight\tconf\ttext\n\
                   1\t1\t0\t0\t0\t0\t0\t0\t200\t40\t-1\t\n\
                   5\t1\t1\t1\t1\t1\t10\t5\t50\t30\t91.5\tPorridge\n\
                   5\t1\t1\t1\t1\t2\t70\t5\t40\t30\t12\tOats\n\
                   5\t1\t1\t1\t1\t3\t70\t5\t40\t30\t-1\t\n\
                   5\t1\t1\t1\t1\t4\t70\t5\t40\tnot-a-number\n";
        let words = parse_tsv(tsv);
        assert_eq!(
            words,
            vec![
                OcrWord {
                    text: "Porridge".into(),
                    confidence: 91.5
                },
                OcrWord {
                    text: "Oats".into(),
                    confidence: 12.0
                },
            ]
        );
        assert!(parse_tsv("").is_empty());
        assert!(parse_tsv("garbage\x00\t\t\n5\t\t").is_empty());
    }
}
