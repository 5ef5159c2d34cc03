//! Thesis Chapter 7 end to end on the simulated robot (noise and glare
//! on): objects are handed to the robot, which reads the text on them by
//! moving them in front of its zoom camera with each search strategy (PP,
//! PA, TCZ), and identifies each object from the words it read.
//!
//! 1. The robot's self-model: Chapter 4's kinematic model and hand model
//!    (`amb_kinid::bootstrap`, or `--model DIR` from an earlier run), and
//!    the zoom camera's mount beside the depth camera (the rig's design,
//!    as a camera-to-camera calibration would give it).
//! 2. For each object (`--objects DIR`, JSON per object; default the
//!    objects in `hw/sim/assets/text_objects`) and each of `--trials`
//!    presentations: a person holds the object in front of the robot, the
//!    robot sees it with the depth filter of 7.3.1 (points nearer than
//!    λ_depth, not arm or hand), reaches out (a recorded motion), and the
//!    person puts it in its hand at a random grasp (which face is towards
//!    the robot, turned by a random quarter and ±15°, offset by up to
//!    1 cm; each presentation's grasp comes from its own seeded stream, so
//!    a run of some of the objects repeats their grasps). Each strategy
//!    then explores it from the same grasp.
//! 3. Scoring: the readable words of a strategy's exploration (unique)
//!    against the object's ground-truth text: correct if the word is on
//!    the object; precision = correct / all; recall = correct / the
//!    object's distinct words that could be read at all (≥ 3 letters and
//!    in the dictionary). A multinomial Naive Bayes classifier trained on
//!    every object's ground-truth text identifies each presentation from
//!    the words TCZ read (Table 7.2).
//!
//! Ground truth (object texts, object poses) is read only to set up the
//! presentation (the person's job) and to score and train the classifier.
//!
//! Needs the `tesseract` feature (Debian: `libtesseract-dev
//! libleptonica-dev tesseract-ocr-eng clang hunspell-en-us`):
//!
//! ```text
//! cargo run --release --features tesseract --example text -- --out out/text --seed 0
//! cargo run --release --features tesseract --example text -- --objects my_objects/ --trials 3 --out out/mine
//! ```
//!
//! `--present "energy drink,gravy"` presents only those objects (the
//! classifier is still trained on every object of the set), so a long run
//! can be split between processes. `--first-trial 8 --trials 1` makes
//! only presentation 8 of each object, at the same grasp as in a full run
//! (the sensor noise differs).
//!
//! `--tcz-wide-survey`, `--tcz-no-faces`, `--tcz-no-occlusion`,
//! `--tcz-no-unseen` and `--tcz-not-round` switch off TCZ's refinements of the thesis one by one
//! (see [`TextCentringZooming`]'s fields), to measure what each is worth;
//! `--tcz-skip-seen` switches on one that is off by default;
//! `--no-object-mask` reads text anywhere in the photographs and
//! `--keep-cut-words` keeps the words at cut-off line ends (every
//! strategy).
//!
//! Writes `DIR/metrics.json`, `DIR/report.md` (Tables 7.1 and 7.2 beside
//! the thesis's) and, per object and strategy, `DIR/<object>_<strategy>.png`:
//! its last photograph with readable words, the lines drawn (green read
//! as is, blue read turned, red nothing readable; yellow the paragraphs
//! found in a survey photograph, not read). `AMB_TEXT_SHOTS=DIR2`
//! saves every photograph of every exploration into DIR2 the same way,
//! each beside a `.txt` of its lines (corners, height, the engine's words
//! with their confidences, the words kept), and
//! `AMB_TEXT_RAW=1` the samples without drawing too.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use amb_examples::{Args, rig_from_args, write_metrics};
use amb_hw::Actuators;
use amb_sim::{ObjectSpec, Sim};
use amb_textsearch::classify::NaiveBayes;
use amb_textsearch::explore::{Exploration, ExploreConfig, Explorer, SelfModel, Shot};
use amb_textsearch::ocr::TesseractOcr;
use amb_textsearch::read::normalise;
use amb_textsearch::spell::{Hunspell, Speller};
use amb_textsearch::{PlanarAlignment, PreprogrammedPoses, Strategy, TextCentringZooming};
use glam::{DAffine3, DMat3, DQuat, DVec3, EulerRot, Vec3};
use image::{Rgb, RgbImage};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::json;

