"""Benchmark of the latent space on this CPU: training step time per preset and decoder throughput.

    python bench/train.py [--threads 2] [--presets tiny default] [--steps 3] [--queries 65536]

Prints, all measured in this one run:
* the CPU's matmul GFLOP/s in fp32 and bf16 (square matmuls, the reference "peak");
* seconds per training step (coarse stage: encoder + coarse decoder with double backward; fine stage) of each
  preset on a synthetic batch of the preset's size, fp32 and bf16 autocast;
* decoder throughput (eval mode, no grad: what meshing spends its time on) in queries/s, fp32 vs bf16, and
  the achieved GFLOP/s as a fraction of the measured matmul rate.
"""
from __future__ import annotations

import argparse
import dataclasses
import time


def _best(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def matmul_gflops(dtype, n: int = 1024, repeats: int = 5) -> float:
    import torch

    a, b = torch.randn(n, n).to(dtype), torch.randn(n, n).to(dtype)
    return 2 * n ** 3 / _best(lambda: a @ b, repeats) / 1e9


def synthetic_batch(config, seed: int = 0):
    """Points on a random open cylinder and queries around it, shaped like a `TrainSet.batch`."""
    import torch

    g = torch.Generator().manual_seed(seed)
    b, n, q = config.batch_size, config.n_points, config.queries_per_garment
    t = torch.rand(b, n, generator=g) * 6.283
    h = torch.rand(b, n, generator=g) * 0.8 - 0.4
    r = 0.2 + 0.1 * torch.rand(b, 1, generator=g)
    pts = torch.stack([r * torch.cos(t), h, r * torch.sin(t)], -1)
    queries = torch.rand(b, q, 3, generator=g) * 2 - 1
    udf = (torch.rand(b, q, generator=g) * 0.12).clamp(max=0.1)
    grad = torch.nn.functional.normalize(torch.randn(b, q, 3, generator=g), dim=-1)
    return {"points": pts, "queries": queries, "udf": udf, "grad": grad}


def step_times(configs: dict, rounds: int) -> dict:
    """Best seconds per training step of each ``(label, stage) -> config``, timed in interleaved rounds.

    Interleaving (one step of each setup per round, best of the rounds) keeps a burst of load from other
    processes on a shared machine from spoiling one setup's numbers only.
    """
    import torch

    from wordrobe_lite.latent.models import GarmentUDF
    from wordrobe_lite.latent.train import _set_stage_mode, _stage_modules, stage_forward, training_step

    setups = {}
    for key, config in configs.items():
        stage = key[1]
        torch.manual_seed(0)
        model = GarmentUDF.from_config(config)
        _set_stage_mode(model, stage)
        opt = torch.optim.AdamW([p for m in _stage_modules(model, stage) for p in m.parameters()], lr=config.lr)
        fwd, batch = stage_forward(model, stage), synthetic_batch(config)
        training_step(fwd, opt, batch, config, stage, "cpu")  # warm-up
        setups[key] = (fwd, opt, batch, config, stage)
    best = {key: float("inf") for key in setups}
    for _ in range(rounds):
        for key, (fwd, opt, batch, config, stage) in setups.items():
            t = time.perf_counter()
            training_step(fwd, opt, batch, config, stage, "cpu")
            best[key] = min(best[key], time.perf_counter() - t)
    return best


def decoder_flops_per_query(config) -> float:
    """Multiply-adds x 2 of the decoder's linear layers per query (CBN and activations not counted)."""
    w, pe = config.decoder_width, 3 + 6 * config.n_freqs
    return 2.0 * (pe * w + 2 * config.decoder_blocks * w * w + w)


def decoder_throughput(config, n_queries: int, bf16: bool, repeats: int = 5, chunk: int | None = None) -> float:
    """Queries per second of the coarse decoder on ``n_queries`` points, ``chunk`` points per call (None: one)."""
    import torch

    from wordrobe_lite.latent.models import GarmentUDF

    torch.manual_seed(0)
    model = GarmentUDF.from_config(config).eval()
    z = torch.randn(1, config.latent_dim)
    q = torch.rand(1, n_queries, 3) * 2 - 1
    step = chunk or n_queries

    def run():
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            for s in range(0, n_queries, step):
                model.coarse(q[:, s : s + step], z)

    return n_queries / _best(run, repeats)


def main(argv=None) -> None:
    import torch

    from wordrobe_lite.config import LatentConfig
    from wordrobe_lite.latent.space import DECODE_CHUNK

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--presets", nargs="+", default=["tiny", "default"])
    ap.add_argument("--steps", type=int, default=4, help="timed rounds of training steps (best of)")
    ap.add_argument("--queries", type=int, default=65536, help="queries per decoder call")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s)")
    peak = {"fp32": matmul_gflops(torch.float32), "bf16": matmul_gflops(torch.bfloat16)}
    print(f"matmul 1024^3: fp32 {peak['fp32']:.1f} GFLOP/s, bf16 {peak['bf16']:.1f} GFLOP/s "
          f"(bf16/fp32 = {peak['bf16'] / peak['fp32']:.2f})")
    for name in args.presets:
        cfg = LatentConfig.preset(name)
        print(f"\n[{name}] {cfg.batch_size} garments x ({cfg.n_points} points, {cfg.queries_per_garment} queries), "
              f"k {cfg.k}, decoder {cfg.decoder_blocks} x {cfg.decoder_width}")
        configs = {(prec, stage): dataclasses.replace(cfg, bf16=prec == "bf16")
                   for prec in ("fp32", "bf16") for stage in ("coarse", "fine")}
        t = step_times(configs, args.steps)
        for prec in ("fp32", "bf16"):
            print(f"  train step {prec}: coarse {t[prec, 'coarse']:.3f} s, fine {t[prec, 'fine']:.3f} s")
        print(f"  train step bf16 / fp32 speed-up: coarse {t['fp32', 'coarse'] / t['bf16', 'coarse']:.2f}, "
              f"fine {t['fp32', 'fine'] / t['bf16', 'fine']:.2f}")
        fpq = decoder_flops_per_query(cfg)
        rates = {}
        for bf16 in (False, True):
            key = "bf16" if bf16 else "fp32"
            rates[key] = decoder_throughput(cfg, args.queries, bf16)
            gf = rates[key] * fpq / 1e9
            print(f"  decoder eval {key}: {rates[key] / 1e3:.0f} k queries/s = {gf:.1f} GFLOP/s "
                  f"({100 * gf / peak[key]:.0f}% of {key} matmul)")
        print(f"  decoder bf16 / fp32 speed-up: {rates['bf16'] / rates['fp32']:.2f}")
        chunked = decoder_throughput(cfg, args.queries, False, chunk=DECODE_CHUNK)
        print(f"  decoder eval fp32 in chunks of {DECODE_CHUNK} (LatentSpace decoding): {chunked / 1e3:.0f} k queries/s, "
              f"{chunked / rates['fp32']:.2f}x one call of {args.queries}")


if __name__ == "__main__":
    main()
