//! Robots and rigs from files: meshes in STL, OBJ and Collada, `package://`
//! paths, and typed errors that name what is wrong.

mod common;

use std::path::Path;

use amb_hw::DepthCamera;
use amb_sim::robot::RobotModel;
use amb_sim::{Rig, Sim, SimError};

/// A unit cube as ASCII STL (12 facets).
fn cube_stl() -> String {
    let v = |x: f32, y: f32, z: f32| format!("      vertex {x} {y} {z}\n");
    let quads = [
        [(0., 0., 0.), (0., 1., 0.), (1., 1., 0.), (1., 0., 0.)],
        [(0., 0., 1.), (1., 0., 1.), (1., 1., 1.), (0., 1., 1.)],
        [(0., 0., 0.), (1., 0., 0.), (1., 0., 1.), (0., 0., 1.)],
        [(0., 1., 0.), (0., 1., 1.), (1., 1., 1.), (1., 1., 0.)],
        [(0., 0., 0.), (0., 0., 1.), (0., 1., 1.), (0., 1., 0.)],
        [(1., 0., 0.), (1., 1., 0.), (1., 1., 1.), (1., 0., 1.)],
    ];
    let mut s = String::from("solid cube\n");
    for q in quads {
        for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            s.push_str("  facet normal 0 0 0\n    outer loop\n");
            for (x, y, z) in tri {
                s.push_str(&v(x, y, z));
            }
            s.push_str("    endloop\n  endfacet\n");
        }
    }
    s.push_str("endsolid cube\n");
    s
}

/// A unit cube as Wavefront OBJ.
const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n";

fn mesh_urdf(filename: &str) -> String {
    format!(
        r#"<robot name="meshy">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="hand"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="hand">
    <visual><origin xyz="0.5 0 0"/><geometry><mesh filename="{filename}" scale="0.1 0.1 0.1"/></geometry></visual>
  </link>
</robot>"#
    )
}

fn check_cube(robot: &RobotModel) {
    let hand = &robot.links[robot.link_index("hand").unwrap()];
    let mesh = &hand.visuals[0].mesh;
    assert_eq!(mesh.triangles.len(), 12);
    assert!((mesh.area() - 0.06).abs() < 1e-6, "area {}", mesh.area()); // 6 faces of 0.1 m
    assert_eq!(hand.colliders.len(), 1, "collision hull from the visual");
}

#[test]
fn urdf_with_stl_mesh_loads() {
    let dir = common::temp_dir("stl");
    std::fs::write(dir.join("cube.stl"), cube_stl()).unwrap();
    std::fs::write(dir.join("r.urdf"), mesh_urdf("cube.stl")).unwrap();
    check_cube(&RobotModel::from_urdf_file(&dir.join("r.urdf"), &[]).unwrap());
}

#[test]
fn urdf_with_obj_mesh_loads() {
    let dir = common::temp_dir("obj");
    std::fs::write(dir.join("cube.obj"), CUBE_OBJ).unwrap();
    std::fs::write(dir.join("r.urdf"), mesh_urdf("cube.obj")).unwrap();
    check_cube(&RobotModel::from_urdf_file(&dir.join("r.urdf"), &[]).unwrap());
}

#[test]
fn package_paths_resolve_through_the_search_path() {
    let dir = common::temp_dir("package");
    let meshes = dir.join("ws/src/my_robot_description/meshes");
    std::fs::create_dir_all(&meshes).unwrap();
    std::fs::write(meshes.join("cube.stl"), cube_stl()).unwrap();
    std::fs::write(
        dir.join("r.urdf"),
        mesh_urdf("package://my_robot_description/meshes/cube.stl"),
    )
    .unwrap();
    let found = RobotModel::from_urdf_file(&dir.join("r.urdf"), &[dir.join("ws/src")]).unwrap();
    check_cube(&found);
    let err = RobotModel::from_urdf_file(&dir.join("r.urdf"), &[]).unwrap_err();
    assert!(matches!(err, SimError::Mesh { .. }), "{err}");
    assert!(err.to_string().contains("my_robot_description"), "{err}");
}

