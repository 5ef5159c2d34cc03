//! PLY files of surfel models and clouds (via `ply-rs-bw`).
//!
//! One `vertex` element with the standard properties `x y z` (float,
//! metres), `nx ny nz` (float, unit normal), `red green blue` (uchar) and
//! the extra float property `radius` (metres, eq. 4.8); models also carry
//! the extra float property `confidence` (accumulated confidence c̄,
//! dimensionless; Keller et al. 2013 §4.2, see
//! [`SurfelModel::confidences`]). MeshLab, CloudCompare and Open3D load
//! such files as a point cloud with normals and colours (the extra
//! properties show up as scalar fields / custom attributes). Observation
//! counts, view cosines, colour views and merge indices are not stored: a
//! model read back starts with one observation per surfel, no known colour
//! view ([`crate::NO_VIEW`]), every surfel created at merge 0, and a merge
//! count of 0; files without `confidence` give confidence 1
//! (= observations).
//!
//! Writing supports binary little-endian and ASCII; reading accepts ASCII,
//! binary little- and big-endian, any numeric property types, and colours
//! stored as floats in [0, 1].

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

use glam::{Affine3A, Vec3};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{
    Addable, DefaultElement, ElementDef, Encoding, Ply, Property, PropertyDef, PropertyType,
    ScalarType,
};
use ply_rs_bw::writer::Writer;

use crate::surfel::point_surfel;
use crate::{OrganisedCloud, Surfel, SurfelError, SurfelModel};

/// Payload encoding of a written PLY file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyEncoding {
    /// `binary_little_endian 1.0` (compact; the default of most tools).
    BinaryLittleEndian,
    /// `ascii 1.0` (human-readable).
    Ascii,
}

const FLOATS: [&str; 7] = ["x", "y", "z", "nx", "ny", "nz", "radius"];

/// Name of the extra vertex property that holds a surfel's confidence.
const CONFIDENCE: &str = "confidence";

fn write_err(reason: impl ToString) -> SurfelError {
    SurfelError::Ply {
        operation: "write",
        reason: reason.to_string(),
    }
}

fn read_err(reason: impl ToString) -> SurfelError {
    SurfelError::Ply {
        operation: "read",
        reason: reason.to_string(),
    }
}

/// Writes `surfels`, each with its confidence when `confidences` is given
/// (then one per surfel, in order).
fn write_surfels<W: Write>(
    out: &mut W,
    surfels: impl Iterator<Item = Surfel>,
    confidences: Option<&[f32]>,
    encoding: PlyEncoding,
    comment: &str,
) -> Result<(), SurfelError> {
    let mut ply = Ply::<DefaultElement>::new();
    ply.header.encoding = match encoding {
        PlyEncoding::BinaryLittleEndian => Encoding::BinaryLittleEndian,
        PlyEncoding::Ascii => Encoding::Ascii,
    };
    ply.header.comments.push(comment.to_string());
    let mut vertex = ElementDef::new("vertex".to_string());
    let float = || PropertyType::Scalar(ScalarType::Float);
    let uchar = || PropertyType::Scalar(ScalarType::UChar);
    for name in ["x", "y", "z", "nx", "ny", "nz"] {
        vertex
            .properties
            .add(PropertyDef::new(name.to_string(), float()));
    }
    for name in ["red", "green", "blue"] {
        vertex
            .properties
            .add(PropertyDef::new(name.to_string(), uchar()));
    }
    vertex
        .properties
        .add(PropertyDef::new("radius".to_string(), float()));
    if confidences.is_some() {
        vertex
            .properties
            .add(PropertyDef::new(CONFIDENCE.to_string(), float()));
    }
    ply.header.elements.add(vertex);
    let mut payload = Vec::new();
    for (index, s) in surfels.enumerate() {
        let mut e = DefaultElement::new();
        let f = [
            s.position.x,
            s.position.y,
            s.position.z,
            s.normal.x,
            s.normal.y,
            s.normal.z,
        ];
        for (name, v) in ["x", "y", "z", "nx", "ny", "nz"].iter().zip(f) {
            e.insert((*name).to_string(), Property::Float(v));
        }
        for (name, c) in ["red", "green", "blue"].iter().zip(s.colour) {
            e.insert((*name).to_string(), Property::UChar(c));
        }
        e.insert("radius".to_string(), Property::Float(s.radius));
        if let Some(confidences) = confidences {
            let c = confidences
                .get(index)
                .copied()
                .ok_or_else(|| write_err(format!("surfel {index} has no confidence")))?;
            e.insert(CONFIDENCE.to_string(), Property::Float(c));
        }
        payload.push(e);
    }
    ply.payload.insert("vertex".to_string(), payload);
    let mut buffered = BufWriter::new(out);
    Writer::new()
        .write_ply(&mut buffered, &mut ply)
        .map_err(write_err)?;
    buffered.flush().map_err(write_err)?;
    Ok(())
}

