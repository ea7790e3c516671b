//! Arbitrary bytes as a safetensors file (`vlm_burn::loading::safetensors`): the header is read
//! and checked, then every tensor it names is looked up and decoded to f32. Beyond "no panic":
//! a float tensor decodes to as many values as its shape multiplies to, a tensor of another
//! dtype is refused as unsupported, and the raw bytes of a U8 tensor are its stored bytes.

#![no_main]

use libfuzzer_sys::fuzz_target;
use vlm_burn::VlmError;
use vlm_burn::loading::WeightSource;
use vlm_burn::loading::safetensors::SafetensorsSource;

fuzz_target!(|data: &[u8]| {
    let Ok(source) = SafetensorsSource::from_bytes("fuzz.safetensors", data.to_vec()) else { return };
    for name in source.names() {
        let shape = source.shape(&name).expect("a listed name has a shape");
        let (dtype, bytes) = source.bytes(&name).expect("a listed name has bytes");
        let elements = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d)).expect("a read header's sizes fit");
        assert_eq!(bytes.len() * 8, elements * dtype.bitsize(), "{name}: {dtype:?} {shape:?}");
        match source.read(&name) {
            Ok(tensor) => {
                assert_eq!(tensor.shape, shape, "{name}");
                assert_eq!(tensor.data.len(), elements, "{name}: {dtype:?} {shape:?}");
            }
            Err(VlmError::UnsupportedDtype { .. }) => {}
            Err(other) => panic!("{name}: {other}"),
        }
        if let Some(raw) = source.u8_bytes(&name) {
            assert_eq!(raw, bytes, "{name}");
        }
    }
});
