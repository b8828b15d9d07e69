//! Network weights as `.safetensors` (loadable by `safetensors.numpy.load_file`, or by hand: an
//! 8-byte little-endian header length, a JSON header naming each tensor's dtype, shape and byte
//! range, then the raw little-endian data).
//!
//! Tensors `agent<i>.w1 [in, h]`, `.b1 [h]`, `.w2 [h, h]`, `.b2 [h]`, `.w3 [h, 4]`, `.b3 [4]`:
//! weights input-major, so `x @ w1 + b1` is layer 1 in numpy. The metadata records the encoding,
//! the input width and each agent's width.

use std::collections::BTreeMap;

use super::{BatchShape, Encoding};
use crate::error::{Error, Result};
use crate::kernels::cpu::dqn_train::NetLayout;

/// The online networks of `data`'s agents, read from the network buffer `nets`.
pub fn safetensors(nets: &[f32], data: &BatchShape) -> Result<Vec<u8>> {
    let p = &data.params;
    let mut header = serde_json::Map::new();
    let mut body: Vec<u8> = Vec::new();
    let mut meta = BTreeMap::new();
    meta.insert("encoding".to_string(), Encoding::from_code(p.encoding).name().to_string());
    meta.insert("in_dim".to_string(), p.in_dim.to_string());
    meta.insert("agents".to_string(), data.agents.len().to_string());
    for (i, ap) in data.agents.iter().enumerate() {
        let l = NetLayout::new(p.in_dim, ap.hidden);
        let th = nets.get(ap.net_offset as usize..ap.net_offset as usize + l.len).ok_or_else(|| {
            Error::invalid("weights", "the network buffer is shorter than the batch's layout")
        })?;
        meta.insert(format!("agent{i}.hidden"), ap.hidden.to_string());
        let (d, h) = (l.d, l.h);
        let parts: [(&str, usize, usize, Vec<usize>); 6] = [
            ("w1", l.w1, l.b1, vec![d, h]),
            ("b1", l.b1, l.w2, vec![h]),
            ("w2", l.w2, l.b2, vec![h, h]),
            ("b2", l.b2, l.w3, vec![h]),
            ("w3", l.w3, l.b3, vec![h, 4]),
            ("b3", l.b3, l.len, vec![4]),
        ];
        for (name, from, to, shape) in parts {
            let begin = body.len();
            for v in &th[from..to] {
                body.extend_from_slice(&v.to_le_bytes());
            }
            header.insert(
                format!("agent{i}.{name}"),
                serde_json::json!({ "dtype": "F32", "shape": shape, "data_offsets": [begin, body.len()] }),
            );
        }
    }
    header.insert("__metadata__".to_string(), serde_json::to_value(meta).unwrap_or_default());
    let mut text = serde_json::to_string(&header).map_err(|e| Error::invalid("weights", e.to_string()))?;
    // The data starts 8-byte aligned.
    while (8 + text.len()) % 8 != 0 {
        text.push(' ');
    }
    let mut out = Vec::with_capacity(8 + text.len() + body.len());
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}
