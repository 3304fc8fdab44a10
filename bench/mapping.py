"""Benchmark of prompt -> latent -> mesh on this CPU (the shipped embedder, mapping and latent model), every number
measured in this one run.

    python bench/mapping.py [--threads 2] [--repeats 3] [--resolution 128]

Prints:
* the wall time of ``wordrobe text2garment`` split by step: the text embedding of the prompt, ``MLP_map``
  (embedding -> latent) and decoding the latent with MeshUDF at ``--resolution``; the median over ``--repeats``
  different prompts after one warm-up prompt, and each step's share of the total;
* onnxruntime against torch for the image tower and for the mapping network (`wordrobe_lite.text.embedders.onnx_export`),
  at batch 1 and 32: seconds per call (best of ``--repeats`` after a warm-up), the onnxruntime / torch speed ratio
  (above 1: onnxruntime is faster) and the largest difference between the two outputs;
* the embedder's throughput through its public calls (``embed_text``, ``embed_image`` with the preprocessing of a
  256 x 256 picture included) at batch 1 and 32, prompts/s and images/s.

Both runtimes get ``--threads`` threads (torch.set_num_threads, and OMP_NUM_THREADS, which
`onnx_export.onnx_session` reads).  Nothing is asserted on timings.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from embedder import _best  # noqa: E402  (bench/embedder.py: one warm-up, then the best of `repeats`)

#: Prompts of the pipeline timing (the first is the warm-up), paraphrases from the prompt suite.
PROMPTS = ("a t-shirt", "a casual shirt with sleeves", "a strappy summer sundress", "a pair of slacks",
           "a skirt cut from four gores", "a pullover sweatshirt with a hood", "a boiler suit with sleeves",
           "a waistcoat open at the front")
BATCHES = (1, 32)


def _time(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def pipeline(t2g, repeats: int, resolution: int) -> dict:
    """Per-step seconds of prompt -> latent -> mesh for ``repeats`` prompts (after one warm-up prompt)."""
    steps = {"embed text": [], "MLP_map": [], f"decode + MeshUDF {resolution}^3": []}
    prompts = [PROMPTS[0]] + [PROMPTS[1 + i % (len(PROMPTS) - 1)] for i in range(repeats)]
    faces = []
    for k, prompt in enumerate(prompts):
        t_e, psi = _time(lambda: t2g.embedder.embed_text([prompt]))
        t_m, z = _time(lambda: t2g.mapping(psi)[0])
        t_d, mesh = _time(lambda: t2g.decode(z, resolution=resolution))
        if k == 0:
            continue                                    # the warm-up prompt
        for key, t in zip(steps, (t_e, t_m, t_d)):
            steps[key].append(t)
        faces.append(len(mesh.faces))
    return {"median": {k: statistics.median(v) for k, v in steps.items()}, "faces": faces,
            "prompts": prompts[1:]}


def onnx_vs_torch(t2g, repeats: int) -> list[dict]:
    """Seconds per call of the image tower and the mapping network in torch and in onnxruntime, at `BATCHES`."""
    import numpy as np
    import torch

    from wordrobe_lite.text.mapping import export_mapping_onnx
    from wordrobe_lite.text.embedders.minilm_lit import export_image_tower_onnx
    from wordrobe_lite.text.embedders.onnx_export import onnx_session

    emb, net = t2g.embedder, t2g.mapping.net
    s = emb.image_size
    mean = emb.image_mean if emb.centred and emb.image_mean is not None else torch.zeros(emb.dim)

    def tower(x):                                       # what the exported ImageEncoder computes
        return torch.nn.functional.normalize(emb.tower(x) - mean, dim=-1)

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        t_x_img, img_path = _time(lambda: export_image_tower_onnx(emb, Path(tmp) / "image_tower.onnx"))
        t_x_map, map_path = _time(lambda: export_mapping_onnx(t2g.mapping, Path(tmp) / "mapping.onnx"))
        for what, path, t_export, fn, make in (
                ("image tower", img_path, t_x_img, tower,
                 lambda b: torch.rand(b, 3, s, s, generator=torch.Generator().manual_seed(b))),
                ("MLP_map", map_path, t_x_map, net,
                 lambda b: torch.nn.functional.normalize(torch.randn(b, net.in_dim,
                                                                     generator=torch.Generator().manual_seed(b)),
                                                         dim=-1))):
            sess = onnx_session(path)
            name = sess.get_inputs()[0].name
            for b in BATCHES:
                x = make(b)
                feed = {name: x.numpy()}
                with torch.no_grad():
                    t_torch = _best(lambda: fn(x), repeats)
                    ref = fn(x).numpy()
                t_ort = _best(lambda: sess.run(None, feed), repeats)
                diff = float(np.abs(sess.run(None, feed)[0] - ref).max())
                rows.append({"what": what, "batch": b, "torch_s": t_torch, "ort_s": t_ort, "max_diff": diff,
                             "export_s": t_export})
    return rows


def throughput(emb, repeats: int) -> list[dict]:
    """prompts/s of ``embed_text`` and images/s of ``embed_image`` (256 x 256 sketches, preprocessing included)."""
    from wordrobe_lite.text.embedders.sketches import SKETCHES, load_sketch

    pictures = [load_sketch(n) for n in SKETCHES]
    rows = []
    for b in BATCHES:
        texts = [f"{PROMPTS[i % len(PROMPTS)]} number {i}" for i in range(b)]
        images = [pictures[i % len(pictures)] for i in range(b)]
        t_text = _best(lambda: emb.embed_text(texts, batch_size=b), repeats)
        t_img = _best(lambda: emb.embed_image(images, batch_size=b), repeats)
        rows.append({"batch": b, "prompts_per_s": b / t_text, "images_per_s": b / t_img})
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="prompts timed in the pipeline; repeats of the others")
    ap.add_argument("--resolution", type=int, default=128, help="MeshUDF grid of the decode step")
    args = ap.parse_args(argv)
    if args.threads < 1 or args.repeats < 1:
        ap.error("--threads and --repeats must be at least 1")
    os.environ["OMP_NUM_THREADS"] = str(args.threads)
    import logging

    import torch

    torch.set_num_threads(args.threads)
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)     # "torchvision is not installed" notes of the exporter
    from wordrobe_lite.text.garment import Text2Garment

    t_load, t2g = _time(Text2Garment.load)
    emb = t2g.embedder
    print(f"torch {torch.__version__}, {args.threads} thread(s); embedder {emb.name} {emb.version}, mapping "
          f"{t2g.mapping.source}, latent model {t2g.latent_id['digest']} (loading all three: {t_load:.1f} s)")

    p = pipeline(t2g, args.repeats, args.resolution)
    total = sum(p["median"].values())
    print(f"prompt -> latent -> mesh, median of {args.repeats} prompt(s) after one warm-up "
          f"({', '.join(repr(q) for q in p['prompts'])}):")
    for step, t in p["median"].items():
        print(f"  {step:26s} {1e3 * t:10.1f} ms  {100 * t / total:5.1f} %")
    print(f"  {'total':26s} {1e3 * total:10.1f} ms  (meshes of {min(p['faces'])}-{max(p['faces'])} faces)")

    rows = onnx_vs_torch(t2g, args.repeats)
    print("onnxruntime vs torch (best of {} after a warm-up; ratio = torch time / onnxruntime time, > 1: onnxruntime "
          "faster):".format(args.repeats))
    for r in rows:
        print(f"  {r['what']:12s} batch {r['batch']:3d}: torch {1e3 * r['torch_s']:8.2f} ms, onnxruntime "
              f"{1e3 * r['ort_s']:8.2f} ms, ratio {r['torch_s'] / r['ort_s']:5.2f}x, max |diff| {r['max_diff']:.1e}")
    for what in dict.fromkeys(r["what"] for r in rows):
        print(f"  ({what} exported to ONNX in {next(r['export_s'] for r in rows if r['what'] == what):.1f} s)")

    print("embedder throughput (embed_text / embed_image of 256x256 sketches, preprocessing included):")
    for r in throughput(emb, args.repeats):
        print(f"  batch {r['batch']:3d}: {r['prompts_per_s']:8.1f} prompts/s, {r['images_per_s']:8.1f} images/s")


if __name__ == "__main__":
    main()
