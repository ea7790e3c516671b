#!/usr/bin/env python3
"""Training throughput of torch + PEFT on a SmolVLM2 checkpoint or a text-only GGUF (SmolLM2), to set
beside `bt-train --json`.

Usage:
    python train_throughput.py MODEL_DIR RECORDS.jsonl [--steps N] [--batch-size B] [--rank R] [--alpha A]
                               [--threads T] [--per-example]
    python train_throughput.py --gguf FILE.gguf RECORDS.jsonl ...   (text records, e.g. bt-data paper-splits')

The records are bt-train's (one two-turn conversation per line, image paths relative to the file). With
--gguf the model and tokenizer are read from the GGUF (transformers dequantises it to float32) and the labels
are the answer tokens through <|im_end|>. A fresh LoRA
(all-linear, dropout 0) is trained with torch.optim.AdamW on the answer tokens only (the labels rule of
lora_train_step.py), in float32 on the CPU. The batch is the next B records in file order (wrapping), padded on the
right and run at once, or with --per-example one record at a time with the gradients accumulated, as bt-train does.
Records are preprocessed before timing; the first step is a warm-up and not timed. Prints one JSON object: seconds per step, answer (labelled) tokens/s and
real (non-padding) tokens/s, and the first batch's loss.
"""
import argparse
import json
import os
import time

import torch


def load_records(path):
    base = os.path.dirname(os.path.abspath(path))
    records = []
    with open(path) as f:
        for line in f:
            if not line.strip():
                continue
            msgs = json.loads(line)["messages"]
            user = next(m for m in msgs if m["role"] == "user")
            answer = "\n".join(p["text"] for p in next(m for m in msgs if m["role"] == "assistant")["content"])
            content, image = [], None
            for p in user["content"]:
                if p["type"] == "text":
                    content.append({"type": "text", "text": p["text"]})
                else:
                    from PIL import Image  # only image records need Pillow

                    content.append({"type": "image"})
                    image = Image.open(os.path.join(base, p["image"])).convert("RGB")
            records.append((content, image, answer))
    return records


def encode(proc, records):
    """One padded batch and its labels (answer tokens through <end_of_utterance>)."""
    eou = proc.tokenizer.convert_tokens_to_ids("<end_of_utterance>")
    texts, prompts, images = [], [], []
    for content, image, answer in records:
        user = {"role": "user", "content": content}
        asst = {"role": "assistant", "content": [{"type": "text", "text": answer}]}
        texts.append(proc.apply_chat_template([user, asst], add_generation_prompt=False, tokenize=False))
        prompts.append(proc.apply_chat_template([user], add_generation_prompt=True, tokenize=False))
        images.append([image] if image is not None else [])
    has_images = any(images)
    kwargs = dict(text=texts, return_tensors="pt", padding=True, add_special_tokens=False)
    if has_images:
        kwargs["images"] = images
    batch = proc(**kwargs)
    labels = torch.full_like(batch["input_ids"], -100)
    for i in range(len(records)):
        pk = dict(text=[prompts[i]], return_tensors="pt", add_special_tokens=False)
        if images[i]:
            pk["images"] = [images[i]]
        p_len = proc(**pk)["input_ids"].shape[1]
        ids = batch["input_ids"][i]
        n_real = int(batch["attention_mask"][i].sum())
        end = ids[p_len:n_real].tolist().index(eou) + 1
        labels[i, p_len:p_len + end] = ids[p_len:p_len + end]
    return batch, labels


