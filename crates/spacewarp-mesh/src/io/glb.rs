//! glTF 2.0 binary (GLB). Reading goes through the `gltf` crate: every triangle
//! primitive of every mesh of the default scene, with its node's world transform.
//! Writing builds one mesh of one primitive: POSITION and NORMAL in f32 (as the
//! specification requires) and u32 indices.

use super::Fault;
use crate::Mesh;
use glam::{DMat4, DVec3};

/// Every accessor a mesh primitive's attributes or indices name exists: the
/// gltf crate's own validation indexes them without checking (a panic that
/// fuzzing found), so this runs first, on the unvalidated document.
fn check_accessor_indices(bytes: &[u8]) -> Result<(), Fault> {
    let Ok(gltf) = gltf::Gltf::from_slice_without_validation(bytes) else {
        return Ok(()); // the import below reports what is wrong
    };
    let root = gltf.document.as_json();
    let n = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let named = prim.attributes.values().map(|i| i.value()).chain(prim.indices.map(|i| i.value()));
            if let Some(bad) = named.into_iter().find(|&i| i >= n) {
                return Err(Fault::file(format!(
                    "invalid glTF: mesh {m}, primitive {p} names accessor {bad}, but there are {n}"
                )));
            }
        }
    }
    Ok(())
}

pub(crate) fn read(bytes: &[u8]) -> Result<Mesh, Fault> {
    check_accessor_indices(bytes)?;
    // The gltf crate's validation can panic on inconsistent documents (an index
    // into an empty accessor list, found by fuzzing): such a file is invalid.
    // Only the document and its buffers: images are not read (the crate's
    // image import unwraps fields a hostile file leaves out, found by fuzzing).
    let imported = std::panic::catch_unwind(|| {
        let gltf = gltf::Gltf::from_slice(bytes)?;
        let buffers = gltf::import_buffers(&gltf.document, None, gltf.blob)?;
        Ok::<_, gltf::Error>((gltf.document, buffers))
    })
    .map_err(|_| Fault::file("invalid glTF: the document refers to parts it does not have"))?;
    // The crate's validation errors say "invalid glTF" themselves.
    let (doc, buffers) = imported.map_err(|e| match e {
        gltf::Error::Validation(_) => Fault::file(e.to_string().trim_end_matches([';', ' ']).to_string()),
        _ => Fault::file(format!("invalid glTF: {e}")),
    })?;
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut all_normals = true;
    let mut faces = Vec::new();
    let mut points_only = true;
    let mut visit: Vec<(gltf::Node, DMat4)> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().map(|n| (n, DMat4::IDENTITY)).collect(),
        None => doc.nodes().map(|n| (n, DMat4::IDENTITY)).collect(),
    };
    while let Some((node, parent)) = visit.pop() {
        let m = parent * DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        for child in node.children() {
            visit.push((child, m));
        }
        let Some(mesh) = node.mesh() else { continue };
        let normal_matrix = glam::DMat3::from_mat4(m).inverse().transpose();
        for prim in mesh.primitives() {
            let mode = prim.mode();
            if !matches!(mode, gltf::mesh::Mode::Triangles | gltf::mesh::Mode::Points) {
                continue;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let Some(ps) = reader.read_positions() else {
                continue;
            };
            let base = positions.len() as u32;
            let start = positions.len();
            positions
                .extend(ps.map(|p| m.transform_point3(DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))));
            let count = positions.len() - start;
            match reader.read_normals() {
                Some(ns) => normals
                    .extend(ns.map(|n| normal_matrix * DVec3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2])))),
                None => all_normals = false,
            }
            if mode == gltf::mesh::Mode::Triangles {
                points_only = false;
                // Indices must be unsigned integers: the gltf crate reaches
                // `unreachable!` on others (fuzzing found it).
                if let Some(a) = prim.indices() {
                    use gltf::accessor::DataType;
                    if !matches!(a.data_type(), DataType::U8 | DataType::U16 | DataType::U32)
                        || a.dimensions() != gltf::accessor::Dimensions::Scalar
                    {
                        return Err(Fault::file(format!(
                            "invalid glTF: mesh {}'s indices are {:?} {:?}, not unsigned integer scalars",
                            mesh.index(),
                            a.data_type(),
                            a.dimensions()
                        )));
                    }
                }
                let idx: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..count as u32).collect(),
                };
                if idx.len() % 3 != 0 {
                    return Err(Fault::file(format!(
                        "mesh {} has {} indices, not a multiple of 3",
                        mesh.index(),
                        idx.len()
                    )));
                }
                for t in idx.chunks(3) {
                    faces.push([base + t[0], base + t[1], base + t[2]]);
                }
            }
        }
    }
    if positions.is_empty() {
        return Err(Fault::file("no mesh with positions in the file"));
    }
    let _ = points_only;
    let mesh = Mesh::new(positions, faces).map_err(|e| Fault::file(e.to_string()))?;
    if all_normals && normals.len() == mesh.vertex_count() {
        return mesh.with_normals(normals).map_err(|e| Fault::file(e.to_string()));
    }
    Ok(mesh)
}

pub(crate) fn write(mesh: &Mesh) -> Result<Vec<u8>, String> {
    let n = mesh.vertex_count();
    let mut bin: Vec<u8> = Vec::with_capacity(n * 24 + mesh.faces().len() * 12);
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for p in mesh.positions() {
        for (k, c) in p.to_array().into_iter().enumerate() {
            let c = c as f32;
            lo[k] = lo[k].min(c);
            hi[k] = hi[k].max(c);
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let pos_len = bin.len();
    if let Some(normals) = mesh.normals() {
        for v in normals {
            for c in v.to_array() {
                bin.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
    }
    let normal_len = bin.len() - pos_len;
    for f in mesh.faces() {
        for i in f {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let index_len = bin.len() - pos_len - normal_len;
    let mut views = vec![serde_json::json!({ "buffer": 0, "byteOffset": 0, "byteLength": pos_len, "target": 34962 })];
    let mut accessors = vec![serde_json::json!({
        "bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": lo, "max": hi
    })];
    let mut attributes = serde_json::json!({ "POSITION": 0 });
    if normal_len > 0 {
        views
            .push(serde_json::json!({ "buffer": 0, "byteOffset": pos_len, "byteLength": normal_len, "target": 34962 }));
        accessors.push(
            serde_json::json!({ "bufferView": views.len() - 1, "componentType": 5126, "count": n, "type": "VEC3" }),
        );
        attributes["NORMAL"] = serde_json::json!(accessors.len() - 1);
    }
    let mut primitive =
        serde_json::json!({ "attributes": attributes, "mode": if mesh.is_point_set() { 0 } else { 4 } });
    if index_len > 0 {
        views.push(serde_json::json!({ "buffer": 0, "byteOffset": pos_len + normal_len, "byteLength": index_len, "target": 34963 }));
        accessors.push(serde_json::json!({ "bufferView": views.len() - 1, "componentType": 5125, "count": mesh.faces().len() * 3, "type": "SCALAR" }));
        primitive["indices"] = serde_json::json!(accessors.len() - 1);
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let json = serde_json::json!({
        "asset": { "version": "2.0", "generator": "spacewarp" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [primitive] }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": views,
        "accessors": accessors,
    });
    let mut json = serde_json::to_vec(&json).map_err(|e| e.to_string())?;
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let total = u32::try_from(total).map_err(|_| "the mesh is too large for a GLB file (4 GiB)".to_string())?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}
