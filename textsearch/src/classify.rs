//! Identifying an object from its words (thesis 7.4, Table 7.2): a
//! multinomial Naive Bayes classifier (Manning et al., *Introduction to
//! Information Retrieval*, 2008, §13.2) trained on each object's text.
//!
//! `P(c | words) ∝ P(c) Π_w P(w | c)^{n_w}`, with `P(w | c) = (T_cw + α) /
//! (Σ_w' T_cw' + α |V|)` (Laplace smoothing α over the vocabulary `V` of
//! the training texts); words outside `V` are ignored.
//!
//! ```
//! use amb_textsearch::classify::NaiveBayes;
//! let nb = NaiveBayes::train(&[
//!     ("oats", "organic porridge oats wholegrain oats"),
//!     ("tea", "english breakfast tea bags black tea"),
//! ], 1.0)?;
//! let p = nb.classify(["porridge", "wholegrain", "tea"])?;
//! assert_eq!(p.class, "oats");
//! # Ok::<(), amb_textsearch::TextError>(())
//! ```

use std::collections::HashMap;

use crate::TextError;
use crate::read::normalise;

/// A trained classifier.
#[derive(Clone, Debug)]
pub struct NaiveBayes {
    classes: Vec<String>,
    log_prior: Vec<f64>,
    /// log P(w | c) per class, by word.
    log_likelihood: HashMap<String, Vec<f64>>,
}

/// A classification.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// The most likely class.
    pub class: String,
    /// Log posterior of every class (up to a common constant), in training order.
    pub log_posterior: Vec<(String, f64)>,
    /// Words that were in the vocabulary.
    pub words_used: usize,
}

impl NaiveBayes {
    /// Trains on `(class, text)` documents (several documents may share a
    /// class); texts are split into words as [`normalise`] does. `alpha`
    /// is the smoothing (1 for Laplace).
    ///
    /// # Errors
    /// [`TextError::InvalidInput`] for no documents, a class without any
    /// word, or `alpha` not positive.
    pub fn train(docs: &[(&str, &str)], alpha: f64) -> Result<Self, TextError> {
        if docs.is_empty() {
            return Err(TextError::InvalidInput("no training documents".into()));
        }
        if !(alpha > 0.0) || !alpha.is_finite() {
            return Err(TextError::InvalidInput(format!(
                "smoothing α = {alpha} is not positive"
            )));
        }
        let mut classes: Vec<String> = Vec::new();
        let mut doc_count: Vec<usize> = Vec::new();
        let mut counts: Vec<HashMap<String, usize>> = Vec::new();
        for (class, text) in docs {
            let c = match classes.iter().position(|x| x == class) {
                Some(c) => c,
                None => {
                    classes.push((*class).to_owned());
                    doc_count.push(0);
                    counts.push(HashMap::new());
                    classes.len() - 1
                }
            };
            doc_count[c] += 1;
            for w in text.split_whitespace().filter_map(normalise) {
                *counts[c].entry(w).or_default() += 1;
            }
        }
        if let Some(c) = counts.iter().position(HashMap::is_empty) {
            return Err(TextError::InvalidInput(format!(
                "class {:?} has no words",
                classes[c]
            )));
        }
        let vocab: std::collections::BTreeSet<&String> =
            counts.iter().flat_map(|m| m.keys()).collect();
        let v = vocab.len() as f64;
        let totals: Vec<f64> = counts
            .iter()
            .map(|m| m.values().sum::<usize>() as f64)
            .collect();
        let log_likelihood = vocab
            .iter()
            .map(|w| {
                let per_class = counts
                    .iter()
                    .zip(&totals)
                    .map(|(m, t)| {
                        ((*m.get(*w).unwrap_or(&0) as f64 + alpha) / (t + alpha * v)).ln()
                    })
                    .collect();
                ((*w).clone(), per_class)
            })
            .collect();
        let n = docs.len() as f64;
        Ok(Self {
            log_prior: doc_count.iter().map(|&k| (k as f64 / n).ln()).collect(),
            classes,
            log_likelihood,
        })
    }

    /// The classes, in training order.
    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    /// The most likely class of an object on which `words` were read.
    ///
    /// # Errors
    /// [`TextError::NoWords`] if none of the words is in the vocabulary.
    pub fn classify<'a>(
        &self,
        words: impl IntoIterator<Item = &'a str>,
    ) -> Result<Prediction, TextError> {
        let mut score = self.log_prior.clone();
        let mut used = 0;
        for w in words.into_iter().filter_map(normalise) {
            if let Some(l) = self.log_likelihood.get(&w) {
                used += 1;
                for (s, x) in score.iter_mut().zip(l) {
                    *s += x;
                }
            }
        }
        if used == 0 {
            return Err(TextError::NoWords);
        }
        let best = score
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
            .expect("at least one class");
        Ok(Prediction {
            class: self.classes[best].clone(),
            log_posterior: self.classes.iter().cloned().zip(score).collect(),
            words_used: used,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn likelihoods_are_laplace_smoothed_counts() {
        let nb = NaiveBayes::train(&[("a", "x x y"), ("b", "y z")], 1.0).unwrap();
        // V = {x, y, z}; class a: 3 words, P(x|a) = (2+1)/(3+3) = 0.5.
        assert!((nb.log_likelihood["x"][0] - 0.5f64.ln()).abs() < 1e-12);
        assert!((nb.log_likelihood["x"][1] - (1.0f64 / 5.0).ln()).abs() < 1e-12);
        let p = nb.classify(["z", "y"]).unwrap();
        assert_eq!((p.class.as_str(), p.words_used), ("b", 2));
        // Equal priors: posterior difference is the likelihood ratio.
        let d = p.log_posterior[1].1 - p.log_posterior[0].1;
        let want =
            (2.0f64 / 5.0).ln() + (2.0f64 / 5.0).ln() - (1.0f64 / 6.0).ln() - (2.0f64 / 6.0).ln();
        assert!((d - want).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        assert!(matches!(
            NaiveBayes::train(&[], 1.0),
            Err(TextError::InvalidInput(_))
        ));
        assert!(matches!(
            NaiveBayes::train(&[("a", "x")], 0.0),
            Err(TextError::InvalidInput(_))
        ));
        assert!(matches!(
            NaiveBayes::train(&[("a", "x"), ("b", "1 2 !")], 1.0),
            Err(TextError::InvalidInput(_))
        ));
        let nb = NaiveBayes::train(&[("a", "x")], 1.0).unwrap();
        assert!(matches!(
            nb.classify(["qqq", "!!"]),
            Err(TextError::NoWords)
        ));
        assert!(matches!(nb.classify([]), Err(TextError::NoWords)));
    }
}
