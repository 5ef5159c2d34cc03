//! Spell-checking (thesis 7.3.1.3): the words that pass are the *readable*
//! words found on an object.
//!
//! [`Hunspell`] checks words against a Hunspell dictionary with `spellbook`
//! (a pure-Rust Hunspell), e.g. Debian's `hunspell-en-us`
//! ([`Hunspell::debian_en_us`]). Any other checker can implement
//! [`Speller`].
//!
//! ```
//! use amb_textsearch::spell::{Hunspell, Speller};
//! let aff = "SET UTF-8\nSFX S Y 1\nSFX S 0 s .\n";
//! let dic = "2\noat/S\nporridge\n";
//! let speller = Hunspell::from_strs(aff, dic)?;
//! assert!(speller.check("oats") && speller.check("Porridge"));
//! assert!(!speller.check("oatz"));
//! # Ok::<(), amb_textsearch::TextError>(())
//! ```

use std::path::Path;

use crate::TextError;

/// Anything that says whether a word is spelt correctly.
pub trait Speller {
    /// Whether `word` (letters only, any case) is a correctly spelt word.
    fn check(&self, word: &str) -> bool;
}

/// A Hunspell dictionary.
pub struct Hunspell {
    dictionary: spellbook::Dictionary,
}

impl std::fmt::Debug for Hunspell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Hunspell { .. }")
    }
}

impl Hunspell {
    /// Debian's US English dictionary (apt `hunspell-en-us`):
    /// `/usr/share/hunspell/en_US.aff` and `.dic`.
    ///
    /// # Errors
    /// [`TextError::Dictionary`] if the files are missing or do not parse.
    pub fn debian_en_us() -> Result<Self, TextError> {
        Self::from_files(
            Path::new("/usr/share/hunspell/en_US.aff"),
            Path::new("/usr/share/hunspell/en_US.dic"),
        )
    }

    /// A dictionary from an affix file and a word list.
    ///
    /// # Errors
    /// [`TextError::Dictionary`] naming the file that is missing or does
    /// not parse.
    pub fn from_files(aff: &Path, dic: &Path) -> Result<Self, TextError> {
        let read = |p: &Path| {
            // Hunspell files may be Latin-1; Debian's en_US is UTF-8 (ASCII).
            std::fs::read(p)
                .map(|b| String::from_utf8_lossy(&b).into_owned())
                .map_err(|e| TextError::Dictionary {
                    path: p.display().to_string(),
                    reason: e.to_string(),
                })
        };
        let (a, d) = (read(aff)?, read(dic)?);
        Self::from_strs(&a, &d).map_err(|e| match e {
            TextError::Dictionary { reason, .. } => TextError::Dictionary {
                path: format!("{} + {}", aff.display(), dic.display()),
                reason,
            },
            other => other,
        })
    }

    /// A dictionary from the texts of an affix file and a word list.
    ///
    /// # Errors
    /// [`TextError::Dictionary`] if they do not parse.
    pub fn from_strs(aff: &str, dic: &str) -> Result<Self, TextError> {
        spellbook::Dictionary::new(aff, dic)
            .map(|dictionary| Self { dictionary })
            .map_err(|e| TextError::Dictionary {
                path: "<in memory>".into(),
                reason: e.to_string(),
            })
    }
}

impl Speller for Hunspell {
    fn check(&self, word: &str) -> bool {
        !word.is_empty() && self.dictionary.check(word)
    }
}

/// A fixed word list (case-insensitive), for tests and closed vocabularies.
#[derive(Clone, Debug, Default)]
pub struct WordList {
    words: std::collections::HashSet<String>,
}

impl WordList {
    /// The list of `words`.
    pub fn new<'a>(words: impl IntoIterator<Item = &'a str>) -> Self {
        Self {
            words: words.into_iter().map(str::to_lowercase).collect(),
        }
    }
}

impl Speller for WordList {
    fn check(&self, word: &str) -> bool {
        self.words.contains(&word.to_lowercase())
    }
}