/// Writes a surfel model (model frame) as PLY, with each surfel's
/// confidence as the extra float property `confidence`.
///
/// # Errors
/// [`SurfelError::Ply`] if writing fails.
pub fn write_model<W: Write>(
    out: &mut W,
    model: &SurfelModel,
    encoding: PlyEncoding,
) -> Result<(), SurfelError> {
    write_surfels(
        out,
        (0..model.len()).filter_map(|i| model.get(i)),
        Some(model.confidences()),
        encoding,
        "amb-surfel surfel model; radius in metres (thesis eq. 4.8); \
         confidence = accumulated observation weight (Keller et al. 2013)",
    )
}

/// Writes the valid points of a cloud (camera frame) as PLY, each with the
/// radius of eq. 4.8.
///
/// # Errors
/// [`SurfelError::Ply`] if writing fails.
pub fn write_cloud<W: Write>(
    out: &mut W,
    cloud: &OrganisedCloud,
    encoding: PlyEncoding,
) -> Result<(), SurfelError> {
    write_surfels(
        out,
        cloud
            .valid_indices()
            .map(|i| point_surfel(cloud, i, Affine3A::IDENTITY)),
        None,
        encoding,
        "amb-surfel point cloud (camera frame); radius in metres (thesis eq. 4.8)",
    )
}

/// Reads a PLY file with a `vertex` element as a surfel model.
///
/// `x y z nx ny nz radius` are required (any numeric type); `red green
/// blue` are optional (white when missing); `confidence` is optional (1,
/// one observation, when missing). Normals are normalised.
///
/// # Errors
/// [`SurfelError::Ply`] for a malformed file, a missing `vertex` element or
/// property, or a vertex with non-finite values, zero normal,
/// non-positive radius or negative confidence (the message names the
/// vertex).
pub fn read_model<R: Read>(input: &mut R) -> Result<SurfelModel, SurfelError> {
    let mut reader = BufReader::new(input);
    let ply = Parser::<DefaultElement>::new()
        .read_ply(&mut reader)
        .map_err(read_err)?;
    let Some(vertices) = ply.payload.get("vertex") else {
        return Err(read_err("no `vertex` element"));
    };
    let mut model = SurfelModel::new();
    for (index, e) in vertices.iter().enumerate() {
        let mut f = [0.0f32; 7];
        for (slot, name) in f.iter_mut().zip(FLOATS) {
            *slot = e
                .get(name)
                .and_then(Property::to_f32_lossy)
                .ok_or_else(|| {
                    read_err(format!("vertex {index}: missing numeric property `{name}`"))
                })?;
        }
        let mut colour = [255u8; 3];
        for (c, name) in colour.iter_mut().zip(["red", "green", "blue"]) {
            if let Some(v) = e.get(name).and_then(Property::to_u8_color_lossy) {
                *c = v;
            }
        }
        let confidence = match e.get(CONFIDENCE) {
            None => 1.0,
            Some(p) => p.to_f32_lossy().ok_or_else(|| {
                read_err(format!("vertex {index}: `{CONFIDENCE}` is not numeric"))
            })?,
        };
        let surfel = Surfel {
            position: Vec3::new(f[0], f[1], f[2]),
            normal: Vec3::new(f[3], f[4], f[5]),
            radius: f[6],
            colour,
            observations: 1,
            view_cos: 0.0,
        };
        model
            .try_push_with_confidence(surfel, confidence)
            .map_err(|err| read_err(format!("vertex {index}: {err}")))?;
    }
    Ok(model)
}

/// Writes a model to a file; see [`write_model`].
pub fn save_model(
    path: &Path,
    model: &SurfelModel,
    encoding: PlyEncoding,
) -> Result<(), SurfelError> {
    let mut file = File::create(path).map_err(|e| write_err(format!("{}: {e}", path.display())))?;
    write_model(&mut file, model, encoding)
}

/// Reads a model from a file; see [`read_model`].
pub fn load_model(path: &Path) -> Result<SurfelModel, SurfelError> {
    let mut file = File::open(path).map_err(|e| read_err(format!("{}: {e}", path.display())))?;
    read_model(&mut file)
}
