//! Asset export: glTF 2.0 binary (GLB), Wavefront OBJ (+ MTL) and binary
//! PLY. Each writes atomically; the format follows the path's extension.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{bail, Result};
use serde_json::json;

use super::Mesh;
use crate::fsio::write_atomic;

/// Checks that `path` names a mesh format (before any work is done).
pub fn check_extension(path: &Path) -> Result<()> {
    let ext = extension(path);
    if !matches!(ext.as_str(), "glb" | "obj" | "ply") {
        bail!(
            "{}: unknown mesh format `.{ext}` (use .glb, .obj or .ply)",
            path.display()
        );
    }
    Ok(())
}

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Writes `mesh` to `path` as GLB, OBJ or PLY by extension.
pub fn write_mesh(path: &Path, mesh: &Mesh) -> Result<()> {
    // An empty scene is no asset: glTF validators reject a node without a
    // mesh, and an OBJ or PLY of nothing would only look like success.
    if mesh.parts.iter().all(|p| p.triangles.is_empty()) {
        bail!("{}: the mesh has no triangle, so no asset is written", path.display());
    }
    let ext = extension(path);
    match ext.as_str() {
        "glb" => write_atomic(path, &glb(mesh)),
        "obj" => {
            let mtl = path.with_extension("mtl");
            let mtl_name = mtl.file_name().and_then(|n| n.to_str()).unwrap_or("materials.mtl");
            write_atomic(&mtl, mtl_text(mesh).as_bytes())?;
            write_atomic(path, obj_text(mesh, mtl_name).as_bytes())
        }
        "ply" => write_atomic(path, &ply(mesh)),
        _ => bail!(
            "{}: unknown mesh format `.{ext}` (use .glb, .obj or .ply)",
            path.display()
        ),
    }
}

fn pad4(buf: &mut Vec<u8>, byte: u8) {
    while !buf.len().is_multiple_of(4) {
        buf.push(byte);
    }
}

/// The GLB bytes: one mesh with a primitive per part (positions, unit
/// normals, u32 indices) and a PBR material per part.
pub fn glb(mesh: &Mesh) -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    let (mut views, mut accessors, mut primitives, mut materials) = (vec![], vec![], vec![], vec![]);
    for part in mesh.parts.iter().filter(|p| !p.triangles.is_empty()) {
        let normals = part.normals();
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        let pos_off = bin.len();
        for p in &part.positions {
            for (k, v) in p.to_array().iter().enumerate() {
                lo[k] = lo[k].min(*v);
                hi[k] = hi[k].max(*v);
                bin.extend_from_slice(&v.to_le_bytes());
            }
        }
        let nrm_off = bin.len();
        for n in &normals {
            for v in n.to_array() {
                bin.extend_from_slice(&v.to_le_bytes());
            }
        }
        let idx_off = bin.len();
        for t in &part.triangles {
            for i in t {
                bin.extend_from_slice(&i.to_le_bytes());
            }
        }
        let nv = part.positions.len();
        let v0 = views.len();
        views.push(json!({"buffer": 0, "byteOffset": pos_off, "byteLength": nv * 12, "target": 34962}));
        views.push(json!({"buffer": 0, "byteOffset": nrm_off, "byteLength": nv * 12, "target": 34962}));
        views.push(
            json!({"buffer": 0, "byteOffset": idx_off, "byteLength": part.triangles.len() * 12, "target": 34963}),
        );
        let a0 = accessors.len();
        accessors
            .push(json!({"bufferView": v0, "componentType": 5126, "count": nv, "type": "VEC3", "min": lo, "max": hi}));
        accessors.push(json!({"bufferView": v0 + 1, "componentType": 5126, "count": nv, "type": "VEC3"}));
        accessors.push(
            json!({"bufferView": v0 + 2, "componentType": 5125, "count": part.triangles.len() * 3, "type": "SCALAR"}),
        );
        let c = part.material.base_color();
        materials.push(json!({
            "name": part.material.name(),
            "pbrMetallicRoughness": {"baseColorFactor": [c[0], c[1], c[2], 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.85},
        }));
        primitives.push(json!({
            "attributes": {"POSITION": a0, "NORMAL": a0 + 1},
            "indices": a0 + 2,
            "material": materials.len() - 1,
            "mode": 4,
        }));
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": concat!("procgen3d ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "asset"}],
        "meshes": [{"primitives": primitives, "name": "asset"}],
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    if mesh.triangle_count() == 0 {
        // glTF forbids empty meshes and buffers: an empty asset is just a scene.
        doc = json!({"asset": doc["asset"].clone(), "scene": 0, "scenes": [{"nodes": []}]});
    }
    let mut json_bytes = serde_json::to_vec(&doc).unwrap_or_default();
    pad4(&mut json_bytes, b' ');
    pad4(&mut bin, 0);
    let has_bin = mesh.triangle_count() > 0;
    let total = 12 + 8 + json_bytes.len() + if has_bin { 8 + bin.len() } else { 0 };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    if has_bin {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
    }
    out
}

fn mtl_text(mesh: &Mesh) -> String {
    let mut s = String::from("# procgen3d materials\n");
    for part in &mesh.parts {
        let c = part.material.base_color();
        let _ = writeln!(
            s,
            "newmtl {}\nKd {} {} {}\nKa 0 0 0\nKs 0 0 0\n",
            part.material.name(),
            c[0],
            c[1],
            c[2]
        );
    }
    s
}

fn obj_text(mesh: &Mesh, mtl_name: &str) -> String {
    let mut s = format!("# procgen3d asset\nmtllib {mtl_name}\n");
    let mut base = 1usize;
    for part in &mesh.parts {
        let _ = writeln!(s, "o {}\nusemtl {}", part.material.name(), part.material.name());
        for p in &part.positions {
            let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
        }
        for n in part.normals() {
            let _ = writeln!(s, "vn {} {} {}", n.x, n.y, n.z);
        }
        for t in &part.triangles {
            let [a, b, c] = t.map(|i| i as usize + base);
            let _ = writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}");
        }
        base += part.positions.len();
    }
    s
}

/// Binary little-endian PLY with normals and per-vertex material colours.
pub fn ply(mesh: &Mesh) -> Vec<u8> {
    let nv: usize = mesh.parts.iter().map(|p| p.positions.len()).sum();
    let nf = mesh.triangle_count();
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment procgen3d asset\nelement vertex {nv}\n\
         property float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         element face {nf}\nproperty list uchar uint vertex_indices\nend_header\n"
    );
    let mut out = header.into_bytes();
    for part in &mesh.parts {
        let c = part
            .material
            .base_color()
            .map(|v| (v.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0).round() as u8);
        for (p, n) in part.positions.iter().zip(part.normals()) {
            for v in p.to_array().into_iter().chain(n.to_array()) {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&c);
        }
    }
    let mut base = 0u32;
    for part in &mesh.parts {
        for t in &part.triangles {
            out.push(3);
            for i in t {
                out.extend_from_slice(&(i + base).to_le_bytes());
            }
        }
        base += part.positions.len() as u32;
    }
    out
}
