//! Arbitrary bytes as a GGUF file (`vlm_burn::loading::gguf`): the header, metadata and tensor
//! table, then what `ChatModel::open` takes from a GGUF short of building the model: every
//! tensor decoded, the Llama config, the tokenizer, the chat template, and every tensor served
//! under its Hugging Face name (q/k rows reordered), as f32 and in its quantised blocks. Beyond
//! "no panic": a file that parses lists tensors whose bytes lie inside it, and each decodes to as
//! many values as its dimensions multiply to; a tensor served in blocks decodes to exactly the
//! values served as f32, and its GEMV with a vector of ones sums each decoded row; a config that
//! reads keeps its sizes inside the documented limits and its heads consistent.

#![no_main]

use libfuzzer_sys::fuzz_target;
use mmbt_fuzz::{assert_llama_config, render_conversation};
use vlm_burn::loading::WeightSource;
use vlm_burn::loading::gguf::{GgufFile, GgufSource};
use vlm_burn::models::llama::LlamaConfig;
use vlm_burn::processing::{ChatTemplate, TextTokenizer};
use vlm_burn::quant::ggml::ggml_matmul;

fuzz_target!(|data: &[u8]| {
    let Ok(file) = GgufFile::from_bytes("fuzz.gguf", data.to_vec()) else { return };
    for (name, info) in &file.tensors {
        let end = info.offset.checked_add(info.len);
        assert!(
            end.is_some_and(|end| end <= data.len()),
            "tensor {name} ({info:?}) lies outside the {} bytes",
            data.len()
        );
        let values = file.decode(name).expect("a listed tensor decodes");
        assert_eq!(values.len(), info.ne.iter().product::<usize>(), "tensor {name} ({info:?})");
    }
    if let Ok(tokenizer) = TextTokenizer::from_gguf(&file)
        && let Ok(ids) = tokenizer.encode("Put the cup <|im_start|>on the table.", false)
    {
        assert!(ids.iter().all(|&id| (id as usize) < tokenizer.vocab_size()), "ids {ids:?} beyond the vocabulary");
        let _ = tokenizer.decode(&ids, true);
    }
    if let Some(source) = file.get("tokenizer.chat_template").ok().and_then(|v| v.as_str())
        && let Ok(template) = ChatTemplate::new(source, "fuzz.gguf")
    {
        render_conversation(&template);
    }
    let heads = match LlamaConfig::from_gguf(&file) {
        Ok(config) => {
            assert_llama_config(&config);
            (config.num_heads, config.num_kv_heads)
        }
        // The reordering of q/k rows is still worth reaching without a config.
        Err(_) => (2, 1),
    };
    let Ok(source) = GgufSource::new(file, heads.0, heads.1) else { return };
    for name in source.names() {
        let shape = source.shape(&name).expect("a listed name has a shape");
        let Ok(tensor) = source.read(&name) else { continue };
        assert_eq!(tensor.shape, shape, "{name}");
        assert_eq!(tensor.data.len(), shape.iter().product::<usize>(), "{name}");
        let Ok(Some(blocks)) = source.ggml_matrix(&name) else { continue };
        assert_eq!([blocks.rows, blocks.cols][..], shape[..], "{name}");
        let decoded = blocks.dequantize();
        let same = decoded.iter().zip(&tensor.data).all(|(a, b)| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
        assert!(same && decoded.len() == tensor.data.len(), "{name}: blocks decode to other values than the f32 read");
        if blocks.cols <= 1 << 16 && blocks.rows * blocks.cols <= 1 << 16 {
            let mut out = vec![0.0f32; blocks.rows];
            ggml_matmul(blocks.view(), &vec![1.0; blocks.cols], 1, &mut out);
            for (r, (got, row)) in out.iter().zip(decoded.chunks_exact(blocks.cols.max(1))).enumerate() {
                let want: f32 = row.iter().sum();
                let close = (got - want).abs() <= 1e-3 * (1.0 + row.iter().map(|v| v.abs()).sum::<f32>());
                assert!(close || !want.is_finite() || !got.is_finite(), "{name} row {r}: GEMV {got}, decoded sum {want}");
            }
        }
    }
});
