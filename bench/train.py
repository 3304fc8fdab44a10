"""Benchmark of the latent space on this CPU: training step time per preset and decoding throughput.

    python bench/train.py [--threads 2] [--presets tiny default] [--steps 4] [--queries 65536] [--decoder cbn]
    python bench/train.py --presets default --reference REF     # this step vs models.py at git commit or tag REF

Prints, all measured in this one run:
* the CPU's matmul GFLOP/s in fp32 and bf16 (square matmuls, the reference "peak");
* seconds per training step (coarse stage: encoder + coarse decoder with double backward; fine stage) of each
  preset (CBN or grid decoder) on a synthetic batch of the preset's size (``queries_per_garment`` plus
  ``hard_negatives`` queries per garment, the shape a real batch has), fp32 and bf16 autocast;
* decoding throughput of what meshing calls: ``LatentSpace.udf_function(z)`` of a freshly built model (eval
  mode) at the FINE level (coarse + fine decoder), in batches of 65536 points like ``extract_mesh``, values
  under no_grad and values + autograd gradients, fp32 vs bf16, in queries/s; the achieved GFLOP/s as a
  fraction of the measured matmul rate (FLOP counts of bench/decode.py); the per-garment set-up of
  ``udf_function`` (folding the CBN decoders / decoding the feature grids); and udf_function with its shipped
  ``DECODE_CHUNK`` against one decoder call per 65536-point batch.
* with ``--reference COMMIT``: the same training steps (same weights, same batch, interleaved rounds) through
  ``wordrobe_lite/latent/models.py`` of that commit (read with ``git show``) and through this checkout's, and
  the ratio: the speed-up of the implementation at the same maths (the networks and losses are unchanged; a
  test checks the two layers agree).

Every ratio is between numbers of this run; nothing is asserted on timings.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import time
from pathlib import Path

#: Points per udf_fn call in `wordrobe_lite.meshing.extract_mesh` (the ``MeshingConfig.batch_size`` default).
MESHING_BATCH = 65536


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
    """Points on a random open cylinder and queries around it, shaped like a `TrainSet.batch`: ``batch_size``
    garments of ``n_points`` points and ``queries_per_garment + hard_negatives`` queries (a real batch appends the
    hard negatives when it holds more than one garment; their labels cost data time, not step time)."""
    import torch

    g = torch.Generator().manual_seed(seed)
    b, n = config.batch_size, config.n_points
    q = config.queries_per_garment + (config.hard_negatives if b > 1 else 0)
    t = torch.rand(b, n, generator=g) * 6.283
    h = torch.rand(b, n, generator=g) * 0.8 - 0.4
    r = 0.2 + 0.1 * torch.rand(b, 1, generator=g)
    pts = torch.stack([r * torch.cos(t), h, r * torch.sin(t)], -1)
    queries = torch.rand(b, q, 3, generator=g) * 2 - 1
    udf = (torch.rand(b, q, generator=g) * 0.12).clamp(max=0.1)
    grad = torch.nn.functional.normalize(torch.randn(b, q, 3, generator=g), dim=-1)
    return {"points": pts, "queries": queries, "udf": udf, "grad": grad}


def stage_batch(config, stage: str) -> dict:
    """A synthetic batch as the training loop builds it: the coarse batch carries L_consist's second point set
    when the config uses it."""
    import torch

    batch = synthetic_batch(config)
    if stage == "coarse" and config.latent_consistency > 0:
        perm = torch.randperm(config.n_points, generator=torch.Generator().manual_seed(1))
        batch["points2"] = batch["points"][:, perm]
    return batch


def _step_setup(model, config, stage: str, batch: dict):
    """What one timed training step needs, ``(step, config, stage)``, with one warm-up step already taken: the
    model in the stage's train/eval modes and an AdamW over the stage's parameters, as ``train_latent`` does, and
    the code queue of L_latent when the config keeps one."""
    import torch

    from wordrobe_lite.latent.train import (_set_stage_mode, _stage_modules, stage_forward, stage_level,
                                            training_step)

    _set_stage_mode(model, stage, config.single_stage)
    params = [p for m in _stage_modules(model, stage, config.single_stage) for p in m.parameters()]
    opt = torch.optim.AdamW(params, lr=config.lr)
    fwd = stage_forward(model, stage, stage_level(config, stage))
    queue = [torch.zeros(config.latent_queue, config.latent_dim)] if config.latent_queue else None

    def step():
        training_step(fwd, opt, batch, config, stage, "cpu", queue)

    step()  # warm-up
    return step


def _interleaved_best(steps: dict, rounds: int) -> dict:
    """Best seconds of each ``key -> step()`` over ``rounds`` rounds of one call each.

    Interleaving (one step of each setup per round, best of the rounds) keeps a burst of load from other
    processes on a shared machine from spoiling one setup's numbers only.
    """
    best = {key: float("inf") for key in steps}
    for _ in range(rounds):
        for key, step in steps.items():
            t = time.perf_counter()
            step()
            best[key] = min(best[key], time.perf_counter() - t)
    return best


def step_times(configs: dict, rounds: int) -> dict:
    """Best seconds per training step of each ``(label, stage) -> config``, timed in interleaved rounds."""
    import torch

    from wordrobe_lite.latent.models import GarmentUDF

    steps = {}
    for key, config in configs.items():
        torch.manual_seed(0)
        steps[key] = _step_setup(GarmentUDF(config), config, key[1], stage_batch(config, key[1]))
    return _interleaved_best(steps, rounds)


def reference_models(commit: str):
    """``wordrobe_lite/latent/models.py`` as it was at ``commit`` (``git show``), loaded as a separate module."""
    import importlib.util
    import subprocess
    import tempfile

    root = Path(__file__).resolve().parents[1]
    try:
        text = subprocess.run(["git", "show", f"{commit}:wordrobe_lite/latent/models.py"], cwd=root, check=True,
                              capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise SystemExit(f"--reference {commit}: cannot read its models.py with git ({exc}); give a commit of "
                         "this clone, e.g. HEAD~20 or a release tag") from None
    path = Path(tempfile.mkdtemp()) / f"models_{commit}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(f"_wordrobe_models_{commit}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def reference_step_times(config, module, rounds: int) -> dict:
    """Best seconds per training step, ``(implementation, stage) -> s``, of this checkout's networks ("now") and
    of ``module``'s (an older models.py, "ref"), with the same initial weights and batch, in interleaved rounds."""
    import torch

    from wordrobe_lite.latent.models import GarmentUDF

    steps = {}
    for stage in ("coarse", "fine"):
        batch = stage_batch(config, stage)
        torch.manual_seed(0)
        state = GarmentUDF(config).state_dict()
        for impl, cls in (("ref", module.GarmentUDF), ("now", GarmentUDF)):
            # an older models.py builds its model through from_config
            model = cls.from_config(config) if hasattr(cls, "from_config") else cls(config)
            model.load_state_dict(state)
            steps[impl, stage] = _step_setup(model, config, stage, batch)
    return _interleaved_best(steps, rounds)


