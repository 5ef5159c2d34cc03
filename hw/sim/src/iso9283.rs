//! Pose repeatability after ISO 9283 as the thesis measures it (3.3,
//! eq. 3.1–3.5): the robot returns N times to one pose from another, and
//! `r = l̄ + 3σ` of the distances of the reached positions from their mean.

use amb_hw::{Actuators, JointTarget};
use glam::DVec3;

use crate::{Sim, SimError};

/// Result of a repeatability measurement (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Repeatability {
    /// `r = l̄ + 3σ` (eq. 3.1), metres.
    pub r: f64,
    /// Mean distance from the barycentre, `l̄` (eq. 3.2), metres.
    pub mean_distance: f64,
    /// Sample standard deviation of the distances, `σ` (eq. 3.5), metres.
    pub sigma: f64,
    /// Barycentre of the reached positions (eq. 3.4), metres.
    pub barycentre: DVec3,
    /// Number of measurements N.
    pub n: usize,
}

/// Repeatability of the positions `points` reached on N returns to one pose
/// (eq. 3.1–3.5). Needs N ≥ 2 finite points.
///
/// ```
/// use glam::DVec3;
/// let pts = [DVec3::new(0.001, 0.0, 0.0), DVec3::new(-0.001, 0.0, 0.0)];
/// let r = amb_sim::repeatability(&pts).unwrap();
/// assert!((r.mean_distance - 0.001).abs() < 1e-12 && r.sigma == 0.0);
/// ```
pub fn repeatability(points: &[DVec3]) -> Result<Repeatability, SimError> {
    if points.len() < 2 {
        return Err(SimError::InvalidArgument(format!(
            "repeatability needs at least 2 positions, got {}",
            points.len()
        )));
    }
    if points.iter().any(|p| !p.is_finite()) {
        return Err(SimError::InvalidArgument(
            "repeatability: non-finite position".into(),
        ));
    }
    let n = points.len() as f64;
    let barycentre = points.iter().copied().sum::<DVec3>() / n; // eq. 3.4
    let l: Vec<f64> = points.iter().map(|p| p.distance(barycentre)).collect(); // eq. 3.3
    let mean_distance = l.iter().sum::<f64>() / n; // eq. 3.2
    let sigma = (l.iter().map(|x| (x - mean_distance).powi(2)).sum::<f64>() / (n - 1.0)).sqrt(); // eq. 3.5
    Ok(Repeatability {
        r: mean_distance + 3.0 * sigma, // eq. 3.1
        mean_distance,
        sigma,
        barycentre,
        n: points.len(),
    })
}

/// Runs the thesis's repeatability test on a simulated robot: `n` times,
/// move slowly to `away`, then back to `pose` (encoder positions, command
/// order), let it settle, and record where the hand link's origin truly is
/// (ground truth; this is an evaluation of the simulator's joint play).
pub fn measure_repeatability(
    sim: &mut Sim,
    pose: &[f64],
    away: &[f64],
    n: usize,
    speed: f64,
) -> Result<Repeatability, SimError> {
    let joints = sim.joints().to_vec();
    if pose.len() != joints.len() || away.len() != joints.len() {
        return Err(SimError::InvalidArgument(format!(
            "poses need {} joint positions, got {} and {}",
            joints.len(),
            pose.len(),
            away.len()
        )));
    }
    let hand = sim.rig().hand_link;
    let targets = |q: &[f64]| -> Vec<JointTarget> {
        joints
            .iter()
            .zip(q)
            .map(|(j, &p)| JointTarget::new(j.name.clone(), p, speed))
            .collect()
    };
    let mut points = Vec::with_capacity(n);
    let settle = |sim: &mut Sim| -> Result<(), SimError> {
        // Generous bound: a full-range move at the slowest speed.
        for _ in 0..100_000 {
            if sim.is_settled()? {
                return Ok(());
            }
            sim.step();
        }
        Err(SimError::InvalidArgument("robot did not settle".into()))
    };
    for _ in 0..n {
        sim.command(&targets(away))?;
        settle(sim)?;
        sim.command(&targets(pose))?;
        settle(sim)?;
        let p = sim
            .ground_truth()
            .world_from_link(&hand)
            .ok_or_else(|| SimError::InvalidArgument(format!("no hand link {hand:?}")))?;
        points.push(p.translation);
    }
    if !sim.faults().is_empty() {
        return Err(SimError::InvalidArgument(format!(
            "the repeatability motion caused faults: {:?}",
            sim.faults()
        )));
    }
    repeatability(&points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_hand_computed_example() {
        // Four points on a square of half-side 1 mm around (1, 2, 3) m and a
        // fifth at the centre: l = [√2, √2, √2, √2, 0] mm.
        let c = DVec3::new(1.0, 2.0, 3.0);
        let d = 0.001;
        let pts = [
            c + DVec3::new(d, d, 0.0),
            c + DVec3::new(-d, d, 0.0),
            c + DVec3::new(-d, -d, 0.0),
            c + DVec3::new(d, -d, 0.0),
            c,
        ];
        let r = repeatability(&pts).unwrap();
        let s2 = 2f64.sqrt() * d;
        let mean = 4.0 * s2 / 5.0;
        let var = (4.0 * (s2 - mean).powi(2) + mean * mean) / 4.0;
        assert!((r.mean_distance - mean).abs() < 1e-12);
        assert!((r.sigma - var.sqrt()).abs() < 1e-12);
        assert!((r.r - (mean + 3.0 * var.sqrt())).abs() < 1e-12);
        assert!(r.barycentre.distance(c) < 1e-12);
    }

    #[test]
    fn too_few_points_is_an_error() {
        assert!(repeatability(&[DVec3::ZERO]).is_err());
        assert!(repeatability(&[DVec3::ZERO, DVec3::NAN]).is_err());
    }
}
