"""WordRobe's Table 2 on our data: the CLIP score of composite texturing vs the Text2Tex-style multiview baseline.

Textures one procedural garment of each of ``--categories`` with each of the `wordrobe_lite.texture.evaluate.PROMPTS`
by both methods, scores every result (ClipFace's protocol: 4 random views, cosine with the prompt) with the embedded
MiniLM-LiT embedder (or real CLIP with ``--embedder clip --clip-weights DIR``) and writes
``results/texture_score.{json,md}``.

    python experiments/texture_score.py --threads 1
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CATEGORIES = ("tee", "dress", "wb_pants_straight", "skirt_4_panels", "jacket_hood", "jumpsuit_sleeveless")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--categories", nargs="+", default=list(CATEGORIES), help="garment categories (one garment each)")
    p.add_argument("--garment-seed", type=int, default=3, help="seed of the procedural garments")
    p.add_argument("--seed", type=int, default=0, help="texture and view seed")
    p.add_argument("--views", type=int, default=4, help="random views per CLIP score")
    p.add_argument("--resolution", type=int, default=512, help="texture size")
    p.add_argument("--embedder", default="minilm-lit", choices=("minilm-lit", "clip"))
    p.add_argument("--clip-weights", default=None, help="local CLIP folder or Hugging Face id (with --embedder clip)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--results", type=Path, default=REPO / "results")
    args = p.parse_args(argv)

    import torch

    from wordrobe_lite import fileio
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.text.embedders.factory import load_embedder
    from wordrobe_lite.texture.evaluate import compare_methods, results_markdown

    torch.set_num_threads(args.threads)
    emb = load_embedder(args.embedder, **({"model_dir": args.clip_weights} if args.clip_weights else {}))
    garments = {c: build_garment(c, args.garment_seed).mesh for c in args.categories}
    res = compare_methods(garments, embedder=emb, n_views=args.views, resolution=args.resolution, seed=args.seed,
                          progress=True)
    command = "python experiments/texture_score.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    res["command"] = command
    stem = "texture_score" + ("" if args.embedder == "minilm-lit" else f"_{args.embedder}")
    fileio.write_json(args.results / f"{stem}.json", res)
    fileio.atomic_write_bytes(args.results / f"{stem}.md", results_markdown(res, command).encode("utf-8"))
    print(results_markdown(res, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
