"""The paper's tables next to ours: read the committed results, check the paper's claims, plot them (notebook 05).

WordRobe (Srivastava et al., ECCV 2024) reports its numbers on CLOTH3D and on the Korosteleva & Lee garments with
a GPU budget, Stable Diffusion + ControlNet and real CLIP; ours come from procedural garments, a 2-core CPU budget, a
procedural texture generator and a LiT-style embedder.  The digits cannot be compared, so every table here compares
**orderings**: each claim of the paper ("the two-stage training reconstructs better than the single-stage Ours*") is
checked against our measurement and reported as agreeing or not.  The paper's own numbers are not bundled (this
package is built offline; see arXiv:2403.17541, Tables 1-4); `PAPER_FACTS` holds the figures we could take from the
public design notes (timings of Table 2's methods).

Every ``results/*.json`` file named here is written by a script in ``experiments/`` (its ``command`` field says
which), so each table can be recomputed.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .geometry.mesh import sample_surface

#: Observations written by hand below this heading of a ``results/*.md`` file survive the script that rewrites it.
NOTES_HEADING = "## Observations"


def kept_observations(md) -> str:
    """The hand-written ``## Observations`` section of the results file ``md`` as the script that rewrites it ends
    its page (heading included), or the heading over a placeholder when there is none yet."""
    md = Path(md)
    text = md.read_text() if md.is_file() else ""
    notes = text.split(NOTES_HEADING, 1)[1] if NOTES_HEADING in text else ""
    return NOTES_HEADING + (notes.rstrip("\n") if notes else "\n\n(to be written from the picture)")


#: Figures from public sources (../shared/DESIGN.md, §2): texture synthesis wall time, the paper's Table 2 setting.
PAPER_FACTS = {
    "texture_seconds": {"composite": 22.0, "multiview": 300.0, "hardware": "RTX 4090, SD 1.5 + depth ControlNet"},
    "texture_speedup": 13.0,
    "text2tex_seconds_2080ti": 500.0 + 360.0,
}

#: The latent ablation's variants in table order (`experiments/latent_ablation.py`) with their paper names.
ABLATION_NAMES = {"drapenet_like": "DrapeNet", "single_stage": "Ours* (single stage)", "no_grad": "Ours w/o L_grad",
                  "no_latent": "Ours w/o L_latent", "ours": "Ours", "no_hard_negatives": "Ours w/o hard negatives",
                  "batch_latent": "Ours, batch L_latent (paper formula)"}
SPLITS = ("unseen", "seen")

#: Claims we check (better variant, worse variant, metric keys, text): WordRobe Tables 1 and 4, and ours.
ABLATION_CLAIMS = (
    ("ours", "drapenet_like", ("cd", "p2s"), "WordRobe's latent space reconstructs better than DrapeNet's", "paper"),
    ("ours", "single_stage", ("cd", "p2s"), "the two-stage (coarse-to-fine) training beats the single-stage Ours*",
     "paper"),
    ("ours", "no_latent", ("delta_area", "delta_vol"), "L_latent makes interpolation smoother", "paper"),
    ("ours", "no_grad", ("cd", "p2s"), "L_grad helps the reconstruction", "ours"),
    ("ours", "no_hard_negatives", ("cd", "p2s"), "hard negatives carve ghost parts", "ours"),
    ("ours", "batch_latent", ("cd", "p2s"), "the queue-estimated L_latent at 0.05 reconstructs better than the "
                                            "paper's batch formula at 0.2", "ours"),
)
#: Display scale and label of each metric.
METRICS = {"cd": (1e4, "CD x1e4"), "p2s": (1e2, "P2S x1e2"), "delta_area": (100.0, "Delta-area %"),
           "delta_vol": (100.0, "Delta-vol %")}


def results_dir() -> Path:
    """The repository's ``results/`` folder (next to the package in a clone)."""
    return Path(__file__).resolve().parents[1] / "results"


def read_result(name: str, results=None):
    """``results/<name>.json`` parsed; a missing file raises FileNotFoundError naming the script that writes it."""
    path = Path(results or results_dir()) / f"{name}.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: it is written by the matching script in experiments/ "
                                "(see notebook 05 for the command)")
    return json.loads(path.read_text(encoding="utf-8"))


# ------------------------------------------------------------------------------------------------- checking claims
def check_claims(rows: list[dict], claims=ABLATION_CLAIMS, splits=SPLITS) -> list[dict]:
    """One record per claim, split and metric: ``{"claim", "source", "split", "metric", "better", "worse",
    "value_better", "value_worse", "agrees"}`` (``agrees`` None when either value is missing)."""
    by = {(r["variant"], r["split"]): r for r in rows}
    out = []
    for better, worse, keys, text, source in claims:
        for split in splits:
            a, b = by.get((better, split)), by.get((worse, split))
            if a is None or b is None:
                continue
            for k in keys:
                va, vb = a.get(k), b.get(k)
                ok = None if va is None or vb is None else bool(va < vb)
                out.append({"claim": text, "source": source, "split": split, "metric": k, "better": better,
                            "worse": worse, "value_better": va, "value_worse": vb, "agrees": ok})
    return out


