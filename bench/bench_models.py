"""Reference-model speed: training tokens/s, generation tokens/s with and without the KV cache.

    python bench/bench_models.py                 # tiny on CPU, 1,000-token sequences
    python bench/bench_models.py --threads 1 --gen-tokens 1000 --train-steps 5

Also builds ``opt-350m`` (on the meta device: no memory) and prints its
parameter count; on a CUDA machine it runs one bf16 forward/backward step
of it (fused SDPA) and times training and cached generation there too.
Prints one line per figure.
"""

from __future__ import annotations

import argparse
import time

import torch

from rigbench.models.config import get_config
from rigbench.models.decoder import SkeletonModel
from rigbench.models.generate import JointGrammar, generate
from rigbench.tokenization import get_tokenizer


def _inputs(cfg, B, T, device):
    g = torch.Generator().manual_seed(0)
    pts = (torch.rand(B, cfg.n_points, 3, generator=g) - 0.5).to(device)
    nrm = torch.nn.functional.normalize(torch.randn(B, cfg.n_points, 3, generator=g), dim=-1).to(device)
    idx = torch.randint(0, 128, (B, T), generator=g).to(device)
    return pts, nrm, torch.zeros(B, dtype=torch.long, device=device), torch.full((B,), 80.0, device=device), idx


def bench_train(cfg, B: int, T: int, steps: int, device: str) -> float:
    """Tokens/s of forward + backward + AdamW step at batch B x T."""
    model = SkeletonModel(cfg).to(device).train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    pts, nrm, cls, n, idx = _inputs(cfg, B, T, device)
    cuda = device.startswith("cuda")

    def step():
        with torch.autocast("cuda", dtype=torch.bfloat16, enabled=cuda):
            _, loss, _ = model(pts, nrm, cls, n, idx, idx)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    step()  # warm-up (allocations, kernels)
    if cuda:
        torch.cuda.synchronize()
    t = time.perf_counter()
    for _ in range(steps):
        step()
    if cuda:
        torch.cuda.synchronize()
    return B * T * steps / (time.perf_counter() - t)


def bench_generate(cfg, n_tokens: int, use_cache: bool, device: str, grammar=None, B: int = 1) -> float:
    """Generated tokens/s for ``n_tokens`` new tokens per sequence (no early stop without a grammar)."""
    model = SkeletonModel(cfg).to(device).eval()
    pts, nrm, cls, _, _ = _inputs(cfg, B, 1, device)
    with torch.no_grad():
        cond, _ = model.condition(pts, nrm, cls, None, torch.zeros(B, dtype=torch.long, device=device))
    prompt = torch.full((B, 1), get_tokenizer("semantic").vocab.bos, dtype=torch.long, device=device)
    t = time.perf_counter()
    outs = generate(model, cond, prompt, n_tokens, grammar=grammar, greedy=True, use_cache=use_cache)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return sum(len(o) for o in outs) / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--gen-tokens", type=int, default=1000)
    ap.add_argument("--train-steps", type=int, default=5)
    ap.add_argument("--batch", type=int, default=8)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    tok = get_tokenizer("semantic")
    tiny = get_config("tiny", vocab_size=tok.vocab.size)
    print(f"torch {torch.__version__}, CPU threads {torch.get_num_threads()}")
    print(f"tiny: {SkeletonModel(tiny).n_params():,} parameters")
    T = args.gen_tokens
    rate = bench_train(tiny, args.batch, T, args.train_steps, "cpu")
    print(f"tiny train (CPU, batch {args.batch} x {T} tokens): {rate:,.0f} tokens/s")
    for cache in (True, False):
        rate = bench_generate(tiny, T, cache, "cpu")
        print(f"tiny generate {T} tokens (CPU, batch 1, KV cache {'on' if cache else 'off'}): {rate:,.1f} tokens/s")
    rate = bench_generate(tiny, T, True, "cpu", grammar=JointGrammar(tok))
    print(f"tiny generate <= {T} tokens (CPU, batch 1, KV cache on, grammar): {rate:,.1f} tokens/s")
    rate = bench_generate(tiny, T, True, "cpu", B=8)
    print(f"tiny generate {T} tokens (CPU, batch 8, KV cache on): {rate:,.1f} tokens/s")

    big = get_config("opt-350m", vocab_size=tok.vocab.size)
    with torch.device("meta"):
        n = SkeletonModel(big).n_params()
    print(f"opt-350m: builds, {n:,} parameters ({big.n_layer} layers, d={big.n_embd}, {big.n_head} heads)")
    if not torch.cuda.is_available():
        print("opt-350m forward/backward: skipped (no CUDA device)")
        return
    torch.backends.cuda.matmul.allow_tf32 = True
    name = torch.cuda.get_device_name()
    rate = bench_train(big, 4, 1024, 3, "cuda")
    print(f"opt-350m train ({name}, bf16, batch 4 x 1024 tokens): {rate:,.0f} tokens/s, "
          f"peak {torch.cuda.max_memory_allocated() / 2**30:.1f} GiB")
    for cache in (True, False):
        rate = bench_generate(big, T, cache, "cuda")
        print(f"opt-350m generate {T} tokens ({name}, fp32, batch 1, KV cache {'on' if cache else 'off'}): "
              f"{rate:,.1f} tokens/s")


if __name__ == "__main__":
    main()
