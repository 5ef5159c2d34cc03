//! PLY round trips and reading files written by other tools.

mod common;

use amb_surfel::{
    CloudConfig, FusionConfig, OrganisedCloud, PlyEncoding, SurfelError, SurfelModel, fuse,
    load_model, read_model, save_model, write_cloud, write_model,
};
use common::{frame_from, small_camera, sphere_depth};
use glam::{Affine3A, Vec3};

fn sphere_model() -> (OrganisedCloud, SurfelModel) {
    let k = small_camera();
    let cloud = OrganisedCloud::from_frame(
        &frame_from(k, sphere_depth(k, Vec3::new(0.0, 0.05, 0.9), 0.3)),
        &CloudConfig::default(),
        None,
    )
    .unwrap();
    let model = SurfelModel::from_cloud(&cloud, Affine3A::from_rotation_z(0.4)).unwrap();
    (cloud, model)
}

fn assert_same_surfels(a: &SurfelModel, b: &SurfelModel, tol: f32) {
    assert_eq!(a.len(), b.len());
    for i in 0..a.len() {
        let (x, y) = (a.get(i).unwrap(), b.get(i).unwrap());
        assert!((x.position - y.position).length() <= tol, "surfel {i}");
        assert!(
            (x.normal - y.normal).length() <= tol.max(1e-6),
            "surfel {i}"
        );
        assert!((x.radius - y.radius).abs() <= tol, "surfel {i}");
        assert_eq!(x.colour, y.colour, "surfel {i}");
    }
}

#[test]
fn binary_and_ascii_round_trips_keep_every_surfel() {
    let (_, model) = sphere_model();
    assert!(model.len() > 100);
    let mut binary = Vec::new();
    write_model(&mut binary, &model, PlyEncoding::BinaryLittleEndian).unwrap();
    let end = binary
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = String::from_utf8_lossy(&binary[..end]).to_string();
    assert!(
        header.starts_with("ply\nformat binary_little_endian 1.0\n"),
        "{header}"
    );
    for line in [
        "property float x\n",
        "property float nz\n",
        "property uchar red\n",
        "property float radius\n",
    ] {
        assert!(header.contains(line), "{line} missing in {header}");
    }
    assert_same_surfels(&read_model(&mut binary.as_slice()).unwrap(), &model, 0.0);

    let mut ascii = Vec::new();
    write_model(&mut ascii, &model, PlyEncoding::Ascii).unwrap();
    assert!(ascii.starts_with(b"ply\nformat ascii 1.0\n"));
    // ASCII prints shortest round-trip decimals.
    assert_same_surfels(&read_model(&mut ascii.as_slice()).unwrap(), &model, 1e-6);
}

#[test]
fn clouds_are_written_with_their_valid_points_and_radii() {
    let (cloud, _) = sphere_model();
    let mut bytes = Vec::new();
    write_cloud(&mut bytes, &cloud, PlyEncoding::BinaryLittleEndian).unwrap();
    let back = read_model(&mut bytes.as_slice()).unwrap();
    assert_eq!(back.len(), cloud.valid_count());
    for (j, i) in cloud.valid_indices().enumerate() {
        assert_eq!(back.positions()[j], cloud.points()[i]);
        assert_eq!(back.radii()[j], cloud.radii()[i]);
        assert_eq!(back.colours()[j], cloud.colours()[i]);
    }
}