def _decode_bench():
    """``bench/decode.py`` as a module (its FLOP counts), however this file was started."""
    import importlib.util
    import sys

    name = "_wordrobe_bench_decode"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name("decode.py"))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[name] = module
    return sys.modules[name]


def decoder_flops_per_query(config) -> float:
    """Forward FLOPs (multiply-adds x 2) per query of the FINE level (coarse + fine decoder), as in bench/decode.py:
    the CBN MLPs' linear layers, or the grid decoders' per-query MLPs and trilinear lookups (the feature grids are
    decoded once per garment and not counted per query)."""
    dec = _decode_bench()
    if config.decoder == "grid":
        return dec.grid_flops_per_query(config, levels=2)
    return dec.cbn_flops_per_query(config, levels=2)


def describe_decoder(config) -> str:
    if config.decoder == "grid":
        return (f"grid decoder: feature grids {config.grid_res[0]}^3 x {config.grid_channels[0]} (coarse) and "
                f"{config.grid_res[1]}^3 x {config.grid_channels[1]} (fine), per-query MLP width {config.grid_width}, "
                f"{config.grid_freqs} frequencies")
    return f"CBN decoder: {config.decoder_blocks} blocks x {config.decoder_width} (coarse and fine)"


def decoding_space(config):
    """What meshing decodes through: a `LatentSpace` around a freshly built model in eval mode, level "fine"."""
    import numpy as np
    import torch

    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.models import GarmentUDF

    torch.manual_seed(0)
    model = GarmentUDF(config).eval()
    L = config.latent_dim
    return LatentSpace(model, config, np.zeros(L), np.eye(L), level="fine")