def claims_markdown(checks: list[dict]) -> list[str]:
    """Bullets (one per claim and split) for the result files."""
    grouped: dict = {}
    for c in checks:
        grouped.setdefault((c["claim"], c["source"], c["better"], c["worse"], c["split"]), []).append(c)
    lines = []
    for (text, source, better, worse, split), cs in grouped.items():
        parts = []
        for c in cs:
            if c["agrees"] is None:
                parts.append(f"{c['metric']}: n/a")
            else:
                parts.append(f"{c['metric']} {c['value_better']:.3g} vs {c['value_worse']:.3g} "
                             f"({'agrees' if c['agrees'] else 'disagrees'})")
        who = "" if source == "paper" else "(our expectation, not the paper's) "
        lines.append(f"* Claim: {who}{text} (`{better}` < `{worse}`). Here, {split}: " + "; ".join(parts) + ".")
    return lines


def agreement(checks: list[dict], source: str | None = "paper") -> tuple[int, int]:
    """(agreeing, checked) over the checks of one source ("paper", "ours" or None for all)."""
    sel = [c for c in checks if c["agrees"] is not None and (source is None or c["source"] == source)]
    return sum(c["agrees"] for c in sel), len(sel)


# ------------------------------------------------------------------------------------------------------- tables
def _num(v, scale, digits=2):
    return None if v is None else round(float(v) * scale, digits)


def ablation_table(rows: list[dict], split: str) -> list[dict]:
    """Table 1 + Table 4 of one split: variant, paper name, CD, P2S, Delta-area, Delta-volume (display units)."""
    order = list(ABLATION_NAMES)
    sel = sorted((r for r in rows if r["split"] == split), key=lambda r: order.index(r["variant"])
                 if r["variant"] in order else len(order))
    return [{"variant": r["variant"], "paper name": ABLATION_NAMES.get(r["variant"], r["variant"]),
             **{METRICS[k][1]: _num(r.get(k), METRICS[k][0], 3 if k == "p2s" else 2) for k in METRICS},
             "garments": r.get("n_garments")} for r in sel]


def mapping_table(res: dict) -> list[dict]:
    """Table 3: the mapping losses (held-out MSE from renders, and from captions), with the constant baseline."""
    labels = {"l2": "L2", "l1_cos": "L1 + cos", "l1": "L1"}
    paper_rank = {"l1": 1, "l1_cos": 2, "l2": 3}
    return [{"loss": labels.get(r["loss"], r["loss"]), "supervision": r["supervision"], "seed": r["seed"],
             "MSE (renders)": round(r["mse_test"], 4), "MSE (captions)": round(r["mse_text"], 4),
             "constant baseline": round(r["mse_const"], 4),
             "paper rank": paper_rank.get(r["loss"]) if r["supervision"] == "weak" else None}
            for r in res["rows"]]


def text2garment_table(res: dict) -> list[dict]:
    """Text -> garment on the garment lexicon's words (``experiments/text2garment_eval.py``): per word split and
    method, the share of prompts whose decoded mesh has the kind, sleeves, hem and hood the words ask for, every
    attribute at once, and one piece; with the chance of a training garment drawn at random."""
    out = []
    attrs = ("kind", "sleeve", "hem", "hood", "all")
    for split in dict.fromkeys(r["split"] for r in res["rows"]):
        for method in dict.fromkeys(r["method"] for r in res["rows"]):
            rs = [r for r in res["rows"] if r["split"] == split and r["method"] == method]
            row = {"words": split, "method": method, "prompts": len(rs)}
            for a in attrs:
                v = [bool(r["right"][a]) for r in rs if a in r["right"]]
                row[a] = round(float(np.mean(v)), 3) if v else None
            row["one piece"] = round(float(np.mean([r["pieces"] == 1 for r in rs])), 3)
            out.append(row)
        ch = res["chance"][split]
        out.append({"words": split, "method": "chance", "prompts": None,
                    **{a: round(float(ch[a]), 3) if a in ch else None for a in attrs}, "one piece": None})
    return out


