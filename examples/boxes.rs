//! Thesis Chapter 6 end to end on the cardboard simulator (noise on): the
//! robot builds articulated models of Box A and Box B (Fig. 6.8) from
//! scratch, and repeats the thesis's experiment of deliberately misplaced
//! hinges near real ones (6.5).
//!
//! For each box, with `amb_boxmodel::explore::BoxExplorer`:
//!
//! 1. the outline from the top camera, the hinge-less model and its
//!    colours (6.4.4, 6.4.1, 6.4.2.2);
//! 2. potential hinges proposed automatically (beyond the thesis, which
//!    gave them by hand);
//! 3. every proposal decided, best first: tested (slide it onto the test
//!    line, play the test motion under the haptic monitor while the front
//!    camera tracks the bend, refine it by eq. 6.15) or, when it would
//!    cross or repeat a confirmed hinge, decided by the model;
//! 4. on a fresh world, 10 (`--misplaced N`) hinges placed 3–10 mm off
//!    real ones at each end, each tested and refined.
//!
//! The effort profile of the test motion is recorded once, over the one
//! hinge of a calibration card (6.4.4.3: "pre-recorded whilst running the
//! hinge exploration on a known hinge"); the robot finds that hinge as the
//! card's best proposal, and ground truth only checks it.
//!
//! Ground truth (the `BoxSpec`'s hinges) is read only to score, and to set
//! up the misplaced hinges (the experimenter's job in the thesis).
//!
//! ```text
//! cargo run --release --example boxes -- --out out/boxes --seed 0
//! cargo run --release --example boxes -- --box my_box.json --out out/mine
//! ```
//!
//! Writes `DIR/metrics.json`, `DIR/report.md`, overlays of the tracked
//! model on camera frames (`DIR/<box>_test_<n>.png`), the proposals on
//! the survey image (`DIR/<box>_proposals.png`) and the effort profiles
//! (`DIR/<box>_effort.png`, like Fig. 6.7).

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use amb_boxmodel::explore::{
    AbsentReason, BoxExplorer, Devices, ExploreConfig, HingeTest, ProposalOutcome, RigCalibration,
    Verdict, same_hinge,
};
use amb_boxmodel::fitness::project;
use amb_boxmodel::hinge::EffortProfile;
use amb_boxmodel::model::BoxModel;
use amb_boxmodel::outline::OutlineConfig;
use amb_boxmodel::propose::ProposeConfig;
use amb_examples::timed::{DeviceClock, Timed};
use amb_examples::{Args, write_metrics};
use amb_hw::Intrinsics;
use amb_sim::cardboard::{
    BoxCamera, BoxSpec, CARD_Z, CardboardConfig, CardboardNoise, CardboardSim, HingeSpec,
    SuctionArm, TestArm,
};
use glam::{DAffine3, DVec2};
use image::{Rgb, RgbImage};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::json;

/// Two hinges are "the same hinge" for scoring when each end of one is
/// within 15 mm of the other and their directions differ by ≤ 10° (the
/// explorer's own tolerance, `ExploreConfig::same_hinge_*`): a proposal
/// that close to a true hinge is a real hinge, misplaced.
const LABEL_M: f64 = 0.015;
const LABEL_DEG: f64 = 10.0;
/// A true hinge is found when a confirmed hinge lies within 5 mm (mean
/// of its ends' distances from the true hinge's line) and 2°.
const FOUND_M: f64 = 0.005;
const FOUND_DEG: f64 = 2.0;

type Explorer = BoxExplorer<Timed<SuctionArm>, Timed<TestArm>, Timed<BoxCamera>, Timed<BoxCamera>>;

fn world(spec: BoxSpec, seed: u64) -> Result<CardboardSim, Box<dyn std::error::Error>> {
    let config = CardboardConfig {
        noise: CardboardNoise {
            seed,
            ..CardboardNoise::default()
        },
        ..CardboardConfig::default()
    };
    Ok(CardboardSim::new(spec, config)?)
}

fn explore_config() -> ExploreConfig {
    ExploreConfig {
        // The simulator's top view: regions under 2 000 px² are not a box,
        // and no morphological cleaning, which would close Box A's 3 mm
        // notch between its flaps.
        outline: OutlineConfig {
            min_area_px: 2_000.0,
            clean_radius_px: 0,
            ..OutlineConfig::default()
        },
        ..ExploreConfig::default()
    }
}