const STRATEGIES: [&str; 3] = ["PP", "PA", "TCZ"];

fn rpy(rpy_deg: [f64; 3]) -> DQuat {
    let [r, p, y] = rpy_deg.map(f64::to_radians);
    DQuat::from_euler(EulerRot::ZYX, y, p, r)
}

/// Per object and strategy: sums over trials.
#[derive(Default, Clone)]
struct Tally {
    trials: usize,
    correct: usize,
    incorrect: usize,
    recall: f64,
    images: usize,
    quads: usize,
    surveys: usize,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse_with_flags(
        &[
            ("out", "output folder"),
            ("seed", "noise and grasp seed (default 0)"),
            (
                "objects",
                "folder of object JSON files (default hw/sim/assets/text_objects)",
            ),
            ("trials", "presentations per object (default 10)"),
            (
                "first-trial",
                "number of the first presentation (default 0): --first-trial 8 --trials 1 repeats trial 8's grasp",
            ),
            (
                "present",
                "comma-separated object names: present only these (the classifier still knows every object)",
            ),
            (
                "cut-angle",
                "degrees: a line end where a round object's side turns further from the camera is cut off (default 75)",
            ),
            (
                "model",
                "folder with model.json and hand_reference.{ply,json} (default: bootstrap now)",
            ),
            ("rig", "rig TOML (default: the built-in BERT rig)"),
        ],
        &[
            (
                "tcz-wide-survey",
                "TCZ surveys at the widest zoom, as the thesis does",
            ),
            (
                "tcz-no-faces",
                "TCZ places text by the thesis's ray and PCA only",
            ),
            (
                "tcz-no-occlusion",
                "TCZ ignores the arm on the line of sight",
            ),
            (
                "tcz-no-unseen",
                "TCZ surveys from the PP poses only, as the thesis does",
            ),
            (
                "tcz-not-round",
                "TCZ treats round objects (cans, cups) as boxes",
            ),
            (
                "tcz-skip-seen",
                "TCZ does not plan again for text an earlier zoomed view already held",
            ),
            (
                "keep-cut-words",
                "keep the words at the ends of lines cut off by the image border or the object's outline",
            ),
            (
                "no-object-mask",
                "read and plan text anywhere in a photograph, not only on the held object",
            ),
        ],
    );
    let mut tcz = TextCentringZooming {
        zoom_survey: !args.flag("tcz-wide-survey"),
        faces_first: !args.flag("tcz-no-faces"),
        arm_occludes: !args.flag("tcz-no-occlusion"),
        unseen_faces: !args.flag("tcz-no-unseen"),
        round_objects: !args.flag("tcz-not-round"),
        skip_seen: args.flag("tcz-skip-seen"),
        ..TextCentringZooming::default()
    };
    let out = args
        .path("out")
        .unwrap_or_else(|| PathBuf::from("out/text"));
    std::fs::create_dir_all(&out)?;
    let seed: u64 = args.get("seed", 0);
    let trials: usize = args.get("trials", 10);
    let first_trial: usize = args.get("first-trial", 0);
    let objects_dir = args
        .path("objects")
        .unwrap_or_else(|| PathBuf::from("hw/sim/assets/text_objects"));
    let mut specs: Vec<ObjectSpec> = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&objects_dir)?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    for f in &files {
        specs.push(ObjectSpec::from_json_file(f)?);
    }
    if specs.is_empty() {
        return Err(format!("no object JSON in {}", objects_dir.display()).into());
    }
    let t_all = Instant::now();

    // 1. The self-model.
    let (rig, dir) = rig_from_args(&args, seed)?;
    let zoom_mount = rig
        .zoom_camera
        .clone()
        .ok_or("the rig has no [zoom_camera]")?;
    if zoom_mount.link != rig.camera.link {
        return Err("the zoom camera must be on the depth camera's link".into());
    }
    let head_from_depth = DAffine3::from_rotation_translation(
        rpy(rig.camera.rpy_deg),
        DVec3::from_array(rig.camera.xyz),
    );
    let head_from_zoom = DAffine3::from_rotation_translation(
        rpy(zoom_mount.rpy_deg),
        DVec3::from_array(zoom_mount.xyz),
    );
    let depth_from_zoom = head_from_depth.inverse() * head_from_zoom;
    let mut sim = Sim::new(rig.clone(), &dir)?;
    let (model, hand) = amb_examples::model_from_args_or_bootstrap(&args, &mut sim, &out)?;
    let hand_from_surfels = hand.model_from_hand.inverse();
    let hand_in_hand: Vec<Vec3> = hand
        .model
        .positions()
        .iter()
        .map(|p| hand_from_surfels.transform_point3(p.as_dvec3()).as_vec3())
        .collect();
    let me = SelfModel {
        wrist: SelfModel::wrist_of(&model),
        model: model.clone(),
        hand_in_hand,
        depth_from_zoom,
    };

    // The receiving pose (the zero reference: the hand centred in view)
    // and the six PP poses: the wrist turned to show the object's faces.
    let zero = model.zero_readings();
    let index = |name: &str| {
        model
            .joint_index(name)
            .ok_or_else(|| format!("the model has no joint {name}"))
    };
    let (roll, pitch, yaw) = (
        index("r_wrist_roll")?,
        index("r_wrist_pitch")?,
        index("r_wrist_yaw")?,
    );
    let pose = |dr: f64, dp: f64, dy: f64| -> Vec<f64> {
        let mut q = zero.clone();
        for (i, d) in [(roll, dr), (pitch, dp), (yaw, dy)] {
            let l = &model.joints[i].limits;
            q[i] = (q[i] + d.to_radians()).clamp(l.lower + 0.02, l.upper - 0.02);
        }
        q
    };
    let poses = vec![
        pose(0.0, 0.0, 0.0),
        pose(90.0, 0.0, 0.0),
        pose(-90.0, 0.0, 0.0),
        pose(0.0, 40.0, 0.0),
        pose(0.0, -40.0, 0.0),
        pose(115.0, 0.0, 30.0),
    ];
    let mut cfg = ExploreConfig {
        poses,
        mask_with_object: !args.flag("no-object-mask"),
        drop_cut_words: !args.flag("keep-cut-words"),
        cut_angle: args.get("cut-angle", 75.0f32).to_radians(),
        ..ExploreConfig::default()
    };

    let speller = Hunspell::debian_en_us()?;
    let mut ocr = TesseractOcr::new(None, "eng")?;
    let mut zoom = sim.zoom_camera()?;
    let gt = sim.ground_truth();

    // The classifier, trained on the ground-truth texts.
    let texts: Vec<(String, String)> = specs
        .iter()
        .map(|s| (s.name.clone(), s.ground_truth_text().join(" ")))
        .collect();
    let docs: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let classifier = NaiveBayes::train(&docs, 1.0)?;

    let mut tallies: BTreeMap<(String, &str), Tally> = BTreeMap::new();
    let mut confusion: BTreeMap<(String, String), usize> = BTreeMap::new();
    let mut faults = 0usize;
    let mut unseen = 0usize;
    let mut presentations: Vec<serde_json::Value> = Vec::new();
    // `--present`: present only these (the classifier still knows all).
    let present: BTreeSet<String> = args
        .get("present", String::new())
        .split(',')
        .map(|n| n.trim().to_owned())
        .filter(|n| !n.is_empty())
        .collect();
    let present = (!present.is_empty()).then_some(present);
    if let Some(unknown) = present
        .iter()
        .flatten()
        .find(|n| !specs.iter().any(|s| &s.name == *n))
    {
        return Err(format!("--present: no object is named {unknown:?}").into());
    }
    let presented: Vec<&ObjectSpec> = specs
        .iter()
        .filter(|s| present.as_ref().is_none_or(|p| p.contains(&s.name)))
        .collect();
    let bar = amb_examples::progress((presented.len() * trials) as u64, "presentations");
    for spec in presented.iter().copied() {
        let built = std::sync::Arc::new(spec.build()?);
        let truth: BTreeSet<String> = spec
            .ground_truth_text()
            .iter()
            .filter_map(|w| normalise(w))
            .collect();
        let readable: BTreeSet<String> = truth
            .iter()
            .filter(|w| w.chars().count() >= 3 && speller.check(w))
            .cloned()
            .collect();
        // The readable words printed on each face, for the per-presentation
        // record (which faces a strategy read).
        let face_words: Vec<(String, BTreeSet<String>)> = spec
            .faces
            .iter()
            .map(|f| {
                let words = f
                    .text
                    .iter()
                    .flat_map(|l| l.text.split_whitespace())
                    .filter_map(normalise)
                    .filter(|w| readable.contains(w))
                    .collect();
                (f.face.clone(), words)
            })
            .collect();
        let mut sample_saved = [false; 3];
        for trial in first_trial..first_trial + trials {
            // The robot waits at the receiving pose, hand open.
            let mut ex = Explorer::new(&mut sim, &mut zoom, &me, &mut ocr, &speller, &cfg)?;
            let moved = ex.move_to(&zero);
            drop(ex);
            if let Err(e) = moved {
                return Err(format!(
                    "{e}; faults {:?}; q {:?} zero {zero:?}",
                    sim.faults(),
                    sim.read_positions()?.positions
                )
                .into());
            }
            // 2. The person holds the object where the robot's hand will
            // close on it.
            let world_from_camera = gt.world_from_camera();
            let world_from_hand = gt.world_from_link(&rig.hand_link).ok_or("no hand link")?;
            let camera_from_hand = world_from_camera.inverse() * world_from_hand;
            // (A grasp the simulated hand cannot close on, e.g. a long box
            // held by its end, is offered again another way; so is one the
            // depth filter does not see, e.g. a small box held edge-on
            // behind the fingers.)
            // The grasps of each presentation come from their own stream, so
            // a run of some of the objects repeats their grasps.
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(
                seed ^ 0x7e47_0007
                    ^ name_hash(&spec.name)
                    ^ (trial as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            );
            let mut hand_from_object = DAffine3::IDENTITY;
            let mut palm_normal = DVec3::Z;
            let mut seen = false;
            for _ in 0..5 {
                (hand_from_object, palm_normal) = grasp_pose(spec, &camera_from_hand, &mut rng);
                for _ in 0..50 {
                    if built_reaches(&built, &hand_from_object) {
                        break;
                    }
                    (hand_from_object, palm_normal) = grasp_pose(spec, &camera_from_hand, &mut rng);
                }
                sim.present_built(built.clone(), world_from_hand * hand_from_object)?;
                // The depth filter sees something nearer than λ_depth that
                // is not the robot.
                seen = wait_for_object(&mut sim, &mut zoom, &me, &mut ocr, &speller, &cfg)?;
                if seen {
                    break;
                }
                unseen += 1;
                eprintln!("{} trial {trial}: not seen; presented again", spec.name);
            }
            if !seen {
                return Err(format!(
                    "{}: the presented object was not seen in 5 presentations",
                    spec.name
                )
                .into());
            }
            // The recorded reach (the hand is already there) and the grasp.
            sim.grasp_presented(hand_from_object)?;
            // PP's gaze target: the object's centre, measured once per grasp
            // from the filtered cloud at the receiving pose.
            cfg.target_in_hand = {
                let mut ex = Explorer::new(&mut sim, &mut zoom, &me, &mut ocr, &speller, &cfg)?;
                let pts = ex.object_points()?;
                let q = ex.current()?;
                let hand_from_depth = model.forward(&q)?.inverse();
                let c =
                    pts.iter().fold(DVec3::ZERO, |a, p| a + p.as_dvec3()) / pts.len().max(1) as f64;
                hand_from_depth.transform_point3(c)
            };
            let palm_face = face_name(&spec.shape, palm_normal);
            // Readable words printed anywhere but the face against the palm.
            let off_palm: BTreeSet<&String> = face_words
                .iter()
                .filter(|(f, _)| f != palm_face || palm_face == "side")
                .flat_map(|(_, w)| w)
                .collect();
            let mut record = serde_json::Map::new();
            record.insert("object".into(), json!(spec.name));
            record.insert("trial".into(), json!(trial));
            record.insert("palm_face".into(), json!(palm_face));
            // (A large face towards the palm is hidden only in part.)
            record.insert(
                "readable_not_on_palm_face".into(),
                json!(off_palm.len() as f64 / readable.len().max(1) as f64),
            );
            let mut tcz_words = Vec::new();
            for (k, name) in STRATEGIES.iter().enumerate() {
                let mut ex = Explorer::new(&mut sim, &mut zoom, &me, &mut ocr, &speller, &cfg)?;
                let result = ex.move_to(&zero).and_then(|()| match *name {
                    "PP" => PreprogrammedPoses.explore(&mut ex),
                    "PA" => PlanarAlignment.explore(&mut ex),
                    _ => tcz.explore(&mut ex),
                });
                drop(ex);
                let result: Exploration = result.map_err(|e| {
                    format!(
                        "{} trial {trial} {name}: {e}; faults {:?}",
                        spec.name,
                        sim.faults()
                    )
                })?;
                for n in &result.notes {
                    eprintln!("{} trial {trial} {name}: {n}", spec.name);
                }
                let words = result.words();
                let found: BTreeSet<String> = words.iter().cloned().collect();
                let correct = found.iter().filter(|w| truth.contains(*w)).count();
                let t = tallies.entry((spec.name.clone(), name)).or_default();
                t.trials += 1;
                t.correct += correct;
                t.incorrect += found.len() - correct;
                t.recall +=
                    found.intersection(&readable).count() as f64 / readable.len().max(1) as f64;
                t.images += result.images();
                t.quads += result.quads_planned;
                t.surveys += result.surveys;
                if !sample_saved[k]
                    && let Some(shot) = result
                        .shots
                        .iter()
                        .rev()
                        .find(|s| s.readings.iter().any(|r| !r.readable.is_empty()))
                {
                    save_shot(
                        shot,
                        &out.join(format!(
                            "{}_{}.png",
                            spec.name.replace(' ', "_"),
                            name.to_lowercase()
                        )),
                    )?;
                    sample_saved[k] = true;
                }
                if let Some(dir) = std::env::var_os("AMB_TEXT_SHOTS") {
                    let dir = PathBuf::from(dir);
                    std::fs::create_dir_all(&dir)?;
                    for (i, shot) in result.shots.iter().enumerate() {
                        let f = format!(
                            "{}_{trial}_{}_{i:02}_z{}.png",
                            spec.name.replace(' ', "_"),
                            name.to_lowercase(),
                            shot.view.zoom
                        );
                        save_shot(shot, &dir.join(&f))?;
                        let mut log = String::new();
                        for r in &shot.readings {
                            let c = r.quad.corners;
                            let raw: Vec<String> = r
                                .words
                                .iter()
                                .map(|w| format!("{}:{:.0}", w.text, w.confidence))
                                .collect();
                            log.push_str(&format!(
                                "quad ({:.0},{:.0}) ({:.0},{:.0}) h {:.0} turned {} | {} | kept {:?}{}\n",
                                c[0][0],
                                c[0][1],
                                c[2][0],
                                c[2][1],
                                r.quad.height(),
                                r.turned,
                                raw.join(" "),
                                r.readable,
                                r.error.as_deref().map(|e| format!(" error {e}")).unwrap_or_default(),
                            ));
                        }
                        std::fs::write(dir.join(f.replace(".png", ".txt")), log)?;
                    }
                }
                let by_face: serde_json::Map<String, serde_json::Value> = face_words
                    .iter()
                    .filter(|(_, w)| !w.is_empty())
                    .map(|(f, w)| {
                        let read = w.iter().filter(|x| found.contains(*x)).count();
                        (f.clone(), json!([read, w.len()]))
                    })
                    .collect();
                record.insert(
                    (*name).into(),
                    json!({
                        "recall": found.intersection(&readable).count() as f64
                            / readable.len().max(1) as f64,
                        "incorrect": found.len() - correct,
                        "wrong_words": found.iter().filter(|w| !truth.contains(*w)).collect::<Vec<_>>(),
                        "missed_words": readable.iter().filter(|w| !found.contains(*w)).collect::<Vec<_>>(),
                        "images": result.images(),
                        "read_of_readable_by_face": by_face,
                    }),
                );
                if *name == "TCZ" {
                    tcz_words = words;
                }
            }
            eprintln!(
                "{} trial {trial}: palm face {palm_face}; recall {}",
                spec.name,
                STRATEGIES
                    .iter()
                    .map(|s| format!("{s} {:.2}", record[*s]["recall"].as_f64().unwrap_or(0.0)))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            let predicted = classifier
                .classify(tcz_words.iter().map(String::as_str))
                .map(|p| p.class)
                .unwrap_or_else(|_| "(no words)".into());
            record.insert("classified_as".into(), json!(predicted));
            presentations.push(serde_json::Value::Object(record));
            *confusion.entry((spec.name.clone(), predicted)).or_default() += 1;
            sim.release_object()?;
            faults += sim.faults().len();
            bar.inc(1);
            bar.set_message(format!("{} {}", spec.name, trial));
        }
    }
    bar.finish_and_clear();
    let compute_s = t_all.elapsed().as_secs_f64();

    // Tables and metrics.
    let names: Vec<String> = presented.iter().map(|s| s.name.clone()).collect();
    let all_names: Vec<String> = specs.iter().map(|s| s.name.clone()).collect();
    let mut report = String::new();
    writeln!(report, "# Chapter 7: reading text on held objects\n")?;
    writeln!(
        report,
        "{} objects × {trials} presentations, seed {seed}, noise and glare on.\n",
        names.len()
    )?;
    writeln!(
        report,
        "## Table 7.1\n\n| object | strategy | avg correct | avg incorrect | precision | recall | images |\n|---|---|---|---|---|---|---|"
    )?;
    // Per strategy, sums over objects (`recall`: of the objects' mean recalls).
    let mut by_strategy: BTreeMap<&str, Tally> = BTreeMap::new();
    let mut recall_min_tcz = f64::INFINITY;
    let mut per_object = serde_json::Map::new();
    for name in &names {
        let mut obj = serde_json::Map::new();
        for s in STRATEGIES {
            let t = tallies.get(&(name.clone(), s)).cloned().unwrap_or_default();
            let n = t.trials.max(1) as f64;
            let precision = t.correct as f64 / (t.correct + t.incorrect).max(1) as f64;
            let recall = t.recall / n;
            writeln!(
                report,
                "| {name} | {s} | {:.1} | {:.1} | {precision:.2} | {recall:.2} | {:.1} |",
                t.correct as f64 / n,
                t.incorrect as f64 / n,
                t.images as f64 / n
            )?;
            let e = by_strategy.entry(s).or_default();
            e.correct += t.correct;
            e.incorrect += t.incorrect;
            e.recall += recall;
            e.images += t.images;
            e.trials += t.trials;
            e.quads += t.quads;
            e.surveys += t.surveys;
            if s == "TCZ" {
                recall_min_tcz = recall_min_tcz.min(recall);
            }
            obj.insert(
                s.into(),
                json!({"precision": precision, "recall": recall, "images": t.images as f64 / n,
                "avg_correct": t.correct as f64 / n, "avg_incorrect": t.incorrect as f64 / n}),
            );
        }
        per_object.insert(name.clone(), obj.into());
    }
    let mut precision_by = serde_json::Map::new();
    let mut recall_by = serde_json::Map::new();
    let mut images_by = serde_json::Map::new();
    for (s, t) in &by_strategy {
        precision_by.insert(
            (*s).into(),
            json!(t.correct as f64 / (t.correct + t.incorrect).max(1) as f64),
        );
        recall_by.insert((*s).into(), json!(t.recall / names.len() as f64));
        images_by.insert((*s).into(), json!(t.images as f64 / t.trials.max(1) as f64));
    }
    let tcz = by_strategy.get("TCZ").cloned().unwrap_or_default();
    // TCZ's photographs per detected quad: the zoomed ones (all but the
    // surveys) over the quadrilaterals planned for.
    let tcz_zoomed = tcz.images.saturating_sub(tcz.surveys);
    let images_per_quad_tcz = tcz_zoomed as f64 / tcz.quads.max(1) as f64;
    writeln!(
        report,
        "\nThesis (Table 7.1): TCZ recall 0.15–0.46, precision 0.30–0.52; PP and PA 6 images, TCZ about 18.\n"
    )?;
    writeln!(report, "## Table 7.2 (classification from TCZ's words)\n")?;
    let mut header = String::from("| true \\ predicted |");
    for n in &all_names {
        write!(header, " {n} |")?;
    }
    writeln!(
        report,
        "{header} (no words) |\n|{}",
        "---|".repeat(all_names.len() + 2)
    )?;
    let mut correct_class = 0;
    for t in &names {
        let mut row = format!("| {t} |");
        for p in all_names.iter().map(String::as_str).chain(["(no words)"]) {
            let k = confusion
                .get(&(t.clone(), p.to_owned()))
                .copied()
                .unwrap_or(0);
            if t == p {
                correct_class += k;
            }
            write!(row, " {k} |")?;
        }
        writeln!(report, "{row}")?;
    }
    let accuracy = correct_class as f64 / (names.len() * trials).max(1) as f64;
    writeln!(
        report,
        "\nAccuracy {:.1}% (thesis: 97/100). TCZ needed {images_per_quad_tcz:.2} zoomed images per detected quadrilateral.\n",
        100.0 * accuracy
    )?;
    writeln!(
        report,
        "Compute {compute_s:.0} s; faults {faults}; presentations not seen by the depth filter and offered again: {unseen}."
    )?;
    std::fs::write(out.join("report.md"), &report)?;
    eprintln!("{report}");
    write_metrics(
        &out,
        &json!({
            "objects": names.len(),
            "trials": trials,
            "precision_by_strategy": precision_by,
            "recall_by_strategy": recall_by,
            "recall_min_tcz": recall_min_tcz,
            "images_per_object_by_strategy": images_by,
            "tcz_images_per_quad": images_per_quad_tcz,
            "classification_accuracy": accuracy,
            "per_object": per_object,
            "faults": faults,
            "presentations_unseen": unseen,
            "presentations": presentations,
            "compute_s": compute_s,
        }),
    )?;
    Ok(())
}

/// The grasp, in the hand link's frame: the object against the palm (a
/// 8.5 x 9 cm plate 3 cm thick whose centre is 8.5 cm below the hand
/// link, on BERT's hand), on the side of the palm that faces the camera at
/// the receiving pose, with a random face of the object outwards, turned
/// about the palm's normal by a random quarter turn and ±15°, and slid
/// along the palm by up to 1 cm.
fn grasp_pose(
    spec: &ObjectSpec,
    camera_from_hand: &DAffine3,
    rng: &mut Xoshiro256PlusPlus,
) -> (DAffine3, DVec3) {
    let palm_centre = DVec3::new(0.004, 0.0, -0.085);
    let outward = if camera_from_hand.transform_vector3(DVec3::Y).z < 0.0 {
        DVec3::Y
    } else {
        DVec3::NEG_Y
    };
    let faces = [
        DVec3::NEG_Y,
        DVec3::Y,
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Z,
        DVec3::NEG_Z,
    ];
    let face = faces[(rng.random::<u32>() % faces.len() as u32) as usize];
    let quarter = (rng.random::<u32>() % 4) as f64 * std::f64::consts::FRAC_PI_2;
    let jitter = (rng.random::<f64>() - 0.5) * 30f64.to_radians();
    let rotation =
        DQuat::from_axis_angle(outward, quarter + jitter) * DQuat::from_rotation_arc(face, outward);
    let half_depth = match &spec.shape {
        amb_sim::printed::Shape::Box { size_m } => {
            let s = DVec3::new(
                f64::from(size_m[0]),
                f64::from(size_m[1]),
                f64::from(size_m[2]),
            );
            0.5 * s.dot(face.abs())
        }
        amb_sim::printed::Shape::Cylinder { radius_m, height_m } => {
            if face.z != 0.0 {
                0.5 * f64::from(*height_m)
            } else {
                f64::from(*radius_m)
            }
        }
        _ => 0.02,
    };
    let slide = DVec3::new(rng.random::<f64>() - 0.5, 0.0, rng.random::<f64>() - 0.5) * 0.02;
    // Its near face 4 cm out from the palm's centre plane: clear of the
    // thumb and of the open-hand model the robot filters with (λ_model).
    let centre = palm_centre + outward * (0.04 + half_depth) + slide;
    (
        DAffine3::from_mat3_translation(DMat3::from_quat(rotation), centre),
        -face,
    )
}

/// The name of the face of `shape` whose outward normal (object frame) is
/// `normal`, one of the six axis directions: the face held against the
/// palm, for the per-presentation record.
fn face_name(shape: &amb_sim::printed::Shape, normal: DVec3) -> &'static str {
    use amb_sim::printed::Shape;
    let axis = |n: DVec3| match (n.x.round() as i32, n.y.round() as i32, n.z.round() as i32) {
        (1, _, _) => 0,
        (-1, _, _) => 1,
        (_, 1, _) => 2,
        (_, -1, _) => 3,
        (_, _, 1) => 4,
        _ => 5,
    };
    match shape {
        Shape::Box { .. } => ["+x", "-x", "+y", "-y", "+z", "-z"][axis(normal)],
        Shape::Cylinder { .. } => ["side", "side", "side", "side", "top", "bottom"][axis(normal)],
        Shape::Sheet { .. } | Shape::Bag { .. } => {
            ["edge", "edge", "back", "front", "edge", "edge"][axis(normal)]
        }
    }
}

