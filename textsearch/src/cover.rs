//! Greedy set cover (thesis 7.3.2.3): the fewest (pose, zoom) pairs that
//! see every text quadrilateral, chosen greedily (Chvátal 1979: within a
//! factor `H(max set size)` of the optimum).
//!
//! ```
//! use amb_textsearch::cover::greedy_cover;
//! // Pair 0 sees quads 0 and 1, pair 1 sees 1, 2 and 3, pair 2 sees 3.
//! let cover = greedy_cover(4, &[vec![0, 1], vec![1, 2, 3], vec![3]])?;
//! assert_eq!(cover.chosen, vec![1, 0]);
//! assert!(cover.uncovered.is_empty());
//! # Ok::<(), amb_textsearch::TextError>(())
//! ```

use crate::TextError;

/// The result of [`greedy_cover`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cover {
    /// Indices of the chosen sets, in the order chosen.
    pub chosen: Vec<usize>,
    /// Elements no set holds.
    pub uncovered: Vec<usize>,
}

/// Chooses sets from `sets` (each a list of elements `< elements`) until
/// every element held by some set is covered, each time the set that
/// covers most elements not yet covered (ties: the lower index).
///
/// # Errors
/// [`TextError::InvalidInput`] if a set names an element `≥ elements`.
pub fn greedy_cover(elements: usize, sets: &[Vec<usize>]) -> Result<Cover, TextError> {
    if let Some((i, e)) = sets
        .iter()
        .enumerate()
        .find_map(|(i, s)| s.iter().find(|&&e| e >= elements).map(|&e| (i, e)))
    {
        return Err(TextError::InvalidInput(format!(
            "set {i} holds element {e}, but there are only {elements}"
        )));
    }
    let mut covered = vec![false; elements];
    let mut used = vec![false; sets.len()];
    let mut chosen = Vec::new();
    loop {
        let gain = |s: &Vec<usize>| {
            let mut seen = std::collections::BTreeSet::new();
            s.iter().filter(|&&e| !covered[e] && seen.insert(e)).count()
        };
        let best = sets
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, s)| (gain(s), i))
            .filter(|(g, _)| *g > 0)
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)));
        let Some((_, i)) = best else { break };
        used[i] = true;
        for &e in &sets[i] {
            covered[e] = true;
        }
        chosen.push(i);
    }
    Ok(Cover {
        chosen,
        uncovered: (0..elements).filter(|&e| !covered[e]).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_covers_everything_coverable_and_reports_the_rest() {
        let c = greedy_cover(
            6,
            &[vec![0, 1, 2], vec![2, 3], vec![3, 4], vec![0, 0, 0, 1]],
        )
        .unwrap();
        assert_eq!(c.chosen, vec![0, 2]);
        assert_eq!(c.uncovered, vec![5]);
        assert!(greedy_cover(3, &[vec![3]]).is_err());
        assert_eq!(
            greedy_cover(0, &[]).unwrap(),
            Cover {
                chosen: vec![],
                uncovered: vec![]
            }
        );
    }

    #[test]
    fn the_cover_is_never_worse_than_brute_force_by_more_than_the_harmonic_bound() {
        let mut state = 0x1234_5678_9abc_def1_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for _ in 0..200 {
            let n = 1 + (next() % 9) as usize;
            let sets: Vec<Vec<usize>> = (0..1 + next() % 7)
                .map(|_| (0..n).filter(|_| next().is_multiple_of(3)).collect())
                .collect();
            let c = greedy_cover(n, &sets).unwrap();
            let coverable: Vec<bool> = (0..n)
                .map(|e| sets.iter().any(|s| s.contains(&e)))
                .collect();
            for (e, can) in coverable.iter().enumerate() {
                assert_eq!(c.uncovered.contains(&e), !can);
            }
            // Brute force optimum.
            let mut best = usize::MAX;
            for mask in 0u32..1 << sets.len() {
                let ok = (0..n).all(|e| {
                    !coverable[e]
                        || (0..sets.len()).any(|i| mask >> i & 1 == 1 && sets[i].contains(&e))
                });
                if ok {
                    best = best.min(mask.count_ones() as usize);
                }
            }
            let biggest = sets.iter().map(Vec::len).max().unwrap_or(0).max(1);
            let h: f64 = (1..=biggest).map(|k| 1.0 / k as f64).sum();
            assert!(
                c.chosen.len() as f64 <= h * best as f64 + 1e-9,
                "{} vs {best}",
                c.chosen.len()
            );
        }
    }
}
