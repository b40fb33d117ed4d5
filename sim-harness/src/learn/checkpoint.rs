//! Network weights on disk: safetensors files of named f32 tensors, `<net>.<layer>.weight`
//! ([inputs, outputs]) and `<net>.<layer>.bias` ([outputs]) — readable by any safetensors tool.

use crate::SimError;
use crate::learn::mlp::DenseWeights;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::BTreeMap;
use std::path::Path;

/// File name of the networks inside a checkpoint folder.
pub const NETWORKS_FILE: &str = "networks.safetensors";

fn le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Writes dense layers (as `<name>.weight` / `<name>.bias`) and plain named vectors.
pub fn write_safetensors(
    path: &Path,
    layers: &[(String, DenseWeights)],
    vectors: &[(String, Vec<f32>)],
) -> Result<(), SimError> {
    let bad = |e: safetensors::SafeTensorError| SimError::Invalid(format!("{}: {e}", path.display()));
    let mut buffers: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for (name, w) in layers {
        buffers.push((format!("{name}.weight"), vec![w.inputs, w.outputs], le_bytes(&w.weight)));
        buffers.push((format!("{name}.bias"), vec![w.outputs], le_bytes(&w.bias)));
    }
    for (name, v) in vectors {
        buffers.push((name.clone(), vec![v.len()], le_bytes(v)));
    }
    let views = buffers
        .iter()
        .map(|(n, shape, bytes)| Ok((n.clone(), TensorView::new(Dtype::F32, shape.clone(), bytes).map_err(bad)?)))
        .collect::<Result<Vec<_>, SimError>>()?;
    let bytes = safetensors::serialize(views, None).map_err(bad)?;
    write_atomically(path, bytes)
}

/// Rewrites `path` atomically (a temporary file renamed over it), so that a kill leaves the
/// old content or the new, never half of either.
pub fn write_atomically(path: &Path, bytes: impl AsRef<[u8]>) -> Result<(), SimError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|source| SimError::Io { path: tmp.display().to_string(), source })?;
    std::fs::rename(&tmp, path).map_err(|source| SimError::Io { path: path.display().to_string(), source })
}

/// Named f32 tensors: name → (shape, values).
pub type Tensors = BTreeMap<String, (Vec<usize>, Vec<f32>)>;

/// Every f32 tensor of the file by name.
pub fn read_safetensors(path: &Path) -> Result<Tensors, SimError> {
    let bytes = std::fs::read(path).map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| SimError::Invalid(format!("{}: {e}", path.display())))?;
    let mut out = BTreeMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != Dtype::F32 {
            return Err(SimError::Invalid(format!(
                "{}: tensor {name} is {:?}, expected F32",
                path.display(),
                view.dtype()
            )));
        }
        let values = view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        out.insert(name, (view.shape().to_vec(), values));
    }
    Ok(out)
}

/// The layers `<prefix>.0`, `<prefix>.1`, … in order.
pub fn layers(tensors: &Tensors, prefix: &str) -> Result<Vec<DenseWeights>, SimError> {
    let mut out = Vec::new();
    for i in 0.. {
        let (Some((ws, w)), Some((bs, b))) =
            (tensors.get(&format!("{prefix}.{i}.weight")), tensors.get(&format!("{prefix}.{i}.bias")))
        else {
            break;
        };
        if ws.len() != 2 || bs.len() != 1 || bs[0] != ws[1] || w.len() != ws[0] * ws[1] {
            return Err(SimError::Invalid(format!("{prefix}.{i}: inconsistent shapes {ws:?} and {bs:?}")));
        }
        out.push(DenseWeights { inputs: ws[0], outputs: ws[1], weight: w.clone(), bias: b.clone() });
    }
    if out.is_empty() {
        return Err(SimError::Invalid(format!("no layers named {prefix}.0.weight / {prefix}.0.bias")));
    }
    Ok(out)
}
