//! Helpers shared by the integration tests: small robots and rigs written to
//! a temporary folder.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use amb_sim::{Noise, Rig, Sim};

/// A fresh temporary folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("amb-sim-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// A one-joint robot: a base plate and an arm link rotating about z.
pub const ONE_JOINT_URDF: &str = r#"<?xml version="1.0"?>
<robot name="one">
  <link name="base"><visual><origin xyz="0 0 -0.05"/><geometry><box size="0.1 0.1 0.02"/></geometry></visual></link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="1" velocity="2.0"/>
  </joint>
  <link name="arm"><visual><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.03 0.03"/></geometry></visual></link>
</robot>
"#;

/// Rig TOML for [`ONE_JOINT_URDF`] with a camera fixed in the world 3 m
/// above the robot (which is thus out of view) looking along +x, and a large
/// plate whose front face is the plane x = `plane_x` (a fronto-parallel
/// plane at depth `plane_x`).
pub fn plane_rig_toml(urdf_file: &str, plane_x: f64) -> String {
    format!(
        r#"
name = "plane"
urdf = "{urdf_file}"
hand_link = "arm"
[camera]
link = "world"
xyz = [0.0, 0.0, 3.0]
rpy_deg = [-90.0, 0.0, -90.0]
[[joints]]
name = "j1"
[scene]
distractor = false
[[scene.objects]]
size = [0.01, 6.0, 6.0]
xyz = [{}, 0.0, 3.0]
"#,
        plane_x + 0.005
    )
}

/// A simulator looking at a fronto-parallel plane at `depth` metres, with the
/// given noise.
pub fn plane_sim(name: &str, depth: f64, noise: Noise) -> Sim {
    let dir = temp_dir(name);
    std::fs::write(dir.join("one.urdf"), ONE_JOINT_URDF).expect("write urdf");
    let mut rig =
        Rig::from_toml_str(&plane_rig_toml("one.urdf", depth), Path::new("rig.toml")).expect("rig");
    rig.scene.wall_distance = None;
    rig.scene.floor_height = None;
    rig.noise = noise;
    Sim::new(rig, &dir).expect("sim")
}

/// The default rig with every noise source off.
pub fn quiet_default() -> Sim {
    let mut rig = Rig::default_rig();
    rig.noise = Noise::off();
    rig.scene.distractor = false;
    Sim::new(rig, Path::new(".")).expect("default rig")
}

/// Steps until the actuators settle (at most `max` frames).
pub fn settle(sim: &mut Sim, max: usize) -> usize {
    use amb_hw::Actuators;
    for i in 0..max {
        if sim.is_settled().expect("settled") {
            return i;
        }
        sim.step();
    }
    max
}

/// Projects `point` (camera frame, metres) into `frame`, checks that it lands
/// inside the image, and returns the measured depth at that pixel (`None`
/// where the pixel has no return).
pub fn depth_where_projected(frame: &amb_hw::RgbdFrame, point: glam::DVec3) -> Option<f32> {
    let px = frame
        .intrinsics
        .project(point.as_vec3())
        .expect("point in front of the camera");
    assert!(
        frame.intrinsics.contains(px),
        "{point} projects to {px}, outside the image"
    );
    frame.depth.get(px.x as u32, px.y as u32)
}
