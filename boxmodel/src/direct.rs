//! DIRECT-L: the locally biased DIRECT global optimiser used for
//! frame-to-frame box tracking (thesis 6.4.2.3, eq. 6.10).
//!
//! The thesis minimises the box-fitness over 6 + L parameters (eq. 6.14 and
//! 6.12) with NLopt's `NLOPT_GN_DIRECT_L`. This module is a pure-Rust
//! re-implementation of that algorithm so that amb needs no C toolchain.
//!
//! # The algorithm
//!
//! DIRECT (Jones, Perttunen & Stuckman 1993, "Lipschitzian optimization
//! without the Lipschitz constant", J. Optim. Theory Appl. 79(1),
//! doi:10.1007/BF00941892) partitions the (normalised) search box into
//! hyper-rectangles, each sampled at its centre, and in every round divides
//! the *potentially optimal* ones: those on the lower-right convex hull of
//! the points (size d, centre value f) that could hold the minimum for some
//! Lipschitz constant K > 0 and that promise an improvement of at least
//! ε |f_min| (the ε condition). DIRECT-L (Gablonsky & Kelley 2001, "A
//! locally-biased form of the DIRECT algorithm", J. Global Optim. 21(1),
//! doi:10.1023/A:1017930332101) changes two things:
//!
//! 1. the size of a rectangle is half its **longest side** (an ∞-norm
//!    measure) instead of half its diagonal, so rectangles fall into few size
//!    classes, one per division level;
//! 2. of the rectangles on the hull with equal size and equal value, **only
//!    one** is divided (here, as in NLopt, the oldest).
//!
//! Division is Jones's: the centre `c` is sampled at `c ± δ e_i` (δ = a third
//! of the side) along every longest side i, and the sides are trisected in
//! increasing order of `w_i = min(f(c + δ e_i), f(c − δ e_i))`, so the best
//! new points end up in the largest children.
//!
//! # What exactly this implements, and where it differs from NLopt
//!
//! It reproduces NLopt's `cdirect` (Steven G. Johnson's re-implementation,
//! `src/algs/cdirect/cdirect.c`), which is what `NLOPT_GN_DIRECT_L` runs:
//! `cdirect(..., magic_eps = 0, which_alg = 13)`, i.e. `which_diam = 1`
//! (half the longest side), `which_div = 1` (trisect all longest sides, in
//! order of `w_i`), `which_opt = 1` (one rectangle per equal (d, f)):
//!
//! - the box is scaled to the unit hypercube and `f` is called at
//!   `x = lower + u (upper − lower)`;
//! - side lengths are integer levels (side `3^-level`, as in Gablonsky's
//!   DIRECT code), so size classes are exact; NLopt gets the same classes by
//!   rounding d to `f32`. The widths themselves are the same repeated
//!   products by ⅓ as NLopt's, so sample points are bit-identical;
//! - the hull is NLopt's monotone-chain lower hull from the smallest to the
//!   largest size class (collinear points kept; see [`HullRule`] for the one
//!   place where NLopt's hull is not convex), and hull point i is divided
//!   when `f_i − K d_i ≤ f_min − ε |f_min|` with `K` the larger of the slopes
//!   to its hull neighbours, or when it is the largest class. As in NLopt,
//!   the test for later hull points sees the *current* f_min and the
//!   current size of hull points already divided in the same round;
//! - ages break ties exactly as NLopt's (size, f, age) ordering does; the
//!   stopping tests (budget, target value) run after every evaluation, so a
//!   run stops in the middle of a division, like NLopt's.
//!
//! Differences, all documented at the item they concern:
//!
//! - **ε default.** [`DirectConfig::default`] uses ε = 1e-4, the value
//!   Jones (1993) and Gablonsky & Kelley (2001) recommend and Gablonsky's
//!   original code (`NLOPT_GN_ORIG_DIRECT_L`) uses. NLopt's
//!   `NLOPT_GN_DIRECT_L` passes ε = 0 unless the `magic_eps` parameter is
//!   set; [`DirectConfig::nlopt`] gives that and NLopt's hull, and with it
//!   this module samples the same points as NLopt (up to the tie order
//!   below).
//! - **Hull.** NLopt appends the largest class to its hull without the
//!   monotone chain's popping step, so it can divide rectangles that are
//!   not potentially optimal. The default [`HullRule::Exact`] builds the
//!   true lower hull (Gablonsky & Kelley's definition, checked against a
//!   brute-force reference in the tests); [`HullRule::Nlopt`] reproduces
//!   NLopt. NLopt's test also admits K = 0 (the papers ask K > 0), which
//!   only matters on exact ties; both rules keep that.
//! - **Ties in the division order.** NLopt sorts the `w_i` with `qsort`
//!   (not stable); here equal `w_i` keep the order of i.
//! - **Non-finite values.** NLopt's `cdirect` has no special handling (a
//!   NaN corrupts its ordering). Here NaN and ±∞ are *infeasible* points, as
//!   in Gablonsky's DIRECT (`DIRreplaceInf`, JG 01/22/01): their rectangles
//!   rank as if their value were `f_max + 1`, one more than the largest
//!   finite value seen so far (1 if none), which keeps them divisible but
//!   last in their size class. Gablonsky's further step, giving an
//!   infeasible centre the value of a feasible point nearby, is not done.
//!   They never become the best point.
//! - **Target.** Stops when `f ≤ target` (NLopt's `stopval` stops on
//!   `f < stopval`).
//! - **Unreachable fallback.** NLopt retries a round with ε = 0 and then
//!   divides the largest rectangle when a round divided nothing; with
//!   DIRECT-L's rule that the largest class is always divided this cannot
//!   happen, so there is no such code here.
//! - **Measured against NLopt 2.9.1** (`tests/nlopt_cross_check.rs`, feature
//!   `nlopt`): with [`DirectConfig::nlopt`], budgets 100/300/1000 on nine
//!   test functions give NLopt's best f every time. The evaluated points
//!   are identical for all 1000 evaluations on Hartmann 3/6 and Shekel
//!   5/7/10, for 943 on Goldstein–Price, 259 on the six-hump camel and 61
//!   on Branin and 2-D Rosenbrock, where NLopt divides one rectangle more
//!   in a round (on Branin: a (level 4, 4) rectangle that the standard
//!   monotone chain drops from the hull). The cause is not found yet.
//! - `ftol`, `maxtime` and forced stops are not offered; a round limit
//!   ([`DirectConfig::max_iterations`]) is, which NLopt lacks.
//!
//! # Performance
//!
//! Each round costs O(R log R) bookkeeping for R rectangles plus the
//! evaluations. `benches/direct.rs`: 1000 evaluations of Hartmann 6 take
//! about 0.41 ms here, NLopt's about 0.51 ms (2-core machine, shared).
//!
//! # Example
//!
//! ```
//! use amb_boxmodel::direct::{DirectConfig, StopReason, minimise};
//! // Six-hump camel: two global minima f* = -1.0316 at (±0.0898, ∓0.7126).
//! let camel = |x: &[f64]| {
//!     let (a, b) = (x[0], x[1]);
//!     (4.0 - 2.1 * a * a + a.powi(4) / 3.0) * a * a + a * b + (-4.0 + 4.0 * b * b) * b * b
//! };
//! let r = minimise(camel, &[-3.0, -2.0], &[3.0, 2.0], 500, &DirectConfig::default())?;
//! assert!((r.f_best + 1.0316).abs() < 1e-3);
//! assert_eq!(r.stop, StopReason::MaxEvaluations);
//! assert_eq!(r.evaluations, 500);
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```

use std::cmp::Ordering;
use std::collections::BTreeMap;

use crate::BoxModelError;

/// Settings of [`minimise`] other than the (required) evaluation budget.
///
/// ```
/// use amb_boxmodel::direct::{DirectConfig, HullRule};
/// let c = DirectConfig::default();
/// assert_eq!(c.epsilon, 1e-4);
/// assert_eq!((c.max_iterations, c.target, c.x_tol_rel), (None, None, None));
/// assert_eq!(c.hull, HullRule::Exact);
/// // NLOPT_GN_DIRECT_L's defaults:
/// assert_eq!((DirectConfig::nlopt().epsilon, DirectConfig::nlopt().hull), (0.0, HullRule::Nlopt));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct DirectConfig {
    /// ε of the potentially-optimal test (Jones 1993 eq. 6, Gablonsky &
    /// Kelley 2001 Def. 2.1): a rectangle must promise at least
    /// `f_min − ε |f_min|` (dimensionless, ≥ 0). Default 1e-4 (the papers'
    /// value); NLopt's `NLOPT_GN_DIRECT_L` uses 0 ([`DirectConfig::nlopt`]).
    pub epsilon: f64,
    /// Stop after this many rounds of selection and division (the division
    /// of the initial box is round 1). `None` (default): no limit.
    pub max_iterations: Option<usize>,
    /// Stop as soon as an evaluation gives `f ≤ target` (units of f).
    /// `None` (default): no target. Thesis 6.4.2.3 does not use one.
    pub target: Option<f64>,
    /// Stop after a round in which every divided rectangle ended with all
    /// sides at most this fraction of the box's side (dimensionless, > 0;
    /// NLopt's `xtol_rel` as `cdirect` applies it). Since a rectangle of
    /// the largest size class is divided in every round, this fires only
    /// once that rectangle too ends below the tolerance, i.e. late.
    /// `None` (default): off.
    pub x_tol_rel: Option<f64>,
    /// How the lower convex hull of (size, value) is built. Default
    /// [`HullRule::Exact`] (the papers' definition); [`DirectConfig::nlopt`]
    /// uses [`HullRule::Nlopt`].
    pub hull: HullRule,
}

