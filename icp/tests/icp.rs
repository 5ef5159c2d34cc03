//! Integration tests of `amb_icp::align` on ray-cast synthetic frames.

mod common;

use amb_icp::{IcpConfig, IcpError, Kernel, Metric, Status, align};
use amb_surfel::{CloudConfig, OrganisedCloud, SurfelError, SurfelModel};
use common::*;
use glam::{Affine3A, Vec3};

fn cloud(frame: &amb_hw::RgbdFrame) -> OrganisedCloud {
    OrganisedCloud::from_frame(frame, &CloudConfig::default(), None).expect("cloud")
}

/// Model of the scene seen at the identity (model frame = first camera).
fn model_of(shapes: &[Shape]) -> SurfelModel {
    let f0 = render(camera(), shapes, Affine3A::IDENTITY);
    SurfelModel::from_cloud(&cloud(&f0), Affine3A::IDENTITY).expect("model")
}

/// The 3° / 5–6 mm motion of the exact-recovery tests.
fn small_motion() -> Affine3A {
    motion(
        Vec3::new(1.0, 2.0, -1.5),
        3.0,
        Vec3::new(0.005, -0.004, 0.005),
        CENTRE,
    )
}

#[test]
fn point_to_plane_recovers_small_motion_exactly() {
    let shapes = spheres_and_plane();
    let model = model_of(&shapes);
    let truth = small_motion();
    let target = cloud(&render(camera(), &shapes, truth));
    let r = align(&model, &target, Affine3A::IDENTITY, &IcpConfig::default()).expect("align");
    let (rot, t) = report("exact", &r, truth);
    assert_eq!(r.status, Status::Converged);
    assert!(r.iterations <= IcpConfig::default().max_iterations);
    assert!(rot < 0.01, "rotation error {rot} deg");
    assert!(t < 1e-4, "translation error {t} m");
    assert!(r.inliers > 10_000);
    // Information: symmetric, positive definite, rotation first.
    let info = r.information;
    assert!((info - info.transpose()).norm() <= 1e-9 * info.norm());
    assert!(info.cholesky().is_some());
    // The v-block is Σ n nᵀ: its trace is the inlier count (unit normals).
    let trace_v = info[(3, 3)] + info[(4, 4)] + info[(5, 5)];
    assert!(
        (trace_v - r.inliers as f64).abs() < 1e-3 * r.inliers as f64,
        "{trace_v}"
    );
}

#[test]
fn point_to_plane_converges_from_ten_degrees_and_three_centimetres() {
    let shapes = spheres_and_plane();
    let model = model_of(&shapes);
    let truth = motion(
        Vec3::new(-0.6, 1.0, 0.4),
        10.0,
        Vec3::new(0.02, -0.02, 0.015),
        CENTRE,
    );
    assert!(truth.transform_point3(CENTRE).distance(CENTRE) >= 0.03);
    let target = cloud(&render(camera(), &shapes, truth));
    let config = IcpConfig {
        max_iterations: 60,
        ..IcpConfig::default()
    };
    let r = align(&model, &target, Affine3A::IDENTITY, &config).expect("align");
    let (rot, t) = report("basin", &r, truth);
    assert_eq!(r.status, Status::Converged);
    assert!(rot < 0.05, "rotation error {rot} deg");
    assert!(t < 5e-4, "translation error {t} m");
}

#[test]
fn single_plane_is_degenerate() {
    let n = Vec3::new(0.2, -0.1, -1.0).normalize();
    let shapes = [Shape::Plane {
        n,
        d: n.dot(Vec3::new(0.0, 0.0, 1.0)),
    }];
    let model = model_of(&shapes);
    let truth = motion(Vec3::X, 0.0, Vec3::new(0.01, 0.0, 0.0), CENTRE);
    let target = cloud(&render(camera(), &shapes, truth));
    let guess = Affine3A::from_translation(Vec3::new(0.0, 0.003, 0.0));
    let r = align(&model, &target, guess, &IcpConfig::default()).expect("align");
    println!("plane: {:?}, conditioning {:.3e}", r.status, r.conditioning);
    assert_eq!(r.status, Status::Degenerate);
    assert_eq!(
        r.camera_from_model, guess,
        "degenerate run must return the guess"
    );
    assert!(r.conditioning < 1e-3);
}

