//! The marker board (5.1.2): off by default, rendered where ground truth
//! projects it, with sub-pixel accurate tag edges, depth, and the
//! visibility that `MarkerBoard::bert` promises.

use amb_hw::{DepthCamera, Intrinsics};
use amb_sim::{MarkerBoard, Noise, Rig, Scene, Sim};
use glam::{DAffine3, DVec2, DVec3};
use std::path::Path;

/// The built-in rig with the neck truly at `pan_deg`, `tilt_deg` at
/// power-on, the BERT board if `board`, and noise on or off.
fn sim_at(pan_deg: f64, tilt_deg: f64, board: bool, noise: bool) -> Sim {
    let mut rig = Rig::default_rig();
    for j in &mut rig.joints {
        match j.name.as_str() {
            "neck_pan" => j.power_on_deg = pan_deg,
            "neck_tilt" => j.power_on_deg = tilt_deg,
            _ => {}
        }
    }
    if !noise {
        rig.noise = Noise::off();
    }
    if board {
        rig.scene.marker_board = Some(MarkerBoard::bert());
    }
    Sim::new(rig, Path::new(".")).expect("built-in rig")
}

/// Ground-truth camera from board frame.
fn camera_from_board(sim: &Sim, board: &MarkerBoard) -> DAffine3 {
    sim.ground_truth().world_from_camera().inverse() * board.world_from_board()
}

fn project(k: &Intrinsics, p: DVec3) -> DVec2 {
    DVec2::new(
        k.fx as f64 * p.x / p.z + k.cx as f64,
        k.fy as f64 * p.y / p.z + k.cy as f64,
    )
}

/// Whether `p` is inside the convex hull of `points`, dilated by `margin`
/// pixels.
fn in_convex_hull(points: &[DVec2], p: DVec2, margin: f64) -> bool {
    // Andrew's monotone chain.
    let mut pts = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    (0..hull.len()).all(|i| {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        let edge = b - a;
        cross(a, b, p) / edge.length() >= -margin
    })
}

fn box_corners(size: DVec3, pose: DAffine3) -> Vec<DVec3> {
    let h = 0.5 * size;
    (0..8)
        .map(|i| {
            let s = DVec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            pose.transform_point3(h * s)
        })
        .collect()
}

#[test]
fn the_default_scene_has_no_board() {
    assert!(Scene::default().marker_board.is_none());
    assert!(Rig::default_rig().scene.marker_board.is_none());
}

#[test]
fn a_board_can_be_given_in_a_rig_file_and_bad_ones_are_refused() {
    let with = format!(
        "{}\n[scene.marker_board]\nrows = 2\ncols = 3\ntag_size = 0.04\nspacing = 0.05\n\
         first_id = 7\nxyz = [0.9, 0.0, 0.3]\nrpy_deg = [75.0, 0.0, -90.0]\n",
        amb_sim::DEFAULT_RIG
    );
    let rig = Rig::from_toml_str(&with, Path::new("with-board.toml")).unwrap();
    let b = rig.scene.marker_board.unwrap();
    assert_eq!((b.rows, b.cols, b.first_id), (2, 3, 7));
    assert_eq!(b.post_to_z, None);
    let bad = with.replace("spacing = 0.05", "spacing = 0.045");
    let err = Rig::from_toml_str(&bad, Path::new("bad-board.toml")).unwrap_err();
    assert!(err.to_string().contains("marker_board.spacing"), "{err}");
}

