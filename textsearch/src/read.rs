//! Reading detected lines (thesis 7.3.1.3): each line rectified, read by
//! the OCR engine as it is and turned a half turn, its words spell-checked.
//!
//! The thesis passes both readings on; here the reading with more readable
//! letters (spelt words of at least [`ReadConfig::min_word_len`] letters
//! and confidence at least [`ReadConfig::min_confidence`], weighted by
//! length) is kept and the other dropped, because an upside-down line read
//! the wrong way round gives garbage in which short dictionary words turn
//! up by chance, costing precision (set [`ReadConfig::keep_both`] for the
//! thesis's behaviour). A line whose upright reading is already wholly
//! readable and confident ([`ReadConfig::accept_upright_confidence`]) is
//! not read turned. An OCR failure on a line is recorded in that
//! line's [`LineReading::error`] and the other lines are still read.

use image::GrayImage;

use crate::TextError;
use crate::detect::TextLine;
use crate::ocr::{Ocr, OcrWord};
use crate::quad::Quad;
use crate::rectify::{RectifyConfig, rectify, rectify_mapped, turned};
use crate::spell::Speller;

/// Parameters of reading.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadConfig {
    /// How lines are rectified.
    pub rectify: RectifyConfig,
    /// Fewest letters of a readable word (shorter spelt words are too often
    /// OCR noise).
    pub min_word_len: usize,
    /// Lowest OCR confidence (0–100) of a readable word.
    pub min_confidence: f32,
    /// Keep the readable words of both readings (the thesis), not just the
    /// better one.
    pub keep_both: bool,
    /// Binarise each line at its letters' ink level ([`crate::rectify`]);
    /// otherwise only its contrast is stretched.
    pub binarise: bool,
    /// Skip reading a line turned when its upright reading is already
    /// convincing: at least one word, every word readable, every
    /// confidence at least this (0–100). The turned reading of a line the
    /// right way up is garbage that cannot win, so this saves an OCR call
    /// on about half the lines without changing what is kept. Above 100
    /// never skips (the thesis: always both). Ignored with `keep_both`.
    pub accept_upright_confidence: f32,
}

impl Default for ReadConfig {
    fn default() -> Self {
        Self {
            rectify: RectifyConfig::default(),
            min_word_len: 3,
            min_confidence: 50.0,
            keep_both: false,
            binarise: true,
            accept_upright_confidence: 85.0,
        }
    }
}

/// What was read from one line.
#[derive(Clone, Debug, PartialEq)]
pub struct LineReading {
    /// Where the line is in the image.
    pub quad: Quad,
    /// Whether the kept reading is of the line turned a half turn.
    pub turned: bool,
    /// Every word of the kept reading, as the engine gave it.
    pub words: Vec<OcrWord>,
    /// The readable words: spelt, long and confident enough, lower case,
    /// stripped of punctuation.
    pub readable: Vec<String>,
    /// The OCR engine's error, if it failed on this line.
    pub error: Option<String>,
}

impl LineReading {
    /// Drops the word at the line's start (the end at `quad.corners[0]`
    /// and `[3]`) if `start`, and the word at its end (`[1]` and `[2]`) if
    /// `end`, then spell-checks what is left again. For a line cut off by
    /// the image's border or by the object's outline: the word there is
    /// likely a piece of one ("conte" for "content"), which the speller can
    /// pass. Does nothing to a reading that keeps both ways round
    /// ([`ReadConfig::keep_both`]), whose words are not in one order.
    pub fn drop_end_words(
        &mut self,
        start: bool,
        end: bool,
        speller: &dyn Speller,
        cfg: &ReadConfig,
    ) {
        if cfg.keep_both || self.words.is_empty() || !(start || end) {
            return;
        }
        // Read turned, the engine's first word is at the quad's far end.
        let (first, last) = if self.turned {
            (end, start)
        } else {
            (start, end)
        };
        if last {
            self.words.pop();
        }
        if first && !self.words.is_empty() {
            self.words.remove(0);
        }
        self.readable = readable(&self.words, speller, cfg);
    }
}

/// The word's letters, lower case, with punctuation at either end removed;
/// `None` if anything but letters (and inner apostrophes or hyphens) is left.
pub fn normalise(word: &str) -> Option<String> {
    let w = word.trim_matches(|c: char| !c.is_alphanumeric());
    let ok = !w.is_empty()
        && w.chars()
            .all(|c| c.is_alphabetic() || c == '\'' || c == '-')
        && w.chars().next().is_some_and(char::is_alphabetic);
    ok.then(|| w.to_lowercase())
}

fn readable(words: &[OcrWord], speller: &dyn Speller, cfg: &ReadConfig) -> Vec<String> {
    words
        .iter()
        .filter(|w| w.confidence >= cfg.min_confidence)
        .filter_map(|w| normalise(&w.text))
        .filter(|w| w.chars().count() >= cfg.min_word_len && speller.check(w))
        .collect()
}

/// Where a line that does not lie on a plane is in the image, for
/// [`rectify_mapped`]: e.g. a line printed round a can.
pub struct LineMap {
    /// The line's length and height as if seen squarely, pixels of the
    /// image at the scale of its letter height.
    pub size_px: [f32; 2],
    /// From a point of the line's rectangle (`s` along from its start, `t`
    /// across, each 0 to 1) to its pixel in the image.
    pub map: Box<dyn Fn(f32, f32) -> (f32, f32) + Send + Sync>,
}