@contextlib.contextmanager
def decode_chunk(n: int | None):
    """Temporarily set `wordrobe_lite.latent.space.DECODE_CHUNK` (queries per decoder call inside udf_function)."""
    from wordrobe_lite.latent import space as space_module

    saved = space_module.DECODE_CHUNK
    if n is not None:
        space_module.DECODE_CHUNK = int(n)
    try:
        yield
    finally:
        space_module.DECODE_CHUNK = saved


def decoder_throughput(space, n_queries: int, bf16: bool, grad: bool, batch: int = MESHING_BATCH,
                       chunk: int | None = None, repeats: int = 5) -> tuple[float, float]:
    """``(queries/s, seconds to build the function)`` of ``space.udf_function(z)`` on ``n_queries`` points.

    Called the way `wordrobe_lite.meshing.extract_mesh` calls it: ``batch`` points per call, values under
    ``torch.no_grad()``, or (``grad=True``) values and their autograd gradient w.r.t. the points.  ``chunk``
    overrides ``DECODE_CHUNK`` (the queries per decoder call inside ``udf_function``; None: the shipped value).
    """
    import numpy as np
    import torch

    z = np.random.default_rng(0).standard_normal(space.config.latent_dim) * 0.5
    q = torch.rand(n_queries, 3, generator=torch.Generator().manual_seed(0)) * 2 - 1
    space.bf16 = bool(bf16)
    fn = space.udf_function(z)  # once per garment: folds the CBN decoders / decodes the feature grids
    t_build = _best(lambda: space.udf_function(z), repeats)

    def values():
        with torch.no_grad():
            for s in range(0, n_queries, batch):
                fn(q[s : s + batch])

    def with_grad():
        for s in range(0, n_queries, batch):
            x = q[s : s + batch].clone().requires_grad_(True)
            with torch.enable_grad():
                y = fn(x)
                torch.autograd.grad(y.sum(), x)

    with decode_chunk(chunk):
        best = _best(with_grad if grad else values, repeats)
    return n_queries / best, t_build


