//! A trained policy out of the program: the deterministic actor of a
//! [`FlatPolicy`] as named tensors in PyTorch's layout, written as
//! [safetensors](https://huggingface.co/docs/safetensors) or as an ONNX model.
//!
//! The policy is `a = low + (tanh(mean(s)) + 1) / 2 · (high − low)`, with
//! `mean` an MLP of ReLU hidden layers. The tensors are named as the flat
//! layout names its blocks (`trunk.0.weight`, `trunk.0.bias`, …,
//! `mean.weight`, `mean.bias`), with weights `[out, in]` as `torch.nn.Linear`
//! holds them (the flat vector keeps them `[in, out]`). A safetensors file
//! also carries, in its string metadata, everything needed to rebuild the
//! policy: `format` (`rpsa-policy`), `format_version`, `obs_dim`, `act_dim`,
//! `hidden`, `act_low` and `act_high` (JSON, exact), `activation` (`relu`),
//! `squash` (`tanh`), and whatever the caller adds (run, policy, steps).
//!
//! The ONNX model (IR version 8, opset 17, domain `ai.onnx`) takes `obs`,
//! `float32 [batch, obs_dim]`, and returns `action`, `float32 [batch,
//! act_dim]`: `Gemm` + `Relu` per hidden layer, `Gemm`, `Tanh`, then `Mul` by
//! the half range and `Add` of the midpoint. It computes in `f32` throughout,
//! where [`FlatPolicy`] rescales in `f64`; the two agree to about 1e-7 times
//! the action range.

use std::collections::{BTreeMap, HashMap};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::RlError;
use crate::policy::{ActorLayout, FlatPolicy};

/// The `format` metadata value of a policy file.
pub const FORMAT: &str = "rpsa-policy";
/// The `format_version` metadata value this version writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// The metadata keys of the policy's own description (what [`metadata`]
/// writes); the caller's `extra` keys may not use them.
pub const RESERVED_KEYS: [&str; 9] = [
    "format",
    "format_version",
    "obs_dim",
    "act_dim",
    "hidden",
    "act_low",
    "act_high",
    "activation",
    "squash",
];

/// The file formats a policy is written in (each also its file extension).
pub const FORMATS: [&str; 2] = ["safetensors", "onnx"];

/// One tensor of the exported policy, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

fn bad(reason: impl Into<String>) -> RlError {
    RlError::PolicyFile(reason.into())
}

/// The deterministic actor's tensors in PyTorch's layout: per hidden layer
/// `trunk.{k}.weight` `[out, in]` and `trunk.{k}.bias` `[out]`, then
/// `mean.weight` `[act_dim, last_hidden]` and `mean.bias` `[act_dim]`.
pub fn torch_tensors(policy: &FlatPolicy) -> Vec<NamedTensor> {
    let layout = policy.layout();
    let p = policy.params();
    layout
        .blocks()
        .into_iter()
        .filter(|b| !b.name.starts_with("log_std"))
        .map(|b| {
            let [n_in, n_out] = b.shape;
            let src = &p[b.offset..b.offset + b.len()];
            if b.name.ends_with(".weight") {
                // [in, out] -> [out, in]
                let mut data = vec![0.0f32; src.len()];
                for i in 0..n_in {
                    for j in 0..n_out {
                        data[j * n_in + i] = src[i * n_out + j];
                    }
                }
                NamedTensor {
                    name: b.name,
                    shape: vec![n_out, n_in],
                    data,
                }
            } else {
                NamedTensor {
                    name: b.name,
                    shape: vec![n_out],
                    data: src.to_vec(),
                }
            }
        })
        .collect()
}