/// The convex-hull step that picks the candidate rectangles of a round.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HullRule {
    /// The lower convex hull from the smallest to the largest size class,
    /// so that exactly the potentially optimal rectangles of Gablonsky &
    /// Kelley (2001, Def. 2.1) are divided (with K ≥ 0, see below).
    #[default]
    Exact,
    /// NLopt's `convex_hull` as it is: the monotone chain appends the
    /// largest class without popping earlier points, so a point under the
    /// chord from the smallest to the largest class but above the last hull
    /// edge stays in the hull and may be divided too (a few extra
    /// divisions). Use it to reproduce `NLOPT_GN_DIRECT_L` point for point.
    Nlopt,
}

impl Default for DirectConfig {
    fn default() -> Self {
        Self {
            epsilon: 1e-4,
            max_iterations: None,
            target: None,
            x_tol_rel: None,
            hull: HullRule::Exact,
        }
    }
}

impl DirectConfig {
    /// The settings NLopt's `NLOPT_GN_DIRECT_L` runs with by default
    /// (ε = 0, NLopt's hull, no other stopping rule): with them [`minimise`]
    /// samples the same points as NLopt (up to the tie order of the module
    /// docs).
    pub fn nlopt() -> Self {
        Self {
            epsilon: 0.0,
            hull: HullRule::Nlopt,
            ..Self::default()
        }
    }
}

