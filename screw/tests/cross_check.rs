//! amb-screw against pytransform3d (an established implementation), through
//! the vectors that `vectors/make_vectors.py` generated and committed as
//! `vectors/pytransform3d_vectors.json`. No Python is needed here.
//!
//! Tolerance 1e-9 (absolute, per component), except for the screw point s₀
//! of nearly pure translations, which neither implementation can know better
//! than about ε|t| / sin(θ/2) (see `common::point_tolerance`).

mod common;

use amb_screw::{RigidTransform, Screw, ScrewMotion, Twist};
use glam::DVec3;
use serde::Deserialize;

use common::{max_abs_diff, point_tolerance, screw_mismatch, transform_diff, twist_diff};

const TOL: f64 = 1e-9;

#[derive(Deserialize)]
struct Vectors {
    library: String,
    log_cases: Vec<LogCase>,
    exp_cases: Vec<ExpCase>,
}

#[derive(Deserialize)]
struct LogCase {
    name: String,
    transform: [f64; 16],
    exp_coords: [f64; 6],
    screw: Option<ScrewParams>,
    adjoint: Vec<f64>,
}

#[derive(Deserialize)]
struct ScrewParams {
    axis: [f64; 3],
    point: [f64; 3],
    angle: f64,
    displacement: f64,
}

#[derive(Deserialize)]
struct ExpCase {
    name: String,
    exp_coords: [f64; 6],
    transform: [f64; 16],
}

fn vectors() -> Vectors {
    let v: Vectors = serde_json::from_str(include_str!("vectors/pytransform3d_vectors.json"))
        .expect("committed vector file parses");
    assert!(
        v.library.starts_with("pytransform3d"),
        "vectors come from {}",
        v.library
    );
    // Regenerating the file must not silently drop cases.
    assert!(
        v.log_cases.len() >= 70 && v.exp_cases.len() >= 40,
        "too few vectors"
    );
    v
}

#[test]
fn log_matches_pytransform3d() {
    let mut failures = Vec::new();
    let mut half_turns = 0;
    let cases = vectors().log_cases;
    for case in &cases {
        let t = RigidTransform::from_row_major(&case.transform)
            .expect("pytransform3d transforms are rigid");
        let ours = t.log();
        let theirs = Twist::from_array(case.exp_coords);
        if twist_diff(&ours, &theirs) <= TOL {
            continue;
        }
        // At θ = π, ω and −ω are both logarithms (each with its own v).
        let at_pi = (theirs.omega.length() - std::f64::consts::PI).abs() < 1e-12;
        let flipped = (ours.omega + theirs.omega).abs().max_element() <= TOL;
        let reproduces = transform_diff(&ours.exp().expect("finite"), &t) <= TOL;
        if at_pi && flipped && reproduces {
            half_turns += 1;
            continue;
        }
        failures.push(format!(
            "{}: ours {ours:?}, pytransform3d {theirs:?}",
            case.name
        ));
    }
    assert!(
        failures.is_empty(),
        "{} of {} differ:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    assert!(
        half_turns <= 3,
        "only the θ = π cases may take the other sign"
    );
}

#[test]
fn decomposition_matches_pytransform3d_screw_parameters() {
    let mut failures = Vec::new();
    let cases = vectors().log_cases;
    let (mut screws, mut translations, mut identities) = (0, 0, 0);
    for case in &cases {
        let t = RigidTransform::from_row_major(&case.transform).expect("rigid");
        let motion = Screw::decompose(&t);
        match (&case.screw, motion) {
            (None, ScrewMotion::Identity) => identities += 1,
            (Some(p), ScrewMotion::Translation(found)) if p.angle == 0.0 => {
                translations += 1;
                let want = DVec3::from_array(p.axis);
                if (found.axis() - want).abs().max_element() > TOL
                    || (found.displacement() - p.displacement).abs() > TOL
                    || found.point() != DVec3::ZERO
                    || found.angle() != 0.0
                {
                    failures.push(format!("{}: {found:?}", case.name));
                }
            }
            (Some(p), ScrewMotion::Screw(found)) if p.angle > 0.0 => {
                screws += 1;
                let want = Screw::new(
                    DVec3::from_array(p.axis),
                    DVec3::from_array(p.point),
                    p.angle,
                    p.displacement,
                )
                .expect("valid screw");
                // pytransform3d's point must be the origin-closest one, like ours.
                assert!(
                    max_abs_diff(&want.point().to_array(), &p.point) < 1e-12,
                    "{}",
                    case.name
                );
                let point_tol = point_tolerance(TOL, p.angle, t.translation().length());
                if let Some(why) = screw_mismatch(&found, &want, TOL, TOL, point_tol) {
                    failures.push(format!("{}: {why}", case.name));
                }
            }
            (p, m) => failures.push(format!(
                "{}: outcome {m:?} but pytransform3d has {:?}",
                case.name,
                p.as_ref().map(|p| p.angle)
            )),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} differ:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    assert_eq!(identities, 1);
    assert_eq!(translations, 2);
    assert_eq!(screws + translations + identities, cases.len());
}

#[test]
fn adjoint_matches_pytransform3d() {
    let cases = vectors().log_cases;
    for case in &cases {
        let t = RigidTransform::from_row_major(&case.transform).expect("rigid");
        let ours: Vec<f64> = t.adjoint().iter().flatten().copied().collect();
        let err = max_abs_diff(&ours, &case.adjoint);
        assert!(err <= TOL, "{}: adjoint differs by {err:e}", case.name);
    }
}

#[test]
fn exp_matches_pytransform3d() {
    let cases = vectors().exp_cases;
    for case in &cases {
        let ours = Twist::from_array(case.exp_coords)
            .exp()
            .expect("finite twist");
        let theirs = RigidTransform::from_row_major(&case.transform).expect("rigid");
        let err = transform_diff(&ours, &theirs);
        assert!(err <= TOL, "{}: exp differs by {err:e}", case.name);
    }
}
