//! Network weights as `.safetensors` (loadable by `safetensors.numpy.load_file`, or by hand: an
//! 8-byte little-endian header length, a JSON header naming each tensor's dtype, shape and byte
//! range, then the raw little-endian data).
//!
//! Tensors `agent<i>.w1 [in, h]`, `.b1 [h]`, `.w2 [h, h]`, `.b2 [h]`, `.w3 [h, 4]`, `.b3 [4]`:
//! weights input-major, so `x @ w1 + b1` is layer 1 in numpy. The metadata records the encoding,
//! the input width and each agent's width.

use std::collections::BTreeMap;

use super::BatchShape;
use crate::env::encoding::Encoding;
use crate::error::{Error, Result};
use crate::kernels::cpu::dqn_train::NetLayout;

/// One tensor of one agent's network: its name (`w1` .. `b3`), shape and values.
#[derive(Clone, Copy, Debug)]
pub struct Tensor<'a> {
    /// `w1`, `b1`, `w2`, `b2`, `w3` or `b3`.
    pub name: &'static str,
    /// `[in, h]`, `[h]`, `[h, h]`, `[h]`, `[h, 4]` or `[4]`: weights input-major.
    pub shape: [usize; 2],
    /// Dimensions of `shape` in use (1 for biases, 2 for weights).
    pub rank: usize,
    /// The values, row-major.
    pub data: &'a [f32],
}

impl Tensor<'_> {
    /// The shape's dimensions in use.
    pub fn dims(&self) -> &[usize] {
        &self.shape[..self.rank]
    }
}

/// Each agent's six tensors, in order, read from the network buffer `nets` (online networks).
pub fn tensors<'a>(nets: &'a [f32], data: &BatchShape) -> Result<Vec<[Tensor<'a>; 6]>> {
    data.agents
        .iter()
        .map(|ap| {
            let l = NetLayout::new(data.params.in_dim, ap.hidden);
            let th = nets.get(ap.net_offset as usize..ap.net_offset as usize + l.len).ok_or_else(|| {
                Error::invalid("weights", "the network buffer is shorter than the batch's layout")
            })?;
            let (d, h) = (l.d, l.h);
            let t = |name, from: usize, to: usize, shape: [usize; 2], rank| Tensor {
                name,
                shape,
                rank,
                data: &th[from..to],
            };
            Ok([
                t("w1", l.w1, l.b1, [d, h], 2),
                t("b1", l.b1, l.w2, [h, 0], 1),
                t("w2", l.w2, l.b2, [h, h], 2),
                t("b2", l.b2, l.w3, [h, 0], 1),
                t("w3", l.w3, l.b3, [h, 4], 2),
                t("b3", l.b3, l.len, [4, 0], 1),
            ])
        })
        .collect()
}

/// The online networks of `data`'s agents, read from the network buffer `nets`.
pub fn safetensors(nets: &[f32], data: &BatchShape) -> Result<Vec<u8>> {
    let p = &data.params;
    let mut header = serde_json::Map::new();
    let mut body: Vec<u8> = Vec::new();
    let mut meta = BTreeMap::new();
    meta.insert("encoding".to_string(), Encoding::from_code(p.encoding).name().to_string());
    meta.insert("in_dim".to_string(), p.in_dim.to_string());
    meta.insert("agents".to_string(), data.agents.len().to_string());
    for (i, (ap, parts)) in data.agents.iter().zip(tensors(nets, data)?).enumerate() {
        meta.insert(format!("agent{i}.hidden"), ap.hidden.to_string());
        for t in parts {
            let begin = body.len();
            for v in t.data {
                body.extend_from_slice(&v.to_le_bytes());
            }
            header.insert(
                format!("agent{i}.{}", t.name),
                serde_json::json!({ "dtype": "F32", "shape": t.dims(), "data_offsets": [begin, body.len()] }),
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
