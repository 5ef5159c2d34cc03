//! The box model of thesis 6.4.1: construction, hinges, faces and folding.

use amb_boxmodel::BoxModelError;
use amb_boxmodel::model::{BoxModel, BoxModelConfig};
use amb_screw::RigidTransform;
use glam::{DQuat, DVec2, DVec3};
use std::f64::consts::FRAC_PI_2;

fn rect(w: f64, h: f64) -> Vec<DVec2> {
    vec![
        DVec2::new(-w / 2.0, -h / 2.0),
        DVec2::new(w / 2.0, -h / 2.0),
        DVec2::new(w / 2.0, h / 2.0),
        DVec2::new(-w / 2.0, h / 2.0),
    ]
}

fn shoelace(p: &[DVec2]) -> f64 {
    0.5 * (0..p.len())
        .map(|i| p[i].perp_dot(p[(i + 1) % p.len()]))
        .sum::<f64>()
}

/// Rotation of `p` about the line through `a` with direction `axis` by `angle`.
fn rotate_about_line(p: DVec3, a: DVec3, axis: DVec3, angle: f64) -> DVec3 {
    a + DQuat::from_axis_angle(axis.normalize(), angle) * (p - a)
}

fn hinge_between(model: &mut BoxModel, p: DVec2, q: DVec2) -> Result<usize, BoxModelError> {
    let (a, b) = (model.nearest_edge_point(p), model.nearest_edge_point(q));
    model.add_hinge(a.min(b), a.max(b))
}

#[test]
fn canonical_pose_spacing_and_normals() {
    // Given counter-clockwise and off-centre; the model is clockwise and centred.
    let poly: Vec<DVec2> = rect(0.4, 0.2)
        .iter()
        .map(|p| *p + DVec2::new(1.0, 2.0))
        .collect();
    let model = BoxModel::from_polygon(&poly, &BoxModelConfig::default()).unwrap();
    let pts = model.edge_points();
    assert_eq!(pts.len(), 2 * (80 + 40));
    assert!(pts.iter().sum::<DVec2>().length() < 1e-11);
    assert!(shoelace(pts) < 0.0, "clockwise about +z seen from above");
    assert!((model.centre_in_input() - DVec2::new(1.0, 2.0)).length() < 1e-12);
    for i in 0..pts.len() {
        let d = pts[i].distance(pts[(i + 1) % pts.len()]);
        assert!(d <= 0.005 + 1e-12 && d > 0.004, "{i}: {d}");
        assert!((model.normals()[i].length() - 1.0).abs() < 1e-12);
    }
    // Mid-side normals point straight out; corners diagonally out.
    let out = [
        (DVec2::new(0.0, -0.1), DVec2::NEG_Y),
        (DVec2::new(0.2, 0.0), DVec2::X),
        (DVec2::new(0.0, 0.1), DVec2::Y),
        (DVec2::new(-0.2, 0.0), DVec2::NEG_X),
    ];
    for (p, n) in out {
        let i = model.nearest_edge_point(p);
        assert!(pts[i].distance(p) < 1e-12);
        assert!(
            (model.normals()[i] - n).length() < 1e-12,
            "{p}: {}",
            model.normals()[i]
        );
    }
    let corner = model.vertex_edge_point(2).unwrap();
    assert!((pts[corner] - DVec2::new(0.2, 0.1)).length() < 1e-12);
    assert!((model.normals()[corner] - DVec2::new(1.0, 1.0).normalize()).length() < 1e-12);
    // Without hinges there is one face holding every point.
    assert_eq!(model.faces().len(), 1);
    assert_eq!(model.faces()[0].boundary.len(), pts.len());
    assert!((0..pts.len()).all(|i| model.face_of(i) == Some(0)));
}

