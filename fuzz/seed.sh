#!/usr/bin/env bash
# Regenerates the seed corpora (fuzz/corpus/ is git-ignored). extract_parse_validate: the XML of
# the first case of each family (xml-, port-, script-, …) in
# crates/bt-validate/tests/fixtures/cases.jsonl, files of at most 1 KiB, plus one model answer
# with prose, a scene analysis and fences around the tree. scene_analysis and teacher_parse: that
# model answer. bddl_parse: the benchmark's BDDL problems (data/benchmarks/behavior1k/*/problem.bddl).
# gguf_header, safetensors_header and model_config: small files built from the tiny models of
# data/fixtures (see the Python at the end); with $MMBT_SMOLLM2_GGUF set, also the metadata of
# the real SmolLM2 GGUF with its token arrays cut short.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$here/corpus/extract_parse_validate"
mkdir -p "$out"
python3 - "$here/../crates/bt-validate/tests/fixtures/cases.jsonl" "$out" <<'PY'
import json, sys, pathlib
cases, out = sys.argv[1], pathlib.Path(sys.argv[2])
seen = set()
written = 0
for line in open(cases, encoding="utf-8"):
    case = json.loads(line)
    family = case["id"].rsplit("-", 1)[0]
    data = case["xml"].encode("utf-8", "surrogatepass")
    if family in seen or not data or len(data) > 1024:
        continue
    seen.add(family)
    (out / f"case-{case['id']}.xml").write_bytes(data)
    written += 1
answer = (
    "Sure! Here is the plan.\n```yaml\nscene_analysis:\n  target: \"cup\"\n  destination: \"table\"\n"
    "  expanded_instruction: \"Put the cup on the table\"\n  scene_context: a cup\n"
    "  expected_sequence: 'grasp, place'\n```\nPlan:\n```xml\n<root main_tree_to_execute=\"MainTree\">\n"
    "  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Grasp cup -->\n"
    "      <Action ID=\"GRASP\" obj=\"cup\"/>\n      <Action ID=\"PLACE_ON_TOP\" obj=\"table\"/>\n"
    "    </Sequence>\n  </BehaviorTree>\n</root>\n```\nDone."
)
(out / "model-answer.txt").write_text(answer, encoding="utf-8")
print(f"{written + 1} seeds in {out}")
for target in ("scene_analysis", "teacher_parse"):
    other = out.parent / target
    other.mkdir(parents=True, exist_ok=True)
    (other / "model-answer.txt").write_text(answer, encoding="utf-8")
PY
# strict_xml: the XML seeds above, and documents with a DTD, entities, CDATA, a BOM and names
# outside ASCII (what the fast path leaves to the strict check).
strict="$here/corpus/strict_xml"
mkdir -p "$strict"
cp "$out"/case-*.xml "$strict/"
printf '%s' "<?xml version='1.0' encoding='UTF-8' standalone='no'?><!DOCTYPE root SYSTEM 'bt.dtd' [<!ENTITY obj 'cup'><!ENTITY step '<Action ID=\"GRASP\" obj=\"&obj;\"/>'><!ENTITY % p 'x'><!ELEMENT root ANY><!-- c --><?pi x?>]><root><BehaviorTree ID='M'><Sequence>&step;<Action ID='PLACE' obj='&obj;&#x20;'/></Sequence></BehaviorTree></root>" >"$strict/dtd-entities.xml"
printf '\xef\xbb\xbf%s' "<root><Séquence nom='é'><![CDATA[a < b]]><?note ok?><p:GRASP xmlns:p='urn:p' p:obj='x'/></Séquence></root>" >"$strict/bom-cdata-unicode.xml"