def encode_text(tok, records):
    """The text-only batch for a GGUF chat model: answer tokens through <|im_end|> are the labels."""
    end = tok.convert_tokens_to_ids("<|im_end|>")
    texts, prompts = [], []
    for content, _, answer in records:
        user = {"role": "user", "content": "".join(p["text"] for p in content)}
        asst = {"role": "assistant", "content": answer}
        texts.append(tok.apply_chat_template([user, asst], tokenize=False))
        prompts.append(tok.apply_chat_template([user], add_generation_prompt=True, tokenize=False))
    batch = tok(text=texts, return_tensors="pt", padding=True, add_special_tokens=False)
    labels = torch.full_like(batch["input_ids"], -100)
    for i in range(len(records)):
        p_len = len(tok(prompts[i], add_special_tokens=False)["input_ids"])
        ids = batch["input_ids"][i]
        n_real = int(batch["attention_mask"][i].sum())
        stop = ids[p_len:n_real].tolist().index(end) + 1
        labels[i, p_len:p_len + stop] = ids[p_len:p_len + stop]
    return batch, labels


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model", nargs="?")
    ap.add_argument("records")
    ap.add_argument("--gguf", help="a text-only GGUF chat model instead of a SmolVLM2 directory")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--batch-size", type=int, default=6)
    ap.add_argument("--rank", type=int, default=16)
    ap.add_argument("--alpha", type=float, default=16)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--per-example", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    from peft import LoraConfig, get_peft_model

    if args.gguf:
        from transformers import AutoModelForCausalLM, AutoTokenizer

        where, name = os.path.dirname(os.path.abspath(args.gguf)), os.path.basename(args.gguf)
        proc = AutoTokenizer.from_pretrained(where, gguf_file=name)
        proc.padding_side = "right"
        if proc.pad_token is None:  # padding positions are masked out of attention and labels
            proc.pad_token = proc.eos_token
        base = AutoModelForCausalLM.from_pretrained(where, gguf_file=name, torch_dtype=torch.float32,
                                                    attn_implementation="eager")
        encode_batch = encode_text
    else:
        from transformers import AutoProcessor, SmolVLMForConditionalGeneration

        proc = AutoProcessor.from_pretrained(args.model)
        proc.tokenizer.padding_side = "right"
        base = SmolVLMForConditionalGeneration.from_pretrained(args.model, dtype=torch.float32,
                                                               attn_implementation="eager")
        encode_batch = encode
    model = get_peft_model(base, LoraConfig(r=args.rank, lora_alpha=args.alpha, lora_dropout=0.0,
                                            target_modules="all-linear", task_type="CAUSAL_LM"))
    model.eval()
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=2e-4, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.0)
    records = load_records(args.records)

    def batches(index):
        chosen = [records[(index * args.batch_size + j) % len(records)] for j in range(args.batch_size)]
        groups = [[r] for r in chosen] if args.per_example else [chosen]
        return [encode_batch(proc, g) for g in groups]

    # Tokenised and preprocessed before timing, as bt-train does before its first step.
    prepared = [batches(i) for i in range(args.steps + 1)]

    def step(index):
        encoded = prepared[index]
        n_labels = sum(int((lab[:, 1:] != -100).sum()) for _, lab in encoded)
        n_real = sum(int(b["attention_mask"].sum()) for b, _ in encoded)
        opt.zero_grad()
        total = 0.0
        for batch, labels in encoded:
            out = model(**batch)
            logits = out.logits[:, :-1].reshape(-1, out.logits.shape[-1])
            loss = torch.nn.functional.cross_entropy(logits, labels[:, 1:].reshape(-1), ignore_index=-100,
                                                     reduction="sum") / n_labels
            loss.backward()
            total += loss.item()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        return n_labels, n_real, total

    # With B = 0 the first batch's loss is the base model's: comparable with bt-train's step 1.
    _, _, first_loss = step(0)
    labels = real = 0
    start = time.perf_counter()
    for i in range(1, args.steps + 1):
        a, b, _ = step(i)
        labels += a
        real += b
    seconds = time.perf_counter() - start
    print(json.dumps({
        "steps": args.steps, "batch_size": args.batch_size, "per_example": args.per_example,
        "threads": args.threads, "rank": args.rank, "first_loss": first_loss,
        "seconds_per_step": seconds / args.steps,
        "answer_tokens_per_second": labels / seconds,
        "real_tokens_per_second": real / seconds,
        "torch": torch.__version__,
    }))


if __name__ == "__main__":
    main()
