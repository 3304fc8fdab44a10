"""Why `extract_mesh` projects its vertices (step 6): fresh garments decoded by a latent model, meshed with MeshUDF
as published (``MeshingConfig.published()``: no projection) and with the projection, plus the code fitted to the
garment (`LatentSpace.fit`).
Writes a figure (default ``docs/meshing_projection.png``) and prints CD / P2S (network units) of each.

    python experiments/meshing_projection.py [--model pretrained|RUN] [--resolution 128] [--fit-steps 100]
"""
from __future__ import annotations

import argparse
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FRESH = (("tee", 900_003), ("pants_straight_sides", 900_004), ("tee_hood", 900_001), ("jumpsuit", 900_006))


def main(argv=None) -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="pretrained")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--fit-steps", type=int, default=100)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--png", default=str(REPO / "docs" / "meshing_projection.png"))
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.geometry.mesh import from_network_mesh, to_network_mesh
    from wordrobe_lite.geometry.metrics import chamfer_distance, point_to_surface
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.meshing import MeshingConfig, extract_mesh
    from wordrobe_lite.viz.render import gallery

    space = LatentSpace.pretrained() if args.model == "pretrained" else LatentSpace.load(args.model)
    items = []
    for cat, seed in FRESH:
        gt = build_garment(cat, seed).mesh
        gt_n = to_network_mesh(gt)
        z = space.encode(gt)
        plain = from_network_mesh(extract_mesh(space.udf_function(z), resolution=args.resolution,
                                               udf_clip=space.model.udf_clip, config=MeshingConfig.published()))
        shown = [(f"{cat} (new seed)", gt), ("MeshUDF as published", plain), ("+ projection", space.decode(z, args.resolution))]
        if args.fit_steps:
            shown.append((f"+ fitted code ({args.fit_steps} steps)",
                          space.decode(space.fit(gt, steps=args.fit_steps), args.resolution)))
        for label, m in shown[1:]:
            mn = to_network_mesh(m)
            print(f"{cat:22s} {label:28s} CD {chamfer_distance(mn, gt_n, n=args.samples, seed=0) * 1e4:7.1f}e-4 "
                  f"P2S {point_to_surface(mn, gt_n, n=args.samples, seed=0):.4f}", flush=True)
        items += shown
    print("wrote", gallery(items, args.png, views=("front", "side"), size=160, ncols=len(shown)))


if __name__ == "__main__":
    main()