fn explorer(
    sim: &CardboardSim,
    clock: &DeviceClock,
) -> Result<Explorer, Box<dyn std::error::Error>> {
    let devices = Devices {
        gripper: Timed::new(sim.suction_arm(), clock),
        tester: Timed::new(sim.test_arm(), clock),
        top: Timed::new(sim.top_camera(), clock),
        front: Timed::new(sim.front_camera(), clock),
    };
    // What the robot knows of its rig: the cameras' calibration and where
    // its test motion was recorded.
    let ideal = sim.ideal_hinge();
    let calibration = RigCalibration::new(
        sim.top_camera().world_from_camera(),
        sim.front_camera().world_from_camera(),
        CARD_Z,
        DVec2::from_array(ideal.centre),
        ideal.direction().truncate(),
    );
    Ok(BoxExplorer::survey(devices, calibration, explore_config())?)
}

/// The calibration card: 24 x 16 cm with one hinge 6 cm from an end.
fn calibration_card() -> BoxSpec {
    BoxSpec {
        name: "calibration card".into(),
        outline: vec![[-0.12, -0.08], [0.12, -0.08], [0.12, 0.08], [-0.12, 0.08]],
        hinges: vec![HingeSpec {
            a: [0.06, -0.08],
            b: [0.06, 0.08],
        }],
        decoys: Vec::new(),
        texture_seed: 5,
        ..BoxSpec::box_b()
    }
}

/// A true hinge in the model's frame, from the card's pose at the survey.
fn truth_in_model(spec: &BoxSpec, model_from_card: &DAffine3) -> Vec<(DVec2, DVec2)> {
    let to = |p: [f64; 2]| {
        model_from_card
            .transform_point3(DVec2::from_array(p).extend(0.0))
            .truncate()
    };
    spec.hinges.iter().map(|h| (to(h.a), to(h.b))).collect()
}

/// Position error (mean distance of the hinge's ends from the true
/// hinge's line, m) and orientation error (rad).
fn hinge_error(h: (DVec2, DVec2), truth: (DVec2, DVec2)) -> (f64, f64) {
    let dir = (truth.1 - truth.0).normalize();
    let off = |e: DVec2| (e - truth.0).perp_dot(dir).abs();
    let d = (h.1 - h.0).normalize();
    (
        0.5 * (off(h.0) + off(h.1)),
        d.perp_dot(dir).abs().atan2(d.dot(dir).abs()),
    )
}

fn nearest_truth(h: (DVec2, DVec2), truth: &[(DVec2, DVec2)]) -> Option<(usize, f64, f64)> {
    truth
        .iter()
        .enumerate()
        .filter(|(_, t)| same_hinge(h, **t, LABEL_M, LABEL_DEG.to_radians()))
        .map(|(i, t)| {
            let (p, a) = hinge_error(h, *t);
            (i, p, a)
        })
        .min_by(|x, y| x.1.total_cmp(&y.1))
}

fn segment(model: &BoxModel, h: (usize, usize)) -> (DVec2, DVec2) {
    let p = model.edge_points();
    (p[h.0], p[h.1])
}

fn verdict_text(v: &Verdict) -> String {
    match v {
        Verdict::Present { .. } => "present".into(),
        Verdict::Duplicate { hinge } => format!("present (same as confirmed hinge {hinge})"),
        Verdict::Absent(AbsentReason::HapticAbort { phase, excess_n }) => format!(
            "absent: haptic abort at {:.1}° (+{excess_n:.1} N)",
            phase.to_degrees()
        ),
        Verdict::Absent(AbsentReason::Elsewhere { .. }) => {
            "absent: the card bent about another hinge".into()
        }
        Verdict::Absent(AbsentReason::Unexplained { frame }) => {
            format!("absent: the card bent, but not about it (track lost on frame {frame})")
        }
        Verdict::Absent(AbsentReason::BentConfirmed { hinge, .. }) => {
            format!("absent: the card bent about confirmed hinge {hinge}")
        }
        Verdict::Absent(AbsentReason::NotBent { max_angle }) => format!(
            "absent: the finger lifted nothing it would turn ({:.1}°)",
            max_angle.to_degrees()
        ),
        Verdict::Absent(AbsentReason::NoCrease { coverage }) => format!(
            "absent: untestable here, and no crease seen ({:.0}% covered)",
            coverage * 100.0
        ),
        Verdict::Absent(AbsentReason::Crosses { hinge }) => {
            format!("absent: crosses confirmed hinge {hinge}")
        }
        Verdict::Untestable { reason } => format!("untestable: {reason}"),
    }
}

/// (phase rad, |F| N) samples of a motion.
type PhaseForce = Vec<(f64, f64)>;