#[test]
fn rectangle_with_a_central_hinge_folds_about_the_hinge_line() {
    let config = BoxModelConfig {
        root_point: DVec2::new(-0.1, 0.0),
        ..Default::default()
    };
    let mut model = BoxModel::from_polygon(&rect(0.4, 0.2), &config).unwrap();
    let h = hinge_between(&mut model, DVec2::new(0.0, -0.1), DVec2::new(0.0, 0.1)).unwrap();
    assert_eq!(h, 0);
    let hinge = model.hinges()[0];
    let faces = model.faces();
    assert_eq!(faces.len(), 2);
    assert_eq!((faces[0].hinge, faces[0].parent), (None, None));
    assert_eq!((faces[1].hinge, faces[1].parent), (Some(0), Some(0)));
    let pts = model.edge_points().to_vec();
    // The root face is the half holding the root point (x < 0).
    for (i, p) in pts.iter().enumerate() {
        if p.x < -1e-12 {
            assert_eq!(model.face_of(i), Some(0), "{p}");
        } else if p.x > 1e-12 {
            assert_eq!(model.face_of(i), Some(1), "{p}");
        }
    }
    let a = pts[hinge.start].extend(0.0);
    let axis = pts[hinge.end].extend(0.0) - a;
    for angle in [FRAC_PI_2, -0.7, 2.5] {
        let posed = model
            .posed_edge_points(&RigidTransform::IDENTITY, &[angle])
            .unwrap();
        for (i, p) in pts.iter().enumerate() {
            let flat = p.extend(0.0);
            let expect = if model.face_of(i) == Some(0) {
                flat
            } else {
                rotate_about_line(flat, a, axis, angle)
            };
            assert!(
                (posed[i].position - expect).length() < 1e-12,
                "{i} at {angle}"
            );
            let n = model.normals()[i].extend(0.0);
            let n_expect = if model.face_of(i) == Some(0) {
                n
            } else {
                DQuat::from_axis_angle(axis.normalize(), angle) * n
            };
            assert!((posed[i].normal - n_expect).length() < 1e-12);
        }
    }
    // Face frames (6.4.1): f_1 sits on e_j with x along the hinge.
    let poses = model.face_poses(&[0.3]).unwrap();
    assert_eq!(poses[0], glam::DAffine3::IDENTITY);
    assert!((poses[1].translation - a).length() < 1e-12);
    assert!((poses[1].transform_vector3(DVec3::X) - axis.normalize()).length() < 1e-12);
    // At 90° the far edge (x = 0.2) is 0.2 m off the plane.
    let posed = model
        .posed_edge_points(&RigidTransform::IDENTITY, &[FRAC_PI_2])
        .unwrap();
    let far = model.nearest_edge_point(DVec2::new(0.2, 0.0));
    assert!(
        (posed[far].position.z.abs() - 0.2).abs() < 1e-12 && posed[far].position.x.abs() < 1e-12
    );
}

#[test]
fn box_pose_moves_the_whole_model() {
    let config = BoxModelConfig {
        root_point: DVec2::new(-0.1, 0.0),
        ..Default::default()
    };
    let mut model = BoxModel::from_polygon(&rect(0.4, 0.2), &config).unwrap();
    hinge_between(&mut model, DVec2::new(0.0, -0.1), DVec2::new(0.0, 0.1)).unwrap();
    let world_from_box = RigidTransform::from_rotation_translation(
        DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.2, 1.1),
        DVec3::new(0.5, -0.2, 1.0),
    )
    .unwrap();
    let local = model
        .posed_edge_points(&RigidTransform::IDENTITY, &[0.8])
        .unwrap();
    let world = model.posed_edge_points(&world_from_box, &[0.8]).unwrap();
    for (l, w) in local.iter().zip(&world) {
        assert!((world_from_box.transform_point(l.position) - w.position).length() < 1e-12);
        assert!((world_from_box.transform_vector(l.normal) - w.normal).length() < 1e-12);
    }
}

