//! DIRECT-L on Hartmann 6 with a fixed budget of 1000 evaluations: ours,
//! and with `--features nlopt` NLopt's `NLOPT_GN_DIRECT_L` on the same.
//!
//! ```text
//! cargo bench -p amb-boxmodel --bench direct
//! cargo bench -p amb-boxmodel --bench direct --features nlopt
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use amb_boxmodel::direct::{DirectConfig, minimise};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const BUDGET: usize = 1000;

fn bench(c: &mut Criterion) {
    let lower = [0.0; 6];
    let upper = [1.0; 6];
    c.bench_function("direct_l_hartmann6_1000_evals", |b| {
        b.iter(|| {
            minimise(
                common::hartmann6,
                black_box(&lower),
                black_box(&upper),
                BUDGET,
                &DirectConfig::nlopt(),
            )
            .unwrap()
        })
    });
    #[cfg(feature = "nlopt")]
    c.bench_function("nlopt_gn_direct_l_hartmann6_1000_evals", |b| {
        use nlopt::{Algorithm, Nlopt, Target};
        b.iter(|| {
            let f = |x: &[f64], _g: Option<&mut [f64]>, _: &mut ()| common::hartmann6(x);
            let mut opt = Nlopt::new(Algorithm::DirectL, 6, f, Target::Minimize, ());
            opt.set_lower_bounds(black_box(&lower)).unwrap();
            opt.set_upper_bounds(black_box(&upper)).unwrap();
            opt.set_maxeval(BUDGET as u32).unwrap();
            let mut x = vec![0.5; 6];
            let r = opt.optimize(&mut x);
            black_box((x, r.is_ok()))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
