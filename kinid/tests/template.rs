//! The centring's hand template on synthetic frames: a decoy that looks
//! exactly like the template but lies at the wall's depth.

use amb_hw::{DepthImage, Intrinsics, RgbdFrame, image::RgbImage};
use amb_kinid::servo::{CentringConfig, HandTemplate};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const W: u32 = 200;
const H: u32 = 150;
const WALL_M: f32 = 2.0;
const HAND_M: f32 = 0.8;

/// A textured wall at 2 m with a 24x24 px hand at 0.8 m whose top-left
/// corner is `hand`; the patch `decoy = (from, to)` of `copy` (colour
/// only) pasted at `to`, at the wall's depth.
fn frame(hand: (u32, u32), decoy: Option<(&RgbImage, [u32; 4], (u32, u32))>) -> RgbdFrame {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut colour = RgbImage::from_fn(W, H, |_, _| {
        let g: u8 = rng.random_range(60..200);
        amb_hw::image::Rgb([g, g, g])
    });
    let mut depth = vec![WALL_M; (W * H) as usize];
    if let Some((copy, [u0, v0, u1, v1], (x, y))) = decoy {
        for v in v0..v1 {
            for u in u0..u1 {
                colour.put_pixel(x + u - u0, y + v - v0, *copy.get_pixel(u, v));
            }
        }
    }
    for v in 0..24 {
        for u in 0..24 {
            // Grey with a gentle gradient and two dark bars: little texture.
            let g = if (8..12).contains(&u) || (15..18).contains(&v) {
                70
            } else {
                130 + (u + v) as u8 / 4
            };
            colour.put_pixel(hand.0 + u, hand.1 + v, amb_hw::image::Rgb([g, g, g]));
            depth[((hand.1 + v) * W + hand.0 + u) as usize] = HAND_M;
        }
    }
    RgbdFrame {
        depth: DepthImage::from_vec(W, H, depth).unwrap(),
        colour,
        intrinsics: Intrinsics {
            width: W,
            height: H,
            fx: 200.0,
            fy: 200.0,
            cx: 99.5,
            cy: 74.5,
        },
        timestamp: 0.0,
        sequence: 0,
    }
}

fn located(config: &CentringConfig) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let bbox = [40, 40, 84, 84];
    let first = frame((50, 50), None);
    let mut template = HandTemplate::new(&first, bbox, config).unwrap();
    let start = template.position();
    // The hand moves by (12, 6); an exact copy of the first frame's patch
    // (the hand and the wall around it) is painted on the wall 20 px to
    // the left of where the hand went.
    let moved = [start[0] + 12.0, start[1] + 6.0];
    let decoy_at = (40 + 12 - 20, 40 + 6);
    let second = frame((62, 56), Some((&first.colour, bbox, decoy_at)));
    let decoy = [start[0] + 12.0 - 20.0, start[1] + 6.0];
    let found = template.locate(&second, moved).unwrap();
    (found, moved, decoy)
}

#[test]
fn a_look_alike_at_the_wall_s_depth_is_not_the_hand() {
    let (found, hand, _) = located(&CentringConfig::default());
    let err = (found[0] - hand[0]).hypot(found[1] - hand[1]);
    assert!(err < 1.0, "found {found:?}, the hand is at {hand:?}");
}

#[test]
fn without_the_depth_test_the_look_alike_wins() {
    // The same scene with the depth test off: the decoy, an exact copy of
    // the template, scores higher than the hand (whose background moved),
    // which is what the test above guards against.
    let config = CentringConfig {
        max_depth_change_m: f32::INFINITY,
        ..CentringConfig::default()
    };
    let (found, _, decoy) = located(&config);
    let err = (found[0] - decoy[0]).hypot(found[1] - decoy[1]);
    assert!(err < 1.0, "found {found:?}, the decoy is at {decoy:?}");
}

#[test]
fn a_depth_test_that_is_not_positive_is_an_invalid_config() {
    let first = frame((50, 50), None);
    for bad in [0.0, -0.1, f32::NAN] {
        let config = CentringConfig {
            max_depth_change_m: bad,
            ..CentringConfig::default()
        };
        let err = HandTemplate::new(&first, [40, 40, 84, 84], &config).unwrap_err();
        assert!(
            matches!(err, amb_kinid::KinidError::InvalidConfig { .. }),
            "{bad}: {err}"
        );
    }
}