/// Why [`minimise`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StopReason {
    /// The evaluation budget was used up.
    MaxEvaluations,
    /// [`DirectConfig::max_iterations`] rounds were done.
    MaxIterations,
    /// An evaluation reached [`DirectConfig::target`].
    TargetReached,
    /// Every rectangle divided in the last round was below
    /// [`DirectConfig::x_tol_rel`].
    XTolerance,
}

/// What [`minimise`] found, with its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectResult {
    /// The best point evaluated (original coordinates, inside the bounds).
    pub x_best: Vec<f64>,
    /// `f(x_best)`, exactly as the objective returned it (finite).
    pub f_best: f64,
    /// Number of objective evaluations made.
    pub evaluations: usize,
    /// Rounds of selection and division begun (the initial box's division
    /// is round 1; 0 if the budget ended at the centre).
    pub iterations: usize,
    /// Why the search stopped.
    pub stop: StopReason,
    /// Hyper-rectangles in the partition when it stopped.
    pub rectangles: usize,
    /// Evaluations that returned NaN or ±∞ (treated as infeasible).
    pub infeasible_evaluations: usize,
}

/// Minimise `f` over the box `[lower, upper]` with DIRECT-L, spending at
/// most `max_evaluations` calls of `f`.
///
/// # Arguments
/// - `f`: the objective, called with a point of length n inside the box.
///   NaN and ±∞ are allowed and mean "infeasible" (see the module docs).
/// - `lower`, `upper`: the box (any units), `lower[i] < upper[i]`, finite.
/// - `max_evaluations`: the budget (≥ 1). The search uses it all unless
///   another rule in `config` stops it first.
///
/// # Returns
/// The best point found and diagnostics ([`DirectResult`]). The same
/// inputs always give the same result (no randomness).
///
/// # Errors
/// [`BoxModelError::EmptyBounds`], [`BoxModelError::BoundsLengthMismatch`],
/// [`BoxModelError::NonFiniteBound`], [`BoxModelError::EmptyInterval`],
/// [`BoxModelError::ZeroBudget`], [`BoxModelError::InvalidConfig`], and
/// [`BoxModelError::NoFiniteValue`] when `f` never returned a finite value.
pub fn minimise<F>(
    f: F,
    lower: &[f64],
    upper: &[f64],
    max_evaluations: usize,
    config: &DirectConfig,
) -> Result<DirectResult, BoxModelError>
where
    F: FnMut(&[f64]) -> f64,
{
    validate(lower, upper, max_evaluations, config)?;
    let n = lower.len();
    let mut eval = Evaluator {
        f,
        lower,
        width: lower.iter().zip(upper).map(|(l, u)| u - l).collect(),
        upper,
        x: vec![0.0; n],
        evaluations: 0,
        max_evaluations,
        target: config.target,
        best_x: lower.to_vec(),
        best_f: f64::INFINITY,
        f_max: None,
        infeasible: 0,
        stop: None,
    };
    let mut search = Search::new(n);
    let iterations = search.run(&mut eval, config);
    if eval.best_f == f64::INFINITY {
        return Err(BoxModelError::NoFiniteValue {
            evaluations: eval.evaluations,
        });
    }
    Ok(DirectResult {
        x_best: eval.best_x,
        f_best: eval.best_f,
        evaluations: eval.evaluations,
        iterations,
        // `run` only returns once a stop reason is set.
        stop: eval.stop.unwrap_or(StopReason::MaxEvaluations),
        rectangles: search.len(),
        infeasible_evaluations: eval.infeasible,
    })
}