#[test]
fn a_rig_with_a_mesh_robot_renders_it() {
    let dir = common::temp_dir("mesh-rig");
    std::fs::write(dir.join("cube.stl"), cube_stl()).unwrap();
    std::fs::write(dir.join("r.urdf"), mesh_urdf("cube.stl")).unwrap();
    let rig = r#"
urdf = "r.urdf"
hand_link = "hand"
[camera]
link = "world"
xyz = [0.55, 0.05, 1.0]
rpy_deg = [180.0, 0.0, -90.0]
[[joints]]
name = "j1"
[scene]
distractor = false
wall_distance = 3.0
"#;
    std::fs::write(dir.join("rig.toml"), rig).unwrap();
    let mut sim = Sim::from_rig_file(&dir.join("rig.toml")).unwrap();
    let f = sim.grab().unwrap();
    // Looking straight down from 1 m at the 10 cm cube whose top is at 0.1 m.
    let z = f.depth.get(320, 240).expect("the cube is under the camera");
    assert!((z - 0.9).abs() < 0.01, "depth {z}");
}

#[test]
fn malformed_urdf_names_the_file() {
    let dir = common::temp_dir("bad-urdf");
    let path = dir.join("broken.urdf");
    std::fs::write(&path, "<robot name='x'><link name='a'></robot>").unwrap();
    let err = RobotModel::from_urdf_file(&path, &[]).unwrap_err();
    assert!(matches!(err, SimError::Urdf { .. }), "{err}");
    assert!(err.to_string().contains("broken.urdf"), "{err}");
    // A joint whose child link does not exist names the joint and the link.
    std::fs::write(
        &path,
        r#"<robot name="x"><link name="a"/>
        <joint name="j" type="revolute"><parent link="a"/><child link="ghost"/>
        <limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#,
    )
    .unwrap();
    let err = RobotModel::from_urdf_file(&path, &[])
        .unwrap_err()
        .to_string();
    assert!(err.contains("\"j\"") && err.contains("ghost"), "{err}");
}

#[test]
fn missing_mesh_names_the_path() {
    let dir = common::temp_dir("missing-mesh");
    std::fs::write(dir.join("r.urdf"), mesh_urdf("meshes/hand.dae")).unwrap();
    let err = RobotModel::from_urdf_file(&dir.join("r.urdf"), &[]).unwrap_err();
    assert!(matches!(err, SimError::Mesh { .. }), "{err}");
    assert!(err.to_string().contains("meshes/hand.dae"), "{err}");
}

#[test]
fn malformed_rig_names_the_file_and_field() {
    let file = Path::new("my_rig.toml");
    // Unknown field.
    let text = amb_sim::DEFAULT_RIG.replace("frame_rate_hz = 30.0", "frame_rate = 30.0");
    let err = Rig::from_toml_str(&text, file).unwrap_err().to_string();
    assert!(
        err.contains("my_rig.toml") && err.contains("frame_rate"),
        "{err}"
    );
    // Wrong type.
    let text = amb_sim::DEFAULT_RIG.replace("frame_rate_hz = 30.0", "frame_rate_hz = \"fast\"");
    let err = Rig::from_toml_str(&text, file).unwrap_err().to_string();
    assert!(err.contains("frame_rate_hz"), "{err}");
    // Values TOML cannot check.
    let text = amb_sim::DEFAULT_RIG.replace("frame_rate_hz = 30.0", "frame_rate_hz = -1.0");
    let err = Rig::from_toml_str(&text, file).unwrap_err().to_string();
    assert!(err.contains("frame_rate_hz"), "{err}");
    // A joint the URDF does not have names its index in the list.
    let mut rig = Rig::default_rig();
    rig.joints[3].name = "r_shoulder_twist".into();
    let err = Sim::new(rig, Path::new(".")).unwrap_err().to_string();
    assert!(
        err.contains("joints[3].name") && err.contains("r_shoulder_twist"),
        "{err}"
    );
    // A power-on position outside the URDF limits.
    let mut rig = Rig::default_rig();
    rig.joints[8].power_on_deg = 75.0;
    let err = Sim::new(rig, Path::new(".")).unwrap_err().to_string();
    assert!(err.contains("joints[8].power_on_deg"), "{err}");
    // An unknown hand link.
    let mut rig = Rig::default_rig();
    rig.hand_link = "claw".into();
    let err = Sim::new(rig, Path::new(".")).unwrap_err().to_string();
    assert!(err.contains("hand_link") && err.contains("claw"), "{err}");
}