/// A smooth grey pattern on the scene, periods of 3 and 2.5 cm.
fn pattern(p: Vec3) -> f32 {
    let tau = std::f32::consts::TAU;
    128.0
        + 50.0 * (tau * p.x / 0.03).sin() * (tau * p.y / 0.025).cos()
        + 20.0 * (tau * (p.x + p.y) / 0.05).sin()
}

#[test]
fn a_textured_plane_sliding_in_itself_is_found_by_its_colours() {
    let n = Vec3::new(0.2, -0.1, -1.0).normalize();
    let shapes = [Shape::Plane {
        n,
        d: n.dot(Vec3::new(0.0, 0.0, 1.0)),
    }];
    let f0 = render_textured(camera(), &shapes, Affine3A::IDENTITY, pattern, 1.0);
    let model = SurfelModel::from_cloud(&cloud(&f0), Affine3A::IDENTITY).expect("model");
    // 3 mm across and 2 mm down the plane: its depth does not change.
    let across = n.cross(Vec3::Y).normalize();
    let slide = across * 0.003 + n.cross(across) * 0.002;
    let truth = Affine3A::from_translation(slide);
    // The frame is also 20% brighter: the lighting fit takes it.
    let target = cloud(&render_textured(camera(), &shapes, truth, pattern, 1.2));
    let r = align(&model, &target, Affine3A::IDENTITY, &IcpConfig::default()).expect("align");
    assert_eq!(
        r.status,
        Status::Degenerate,
        "depth alone cannot see the slide"
    );
    let colour = IcpConfig {
        photometric_weight: 1.0,
        ..IcpConfig::default()
    };
    let r = align(&model, &target, Affine3A::IDENTITY, &colour).expect("align");
    let (rot, t) = report("textured plane", &r, truth);
    assert_eq!(r.status, Status::Converged);
    assert!(rot < 0.05, "rotation error {rot} deg");
    assert!(
        t < 2e-4,
        "translation error {t} m (slide {} mm)",
        slide.length() * 1e3
    );
}

#[test]
fn cylinder_sliding_along_its_axis_is_degenerate() {
    let axis = Vec3::new(1.0, 0.3, 0.0).normalize();
    let shapes = [Shape::Cylinder {
        p: Vec3::new(0.0, 0.0, 0.9),
        axis,
        r: 0.12,
    }];
    let model = model_of(&shapes);
    let truth = Affine3A::from_translation(axis * 0.02);
    let target = cloud(&render(camera(), &shapes, truth));
    let r = align(&model, &target, Affine3A::IDENTITY, &IcpConfig::default()).expect("align");
    println!(
        "cylinder: {:?}, conditioning {:.3e}",
        r.status, r.conditioning
    );
    assert_eq!(r.status, Status::Degenerate);
    assert_eq!(r.camera_from_model, Affine3A::IDENTITY);
}

#[test]
fn non_degenerate_scene_is_well_conditioned() {
    // Guards the threshold from the other side: the scene of the recovery
    // tests must be far above it.
    let shapes = spheres_and_plane();
    let model = model_of(&shapes);
    let target = cloud(&render(camera(), &shapes, Affine3A::IDENTITY));
    let r = align(&model, &target, Affine3A::IDENTITY, &IcpConfig::default()).expect("align");
    println!("scene conditioning {:.3e}", r.conditioning);
    assert!(r.conditioning > 10.0 * IcpConfig::default().degeneracy_ratio);
}

