//! Initialising tracking (6.4.3) on the cardboard simulator's top camera,
//! noise on: Box B put down at an unknown place and rotation on the table
//! is found from a guess that knows only the table's height, and an empty
//! table is an explicit error. The box model and its colour model come
//! from a first image of the box (6.4.4's outline); ground truth is used
//! only to score.

use std::time::Instant;

use amb_boxmodel::BoxModelError;
use amb_boxmodel::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
use amb_boxmodel::init::{InitConfig, initialise};
use amb_boxmodel::model::{BoxModel, BoxModelConfig};
use amb_boxmodel::track::BoxState;
use amb_hw::DepthCamera;
use amb_sim::cardboard::BoxSpec;
use glam::{DAffine3, DVec3};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

mod sim;

fn pose_error(a: &DAffine3, b: &DAffine3) -> (f64, f64) {
    let d = a.inverse() * *b;
    let angle = glam::DQuat::from_mat3(&d.matrix3).to_axis_angle().1.abs();
    (
        d.translation.length(),
        angle.min(std::f64::consts::TAU - angle),
    )
}

/// The fitness settings for the simulator's top view: Box B's blue print
/// differs from the dark green table by only about 13 grey levels of luma,
/// under the default Canny thresholds (15, 40) (boxfit at the true state
/// 0.47); at (5, 12) its outline is found (boxfit 0.89) and the table's
/// texture still gives few edgels (about 3 000 in the whole image).
fn fitness_config() -> FitnessConfig {
    FitnessConfig {
        canny: (5.0, 12.0),
        ..FitnessConfig::default()
    }
}

/// Box B's model, colour model and the map from the model's box frame to
/// the simulator's card frame (for scoring), from a first top image.
struct Learnt {
    model: BoxModel,
    colour: ColourModel,
    card_from_box: DAffine3,
}

fn learn(world: &amb_sim::cardboard::CardboardSim) -> Learnt {
    let k = world.top_camera().intrinsics();
    let image = sim::top_image(world);
    let outline = sim::outline(world, &image);
    let model = BoxModel::from_polygon(&outline.polygon_m, &BoxModelConfig::default()).unwrap();
    // The model's frame: the table frame moved to the mean edge point.
    let camera_from_box = sim::camera_from_table(world)
        * DAffine3::from_translation(model.centre_in_input().extend(0.0));
    let config = fitness_config();
    let colour = ColourModel::from_state(
        &FrameFeatures::new(&image, &config).unwrap(),
        &model,
        &k,
        &camera_from_box,
        &[],
        &config,
    )
    .unwrap();
    // Scoring only: where the box frame sits on the card.
    let card_from_box = world.ground_truth().world_from_card().inverse()
        * world.top_camera().world_from_camera()
        * camera_from_box;
    Learnt {
        model,
        colour,
        card_from_box,
    }
}

/// The guess: the box lies flat on the table (its plane and which side is
/// up are known), somewhere near (0.75, 0.20) m, at zero yaw.
fn guess(world: &amb_sim::cardboard::CardboardSim) -> BoxState {
    BoxState {
        camera_from_box: sim::camera_from_table(world)
            * DAffine3::from_translation(DVec3::new(0.75, 0.20, 0.0)),
        angles: vec![],
    }
}