fn validate(
    lower: &[f64],
    upper: &[f64],
    max_evaluations: usize,
    config: &DirectConfig,
) -> Result<(), BoxModelError> {
    if lower.len() != upper.len() {
        return Err(BoxModelError::BoundsLengthMismatch {
            lower: lower.len(),
            upper: upper.len(),
        });
    }
    if lower.is_empty() {
        return Err(BoxModelError::EmptyBounds);
    }
    for (index, (&l, &u)) in lower.iter().zip(upper).enumerate() {
        if !l.is_finite() || !u.is_finite() {
            return Err(BoxModelError::NonFiniteBound {
                index,
                lower: l,
                upper: u,
            });
        }
        if !(l < u) || !(u - l).is_finite() {
            return Err(BoxModelError::EmptyInterval {
                index,
                lower: l,
                upper: u,
            });
        }
    }
    if max_evaluations == 0 {
        return Err(BoxModelError::ZeroBudget);
    }
    if !(config.epsilon >= 0.0) || !config.epsilon.is_finite() {
        return Err(BoxModelError::InvalidConfig {
            field: "epsilon",
            value: config.epsilon,
            reason: "must be finite and >= 0",
        });
    }
    if let Some(t) = config.target
        && t.is_nan()
    {
        return Err(BoxModelError::InvalidConfig {
            field: "target",
            value: t,
            reason: "must not be NaN",
        });
    }
    if let Some(x) = config.x_tol_rel
        && !(x > 0.0 && x.is_finite())
    {
        return Err(BoxModelError::InvalidConfig {
            field: "x_tol_rel",
            value: x,
            reason: "must be finite and > 0",
        });
    }
    Ok(())
}

/// One sampled value: finite, or infeasible (NaN or ±∞ from the objective).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sample {
    Feasible(f64),
    Infeasible,
}

/// Calls the objective in original coordinates, keeps the best point and
/// applies the per-evaluation stopping rules (budget, target).
struct Evaluator<'a, F> {
    f: F,
    lower: &'a [f64],
    upper: &'a [f64],
    width: Vec<f64>,
    x: Vec<f64>,
    evaluations: usize,
    max_evaluations: usize,
    target: Option<f64>,
    best_x: Vec<f64>,
    best_f: f64,
    /// Largest finite value seen, for ranking infeasible points.
    f_max: Option<f64>,
    infeasible: usize,
    stop: Option<StopReason>,
}