#[test]
fn too_few_correspondences_is_a_typed_outcome() {
    let shapes = spheres_and_plane();
    let model = model_of(&shapes);
    let target = cloud(&render(camera(), &shapes, Affine3A::IDENTITY));
    let config = IcpConfig {
        min_correspondences: 10_000_000,
        ..IcpConfig::default()
    };
    let r = align(&model, &target, Affine3A::IDENTITY, &config).expect("align");
    assert_eq!(r.status, Status::TooFewCorrespondences);
    assert_eq!(r.iterations, 1);

    // A small sphere seen in one corner; the model placed in the other.
    let ball = [Shape::Sphere {
        c: Vec3::new(-0.25, -0.18, 0.9),
        r: 0.03,
    }];
    let model = model_of(&ball);
    let target = cloud(&render(camera(), &ball, Affine3A::IDENTITY));
    let away = Affine3A::from_translation(Vec3::new(0.45, 0.3, 0.0));
    let r = align(&model, &target, away, &IcpConfig::default()).expect("align");
    assert_eq!(r.status, Status::TooFewCorrespondences);
    assert_eq!(r.inliers, 0);
    assert_eq!(r.camera_from_model, away);
}

#[test]
fn empty_inputs_and_bad_config_are_typed_errors() {
    let empty = frame(camera(), vec![0.0; camera().pixel_count()]);
    let err = OrganisedCloud::from_frame(&empty, &CloudConfig::default(), None).unwrap_err();
    assert!(matches!(err, SurfelError::NoValidDepth { .. }), "{err:?}");

    let target = cloud(&render(camera(), &spheres_and_plane(), Affine3A::IDENTITY));
    let r = align(
        &SurfelModel::new(),
        &target,
        Affine3A::IDENTITY,
        &IcpConfig::default(),
    );
    assert_eq!(r, Err(IcpError::EmptyModel));

    let model = model_of(&spheres_and_plane());
    let bad = IcpConfig {
        max_distance: -1.0,
        ..IcpConfig::default()
    };
    let r = align(&model, &target, Affine3A::IDENTITY, &bad);
    assert!(
        matches!(
            r,
            Err(IcpError::InvalidConfig {
                parameter: "max_distance",
                ..
            })
        ),
        "{r:?}"
    );
    let bad = IcpConfig {
        kernel: Kernel::Tukey { c: 0.0 },
        ..IcpConfig::default()
    };
    assert!(matches!(
        align(&model, &target, Affine3A::IDENTITY, &bad),
        Err(IcpError::InvalidConfig {
            parameter: "kernel.c",
            ..
        })
    ));
    let nan = Affine3A::from_translation(Vec3::splat(f32::NAN));
    assert!(matches!(
        align(&model, &target, nan, &IcpConfig::default()),
        Err(IcpError::Surfel {
            source: SurfelError::InvalidPose { .. },
            ..
        })
    ));
}

#[test]
fn robust_kernels_beat_least_squares_with_twenty_percent_outliers() {
    let shapes = spheres_and_plane();
    let model = model_of(&shapes);
    let truth = motion(
        Vec3::new(1.0, -1.0, 0.5),
        2.0,
        Vec3::new(0.004, 0.003, -0.003),
        CENTRE,
    );
    let mut f1 = render(camera(), &shapes, truth);
    let valid = f1.depth.valid_count();
    let changed = inject_outliers(&mut f1, 0.2, 7);
    assert!(changed as f32 >= 0.2 * valid as f32);
    let target = cloud(&f1);
    let run = |kernel: Kernel, name: &str| {
        let config = IcpConfig {
            kernel,
            max_iterations: 60,
            ..IcpConfig::default()
        };
        let r = align(&model, &target, Affine3A::IDENTITY, &config).expect("align");
        report(name, &r, truth)
    };
    let plain = run(Kernel::None, "outliers/none");
    let huber = run(Kernel::Huber { delta: 0.002 }, "outliers/huber");
    let tukey = run(Kernel::Tukey { c: 0.008 }, "outliers/tukey");
    // Bounds between the measured plain error and the robust ones.
    let t_bound = 1.5e-3;
    assert!(plain.1 > t_bound, "plain translation error {} m", plain.1);
    assert!(huber.1 < t_bound, "huber {huber:?}");
    assert!(tukey.1 < t_bound, "tukey {tukey:?}");
    assert!(tukey.1 < plain.1 && huber.1 < plain.1);
}

