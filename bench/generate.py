"""Benchmark of the product path (``wordrobe generate``): one prompt end to end, every number measured in this run.

    python bench/generate.py [--threads 2] [--prompt "..."] [--resolution 128] [--repeats 2]

Prints the models' load time (once per process; ``--prompts FILE`` pays it once for many garments), then one prompt
end to end through `wordrobe_lite.generate` (`wordrobe_lite.generation.generate`) + `Result.write` at the default resolution: each step's wall
time and share of the total (embed, map, decode + MeshUDF, simplify, UV atlas, texel map, composite render,
generate texture, projection, inpaint, metrics, export), and beside it a second identical run timed in the
process's CPU seconds (on a machine shared with other jobs the wall time grows, the CPU time much less).  Then
the texture step alone on the same decoded mesh (MeshUDF output, ~15k faces for the default prompt): the
`wordrobe texture` path (a mesh without UVs: projection charts on shelves, 1024^2, on the raw mesh; and the same
with xatlas charts) against the generate path (cleaned + decimated mesh, projection charts packed by xatlas,
512^2), best of ``--repeats`` runs each, with the ratios and the texel density each gives.
Targets: one prompt < 10 s end to end on 2 cores, the texture step < 3 s.
"""
from __future__ import annotations

import argparse
import time


def _timed(fn, repeats: int):
    """(result, best wall s, CPU s of that run) of ``fn()`` over ``repeats`` runs."""
    best = None
    for _ in range(max(1, repeats)):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        if best is None or wall < best[1]:
            best = (out, wall, cpu)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    ap.add_argument("--prompt", default="a red and white striped long-sleeve t-shirt")
    ap.add_argument("--resolution", type=int, default=128, help="meshing resolution (the default of generate)")
    ap.add_argument("--repeats", type=int, default=2, help="best of N for the texture-only runs")
    ap.add_argument("--out", default=None, help="keep the written garment here (default: a temporary folder)")
    args = ap.parse_args(argv)
    import os
    import tempfile

    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    from wordrobe_lite.commands.generate import passive_openmp

    passive_openmp()                      # as `wordrobe generate` does (its docstring: spinning threads)
    import torch

    torch.set_num_threads(args.threads)

    from wordrobe_lite import generation as G
    from wordrobe_lite.texture.pipeline import texture_mesh
    from wordrobe_lite.texture.project import texel_map

    t, c = time.perf_counter(), time.process_time()
    models = G.load_models()
    load_wall, load_cpu = time.perf_counter() - t, time.process_time() - c
    G.generate("a plain grey skirt", resolution=24, models=models, texture_resolution=64).files()   # warm imports
    print(f"{args.threads} torch thread(s); models loaded in {load_wall:.2f} s wall, {load_cpu:.2f} s CPU (once)")

    t, c = time.perf_counter(), time.process_time()
    res = G.generate(args.prompt, seed=0, resolution=args.resolution, models=models)
    with tempfile.TemporaryDirectory() as tmp:
        res.write(args.out or os.path.join(tmp, "garment"), overwrite=True)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    # the same run again with every step timed in CPU seconds of this process (all its threads): what the steps
    # cost without the other jobs on the machine (the pipeline's stage timers read time.perf_counter)
    perf = time.perf_counter
    time.perf_counter = time.process_time
    try:
        again = G.generate(args.prompt, seed=0, resolution=args.resolution, models=models)
        again._finish_report(again.files()[1])
    finally:
        time.perf_counter = perf
    labels = {"embed": "embed (text tower)", "map": "map (MLP_map)", "decode": "decode + MeshUDF",
              "check": "check + mend (text.repair)",
              "simplify": "simplify", "atlas": "UV atlas", "texels": "texel map", "render": "composite render",
              "generate": "generate texture", "project": "projection", "inpaint": "inpaint",
              "metrics": "metrics + assemble", "export": "export (files, preview)"}

    def steps_of(r):
        st = dict(r.report["timings"])
        st["metrics"] = st.get("metrics", 0.0) + st.pop("assemble", 0.0)
        return st, st.pop("total")

    steps, total = steps_of(res)
    csteps, ctotal = steps_of(again)
    m = res.report["mesh"]
    print(f"\none prompt end to end, {args.prompt!r} at resolution {args.resolution} (texture "
          f"{res.report['texture_resolution']}^2): {m['simplify']['decoded_faces']} decoded faces -> {m['faces']}")
    print(f"{'step':<26}{'wall s':>8}{'share':>8}{'cpu s':>8}{'share':>8}")
    for k in G.STEPS:
        if k in steps:
            print(f"{labels[k]:<26}{steps[k]:8.2f}{steps[k] / total:8.1%}{csteps[k]:8.2f}{csteps[k] / ctotal:8.1%}")
    tex_keys = ("simplify", "atlas", "texels", "render", "generate", "project", "inpaint", "metrics")
    print(f"{'total':<26}{total:8.2f}{'':>8}{ctotal:8.2f}   (process: {wall:.2f} s wall, {cpu:.2f} s CPU; "
          f"texture steps {sum(steps[k] for k in tex_keys):.2f} s wall, {sum(csteps[k] for k in tex_keys):.2f} s CPU)")
    print(f"target < 10 s end to end (models loaded): {'MET' if total < 10 else 'NOT MET'} ({total:.2f} s wall; "
          f"{total + load_wall:.2f} s with the model load)")

    # the texture step alone on the decoded (MeshUDF) mesh: the `wordrobe texture` paths vs the generate path
    mesh, prompt = res.decoded, res.report["texture_prompt"]

    def density(r, area):
        n = int(texel_map(r.atlas, r.texture.shape[0]).inside.sum())
        return n / (area * 1e4), r.atlas.n_charts

    area = float(mesh.area)
    runs = {
        "texture: projection charts, shelves, 1024^2, raw mesh": lambda: texture_mesh(
            mesh, prompt, resolution=1024, seed=0, progress=False),
        "texture: xatlas charts, 1024^2, raw mesh": lambda: texture_mesh(
            mesh, prompt, resolution=1024, seed=0, progress=False, unwrap="xatlas"),
        "generate: simplify + projection charts, xatlas packing, 512^2": lambda: texture_mesh(
            G.prepare_geometry(mesh)[0], prompt, resolution=G.TEXTURE_RESOLUTION, seed=0, progress=False,
            pack=G.PACK),
    }
    print(f"\ntexture step alone on the decoded mesh ({len(mesh.faces)} faces, {area:.2f} m^2), best of "
          f"{args.repeats}:")
    print(f"{'':<60}{'wall s':>7}{'cpu s':>7}{'atlas':>7}{'inpaint':>8}{'charts':>7}{'texels/cm2':>11}")
    rows = {}
    for name, fn in runs.items():
        r, w, cp = _timed(fn, args.repeats)
        d, charts = density(r, area)
        rows[name] = (w, cp)
        print(f"{name:<60}{w:7.2f}{cp:7.2f}{r.timings['atlas']:7.2f}{r.timings['inpaint']:8.2f}{charts:7d}{d:11.1f}")
    (b1, b1c), (b2, b2c), (a, ac) = rows.values()
    print(f"speed-up measured in this run: {b1 / a:.1f}x wall ({b1c / max(ac, 1e-9):.1f}x CPU) against the "
          f"projection/1024 path, {b2 / a:.1f}x wall ({b2c / max(ac, 1e-9):.1f}x CPU) against xatlas/1024")
    print(f"target texture step < 3 s: {'MET' if a < 3 else 'NOT MET'} ({a:.2f} s wall, {ac:.2f} s CPU)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
