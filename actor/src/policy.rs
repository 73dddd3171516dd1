//! Weights from a `PolicyUpdate` → a stand-alone tch policy for batched inference.

use learner::model::Policy;
use tch::{Device, Tensor};
use wbc_net::v1::PolicyUpdate;

/// Decodes and validates the update's tensors and rebuilds the policy (its `PolicySpec` rides in
/// the update's `meta`).
pub fn decode(update: &PolicyUpdate) -> Result<Policy, String> {
    let tensors =
        wbc_net::decode_policy(update, &wbc_net::Limits::default()).map_err(|e| e.to_string())?;
    let named: Vec<(String, Tensor)> = tensors
        .iter()
        .map(|t| {
            let shape: Vec<i64> = t.shape.iter().map(|&d| d as i64).collect();
            (
                t.name.clone(),
                Tensor::from_slice(&t.data).view(shape.as_slice()),
            )
        })
        .collect();
    let mut meta = std::collections::HashMap::new();
    meta.insert("policy_spec".to_string(), update.meta.clone());
    let bytes =
        learner::tensor_io::to_safetensors(&named, Some(meta)).map_err(|e| e.to_string())?;
    Policy::from_safetensors_bytes(&bytes, Device::Cpu).map_err(|e| e.to_string())
}