/// With noise off, adding the board changes colour and depth only where the
/// board and its post project: every other pixel of the default scene is
/// as before.
#[test]
fn the_board_changes_only_the_pixels_it_covers() {
    let board = MarkerBoard::bert();
    let mut without = sim_at(0.0, -20.0, false, false);
    let mut with = sim_at(0.0, -20.0, true, false);
    let camera_from_world = with.ground_truth().world_from_camera().inverse();
    let k = with.intrinsics();
    let hulls: Vec<Vec<DVec2>> = [Some(board.box_pose()), board.post_pose()]
        .into_iter()
        .flatten()
        .map(|(size, pose)| {
            box_corners(size, pose)
                .into_iter()
                .map(|p| project(&k, camera_from_world.transform_point3(p)))
                .collect()
        })
        .collect();
    assert_eq!(hulls.len(), 2, "the BERT board has a post");
    for _ in 0..2 {
        let (a, b) = (without.grab().unwrap(), with.grab().unwrap());
        let mut changed = 0;
        for v in 0..k.height {
            for u in 0..k.width {
                let colour_differs = a.colour.get_pixel(u, v) != b.colour.get_pixel(u, v);
                let depth_differs = a.depth.get(u, v) != b.depth.get(u, v);
                if colour_differs || depth_differs {
                    changed += 1;
                    let p = DVec2::new(u as f64, v as f64);
                    assert!(
                        hulls.iter().any(|h| in_convex_hull(h, p, 1.0)),
                        "pixel ({u}, {v}) changed outside the board's projection"
                    );
                }
            }
        }
        // The board is 270 x 205 mm at 0.95 m: about 149 x 113 px.
        assert!(changed > 15_000, "{changed} pixels changed");
    }
}

/// Paper and ink levels (green channel) of a tag, from the middle of its
/// top-left border cell and from the margin just outside the board.
fn levels(
    image: &amb_hw::image::RgbImage,
    k: &Intrinsics,
    cam: &DAffine3,
    b: &MarkerBoard,
) -> (f64, f64) {
    let cell = b.tag_size / 8.0;
    let sample = |p: DVec3| {
        let px = project(k, cam.transform_point3(p));
        image.get_pixel(px.x.round() as u32, px.y.round() as u32)[1] as f64
    };
    let c = b.tag_corners(0, 0)[0];
    let ink = sample(c + DVec3::new(0.5 * cell, -0.5 * cell, 0.0));
    let (w, h) = b.size();
    let paper = sample(DVec3::new(
        -0.5 * w + 0.4 * b.margin,
        0.5 * h - 0.4 * b.margin,
        0.0,
    ));
    (paper, ink)
}