/// Records the effort profile on the calibration card's hinge.
fn record_profile(
    seed: u64,
    clock: &DeviceClock,
) -> Result<(EffortProfile, PhaseForce), Box<dyn std::error::Error>> {
    let spec = calibration_card();
    let sim = world(spec.clone(), seed.wrapping_add(7_000))?;
    let mut ex = explorer(&sim, clock)?;
    let proposals = ex.propose(&ProposeConfig::default())?;
    let best = proposals
        .proposals
        .first()
        .ok_or("no hinge proposed on the calibration card")?;
    // Ground truth checks the robot's choice (it does not make it).
    let model_from_card = ex.world_from_box().inverse() * sim.ground_truth().world_from_card();
    let truth = truth_in_model(&spec, &model_from_card);
    let chosen = segment(ex.model(), (best.hinge.start, best.hinge.end));
    if nearest_truth(chosen, &truth).is_none() {
        return Err("the calibration card's best proposal is not its hinge".into());
    }
    let (profile, motion) = ex.record_profile((best.hinge.start, best.hinge.end))?;
    let faults = sim.faults();
    if !faults.is_empty() {
        return Err(format!("faults while recording the profile: {faults:?}").into());
    }
    let run = motion
        .samples
        .iter()
        .take_while(|s| s.phase < motion.max_phase - 1e-3)
        .map(|s| (s.phase, s.force_n))
        .collect();
    Ok((profile, run))
}

struct ProposalRow {
    /// The proposal's ends, model frame (m).
    segment: (DVec2, DVec2),
    sources: String,
    score: f64,
    label: Option<usize>,
    verdict: Verdict,
    correct: bool,
    tested: bool,
}

struct MisplacedRow {
    truth: usize,
    start_pos_mm: f64,
    start_ang_deg: f64,
    verdict: Verdict,
    pos_mm: Option<f64>,
    ang_deg: Option<f64>,
}

struct BoxRun {
    name: String,
    proposals: Vec<ProposalRow>,
    true_hinges: usize,
    found: Vec<Option<(f64, f64)>>,
    misplaced: Vec<MisplacedRow>,
    tests: usize,
    sim_s_tests: f64,
    tracked_frames: usize,
    tracking_s: f64,
    refine_s: f64,
    faults: Vec<String>,
}

/// A line of what a test saw, for the log.
fn test_summary(t: &HingeTest) -> String {
    let min_fit = t
        .frames
        .iter()
        .map(|f| f.boxfit)
        .fold(f64::INFINITY, f64::min);
    let max_angle = t
        .frames
        .iter()
        .map(|f| f.state.angles[0].abs())
        .fold(0.0, f64::max);
    let mut s = format!(
        " [{} frames, min boxfit {:.3}, max angle {:.1}°",
        t.frames.len(),
        min_fit,
        max_angle.to_degrees()
    );
    if let Some(r) = &t.refined {
        let _ = write!(
            s,
            ", eq. 6.15 {:?} -> {:?}, mean boxfit {:.3} -> {:.3}, {} candidates",
            t.proposed, r.hinge, r.start_boxfit, r.mean_boxfit, r.candidates
        );
    }
    if let Some(p) = &t.plan {
        let _ = write!(
            s,
            ", hold ({:.3}, {:.3}), lifted {:.4} m²",
            p.hold.x, p.hold.y, p.lifted_area_m2
        );
    }
    if let Some(m) = &t.tracked_model {
        let (a, b) = segment(m, t.proposed);
        let c = m.centre_in_input();
        let _ = write!(
            s,
            ", table ({:.3}, {:.3})-({:.3}, {:.3})",
            a.x + c.x,
            a.y + c.y,
            b.x + c.x,
            b.y + c.y
        );
    }
    s.push(']');
    s
}

fn is_sane_test(t: &HingeTest) -> bool {
    t.motion.is_some()
}

