//! tch tensors <-> safetensors bytes, in memory (checkpoints checksum the bytes before writing
//! them; policy snapshots travel over the network).
use std::collections::HashMap;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use tch::{Device, Kind, Tensor};

use crate::error::{Error, Result};

fn dtype_of(kind: Kind) -> Result<Dtype> {
    Ok(match kind {
        Kind::Float => Dtype::F32,
        Kind::Double => Dtype::F64,
        Kind::Int64 => Dtype::I64,
        Kind::Int => Dtype::I32,
        Kind::Uint8 => Dtype::U8,
        Kind::Bool => Dtype::BOOL,
        k => {
            return Err(Error::Data(format!(
                "cannot serialise tensors of kind {k:?}"
            )))
        }
    })
}

fn kind_of(dtype: Dtype) -> Result<Kind> {
    Ok(match dtype {
        Dtype::F32 => Kind::Float,
        Dtype::F64 => Kind::Double,
        Dtype::I64 => Kind::Int64,
        Dtype::I32 => Kind::Int,
        Dtype::U8 => Kind::Uint8,
        Dtype::BOOL => Kind::Bool,
        d => return Err(Error::Data(format!("unsupported safetensors dtype {d:?}"))),
    })
}

/// Raw little-endian bytes of a tensor (copied to the CPU, made contiguous).
pub fn tensor_bytes(t: &Tensor) -> Vec<u8> {
    let t = t.detach().to_device(Device::Cpu).contiguous();
    let numel = t.numel();
    let mut buf = vec![0u8; numel * t.kind().elt_size_in_bytes()];
    if numel > 0 {
        t.copy_data_u8(&mut buf, numel);
    }
    buf
}

/// Serialises named tensors (any order; safetensors sorts by name) with optional metadata.
pub fn to_safetensors(
    tensors: &[(String, Tensor)],
    metadata: Option<HashMap<String, String>>,
) -> Result<Vec<u8>> {
    let mut owned: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::with_capacity(tensors.len());
    for (name, t) in tensors {
        let shape = t.size().iter().map(|&d| d as usize).collect();
        owned.push((name.clone(), dtype_of(t.kind())?, shape, tensor_bytes(t)));
    }
    let views = owned
        .iter()
        .map(|(n, d, s, b)| TensorView::new(*d, s.clone(), b).map(|v| (n.as_str(), v)))
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| Error::Data(format!("safetensors view: {e}")))?;
    safetensors::serialize(views, metadata)
        .map_err(|e| Error::Data(format!("safetensors serialise: {e}")))
}

/// Parses safetensors bytes into tensors on `device` plus the metadata map.
pub fn from_safetensors(
    bytes: &[u8],
    device: Device,
) -> Result<(HashMap<String, Tensor>, HashMap<String, String>)> {
    let st = SafeTensors::deserialize(bytes)
        .map_err(|e| Error::Data(format!("safetensors parse: {e}")))?;
    let (_, meta) = SafeTensors::read_metadata(bytes)
        .map_err(|e| Error::Data(format!("safetensors metadata: {e}")))?;
    let mut out = HashMap::new();
    for (name, view) in st.tensors() {
        let kind = kind_of(view.dtype())?;
        let shape: Vec<i64> = view.shape().iter().map(|&d| d as i64).collect();
        let t = if view.data().is_empty() {
            Tensor::zeros(shape.as_slice(), (kind, Device::Cpu))
        } else {
            Tensor::from_data_size(view.data(), &shape, kind)
        };
        out.insert(name, t.to_device(device));
    }
    Ok((out, meta.metadata().clone().unwrap_or_default()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundtrip_kinds_and_empty() {
        let ts = vec![
            (
                "a".to_string(),
                Tensor::from_slice(&[1.5f32, -2.0, 3.25]).view([3, 1]),
            ),
            ("b".to_string(), Tensor::from_slice(&[7i64])),
            ("c".to_string(), Tensor::from_slice::<u8>(&[])),
            ("d".to_string(), Tensor::from(42i64)),
        ];
        let mut meta = HashMap::new();
        meta.insert("k".to_string(), "v".to_string());
        let bytes = to_safetensors(&ts, Some(meta)).unwrap();
        let (back, meta) = from_safetensors(&bytes, Device::Cpu).unwrap();
        assert_eq!(meta["k"], "v");
        for (n, t) in &ts {
            assert_eq!(back[n].size(), t.size(), "{n}");
            assert!(back[n].equal(t), "{n}");
        }
    }
}