/// A flat-pack cross: a 0.2 m square base with a 0.1 m flap on each side.
fn cross() -> Vec<DVec2> {
    let (a, b) = (0.1, 0.2);
    [
        (-a, -b),
        (a, -b),
        (a, -a),
        (b, -a),
        (b, a),
        (a, a),
        (a, b),
        (-a, b),
        (-a, a),
        (-b, a),
        (-b, -a),
        (-a, -a),
    ]
    .iter()
    .map(|&(x, y)| DVec2::new(x, y))
    .collect()
}

#[test]
fn cross_shaped_box_folds_into_an_open_box() {
    let mut model = BoxModel::from_polygon(&cross(), &BoxModelConfig::default()).unwrap();
    let corners =
        [(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)].map(|(x, y)| DVec2::new(x, y));
    for s in 0..4 {
        hinge_between(&mut model, corners[s], corners[(s + 1) % 4]).unwrap();
    }
    assert_eq!(model.hinges().len(), 4);
    let faces = model.faces();
    assert_eq!(faces.len(), 5);
    // The base (holding the origin) is the root; every flap hangs off it.
    assert!(faces[1..].iter().all(|f| f.parent == Some(0)));
    // The base is bounded by the four hinges only.
    assert_eq!(faces[0].boundary.len(), 4);
    assert!(
        faces[1..]
            .iter()
            .all(|f| f.boundary.len() == 20 + 40 + 20 + 1)
    );
    let pts = model.edge_points().to_vec();
    // Sign convention: +θ lifts a face lying left of e_j → e_k.
    let angles: Vec<f64> = model
        .hinges()
        .iter()
        .map(|h| {
            let (a, b) = (pts[h.start], pts[h.end]);
            // The flap is on the far side of the base's centre.
            let left_of_hinge = (b - a).perp_dot(DVec2::ZERO - a) < 0.0;
            if left_of_hinge { FRAC_PI_2 } else { -FRAC_PI_2 }
        })
        .collect();
    let posed = model
        .posed_edge_points(&RigidTransform::IDENTITY, &angles)
        .unwrap();
    for (i, p) in posed.iter().enumerate() {
        let q = p.position;
        // Every point ends inside the base's footprint, at or above it, and
        // no higher than the flaps are wide.
        assert!(
            q.x.abs() <= 0.1 + 1e-12 && q.y.abs() <= 0.1 + 1e-12,
            "{i}: {q}"
        );
        assert!(q.z >= -1e-12 && q.z <= 0.1 + 1e-12, "{i}: {q}");
        if p.face == 0 {
            assert!(q.z.abs() < 1e-12);
        }
        // Flap tips (outer edge) are at the top.
        let flat = pts[i];
        if flat.x.abs().max(flat.y.abs()) > 0.2 - 1e-9 {
            assert!((q.z - 0.1).abs() < 1e-12, "{i}: {q}");
        }
    }
    // The other sign folds the flaps down instead.
    let down: Vec<f64> = angles.iter().map(|a| -a).collect();
    let posed = model
        .posed_edge_points(&RigidTransform::IDENTITY, &down)
        .unwrap();
    assert!(posed.iter().all(|p| p.position.z <= 1e-12));
}

