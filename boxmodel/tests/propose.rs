//! Automatic hinge proposals (beyond thesis 6.4.4.1) on the cardboard
//! simulator's top camera, noise on: every true hinge of Box A and Box B,
//! and of randomly generated flap boxes, is matched by a proposal; decoys
//! (printed rules, cuts) are proposed too, and counted. Ground truth (the
//! `BoxSpec` hinges) is used only to score.

use amb_boxmodel::BoxModelError;
use amb_boxmodel::model::{BoxModel, BoxModelConfig};
use amb_boxmodel::propose::{ProposalSource, Proposals, ProposeConfig, propose};
use amb_hw::DepthCamera;
use amb_sim::cardboard::{BoxSpec, HingeSpec};
use glam::{DAffine3, DVec2};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

mod sim;

/// A proposal matches a true hinge if both its snapped edge points are
/// within 1 cm of the hinge's ends and its direction within 2°.
const END_TOLERANCE: f64 = 0.01;
const ANGLE_TOLERANCE_DEG: f64 = 2.0;

struct Outcome {
    proposals: Proposals,
    /// For each true hinge, the index of the matching proposal and its
    /// errors (m, degrees).
    matches: Vec<Option<(usize, f64, f64)>>,
    false_proposals: usize,
}

fn matching(a: DVec2, b: DVec2, p: DVec2, q: DVec2) -> Option<(f64, f64)> {
    let end = (a.distance(p).max(b.distance(q))).min(a.distance(q).max(b.distance(p)));
    let (u, v) = ((b - a).normalize(), (q - p).normalize());
    let angle = u.perp_dot(v).abs().atan2(u.dot(v).abs()).to_degrees();
    (end <= END_TOLERANCE && angle <= ANGLE_TOLERANCE_DEG).then_some((end, angle))
}

/// Builds the model from the top image's outline, proposes hinges, and
/// scores them against the spec's hinges mapped into the model's frame.
fn run(spec: BoxSpec, seed: u64, pose: Option<[f64; 3]>) -> Outcome {
    let world = sim::world(spec.clone(), seed);
    if let Some([x, y, yaw]) = pose {
        world.place_box(x, y, yaw).unwrap();
    }
    let k = world.top_camera().intrinsics();
    let image = sim::top_image(&world);
    let outline = sim::outline(&world, &image);
    // Edge points 2 mm apart (the thesis took one per contour pixel, here
    // 1.5 mm): a hinge end in the middle of a side snaps to within 1 mm.
    let model_config = BoxModelConfig {
        edge_spacing: 0.002,
        ..BoxModelConfig::default()
    };
    let model = BoxModel::from_polygon(&outline.polygon_m, &model_config).unwrap();
    let centre = model.centre_in_input();
    let camera_from_box =
        sim::camera_from_table(&world) * DAffine3::from_translation(centre.extend(0.0));
    let proposals = propose(
        &model,
        &image,
        &k,
        &camera_from_box,
        &ProposeConfig::default(),
    )
    .unwrap();
    // Scoring only: the spec's hinges in the model's canonical frame (the
    // table frame's x, y are the world's; canonical = table − centre).
    let world_from_card = world.ground_truth().world_from_card();
    let to_model = |p: [f64; 2]| {
        world_from_card
            .transform_point3(DVec2::from_array(p).extend(0.0))
            .truncate()
            - centre
    };
    let points = model.edge_points();
    let truth: Vec<(DVec2, DVec2)> = spec
        .hinges
        .iter()
        .map(|h| (to_model(h.a), to_model(h.b)))
        .collect();
    let matches: Vec<Option<(usize, f64, f64)>> = truth
        .iter()
        .map(|&(a, b)| {
            proposals
                .proposals
                .iter()
                .enumerate()
                .filter_map(|(i, p)| {
                    matching(a, b, points[p.hinge.start], points[p.hinge.end])
                        .map(|(e, g)| (i, e, g))
                })
                .min_by(|x, y| x.1.total_cmp(&y.1))
        })
        .collect();
    let false_proposals = proposals
        .proposals
        .iter()
        .filter(|p| {
            !truth
                .iter()
                .any(|&(a, b)| matching(a, b, points[p.hinge.start], points[p.hinge.end]).is_some())
        })
        .count();
    println!(
        "{}: {} edgels, {} Hough lines, {} concave points, {} proposals ({} false)",
        spec.name,
        proposals.edgels,
        proposals.lines,
        proposals.concave_points.len(),
        proposals.proposals.len(),
        false_proposals
    );
    for (h, m) in matches.iter().enumerate() {
        match m {
            Some((i, e, g)) => {
                let p = &proposals.proposals[*i];
                println!(
                    "  hinge {h}: proposal {i} ({:?}, crease {:.2}), ends within {:.1} mm, {:.2}°",
                    p.sources,
                    p.crease_coverage,
                    e * 1e3,
                    g
                );
            }
            None => {
                let (a, b) = truth[h];
                let best = proposals
                    .proposals
                    .iter()
                    .map(|p| {
                        let (p0, q0) = (points[p.hinge.start], points[p.hinge.end]);
                        let end = (a.distance(p0).max(b.distance(q0)))
                            .min(a.distance(q0).max(b.distance(p0)));
                        (end, p0 + centre, q0 + centre)
                    })
                    .min_by(|x, y| x.0.total_cmp(&y.0));
                println!(
                    "  hinge {h}: NOT FOUND (nearest snapped proposal {best:?}, truth {:?})",
                    (a + centre, b + centre)
                );
            }
        }
    }
    for (i, p) in proposals.proposals.iter().enumerate() {
        let (a, b) = (p.start_m + centre, p.end_m + centre);
        let c = world_from_card.inverse();
        let (a, b) = (
            c.transform_point3(a.extend(0.0)),
            c.transform_point3(b.extend(0.0)),
        );
        println!(
            "    #{i} card ({:.3}, {:.3})-({:.3}, {:.3}) {:?} crease {:.2} score {:.2}",
            a.x, a.y, b.x, b.y, p.sources, p.crease_coverage, p.score
        );
    }
    Outcome {
        proposals,
        matches,
        false_proposals,
    }
}