mkdir -p "$here/corpus/bddl_parse"
for problem in "$here"/../data/benchmarks/behavior1k/*/problem.bddl; do
    cp "$problem" "$here/corpus/bddl_parse/$(basename "$(dirname "$problem")").bddl"
done

python3 - "$here/corpus" "$here/../data/fixtures" "${MMBT_SMOLLM2_GGUF:-}" <<'PY'
import json, pathlib, struct, sys

corpus, fixtures, real_gguf = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3]
tiny = fixtures / "tiny_vlms"
smollm2 = json.loads((fixtures / "smollm2" / "reference.json").read_text(encoding="utf-8"))["gguf_metadata"]


def write(target, name, data):
    out = corpus / target
    out.mkdir(parents=True, exist_ok=True)
    (out / name).write_bytes(data)


# --- GGUF (version 3; metadata value types: 4 u32, 5 i32, 6 f32, 7 bool, 8 string, 9 array, 10 u64) ---
def gguf_str(s):
    b = s.encode("utf-8")
    return struct.pack("<Q", len(b)) + b


SCALAR = {4: "<I", 5: "<i", 6: "<f", 10: "<Q", 0: "<B", 1: "<b", 2: "<H", 3: "<h", 11: "<q", 12: "<d"}


def gguf_value(kind, value):
    if kind == 8:
        return gguf_str(value)
    if kind == 7:
        return bytes([1 if value else 0])
    if kind == 9:
        item, items = value
        return struct.pack("<IQ", item, len(items)) + b"".join(gguf_value(item, v) for v in items)
    return struct.pack(SCALAR[kind], value)


def gguf_file(metadata, tensors, alignment=32):
    """metadata: [(key, kind, value)]; tensors: [(name, ne, ggml type, data bytes)]."""
    out = b"GGUF" + struct.pack("<IQQ", 3, len(tensors), len(metadata))
    for key, kind, value in metadata:
        out += gguf_str(key) + struct.pack("<I", kind) + gguf_value(kind, value)
    offset, data = 0, b""
    for name, ne, ggml_type, payload in tensors:
        out += gguf_str(name) + struct.pack("<I", len(ne)) + b"".join(struct.pack("<Q", d) for d in ne)
        out += struct.pack("<IQ", ggml_type, offset)
        padded = payload + b"\0" * (-len(payload) % alignment)
        data += padded
        offset += len(padded)
    return out + b"\0" * (-len(out) % alignment) + data


def byte_level_alphabet():
    """GPT-2's printable stand-ins for the 256 byte values (bytes_to_unicode)."""
    keep = list(range(ord("!"), ord("~") + 1)) + list(range(0xA1, 0xAD)) + list(range(0xAE, 0x100))
    chars, extra = [], 0
    for b in range(256):
        if b in keep:
            chars.append(chr(b))
        else:
            chars.append(chr(256 + extra))
            extra += 1
    return chars


def f32s(n, scale=0.01):
    return b"".join(struct.pack("<f", scale * ((i % 7) - 3)) for i in range(n))


def f16s(n):
    return b"".join(struct.pack("<e", 0.01 * ((i % 5) - 2)) for i in range(n))


def bf16s(n):
    return b"".join(struct.pack("<f", 0.01 * ((i % 5) - 2))[2:] for i in range(n))


def q_blocks(n, block_bytes):
    """`n` weights of a 32-weight block type: an f16 scale 0.01, then the code bytes."""
    return (struct.pack("<e", 0.01) + bytes(range(block_bytes - 2))) * (n // 32)


specials = ["<|endoftext|>", "<|im_start|>", "<|im_end|>"]
tokens = specials + byte_level_alphabet() + ["Ġt", "he", "Ġthe"]
merges = ["Ġ t", "h e", "Ġt he"]
token_types = [3] * len(specials) + [1] * (len(tokens) - len(specials))
llama_metadata = [
    ("general.architecture", 8, "llama"),
    ("general.alignment", 4, 32),
    ("llama.block_count", 4, 1),
    ("llama.context_length", 4, 64),
    ("llama.embedding_length", 4, 8),
    ("llama.feed_forward_length", 4, 32),
    ("llama.attention.head_count", 4, 2),
    ("llama.attention.head_count_kv", 4, 1),
    ("llama.rope.dimension_count", 4, 4),
    ("llama.rope.freq_base", 6, 10000.0),
    ("llama.attention.layer_norm_rms_epsilon", 6, 1e-5),
    ("llama.vocab_size", 4, len(tokens)),
]
tokenizer_metadata = [
    ("tokenizer.ggml.model", 8, "gpt2"),
    ("tokenizer.ggml.tokens", 9, (8, tokens)),
    ("tokenizer.ggml.merges", 9, (8, merges)),
    ("tokenizer.ggml.token_type", 9, (5, token_types)),
    ("tokenizer.ggml.bos_token_id", 4, 1),
    ("tokenizer.ggml.eos_token_id", 4, 2),
    ("tokenizer.ggml.add_bos_token", 7, False),
    ("tokenizer.chat_template", 8, smollm2["chat_template"]),
]
# ggml types: 0 F32, 1 F16, 2 Q4_0, 3 Q4_1, 8 Q8_0, 30 BF16. GGUF dimensions are innermost first.
hidden, ffn, kv = 8, 32, 4
tiny_tensors = [
    ("token_embd.weight", [hidden, len(tokens)], 0, f32s(hidden * len(tokens))),
    ("output_norm.weight", [hidden], 0, f32s(hidden, 1.0)),
    ("blk.0.attn_norm.weight", [hidden], 0, f32s(hidden, 1.0)),
    ("blk.0.ffn_norm.weight", [hidden], 1, f16s(hidden)),
    ("blk.0.attn_q.weight", [hidden, hidden], 2, q_blocks(hidden * hidden, 18)),
    ("blk.0.attn_k.weight", [hidden, kv], 8, q_blocks(hidden * kv, 34)),
    ("blk.0.attn_v.weight", [hidden, kv], 3, q_blocks(hidden * kv, 20)),
    ("blk.0.attn_output.weight", [hidden, hidden], 30, bf16s(hidden * hidden)),
    ("blk.0.ffn_gate.weight", [hidden, ffn], 3, q_blocks(hidden * ffn, 20)),
    ("blk.0.ffn_up.weight", [hidden, ffn], 2, q_blocks(hidden * ffn, 18)),
    ("blk.0.ffn_down.weight", [ffn, hidden], 8, q_blocks(hidden * ffn, 34)),
]
write("gguf_header", "tiny-llama.gguf", gguf_file(llama_metadata + tokenizer_metadata, tiny_tensors))
write("gguf_header", "tiny-llama-tied.gguf", gguf_file(llama_metadata + tokenizer_metadata, tiny_tensors[:3]))
write("gguf_header", "no-tensors.gguf", gguf_file([("general.architecture", 8, "llama")], []))


def gguf_metadata(path, keep=1000):
    """The metadata of a real GGUF file, token arrays cut to their first `keep` entries and the
    merges to those among the kept tokens."""
    with open(path, "rb") as f:
        def read(n):
            return f.read(n)

        def string():
            (n,) = struct.unpack("<Q", read(8))
            return read(n).decode("utf-8")

        def value(kind):
            if kind == 8:
                return string()
            if kind == 7:
                return read(1)[0] != 0
            if kind == 9:
                item, n = struct.unpack("<IQ", read(12))
                items = [value(item) for _ in range(n)]
                return (item, items[:keep])
            fmt = SCALAR[kind]
            return struct.unpack(fmt, read(struct.calcsize(fmt)))[0]

        assert read(4) == b"GGUF"
        _version, _n_tensors, n_kv = struct.unpack("<IQQ", read(20))
        entries = []
        for _ in range(n_kv):
            key = string()
            (kind,) = struct.unpack("<I", read(4))
            entries.append((key, kind, value(kind)))
    kept = set(dict((k, v) for k, _, v in entries)["tokenizer.ggml.tokens"][1])
    for i, (key, kind, value) in enumerate(entries):
        if key == "tokenizer.ggml.merges":
            pairs = [m.split(" ", 1) for m in value[1]]
            merges = [" ".join(p) for p in pairs if len(p) == 2 and {p[0], p[1], p[0] + p[1]} <= kept]
            entries[i] = (key, kind, (value[0], merges))
    return entries


if real_gguf and pathlib.Path(real_gguf).is_file():
    real = gguf_metadata(real_gguf)
    write("gguf_header", "smollm2-metadata.gguf", gguf_file(real, tiny_tensors))


# --- safetensors: tensors of the tiny models' checkpoints, repacked while they fit 16 KiB ---
def safetensors_file(tensors, metadata=None):
    """tensors: [(name, dtype, shape, data bytes)]."""
    header, data = {}, b""
    if metadata is not None:
        header["__metadata__"] = metadata
    for name, dtype, shape, payload in tensors:
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [len(data), len(data) + len(payload)]}
        data += payload
    text = json.dumps(header, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + data


def fixture_tensors(path, budget=16 * 1024):
    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    metadata = header.pop("__metadata__", None)
    picked, used = [], 0
    for name, info in sorted(header.items(), key=lambda kv: kv[1]["data_offsets"][0]):
        start, end = info["data_offsets"]
        if used + end - start <= budget:
            picked.append((name, info["dtype"], info["shape"], raw[8 + n + start : 8 + n + end]))
            used += end - start
    return picked, metadata


for name, path in [
    ("smolvlm2-tiny", tiny / "smolvlm2_tiny" / "model.safetensors"),
    ("smolvlm2-tiny-bf16", tiny / "smolvlm2_tiny" / "model_bf16.safetensors"),
    ("gemma3-tiny", tiny / "gemma3_tiny" / "model.safetensors"),
    ("qwen2-5-vl-tiny", tiny / "qwen2_5_vl_tiny" / "model.safetensors"),
    ("smolvlm2-tiny-bnb4", tiny / "nf4" / "smolvlm2_tiny_bnb4" / "model.safetensors"),
]:
    tensors, metadata = fixture_tensors(path)
    write("safetensors_header", f"{name}.safetensors", safetensors_file(tensors, metadata))
mixed = [
    ("f32", "F32", [2, 3], f32s(6)),
    ("f16", "F16", [4], f16s(4)),
    ("bf16", "BF16", [2, 2], bf16s(4)),
    ("codes", "U8", [8], bytes(range(8))),
    ("ids", "I64", [1], struct.pack("<q", 7)),
    ("empty", "F32", [0, 4], b""),
    ("scalar", "F32", [], f32s(1)),
]
write("safetensors_header", "mixed-dtypes.safetensors", safetensors_file(mixed, {"format": "pt"}))


# --- model directories: config.json NUL tokenizer_config.json NUL chat_template.jinja NUL chat_template.json ---
def model_dir(*parts):
    return b"\0".join(parts)


for model in ["smolvlm2_tiny", "gemma3_tiny", "qwen2_5_vl_tiny"]:
    d, stem_of_model = tiny / model, model.replace("_", "-")
    tokenizer_config = (d / "tokenizer_config.json").read_bytes()
    jinja = (d / "chat_template.jinja").read_bytes()
    for config in ["config.json", "config_hub.json"]:
        stem = config.removesuffix(".json").replace("_", "-")
        write("model_config", f"{stem_of_model}-{stem}.bin", model_dir((d / config).read_bytes(), tokenizer_config, jinja))
    with_template = json.loads(tokenizer_config)
    with_template["chat_template"] = jinja.decode("utf-8")
    write(
        "model_config",
        f"{stem_of_model}-template-in-tokenizer-config.bin",
        model_dir((d / "config.json").read_bytes(), json.dumps(with_template).encode("utf-8")),
    )
    template_json = json.dumps({"chat_template": jinja.decode("utf-8")}).encode("utf-8")
    write(
        "model_config",
        f"{stem_of_model}-chat-template-json.bin",
        model_dir((d / "config.json").read_bytes(), tokenizer_config, b"", template_json),
    )
write(
    "model_config",
    "smolvlm2-tiny-bnb4-config.bin",
    (tiny / "nf4" / "smolvlm2_tiny_bnb4" / "config.json").read_bytes(),
)
llama_config = {
    "model_type": "llama",
    "hidden_size": smollm2["llama.embedding_length"],
    "intermediate_size": smollm2["llama.feed_forward_length"],
    "num_hidden_layers": smollm2["llama.block_count"],
    "num_attention_heads": smollm2["llama.attention.head_count"],
    "num_key_value_heads": smollm2["llama.attention.head_count_kv"],
    "max_position_embeddings": smollm2["llama.context_length"],
    "rope_theta": smollm2["llama.rope.freq_base"],
    "rms_norm_eps": 1e-5,
    "vocab_size": smollm2["llama.vocab_size"],
    "tie_word_embeddings": True,
}
named_templates = {
    "bos_token": "<|im_start|>",
    "eos_token": {"content": "<|im_end|>"},
    "chat_template": [{"name": "default", "template": smollm2["chat_template"]}],
}
write(
    "model_config",
    "smollm2-llama.bin",
    model_dir(json.dumps(llama_config).encode("utf-8"), json.dumps(named_templates).encode("utf-8")),
)
for target in ["gguf_header", "safetensors_header", "model_config"]:
    print(f"{len(list((corpus / target).iterdir()))} seeds in {corpus / target}")
PY