#[allow(clippy::too_many_arguments)]
fn run_box(
    spec: &BoxSpec,
    seed: u64,
    profile: &EffortProfile,
    profile_run: &[(f64, f64)],
    misplaced: usize,
    clock: &DeviceClock,
    out: &Path,
    tag: &str,
) -> Result<BoxRun, Box<dyn std::error::Error>> {
    let mut run = BoxRun {
        name: spec.name.clone(),
        proposals: Vec::new(),
        true_hinges: spec.hinges.len(),
        found: Vec::new(),
        misplaced: Vec::new(),
        tests: 0,
        sim_s_tests: 0.0,
        tracked_frames: 0,
        tracking_s: 0.0,
        refine_s: 0.0,
        faults: Vec::new(),
    };

    // From scratch.
    let sim = world(spec.clone(), seed)?;
    let mut ex = explorer(&sim, clock)?;
    let model_from_card = ex.world_from_box().inverse() * sim.ground_truth().world_from_card();
    let truth = truth_in_model(spec, &model_from_card);
    let proposals = ex.propose(&ProposeConfig::default())?;
    let survey = ex.survey_image().clone();
    let outline_model = ex.model().clone();
    let t0 = sim.time();
    eprintln!(
        "{}: {} proposals ({} true hinges)",
        spec.name,
        proposals.proposals.len(),
        truth.len()
    );
    let mut seen_faults = 0;
    let outcomes = ex.classify(&proposals.proposals, profile, |o| {
        eprintln!(
            "  proposal {:>2}: {}{}",
            o.proposal,
            verdict_text(&o.verdict),
            o.test.as_ref().map(test_summary).unwrap_or_default()
        );
        let faults = sim.faults();
        for f in &faults[seen_faults..] {
            eprintln!("  FAULT at {:.1} s: {:?}", f.time, f.kind);
        }
        seen_faults = faults.len();
    })?;
    let tests: Vec<&HingeTest> = outcomes
        .iter()
        .filter_map(|o| o.test.as_ref())
        .filter(|t| is_sane_test(t))
        .collect();
    run.tests += tests.len();
    run.sim_s_tests += sim.time() - t0;
    for t in &tests {
        run.tracked_frames += t.frames.len();
        run.tracking_s += t.tracking_s;
        run.refine_s += t.refine_s;
    }
    for o in &outcomes {
        let p = &proposals.proposals[o.proposal];
        let seg = segment(&outline_model, (p.hinge.start, p.hinge.end));
        let label = nearest_truth(seg, &truth).map(|(i, _, _)| i);
        run.proposals.push(ProposalRow {
            segment: seg,
            sources: p
                .sources
                .iter()
                .map(|s| format!("{s:?}"))
                .collect::<Vec<_>>()
                .join("+"),
            score: p.score,
            label,
            // Only a definite verdict counts: untestable or inconclusive
            // is not a classification.
            correct: matches!(
                o.verdict,
                Verdict::Present { .. } | Verdict::Duplicate { .. } | Verdict::Absent(_)
            ) && o.verdict.is_present() == label.is_some(),
            verdict: o.verdict.clone(),
            tested: o.test.as_ref().is_some_and(is_sane_test),
        });
    }
    let final_model = ex.model().clone();
    for t in &truth {
        let best = (0..final_model.hinges().len())
            .filter_map(|h| final_model.hinge_axis(h).ok())
            .filter(|axis| same_hinge(*axis, *t, LABEL_M, LABEL_DEG.to_radians()))
            .map(|axis| hinge_error(axis, *t))
            .filter(|(p, a)| *p <= FOUND_M && a.to_degrees() <= FOUND_DEG)
            .min_by(|x, y| x.0.total_cmp(&y.0));
        run.found.push(best);
    }
    run.faults
        .extend(sim.faults().iter().map(|f| format!("{:?}", f.kind)));
    draw_proposals(
        &survey,
        &ex,
        &outline_model,
        &proposals.proposals,
        &outcomes,
        &out.join(format!("{tag}_proposals.png")),
    )?;
    let mut n = 0;
    let all = std::env::var_os("BOXES_DEBUG").is_some();
    for t in &tests {
        if t.peak.is_some() && (n < 4 || all) {
            draw_test(
                t,
                &ex.front_intrinsics(),
                &out.join(format!("{tag}_test_{n}.png")),
            )?;
            n += 1;
        }
    }
    let present = tests
        .iter()
        .find(|t| matches!(t.verdict, Verdict::Present { .. }))
        .copied();
    let absent = tests
        .iter()
        .find(|t| matches!(t.verdict, Verdict::Absent(AbsentReason::HapticAbort { .. })))
        .copied();
    plot_effort(
        &out.join(format!("{tag}_effort.png")),
        &spec.name,
        profile,
        profile_run,
        present,
        absent,
        ex.config().haptic.zeta_h_n,
    )?;

    // The thesis's experiment: misplaced hinges near real ones.
    if misplaced > 0 && !truth.is_empty() {
        let sim = world(spec.clone(), seed.wrapping_add(1_000))?;
        let mut ex = explorer(&sim, clock)?;
        let model_from_card = ex.world_from_box().inverse() * sim.ground_truth().world_from_card();
        let truth = truth_in_model(spec, &model_from_card);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x6d15_91ac);
        let t0 = sim.time();
        for i in 0..misplaced {
            let which = i % truth.len();
            let (a, b) = truth[which];
            let across = (b - a).normalize().perp();
            let mut shift = || {
                let m: f64 = rng.random_range(0.003..0.010);
                if rng.random_bool(0.5) { m } else { -m }
            };
            let model = ex.model();
            // The experimenter draws again until the misplaced hinge is a
            // valid hinge of the model (inside the outline).
            let (mut j, mut k) = (0, 0);
            for _ in 0..50 {
                let (sa, sb) = (shift(), shift());
                j = model.nearest_edge_point(a + sa * across);
                k = model.nearest_edge_point(b + sb * across);
                if model.clone().add_hinge(j.min(k), j.max(k)).is_ok() {
                    break;
                }
            }
            let start = segment(model, (j, k));
            let (p0, a0) = hinge_error(start, (a, b));
            let t = ex.test_hinge((j, k), profile)?;
            let (pos, ang) = match &t.refined {
                Some(r) => {
                    let (p, a) = hinge_error(r.axis_m, (a, b));
                    (Some(p * 1e3), Some(a.to_degrees()))
                }
                None => (None, None),
            };
            eprintln!(
                "  misplaced {i} (hinge {which}, {:.1} mm / {:.1}° off): {}{}{}",
                p0 * 1e3,
                a0.to_degrees(),
                verdict_text(&t.verdict),
                pos.zip(ang)
                    .map(|(p, a)| format!(", refined to {p:.2} mm / {a:.2}°"))
                    .unwrap_or_default(),
                test_summary(&t)
            );
            if std::env::var_os("BOXES_DEBUG").is_some() {
                let truth_pose = sim.ground_truth().world_from_card() * model_from_card.inverse();
                let est = ex.world_from_box();
                let yaw = |m: &DAffine3| m.matrix3.x_axis.y.atan2(m.matrix3.x_axis.x);
                let fmax = t
                    .motion
                    .as_ref()
                    .map(|m| m.samples.iter().map(|s| s.force_n).fold(0.0, f64::max))
                    .unwrap_or(0.0);
                eprintln!(
                    "    max effort {fmax:.2} N; proposed {:?}",
                    segment(ex.model(), (j, k))
                );
                draw_test(
                    &t,
                    &ex.front_intrinsics(),
                    &out.join(format!("{tag}_misplaced_{i}.png")),
                )?;
                for f in t.frames.iter().step_by(4) {
                    eprintln!(
                        "      phase {:.1}° angle {:.1}° boxfit {:.3}",
                        f.phase.to_degrees(),
                        f.state.angles[0].to_degrees(),
                        f.boxfit
                    );
                }
                eprintln!(
                    "    pose error after the test: {:.2} mm, {:.3}°; truth angles {:?}",
                    (est.translation - truth_pose.translation).length() * 1e3,
                    (yaw(&est) - yaw(&truth_pose)).to_degrees(),
                    sim.ground_truth().hinge_angles()
                );
            }
            if is_sane_test(&t) {
                run.tests += 1;
                run.tracked_frames += t.frames.len();
                run.tracking_s += t.tracking_s;
                run.refine_s += t.refine_s;
            }
            run.misplaced.push(MisplacedRow {
                truth: which,
                start_pos_mm: p0 * 1e3,
                start_ang_deg: a0.to_degrees(),
                verdict: t.verdict,
                pos_mm: pos,
                ang_deg: ang,
            });
        }
        run.sim_s_tests += sim.time() - t0;
        run.faults
            .extend(sim.faults().iter().map(|f| format!("{:?}", f.kind)));
    }
    Ok(run)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse(&[
        ("out", "output folder (default out/boxes)"),
        ("seed", "noise seed (default 0)"),
        (
            "box",
            "a box spec JSON file (outline, hinges, colours; see amb_sim::cardboard::BoxSpec) to model instead of Box A and Box B",
        ),
        (
            "misplaced",
            "misplaced hinges tested per box (default 10, the thesis's experiment)",
        ),
    ]);
    let out = args.path("out").unwrap_or_else(|| "out/boxes".into());
    let seed: u64 = args.get("seed", 0);
    let misplaced: usize = args.get("misplaced", 10);
    std::fs::create_dir_all(&out)?;
    let specs = match args.path("box") {
        Some(p) => vec![BoxSpec::from_json_file(&p)?],
        None => vec![BoxSpec::box_a(), BoxSpec::box_b()],
    };

    let clock = DeviceClock::default();
    let started = Instant::now();
    let (profile, profile_run) = record_profile(seed, &clock)?;
    let mut runs = Vec::new();
    for (i, spec) in specs.iter().enumerate() {
        let tag = spec
            .name
            .to_lowercase()
            .replace(|c: char| !c.is_ascii_alphanumeric(), "_");
        runs.push(run_box(
            spec,
            seed.wrapping_add(i as u64 * 10),
            &profile,
            &profile_run,
            misplaced,
            &clock,
            &out,
            &tag,
        )?);
    }
    let wall_s = started.elapsed().as_secs_f64();
    let device_s = clock.seconds();
    let compute_s = wall_s - device_s;

    let proposals: Vec<&ProposalRow> = runs.iter().flat_map(|r| &r.proposals).collect();
    let correct = proposals.iter().filter(|p| p.correct).count();
    let misplaced_rows: Vec<&MisplacedRow> = runs.iter().flat_map(|r| &r.misplaced).collect();
    let refined: Vec<(f64, f64)> = misplaced_rows
        .iter()
        .filter(|m| m.verdict.is_present())
        .filter_map(|m| m.pos_mm.zip(m.ang_deg))
        .collect();
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let pos: Vec<f64> = refined.iter().map(|r| r.0).collect();
    let ang: Vec<f64> = refined.iter().map(|r| r.1).collect();
    let true_hinges: usize = runs.iter().map(|r| r.true_hinges).sum();
    let found: usize = runs
        .iter()
        .map(|r| r.found.iter().filter(|f| f.is_some()).count())
        .sum();
    let tests: usize = runs.iter().map(|r| r.tests).sum();
    let frames: usize = runs.iter().map(|r| r.tracked_frames).sum();
    let tracking_s: f64 = runs.iter().map(|r| r.tracking_s).sum();
    let sim_s: f64 = runs.iter().map(|r| r.sim_s_tests).sum();
    let faults: Vec<String> = runs.iter().flat_map(|r| r.faults.clone()).collect();
    let misplaced_present = misplaced_rows
        .iter()
        .filter(|m| m.verdict.is_present())
        .count();
    let per_box: Vec<serde_json::Value> = runs
        .iter()
        .map(|r| {
            json!({
                "name": r.name,
                "proposed_hinges": r.proposals.len(),
                "tested": r.proposals.iter().filter(|p| p.tested).count(),
                "correct": r.proposals.iter().filter(|p| p.correct).count(),
                "true_hinges": r.true_hinges,
                "true_hinges_found": r.found.iter().filter(|f| f.is_some()).count(),
                "misplaced_tested": r.misplaced.len(),
                "misplaced_found_present": r.misplaced.iter().filter(|m| m.verdict.is_present()).count(),
            })
        })
        .collect();
    let metrics = json!({
        "seed": seed,
        "hinge_classification_accuracy": correct as f64 / proposals.len().max(1) as f64,
        "proposed_hinges": proposals.len(),
        "proposals_correct": correct,
        "proposals_tested": proposals.iter().filter(|p| p.tested).count(),
        "true_hinges": true_hinges,
        "true_hinges_found": found,
        "misplaced_hinges": misplaced_rows.len(),
        "misplaced_classified_present": misplaced_present,
        "refine_pos_err_mm_mean": mean(&pos),
        "refine_ang_err_deg_mean": mean(&ang),
        "refine_pos_err_mm_max": pos.iter().cloned().fold(f64::NAN, f64::max),
        "refine_ang_err_deg_max": ang.iter().cloned().fold(f64::NAN, f64::max),
        "tracking_hz": frames as f64 / tracking_s.max(1e-9),
        "tracked_frames": frames,
        "tracking_s": tracking_s,
        "refine_s": runs.iter().map(|r| r.refine_s).sum::<f64>(),
        "compute_s": compute_s,
        "wall_s": wall_s,
        "hinge_tests": tests,
        "sim_s_per_hinge": sim_s / tests.max(1) as f64,
        "faults": faults.len(),
        "fault_list": faults,
        "boxes": per_box,
    });
    write_report(&out.join("report.md"), &runs, &metrics)?;
    write_metrics(&out, &metrics)?;
    if !faults.is_empty() {
        return Err(format!("the simulator recorded faults: {faults:?}").into());
    }
    Ok(())
}