/// FNV-1a of `name`: a seed that depends on the object only.
fn name_hash(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Whether the simulated hand can close on `object` held at
/// `hand_from_object`: the hand link's origin within
/// [`amb_sim::GRASP_CLEARANCE_M`] of the object's bounding sphere.
fn built_reaches(object: &amb_sim::PrintedObject, hand_from_object: &DAffine3) -> bool {
    hand_from_object.translation.length()
        <= f64::from(object.bounding_radius()) + amb_sim::GRASP_CLEARANCE_M
}

/// Watches the depth camera for up to 3 s for an object: at least 200
/// points nearer than λ_depth that are neither arm nor hand
/// ([`Explorer::object_points`]).
fn wait_for_object(
    sim: &mut Sim,
    zoom: &mut amb_sim::SimZoomCamera,
    me: &SelfModel,
    ocr: &mut TesseractOcr,
    speller: &Hunspell,
    cfg: &ExploreConfig,
) -> Result<bool, Box<dyn std::error::Error>> {
    let mut ex = Explorer::new(sim, zoom, me, ocr, speller, cfg)?;
    for _ in 0..90 {
        if ex.object_points()?.len() >= 200 {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Saves a photograph with its detected lines drawn (green: read as is,
/// blue: read turned, red: nothing readable; yellow: the paragraphs of a
/// survey photograph, detected and not read).
fn save_shot(shot: &Shot, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    if std::env::var_os("AMB_TEXT_RAW").is_some() {
        shot.frame.image.save(path.with_extension("raw.png"))?;
    }
    let mut img: RgbImage = shot.frame.image.clone();
    // A survey photograph (detected, not read): its paragraphs in yellow.
    let surveyed = shot
        .paragraphs
        .iter()
        .filter(|_| shot.readings.is_empty())
        .map(|p| (p.quad, Rgb([250, 210, 0])));
    let read = shot.readings.iter().map(|r| {
        let colour = if r.readable.is_empty() {
            Rgb([230, 30, 30])
        } else if r.turned {
            Rgb([40, 90, 255])
        } else {
            Rgb([30, 200, 60])
        };
        (r.quad, colour)
    });
    // Where TCZ's planner expected the text it chose this view for.
    let expected = shot.expected.iter().map(|q| (*q, Rgb([230, 0, 230])));
    for (quad, colour) in expected.chain(surveyed).chain(read) {
        for i in 0..4 {
            let (a, b) = (quad.corners[i], quad.corners[(i + 1) % 4]);
            for t in 0..3 {
                let o = t as f32 - 1.0;
                imageproc::drawing::draw_line_segment_mut(
                    &mut img,
                    (a[0] + o, a[1] + o),
                    (b[0] + o, b[1] + o),
                    colour,
                );
            }
        }
    }
    img.save(path)?;
    Ok(())
}