#[test]
fn flaps_on_flaps_compose_along_the_tree() {
    // A strip of three 0.1 m panels: hinges at x = -0.05 and x = 0.05; the
    // root is the left panel, so the right panel hangs off the middle one.
    let config = BoxModelConfig {
        root_point: DVec2::new(-0.1, 0.0),
        ..Default::default()
    };
    let mut model = BoxModel::from_polygon(&rect(0.3, 0.1), &config).unwrap();
    hinge_between(&mut model, DVec2::new(0.05, -0.05), DVec2::new(0.05, 0.05)).unwrap();
    hinge_between(
        &mut model,
        DVec2::new(-0.05, -0.05),
        DVec2::new(-0.05, 0.05),
    )
    .unwrap();
    let faces = model.faces();
    // Hinge 0 (x = 0.05) joins the right panel to the middle one (face 2).
    assert_eq!((faces[2].hinge, faces[2].parent), (Some(1), Some(0)));
    assert_eq!((faces[1].hinge, faces[1].parent), (Some(0), Some(2)));
    // The right panel turns about hinge 0, then with the middle panel
    // about hinge 1: T = R_h1(θ1) · R_h0(θ0) on its flat points.
    let pts = model.edge_points().to_vec();
    let line = |h: usize| {
        let hh = model.hinges()[h];
        let a = pts[hh.start].extend(0.0);
        (a, pts[hh.end].extend(0.0) - a)
    };
    let (a0, d0) = line(0);
    let (a1, d1) = line(1);
    let angles = [0.7, -1.2];
    let posed = model
        .posed_edge_points(&RigidTransform::IDENTITY, &angles)
        .unwrap();
    for (i, p) in posed.iter().enumerate() {
        let flat = pts[i].extend(0.0);
        let expect = match p.face {
            0 => flat,
            2 => rotate_about_line(flat, a1, d1, angles[1]),
            _ => rotate_about_line(
                rotate_about_line(flat, a0, d0, angles[0]),
                a1,
                d1,
                angles[1],
            ),
        };
        assert!(
            (p.position - expect).length() < 1e-12,
            "{i} on face {}",
            p.face
        );
    }
    // Rigidity: distances within each face are kept.
    for (i, p) in posed.iter().enumerate() {
        for (j, r) in posed.iter().enumerate().step_by(7) {
            if p.face == r.face {
                assert!(
                    ((p.position - r.position).length() - pts[i].distance(pts[j])).abs() < 1e-12
                );
            }
        }
    }
}

#[test]
fn invalid_hinges_are_refused() {
    // An L shape: the notch corner is at (0, 0).
    let l = [
        (-0.1, -0.1),
        (0.1, -0.1),
        (0.1, 0.0),
        (0.0, 0.0),
        (0.0, 0.1),
        (-0.1, 0.1),
    ]
    .map(|(x, y)| DVec2::new(x, y));
    let mut model = BoxModel::from_polygon(&l, &BoxModelConfig::default()).unwrap();
    let at =
        |m: &BoxModel, x: f64, y: f64| m.nearest_edge_point(DVec2::new(x, y) - m.centre_in_input());
    let (a, b) = (at(&model, 0.1, -0.05), at(&model, -0.05, 0.1));
    // Across the notch: outside the outline.
    assert!(matches!(
        model.add_hinge(a.min(b), a.max(b)),
        Err(BoxModelError::HingeOutsideOutline { .. })
    ));
    // Along one side: runs on the outline.
    let (c, d) = (at(&model, -0.1, -0.05), at(&model, -0.1, 0.05));
    assert!(matches!(
        model.add_hinge(c.min(d), c.max(d)),
        Err(BoxModelError::HingeOutsideOutline { .. })
    ));
    // Through the notch corner and along the side beyond it.
    let (e, f) = (at(&model, -0.1, -0.1), at(&model, 0.0, 0.0));
    let (e2, g) = (at(&model, -0.1, 0.0), at(&model, 0.1, 0.0));
    assert!(matches!(
        model.add_hinge(e2.min(g), e2.max(g)),
        Err(BoxModelError::HingeOutsideOutline { .. })
    ));
    // To the notch corner is fine.
    model.add_hinge(e.min(f), e.max(f)).unwrap();
    // Neighbours on the contour.
    assert!(matches!(
        model.add_hinge(3, 4),
        Err(BoxModelError::HingeOutsideOutline { .. })
    ));
    // Order, range, duplicates.
    assert_eq!(
        model.add_hinge(f.max(e), f.min(e)),
        Err(BoxModelError::HingeNotOrdered {
            start: f.max(e),
            end: f.min(e)
        })
    );
    let n = model.len();
    assert!(
        matches!(model.add_hinge(0, n), Err(BoxModelError::HingeIndexOutOfRange { count, .. }) if count == n)
    );
    assert!(matches!(
        model.add_hinge(e.min(f), e.max(f)),
        Err(BoxModelError::DuplicateHinge { other: 0, .. })
    ));
    // Crossing the first hinge (the diagonal of the lower-left square).
    let (p, q) = (at(&model, -0.1, 0.0), at(&model, 0.0, -0.1));
    let err = model.add_hinge(p.min(q), p.max(q)).unwrap_err();
    assert!(
        matches!(err, BoxModelError::HingesCross { other: 0, .. }),
        "{err:?}"
    );
    // The model is unchanged by the refused ones.
    assert_eq!((model.hinges().len(), model.faces().len()), (1, 2));
    // Sharing an end point with it is allowed.
    let r = at(&model, -0.1, 0.1);
    model.add_hinge(f.min(r), f.max(r)).unwrap();
    assert_eq!(model.faces().len(), 3);
}