fn write_report(
    path: &Path,
    runs: &[BoxRun],
    metrics: &serde_json::Value,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut s = String::new();
    writeln!(
        s,
        "# boxes: articulated models of flat-pack boxes (thesis Chapter 6)\n"
    )?;
    writeln!(
        s,
        "Simulator, noise on, seed {}. Ground truth scores only.\n",
        metrics["seed"]
    )?;
    writeln!(s, "| | thesis (6.5) | here |")?;
    writeln!(s, "|---|---|---|")?;
    writeln!(
        s,
        "| potential hinges classified correctly | all (given by hand) | {} of {} (proposed automatically, {} tested) |",
        metrics["proposals_correct"], metrics["proposed_hinges"], metrics["proposals_tested"]
    )?;
    writeln!(
        s,
        "| true hinges found | — | {} of {} |",
        metrics["true_hinges_found"], metrics["true_hinges"]
    )?;
    writeln!(
        s,
        "| misplaced hinges: mean position error | 5 mm | {:.2} mm |",
        metrics["refine_pos_err_mm_mean"]
            .as_f64()
            .unwrap_or(f64::NAN)
    )?;
    writeln!(
        s,
        "| misplaced hinges: mean orientation error | 4° | {:.2}° |",
        metrics["refine_ang_err_deg_mean"]
            .as_f64()
            .unwrap_or(f64::NAN)
    )?;
    writeln!(
        s,
        "| time per hinge test (robot) | about 3 min | {:.0} s simulated |",
        metrics["sim_s_per_hinge"].as_f64().unwrap_or(f64::NAN)
    )?;
    writeln!(
        s,
        "| tracking rate | — | {:.0} frames/s |",
        metrics["tracking_hz"].as_f64().unwrap_or(f64::NAN)
    )?;
    writeln!(
        s,
        "| compute, whole run | — | {:.1} s |\n",
        metrics["compute_s"].as_f64().unwrap_or(f64::NAN)
    )?;
    for r in runs {
        writeln!(s, "## {}\n", r.name)?;
        writeln!(
            s,
            "| # | ends (model frame, mm) | cues | score | truth | verdict | tested | correct |"
        )?;
        writeln!(s, "|---|---|---|---|---|---|---|---|")?;
        for (i, p) in r.proposals.iter().enumerate() {
            writeln!(
                s,
                "| {i} | ({:.0}, {:.0})–({:.0}, {:.0}) | {} | {:.2} | {} | {} | {} | {} |",
                p.segment.0.x * 1e3,
                p.segment.0.y * 1e3,
                p.segment.1.x * 1e3,
                p.segment.1.y * 1e3,
                p.sources,
                p.score,
                p.label
                    .map(|h| format!("hinge {h}"))
                    .unwrap_or_else(|| "none".into()),
                verdict_text(&p.verdict),
                if p.tested { "yes" } else { "no" },
                if p.correct { "yes" } else { "**no**" }
            )?;
        }
        writeln!(s)?;
        for (i, f) in r.found.iter().enumerate() {
            match f {
                Some((p, a)) => writeln!(
                    s,
                    "- true hinge {i}: found, {:.2} mm / {:.2}° off",
                    p * 1e3,
                    a.to_degrees()
                )?,
                None => writeln!(s, "- true hinge {i}: **not found**")?,
            }
        }
        if !r.misplaced.is_empty() {
            writeln!(s, "\nMisplaced hinges (the thesis's experiment):\n")?;
            writeln!(s, "| # | true hinge | start off | verdict | refined off |")?;
            writeln!(s, "|---|---|---|---|---|")?;
            for (i, m) in r.misplaced.iter().enumerate() {
                writeln!(
                    s,
                    "| {i} | {} | {:.1} mm / {:.1}° | {} | {} |",
                    m.truth,
                    m.start_pos_mm,
                    m.start_ang_deg,
                    verdict_text(&m.verdict),
                    m.pos_mm
                        .zip(m.ang_deg)
                        .map(|(p, a)| format!("{p:.2} mm / {a:.2}°"))
                        .unwrap_or_else(|| "—".into())
                )?;
            }
        }
        writeln!(s)?;
    }
    std::fs::write(path, s)?;
    Ok(())
}

