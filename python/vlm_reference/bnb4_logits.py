#!/usr/bin/env python3
"""Reference logits of the tiny SmolVLM2 with NF4 weights, as transformers + bitsandbytes compute them.

Usage:  python bnb4_logits.py [TINY_DIR]     (default: <repo>/data/fixtures/tiny_vlms)

The float model of TINY_DIR/smolvlm2_tiny gets every linear of TINY_DIR/nf4/smolvlm2_tiny_bnb4 dequantised the way
`Linear4bit` does on GPU: code_book[nibble(i)] * absmax[i // blocksize] over the flattened weight, with absmax decoded
by bitsandbytes' own `dequantize_blockwise` + offset. (bitsandbytes 0.50.2's CPU `dequantize_4bit` splits blocks per
row, which is wrong when in_features < blocksize, e.g. the vision MLP's 32 inputs, and its CPU Linear4bit forward
fails on those shapes.) Inputs: the golden input_ids / pixel_values of smolvlm2_tiny.
Writes TINY_DIR/nf4/bnb4_logits_golden.safetensors (`logits_bnb_nf4` [61, 428]).
"""
import os
import sys

import torch
import bitsandbytes.functional as F
from bitsandbytes.functional import QuantState
from safetensors.torch import load_file, save_file
from transformers import SmolVLMForConditionalGeneration

HERE = os.path.dirname(os.path.abspath(__file__))
TINY = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "data", "fixtures", "tiny_vlms")
STATE = ".quant_state.bitsandbytes__nf4"


def main():
    g = load_file(os.path.join(TINY, "smolvlm2_tiny", "golden.safetensors"))
    sd = load_file(os.path.join(TINY, "nf4", "smolvlm2_tiny_bnb4", "model.safetensors"))
    model = SmolVLMForConditionalGeneration.from_pretrained(os.path.join(TINY, "smolvlm2_tiny"), dtype=torch.float32,
                                                            attn_implementation="eager").eval()
    params = dict(model.named_parameters())
    for key in [k for k in sd if k.endswith(STATE)]:
        p = key[: -len(STATE)]
        st = QuantState.from_dict({k[len(p) + 1:]: v for k, v in sd.items() if k.startswith(p + ".")},
                                  device=torch.device("cpu"))
        absmax = F.dequantize_blockwise(st.absmax, st.state2) + st.offset if st.nested else st.absmax
        packed = sd[p].reshape(-1)
        codes = torch.stack([packed >> 4, packed & 0xF], 1).reshape(-1)[: st.shape.numel()].long()
        flat = st.code[codes] * absmax.float().repeat_interleave(st.blocksize)[: codes.numel()]
        with torch.no_grad():
            params[p].copy_(flat.reshape(st.shape))
    ids = g["input_ids"].long().reshape(1, -1)
    pv = g["pixel_values"].float()
    pv = pv[None] if pv.dim() == 4 else pv
    with torch.no_grad():
        logits = model(input_ids=ids, pixel_values=pv).logits[0].float()
    save_file({"logits_bnb_nf4": logits.contiguous()}, os.path.join(TINY, "nf4", "bnb4_logits_golden.safetensors"),
              metadata={"format": "pt"})
    print("max |logits - f32 logits|", (logits - g["logits"]).abs().max().item())


if __name__ == "__main__":
    main()