/// With noise off, each tag's black square sits exactly where ground truth
/// projects it: along a column through the middle of a top or bottom edge
/// (and a row through a left or right edge), the summed ink fraction of the
/// pixels from the white border into the black one gives the edge's
/// position, which must match the projected edge within 0.02 px.
#[test]
fn tag_edges_are_where_ground_truth_projects_them() {
    let board = MarkerBoard::bert();
    let mut sim = sim_at(0.0, -20.0, true, false);
    let frame = sim.grab().unwrap();
    let k = sim.intrinsics();
    let cam = camera_from_board(&sim, &board);
    let (paper, ink) = levels(&frame.colour, &k, &cam, &board);
    assert!(paper > 150.0 && ink < 20.0, "paper {paper}, ink {ink}");
    let ink_fraction = |u: u32, v: u32| {
        let g = frame.colour.get_pixel(u, v)[1] as f64;
        ((paper - g) / (paper - ink)).clamp(0.0, 1.0)
    };
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for r in 0..board.rows {
        for c in 0..board.cols {
            let corners: Vec<DVec2> = board
                .tag_corners(r, c)
                .iter()
                .map(|&p| project(&k, cam.transform_point3(p)))
                .collect();
            let centre = project(&k, cam.transform_point3(board.tag_centre(r, c)));
            for e in 0..4 {
                let (a, b) = (corners[e], corners[(e + 1) % 4]);
                let horizontal = (b - a).x.abs() > (b - a).y.abs();
                let mid = 0.5 * (a + b);
                // Edge position along the scan line through the middle.
                let (scan, along) = if horizontal {
                    let u = mid.x.round();
                    (u, a.y + (b.y - a.y) * (u - a.x) / (b.x - a.x))
                } else {
                    let v = mid.y.round();
                    (v, a.x + (b.x - a.x) * (v - a.y) / (b.y - a.y))
                };
                // Scan from 2 px outside to 1.5 px inside (the black border
                // cell is 3.4 px wide).
                let inward = if horizontal {
                    (centre.y - along).signum()
                } else {
                    (centre.x - along).signum()
                };
                let (from, to) = if inward > 0.0 {
                    ((along - 2.0).floor(), (along + 1.5).ceil())
                } else {
                    ((along - 1.5).floor(), (along + 2.0).ceil())
                };
                let mut sum = 0.0;
                let mut t = from;
                while t <= to {
                    sum += if horizontal {
                        ink_fraction(scan as u32, t as u32)
                    } else {
                        ink_fraction(t as u32, scan as u32)
                    };
                    t += 1.0;
                }
                // Ink from the edge to the far end of the scan (inward +)
                // or from the near end to the edge (inward −).
                let found = if inward > 0.0 {
                    to + 0.5 - sum
                } else {
                    from - 0.5 + sum
                };
                worst = worst.max((found - along).abs());
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 48);
    assert!(worst < 0.02, "worst edge error {worst} px");
}

/// The board's depth: exact with noise off, within the sensor's noise and
/// quantisation with noise on.
#[test]
fn the_board_has_depth_at_its_distance() {
    let board = MarkerBoard::bert();
    for noise in [false, true] {
        let mut sim = sim_at(0.0, -20.0, true, noise);
        let frame = sim.grab().unwrap();
        let k = sim.intrinsics();
        let cam = camera_from_board(&sim, &board);
        let mut errors = Vec::new();
        for r in 0..board.rows {
            for c in 0..board.cols {
                let p = cam.transform_point3(board.tag_centre(r, c));
                let px = project(&k, p);
                let d = frame
                    .depth
                    .get(px.x.round() as u32, px.y.round() as u32)
                    .unwrap_or(0.0);
                assert!(d > 0.0, "no depth on tag ({r}, {c})");
                // The pixel centre is within half a pixel of the projection:
                // the plane's depth changes by < 0.3 mm over that.
                errors.push((d as f64 - p.z).abs());
            }
        }
        let worst = errors.iter().cloned().fold(0.0, f64::max);
        let limit = if noise { 0.010 } else { 0.0005 };
        assert!(worst < limit, "noise {noise}: worst depth error {worst} m");
        assert!((cam.translation.length() - 0.95).abs() < 0.005);
    }
}

/// What `MarkerBoard::bert` promises: centred and fully in view with tags
/// of 25+ px at pan 0°, tilt −20°, and fully in view over tilt [−36°, −4°]
/// and pan [−20°, 20°].
#[test]
fn the_bert_board_is_in_view_over_the_promised_neck_angles() {
    let board = MarkerBoard::bert();
    let poses = [
        (0.0, -20.0),
        (0.0, -36.0),
        (0.0, -30.0),
        (0.0, -10.0),
        (0.0, -4.0),
        (-20.0, -20.0),
        (20.0, -20.0),
        (-15.0, -30.0),
        (15.0, -10.0),
        (-15.0, -10.0),
        (15.0, -30.0),
    ];
    for (pan, tilt) in poses {
        let sim = sim_at(pan, tilt, false, false);
        let k = sim.intrinsics();
        let cam = camera_from_board(&sim, &board);
        let (w, h) = board.size();
        for (x, y) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = project(
                &k,
                cam.transform_point3(DVec3::new(0.5 * w * x, 0.5 * h * y, 0.0)),
            );
            assert!(
                k.contains(p.as_vec2()),
                "pan {pan}, tilt {tilt}: board corner at {p}"
            );
        }
        if (pan, tilt) == (0.0, -20.0) {
            let centre = project(&k, cam.translation);
            let principal = DVec2::new(k.cx as f64, k.cy as f64);
            assert!((centre - principal).length() < 2.0, "centre at {centre}");
            for r in 0..board.rows {
                for c in 0..board.cols {
                    let q: Vec<DVec2> = board
                        .tag_corners(r, c)
                        .iter()
                        .map(|&p| project(&k, cam.transform_point3(p)))
                        .collect();
                    for i in 0..4 {
                        let side = (q[(i + 1) % 4] - q[i]).length();
                        assert!(side > 25.0, "tag ({r}, {c}) side {side} px");
                    }
                }
            }
        }
    }
}
