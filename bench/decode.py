"""Benchmark of decoding (what meshing calls) on this CPU, every number measured in this one run.

    python bench/decode.py [--threads 1] [--queries 65536] [--resolutions 128 256] [--model pretrained|RUN]

Prints:
* the fp32 matmul rate of a (4096 x 256) @ (256 x 256) product, the shape of one decoder layer (the "peak");
* the CBN decoder (``LatentConfig.default()`` sizes with ``decoder="cbn"``, random weights, eval mode) at the fine
  level through ``LatentSpace.udf_function``: unfolded (BatchNorm as modules) vs folded (``UDFDecoder.folded``),
  queries/s, GFLOP/s of its linear layers and the fraction of the matmul rate;
* the grid decoder (``decoder="grid"``) the same way (per-query FLOPs are those of its MLP and the lookup);
* ``LatentSpace.decode`` of the given model at each resolution: seconds, decoder evaluations vs the dense grid.
"""
from __future__ import annotations

import argparse
import dataclasses
import time


def _best(fn, repeats: int = 3) -> float:
    fn()
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def matmul_rate(rows: int = 4096, width: int = 256) -> float:
    import torch

    a, w = torch.randn(rows, width), torch.randn(width, width)
    return 2.0 * rows * width * width / _best(lambda: a @ w, 10) / 1e9


def cbn_flops_per_query(cfg, levels: int = 2) -> float:
    w, pe = cfg.decoder_width, 3 + 6 * cfg.n_freqs
    return levels * 2.0 * (pe * w + 2 * cfg.decoder_blocks * w * w + w)


def grid_flops_per_query(cfg, levels: int = 2) -> float:
    w, pe = cfg.grid_width, 3 + 6 * cfg.grid_freqs
    return sum(2.0 * ((c + pe) * w + w * w + w + 8 * c) for c in cfg.grid_channels[:levels])


def space_for(cfg):
    import numpy as np
    import torch

    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.models import GarmentUDF

    torch.manual_seed(0)
    model = GarmentUDF(cfg).eval()
    for m in model.modules():  # non-trivial BatchNorm statistics and CBN conditioning, as after training
        if isinstance(m, torch.nn.BatchNorm1d):
            m.running_mean.normal_(0, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if "gamma.weight" in name or "beta.weight" in name:
                p.normal_(0, 0.05)
    L = cfg.latent_dim
    return LatentSpace(model, cfg, np.zeros(L), np.eye(L), level="fine")


def throughput(space, n: int, folded: bool) -> float:
    import numpy as np
    import torch

    z = np.random.default_rng(0).standard_normal(space.config.latent_dim)
    q = torch.rand(n, 3) * 2 - 1
    model = space.model
    if folded:
        fn = space.udf_function(z)
    else:
        from wordrobe_lite.latent.space import DECODE_CHUNK
        from wordrobe_lite.latent.models import logits_to_udf

        zt = torch.as_tensor(z, dtype=torch.float32)[None]

        def fn(x):
            x = x.reshape(1, -1, 3)
            return torch.cat([logits_to_udf(model.logits(zt, x[:, s:s + DECODE_CHUNK]), model.udf_clip)[0]
                              for s in range(0, x.shape[1], DECODE_CHUNK)])

    def run():
        with torch.no_grad():
            fn(q)

    return n / _best(run)


def main(argv=None) -> None:
    import torch

    from wordrobe_lite.config import LatentConfig
    from wordrobe_lite.latent import LatentSpace

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--queries", type=int, default=65536)
    ap.add_argument("--resolutions", type=int, nargs="*", default=[128, 256])
    ap.add_argument("--model", default="pretrained")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    peak = matmul_rate()
    print(f"torch {torch.__version__}, {args.threads} thread(s); fp32 matmul (4096x256)@(256x256): {peak:.1f} GFLOP/s")
    base = LatentConfig.default()
    for kind, fpq in (("cbn", cbn_flops_per_query), ("grid", grid_flops_per_query)):
        cfg = dataclasses.replace(base, decoder=kind)
        space = space_for(cfg)
        flops = fpq(cfg)
        rates = {f: throughput(space, args.queries, f) for f in (False, True)}
        for f, r in rates.items():
            gf = r * flops / 1e9
            print(f"  {kind:4s} fine-level udf_function, {'folded  ' if f else 'unfolded'}: {r / 1e3:8.1f} k queries/s "
                  f"= {gf:5.1f} GFLOP/s = {gf / peak:.2f} of matmul")
        print(f"  {kind:4s} folded / unfolded: {rates[True] / rates[False]:.2f}x")
    space = LatentSpace.pretrained() if args.model == "pretrained" else LatentSpace.load(args.model)
    z = space.latent_mean
    from wordrobe_lite.meshing import extract_mesh

    for res in args.resolutions:
        t = time.perf_counter()
        mesh, info = extract_mesh(space.udf_function(z), resolution=res, return_info=True,
                                  udf_clip=space.model.udf_clip)
        dt = time.perf_counter() - t
        print(f"  decode ({space.config.decoder}) at {res}^3: {dt:.1f} s, {len(mesh.faces)} faces, "
              f"{info.total_values} decoder evaluations = {info.total_values / info.dense_evaluations:.3f} of the "
              f"dense grid ({info.dense_evaluations})")


if __name__ == "__main__":
    main()
