//! Shared by the integration tests: the BERT model that `bootstrap --seed 0`
//! identified, and BERT's power-on uncertainty per joint.

#![allow(dead_code)] // each test binary uses its own subset

use amb_kinid::KinematicModel;

/// The model in `tests/data/bert_model.json`.
pub fn bert() -> KinematicModel {
    KinematicModel::from_json(include_str!("../data/bert_model.json")).unwrap()
}

/// Power-on uncertainty α as on BERT (degrees): 20° for the neck, 25° for
/// the shoulder and elbow, 30° for the wrist.
pub fn alpha_deg(name: &str) -> f64 {
    if name.starts_with("neck") {
        20.0
    } else if name.contains("wrist") {
        30.0
    } else {
        25.0
    }
}
