//! Offset calibration (eq. 5.3) and one Monte Carlo visibility evaluation
//! (eq. 5.1) on the BERT model that `bootstrap --seed 0` identified.
//!
//! ```text
//! cargo bench -p amb-homing --bench calib
//! ```

use amb_homing::calib::{CalibConfig, HandMeasurement, calibrate};
use amb_homing::poseset::Visibility;
use amb_hw::Intrinsics;
use amb_kinid::KinematicModel;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bert() -> KinematicModel {
    KinematicModel::from_json(include_str!("../tests/data/bert_model.json")).unwrap()
}

fn bench(c: &mut Criterion) {
    let model = bert();
    let n = model.len();
    let alpha: Vec<f64> = vec![25f64.to_radians(); n];
    // Offsets 10° on every arm joint, five poses 15° apart, exact measurements.
    let truth: Vec<f64> = model
        .joints
        .iter()
        .map(|j| {
            if j.name.starts_with("neck") {
                0.0
            } else {
                10f64.to_radians()
            }
        })
        .collect();
    let measurements: Vec<HandMeasurement> = (0..5)
        .map(|k| {
            let readings: Vec<f64> = model
                .joints
                .iter()
                .enumerate()
                .map(|(i, j)| {
                    let step = if j.name.starts_with("neck") {
                        0.0
                    } else {
                        15f64.to_radians()
                    };
                    j.zero - truth[i] + step * (((k * 7 + i * 3) % 5) as f64 - 2.0) / 2.0
                })
                .collect();
            let q: Vec<f64> = readings.iter().zip(&truth).map(|(e, o)| e + o).collect();
            HandMeasurement {
                camera_from_hand: model.forward(&q).unwrap(),
                readings,
            }
        })
        .collect();
    let known: Vec<Option<f64>> = model
        .joints
        .iter()
        .map(|j| j.name.starts_with("neck").then_some(0.0))
        .collect();
    let config = CalibConfig::default();
    c.bench_function("calibrate: 7 offsets, K = 5, 16 BFGS restarts", |b| {
        b.iter(|| calibrate(black_box(&model), &measurements, &known, &alpha, &config).unwrap())
    });
    let vis = Visibility::new(&model, Intrinsics::kinect_v1(), 30.0, (0.5, 4.0))
        .with_view_limit(Some(45f64.to_radians()));
    let q = model.zero_readings();
    c.bench_function(
        "visibility of one pose and offset (hand point + facing test)",
        |b| b.iter(|| vis.visible(black_box(&q))),
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
