"""``wordrobe data ...`` (notebook 00): make, import, inspect and render garment datasets."""
from __future__ import annotations

import json
from pathlib import Path

from ..config import FRAME_PRESETS, POSE_MODES, PRESETS, DataConfig
from ..data.dataset import info, make_dataset, open_dataset
from ..garments.frame import frame
from ..garments.io import expand_inputs, import_garments
from ..viz.render import gallery
from . import HelpFormatter



def add_parser(subparsers) -> None:
    p = subparsers.add_parser("data", help="make, import, inspect and render garment datasets",
                              description="Make, import, inspect and render garment datasets (format v1).")
    sub = p.add_subparsers(dest="data_command", metavar="SUBCOMMAND", required=True)

    f = sub.add_parser("frame", help="print the canonical frame's landmarks as JSON",
                       description="Print the canonical frame's landmarks (metres) as JSON.")
    f.add_argument("--arm-angle", type=float, default=0.0, help="degrees below horizontal (0 = T-pose)")
    f.set_defaults(func=_frame)

    m = sub.add_parser(
        "make", help="generate procedural garments with UDF ground truth",
        description="Generate procedural garments and their UDF ground truth into a dataset folder. "
                    "Re-running the same command resumes an interrupted build; the same seed gives "
                    "byte-identical files.",
        formatter_class=HelpFormatter)
    m.add_argument("--out", required=True, help="dataset folder to create (or resume)")
    m.add_argument("--per-category", type=int, required=True, help="garments per category")
    m.add_argument("--seed", type=int, default=0, help="dataset seed")
    m.add_argument("--categories", nargs="+", default=None, metavar="CAT",
                   help="categories to generate, or the group names seen / unseen (default: all 19)")
    m.add_argument("--workers", type=int, default=None, help="worker processes (default: min(2, CPUs))")
    m.add_argument("--preset", choices=PRESETS, default="default",
                   help="DataConfig preset: sample counts and coarse-mesh size")
    m.add_argument("--arm-angle", type=float, default=0.0, help="arm angle in degrees below horizontal (0 = T-pose)")
    m.add_argument("--overwrite", action="store_true", help="delete an existing dataset in --out first")
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.set_defaults(func=_make)

    i = sub.add_parser(
        "import", help="import real garment meshes (OBJ/PLY/GLB/OFF, Korosteleva folders)",
        description="Align real garment meshes to the canonical frame and add them, with UDF ground truth, "
                    "to a dataset folder (group 'unseen', split 'test' unless given). Files, folders of files "
                    "and Korosteleva sample folders (<name>_sim.obj + specification.json) are accepted.",
        formatter_class=HelpFormatter)
    i.add_argument("paths", nargs="+", metavar="PATH", help="mesh files or folders")
    i.add_argument("--out", required=True, help="dataset folder (created, or added to)")
    i.add_argument("--frame", choices=FRAME_PRESETS, default="auto",
                   help="source frame preset (see wordrobe_lite.garments.io)")
    i.add_argument("--units", choices=("auto", "m", "dm", "cm"), default="auto", help="source units")
    i.add_argument("--pose", choices=POSE_MODES, default="auto",
                   help="auto raises the sleeves of A-pose tops to the canonical T-pose; keep leaves them")
    i.add_argument("--category", default=None, help="category of all inputs (default: guessed from file names)")
    i.add_argument("--group", choices=("seen", "unseen"), default="unseen", help="group of the imported garments")
    i.add_argument("--split", choices=("train", "test"), default="test", help="split of the imported garments")
    i.add_argument("--max-faces", type=int, default=20_000, help="decimate meshes with more faces than this")
    i.add_argument("--preset", choices=PRESETS, default="default", help="DataConfig preset")
    i.add_argument("--seed", type=int, default=0, help="seed of the ground-truth sampling")
    i.add_argument("--quiet", action="store_true", help="no progress bar")
    i.set_defaults(func=_import)

    n = sub.add_parser("info", help="summarise a dataset folder",
                       description="Summarise a dataset: garments per category, group and split, faces, "
                                   "samples, disk size.")
    n.add_argument("dir", help="dataset folder")
    n.add_argument("--json", action="store_true", help="print the summary as JSON")
    n.set_defaults(func=_info)

    r = sub.add_parser("render", help="render a dataset's garments into a PNG gallery",
                       description="Render garments of a dataset (shaded previews) into a labelled PNG grid.",
                       formatter_class=HelpFormatter)
    r.add_argument("dir", help="dataset folder")
    r.add_argument("--out", required=True, help="PNG file to write")
    r.add_argument("--views", nargs="+", default=["front", "side"], help="views per garment")
    r.add_argument("--max", type=int, default=24, help="at most this many garments (spread over categories)")
    r.add_argument("--split", choices=("train", "test"), default=None, help="only this split")
    r.add_argument("--coarse", action="store_true", help="render the coarse meshes")
    r.add_argument("--size", type=int, default=192, help="pixels per view")
    r.set_defaults(func=_render)