/// The metadata that rebuilds the policy, plus `extra` (which may not use
/// the reserved keys).
fn metadata(
    layout: &ActorLayout,
    extra: &BTreeMap<String, String>,
) -> Result<HashMap<String, String>, RlError> {
    let mut m: HashMap<String, String> = HashMap::new();
    m.insert("format".into(), FORMAT.into());
    m.insert("format_version".into(), FORMAT_VERSION.to_string());
    m.insert("obs_dim".into(), layout.obs_dim.to_string());
    m.insert("act_dim".into(), layout.act_dim.to_string());
    m.insert("hidden".into(), json(&layout.hidden));
    m.insert("act_low".into(), json(&layout.act_low));
    m.insert("act_high".into(), json(&layout.act_high));
    m.insert("activation".into(), "relu".into());
    m.insert("squash".into(), "tanh".into());
    for (k, v) in extra {
        if m.contains_key(k) {
            return Err(bad(format!(
                "metadata key {k:?} is reserved for the policy's own description"
            )));
        }
        m.insert(k.clone(), v.clone());
    }
    Ok(m)
}

/// JSON text of a plain vector (the metadata holds strings only).
fn json<T: serde::Serialize>(v: &[T]) -> String {
    serde_json::to_string(v).expect("a vector of numbers serialises")
}

