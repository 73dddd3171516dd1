//! A minimal ONNX writer: the subset of `onnx.proto` (field numbers from the official file)
//! needed to express an MLP policy, as prost messages, and the graph builder for a [`Policy`].
//!
//! The graph is `obs → [Sub mean → Div (std + eps)] → (Gemm → act)* → Gemm → actions`, opset 17,
//! with a symbolic batch dimension.
use prost::Message;

use crate::config::Activation;
use crate::error::{Error, Result};
use crate::model::{Policy, OBS_NORM_EPS};
use crate::tensor_io::tensor_bytes;

pub const OPSET: i64 = 17;
/// IR version 8 is the first that opset 17 allows and is read by every current runtime.
pub const IR_VERSION: i64 = 8;
const FLOAT: i32 = 1; // TensorProto.DataType.FLOAT

#[derive(Clone, PartialEq, Message)]
pub struct ModelProto {
    #[prost(int64, optional, tag = "1")]
    pub ir_version: Option<i64>,
    #[prost(message, repeated, tag = "8")]
    pub opset_import: Vec<OperatorSetIdProto>,
    #[prost(string, optional, tag = "2")]
    pub producer_name: Option<String>,
    #[prost(string, optional, tag = "3")]
    pub producer_version: Option<String>,
    #[prost(string, optional, tag = "6")]
    pub doc_string: Option<String>,
    #[prost(message, optional, tag = "7")]
    pub graph: Option<GraphProto>,
    #[prost(message, repeated, tag = "14")]
    pub metadata_props: Vec<StringStringEntryProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct OperatorSetIdProto {
    #[prost(string, optional, tag = "1")]
    pub domain: Option<String>,
    #[prost(int64, optional, tag = "2")]
    pub version: Option<i64>,
}

#[derive(Clone, PartialEq, Message)]
pub struct StringStringEntryProto {
    #[prost(string, optional, tag = "1")]
    pub key: Option<String>,
    #[prost(string, optional, tag = "2")]
    pub value: Option<String>,
}

#[derive(Clone, PartialEq, Message)]
pub struct GraphProto {
    #[prost(message, repeated, tag = "1")]
    pub node: Vec<NodeProto>,
    #[prost(string, optional, tag = "2")]
    pub name: Option<String>,
    #[prost(message, repeated, tag = "5")]
    pub initializer: Vec<TensorProto>,
    #[prost(string, optional, tag = "10")]
    pub doc_string: Option<String>,
    #[prost(message, repeated, tag = "11")]
    pub input: Vec<ValueInfoProto>,
    #[prost(message, repeated, tag = "12")]
    pub output: Vec<ValueInfoProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct NodeProto {
    #[prost(string, repeated, tag = "1")]
    pub input: Vec<String>,
    #[prost(string, repeated, tag = "2")]
    pub output: Vec<String>,
    #[prost(string, optional, tag = "3")]
    pub name: Option<String>,
    #[prost(string, optional, tag = "4")]
    pub op_type: Option<String>,
    #[prost(message, repeated, tag = "5")]
    pub attribute: Vec<AttributeProto>,
}

/// `AttributeProto.AttributeType`: FLOAT = 1, INT = 2.
#[derive(Clone, PartialEq, Message)]
pub struct AttributeProto {
    #[prost(string, optional, tag = "1")]
    pub name: Option<String>,
    #[prost(float, optional, tag = "2")]
    pub f: Option<f32>,
    #[prost(int64, optional, tag = "3")]
    pub i: Option<i64>,
    #[prost(int32, optional, tag = "20")]
    pub r#type: Option<i32>,
}

#[derive(Clone, PartialEq, Message)]
pub struct TensorProto {
    #[prost(int64, repeated, packed = "false", tag = "1")]
    pub dims: Vec<i64>,
    #[prost(int32, optional, tag = "2")]
    pub data_type: Option<i32>,
    #[prost(string, optional, tag = "8")]
    pub name: Option<String>,
    #[prost(bytes = "vec", optional, tag = "9")]
    pub raw_data: Option<Vec<u8>>,
}

#[derive(Clone, PartialEq, Message)]
pub struct ValueInfoProto {
    #[prost(string, optional, tag = "1")]
    pub name: Option<String>,
    #[prost(message, optional, tag = "2")]
    pub r#type: Option<TypeProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct TypeProto {
    /// The `tensor_type` member of the `value` oneof (field 1).
    #[prost(message, optional, tag = "1")]
    pub tensor_type: Option<TypeProtoTensor>,
}

#[derive(Clone, PartialEq, Message)]
pub struct TypeProtoTensor {
    #[prost(int32, optional, tag = "1")]
    pub elem_type: Option<i32>,
    #[prost(message, optional, tag = "2")]
    pub shape: Option<TensorShapeProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct TensorShapeProto {
    #[prost(message, repeated, tag = "1")]
    pub dim: Vec<Dimension>,
}

/// `TensorShapeProto.Dimension`: oneof { dim_value = 1, dim_param = 2 }.
#[derive(Clone, PartialEq, Message)]
pub struct Dimension {
    #[prost(int64, optional, tag = "1")]
    pub dim_value: Option<i64>,
    #[prost(string, optional, tag = "2")]
    pub dim_param: Option<String>,
}

fn s(x: &str) -> Option<String> {
    Some(x.to_string())
}

fn float_tensor(name: &str, t: &tch::Tensor) -> TensorProto {
    TensorProto {
        dims: t.size(),
        data_type: Some(FLOAT),
        name: s(name),
        raw_data: Some(tensor_bytes(&t.to_kind(tch::Kind::Float))),
    }
}

fn value_info(name: &str, cols: usize) -> ValueInfoProto {
    ValueInfoProto {
        name: s(name),
        r#type: Some(TypeProto {
            tensor_type: Some(TypeProtoTensor {
                elem_type: Some(FLOAT),
                shape: Some(TensorShapeProto {
                    dim: vec![
                        Dimension {
                            dim_value: None,
                            dim_param: s("batch"),
                        },
                        Dimension {
                            dim_value: Some(cols as i64),
                            dim_param: None,
                        },
                    ],
                }),
            }),
        }),
    }
}

fn node(
    op: &str,
    name: &str,
    inputs: &[&str],
    output: &str,
    attribute: Vec<AttributeProto>,
) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|x| x.to_string()).collect(),
        output: vec![output.to_string()],
        name: s(name),
        op_type: s(op),
        attribute,
    }
}