def _frame(args) -> int:
    print(json.dumps(frame(args.arm_angle).to_dict(), indent=2))
    return 0


def _make(args) -> int:
    cfg = DataConfig.preset(args.preset)
    ds = make_dataset(args.out, args.per_category, args.seed, categories=args.categories, workers=args.workers,
                      config=cfg, arm_angle_deg=args.arm_angle, progress=not args.quiet, overwrite=args.overwrite)
    s = info(ds.root)
    print(f"{ds.root}: {s['n_garments']} garments ({s['splits']['train']} train, {s['splits']['test']} test), "
          f"{_size(s['disk_bytes'])}")
    return 0


def _import(args) -> int:
    wanted = {str(Path(p).resolve()) for p in expand_inputs(args.paths)}
    ds = import_garments(args.paths, args.out, frame=args.frame, units=args.units, category=args.category,
                         max_faces=args.max_faces, config=DataConfig.preset(args.preset), seed=args.seed,
                         group=args.group, split=args.split, progress=not args.quiet, pose=args.pose)
    for e in ds.select():
        if e.get("source") != "import" or e.get("import_file") not in wanted:
            continue
        rep = ds.meta(e).get("import_report", {})
        warn = "; ".join(rep.get("warnings", []))
        print(f"{e['id']:<28} {e['category']:<24} {e['n_faces']:>7} faces  {rep.get('units', '?'):>2} "
              f"{rep.get('frame', '?'):<11} {warn}")
    print(f"{ds.root}: {len(ds)} garments")
    return 0


def _size(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def format_info(s: dict) -> str:
    """The human-readable table printed by ``wordrobe data info``."""
    lines = [f"dataset  {s['root']}  (format v{s['version']}, wordrobe_lite {s['package_version']}, seed {s['seed']})",
             "", f"{'category':<26}{'group':<8}{'train':>6}{'test':>6}{'faces (min-max)':>18}"]
    for cat, c in s["categories"].items():
        lines.append(f"{cat:<26}{c['group']:<8}{c['train']:>6}{c['test']:>6}"
                     f"{str(c['faces_min']) + '-' + str(c['faces_max']):>18}")
    lines += ["", f"garments {s['n_garments']}: seen {s['groups']['seen']}, unseen {s['groups']['unseen']}; "
                  f"train {s['splits']['train']}, test {s['splits']['test']}; "
                  + ", ".join(f"{k} {v}" for k, v in s["sources"].items()),
              f"samples per garment: {s['samples']['points']} surface points, "
              f"{s['samples']['queries_per_mesh']} UDF queries per mesh (fine and coarse)",
              f"disk {_size(s['disk_bytes'])}"]
    return "\n".join(lines)


def _info(args) -> int:
    s = info(args.dir)
    print(json.dumps(s, indent=2, sort_keys=True) if args.json else format_info(s))
    return 0


def _render(args) -> int:
    ds = open_dataset(args.dir)
    if args.max < 1:
        raise ValueError(f"--max must be >= 1, got {args.max}")
    entries = ds.select(split=args.split)
    if not entries:
        raise ValueError(f"{ds.root} has no garments{' in split ' + args.split if args.split else ''} to render")
    # round-robin over categories so a small --max still shows every category
    by_cat: dict[str, list] = {}
    for e in entries:
        by_cat.setdefault(e["category"], []).append(e)
    picked = []
    while len(picked) < min(args.max, len(entries)):
        for lst in by_cat.values():
            if lst and len(picked) < args.max:
                picked.append(lst.pop(0))
    items = [(e["id"], ds.mesh(e, coarse=args.coarse)) for e in picked]
    views = [_view(v) for v in args.views]
    out = gallery(items, args.out, views=tuple(views), size=args.size)
    print(f"wrote {out} ({len(items)} garments)")
    return 0


def _view(v: str):
    """'front' or 'AZ,EL' (degrees)."""
    if "," in v:
        try:
            az, el = (float(x) for x in v.split(","))
        except ValueError as exc:
            raise ValueError(f"view {v!r} is neither a name nor 'azimuth,elevation' in degrees") from exc
        return (az, el)
    return v