#[test]
fn box_b_anywhere_within_12_cm_and_at_any_rotation_is_found_within_3_mm_and_1_degree() {
    let world = sim::world(BoxSpec::box_b(), 41);
    let learnt = learn(&world);
    let config = fitness_config();
    let fitness = Fitness::new(&learnt.model, learnt.colour.clone(), &config).unwrap();
    let k = world.top_camera().intrinsics();
    let camera_from_world = world.top_camera().world_from_camera().inverse();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    for trial in 0..4 {
        let x = 0.75 + rng.random_range(-0.12..0.12);
        let y = 0.20 + rng.random_range(-0.08..0.08);
        let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        world.place_box(x, y, yaw).unwrap();
        let image = sim::top_image(&world);
        let start = Instant::now();
        let found = initialise(&fitness, &k, &image, &guess(&world), &InitConfig::default())
            .unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        let seconds = start.elapsed().as_secs_f64();
        let truth =
            camera_from_world * world.ground_truth().world_from_card() * learnt.card_from_box;
        let (dp, dr) = pose_error(&found.state.camera_from_box, &truth);
        let (sp, sr) = pose_error(&found.searched.camera_from_box, &truth);
        println!(
            "trial {trial}: box at ({x:.3}, {y:.3}) m, yaw {:.1}°: found within {:.2} mm, {:.2}° \
             (search alone {:.1} mm, {:.1}°), boxfit {:.3}, {} evaluations, {:.2} s; levels {:?}",
            yaw.to_degrees(),
            dp * 1e3,
            dr.to_degrees(),
            sp * 1e3,
            sr.to_degrees(),
            found.scores.boxfit,
            found.evaluations,
            seconds,
            found
                .levels
                .iter()
                .map(|l| (
                    l.level,
                    l.evaluations,
                    l.candidates,
                    l.above_c_min,
                    (l.best_boxfit * 1e3).round() / 1e3
                ))
                .collect::<Vec<_>>()
        );
        assert!(
            dp < 0.003 && dr < 1f64.to_radians(),
            "trial {trial}: {:.2} mm, {:.2}° off",
            dp * 1e3,
            dr.to_degrees()
        );
        assert!(found.scores.boxfit >= 0.5);
    }
}

#[test]
fn an_empty_table_is_an_init_not_found_error_with_the_best_fitness() {
    let world = sim::world(BoxSpec::box_b(), 43);
    let learnt = learn(&world);
    let config = fitness_config();
    let fitness = Fitness::new(&learnt.model, learnt.colour.clone(), &config).unwrap();
    let k = world.top_camera().intrinsics();
    // The box put down beyond the camera's view.
    world.place_box(1.45, 0.2, 0.3).unwrap();
    let image = sim::top_image(&world);
    let start = Instant::now();
    let result = initialise(&fitness, &k, &image, &guess(&world), &InitConfig::default());
    println!(
        "empty table: {result:?} after {:.2} s",
        start.elapsed().as_secs_f64()
    );
    match result {
        Err(BoxModelError::InitNotFound { best_boxfit, c_min }) => {
            assert!(best_boxfit < c_min && best_boxfit > 0.0, "{best_boxfit}");
        }
        other => panic!("expected InitNotFound, got {other:?}"),
    }
}

#[test]
fn bad_input_gives_typed_errors() {
    let world = sim::world(BoxSpec::box_b(), 44);
    let learnt = learn(&world);
    let config = fitness_config();
    let fitness = Fitness::new(&learnt.model, learnt.colour.clone(), &config).unwrap();
    let k = world.top_camera().intrinsics();
    let image = sim::top_image(&world);
    let g = guess(&world);
    let run = |c: InitConfig| initialise(&fitness, &k, &image, &g, &c);
    for (field, c) in [
        (
            "c_min",
            InitConfig {
                c_min: 1.5,
                ..Default::default()
            },
        ),
        (
            "levels",
            InitConfig {
                levels: 0,
                ..Default::default()
            },
        ),
        (
            "levels",
            InitConfig {
                levels: 8,
                ..Default::default()
            },
        ),
        (
            "top_step_m",
            InitConfig {
                top_step_m: f64::NAN,
                ..Default::default()
            },
        ),
        (
            "top_step_m",
            InitConfig {
                top_step_m: 1e-4,
                ..Default::default()
            },
        ),
        (
            "xy_range_m",
            InitConfig {
                xy_range_m: -0.1,
                ..Default::default()
            },
        ),
        (
            "min_candidates",
            InitConfig {
                min_candidates: 9,
                ..Default::default()
            },
        ),
    ] {
        match run(c) {
            Err(BoxModelError::InvalidInitConfig { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    let small = image::RgbImage::new(320, 240);
    assert!(matches!(
        initialise(&fitness, &k, &small, &g, &InitConfig::default()),
        Err(BoxModelError::FrameSize { .. })
    ));
    let wrong_angles = BoxState {
        angles: vec![0.0],
        ..g.clone()
    };
    assert!(matches!(
        initialise(&fitness, &k, &image, &wrong_angles, &InitConfig::default()),
        Err(BoxModelError::HingeAngleCount { .. })
    ));
    let mut nan = g.clone();
    nan.camera_from_box.translation.x = f64::NAN;
    assert!(matches!(
        initialise(&fitness, &k, &image, &nan, &InitConfig::default()),
        Err(BoxModelError::NonFinitePose)
    ));
}
