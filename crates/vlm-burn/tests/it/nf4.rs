//! NF4 against bitsandbytes 0.50.2: the 64×128 golden (plain and double-quantised), every
//! quantised linear of the tiny SmolVLM checkpoint that transformers + bnb saved, the
//! checkpoint tensor round trip, bad inputs, and the matmul kernels against a float64 reference.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use safetensors::SafeTensors;
use safetensors::tensor::Dtype;
use vlm_burn::VlmError;
use vlm_burn::quant::kernel::{nf4_matmul_grad_input, nf4_matmul_portable};
use vlm_burn::quant::{
    Absmax, BnbParts, NF4_CODEBOOK, Nf4Matrix, Nf4Params, Nf4View, dynamic_map_signed, kernel_name, nf4_matmul,
};

fn nf4_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/fixtures/tiny_vlms/nf4")
}

fn read(path: PathBuf) -> Vec<u8> {
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn f32s(st: &SafeTensors, name: &str) -> Vec<f32> {
    let t = st.tensor(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(t.dtype(), Dtype::F32, "{name}");
    t.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
}

fn u8s(st: &SafeTensors, name: &str) -> Vec<u8> {
    let t = st.tensor(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(t.dtype(), Dtype::U8, "{name}");
    t.data().to_vec()
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn plain_golden_is_bit_exact() {
    let bytes = read(nf4_dir().join("nf4_golden.safetensors"));
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let w = f32s(&st, "weight");
    let m = Nf4Matrix::quantize(&w, 64, 128, Nf4Params { blocksize: 64, double_quant: false }).unwrap();
    assert_eq!(m.packed, u8s(&st, "plain.packed"));
    let Absmax::Plain(absmax) = &m.absmax else { panic!("plain absmax expected") };
    assert_eq!(bits(absmax), bits(&f32s(&st, "plain.absmax")));
    assert_eq!(bits(&NF4_CODEBOOK), bits(&f32s(&st, "plain.quant_map")));
    assert_eq!(bits(&m.dequantize()), bits(&f32s(&st, "plain.dequantized")));
}

#[test]
fn nested_golden_is_bit_exact() {
    let bytes = read(nf4_dir().join("nf4_golden.safetensors"));
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let w = f32s(&st, "weight");
    let m = Nf4Matrix::quantize(&w, 64, 128, Nf4Params::default()).unwrap();
    assert_eq!(m.packed, u8s(&st, "nested.packed"));
    let Absmax::Double { codes, absmax2, offset, map, blocksize2 } = &m.absmax else {
        panic!("double quantisation expected")
    };
    assert_eq!(*blocksize2, 256);
    assert_eq!(codes, &u8s(&st, "nested.absmax_q8"));
    assert_eq!(bits(absmax2), bits(&f32s(&st, "nested.absmax2")));
    assert_eq!(offset.to_bits(), f32s(&st, "nested.offset")[0].to_bits());
    assert_eq!(bits(map), bits(&f32s(&st, "nested.nested_quant_map")));
    assert_eq!(bits(&dynamic_map_signed()), bits(&f32s(&st, "nested.nested_quant_map")));
    assert_eq!(bits(&f32s(&st, "nested.quant_map")), bits(&NF4_CODEBOOK));
    assert_eq!(bits(&m.dequantize()), bits(&f32s(&st, "nested.dequantized")));
}

/// The tensors of `<prefix>.weight` in a bnb checkpoint.
fn bnb_parts(st: &SafeTensors, key: &str) -> BnbParts {
    let absmax = st.tensor(&format!("{key}.absmax")).unwrap();
    let nested = st.tensor(&format!("{key}.nested_absmax")).is_ok();
    BnbParts {
        packed: u8s(st, key),
        absmax: absmax.data().to_vec(),
        absmax_is_u8: absmax.dtype() == Dtype::U8,
        quant_map: f32s(st, &format!("{key}.quant_map")),
        nested_absmax: nested.then(|| f32s(st, &format!("{key}.nested_absmax"))),
        nested_quant_map: nested.then(|| f32s(st, &format!("{key}.nested_quant_map"))),
        quant_state_json: u8s(st, &format!("{key}.quant_state.bitsandbytes__nf4")),
    }
}

#[test]
fn every_linear_of_the_bnb_checkpoint_is_reproduced() {
    let float_bytes = read(nf4_dir().join("../smolvlm2_tiny/model.safetensors"));
    let float = SafeTensors::deserialize(&float_bytes).unwrap();
    let bnb_bytes = read(nf4_dir().join("smolvlm2_tiny_bnb4/model.safetensors"));
    let bnb = SafeTensors::deserialize(&bnb_bytes).unwrap();
    let mut keys: Vec<String> = bnb
        .names()
        .into_iter()
        .filter(|k| k.ends_with(".weight") && bnb.tensor(k).unwrap().dtype() == Dtype::U8)
        .map(|k| k.to_string())
        .collect();
    keys.sort();
    assert_eq!(keys.len(), 27, "quantised linears in the checkpoint");
    for key in &keys {
        let t = float.tensor(key).unwrap();
        let [rows, cols] = t.shape()[..] else { panic!("{key}: not 2-D") };
        let m = Nf4Matrix::quantize(&f32s(&float, key), rows, cols, Nf4Params::default()).unwrap();
        let ours = m.to_bnb_parts();
        let theirs = bnb_parts(&bnb, key);
        assert_eq!(ours.packed, theirs.packed, "{key}: packed codes");
        assert!(theirs.absmax_is_u8, "{key}");
        assert_eq!(ours.absmax, theirs.absmax, "{key}: absmax codes");
        assert_eq!(bits(ours.nested_absmax.as_ref().unwrap()), bits(theirs.nested_absmax.as_ref().unwrap()), "{key}");
        assert_eq!(bits(ours.nested_quant_map.as_ref().unwrap()), bits(theirs.nested_quant_map.as_ref().unwrap()));
        assert_eq!(bits(&ours.quant_map), bits(&theirs.quant_map));
        assert_eq!(
            String::from_utf8_lossy(&ours.quant_state_json),
            String::from_utf8_lossy(&theirs.quant_state_json),
            "{key}: quant state"
        );
        assert_eq!(Nf4Matrix::from_bnb_parts(&theirs).unwrap(), m, "{key}: loaded matrix");
    }
}

/// Reproducible values in `[-scale, scale)`, bell-shaped (a sum of two uniforms).
fn test_values(n: usize, seed: u64, scale: f32) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| (rng.random::<f32>() + rng.random::<f32>() - 1.0) * scale).collect()
}

#[test]
fn bnb_parts_round_trip() {
    for (rows, cols, double_quant) in [(64, 128, true), (64, 128, false), (7, 333, true), (300, 96, true)] {
        let w = test_values(rows * cols, rows as u64, 0.05);
        let m = Nf4Matrix::quantize(&w, rows, cols, Nf4Params { blocksize: 64, double_quant }).unwrap();
        let parts = m.to_bnb_parts();
        assert_eq!(parts.absmax_is_u8, double_quant);
        assert_eq!(Nf4Matrix::from_bnb_parts(&parts).unwrap(), m, "{rows}x{cols}");
    }
    let mut m = Nf4Matrix::quantize(&test_values(64 * 64, 1, 1.0), 64, 64, Nf4Params::default()).unwrap();
    m.source_dtype = "bfloat16".into();
    let parts = m.to_bnb_parts();
    assert!(String::from_utf8_lossy(&parts.quant_state_json).contains("\"dtype\": \"bfloat16\""));
    assert_eq!(Nf4Matrix::from_bnb_parts(&parts).unwrap(), m);
}

fn quant_error(parts: &BnbParts) -> String {
    match Nf4Matrix::from_bnb_parts(parts) {
        Err(VlmError::Quant(message)) => message,
        other => panic!("expected an nf4 error, got {other:?}"),
    }
}

#[test]
fn bad_checkpoint_tensors_are_refused_precisely() {
    let m = Nf4Matrix::quantize(&test_values(64 * 128, 3, 0.1), 64, 128, Nf4Params::default()).unwrap();
    let good = m.to_bnb_parts();

    let mut p = good.clone();
    p.quant_map[3] = 0.0;
    assert!(quant_error(&p).contains("not the NF4 code book"));

    let mut p = good.clone();
    p.quant_map.pop();
    assert!(quant_error(&p).contains("not the NF4 code book"));

    let mut p = good.clone();
    p.packed.truncate(4095);
    assert!(quant_error(&p).contains("4095 bytes"));

    let mut p = good.clone();
    p.absmax.pop();
    assert!(quant_error(&p).contains("absmax has 127 codes"));

    let mut p = good.clone();
    p.nested_absmax = Some(vec![]);
    assert!(quant_error(&p).contains("nested_absmax has 0 values"));

    let mut p = good.clone();
    p.nested_quant_map = None;
    assert!(quant_error(&p).contains("nested_quant_map is missing"));

    let mut p = good.clone();
    p.quant_state_json = String::from_utf8(p.quant_state_json).unwrap().replace("nf4", "fp4").into_bytes();
    assert!(quant_error(&p).contains("only nf4"));

    let mut p = good.clone();
    p.quant_state_json = b"{\"quant_type\": \"nf4\"".to_vec();
    assert!(quant_error(&p).contains("not JSON"));

    let mut p = good.clone();
    p.quant_state_json =
        String::from_utf8(p.quant_state_json).unwrap().replace("[64, 128]", "[64, 128, 1]").into_bytes();
    assert!(quant_error(&p).contains("not 2-D"));

    let mut p = good.clone();
    p.absmax_is_u8 = false;
    assert!(quant_error(&p).contains("double-quantised but absmax is float32"));

    let plain =
        Nf4Matrix::quantize(&test_values(64 * 128, 3, 0.1), 64, 128, Nf4Params { blocksize: 64, double_quant: false })
            .unwrap()
            .to_bnb_parts();
    let mut p = plain.clone();
    p.absmax.truncate(4 * 127);
    assert!(quant_error(&p).contains("127 blocks") || quant_error(&p).contains("bytes"));
    let mut p = plain;
    p.absmax[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(quant_error(&p).contains("non-finite"));
}

#[test]
fn bad_weights_are_refused() {
    let mut w = test_values(64 * 64, 4, 1.0);
    w[130] = f32::NAN;
    let e = Nf4Matrix::quantize(&w, 64, 64, Nf4Params::default()).unwrap_err().to_string();
    assert!(e.contains("element 130 (row 2, column 2) is NaN"), "{e}");
    w[130] = f32::NEG_INFINITY;
    let e = Nf4Matrix::quantize(&w, 64, 64, Nf4Params::default()).unwrap_err().to_string();
    assert!(e.contains("is -inf"), "{e}");
    let e = Nf4Matrix::quantize(&w[..100], 64, 64, Nf4Params::default()).unwrap_err().to_string();
    assert!(e.contains("100 values"), "{e}");
    let e = Nf4Matrix::quantize(&[], 0, 64, Nf4Params::default()).unwrap_err().to_string();
    assert!(e.contains("empty"), "{e}");
    let e = Nf4Matrix::quantize(&w, 64, 64, Nf4Params { blocksize: 48, double_quant: false }).unwrap_err().to_string();
    assert!(e.contains("block size 48"), "{e}");
}

/// `x · Wᵀ` in float64 from the dequantised weight, plus `Σ |x| |w|` per output (the scale that
/// float32 rounding errors are relative to).
fn reference(w: &[f32], rows: usize, cols: usize, x: &[f32], m: usize) -> (Vec<f64>, Vec<f64>) {
    let mut out = vec![0.0; m * rows];
    let mut mag = vec![0.0; m * rows];
    for j in 0..m {
        for r in 0..rows {
            for c in 0..cols {
                let p = f64::from(x[j * cols + c]) * f64::from(w[r * cols + c]);
                out[j * rows + r] += p;
                mag[j * rows + r] += p.abs();
            }
        }
    }
    (out, mag)
}

fn assert_close(got: &[f32], want: &[f64], mag: &[f64], what: &str) {
    assert_eq!(got.len(), want.len());
    for (i, ((&g, &w), &s)) in got.iter().zip(want).zip(mag).enumerate() {
        let tol = 1e-5 * s.max(1e-30);
        assert!((f64::from(g) - w).abs() <= tol, "{what}: element {i}: {g} vs {w} (tolerance {tol:e})");
    }
}

/// Shapes that cover the fast path (rows of whole blocks) and the general one: blocks straddling
/// rows, odd column counts (rows starting on a low nibble), blocks longer than a row.
const SHAPES: [(usize, usize, usize); 7] =
    [(48, 128, 64), (37, 100, 64), (13, 33, 32), (9, 64, 128), (70, 576, 64), (5, 7, 32), (16, 96, 32)];

#[test]
fn matmul_matches_float64_reference_on_all_paths() {
    eprintln!("nf4 kernel: {}", kernel_name());
    for (s, &(rows, cols, bs)) in SHAPES.iter().enumerate() {
        let w = test_values(rows * cols, 10 + s as u64, 0.1);
        let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params { blocksize: bs, double_quant: true }).unwrap();
        let absmax = q.absmax_f32();
        let view = Nf4View::new(&q.packed, &absmax, rows, cols, bs).unwrap();
        let deq = q.dequantize();
        for m in [1usize, 2, 3, 7, 8, 9, 64] {
            let x = test_values(m * cols, 100 + m as u64, 1.0);
            let (want, mag) = reference(&deq, rows, cols, &x, m);
            let mut fast = vec![f32::NAN; m * rows];
            nf4_matmul(view, &x, m, &mut fast);
            assert_close(&fast, &want, &mag, &format!("nf4_matmul {rows}x{cols}/{bs} m={m}"));
            let mut portable = vec![f32::NAN; m * rows];
            nf4_matmul_portable(view, &x, m, &mut portable);
            assert_close(&portable, &want, &mag, &format!("portable {rows}x{cols}/{bs} m={m}"));
            // Dispatched (AVX2 where present) against portable: the same 1e-5 relative bound.
            let as_f64: Vec<f64> = portable.iter().map(|&v| f64::from(v)).collect();
            assert_close(&fast, &as_f64, &mag, &format!("avx2 vs portable {rows}x{cols}/{bs} m={m}"));
        }
    }
}

#[test]
fn grad_input_matches_float64_reference() {
    for (s, &(rows, cols, bs)) in SHAPES.iter().enumerate() {
        let w = test_values(rows * cols, 20 + s as u64, 0.1);
        let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params { blocksize: bs, double_quant: false }).unwrap();
        let absmax = q.absmax_f32();
        let view = Nf4View::new(&q.packed, &absmax, rows, cols, bs).unwrap();
        let deq = q.dequantize();
        // g · W = (Wᵀ)·: the reference of `x · Wᵀ` with the transposed weight.
        let wt: Vec<f32> = (0..cols * rows).map(|i| deq[(i % rows) * cols + i / rows]).collect();
        for m in [1usize, 2, 7, 64] {
            let g = test_values(m * rows, 200 + m as u64, 1.0);
            let (want, mag) = reference(&wt, cols, rows, &g, m);
            let mut got = vec![f32::NAN; m * cols];
            nf4_matmul_grad_input(view, &g, m, &mut got);
            assert_close(&got, &want, &mag, &format!("grad_input {rows}x{cols}/{bs} m={m}"));
        }
    }
}

#[test]
fn large_matrix_quantises_consistently() {
    // More than 256 blocks: several absmax2 blocks and a partial last one.
    let (rows, cols) = (300, 576);
    let w = test_values(rows * cols, 77, 0.02);
    let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default()).unwrap();
    let Absmax::Double { absmax2, codes, .. } = &q.absmax else { panic!("double quantisation expected") };
    assert_eq!(codes.len(), 2700);
    assert_eq!(absmax2.len(), 11);
    let exact = Nf4Matrix::quantize(&w, rows, cols, Nf4Params { blocksize: 64, double_quant: false }).unwrap();
    let Absmax::Plain(plain) = &exact.absmax else { panic!("plain expected") };
    assert_eq!(exact.packed, q.packed, "double quantisation does not change the 4-bit codes");
    for (a, b) in q.absmax_f32().iter().zip(plain) {
        assert!((a - b).abs() <= 0.01 * b.abs() + 1e-6, "{a} vs {b}");
    }
}