#[test]
fn point_to_point_recovers_a_known_motion() {
    // Spheres only: a large sampled plane locks point-to-point ICP onto its
    // pixel lattice (see `Metric::PointToPoint`).
    let shapes: Vec<Shape> = spheres_and_plane().into_iter().skip(1).collect();
    let model = model_of(&shapes);
    let truth = motion(
        Vec3::new(0.3, 1.0, 0.2),
        2.0,
        Vec3::new(0.004, 0.0, 0.003),
        CENTRE,
    );
    let target = cloud(&render(camera(), &shapes, truth));
    let config = IcpConfig {
        metric: Metric::PointToPoint,
        max_iterations: 100,
        ..IcpConfig::default()
    };
    let r = align(&model, &target, Affine3A::IDENTITY, &config).expect("align");
    let (rot, t) = report("point-to-point", &r, truth);
    assert_eq!(r.status, Status::Converged);
    assert!(rot < 0.5, "rotation error {rot} deg");
    assert!(t < 1.5e-3, "translation error {t} m");
    // It must actually have moved: the start is 2° and 5 mm off.
    let (rot0, t0) = pose_error(Affine3A::IDENTITY, truth);
    assert!(
        rot < 0.25 * rot0 && t < 0.25 * t0,
        "start {rot0} deg, {t0} m"
    );
    // Point-to-plane on the same data is far more accurate.
    let r2 = align(&model, &target, Affine3A::IDENTITY, &IcpConfig::default()).expect("align");
    let (rot2, t2) = report("point-to-plane, same data", &r2, truth);
    assert!(rot2 < rot && t2 < t);
}

#[test]
fn hidden_surfels_behind_the_surface_are_dropped() {
    // A model that also holds surfels the frame cannot see: a smaller
    // sphere 2 cm inside each sphere, facing the camera (as a finger
    // behind a finger is, in a fused hand). Wherever the visible surfels
    // leave a pixel free (at a new pose, and many more at the coarse
    // phase's quarter density) they win the z-buffer and would match
    // points 2 cm in front of them: with the occlusion gate in the coarse
    // phase only, this run ended 0.02° off with a 0.39 mm RMS after 10
    // iterations.
    let shapes = spheres_and_plane();
    let visible = model_of(&shapes);
    let mut with_hidden = visible.clone();
    let mut hidden = 0;
    for s in &shapes {
        if let Shape::Sphere { c, r } = *s {
            let inner = model_of(&[Shape::Sphere { c, r: r - 0.02 }]);
            for i in 0..inner.len() {
                with_hidden
                    .try_push(inner.get(i).expect("surfel"))
                    .expect("push");
                hidden += 1;
            }
        }
    }
    assert!(hidden > 3_000, "{hidden} hidden surfels");
    assert!(with_hidden.len() / IcpConfig::default().coarse_stride >= 1000);
    let truth = small_motion();
    let target = cloud(&render(camera(), &shapes, truth));
    let config = IcpConfig::default();
    let plain = align(&visible, &target, Affine3A::IDENTITY, &config).expect("align");
    let r = align(&with_hidden, &target, Affine3A::IDENTITY, &config).expect("align");
    let (rot, t) = report("hidden surfels", &r, truth);
    report("visible surfels only", &plain, truth);
    assert_eq!(r.status, Status::Converged);
    assert!(rot < 0.01, "rotation error {rot} deg");
    assert!(t < 1e-4, "translation error {t} m");
    // Every hidden pair dropped at the end: the same pairs as without
    // them. The iterations before the gate closes do see them (9 here
    // against 4); the bound leaves a little room and still catches a run
    // that cycles on them to the 30-iteration cap.
    assert!(
        r.inliers.abs_diff(plain.inliers) * 1000 <= plain.inliers,
        "{} pairs with hidden surfels, {} without",
        r.inliers,
        plain.inliers
    );
    assert!(
        r.iterations <= plain.iterations + 6,
        "{} iterations with hidden surfels, {} without",
        r.iterations,
        plain.iterations
    );
}
