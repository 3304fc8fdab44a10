"""Benchmark of the embedded embedder ("minilm-lit") on this CPU, every number measured in this one run.

    python bench/embedder.py [--threads 1] [--model pretrained|RUN] [--batch 64]

Prints the text tower's throughput (prompts/s), the image tower's (images/s, torch) and the same image tower exported
to ONNX and run by onnxruntime (images/s, and the onnxruntime / torch speed ratio), on one batch of random images.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def _best(fn, repeats: int = 3) -> float:
    fn()
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--model", default="pretrained")
    ap.add_argument("--batch", type=int, default=64)
    args = ap.parse_args()
    import os

    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    import torch

    torch.set_num_threads(args.threads)
    from wordrobe_lite.text.embedders.factory import load_embedder
    from wordrobe_lite.text.embedders.minilm_lit import export_image_tower_onnx
    from wordrobe_lite.text.embedders.onnx_export import onnx_session

    emb = load_embedder("minilm-lit", weights=args.model)
    prompts = [f"a loose knee-length dress with a v-neck in red and white gingham cotton {i}" for i in range(args.batch)]
    t_text = _best(lambda: emb.embed_text(prompts))
    s = emb.image_size
    x = torch.rand(args.batch, 3, s, s, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        t_torch = _best(lambda: emb.tower(x))
    with tempfile.TemporaryDirectory() as tmp:
        path = export_image_tower_onnx(emb, Path(tmp) / "image_tower.onnx")
        sess = onnx_session(path)
        feed = {"pixels": x.numpy()}
        t_ort = _best(lambda: sess.run(None, feed))
    print(f"embedder {emb.identity()}, {args.threads} thread(s), batch {args.batch}, image {s}x{s}")
    print(f"text tower (MiniLM-L6):        {args.batch / t_text:8.1f} prompts/s")
    print(f"image tower, torch:            {args.batch / t_torch:8.1f} images/s")
    print(f"image tower, onnxruntime:      {args.batch / t_ort:8.1f} images/s")
    print(f"onnxruntime / torch speed:     {t_torch / t_ort:8.2f}x")


if __name__ == "__main__":
    main()
