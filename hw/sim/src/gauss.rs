//! A fast `f32` standard normal sampler for per-pixel sensor noise.
//!
//! `rand_distr::StandardNormal` samples in `f64` and costs ~4.5 ns here; the
//! depth model draws ~270k samples a frame, so this is the 256-layer ziggurat
//! of Marsaglia & Tsang ("The Ziggurat Method for Generating Random
//! Variables", J. Stat. Software 5(8), 2000, doi:10.18637/jss.v005.i08) in
//! `f32`, with Doornik's fix (2005) of drawing the layer index from bits not
//! used for the value, so that value and layer are independent. It is exact
//! (not an approximation): the wedge and tail are sampled by rejection.
//!
//! A draw takes 32 random bits: 8 for the layer (256 layers, so that 99.3%
//! of draws take the fast path) and 24 (signed) for the value, which is all
//! the resolution an `f32` sample can hold, so one 64-bit random word gives
//! two samples ([`Ziggurat::fill`]).

use rand::Rng;

const LAYERS: usize = 256;
/// Start of the tail, `r` in the paper (256 layers).
const R: f64 = 3.654_152_885_361_009;
/// Area of each layer, `v` (256 layers).
const V: f64 = 4.928_673_233_99e-3;
/// Scale of the 24-bit signed value: |hz| < 2^23.
const M1: f64 = 8_388_608.0;

/// Ziggurat tables; build once, sample many times.
#[derive(Clone, Debug)]
pub struct Ziggurat {
    k: [u32; LAYERS],
    w: [f32; LAYERS],
    f: [f32; LAYERS],
}

impl Default for Ziggurat {
    fn default() -> Self {
        Self::new()
    }
}

impl Ziggurat {
    /// Builds the tables (Marsaglia & Tsang, `zigset`).
    pub fn new() -> Self {
        let mut k = [0u32; LAYERS];
        let mut w = [0f32; LAYERS];
        let mut f = [0f32; LAYERS];
        let mut dn = R;
        let mut tn = dn;
        let q = V / (-0.5 * dn * dn).exp();
        k[0] = ((dn / q) * M1) as u32;
        k[1] = 0;
        w[0] = (q / M1) as f32;
        w[LAYERS - 1] = (dn / M1) as f32;
        f[0] = 1.0;
        f[LAYERS - 1] = (-0.5 * dn * dn).exp() as f32;
        for i in (1..LAYERS - 1).rev() {
            dn = (-2.0 * (V / dn + (-0.5 * dn * dn).exp()).ln()).sqrt();
            k[i + 1] = ((dn / tn) * M1) as u32;
            tn = dn;
            f[i] = (-0.5 * dn * dn).exp() as f32;
            w[i] = (dn / M1) as f32;
        }
        Self { k, w, f }
    }

    /// One standard normal sample.
    #[inline]
    pub fn sample(&self, rng: &mut impl Rng) -> f32 {
        let bits = rng.next_u32();
        self.sample_bits(bits, rng)
    }

    /// Fills `out` with standard normal samples, two per 64-bit random word.
    pub fn fill(&self, rng: &mut impl Rng, out: &mut [f32]) {
        for pair in out.chunks_mut(2) {
            let bits = rng.next_u64();
            pair[0] = self.sample_bits(bits as u32, rng);
            if let Some(second) = pair.get_mut(1) {
                *second = self.sample_bits((bits >> 32) as u32, rng);
            }
        }
    }

    /// A sample from 32 random bits: the low 8 choose the layer, the high
    /// 24 are the signed value. Rejections draw fresh bits from `rng`.
    #[inline]
    fn sample_bits(&self, mut bits: u32, rng: &mut impl Rng) -> f32 {
        loop {
            let iz = (bits & (LAYERS as u32 - 1)) as usize;
            let hz = (bits as i32) >> 8;
            if hz.unsigned_abs() < self.k[iz] {
                return hz as f32 * self.w[iz]; // ~99.3% of draws end here
            }
            if let Some(x) = self.slow(hz, iz, rng) {
                return x;
            }
            bits = rng.next_u32();
        }
    }

    #[cold]
    fn slow(&self, hz: i32, iz: usize, rng: &mut impl Rng) -> Option<f32> {
        let uniform =
            |rng: &mut dyn FnMut() -> u64| ((rng() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let mut next = || rng.next_u64();
        let x = hz as f64 * self.w[iz] as f64;
        if iz == 0 {
            // The tail beyond R, by Marsaglia's exponential rejection.
            loop {
                let x = -uniform(&mut next).ln() / R;
                let y = -uniform(&mut next).ln();
                if y + y >= x * x {
                    return Some(if hz > 0 { R + x } else { -R - x } as f32);
                }
            }
        }
        // The wedge between layer iz and iz - 1.
        let (f0, f1) = (self.f[iz - 1] as f64, self.f[iz] as f64);
        if f1 + uniform(&mut next) * (f0 - f1) < (-0.5 * x * x).exp() {
            return Some(x as f32);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Standard normal CDF via erf's Abramowitz–Stegun 7.1.26 (|err| < 1.5e-7).
    fn phi(x: f64) -> f64 {
        let z = x.abs() / std::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.327_591_1 * z);
        let poly = t
            * (0.254_829_592
                + t * (-0.284_496_736
                    + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
        let erf = 1.0 - poly * (-z * z).exp();
        0.5 * (1.0 + if x >= 0.0 { erf } else { -erf })
    }

    #[test]
    fn moments_tails_and_cdf_match_the_standard_normal() {
        let z = Ziggurat::new();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let n = 400_000;
        let mut xs = vec![0.0f32; n];
        z.fill(&mut rng, &mut xs[..n / 2]);
        for x in &mut xs[n / 2..] {
            *x = z.sample(&mut rng);
        }
        let mut xs: Vec<f64> = xs.into_iter().map(f64::from).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        assert!(mean.abs() < 0.006, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.05, "kurtosis {kurt}");
        // Tail mass beyond the ziggurat base (3.65σ) must be there: 2.58e-4.
        let tail = xs.iter().filter(|x| x.abs() > R).count() as f64 / n as f64;
        assert!((tail - 2.58e-4).abs() < 0.8e-4, "tail {tail}");
        // Kolmogorov–Smirnov distance against Φ; the 1% critical value for
        // n = 400k is 1.63/sqrt(n) = 0.0026.
        xs.sort_by(f64::total_cmp);
        let ks = xs
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let c = phi(x);
                (c - i as f64 / n as f64)
                    .abs()
                    .max((c - (i + 1) as f64 / n as f64).abs())
            })
            .fold(0.0, f64::max);
        assert!(ks < 0.0026, "KS distance {ks}");
    }
}