/// Reads each of `lines` (found in `grey`).
///
/// # Errors
/// [`TextError::InvalidInput`] for an empty image; a line that cannot be
/// rectified or that the engine fails on gets its error in
/// [`LineReading::error`] instead.
pub fn read_lines(
    grey: &GrayImage,
    lines: &[TextLine],
    ocr: &mut dyn Ocr,
    speller: &dyn Speller,
    cfg: &ReadConfig,
) -> Result<Vec<LineReading>, TextError> {
    read_lines_mapped(grey, lines, &[], ocr, speller, cfg)
}

/// As [`read_lines`], with line `i` unrolled by `maps[i]` when it is
/// `Some` ([`rectify_mapped`]) instead of warped projectively; lines
/// beyond `maps` are warped.
///
/// # Errors
/// As [`read_lines`].
pub fn read_lines_mapped(
    grey: &GrayImage,
    lines: &[TextLine],
    maps: &[Option<LineMap>],
    ocr: &mut dyn Ocr,
    speller: &dyn Speller,
    cfg: &ReadConfig,
) -> Result<Vec<LineReading>, TextError> {
    if grey.width() == 0 || grey.height() == 0 {
        return Err(TextError::InvalidInput("the image is empty".into()));
    }
    let mut out = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        let mut reading = LineReading {
            quad: line.quad,
            turned: false,
            words: Vec::new(),
            readable: Vec::new(),
            error: None,
        };
        let result = (|| -> Result<(), TextError> {
            let ink = cfg.binarise.then_some(line.ink_level);
            let img = match maps.get(i).and_then(Option::as_ref) {
                Some(m) => rectify_mapped(
                    grey,
                    m.size_px,
                    line.letter_height_px,
                    line.polarity,
                    ink,
                    &cfg.rectify,
                    &m.map,
                )?,
                None => rectify(
                    grey,
                    &line.quad,
                    line.letter_height_px,
                    line.polarity,
                    ink,
                    &cfg.rectify,
                )?,
            };
            // Nothing left to read (binarisation found no ink inside the
            // line): an explicit empty reading, without calling the engine.
            if img.pixels().all(|p| p.0[0] == 255) {
                return Ok(());
            }
            let upright = ocr.read_line(&img)?;
            let ru = readable(&upright, speller, cfg);
            let convincing = !cfg.keep_both
                && !upright.is_empty()
                && ru.len() == upright.len()
                && upright
                    .iter()
                    .all(|w| w.confidence >= cfg.accept_upright_confidence);
            if convincing {
                (reading.words, reading.readable) = (upright, ru);
                return Ok(());
            }
            let flipped = ocr.read_line(&turned(&img))?;
            let rf = readable(&flipped, speller, cfg);
            let letters = |r: &[String]| r.iter().map(|w| w.chars().count()).sum::<usize>();
            if cfg.keep_both {
                reading.words = upright.into_iter().chain(flipped).collect();
                reading.readable = ru.into_iter().chain(rf).collect();
            } else if letters(&rf) > letters(&ru) {
                (reading.turned, reading.words, reading.readable) = (true, flipped, rf);
            } else {
                (reading.words, reading.readable) = (upright, ru);
            }
            Ok(())
        })();
        if let Err(e) = result {
            reading.error = Some(e.to_string());
        }
        out.push(reading);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spell::WordList;

    fn word(t: &str) -> OcrWord {
        OcrWord {
            text: t.into(),
            confidence: 90.0,
        }
    }

    #[test]
    fn a_cut_end_loses_its_word_whichever_way_the_line_was_read() {
        let speller = WordList::new(["high", "caffeine", "conte", "hig"]);
        let cfg = ReadConfig::default();
        let reading = |turned: bool| LineReading {
            quad: Quad::from_frame([50.0, 50.0], [1.0, 0.0], 80.0, 10.0),
            turned,
            words: ["high", "caffeine", "conte"].map(word).to_vec(),
            readable: vec!["high".into(), "caffeine".into(), "conte".into()],
            error: None,
        };
        let mut r = reading(false);
        r.drop_end_words(false, true, &speller, &cfg);
        assert_eq!(r.readable, ["high", "caffeine"]);
        // Read turned, the quad's end is where the engine's first word is.
        let mut r = reading(true);
        r.drop_end_words(false, true, &speller, &cfg);
        assert_eq!(r.readable, ["caffeine", "conte"]);
        let mut r = reading(false);
        r.drop_end_words(true, true, &speller, &cfg);
        assert_eq!(r.readable, ["caffeine"]);
        let mut r = reading(false);
        r.drop_end_words(false, false, &speller, &cfg);
        assert_eq!(r.readable.len(), 3);
        // Kept both ways round, the order is unknown: nothing dropped.
        let mut r = reading(false);
        r.drop_end_words(
            true,
            true,
            &speller,
            &ReadConfig {
                keep_both: true,
                ..cfg.clone()
            },
        );
        assert_eq!(r.readable.len(), 3);
    }
}