/// The policy as a safetensors file (`f32` tensors, see the module docs),
/// with `extra` string metadata beside the policy's own.
pub fn to_safetensors(
    policy: &FlatPolicy,
    extra: &BTreeMap<String, String>,
) -> Result<Vec<u8>, RlError> {
    let tensors = torch_tensors(policy);
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .map(|t| {
            let b = t.data.iter().flat_map(|x| x.to_le_bytes()).collect();
            (t.name, t.shape, b)
        })
        .collect();
    let views = bytes
        .iter()
        .map(|(name, shape, b)| {
            TensorView::new(Dtype::F32, shape.clone(), b)
                .map(|v| (name.clone(), v))
                .map_err(|e| bad(format!("tensor {name}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let meta = metadata(policy.layout(), extra)?;
    safetensors::tensor::serialize(views, Some(meta)).map_err(|e| bad(e.to_string()))
}

/// A policy file written by [`to_safetensors`]: the policy and the file's
/// metadata. Anything else (another format, a missing or misshapen tensor, a
/// non-finite value) is an error that says what is wrong.
pub fn from_safetensors(bytes: &[u8]) -> Result<(FlatPolicy, BTreeMap<String, String>), RlError> {
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| bad(e.to_string()))?;
    let meta: BTreeMap<String, String> = header
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .collect();
    let get = |k: &str| {
        meta.get(k)
            .ok_or_else(|| bad(format!("no {k:?} in its metadata: not an rpsa policy file")))
    };
    if get("format")? != FORMAT {
        return Err(bad(format!(
            "metadata format is {:?}, not {FORMAT:?}",
            meta["format"]
        )));
    }
    let version = get("format_version")?;
    if version != &FORMAT_VERSION.to_string() {
        return Err(bad(format!(
            "format_version {version} (this version reads {FORMAT_VERSION})"
        )));
    }
    for (k, want) in [("activation", "relu"), ("squash", "tanh")] {
        if get(k)? != want {
            return Err(bad(format!("{k} {:?}; only {want:?} is known", meta[k])));
        }
    }
    fn parse<T: serde::de::DeserializeOwned>(k: &str, v: &str) -> Result<T, RlError> {
        serde_json::from_str(v).map_err(|e| bad(format!("metadata {k}: {e}")))
    }
    let obs_dim: usize = parse("obs_dim", get("obs_dim")?)?;
    let hidden: Vec<usize> = parse("hidden", get("hidden")?)?;
    let low: Vec<f64> = parse("act_low", get("act_low")?)?;
    let high: Vec<f64> = parse("act_high", get("act_high")?)?;
    let act_dim: usize = parse("act_dim", get("act_dim")?)?;
    if low.len() != act_dim {
        return Err(bad(format!(
            "act_dim {act_dim} but {} action bounds",
            low.len()
        )));
    }
    let layout = ActorLayout::new(obs_dim, hidden, low, high)?;
    let st = SafeTensors::deserialize(bytes).map_err(|e| bad(e.to_string()))?;
    let mut params = vec![0.0f32; layout.deterministic_dim()];
    for b in layout
        .blocks()
        .into_iter()
        .filter(|b| !b.name.starts_with("log_std"))
    {
        let t = st
            .tensor(&b.name)
            .map_err(|e| bad(format!("tensor {}: {e}", b.name)))?;
        let [n_in, n_out] = b.shape;
        let want: Vec<usize> = if b.name.ends_with(".weight") {
            vec![n_out, n_in]
        } else {
            vec![n_out]
        };
        if t.dtype() != Dtype::F32 || t.shape() != want.as_slice() {
            return Err(bad(format!(
                "tensor {} is {:?} {:?}; the layout needs F32 {want:?}",
                b.name,
                t.dtype(),
                t.shape()
            )));
        }
        let vals: Vec<f32> = t
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let dst = &mut params[b.offset..b.offset + b.len()];
        if b.name.ends_with(".weight") {
            for i in 0..n_in {
                for j in 0..n_out {
                    dst[i * n_out + j] = vals[j * n_in + i];
                }
            }
        } else {
            dst.copy_from_slice(&vals);
        }
    }
    let n_tensors = st.names().len();
    let want_tensors = 2 * layout.hidden.len() + 2;
    if n_tensors != want_tensors {
        return Err(bad(format!(
            "{n_tensors} tensors; the layout has {want_tensors}"
        )));
    }
    Ok((FlatPolicy::new(layout, &params)?, meta))
}

/// The protobuf messages of `onnx.proto` that a policy needs (field numbers
/// as in ONNX's `onnx/onnx.proto3`).
mod onnx {
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ModelProto {
        #[prost(int64, tag = "1")]
        pub ir_version: i64,
        #[prost(string, tag = "2")]
        pub producer_name: String,
        #[prost(string, tag = "3")]
        pub producer_version: String,
        #[prost(string, tag = "6")]
        pub doc_string: String,
        #[prost(message, optional, tag = "7")]
        pub graph: Option<GraphProto>,
        #[prost(message, repeated, tag = "8")]
        pub opset_import: Vec<OperatorSetIdProto>,
        #[prost(message, repeated, tag = "14")]
        pub metadata_props: Vec<StringStringEntryProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct OperatorSetIdProto {
        #[prost(string, tag = "1")]
        pub domain: String,
        #[prost(int64, tag = "2")]
        pub version: i64,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct StringStringEntryProto {
        #[prost(string, tag = "1")]
        pub key: String,
        #[prost(string, tag = "2")]
        pub value: String,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct GraphProto {
        #[prost(message, repeated, tag = "1")]
        pub node: Vec<NodeProto>,
        #[prost(string, tag = "2")]
        pub name: String,
        #[prost(message, repeated, tag = "5")]
        pub initializer: Vec<TensorProto>,
        #[prost(message, repeated, tag = "11")]
        pub input: Vec<ValueInfoProto>,
        #[prost(message, repeated, tag = "12")]
        pub output: Vec<ValueInfoProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct NodeProto {
        #[prost(string, repeated, tag = "1")]
        pub input: Vec<String>,
        #[prost(string, repeated, tag = "2")]
        pub output: Vec<String>,
        #[prost(string, tag = "3")]
        pub name: String,
        #[prost(string, tag = "4")]
        pub op_type: String,
        #[prost(message, repeated, tag = "5")]
        pub attribute: Vec<AttributeProto>,
    }

    /// `AttributeProto.AttributeType.INT`.
    pub const ATTR_INT: i32 = 2;

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct AttributeProto {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(int64, tag = "3")]
        pub i: i64,
        #[prost(int32, tag = "20")]
        pub r#type: i32,
    }

    /// `TensorProto.DataType.FLOAT`.
    pub const FLOAT: i32 = 1;

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorProto {
        #[prost(int64, repeated, tag = "1")]
        pub dims: Vec<i64>,
        #[prost(int32, tag = "2")]
        pub data_type: i32,
        #[prost(string, tag = "8")]
        pub name: String,
        #[prost(bytes = "vec", tag = "9")]
        pub raw_data: Vec<u8>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ValueInfoProto {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(message, optional, tag = "2")]
        pub r#type: Option<TypeProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TypeProto {
        #[prost(message, optional, tag = "1")]
        pub tensor_type: Option<TensorTypeProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorTypeProto {
        #[prost(int32, tag = "1")]
        pub elem_type: i32,
        #[prost(message, optional, tag = "2")]
        pub shape: Option<TensorShapeProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorShapeProto {
        #[prost(message, repeated, tag = "1")]
        pub dim: Vec<Dimension>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Dimension {
        #[prost(oneof = "DimValue", tags = "1, 2")]
        pub value: Option<DimValue>,
    }

    #[derive(Clone, PartialEq, prost::Oneof)]
    pub enum DimValue {
        #[prost(int64, tag = "1")]
        Value(i64),
        #[prost(string, tag = "2")]
        Param(String),
    }
}

/// The ONNX IR version and opset the model is written for.
pub const ONNX_IR_VERSION: i64 = 8;
pub const ONNX_OPSET: i64 = 17;

fn value_info(name: &str, width: usize) -> onnx::ValueInfoProto {
    use onnx::{DimValue, Dimension};
    onnx::ValueInfoProto {
        name: name.into(),
        r#type: Some(onnx::TypeProto {
            tensor_type: Some(onnx::TensorTypeProto {
                elem_type: onnx::FLOAT,
                shape: Some(onnx::TensorShapeProto {
                    dim: vec![
                        Dimension {
                            value: Some(DimValue::Param("batch".into())),
                        },
                        Dimension {
                            value: Some(DimValue::Value(width as i64)),
                        },
                    ],
                }),
            }),
        }),
    }
}

fn initializer(name: &str, shape: &[usize], data: &[f32]) -> onnx::TensorProto {
    onnx::TensorProto {
        dims: shape.iter().map(|&d| d as i64).collect(),
        data_type: onnx::FLOAT,
        name: name.into(),
        raw_data: data.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

fn node(
    op: &str,
    inputs: &[&str],
    output: &str,
    attrs: Vec<onnx::AttributeProto>,
) -> onnx::NodeProto {
    onnx::NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        name: format!("{op}:{output}"),
        op_type: op.into(),
        attribute: attrs,
    }
}

/// The policy as an ONNX model (see the module docs), with `extra` as the
/// model's metadata properties beside the policy's own description.
pub fn to_onnx(policy: &FlatPolicy, extra: &BTreeMap<String, String>) -> Result<Vec<u8>, RlError> {
    use prost::Message;
    let layout = policy.layout();
    let tensors = torch_tensors(policy);
    let mut nodes = Vec::new();
    let mut inits = Vec::new();
    let trans_b = || {
        vec![onnx::AttributeProto {
            name: "transB".into(),
            i: 1,
            r#type: onnx::ATTR_INT,
        }]
    };
    let mut x = "obs".to_string();
    for k in 0..layout.hidden.len() {
        let (w, b) = (&tensors[2 * k], &tensors[2 * k + 1]);
        let pre = format!("trunk.{k}.pre");
        let out = format!("trunk.{k}.out");
        nodes.push(node("Gemm", &[&x, &w.name, &b.name], &pre, trans_b()));
        nodes.push(node("Relu", &[&pre], &out, vec![]));
        x = out;
    }
    let (w, b) = (&tensors[tensors.len() - 2], &tensors[tensors.len() - 1]);
    nodes.push(node("Gemm", &[&x, &w.name, &b.name], "mean", trans_b()));
    nodes.push(node("Tanh", &["mean"], "squashed", vec![]));
    nodes.push(node(
        "Mul",
        &["squashed", "action_half_range"],
        "scaled",
        vec![],
    ));
    nodes.push(node("Add", &["scaled", "action_mid"], "action", vec![]));
    for t in &tensors {
        inits.push(initializer(&t.name, &t.shape, &t.data));
    }
    let half: Vec<f32> = (0..layout.act_dim)
        .map(|j| (0.5 * (layout.act_high[j] - layout.act_low[j])) as f32)
        .collect();
    let mid: Vec<f32> = (0..layout.act_dim)
        .map(|j| (0.5 * (layout.act_high[j] + layout.act_low[j])) as f32)
        .collect();
    inits.push(initializer("action_half_range", &[layout.act_dim], &half));
    inits.push(initializer("action_mid", &[layout.act_dim], &mid));
    let mut meta: Vec<_> = metadata(layout, extra)?
        .into_iter()
        .map(|(key, value)| onnx::StringStringEntryProto { key, value })
        .collect();
    meta.sort_by(|a, b| a.key.cmp(&b.key));
    let model = onnx::ModelProto {
        ir_version: ONNX_IR_VERSION,
        producer_name: "rpsa".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: "deterministic policy: low + (tanh(mean(obs)) + 1) / 2 * (high - low)".into(),
        graph: Some(onnx::GraphProto {
            node: nodes,
            name: "policy".into(),
            initializer: inits,
            input: vec![value_info("obs", layout.obs_dim)],
            output: vec![value_info("action", layout.act_dim)],
        }),
        opset_import: vec![onnx::OperatorSetIdProto {
            domain: String::new(),
            version: ONNX_OPSET,
        }],
        metadata_props: meta,
    };
    Ok(model.encode_to_vec())
}

/// The policy in `format` (one of [`FORMATS`]).
pub fn encode(
    policy: &FlatPolicy,
    format: &str,
    extra: &BTreeMap<String, String>,
) -> Result<Vec<u8>, RlError> {
    match format {
        "safetensors" => to_safetensors(policy, extra),
        "onnx" => to_onnx(policy, extra),
        other => Err(bad(format!(
            "unknown format {other:?}; allowed: {}",
            FORMATS.join(", ")
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy() -> FlatPolicy {
        let l = ActorLayout::new(3, vec![5, 4], vec![-2.0, 0.0], vec![2.0, 1.5]).unwrap();
        let p: Vec<f32> = (0..l.dim())
            .map(|i| ((i * 37 % 23) as f32 - 11.0) / 13.0)
            .collect();
        FlatPolicy::new(l, &p).unwrap()
    }

    /// The tensors, read as PyTorch would (`x @ W.T + b`), give the policy's
    /// actions.
    #[test]
    fn torch_layout_computes_the_same_action() {
        let pi = policy();
        let t = torch_tensors(&pi);
        let names: Vec<&str> = t.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "trunk.0.weight",
                "trunk.0.bias",
                "trunk.1.weight",
                "trunk.1.bias",
                "mean.weight",
                "mean.bias"
            ]
        );
        assert_eq!(t[0].shape, [5, 3]);
        assert_eq!(t[4].shape, [2, 4]);
        let obs = [0.4, -1.1, 0.8];
        let linear = |x: &[f64], w: &NamedTensor, b: &NamedTensor| -> Vec<f64> {
            let (o, i) = (w.shape[0], w.shape[1]);
            (0..o)
                .map(|r| {
                    b.data[r] as f64 + (0..i).map(|c| w.data[r * i + c] as f64 * x[c]).sum::<f64>()
                })
                .collect()
        };
        let mut x = obs.to_vec();
        for k in 0..2 {
            x = linear(&x, &t[2 * k], &t[2 * k + 1])
                .into_iter()
                .map(|v| v.max(0.0))
                .collect();
        }
        let m = linear(&x, &t[4], &t[5]);
        let l = pi.layout();
        let mut got = [0.0; 2];
        pi.act(&obs, &mut got).unwrap();
        for j in 0..2 {
            let want = l.act_low[j] + (m[j].tanh() + 1.0) / 2.0 * (l.act_high[j] - l.act_low[j]);
            approx::assert_relative_eq!(got[j], want, epsilon = 1e-5);
        }
    }

    #[test]
    fn safetensors_round_trip_is_exact() {
        let pi = policy();
        let extra = BTreeMap::from([("policy".to_string(), "es_mean".to_string())]);
        let bytes = to_safetensors(&pi, &extra).unwrap();
        let (back, meta) = from_safetensors(&bytes).unwrap();
        assert_eq!(back.params(), pi.params());
        assert_eq!(back.layout(), pi.layout());
        assert_eq!(meta["policy"], "es_mean");
        assert_eq!(meta["format"], FORMAT);
        // The tensor data are the same bytes each time (the crate writes the
        // metadata map in its hash order, so the header's order may vary).
        let again = to_safetensors(&pi, &extra).unwrap();
        assert_eq!(again.len(), bytes.len());
        let n = bytes.len() - pi.params().len() * 4;
        assert_eq!(again[n..], bytes[n..]);
    }

    #[test]
    fn reserved_metadata_keys_are_refused() {
        let extra = BTreeMap::from([("hidden".to_string(), "[1]".to_string())]);
        let e = to_safetensors(&policy(), &extra).unwrap_err().to_string();
        assert!(e.contains("\"hidden\" is reserved"), "{e}");
        let mut keys: Vec<String> = metadata(policy().layout(), &BTreeMap::new())
            .unwrap()
            .into_keys()
            .collect();
        keys.sort();
        let mut want: Vec<&str> = RESERVED_KEYS.to_vec();
        want.sort();
        assert_eq!(keys, want);
    }

    #[test]
    fn foreign_or_damaged_files_are_named() {
        let pi = policy();
        let bytes = to_safetensors(&pi, &BTreeMap::new()).unwrap();
        // Cut anywhere: an error, never a panic.
        for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
            assert!(from_safetensors(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        // A safetensors file that is not a policy.
        let data = [0u8; 8];
        let v = TensorView::new(Dtype::F32, vec![2], &data).unwrap();
        let other = safetensors::tensor::serialize([("x", v)], None).unwrap();
        let e = from_safetensors(&other).unwrap_err().to_string();
        assert!(e.contains("not an rpsa policy file"), "{e}");
        // A non-finite weight.
        let mut t = torch_tensors(&pi);
        t[1].data[0] = f32::NAN;
        let raw: Vec<(String, Vec<usize>, Vec<u8>)> = t
            .into_iter()
            .map(|t| {
                (
                    t.name,
                    t.shape,
                    t.data.iter().flat_map(|x| x.to_le_bytes()).collect(),
                )
            })
            .collect();
        let views: Vec<_> = raw
            .iter()
            .map(|(n, s, b)| {
                (
                    n.clone(),
                    TensorView::new(Dtype::F32, s.clone(), b).unwrap(),
                )
            })
            .collect();
        let meta = metadata(pi.layout(), &BTreeMap::new()).unwrap();
        let nan = safetensors::tensor::serialize(views, Some(meta)).unwrap();
        let e = from_safetensors(&nan).unwrap_err().to_string();
        assert!(e.contains("non-finite"), "{e}");
    }

    /// The ONNX bytes decode back into the graph that was meant (prost's
    /// own decoder; onnxruntime runs it in the Python tests).
    #[test]
    fn onnx_model_decodes_with_the_expected_graph() {
        use prost::Message;
        let pi = policy();
        let bytes = to_onnx(&pi, &BTreeMap::new()).unwrap();
        let m = onnx::ModelProto::decode(bytes.as_slice()).unwrap();
        assert_eq!(m.ir_version, ONNX_IR_VERSION);
        let g = m.graph.unwrap();
        let ops: Vec<&str> = g.node.iter().map(|n| n.op_type.as_str()).collect();
        assert_eq!(
            ops,
            ["Gemm", "Relu", "Gemm", "Relu", "Gemm", "Tanh", "Mul", "Add"]
        );
        assert_eq!(g.node.last().unwrap().output, ["action"]);
        assert_eq!(g.initializer.len(), 8);
        let w0 = &g.initializer[0];
        assert_eq!(
            (w0.name.as_str(), w0.dims.as_slice()),
            ("trunk.0.weight", &[5i64, 3][..])
        );
        assert!(
            m.metadata_props
                .iter()
                .any(|p| p.key == "act_low" && p.value == "[-2.0,0.0]")
        );
    }
}