#[test]
fn hinges_sharing_an_end_point() {
    // A fan of two hinges from one corner of a square.
    let sq = rect(0.2, 0.2);
    let mut model = BoxModel::from_polygon(&sq, &BoxModelConfig::default()).unwrap();
    let c = model.nearest_edge_point(DVec2::new(-0.1, -0.1));
    let p = model.nearest_edge_point(DVec2::new(0.1, 0.0));
    let q = model.nearest_edge_point(DVec2::new(0.0, 0.1));
    model.add_hinge(c.min(p), c.max(p)).unwrap();
    model.add_hinge(c.min(q), c.max(q)).unwrap();
    assert_eq!(model.faces().len(), 3);
    let sizes: usize = model.faces().iter().map(|f| f.boundary.len()).sum();
    // Each hinge end appears in both faces beside it.
    assert_eq!(sizes, model.len() + 2 + 2);
    // Overlapping a hinge from the shared end (collinear, shorter) is refused.
    let half = model.nearest_edge_point(DVec2::new(0.1, 0.0));
    assert!(model.add_hinge(c.min(half), c.max(half)).is_err());
}

#[test]
fn invalid_polygons_and_inputs_are_refused() {
    let c = BoxModelConfig::default();
    assert_eq!(
        BoxModel::from_polygon(&rect(0.2, 0.1)[..2], &c),
        Err(BoxModelError::TooFewVertices { count: 2 })
    );
    let mut bad = rect(0.2, 0.1);
    bad[2].x = f64::NAN;
    assert!(matches!(
        BoxModel::from_polygon(&bad, &c),
        Err(BoxModelError::NonFiniteVertex { index: 2, .. })
    ));
    let bow = [(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)].map(|(x, y)| DVec2::new(x, y));
    assert!(matches!(
        BoxModel::from_polygon(&bow, &c),
        Err(BoxModelError::SelfIntersecting { .. })
    ));
    let line = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)].map(|(x, y)| DVec2::new(x, y));
    assert!(BoxModel::from_polygon(&line, &c).is_err());
    let dup = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (0.0, 1.0)].map(|(x, y)| DVec2::new(x, y));
    assert!(matches!(
        BoxModel::from_polygon(&dup, &c),
        Err(BoxModelError::DegenerateSide { index: 1, next: 2 })
    ));
    for spacing in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let c = BoxModelConfig {
            edge_spacing: spacing,
            ..Default::default()
        };
        assert!(matches!(
            BoxModel::from_polygon(&rect(0.2, 0.1), &c),
            Err(BoxModelError::InvalidSpacing { .. })
        ));
    }
    let tiny = BoxModelConfig {
        edge_spacing: 1e-9,
        ..Default::default()
    };
    assert!(matches!(
        BoxModel::from_polygon(&rect(0.2, 0.1), &tiny),
        Err(BoxModelError::TooManyEdgePoints { .. })
    ));
    let model = BoxModel::from_polygon(&rect(0.2, 0.1), &c).unwrap();
    assert_eq!(
        model.posed_edge_points(&RigidTransform::IDENTITY, &[0.1]),
        Err(BoxModelError::HingeAngleCount {
            expected: 0,
            got: 1
        })
    );
    let mut model = model;
    let (a, b) = (
        model.nearest_edge_point(DVec2::new(0.0, -0.05)),
        model.nearest_edge_point(DVec2::new(0.0, 0.05)),
    );
    model.add_hinge(a.min(b), a.max(b)).unwrap();
    assert!(matches!(
        model.face_motions(&[f64::NAN]),
        Err(BoxModelError::NonFiniteAngle { index: 0, .. })
    ));
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// Random polygons (often self-intersecting) and random hinges: typed
        /// errors or a consistent model, never a panic.
        #[test]
        fn random_polygons_and_hinges(
            raw in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 3..9),
            star in any::<bool>(),
            hinge_picks in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0), 0..6),
            angles in proptest::collection::vec(-3.2f64..3.2, 6),
            spacing in 0.02f64..0.3,
        ) {
            // Half the cases are star-shaped (sorted by angle), so valid.
            let mut v: Vec<DVec2> = raw.iter().map(|&(x, y)| DVec2::new(x, y)).collect();
            if star {
                v.sort_by(|a, b| a.y.atan2(a.x).total_cmp(&b.y.atan2(b.x)));
            }
            let config = BoxModelConfig { edge_spacing: spacing, ..Default::default() };
            let Ok(mut model) = BoxModel::from_polygon(&v, &config) else { return Ok(()) };
            let n = model.len();
            prop_assert!(shoelace(model.edge_points()) < 0.0);
            prop_assert!(model.edge_points().iter().sum::<DVec2>().length() < 1e-9);
            for (s, t) in hinge_picks {
                let (a, b) = ((s * n as f64) as usize % n, (t * n as f64) as usize % n);
                let _ = model.add_hinge(a.min(b), a.max(b));
                prop_assert_eq!(model.faces().len(), model.hinges().len() + 1);
            }
            let l = model.hinges().len();
            let posed = model.posed_edge_points(&RigidTransform::IDENTITY, &angles[..l]).unwrap();
            prop_assert_eq!(posed.len(), n);
            let pts = model.edge_points();
            for (i, p) in posed.iter().enumerate() {
                prop_assert!(p.position.is_finite());
                prop_assert!((p.normal.length() - 1.0).abs() < 1e-9);
                // Rigid faces: distances to the face's first point are kept.
                let f = &model.faces()[p.face];
                let j = f.boundary[0];
                let d = (p.position - posed[j].position).length();
                if model.face_of(j) == Some(p.face) {
                    prop_assert!((d - pts[i].distance(pts[j])).abs() < 1e-9);
                }
            }
            // Every face is reached from the root.
            for (k, face) in model.faces().iter().enumerate().skip(1) {
                prop_assert!(face.parent.is_some(), "face {} unreached", k);
            }
        }
    }
}

