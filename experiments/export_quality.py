"""What a user's simulator and texture tools get from ``wordrobe generate``: welded pieces, openings, UV charts.

Generates one garment per prompt through the product path (`wordrobe_lite.generate`, shipped models), writes it
like ``wordrobe generate --out`` does, loads ``garment.obj`` back with trimesh *without* merging (the file's own
vertex order), and reports per garment: pieces and openings of the loaded OBJ, the openings its kind should have,
pinholes closed, UV charts, texel-density spread and stretch of the atlas (`texture.flatten.distortion`), and the
texture step's seconds.  Writes ``results/export_quality.{json,md}``.

    python experiments/export_quality.py --threads 2
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: (prompt, openings its kind has): a sleeved or sleeveless top or dress: neck, two sleeves or armholes, hem;
#: trousers and shorts: waist, two legs; a skirt: waist, hem.  None: not checked (a jacket opens at the front).
PROMPTS = (
    ("a blue cotton long-sleeved t-shirt", 4), ("a white short-sleeved t-shirt", 4),
    ("a black sleeveless top", 4), ("a red knee-length skirt", 2), ("a long pleated skirt", 2),
    ("a pair of grey wool trousers", 3), ("a green sleeveless maxi dress", 4), ("a short sleeveless dress", 4),
    ("a yellow hooded sweatshirt", 4), ("a black hooded jacket", None),
)
TEXTURE_STEPS = ("atlas", "texels", "render", "generate", "project", "inpaint", "metrics", "assemble")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--results", type=Path, default=REPO / "results")
    args = p.parse_args(argv)

    import torch
    import trimesh

    from wordrobe_lite import fileio
    from wordrobe_lite.generation import generate, load_models
    from wordrobe_lite.geometry.topology import boundary_loops, n_components
    from wordrobe_lite.results import kept_observations

    torch.set_num_threads(args.threads)
    models = load_models()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (prompt, openings) in enumerate(PROMPTS):
            res = generate(prompt, seed=args.seed, models=models)
            out = res.write(Path(tmp) / f"g{k}")
            raw = trimesh.load(out / "garment.obj", process=False, maintain_order=True, force="mesh")
            rep = json.loads((out / "report.json").read_text())
            tex = rep["texture"]
            rows.append({
                "prompt": prompt, "pieces": n_components(raw), "openings": len(boundary_loops(raw)),
                "openings_of_kind": openings, "holes_filled": rep["mesh"]["simplify"].get("holes_filled", 0),
                "welded_vertices": rep["export"]["welded_vertices"], "uv_vertices": rep["export"]["uv_vertices"],
                "charts": tex["n_charts"], **tex["uv_distortion"],
                "texture_s": round(sum(rep["timings"].get(s, 0.0) for s in TEXTURE_STEPS), 3),
            })
            print(rows[-1], flush=True)
    command = "python experiments/export_quality.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    fileio.write_json(args.results / "export_quality.json", {"command": command.strip(), "rows": rows})
    lines = ["# Export quality of generated garments", "",
             "Each garment from `wordrobe_lite.generate` (shipped models, seed 0), written as `wordrobe generate` "
             "does and `garment.obj` loaded back with trimesh without merging (`maintain_order=True`). "
             "*Openings* are the boundary loops of the loaded OBJ; *of its kind* what the garment should have "
             "(neck, two sleeves or armholes, hem; waist and two legs; waist and hem). Density p10/p90: texel "
             "density relative to the atlas mean (1.0 = uniform); stretch p95: ratio of the UV Jacobian's "
             "singular values. Texture: the texturing steps' seconds.", "",
             f"Reproduce: `{command.strip()}`", "",
             "| prompt | pieces | openings | of its kind | pinholes closed | UV charts | density p10 / p90 | "
             "stretch p95 | texture s |", "|---|---:|---:|---:|---:|---:|---|---:|---:|"]
    for r in rows:
        kind = "—" if r["openings_of_kind"] is None else r["openings_of_kind"]
        lines.append(f"| {r['prompt']} | {r['pieces']} | {r['openings']} | {kind} | {r['holes_filled']} | "
                     f"{r['charts']} | {r['density_p10']:.2f} / {r['density_p90']:.2f} | {r['stretch_p95']:.2f} | "
                     f"{r['texture_s']:.2f} |")
    checked = [r for r in rows if r["openings_of_kind"] is not None]
    summary = (f"One piece: {sum(r['pieces'] == 1 for r in rows)} of {len(rows)}; the openings of their kind: "
               f"{sum(r['openings'] == r['openings_of_kind'] for r in checked)} of {len(checked)}; at most 8 UV "
               f"charts: {sum(r['charts'] <= 8 for r in rows)} of {len(rows)}.")
    md = args.results / "export_quality.md"
    lines += ["", summary, "", kept_observations(md)]
    fileio.atomic_write_bytes(md, ("\n".join(lines) + "\n").encode())
    print(summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