impl<F: FnMut(&[f64]) -> f64> Evaluator<'_, F> {
    /// Evaluate at `u` in the unit cube. Sets `stop` when a rule fires.
    fn eval(&mut self, u: &[f64]) -> Sample {
        for (i, x) in self.x.iter_mut().enumerate() {
            // NLopt's cdirect_uf mapping; the clamp only matters when
            // rounding puts a point within an ulp outside the box.
            *x = (self.lower[i] + u[i] * self.width[i]).clamp(self.lower[i], self.upper[i]);
        }
        let value = (self.f)(&self.x);
        self.evaluations += 1;
        let sample = if value.is_finite() {
            if value < self.best_f {
                self.best_f = value;
                self.best_x.copy_from_slice(&self.x);
            }
            self.f_max = Some(self.f_max.map_or(value, |m| m.max(value)));
            Sample::Feasible(value)
        } else {
            self.infeasible += 1;
            Sample::Infeasible
        };
        if let Some(t) = self.target
            && self.best_f <= t
        {
            self.stop = Some(StopReason::TargetReached);
        } else if self.evaluations >= self.max_evaluations {
            self.stop = Some(StopReason::MaxEvaluations);
        }
        sample
    }

    /// The value an infeasible rectangle ranks with: f_max + 1 (Gablonsky's
    /// DIRreplaceInf), 1 when no finite value has been seen.
    fn infeasible_value(&self) -> f64 {
        self.f_max.map_or(1.0, |m| m + 1.0)
    }

    fn value(&self, s: Sample) -> f64 {
        match s {
            Sample::Feasible(v) => v,
            Sample::Infeasible => self.infeasible_value(),
        }
    }
}

/// `f64` ordered by `total_cmp` (only finite values are stored).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Total(f64);
impl Eq for Total {}
impl PartialOrd for Total {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Total {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// Order of rectangles inside a size class: feasible before infeasible
/// (which rank as f_max + 1), then by value, then oldest first — NLopt's
/// (d, f, age) order within one d.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Key {
    infeasible: bool,
    value: Total,
    age: u64,
}

/// The partition: hyper-rectangles in the unit cube, by size class.
struct Search {
    n: usize,
    /// Centre of rectangle r: `centre[r*n..(r+1)*n]`.
    centre: Vec<f64>,
    /// Side of rectangle r along i is `3^-level[r*n+i]`.
    level: Vec<u32>,
    sample: Vec<Sample>,
    key: Vec<Key>,
    next_age: u64,
    /// Size class (the smallest level, i.e. the longest side) → rectangles.
    classes: BTreeMap<u32, BTreeMap<Key, usize>>,
    /// `widths[k]` = 3^-k as NLopt computes it (repeated products by ⅓).
    widths: Vec<f64>,
}

const THIRD: f64 = 1.0 / 3.0;

impl Search {
    fn new(n: usize) -> Self {
        Self {
            n,
            centre: Vec::new(),
            level: Vec::new(),
            sample: Vec::new(),
            key: Vec::new(),
            next_age: 0,
            classes: BTreeMap::new(),
            widths: vec![1.0],
        }
    }

    fn len(&self) -> usize {
        self.sample.len()
    }

    fn width(&mut self, level: u32) -> f64 {
        let k = level as usize;
        while self.widths.len() <= k {
            let last = self.widths[self.widths.len() - 1];
            self.widths.push(last * THIRD);
        }
        self.widths[k]
    }

    fn class_of(&self, r: usize) -> u32 {
        let n = self.n;
        self.level[r * n..(r + 1) * n]
            .iter()
            .copied()
            .min()
            .unwrap_or(0)
    }

    /// The DIRECT-L size measure d = half the longest side (unit cube).
    fn size(&mut self, r: usize) -> f64 {
        let k = self.class_of(r);
        0.5 * self.width(k)
    }

    fn make_key(&mut self, s: Sample) -> Key {
        let age = self.next_age;
        self.next_age += 1;
        match s {
            Sample::Feasible(v) => Key {
                infeasible: false,
                value: Total(v),
                age,
            },
            Sample::Infeasible => Key {
                infeasible: true,
                value: Total(0.0),
                age,
            },
        }
    }

    fn insert(&mut self, centre: &[f64], level: &[u32], s: Sample) -> usize {
        let r = self.sample.len();
        self.centre.extend_from_slice(centre);
        self.level.extend_from_slice(level);
        self.sample.push(s);
        let key = self.make_key(s);
        self.key.push(key);
        let class = self.class_of(r);
        self.classes.entry(class).or_default().insert(key, r);
        r
    }

    fn detach(&mut self, r: usize) {
        let class = self.class_of(r);
        if let Some(members) = self.classes.get_mut(&class) {
            members.remove(&self.key[r]);
            if members.is_empty() {
                self.classes.remove(&class);
            }
        }
    }