#[test]
fn a_hinge_may_not_run_along_or_turn_back_along_the_outline() {
    // An L: the inner corner at (0, 0); its vertical side continues the
    // line x = 0 up to y = 0.1.
    let l = [
        DVec2::new(-0.1, -0.1),
        DVec2::new(0.1, -0.1),
        DVec2::new(0.1, 0.0),
        DVec2::new(0.0, 0.0),
        DVec2::new(0.0, 0.1),
        DVec2::new(-0.1, 0.1),
    ];
    let mut model = BoxModel::from_polygon(&l, &BoxModelConfig::default()).unwrap();
    let corner = DVec2::new(0.0, 0.0) - model.centre_in_input();
    let bottom = DVec2::new(0.0, -0.1) - model.centre_in_input();
    // Up to the corner: a hinge.
    let mut ok = model.clone();
    assert!(hinge_between(&mut ok, bottom, corner).is_ok());
    // One edge point past the corner, up the side that continues it: the
    // side turns back along the hinge.
    let past = corner + DVec2::new(0.0, 0.005);
    assert!(matches!(
        hinge_between(&mut model, bottom, past),
        Err(BoxModelError::HingeOutsideOutline { .. })
    ));
    // A hinge 0.5 mm inside the left side, along it: it runs along the
    // outline (the ends snap to the side's corners' neighbours).
    let config = BoxModelConfig {
        hinge_clearance: 0.001,
        ..BoxModelConfig::default()
    };
    let skew = [
        DVec2::new(0.0, 0.0),
        DVec2::new(0.2, 0.0),
        DVec2::new(0.2, 0.1),
        DVec2::new(0.0005, 0.1),
        DVec2::new(0.0, 0.05),
    ];
    let mut model = BoxModel::from_polygon(&skew, &config).unwrap();
    let c = model.centre_in_input();
    assert!(matches!(
        hinge_between(
            &mut model,
            DVec2::new(0.0005, 0.1) - c,
            DVec2::new(0.0, 0.0) - c
        ),
        Err(BoxModelError::HingeOutsideOutline { .. })
    ));
    assert!(matches!(
        BoxModel::from_polygon(
            &skew,
            &BoxModelConfig {
                hinge_clearance: f64::NAN,
                ..BoxModelConfig::default()
            }
        ),
        Err(BoxModelError::InvalidHingeClearance { .. })
    ));
}