/// Draws a line segment onto an image (clipped).
fn draw_line(img: &mut RgbImage, a: DVec2, b: DVec2, colour: Rgb<u8>, width: i32) {
    let steps = (a.distance(b).ceil() as usize).max(1);
    for s in 0..=steps {
        let p = a.lerp(b, s as f64 / steps as f64);
        for dy in -(width / 2)..=(width / 2) {
            for dx in -(width / 2)..=(width / 2) {
                let (x, y) = (p.x as i64 + dx as i64, p.y as i64 + dy as i64);
                if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
                    img.put_pixel(x as u32, y as u32, colour);
                }
            }
        }
    }
}

/// The survey image with each proposal drawn: green present, red absent,
/// grey inconclusive.
fn draw_proposals(
    survey: &RgbImage,
    ex: &Explorer,
    model: &BoxModel,
    proposals: &[amb_boxmodel::propose::HingeProposal],
    outcomes: &[ProposalOutcome],
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut img = survey.clone();
    let top_from_box = ex.calibration().world_from_top.inverse() * ex.world_from_box_at_survey();
    let k = ex.top_intrinsics();
    for o in outcomes {
        let p = &proposals[o.proposal];
        let (a, b) = segment(model, (p.hinge.start, p.hinge.end));
        let (Some(pa), Some(pb)) = (
            project(&k, top_from_box.transform_point3(a.extend(0.0))),
            project(&k, top_from_box.transform_point3(b.extend(0.0))),
        ) else {
            continue;
        };
        let colour = match &o.verdict {
            v if v.is_present() => Rgb([40, 220, 40]),
            Verdict::Absent(_) => Rgb([230, 30, 30]),
            _ => Rgb([150, 150, 150]),
        };
        draw_line(
            &mut img,
            pa,
            pb,
            colour,
            if o.verdict.is_present() { 3 } else { 1 },
        );
    }
    img.save(path)?;
    Ok(())
}

