//! The table top measured by the depth camera (noise on), scored against
//! the simulator's true table (ground truth only scores).

use std::path::Path;

use amb_homing::support::{PlaneConfig, SupportPlane, fit_support_plane};
use amb_hw::{Actuators, DepthCamera};
use amb_kinid::robot::{command_all, settle};
use amb_sim::{Rig, Sim};
use glam::DVec3;

#[test]
fn the_table_plane_is_found_within_a_degree_and_a_centimetre() {
    let mut sim = Sim::new(Rig::default_rig(), Path::new(".")).unwrap();
    let mut q = sim.read_positions().unwrap().positions;
    q[sim.joint_index("neck_tilt").unwrap()] = 20f64.to_radians(); // looking down
    command_all(&mut sim, &q, 1.0).unwrap();
    let frame = settle(&mut sim, 600, "test").unwrap();
    let plane = fit_support_plane(&frame, &PlaneConfig::default()).unwrap();
    // The table top is the plane z = 0 of the URDF root, +z up.
    let world_table = SupportPlane {
        normal: DVec3::Z,
        offset: 0.0,
    };
    let camera_from_world = sim.ground_truth().world_from_camera().inverse();
    let truth = world_table.transformed(&camera_from_world);
    let angle = plane.normal.angle_between(truth.normal).to_degrees();
    let offset = (plane.offset - truth.offset).abs();
    eprintln!(
        "table: {angle:.3}° and {:.2} mm off ({plane:?} vs {truth:?}, frame at {:.2} s)",
        offset * 1000.0,
        frame.timestamp
    );
    assert!(angle < 1.0 && offset < 0.01, "{plane:?} vs {truth:?}");
    // Its camera-facing side is up: the camera is above it.
    assert!(plane.distance(DVec3::ZERO) > 0.3);
}

#[test]
fn a_frame_without_near_returns_is_refused() {
    let mut sim = Sim::new(Rig::default_rig(), Path::new(".")).unwrap();
    let frame = sim.grab().unwrap();
    let config = PlaneConfig {
        max_depth_m: 0.3,
        ..PlaneConfig::default()
    };
    assert!(fit_support_plane(&frame, &config).is_err());
}