#[test]
fn a_hinge_axis_can_lie_between_edge_points_and_the_root_face_can_move() {
    let mut model = BoxModel::from_polygon(&rect(0.4, 0.2), &BoxModelConfig::default()).unwrap();
    let h = hinge_between(&mut model, DVec2::new(0.1, -0.1), DVec2::new(0.1, 0.1)).unwrap();
    let (a, b) = model.hinge_axis(h).unwrap();
    assert!((a.x - 0.1).abs() < 1e-12 && (b.x - 0.1).abs() < 1e-12);
    // 2 mm over: the far corner turns about x = 0.102.
    let shift = DVec2::new(0.002, 0.0);
    model.set_hinge_axis(h, a + shift, b + shift).unwrap();
    let root_is_left = model.face_of(model.nearest_edge_point(DVec2::new(-0.2, 0.0)));
    assert_eq!(root_is_left, Some(0));
    let posed = model
        .posed_edge_points(&RigidTransform::IDENTITY, &[FRAC_PI_2])
        .unwrap();
    let far = model.nearest_edge_point(DVec2::new(0.2, 0.0));
    let p = posed[far].position;
    assert!((p.x - 0.102).abs() < 1e-9, "{p}");
    assert!((p.z.abs() - 0.098).abs() < 1e-9, "{p}");
    // Further than one edge spacing from the end points: refused.
    assert!(matches!(
        model.set_hinge_axis(h, a + 2.0 * DVec2::X * 0.005, b),
        Err(BoxModelError::HingeAxisTooFar { .. })
    ));
    assert!(matches!(
        model.set_hinge_axis(7, a, b),
        Err(BoxModelError::NoSuchHinge { .. })
    ));
    // Rooting at the right-hand face swaps which face turns.
    model.set_root_point(DVec2::new(0.15, 0.0)).unwrap();
    assert_eq!(model.face_of(far), Some(0));
    // Its area is the edge points' (the axis does not re-cut the faces).
    let area = model.face_area(0).unwrap();
    assert!((area - 0.1 * 0.2).abs() < 1e-9, "{area}");
    assert!(model.set_root_point(DVec2::NAN).is_err());
    model.clear_hinges();
    assert_eq!(model.faces().len(), 1);
}