def real_table(res: dict) -> list[dict]:
    """The real garments (the paper's CLOTH3D generalisation analogue): CD/P2S of the reconstruction vs two
    references, the mean training garment and a constant open cylinder, and of the fitted code when evaluated."""
    rows = []
    for g in res["garments"]:
        rows.append({"garment": Path(g["file"]).stem, "guessed category": g.get("category_guess"),
                     "CD x1e4": _num(g["cd"], 1e4, 1), "P2S x1e2": _num(g["p2s"], 1e2, 2),
                     "mean garment CD x1e4": _num(g["mean_cd"], 1e4, 1),
                     "cylinder CD x1e4": _num(g["cylinder_cd"], 1e4, 1)})
        if g.get("refined_cd") is not None:  # the code fitted to the garment (LatentSpace.fit)
            rows[-1].update({"fitted CD x1e4": _num(g["refined_cd"], 1e4, 1),
                             "fitted P2S x1e2": _num(g["refined_p2s"], 1e2, 2)})
    return rows


def texture_table(res: dict) -> list[dict]:
    """Table 2: CLIP score (mean +- std), the mismatched-prompt reference, prompt retrieval and wall time."""
    out = []
    for m, s in res["summary"].items():
        cv = s.get("cross_view_consistency")
        out.append({"method": m, "CLIP score": round(s["score"]["mean"], 4), "std": round(s["score"]["std"], 4),
                    "mismatched prompts": round(s["mismatched"]["mean"], 4),
                    "prompt retrieval": round(s["retrieval"], 3), "s per garment": round(s["seconds"]["mean"], 2),
                    "cross-view RGB distance": None if cv is None else round(cv["mean"], 2)})
    return out


# -------------------------------------------------------------------------------------------------------- plots
def bar_compare(ax, labels, values, highlight: str | None = None, paper_best: str | None = None, ylabel: str = "",
                title: str = ""):
    """Bars of our values; ``highlight`` (our method) in a strong colour, and labels on the bar the paper reports
    as best ("paper's best") and on the lowest of ours ("lowest here"): where they land on different bars, the
    orderings disagree."""
    vals = np.asarray([np.nan if v is None else float(v) for v in values])
    colours = ["#2b6cb0" if lab == highlight else "#a0aec0" for lab in labels]
    ax.bar(range(len(labels)), np.nan_to_num(vals), color=colours)
    ax.set_xticks(range(len(labels)))
    ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
    if paper_best in labels:
        i = list(labels).index(paper_best)
        ax.annotate("paper's best", (i, np.nan_to_num(vals[i])), xytext=(0, 6), textcoords="offset points",
                    ha="center", fontsize=8, color="#c05621")
    best = int(np.nanargmin(vals)) if np.isfinite(vals).any() else None
    if best is not None:
        ax.annotate("lowest here", (best, vals[best]), xytext=(0, 18), textcoords="offset points", ha="center",
                    fontsize=8, color="#2b6cb0")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.margins(y=0.25)
    return ax


def table(rows: list[dict]) -> tuple[list[str], list[list]]:
    """``(header, rows)`` of a list of dicts with the same keys (for `wordrobe_lite.viz.notebook.show_table`);
    None shows as "-"."""
    if not rows:
        return ["(no rows)"], []
    header = list(rows[0])
    return header, [["-" if r.get(h) is None else r.get(h) for h in header] for r in rows]


def seam_mask(label: np.ndarray) -> np.ndarray:
    """Texels where one painting view meets another (``TextureResult.label``: the view that painted each texel, -1
    inpainted or outside the charts): the view seams a viewer may notice, (R, R) bool.  Chart borders and
    inpainted texels are not seams between views and are left out."""
    lab = np.asarray(label)
    painted = lab >= 0
    m = np.zeros(lab.shape, bool)
    dv = (lab[1:, :] != lab[:-1, :]) & painted[1:, :] & painted[:-1, :]
    dh = (lab[:, 1:] != lab[:, :-1]) & painted[:, 1:] & painted[:, :-1]
    m[1:, :] |= dv
    m[:-1, :] |= dv
    m[:, 1:] |= dh
    m[:, :-1] |= dh
    return m


def overlay_points(ax, reference, reconstruction, n: int = 4000, view: str = "front", seed: int = 0,
                   title: str = ""):
    """Surface samples of ``reference`` (grey) and ``reconstruction`` (orange) of one garment, projected on the
    front (x, y) or side (z, y) plane: where orange strays from grey, the reconstruction is wrong."""
    ix = {"front": 0, "side": 2}[view]
    for mesh, colour, label in ((reference, "#718096", "input"), (reconstruction, "#dd6b20", "reconstruction")):
        if mesh is None or len(mesh.faces) == 0:
            continue
        p = sample_surface(mesh, n, seed)[0]
        ax.scatter(p[:, ix], p[:, 1], s=0.6, c=colour, alpha=0.45, label=label, linewidths=0)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=9)
    return ax
