"""Drape generated garments on the body proxy and tabulate the figures against the goals (`wordrobe_lite.sim`).

    nice python experiments/drape_eval.py --garments /tmp/g/batch --out /tmp/g/draped --results results/drape

``--garments`` is a `wordrobe generate --prompts` folder (one subfolder per garment with garment.obj); it is
generated from `PROMPTS` first when it does not exist.  Every garment is draped with the default preset in one
process (the warp kernels compile once); each one's draped.obj/.glb, preview.png and report.json go to
``--out/<name>``, and the table to ``<results>.md`` and ``<results>.json``.  A garment the checks refuse
(several pieces, non-manifold edges) is listed with the reason.
"""
from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import time
from pathlib import Path

import numpy as np

from wordrobe_lite.cli import main as wordrobe
from wordrobe_lite.fileio import atomic_write_bytes, read_json, write_json
from wordrobe_lite.sim import metrics
from wordrobe_lite.sim.drape import DrapeConfig, DrapeError, drape, engine_version, report, write_outputs
from wordrobe_lite.texture.export import load_mesh

PROMPTS = """a plain white short-sleeve t-shirt
a red long-sleeve t-shirt
a loose black tee
a navy crew-neck t-shirt with short sleeves
a fitted grey sleeveless top
a green v-neck t-shirt
a long summer dress
a short red dress
a blue sleeveless dress
a black maxi dress
a floral knee-length dress
a short pleated skirt
a long flowing skirt
a denim mini skirt
a knee-length pencil skirt
a pair of blue jeans
a pair of wide trousers
black shorts
grey sweatpants
beige chino trousers""".splitlines()


def mm(v):
    return None if v is None else 1000 * v


def pct(v):
    return None if v is None else 100 * v


def row(name: str, rep: dict) -> dict:
    m, run = rep["metrics"], rep["run"]
    return {"garment": name, "particles": run["particles"], "frames": run["frames"],
            "simulated_s": run["simulated_s"], "wall_s": run["run_s_without_compile"],
            "compile_s": run["compile_s"], "lost": m["lost_vertices"],
            "p99_depth_mm": mm(m["penetration"]["p99_depth"]), "inside_share": m["penetration"]["inside_share"],
            "rest_median_mm": mm(m["rest_distance"]["median"]), "rest_p90_mm": mm(m["rest_distance"]["p90"]),
            "touch_share": m["rest_distance"]["touch_share"], "stretch_p99": m["stretch"]["p99"],
            "settled_at_s": m["settled_at_s"], "final_speed": m["final_mean_speed"],
            "mean_drop_mm": mm(m["mean_drop"]), "split_vertices": run["split_vertices"],
            "loose_vertices": run["loose_vertices"], "goals": rep["goals"]}


def fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def table(rows: list[dict], refused: list[dict]) -> str:
    head = ("| garment | particles | sim s | wall s | lost | p99 depth mm | inside % | rest median mm | rest p90 mm "
            "| p99 stretch % | settled at s | goals met |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        met = sum(r["goals"].values())
        lines.append(f"| {r['garment']} | {r['particles']} | {fmt(r['simulated_s'], '.2f')} "
                     f"| {fmt(r['wall_s'], '.1f')} | {r['lost']} | {fmt(r['p99_depth_mm'], '.1f')} "
                     f"| {fmt(pct(r['inside_share']), '.1f')} | {fmt(r['rest_median_mm'], '.1f')} "
                     f"| {fmt(r['rest_p90_mm'], '.1f')} | {fmt(pct(r['stretch_p99']), '.1f')} "
                     f"| {fmt(r['settled_at_s'], '.2f')} | {met}/{len(r['goals'])} |")
    for r in refused:
        lines.append(f"| {r['garment']} | refused: {r['reason']} |" + " |" * 10)
    return "\n".join(lines)


def summary(rows: list[dict]) -> dict:
    if not rows:
        return {}
    names = rows[0]["goals"].keys()
    return {g: sum(bool(r["goals"][g]) for r in rows) for g in names}


NOTES = """
## Notes

* Engine: Newton's `SolverVBD` on the CPU (warp kernels compile once, about 2-4 min cold, then load from
  `~/.cache/warp` in about 1 s; `compile_s` in each report.json is the first frame's excess over the median frame).
  Wall s includes 3-5 s of setup per garment (the body collider, the model and its colouring).
* Settings (`DrapeConfig.default`): 30 substeps x 1 VBD iteration at 60 fps, an air drag of 4/s, the cloth's rest
  lengths those of the design (the start is pushed out of the body). A VBD iteration costs about 12 ms at 3.2k
  particles and the contact refresh next to nothing (refreshing every 4th substep saved < 5 %), so the cost is
  substeps x iterations; the stretch follows the step size, not the iteration count nor the stiffness. p99 stretch
  of a tee / sleeveless dress / skirt / trousers: 10.7 / 37.6 / 12.8 / 10.1 % at the former 5 x 5, 7.7 / 23.6 /
  8.3 / 6.8 % at 10 x 2, 13.5 / 54.3 / 15.8 % at 10 x 1, 4.9 / 12.8 / 4.5 % at 20 x 1 (tee 13.9 % at 3 x 10; a 3x
  stiffer membrane and contact changed nothing); at 30 x 1 the fitted sleeveless top and the short dress, which hang
  from straps, 6.4 / 7.2 % (12.4 / 13.1 % at 20 x 1) for 28-30 s instead of 22-24 s. Without drag the dress and
  the skirt still moved at 0.08-0.1 m/s at 2 s; 4/s settles them and leaves the stretch as it was. Design rest
  lengths lowered the stretch of the one tee that started inside the body (77 vertices pushed out) from 11.7 to
  8.1 %.
* Before -> after on the same machine, four garments (003, 008, 012, 017), 5 x 5 -> 30 x 1: wall 45 / 48 / 53 /
  43 s -> 27 / 35 / 28 / 21 s; p99 stretch 10.7 / 37.6 / 12.8 / 10.1 % -> 2.7 / 7.2 / 2.4 / 1.9 %; settled at
  1.40 / never / never / 1.80 s -> 0.57 / 0.67 / 0.68 / 0.33 s; rest median 5.5 / 9.7 / 9.5 / 11.6 -> 8.7 / 9.2 /
  11.0 / 13.6 mm. With 20 x 1 instead of 30 x 1 the 20 garments met the stretch goal 16 times (the four sleeveless
  ones at 12-13 %), settled 19 times and rested within 1 cm 14 times.
* Collider: the body proxy as a static triangle mesh (marching cubes of `body_sdf` at 8 mm: within 0.5 mm of the
  SDF at face centres, p99), grown by `margin` = 2 mm, particle radius 3 mm, contacts refreshed every substep.
  Primitive capsules/ellipsoids would not be faster (the contact refresh costs next to nothing), and Newton's
  capsules have one radius, so the tapered limbs and the elliptic torso sweep of the proxy would be approximated by
  cm rather than the mesh's sub-mm.
* Trousers and skirts: their waist is looser than the hips (the generator adds ease everywhere), so without help
  they slide to the floor (a pair of jeans lost every vertex); their waistband rim is drawn in onto the body (1 mm
  beyond the contact surface: an elastic or a belt, `DrapeConfig.cinch_waist`) and pinned there. Against the rim
  pinned where the design put it: rest median of the three skirts 11.0 / 11.7 / 9.0 -> 8.0 / 8.3 / 8.7 mm and of
  the five trousers and shorts 12.1-13.7 -> 11.3-12.4 mm; p99 stretch of the eight 1.9-2.9 -> 2.2-3.0 %; the
  skirts fall in folds from the waist.
* Contact stiffness 1e4 let the shoulders sink in (a tee fell through with 2 substeps); 1e5 holds. Stiffer cloth
  (1e6) with contact 1e5 fell through at 5 substeps.
* Non-manifold edges (2 garments of 20 here: 004 has an edge shared by four triangles, 016 two sliver flaps) are
  repaired before the checks (`repair_non_manifold`: a flap is dropped and its tip carried along with the nearest
  cloth vertex; the fans around a shared edge get their own vertex copies), so nothing is refused.
* Open goal: the rest median on the five trousers and shorts and one sleeveless dress (10.4-12.4 mm). The trousers
  hang straight from the waistband and barely move (mean drop 6-10 mm): their legs are tubes 1-3 cm wider than the
  body's legs by design, and a vertical tube does not fall towards the leg inside it, so the cloth within the 20 mm
  band is near the body without resting on it (jeans, before the cinch: median 13 mm at the hips, 94 % of that
  cloth within 20 mm; 25-32 mm below the crotch). Stiffer (better converged) cloth sags less onto the body (wide trousers 11.6 mm at
  5 x 5, 13.3 mm at 20 x 1, 13.6 mm at 30 x 1); a smaller margin and particle radius (1 + 2 mm) did not lower it.
* Wall times were measured on 2 cores shared with other jobs (load average about 2-2.5).
"""


def write_results(args, argv, config, rows, refused, t_all) -> None:
    """Write <results>.json and .md with the garments done so far."""
    total_s = round(time.perf_counter() - t_all, 1)
    command = "nice python experiments/drape_eval.py " + " ".join(argv if argv is not None else sys.argv[1:])
    doc = {"command": command, "engine": engine_version(), "config": dataclasses.asdict(config), "goals": metrics.GOALS,
           "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, shared", "rows": rows,
           "refused": refused, "goals_met": summary(rows), "total_s": total_s}
    write_json(f"{args.results}.json", doc)
    md = ["# Draping generated garments on the body proxy\n",
          f"`{command}` (Newton {doc['engine']['newton']}, warp {doc['engine']['warp']}, {doc['engine']['solver']}; "
          f"{len(rows)} garments draped, {len(refused)} refused). Wall s excludes the one-off kernel compile. "
          f"Goals: nothing lost, p99 depth < 5 mm, rest median < 10 mm where the cloth touches (within "
          f"{1000 * metrics.TOUCH_BAND:.0f} mm), p99 stretch < 10 %, settled (mean speed < "
          f"{metrics.SETTLED_SPEED} m/s to the end) by 2 s, < 60 s wall.\n", table(rows, refused),
          "\nGoals met (garments): " + ", ".join(f"{g} {n}/{len(rows)}" for g, n in doc["goals_met"].items()) + "\n",
          NOTES]
    atomic_write_bytes(f"{args.results}.md", "\n".join(md).encode())


def figure(rows, out: Path, path: Path, picks=("003", "008", "012", "017")) -> None:
    """The before/after previews (`sim.drape.write_outputs`) of one garment of each kind, stacked, each headed by
    its figures: ``path`` (the notebooks' and README's drape picture)."""
    from PIL import Image, ImageDraw

    from wordrobe_lite.fileio import write_png

    tiles = []
    for key in picks:
        r = next((r for r in rows if r["garment"].startswith(key)), None)
        if r is None or not (out / r["garment"] / "preview.png").is_file():
            continue
        img = Image.open(out / r["garment"] / "preview.png").convert("RGB")
        head = Image.new("RGB", (img.width, 18), (255, 255, 255))
        ImageDraw.Draw(head).text((4, 3), f"{r['garment'][4:]}: stretch p99 {fmt(r['stretch_p99'], '.1%')}, rest "
                                          f"median {fmt(r['rest_median_mm'], '.1f')} mm, settled at "
                                          f"{fmt(r['settled_at_s'], '.2f')} s, {r['wall_s']:.0f} s wall", fill=(0, 0, 0))
        tiles += [np.asarray(head), np.asarray(img)]
    if tiles:
        width = max(t.shape[1] for t in tiles)
        write_png(path, np.concatenate([np.pad(t, ((0, 0), (0, width - t.shape[1]), (0, 0)), constant_values=255)
                                        for t in tiles]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--garments", default="/tmp/g/batch")
    ap.add_argument("--out", default="/tmp/g/draped")
    ap.add_argument("--results", default="results/drape")
    ap.add_argument("--limit", type=int, default=None, help="drape only the first N garments")
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--order", default=None, help="comma-separated folder-name prefixes to drape first (e.g. 001,016)")
    ap.add_argument("--table-only", action="store_true",
                    help="rewrite <results>.md (and the figure, from the previews in --out) from <results>.json")
    ap.add_argument("--figure", default="docs/drape.png", help="before/after sheet of a tee, a dress, a skirt, trousers")
    args = ap.parse_args(argv)
    if args.table_only:
        doc = read_json(f"{args.results}.json")
        argv = doc["command"].split()[3:]
        t_all = time.perf_counter() - doc["total_s"]
        write_results(args, argv, DrapeConfig(**doc["config"]), doc["rows"], doc["refused"], t_all)
        figure(doc["rows"], Path(args.out), Path(args.figure))
        return 0
    garments = Path(args.garments)
    if not garments.exists():
        prompts = garments.parent / f"{garments.name}-prompts.txt"
        prompts.parent.mkdir(parents=True, exist_ok=True)
        prompts.write_text("\n".join(PROMPTS) + "\n")
        if wordrobe(["generate", "--prompts", str(prompts), "--out", str(garments), "--threads", "1", "--quiet"]):
            return 1
    folders = sorted(p.parent for p in garments.glob("*/garment.obj"))
    if args.order:
        first = [f for key in args.order.split(",") for f in folders if f.name.startswith(key)]
        folders = first + [f for f in folders if f not in first]
    folders = folders[: args.limit]
    config = DrapeConfig.default()
    if args.seconds is not None:
        config = config.replace(seconds=args.seconds)
    rows, refused, t_all = [], [], time.perf_counter()
    for k, folder in enumerate(folders):
        mesh = load_mesh(folder / "garment.obj")
        try:
            result = drape(mesh, config)
        except DrapeError as exc:
            refused.append({"garment": folder.name, "reason": str(exc)})
            print(f"[{k + 1}/{len(folders)}] {folder.name}: refused: {exc}", flush=True)
            continue
        write_outputs(mesh, result, Path(args.out) / folder.name, source=str(folder / "garment.obj"))
        rows.append(row(folder.name, report(result)))
        r = rows[-1]
        write_results(args, argv, config, rows, refused, t_all)
        print(f"[{k + 1}/{len(folders)}] {folder.name}: {r['wall_s']:.1f} s, lost {r['lost']}, depth "
              f"{fmt(r['p99_depth_mm'], '.1f')} mm, rest {fmt(r['rest_median_mm'], '.1f')} mm, stretch "
              f"{fmt(r['stretch_p99'], '.3f')}, settled {r['settled_at_s']}", flush=True)
    write_results(args, argv, config, rows, refused, t_all)
    figure(rows, Path(args.out), Path(args.figure))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