#[test]
fn rig_file_errors_name_that_file() {
    let dir = common::temp_dir("bad-rig-file");
    std::fs::write(dir.join("one.urdf"), common::ONE_JOINT_URDF).unwrap();
    let text = common::plane_rig_toml("one.urdf", 1.0).replace("name = \"j1\"", "name = \"j9\"");
    std::fs::write(dir.join("bad_rig.toml"), text).unwrap();
    let err = Sim::from_rig_file(&dir.join("bad_rig.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bad_rig.toml") && err.contains("joints[0].name") && err.contains("j9"),
        "{err}"
    );
    let err = Sim::from_rig_file(&dir.join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.toml"), "{err}");
}

/// A unit cube as a minimal Collada 1.4 document.
const CUBE_DAE: &str = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="cube" name="cube">
      <mesh>
        <source id="cube-pos">
          <float_array id="cube-pos-array" count="24">0 0 0 1 0 0 1 1 0 0 1 0 0 0 1 1 0 1 1 1 1 0 1 1</float_array>
          <technique_common>
            <accessor source="#cube-pos-array" count="8" stride="3">
              <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="cube-vtx"><input semantic="POSITION" source="#cube-pos"/></vertices>
        <triangles count="12">
          <input semantic="VERTEX" source="#cube-vtx" offset="0"/>
          <p>0 3 2 0 2 1 4 5 6 4 6 7 0 1 5 0 5 4 3 7 6 3 6 2 0 4 7 0 7 3 1 2 6 1 6 5</p>
        </triangles>
      </mesh>
    </geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene">
      <node id="node"><instance_geometry url="#cube"/></node>
    </visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##;

#[test]
fn urdf_with_collada_mesh_loads() {
    let dir = common::temp_dir("dae");
    std::fs::write(dir.join("cube.dae"), CUBE_DAE).unwrap();
    std::fs::write(dir.join("r.urdf"), mesh_urdf("cube.dae")).unwrap();
    check_cube(&RobotModel::from_urdf_file(&dir.join("r.urdf"), &[]).unwrap());
}

#[test]
fn the_arm7_rig_loads_its_package_meshes_and_sees_its_tool() {
    // hw/sim/assets/arm7: a 7-DOF arm from STL meshes behind package://
    // paths, with a camera fixed in the world (written by make_arm7.py).
    let rig = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/arm7/rig.toml");
    let mut sim = Sim::from_rig_file(&rig).unwrap();
    let frame = sim.grab().unwrap();
    let gt = sim.ground_truth();
    let robot = gt.robot();
    assert_eq!(robot.joints.iter().filter(|j| j.is_movable()).count(), 7);
    assert!(
        robot
            .links
            .iter()
            .all(|l| l.visuals.len() == 1 && l.colliders.len() == 1)
    );
    let tool = gt
        .camera_from_hand()
        .transform_point3(glam::DVec3::new(0.0, 0.0, 0.08));
    let z = common::depth_where_projected(&frame, tool).expect("valid depth on the tool");
    assert!(
        (z as f64 - tool.z).abs() < 0.06,
        "depth {z} vs tool {}",
        tool.z
    );
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}
