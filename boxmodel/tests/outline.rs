//! The box outline from an image (6.4.4) on images rendered here: an
//! anti-aliased, noisy cross-shaped blank (like thesis Box B) seen by a
//! slightly tilted camera, and the inputs the thesis rejects.

use amb_boxmodel::BoxModelError;
use amb_boxmodel::model::{BoxModel, BoxModelConfig};
use amb_boxmodel::outline::{OutlineConfig, extract_outline};
use amb_hw::Intrinsics;
use glam::{DAffine3, DVec2, DVec3};
use image::{Rgb, RgbImage};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const TABLE: [f64; 3] = [45.0, 75.0, 55.0];
const CARD: [f64; 3] = [205.0, 170.0, 115.0];

/// A camera 0.65 m above the table, tilted by 3° about x.
fn camera_from_table() -> DAffine3 {
    DAffine3::from_translation(DVec3::new(0.01, -0.02, 0.65))
        * DAffine3::from_rotation_x(std::f64::consts::PI + 3f64.to_radians())
}

/// An irregular cross (m, table frame).
fn cross() -> Vec<DVec2> {
    [
        (-0.04, -0.15),
        (0.05, -0.15),
        (0.05, -0.05),
        (0.16, -0.05),
        (0.16, 0.04),
        (0.05, 0.04),
        (0.05, 0.13),
        (-0.04, 0.13),
        (-0.04, 0.04),
        (-0.12, 0.04),
        (-0.12, -0.05),
        (-0.04, -0.05),
    ]
    .iter()
    .map(|&(x, y)| DVec2::new(x, y))
    .collect()
}

fn inside(poly: &[DVec2], p: DVec2) -> bool {
    let n = poly.len();
    let mut c = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
            c = !c;
        }
    }
    c
}

/// Renders polygons (each with holes) on the table: 4x4 supersampled
/// coverage, Gaussian-ish noise of `noise` grey levels.
fn render(shapes: &[(Vec<DVec2>, Vec<Vec<DVec2>>)], noise: f64, seed: u64) -> RgbImage {
    let k = Intrinsics::kinect_v1();
    let table_from_camera = camera_from_table().inverse();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    RgbImage::from_fn(k.width, k.height, |u, v| {
        let mut covered = 0;
        for s in 0..16 {
            let (du, dv) = ((s % 4) as f64 + 0.5, (s / 4) as f64 + 0.5);
            let px = DVec2::new(u as f64 + du / 4.0, v as f64 + dv / 4.0);
            let ray = DVec3::new(
                (px.x - k.cx as f64) / k.fx as f64,
                (px.y - k.cy as f64) / k.fy as f64,
                1.0,
            );
            let o = table_from_camera.translation;
            let d = table_from_camera.transform_vector3(ray);
            let hit = o + (-o.z / d.z) * d;
            let p = DVec2::new(hit.x, hit.y);
            if shapes
                .iter()
                .any(|(outer, holes)| inside(outer, p) && !holes.iter().any(|h| inside(h, p)))
            {
                covered += 1;
            }
        }
        let f = covered as f64 / 16.0;
        let mut out = [0u8; 3];
        for c in 0..3 {
            // Sum of 4 uniforms: roughly Gaussian with std `noise`.
            let n: f64 = (0..4).map(|_| rng.random_range(-1.0..1.0)).sum::<f64>() * noise * 0.866;
            out[c] = (TABLE[c] * (1.0 - f) + CARD[c] * f + n).clamp(0.0, 255.0) as u8;
        }
        Rgb(out)
    })
}

fn area(p: &[DVec2]) -> f64 {
    let n = p.len();
    0.5 * (0..n).map(|i| p[i].perp_dot(p[(i + 1) % n])).sum::<f64>()
}

#[test]
fn a_noisy_tilted_view_of_a_cross_gives_its_twelve_corners_within_half_a_millimetre() {
    let truth = cross();
    let image = render(&[(truth.clone(), vec![])], 6.0, 1);
    let k = Intrinsics::kinect_v1();
    let outline = extract_outline(&image, &k, &camera_from_table(), &OutlineConfig::default())
        .expect("outline");
    assert_eq!(outline.polygon_m.len(), 12, "{:?}", outline.polygon_px);
    // Every true corner has a found vertex within 0.5 mm (1 px is 1.2 mm
    // here: the sides are placed to a fraction of a pixel).
    for c in &truth {
        let d = outline
            .polygon_m
            .iter()
            .map(|p| p.distance(*c))
            .fold(f64::INFINITY, f64::min);
        assert!(
            d < 0.0005,
            "corner {c} is {:.2} mm from the outline",
            d * 1e3
        );
    }
    let rel = (outline.area_m2 - area(&truth).abs()).abs() / area(&truth).abs();
    assert!(rel < 0.01, "area off by {:.2}%", rel * 100.0);
    // It makes a box model.
    let model = BoxModel::from_polygon(&outline.polygon_m, &BoxModelConfig::default()).unwrap();
    assert!(model.len() > 100);
}

#[test]
fn the_inputs_the_thesis_rejects_are_typed_errors() {
    let k = Intrinsics::kinect_v1();
    let pose = camera_from_table();
    let config = OutlineConfig::default();
    let square = |x: f64, y: f64, s: f64| {
        vec![
            DVec2::new(x, y),
            DVec2::new(x + s, y),
            DVec2::new(x + s, y + s),
            DVec2::new(x, y + s),
        ]
    };
    // A hole in the card.
    let holed = render(
        &[(square(-0.1, -0.1, 0.2), vec![square(-0.03, -0.03, 0.06)])],
        4.0,
        2,
    );
    assert!(matches!(
        extract_outline(&holed, &k, &pose, &config),
        Err(BoxModelError::OutlineHasHole { .. })
    ));
    // Two pieces of card.
    let two = render(
        &[
            (square(-0.15, -0.05, 0.08), vec![]),
            (square(0.05, -0.05, 0.08), vec![]),
        ],
        4.0,
        3,
    );
    assert!(matches!(
        extract_outline(&two, &k, &pose, &config),
        Err(BoxModelError::SeveralContours { count: 2, .. })
    ));
    // An empty table.
    let empty = render(&[], 4.0, 4);
    assert!(matches!(
        extract_outline(&empty, &k, &pose, &config),
        Err(BoxModelError::NoBoxFound { .. })
    ));
    // A box running off the image.
    let cut = render(&[(square(0.1, -0.1, 0.4), vec![])], 4.0, 5);
    assert!(matches!(
        extract_outline(&cut, &k, &pose, &config),
        Err(BoxModelError::OutlineTouchesBorder { .. })
    ));
    // No pixels, or not the camera's size.
    for image in [RgbImage::new(0, 0), RgbImage::new(320, 240)] {
        assert!(matches!(
            extract_outline(&image, &k, &pose, &config),
            Err(BoxModelError::EmptyImage { .. })
        ));
    }
    // A bad setting.
    let bad = OutlineConfig {
        simplify_px: f64::NAN,
        ..OutlineConfig::default()
    };
    assert!(matches!(
        extract_outline(&holed, &k, &pose, &bad),
        Err(BoxModelError::InvalidOutlineConfig {
            field: "simplify_px",
            ..
        })
    ));
}