fn assert_all_found(name: &str, outcome: &Outcome) {
    let missing: Vec<usize> = (0..outcome.matches.len())
        .filter(|&h| outcome.matches[h].is_none())
        .collect();
    assert!(
        missing.is_empty(),
        "{name}: hinges {missing:?} not proposed"
    );
}

#[test]
fn every_hinge_of_box_a_is_proposed_and_its_decoys_are_counted() {
    let outcome = run(BoxSpec::box_a(), 3, None);
    assert_all_found("Box A", &outcome);
    // Three decoys (two printed rules, a cut) are crease-like lines.
    assert!(
        outcome.false_proposals >= 2,
        "the decoys should be proposed too"
    );
    // The crease cue alone finds the glue flap's hinge, which ends at two
    // convex corners where no concave cue can.
    let glue = outcome.matches[0].unwrap().0;
    assert!(
        outcome.proposals.proposals[glue]
            .sources
            .contains(&ProposalSource::Crease)
    );
}

#[test]
fn every_hinge_of_box_b_is_proposed_at_a_turned_pose() {
    let outcome = run(BoxSpec::box_b(), 4, Some([0.72, 0.17, 0.5]));
    assert_all_found("Box B", &outcome);
}

/// A random flat-pack blank: a rectangular panel with flaps (random depth,
/// width and offset) on some of its sides, each on a hinge along the side;
/// some flaps are flush with a corner (their hinge ends mid-side, where
/// only the crease shows it).
fn random_box(rng: &mut Xoshiro256PlusPlus, index: usize) -> BoxSpec {
    let (hw, hh) = (rng.random_range(0.06..0.11), rng.random_range(0.05..0.08));
    let corners = [
        DVec2::new(-hw, -hh),
        DVec2::new(hw, -hh),
        DVec2::new(hw, hh),
        DVec2::new(-hw, hh),
    ];
    let mut outline: Vec<[f64; 2]> = Vec::new();
    let mut hinges = Vec::new();
    let mut flaps = 0;
    for s in 0..4 {
        let (a, b) = (corners[s], corners[(s + 1) % 4]);
        outline.push(a.to_array());
        let want = rng.random_range(0.0..1.0) < 0.8 || (s == 3 && flaps == 0);
        if !want {
            continue;
        }
        flaps += 1;
        let len = a.distance(b);
        let along = (b - a) / len;
        let out = DVec2::new(along.y, -along.x); // counter-clockwise outline
        let width = rng.random_range(0.4..0.85) * len;
        let flush = rng.random_range(0.0..1.0) < 0.3;
        let offset = if flush {
            0.0
        } else {
            rng.random_range(0.1..0.9) * (len - width)
        };
        let depth = rng.random_range(0.03..0.07);
        let (p, q) = (a + along * offset.max(0.0), a + along * (offset + width));
        let inset = rng.random_range(0.0..0.01);
        if offset > 0.0 {
            outline.push(p.to_array());
        }
        outline.push((p + out * depth + along * if flush { 0.0 } else { inset }).to_array());
        outline.push((q + out * depth - along * inset).to_array());
        outline.push(q.to_array());
        hinges.push(HingeSpec {
            a: p.to_array(),
            b: q.to_array(),
        });
    }
    let hue = rng.random_range(0..3);
    let mut front = [0.15, 0.15, 0.15];
    front[hue] = rng.random_range(0.45..0.7);
    BoxSpec {
        name: format!("random box {index}"),
        outline,
        hinges,
        decoys: Vec::new(),
        front_colour: front,
        texture_seed: index as u32,
        ..BoxSpec::box_b()
    }
}