    /// The whole search; returns the number of rounds begun.
    fn run<F: FnMut(&[f64]) -> f64>(
        &mut self,
        eval: &mut Evaluator<'_, F>,
        c: &DirectConfig,
    ) -> usize {
        let n = self.n;
        let centre = vec![0.5; n];
        let s = eval.eval(&centre);
        let root = self.insert(&centre, &vec![0; n], s);
        if eval.stop.is_some() {
            return 0;
        }
        let mut rounds = 0;
        let mut first = Some(root);
        loop {
            if let Some(m) = c.max_iterations
                && rounds >= m
            {
                eval.stop = Some(StopReason::MaxIterations);
                return rounds;
            }
            rounds += 1;
            if let Some(r) = first.take() {
                // Round 1: the initial box is the only rectangle.
                self.divide(r, eval);
                if eval.stop.is_some() {
                    return rounds;
                }
                continue;
            }
            let mut all_small = true;
            let hull = self.hull(eval, c.hull);
            for i in 0..hull.len() {
                let (x, y) = self.point(hull[i], eval);
                let mut k = f64::NEG_INFINITY;
                if i > 0 {
                    let (xm, ym) = self.point(hull[i - 1], eval);
                    k = k.max((y - ym) / (x - xm));
                }
                if i + 1 < hull.len() {
                    let (xp, yp) = self.point(hull[i + 1], eval);
                    k = k.max((y - yp) / (x - xp));
                }
                let threshold = eval.best_f - c.epsilon * eval.best_f.abs();
                if y - k * x <= threshold || i + 1 == hull.len() {
                    self.divide(hull[i], eval);
                    if eval.stop.is_some() {
                        return rounds;
                    }
                    if let Some(tol) = c.x_tol_rel {
                        all_small &= self.is_small(hull[i], tol);
                    }
                }
            }
            if c.x_tol_rel.is_some() && all_small {
                eval.stop = Some(StopReason::XTolerance);
                return rounds;
            }
        }
    }

    /// (d, f) of rectangle r now, infeasible ranking as f_max + 1.
    fn point<F: FnMut(&[f64]) -> f64>(&mut self, r: usize, eval: &Evaluator<'_, F>) -> (f64, f64) {
        (self.size(r), eval.value(self.sample[r]))
    }

    fn is_small(&mut self, r: usize, tol: f64) -> bool {
        let n = self.n;
        (0..n).all(|i| {
            let l = self.level[r * n + i];
            self.width(l) <= tol
        })
    }

    /// The lower convex hull of the class minima from the smallest to the
    /// largest size (NLopt's `convex_hull` with `allow_dups = 0`): one
    /// rectangle per size class, the best (then oldest) one.
    fn hull<F: FnMut(&[f64]) -> f64>(
        &mut self,
        eval: &Evaluator<'_, F>,
        rule: HullRule,
    ) -> Vec<usize> {
        // Class minima in increasing size (decreasing level). Classes whose
        // sizes coincide (only after 3^-k underflows) are merged.
        let mins: Vec<(u32, usize)> = self
            .classes
            .iter()
            .rev()
            .filter_map(|(&k, members)| members.values().next().map(|&r| (k, r)))
            .collect();
        let mut pts: Vec<(f64, f64, usize)> = Vec::with_capacity(mins.len());
        for (k, r) in mins {
            let p = (0.5 * self.width(k), eval.value(self.sample[r]), r);
            match pts.last_mut() {
                Some(last) if last.0 == p.0 => {
                    if (p.1, self.key[p.2].age) < (last.1, self.key[last.2].age) {
                        *last = p;
                    }
                }
                _ => pts.push(p),
            }
        }
        lower_hull(
            &pts.iter().map(|&(x, y, _)| (x, y)).collect::<Vec<_>>(),
            rule,
        )
        .into_iter()
        .map(|i| pts[i].2)
        .collect()
    }

