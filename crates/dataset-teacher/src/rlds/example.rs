//! `tf.train.Example`: the protobuf messages and a flat view of an episode's features.

use prost::Message;
use std::collections::BTreeMap;

/// `tf.train.Example { Features features = 1; }`.
#[derive(Clone, PartialEq, Message)]
pub struct Example {
    /// The features.
    #[prost(message, optional, tag = "1")]
    pub features: Option<Features>,
}

/// `tf.train.Features { map<string, Feature> feature = 1; }`.
#[derive(Clone, PartialEq, Message)]
pub struct Features {
    /// Feature name → value.
    #[prost(map = "string, message", tag = "1")]
    pub feature: std::collections::HashMap<String, Feature>,
}

/// `tf.train.Feature`: one of three lists.
#[derive(Clone, PartialEq, Message)]
pub struct Feature {
    /// The list.
    #[prost(oneof = "FeatureKind", tags = "1, 2, 3")]
    pub kind: Option<FeatureKind>,
}

/// The three list kinds of a feature.
#[derive(Clone, PartialEq, prost::Oneof)]
pub enum FeatureKind {
    /// `BytesList { repeated bytes value = 1; }`.
    #[prost(message, tag = "1")]
    BytesList(BytesList),
    /// `FloatList { repeated float value = 1 [packed]; }`.
    #[prost(message, tag = "2")]
    FloatList(FloatList),
    /// `Int64List { repeated int64 value = 1 [packed]; }`.
    #[prost(message, tag = "3")]
    Int64List(Int64List),
}

/// A list of byte strings.
#[derive(Clone, PartialEq, Message)]
pub struct BytesList {
    /// Values.
    #[prost(bytes = "vec", repeated, tag = "1")]
    pub value: Vec<Vec<u8>>,
}

/// A list of floats (packed or unpacked on the wire).
#[derive(Clone, PartialEq, Message)]
pub struct FloatList {
    /// Values.
    #[prost(float, repeated, tag = "1")]
    pub value: Vec<f32>,
}

/// A list of 64-bit integers (packed or unpacked on the wire).
#[derive(Clone, PartialEq, Message)]
pub struct Int64List {
    /// Values.
    #[prost(int64, repeated, tag = "1")]
    pub value: Vec<i64>,
}

/// A decoded feature value.
#[derive(Debug, Clone, PartialEq)]
pub enum FeatureValue {
    /// Byte strings (images, text).
    Bytes(Vec<Vec<u8>>),
    /// Floats.
    Floats(Vec<f32>),
    /// Integers (bools are stored as 0/1).
    Ints(Vec<i64>),
}

/// An episode's flattened features (`steps/observation/image`, `steps/is_first`, …).
pub type FeatureMap = BTreeMap<String, FeatureValue>;

/// Decodes a serialized `tf.train.Example` into a feature map.
pub fn decode_example(bytes: &[u8]) -> Result<FeatureMap, prost::DecodeError> {
    let example = Example::decode(bytes)?;
    let features = example.features.map(|f| f.feature).unwrap_or_default();
    Ok(features
        .into_iter()
        .map(|(name, feature)| {
            let value = match feature.kind {
                Some(FeatureKind::BytesList(list)) => FeatureValue::Bytes(list.value),
                Some(FeatureKind::FloatList(list)) => FeatureValue::Floats(list.value),
                Some(FeatureKind::Int64List(list)) => FeatureValue::Ints(list.value),
                None => FeatureValue::Bytes(Vec::new()),
            };
            (name, value)
        })
        .collect())
}

/// Serializes a feature map as a `tf.train.Example`.
pub fn encode_example(features: &FeatureMap) -> Vec<u8> {
    let feature = features
        .iter()
        .map(|(name, value)| {
            let kind = match value {
                FeatureValue::Bytes(v) => FeatureKind::BytesList(BytesList { value: v.clone() }),
                FeatureValue::Floats(v) => FeatureKind::FloatList(FloatList { value: v.clone() }),
                FeatureValue::Ints(v) => FeatureKind::Int64List(Int64List { value: v.clone() }),
            };
            (name.clone(), Feature { kind: Some(kind) })
        })
        .collect();
    Example { features: Some(Features { feature }) }.encode_to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unpacked_int64_lists_decode_like_packed_ones() {
        // Example{features{feature{key:"k" value{int64_list{value:[1,2] unpacked}}}}}, by hand:
        // Int64List unpacked: 08 01 08 02; Feature: 1a 04 <list>; entry: 0a 01 'k' 12 06 <feature>;
        // Features: 0a 0b <entry>; Example: 0a 0d <features>.
        let bytes = [0x0a, 0x0d, 0x0a, 0x0b, 0x0a, 0x01, b'k', 0x12, 0x06, 0x1a, 0x04, 0x08, 0x01, 0x08, 0x02];
        let map = decode_example(&bytes).unwrap();
        assert_eq!(map["k"], FeatureValue::Ints(vec![1, 2]));
        let reencoded = decode_example(&encode_example(&map)).unwrap();
        assert_eq!(reencoded, map);
    }
}