#[test]
fn files_round_trip_through_the_file_system() {
    let (_, model) = sphere_model();
    let path = std::env::temp_dir().join(format!("amb_surfel_test_{}.ply", std::process::id()));
    save_model(&path, &model, PlyEncoding::BinaryLittleEndian).unwrap();
    let back = load_model(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_same_surfels(&back, &model, 0.0);
    assert!(matches!(
        load_model(&path),
        Err(SurfelError::Ply {
            operation: "read",
            ..
        })
    ));
}

#[test]
fn foreign_ascii_files_with_double_coordinates_and_float_colours_are_read() {
    let text = b"ply\nformat ascii 1.0\ncomment from another tool\nelement vertex 2\n\
property double x\nproperty double y\nproperty double z\n\
property float nx\nproperty float ny\nproperty float nz\n\
property float red\nproperty float green\nproperty float blue\nproperty float radius\n\
element face 0\nproperty list uchar int vertex_indices\nend_header\n\
0.5 -0.25 1.5 0 0 -2 1 0 0.5 0.003\n\
1 2 3 0 1 0 0 1 0 0.01\n";
    let model = read_model(&mut text.as_slice()).unwrap();
    assert_eq!(model.len(), 2);
    assert_eq!(model.positions()[0], Vec3::new(0.5, -0.25, 1.5));
    assert_eq!(model.normals()[0], Vec3::NEG_Z); // normalised
    assert_eq!(model.colours()[0][0], 255);
    assert_eq!(model.colours()[0][1], 0);
    assert_eq!(model.radii()[1], 0.01);
}

#[test]
fn files_without_radius_or_with_bad_values_are_typed_errors() {
    let no_radius = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
property float z\nproperty float nx\nproperty float ny\nproperty float nz\nend_header\n0 0 1 0 0 -1\n";
    let err = read_model(&mut no_radius.as_slice()).unwrap_err();
    assert!(err.to_string().contains("radius"), "{err}");
    let zero_normal =
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
property float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty float radius\n\
end_header\n0 0 1 0 0 0 0.01\n";
    let err = read_model(&mut zero_normal.as_slice()).unwrap_err();
    assert!(err.to_string().contains("vertex 0"), "{err}");
    assert!(matches!(
        read_model(&mut b"not a ply file".as_slice()),
        Err(SurfelError::Ply {
            operation: "read",
            ..
        })
    ));
}

/// A model built by the confidence rules: every surfel's confidence is the
/// weight of its observation, different across the image.
fn confident_sphere_model() -> SurfelModel {
    let (cloud, _) = sphere_model();
    let mut model = SurfelModel::new();
    let pose = Affine3A::from_rotation_z(-0.4);
    fuse(&mut model, &cloud, pose, &FusionConfig::confidence()).unwrap();
    fuse(&mut model, &cloud, pose, &FusionConfig::confidence()).unwrap();
    model
}

#[test]
fn confidence_round_trips_as_an_extra_vertex_property() {
    let model = confident_sphere_model();
    assert!(model.len() > 100);
    let c = model.confidences();
    assert!(c.iter().all(|&c| c > 0.0 && c <= 2.0));
    assert!(c.iter().any(|&x| (x - c[0]).abs() > 0.01)); // not all alike
    for encoding in [PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii] {
        let mut bytes = Vec::new();
        write_model(&mut bytes, &model, encoding).unwrap();
        let end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap();
        let header = String::from_utf8_lossy(&bytes[..end]).to_string();
        // The standard properties come first; confidence is one extra float.
        assert!(
            header.contains("property float radius\nproperty float confidence\n"),
            "{header}"
        );
        let back = read_model(&mut bytes.as_slice()).unwrap();
        let tol = if encoding == PlyEncoding::Ascii {
            1e-6
        } else {
            0.0
        };
        assert_same_surfels(&back, &model, tol);
        for (a, b) in back.confidences().iter().zip(model.confidences()) {
            assert!((a - b).abs() <= tol, "{a} vs {b}");
        }
        // Merge history is not stored: the model restarts its clock.
        assert_eq!(back.merge_count(), 0);
        assert!(back.created_at().iter().all(|&t| t == 0));
    }
}

#[test]
fn files_without_confidence_load_with_one_observation_each() {
    // Clouds are written without confidence ...
    let (cloud, _) = sphere_model();
    let mut bytes = Vec::new();
    write_cloud(&mut bytes, &cloud, PlyEncoding::Ascii).unwrap();
    assert!(!String::from_utf8_lossy(&bytes).contains("confidence"));
    let back = read_model(&mut bytes.as_slice()).unwrap();
    assert_eq!(back.len(), cloud.valid_count());
    // ... and read back with confidence = observations = 1.
    assert!(back.confidences().iter().all(|&c| c == 1.0));
    assert!(back.observations().iter().all(|&o| o == 1));
}

#[test]
fn negative_or_non_numeric_confidence_is_a_typed_error() {
    let header = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
property float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty float radius\n\
property float confidence\nend_header\n";
    let file = format!("{header}0 0 1 0 0 -1 0.01 3.5\n0 0 1 0 0 -1 0.01 -1\n");
    let err = read_model(&mut file.as_bytes()).unwrap_err();
    assert!(matches!(
        err,
        SurfelError::Ply {
            operation: "read",
            ..
        }
    ));
    let text = err.to_string();
    assert!(
        text.contains("vertex 1") && text.contains("confidence"),
        "{text}"
    );
    let good = format!("{header}0 0 1 0 0 -1 0.01 3.5\n0 0 1 0 0 -1 0.01 0\n");
    let model = read_model(&mut good.as_bytes()).unwrap();
    assert_eq!(model.confidences(), &[3.5, 0.0]);
    // A list is not a number.
    let list = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
property float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty float radius\n\
property list uchar float confidence\nend_header\n0 0 1 0 0 -1 0.01 2 1 1\n";
    let err = read_model(&mut list.as_bytes()).unwrap_err();
    assert!(err.to_string().contains("confidence"), "{err}");
}
