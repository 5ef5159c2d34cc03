//! Exploratory pose sets for the BERT model that `bootstrap --seed 0`
//! identified (tests/data/bert_model.json), as in Table 5.1.

use amb_homing::ExploratorySpace;
use amb_homing::poseset::{PoseSetConfig, Visibility, optimise_pose_set};
use amb_hw::{Intrinsics, JointInfo};
use amb_kinid::KinematicModel;

mod common;
use common::{alpha_deg, bert};

fn space(model: &KinematicModel) -> ExploratorySpace {
    let joints: Vec<JointInfo> = model
        .joints
        .iter()
        .map(|j| JointInfo {
            name: j.name.clone(),
            kind: j.kind,
            limits: j.limits,
        })
        .collect();
    let alpha: Vec<f64> = model
        .joints
        .iter()
        .map(|j| alpha_deg(&j.name).to_radians())
        .collect();
    ExploratorySpace::new(&joints, &alpha).unwrap()
}

#[test]
fn three_poses_see_the_hand_for_almost_every_offset() {
    let model = bert();
    let space = space(&model);
    let bounds: Vec<(f64, f64)> = (0..model.len()).map(|i| space.range(i)).collect();
    // The neck is homed first (5.1.2): its offsets are known.
    let alpha: Vec<f64> = model
        .joints
        .iter()
        .map(|j| {
            if j.name.starts_with("neck") {
                0.0
            } else {
                alpha_deg(&j.name).to_radians()
            }
        })
        .collect();
    let config = PoseSetConfig {
        max_poses: 3,
        ..PoseSetConfig::default()
    };
    let t = std::time::Instant::now();
    let set = optimise_pose_set(&model, Intrinsics::kinect_v1(), &bounds, &alpha, &config).unwrap();
    eprintln!(
        "visible {:?} after {} evaluations, iterations {:?}, {:.2} s",
        set.visible_fraction,
        set.evaluations,
        set.iterations,
        t.elapsed().as_secs_f64()
    );
    // Thesis Table 5.1: 3 poses see 99.47% of the offsets.
    let last = *set.visible_fraction.last().unwrap();
    assert!(
        set.poses.len() <= 3 && last >= 0.99,
        "{:?}",
        set.visible_fraction
    );
    // Poses are built in the exploratory space, in model joint order.
    for p in &set.poses {
        assert!(space.contains(p), "{p:?}");
    }
    // An independent Monte Carlo check of the set on fresh offsets.
    let vis = Visibility::new(&model, Intrinsics::kinect_v1(), 30.0, (0.5, 4.0));
    let mut seen = 0;
    let mut state = 12345u64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let trials = 4000;
    for _ in 0..trials {
        let o: Vec<f64> = alpha.iter().map(|a| (2.0 * uniform() - 1.0) * a).collect();
        if set.poses.iter().any(|p| {
            let q: Vec<f64> = p.iter().zip(&o).map(|(x, o)| x + o).collect();
            vis.visible(&q)
        }) {
            seen += 1;
        }
    }
    let fresh = f64::from(seen) / f64::from(trials);
    assert!(
        (fresh - last).abs() < 0.01,
        "fresh {fresh} vs {:?}",
        set.visible_fraction
    );
}