/// The most bent frame of a test with the tracked model's edge points.
fn draw_test(t: &HingeTest, k: &Intrinsics, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let (Some((image, state)), Some(model)) = (&t.peak, &t.tracked_model) else {
        return Ok(());
    };
    let mut img = image.clone();
    let motions = model.face_motions(&state.angles)?;
    let colours = [Rgb([40, 220, 40]), Rgb([255, 200, 0])];
    let mut last: Option<(DVec2, usize)> = None;
    for (i, p) in model.edge_points().iter().enumerate() {
        let Some(face) = model.face_of(i) else {
            continue;
        };
        let at = state
            .camera_from_box
            .transform_point3(motions[face].transform_point3(p.extend(0.0)));
        if let Some(px) = project(k, at) {
            if let Some((q, f)) = last
                && f == face
                && q.distance(px) < 30.0
            {
                draw_line(&mut img, q, px, colours[face.min(1)], 2);
            }
            last = Some((px, face));
        }
    }
    img.save(path)?;
    Ok(())
}

/// Fig. 6.7: the recorded profile, a run over a hinge and an aborted run
/// over card without one (50-sample moving averages), against the phase.
fn plot_effort(
    path: &Path,
    name: &str,
    profile: &EffortProfile,
    profile_run: &[(f64, f64)],
    present: Option<&HingeTest>,
    absent: Option<&HingeTest>,
    zeta_h: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let font = std::fs::read("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf").map_err(|e| {
        format!("the plots need /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf (apt fonts-dejavu-core): {e}")
    })?;
    let _ = plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        Box::leak(font.into_boxed_slice()),
    );
    let smooth = |run: &[(f64, f64)]| -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(run.len());
        let mut sum = 0.0;
        for (i, &(phase, f)) in run.iter().enumerate() {
            sum += f;
            if i >= 50 {
                sum -= run[i - 50].1;
            }
            out.push((phase.to_degrees(), sum / (i + 1).min(50) as f64));
        }
        out
    };
    let outgoing = |t: &HingeTest| -> Vec<(f64, f64)> {
        let Some(m) = &t.motion else {
            return Vec::new();
        };
        let mut peak = f64::NEG_INFINITY;
        m.samples
            .iter()
            .take_while(|s| {
                let going = s.phase >= peak - 1e-3;
                peak = peak.max(s.phase);
                going
            })
            .map(|s| (s.phase, s.force_n))
            .collect()
    };
    let (w, h) = (900u32, 600u32);
    let mut buffer = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut series: Vec<(String, RGBColor, PhaseForce)> = vec![
            (
                "recorded profile (calibration card)".into(),
                BLACK,
                smooth(profile_run),
            ),
            (
                format!("abort threshold (profile + {zeta_h} N)"),
                RGBColor(150, 150, 150),
                profile
                    .points()
                    .iter()
                    .map(|&(p, f)| (p.to_degrees(), f + zeta_h))
                    .collect(),
            ),
        ];
        if let Some(t) = present {
            series.push(("hinge present".into(), BLUE, smooth(&outgoing(t))));
        }
        if let Some(t) = absent {
            series.push(("hinge absent (aborted)".into(), RED, smooth(&outgoing(t))));
        }
        let x_max = series
            .iter()
            .flat_map(|s| s.2.iter().map(|p| p.0))
            .fold(1.0, f64::max);
        let y_max = series
            .iter()
            .flat_map(|s| s.2.iter().map(|p| p.1))
            .fold(1.0, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{name}: effort of the hinge-test motion"),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..x_max, 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc("test-motion phase (°)")
            .y_desc("|F|, 50-sample moving average (N)")
            .draw()?;
        for (label, colour, points) in series {
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
    }
    image::RgbImage::from_raw(w, h, buffer)
        .ok_or("plot buffer size")?
        .save(path)?;
    Ok(())
}