#[test]
fn every_hinge_of_random_flap_boxes_is_proposed() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2024);
    let mut total = (0, 0, 0);
    for index in 0..4 {
        let spec = random_box(&mut rng, index);
        spec.validate().unwrap();
        let yaw = rng.random_range(-3.0..3.0);
        let outcome = run(spec.clone(), 100 + index as u64, Some([0.75, 0.17, yaw]));
        assert_all_found(&spec.name, &outcome);
        total.0 += spec.hinges.len();
        total.1 += outcome.proposals.proposals.len();
        total.2 += outcome.false_proposals;
    }
    println!(
        "random boxes: {} true hinges, {} proposals, {} false",
        total.0, total.1, total.2
    );
}

#[test]
fn bad_input_gives_typed_errors() {
    let world = sim::world(BoxSpec::box_b(), 9);
    let k = world.top_camera().intrinsics();
    let image = sim::top_image(&world);
    let outline = sim::outline(&world, &image);
    let model = BoxModel::from_polygon(&outline.polygon_m, &BoxModelConfig::default()).unwrap();
    let pose = sim::camera_from_table(&world)
        * DAffine3::from_translation(model.centre_in_input().extend(0.0));
    let bad = ProposeConfig {
        min_coverage: 1.5,
        ..Default::default()
    };
    assert!(matches!(
        propose(&model, &image, &k, &pose, &bad),
        Err(BoxModelError::InvalidProposeConfig {
            field: "min_coverage",
            ..
        })
    ));
    let small = image::RgbImage::new(10, 10);
    assert!(matches!(
        propose(&model, &small, &k, &pose, &ProposeConfig::default()),
        Err(BoxModelError::FrameSize { .. })
    ));
    // A pose that puts the box beside the image.
    let beside = DAffine3::from_translation(glam::DVec3::new(1.0, 0.0, 0.0)) * pose;
    assert!(matches!(
        propose(&model, &image, &k, &beside, &ProposeConfig::default()),
        Err(BoxModelError::OutlineOutsideImage { .. })
    ));
    let mut nan = pose;
    nan.translation.y = f64::NAN;
    assert!(matches!(
        propose(&model, &image, &k, &nan, &ProposeConfig::default()),
        Err(BoxModelError::NonFinitePose)
    ));
}
