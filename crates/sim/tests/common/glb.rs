//! A small GLB builder for the loader's tests: a BIN chunk of buffer views, accessors over
//! them, and a JSON document.
#![allow(dead_code)]

use serde_json::{json, Value};

// ---------------------------------------------------------------------------------------------
// a small GLB builder: a BIN chunk of buffer views, accessors over them, and a JSON document
// ---------------------------------------------------------------------------------------------

pub const F32: u32 = 5126;
pub const U32: u32 = 5125;
pub const U16: u32 = 5123;
pub const I16: u32 = 5122;
pub const I8: u32 = 5120;

#[derive(Default)]
pub struct Glb {
    pub bin: Vec<u8>,
    pub views: Vec<Value>,
    pub accessors: Vec<Value>,
}

impl Glb {
    /// Appends `bytes` (4-aligned) to the BIN chunk as a buffer view of buffer 0.
    pub fn view(&mut self, bytes: &[u8], stride: Option<usize>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }
    /// Appends raw bytes to the BIN chunk without a view; returns their offset.
    pub fn raw(&mut self, bytes: &[u8]) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let o = self.bin.len();
        self.bin.extend_from_slice(bytes);
        o
    }
    pub fn accessor(
        &mut self,
        view: usize,
        ctype: u32,
        count: usize,
        kind: &str,
        normalized: bool,
    ) -> usize {
        let mut a =
            json!({"bufferView": view, "componentType": ctype, "count": count, "type": kind});
        if normalized {
            a["normalized"] = json!(true);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }
    pub fn positions(&mut self, p: &[[f32; 3]]) -> usize {
        let bytes: Vec<u8> = p.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let v = self.view(&bytes, None);
        self.accessor(v, F32, p.len(), "VEC3", false)
    }
    pub fn indices_u32(&mut self, idx: &[u32]) -> usize {
        let bytes: Vec<u8> = idx.iter().flat_map(|v| v.to_le_bytes()).collect();
        let v = self.view(&bytes, None);
        self.accessor(v, U32, idx.len(), "SCALAR", false)
    }
    pub fn indices_u16(&mut self, idx: &[u16]) -> usize {
        let bytes: Vec<u8> = idx.iter().flat_map(|v| v.to_le_bytes()).collect();
        let v = self.view(&bytes, None);
        self.accessor(v, U16, idx.len(), "SCALAR", false)
    }
    /// The GLB of a document: `doc` gets asset, buffers, bufferViews and accessors.
    pub fn finish(self, mut doc: Value) -> Vec<u8> {
        if doc.get("asset").is_none() {
            doc["asset"] = json!({"version": "2.0", "generator": "panonav loader tests"});
        }
        let mut buffers = doc
            .get("buffers")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        if buffers.is_empty() {
            buffers.push(json!({"byteLength": self.bin.len()}));
        } else {
            buffers[0] = json!({"byteLength": self.bin.len()});
        }
        doc["buffers"] = json!(buffers);
        doc["bufferViews"] = json!(self.views);
        doc["accessors"] = json!(self.accessors);
        glb_bytes(&doc, &self.bin)
    }
}

/// The GLB container: header, JSON chunk (space-padded), BIN chunk (zero-padded).
pub fn glb_bytes(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(doc).unwrap();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
    }
    out
}

/// One node, one mesh, one primitive.
pub fn single_mesh_doc(prim: Value) -> Value {
    json!({
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "thing", "mesh": 0}],
        "meshes": [{"primitives": [prim]}],
    })
}