def main(argv=None) -> None:
    import torch

    from wordrobe_lite.config import LatentConfig
    from wordrobe_lite.latent.space import DECODE_CHUNK

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--presets", nargs="+", default=["tiny", "default"],
                    help="LatentConfig presets (tiny default paper)")
    ap.add_argument("--steps", type=int, default=4, help="timed rounds of training steps (best of)")
    ap.add_argument("--queries", type=int, default=65536, help="query points per timed decoding pass")
    ap.add_argument("--repeats", type=int, default=5, help="timed decoding passes (best of)")
    ap.add_argument("--decoder", choices=("cbn", "grid"), default=None,
                    help="override the presets' decoder (default: each preset's own)")
    ap.add_argument("--reference", metavar="COMMIT", default=None,
                    help="also time the training step through wordrobe_lite/latent/models.py of COMMIT (same "
                         "weights and batch) and print the speed-up")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    batch = min(MESHING_BATCH, args.queries)
    print(f"torch {torch.__version__}, {args.threads} thread(s)")
    peak = {"fp32": matmul_gflops(torch.float32), "bf16": matmul_gflops(torch.bfloat16)}
    print(f"matmul 1024^3: fp32 {peak['fp32']:.1f} GFLOP/s, bf16 {peak['bf16']:.1f} GFLOP/s "
          f"(bf16/fp32 = {peak['bf16'] / peak['fp32']:.2f})")
    for name in args.presets:
        cfg = LatentConfig.preset(name)
        if args.decoder:
            cfg = dataclasses.replace(cfg, decoder=args.decoder)
        hn = cfg.hard_negatives if cfg.batch_size > 1 else 0
        print(f"\n[{name}] {cfg.batch_size} garments x ({cfg.n_points} points, {cfg.queries_per_garment} + {hn} hard-"
              f"negative queries), k {cfg.k}; {describe_decoder(cfg)}")
        configs = {(prec, stage): dataclasses.replace(cfg, bf16=prec == "bf16")
                   for prec in ("fp32", "bf16") for stage in ("coarse", "fine")}
        t = step_times(configs, args.steps)
        for prec in ("fp32", "bf16"):
            print(f"  train step {prec}: coarse {t[prec, 'coarse']:.3f} s, fine {t[prec, 'fine']:.3f} s")
        print(f"  train step bf16 / fp32 speed-up: coarse {t['fp32', 'coarse'] / t['bf16', 'coarse']:.2f}, "
              f"fine {t['fp32', 'fine'] / t['bf16', 'fine']:.2f}")
        if args.reference:
            r = reference_step_times(dataclasses.replace(cfg, bf16=False), reference_models(args.reference),
                                     max(args.steps, 6))
            for stage in ("coarse", "fine"):
                print(f"  train step fp32 {stage}: {r['ref', stage]:.3f} s with models.py of {args.reference}, "
                      f"{r['now', stage]:.3f} s now: {r['ref', stage] / r['now', stage]:.2f}x faster")

        space = decoding_space(cfg)
        fpq = decoder_flops_per_query(cfg)
        print(f"  decoding = LatentSpace.udf_function(z), level fine, {args.queries} points in calls of {batch} "
              f"(extract_mesh: {MESHING_BATCH}), DECODE_CHUNK {DECODE_CHUNK}; {fpq / 1e3:.1f} kFLOP/query forward")
        rates, builds = {}, {}
        for grad in (False, True):
            what = "values + grad" if grad else "values       "
            # backward to the points only: one more product per linear layer, about the forward's FLOPs again
            flops = fpq * (2 if grad else 1)
            for prec in ("fp32", "bf16"):
                rates[prec, grad], builds[prec] = decoder_throughput(space, args.queries, prec == "bf16", grad,
                                                                     batch, repeats=args.repeats)
                gf = rates[prec, grad] * flops / 1e9
                print(f"  decode {what} {prec}: {rates[prec, grad] / 1e3:8.1f} k queries/s = {gf:6.2f} GFLOP/s "
                      f"({100 * gf / peak[prec]:.1f}% of {prec} matmul)")
        for prec in ("fp32", "bf16"):
            print(f"  {prec}: values + grad cost {rates[prec, False] / rates[prec, True]:.2f}x values alone; "
                  f"udf_function(z) set-up {1e3 * builds[prec]:.1f} ms per garment")
        print(f"  decode bf16 / fp32 speed-up: values {rates['bf16', False] / rates['fp32', False]:.2f}, "
              f"values + grad {rates['bf16', True] / rates['fp32', True]:.2f}")
        one_call, _ = decoder_throughput(space, args.queries, False, False, batch, chunk=batch, repeats=args.repeats)
        print(f"  decode values fp32 with DECODE_CHUNK {DECODE_CHUNK} vs one decoder call per {batch} points: "
              f"{rates['fp32', False] / one_call:.2f}x ({one_call / 1e3:.1f} k queries/s in one call)")


if __name__ == "__main__":
    main()