    /// Jones's division of rectangle r: sample c ± δ e_i along every longest
    /// side, then trisect those sides in increasing order of
    /// w_i = min(f(c + δ e_i), f(c − δ e_i)). Stops early (like NLopt) when
    /// an evaluation sets a stop reason; the partition is then left as it
    /// was before the division.
    fn divide<F: FnMut(&[f64]) -> f64>(&mut self, r: usize, eval: &mut Evaluator<'_, F>) {
        let n = self.n;
        let kmin = self.class_of(r);
        let w = self.width(kmin);
        let mut c: Vec<f64> = self.centre[r * n..(r + 1) * n].to_vec();
        let mut samples: Vec<(usize, Sample, Sample)> = Vec::new();
        for i in 0..n {
            if self.level[r * n + i] != kmin {
                continue;
            }
            let saved = c[i];
            c[i] = saved - w * THIRD;
            let minus = eval.eval(&c);
            if eval.stop.is_some() {
                return;
            }
            c[i] = saved + w * THIRD;
            let plus = eval.eval(&c);
            if eval.stop.is_some() {
                return;
            }
            c[i] = saved;
            samples.push((i, minus, plus));
        }
        let rank = |s: Sample| match s {
            Sample::Feasible(v) => v,
            Sample::Infeasible => f64::INFINITY,
        };
        samples.sort_by(|a, b| {
            rank(a.1)
                .min(rank(a.2))
                .total_cmp(&rank(b.1).min(rank(b.2)))
        });
        self.detach(r);
        let mut level: Vec<u32> = self.level[r * n..(r + 1) * n].to_vec();
        for (i, minus, plus) in samples {
            level[i] += 1;
            let step = self.width(level[i]);
            // The parent is re-aged at every trisection, as in NLopt.
            self.next_age += 1;
            for (sign, s) in [(-1.0, minus), (1.0, plus)] {
                let mut child = c.clone();
                child[i] += step * sign;
                self.insert(&child, &level, s);
            }
        }
        self.level[r * n..(r + 1) * n].copy_from_slice(&level);
        // Parent's final age: the one given at its last trisection, i.e.
        // just before its last two children (NLopt: rdiv[2] = age++).
        let age = self.next_age - 3;
        self.key[r].age = age;
        let class = self.class_of(r);
        let key = self.key[r];
        self.classes.entry(class).or_default().insert(key, r);
    }
}

/// Indices of the lower convex hull of `pts` (sorted by strictly increasing
/// x), from the first to the last point, keeping collinear points: NLopt's
/// monotone chain (Andrew 1979) with its pre-filter of points above the
/// chord from the first to the last point. With [`HullRule::Nlopt`] the
/// last point is appended without the popping step, as NLopt does.
fn lower_hull(pts: &[(f64, f64)], rule: HullRule) -> Vec<usize> {
    let Some(&(x0, y0)) = pts.first() else {
        return Vec::new();
    };
    let mut hull = vec![0];
    if pts.len() == 1 {
        return hull;
    }
    let last = pts.len() - 1;
    let (x1, y1) = pts[last];
    let min_slope = (y1 - y0) / (x1 - x0);
    for (j, &(x, y)) in pts.iter().enumerate().skip(1) {
        if j < last && y > y0 + (x - x0) * min_slope {
            continue;
        }
        if j == last && rule == HullRule::Nlopt {
            break;
        }
        while hull.len() > 1 {
            let (ax, ay) = pts[hull[hull.len() - 1]];
            let (bx, by) = pts[hull[hull.len() - 2]];
            // (t1 − t2) × (k − t2) ≥ 0: a left turn (or straight) to k.
            if (ax - bx) * (y - by) - (ay - by) * (x - bx) >= 0.0 {
                break;
            }
            hull.pop();
        }
        hull.push(j);
    }
    if rule == HullRule::Nlopt {
        hull.push(last);
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Potentially optimal by definition (Gablonsky & Kelley 2001, Def.
    /// 2.1): ∃ K with f_j − K d_j ≤ f_i − K d_i ∀ i and
    /// f_j − K d_j ≤ f_min − ε |f_min|. The best K is the smallest slope to a
    /// larger rectangle. The paper asks K > 0; NLopt's hull test admits
    /// K = 0, which differs only on ties (equal values in several classes,
    /// e.g. a constant function with ε = 0), so the reference takes K ≥ 0.
    fn brute_force(pts: &[(f64, f64)], f_min: f64, eps: f64) -> Vec<usize> {
        (0..pts.len())
            .filter(|&j| {
                let (dj, fj) = pts[j];
                let lo = pts
                    .iter()
                    .filter(|p| p.0 < dj)
                    .map(|p| (fj - p.1) / (dj - p.0))
                    .fold(f64::NEG_INFINITY, f64::max);
                let hi = pts
                    .iter()
                    .filter(|p| p.0 > dj)
                    .map(|p| (p.1 - fj) / (p.0 - dj))
                    .fold(f64::INFINITY, f64::min);
                hi >= 0.0
                    && lo <= hi
                    && (hi == f64::INFINITY || fj - hi * dj <= f_min - eps * f_min.abs())
            })
            .collect()
    }

    fn selected(pts: &[(f64, f64)], f_min: f64, eps: f64, rule: HullRule) -> Vec<usize> {
        let hull = lower_hull(pts, rule);
        (0..hull.len())
            .filter(|&i| {
                let (x, y) = pts[hull[i]];
                let mut k = f64::NEG_INFINITY;
                if i > 0 {
                    let (xm, ym) = pts[hull[i - 1]];
                    k = k.max((y - ym) / (x - xm));
                }
                if i + 1 < hull.len() {
                    let (xp, yp) = pts[hull[i + 1]];
                    k = k.max((y - yp) / (x - xp));
                }
                y - k * x <= f_min - eps * f_min.abs() || i + 1 == hull.len()
            })
            .map(|i| hull[i])
            .collect()
    }

    #[test]
    fn hull_of_a_known_set() {
        // Sizes 1/18, 1/6, 1/2 (levels 2, 1, 0).
        for rule in [HullRule::Exact, HullRule::Nlopt] {
            let pts = [(1.0 / 18.0, 0.0), (1.0 / 6.0, 1.0), (0.5, 1.5)];
            // (1/6, 1) lies above the chord from (1/18, 0) to (1/2, 1.5).
            assert_eq!(lower_hull(&pts, rule), vec![0, 2]);
            let pts = [(1.0 / 18.0, 0.0), (1.0 / 6.0, 0.2), (0.5, 1.5)];
            assert_eq!(lower_hull(&pts, rule), vec![0, 1, 2]);
        }
        // NLopt's quirk: (1/6, −1) is under the chord (1/54, 0)–(1/2, 0)
        // but above the hull edge from (1/18, −10) to (1/2, 0).
        let pts = [
            (1.0 / 54.0, 0.0),
            (1.0 / 18.0, -10.0),
            (1.0 / 6.0, -1.0),
            (0.5, 0.0),
        ];
        assert_eq!(lower_hull(&pts, HullRule::Exact), vec![0, 1, 3]);
        assert_eq!(lower_hull(&pts, HullRule::Nlopt), vec![0, 1, 2, 3]);
        // ... and NLopt would divide it: K = slope from its predecessor.
        assert_eq!(selected(&pts, -10.0, 0.0, HullRule::Nlopt), vec![1, 2, 3]);
        assert_eq!(selected(&pts, -10.0, 0.0, HullRule::Exact), vec![1, 3]);
    }

    proptest! {
        /// The hull + ε test against the definition of a potentially optimal
        /// rectangle, on class minima with distinct sizes.
        #[test]
        fn selection_matches_definition(
            levels in proptest::collection::btree_set(0u32..12, 1..8),
            values in proptest::collection::vec(
                prop_oneof![-10.0f64..10.0, Just(0.0), Just(1.0)], 8),
            eps in prop_oneof![Just(0.0), Just(1e-4), Just(1e-2)],
        ) {
            let mut pts: Vec<(f64, f64)> = levels
                .iter()
                .rev()
                .zip(&values)
                .map(|(&k, &v)| (0.5 * 3f64.powi(-(k as i32)), v))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let f_min = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let exact = selected(&pts, f_min, eps, HullRule::Exact);
            prop_assert_eq!(&exact, &brute_force(&pts, f_min, eps));
            // NLopt's hull only ever adds candidates.
            let nlopt = selected(&pts, f_min, eps, HullRule::Nlopt);
            prop_assert!(exact.iter().all(|i| nlopt.contains(i)), "{:?} {:?}", exact, nlopt);
        }
    }

    #[test]
    fn one_dimension_samples_follow_jones() {
        // 1-D: centre 0.5, then 1/6 and 5/6, then the thirds of the best.
        let mut xs = Vec::new();
        let r = minimise(
            |x: &[f64]| {
                xs.push(x[0]);
                (x[0] - 0.2).powi(2)
            },
            &[0.0],
            &[1.0],
            5,
            &DirectConfig::default(),
        )
        .unwrap();
        assert_eq!(r.evaluations, 5);
        let expect = [0.5, 0.5 - 1.0 / 3.0, 0.5 + 1.0 / 3.0];
        for (a, b) in xs.iter().zip(expect) {
            assert!((a - b).abs() < 1e-15, "{xs:?}");
        }
        // All three rectangles now have size 1/6: DIRECT-L divides only the
        // best of the class (x = 1/6), sampling 1/6 ± 1/9.
        assert!((xs[3] - (1.0 / 6.0 - 1.0 / 9.0)).abs() < 1e-15, "{xs:?}");
        assert!((xs[4] - (1.0 / 6.0 + 1.0 / 9.0)).abs() < 1e-15, "{xs:?}");
    }
}