fn attr_f(name: &str, f: f32) -> AttributeProto {
    AttributeProto {
        name: s(name),
        f: Some(f),
        i: None,
        r#type: Some(1),
    }
}

fn attr_i(name: &str, i: i64) -> AttributeProto {
    AttributeProto {
        name: s(name),
        f: None,
        i: Some(i),
        r#type: Some(2),
    }
}

/// Builds the ONNX model of the deterministic actor. Input `obs` `[batch, obs_dim]`, output
/// `actions` `[batch, action_dim]`. Weight initializers keep the safetensors names.
pub fn policy_to_onnx(policy: &Policy, metadata: &[(String, String)]) -> Result<Vec<u8>> {
    let p = policy.detached_copy();
    let mut nodes = Vec::new();
    let mut inits = Vec::new();
    let mut x = "obs".to_string();
    if let Some(n) = &p.obs_norm {
        inits.push(float_tensor("obs_norm.mean", &n.mean));
        inits.push(float_tensor(
            "obs_norm.denominator",
            &(&n.std + OBS_NORM_EPS),
        ));
        nodes.push(node(
            "Sub",
            "obs_norm_sub",
            &["obs", "obs_norm.mean"],
            "obs_centered",
            vec![],
        ));
        nodes.push(node(
            "Div",
            "obs_norm_div",
            &["obs_centered", "obs_norm.denominator"],
            "obs_normalized",
            vec![],
        ));
        x = "obs_normalized".into();
    }
    let last = p.mlp.layers.len() - 1;
    for (i, l) in p.mlp.layers.iter().enumerate() {
        let (w, b) = (
            format!("actor.{}.weight", 2 * i),
            format!("actor.{}.bias", 2 * i),
        );
        inits.push(float_tensor(&w, &l.weight));
        inits.push(float_tensor(&b, &l.bias));
        let out = if i == last {
            "actions".to_string()
        } else {
            format!("linear_{}", 2 * i)
        };
        // Gemm: Y = X · Wᵀ + b with W stored [out, in] (PyTorch layout), hence transB = 1.
        nodes.push(node(
            "Gemm",
            &format!("gemm_{}", 2 * i),
            &[&x, &w, &b],
            &out,
            vec![attr_i("transB", 1)],
        ));
        x = out;
        if i < last {
            let out = format!("act_{}", 2 * i + 1);
            let (op, attrs) = match p.mlp.activation {
                Activation::Elu => ("Elu", vec![attr_f("alpha", 1.0)]),
                // PyTorch's SELU constants (ONNX's defaults are the same values in float).
                Activation::Selu => (
                    "Selu",
                    vec![attr_f("alpha", 1.673_263_2), attr_f("gamma", 1.050_701)],
                ),
                Activation::Relu => ("Relu", vec![]),
                Activation::LeakyRelu => ("LeakyRelu", vec![attr_f("alpha", 0.01)]),
                Activation::Tanh => ("Tanh", vec![]),
                Activation::Sigmoid => ("Sigmoid", vec![]),
            };
            nodes.push(node(
                op,
                &format!("{}_{}", op.to_lowercase(), 2 * i + 1),
                &[&x],
                &out,
                attrs,
            ));
            x = out;
        }
    }
    let model = ModelProto {
        ir_version: Some(IR_VERSION),
        opset_import: vec![OperatorSetIdProto {
            domain: s(""),
            version: Some(OPSET),
        }],
        producer_name: s("learner"),
        producer_version: s(env!("CARGO_PKG_VERSION")),
        doc_string: s(
            "Deterministic actor (mean action) with the observation normaliser baked in.",
        ),
        graph: Some(GraphProto {
            node: nodes,
            name: s("policy"),
            initializer: inits,
            doc_string: None,
            input: vec![value_info("obs", p.obs_dim())],
            output: vec![value_info("actions", p.action_dim())],
        }),
        metadata_props: metadata
            .iter()
            .map(|(k, v)| StringStringEntryProto {
                key: s(k),
                value: s(v),
            })
            .collect(),
    };
    let bytes = model.encode_to_vec();
    if bytes.len() > i32::MAX as usize {
        return Err(Error::Export(
            "ONNX model exceeds the 2 GiB protobuf limit".into(),
        ));
    }
    Ok(bytes)
}
