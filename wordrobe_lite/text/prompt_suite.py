"""Does the garment match the words?  A prompt suite for text -> garment (notebook 03_text_to_garment).

The MSE of WordRobe's Table 3 measures how close a mapping lands to a garment's latent *from its renders*; a user
types words.  This suite asks in words and measures what comes back:

* **Category prompts** (`CATEGORY_PROMPTS`): two descriptions for each of the 19 categories, written with nouns and
  phrasings the training captions never use ("slacks", "anorak", "waistcoat", "sundress", "boiler suit" ...;
  `novel_prompts` checks that no prompt equals a training caption).  The predicted latent is classified by its
  nearest training latent: categories ranked by the distance to their closest training garment give top-1 and
  top-3 (chance 1/19 and 3/19), and the garment *kind* (top, dress, skirt, pants, jumpsuit) gives a coarser top-1.
  With decoding, the decoded mesh is encoded again and classified the same way ("decoded"), which also catches
  latents that decode into something else.
* **Attribute pairs** (`ATTRIBUTE_PAIRS`): two prompts that differ in one attribute ("a mini skirt" / "a maxi
  skirt", long / short sleeves, with / without a hood, loose / fitted).  A pair is right when the attribute measured
  on the first garment exceeds the one measured on the second (strictly: ties count as wrong; chance 50 %).  Two
  measurements: on the decoded mesh (`geometry_measures`: hem height, sleeve reach along x, height above the neck,
  front-to-back depth of the body part) and on the design parameters of the nearest training garment
  (`param_measures`), which needs no decoding.

`evaluate_prompts` runs both for one mapping; `results_markdown` writes the table of
``experiments/text2garment_eval.py``.
"""
from __future__ import annotations

import numpy as np
from tqdm.auto import tqdm

from ..garments.frame import frame
from ..garments.params import FEATURES, param_space
from ..geometry.mesh import sample_surface, to_network_mesh
from .pairs import garment_latents

#: Two paraphrases per category, in words the training captions never use (module docstring).
CATEGORY_PROMPTS = {
    "tee": ["a casual shirt with sleeves", "a plain everyday tee-shirt with sleeves"],
    "tee_sleeveless": ["a singlet with bare arms", "an armless summer shirt"],
    "tee_hood": ["a pullover sweatshirt with a hood", "a hooded sweatshirt with sleeves"],
    "jacket": ["a blazer that is open at the front", "a long-sleeved windbreaker left unzipped"],
    "jacket_sleeveless": ["a waistcoat open at the front", "an open body warmer with no sleeves"],
    "jacket_hood": ["an anorak with a hood and long sleeves", "a zip-up hooded windbreaker"],
    "jacket_hood_sleeveless": ["a hooded body warmer without sleeves", "a sleeveless anorak with a hood"],
    "dress": ["a gown with sleeves", "a one-piece dress that covers the arms"],
    "dress_sleeveless": ["a strappy summer sundress", "a gown with bare arms"],
    "wb_dress_sleeveless": ["a sundress cinched with a band at the waist", "a gown with bare arms and a belt"],
    "skirt_2_panels": ["a simple skirt sewn from a front and a back piece", "a plain two-piece skirt"],
    "skirt_4_panels": ["a skirt cut from four gores", "a skirt with four vertical seams"],
    "skirt_8_panels": ["a skirt cut from eight gores", "a swirling skirt with eight seams"],
    "skirt_waistband": ["a skirt sewn onto a broad waist band", "a skirt with a thick band at the waist"],
    "pants_straight_sides": ["a pair of slacks", "a pair of chinos"],
    "wb_pants_straight": ["slacks with a sewn-on waist band", "chinos with a broad band at the waist"],
    "jumpsuit": ["a boiler suit with sleeves", "a one-piece coverall with long sleeves"],
    "jumpsuit_sleeveless": ["a romper with long legs and no sleeves", "a boiler suit without sleeves"],
    "wb_jumpsuit_sleeveless": ["a belted romper with long legs and no sleeves", "a sleeveless coverall with a belt"],
}

#: (attribute, prompt expected to measure HIGHER, prompt expected to measure lower).
ATTRIBUTE_PAIRS = [
    ("hem_height", "a mini skirt", "a maxi skirt"),
    ("hem_height", "a short skirt that stops above the knee", "a long skirt that reaches the ankles"),
    ("hem_height", "a short dress above the knee", "a long dress down to the ankles"),
    ("hem_height", "a pair of shorts", "a pair of full-length trousers"),
    ("sleeve_reach", "a long-sleeved t-shirt", "a short-sleeved t-shirt"),
    ("sleeve_reach", "a long-sleeved top", "a short-sleeved top"),
    ("sleeve_reach", "a jacket with long sleeves", "a sleeveless jacket"),
    ("sleeve_reach", "a dress with long sleeves", "a sleeveless dress"),
    ("hood", "a jacket with a hood", "a jacket without a hood"),
    ("hood", "a top with a hood", "a top without a hood"),
    ("hood", "a hooded vest", "a vest"),
    ("girth", "a pair of loose trousers", "a pair of fitted trousers"),
    ("girth", "a loose t-shirt", "a fitted t-shirt"),
    ("girth", "an oversized top", "a tight top"),
]
ATTRIBUTES = ("hem_height", "sleeve_reach", "hood", "girth")


def kind_of(category: str) -> str:
    """top, dress, skirt, pants or jumpsuit."""
    return FEATURES[category].kind


def novel_prompts(captions) -> dict:
    """How many suite prompts equal a training caption (case-insensitive): should be none."""
    seen = {" ".join(str(c).lower().split()) for c in np.asarray(captions).reshape(-1)}
    prompts = [p for ps in CATEGORY_PROMPTS.values() for p in ps] + [p for _, a, b in ATTRIBUTE_PAIRS for p in (a, b)]
    hits = sorted({p for p in prompts if p.lower() in seen})
    return {"n_prompts": len(set(prompts)), "n_in_training_captions": len(hits), "in_training_captions": hits}


# --------------------------------------------------------------------------------------------------- measures
def geometry_measures(mesh) -> dict:
    """Attribute measures of a decoded mesh in canonical metres (percentiles, so stray ghost bits weigh little):
    ``hem_height`` (2nd percentile of y), ``sleeve_reach`` (99th percentile of |x|), ``hood`` (99.5th percentile
    of y minus the neck height), ``girth`` (front-to-back extent, 95th - 5th percentile of z, of the part within
    0.25 m of the body axis)."""
    v = np.asarray(mesh.vertices, np.float64)
    if len(v) == 0:
        return {a: None for a in ATTRIBUTES}
    body = v[np.abs(v[:, 0]) < 0.25]
    body = body if len(body) >= 10 else v
    return {"hem_height": float(np.percentile(v[:, 1], 2)), "sleeve_reach": float(np.percentile(np.abs(v[:, 0]), 99)),
            "hood": float(np.percentile(v[:, 1], 99.5) - frame().neck_y),
            "girth": float(np.percentile(body[:, 2], 95) - np.percentile(body[:, 2], 5))}


def param_measures(category: str, params: dict) -> dict:
    """The same attributes read from a garment's design parameters: ``hem_height`` (hem_y, m), ``sleeve_reach``
    (sleeve length as a share of the arm, 0 without sleeves), ``hood`` (1 or 0), ``girth`` (the position of its ease
    parameter in the category's range, 0..1)."""
    ft = FEATURES[category]
    ease = next((k for k in ("torso_ease", "leg_ease", "waist_ease") if k in params), None)
    girth = None
    if ease is not None:
        spec = param_space(category)[ease]
        girth = (float(params[ease]) - spec["low"]) / max(spec["high"] - spec["low"], 1e-9)
    return {"hem_height": float(params["hem_y"]) if "hem_y" in params else None,
            "sleeve_reach": float(params.get("sleeve_length", 0.0)) if ft.kind in ("top", "dress", "jumpsuit") else 0.0,
            "hood": 1.0 if ft.hood else 0.0, "girth": girth}


# ------------------------------------------------------------------------------------------------- evaluation
def _rank(z: np.ndarray, train_phi: np.ndarray, train_cat: np.ndarray, n_cats: int):
    """(categories sorted by distance to their nearest training latent, index of the nearest training garment)."""
    d = np.linalg.norm(train_phi - z[None], axis=1)
    best = np.full(n_cats, np.inf)
    np.minimum.at(best, train_cat, d)
    return np.argsort(best, kind="stable"), int(np.argmin(d))


def _encode_like_pairs(space, mesh, pairs) -> np.ndarray:
    """The latent of a decoded mesh, averaged over point sets as the pairs' latents are (`pairs.garment_latents`)."""
    k = int(pairs.info.get("latent_samples", 1))
    pts, _ = sample_surface(to_network_mesh(mesh), k * int(space.config.n_points), np.random.default_rng(0))
    return garment_latents(space, pts[None].astype(np.float32), k)[0]


def evaluate_prompts(mapping, embedder, space, pairs, resolution: int = 64, decode: bool = True,
                     progress: bool = False, keep_meshes: bool = False) -> dict:
    """The suite for one mapping (module docstring).  ``pairs``: the mapping's `Pairs` (its training garments are
    the reference).  Returns a JSON-able dict (``meshes`` too, by prompt, with ``keep_meshes``)."""
    train = pairs.train()
    cats = list(pairs.categories)
    n = len(cats)
    phi = train.phi.astype(np.float64)
    cat_prompts = [(c, p) for c in cats for p in CATEGORY_PROMPTS[c]]
    attr_prompts = sorted({p for _, a, b in ATTRIBUTE_PAIRS for p in (a, b)})
    prompts = [p for _, p in cat_prompts] + [p for p in attr_prompts if p not in {q for _, q in cat_prompts}]
    Z = mapping(embedder.embed_text(prompts))
    by_prompt = {}
    for p, z in tqdm(list(zip(prompts, Z)), desc="prompt suite", unit="prompt", disable=not progress):
        order, nn = _rank(z, phi, train.category, n)
        rec = {"latent_rank": [cats[i] for i in order[:3]], "nearest": str(train.ids[nn]),
               "nearest_category": cats[int(train.category[nn])],
               "param_measures": param_measures(cats[int(train.category[nn])], train.params[nn])}
        if decode:
            mesh = space.decode(z, resolution=int(resolution))
            rec["n_faces"] = int(len(mesh.faces))
            rec["geometry_measures"] = geometry_measures(mesh)
            if len(mesh.faces):
                z2 = _encode_like_pairs(space, mesh, pairs)
                rec["decoded_rank"] = [cats[i] for i in _rank(z2, phi, train.category, n)[0][:3]]
            else:
                rec["decoded_rank"] = []
            if keep_meshes:
                rec["mesh"] = mesh
        by_prompt[p] = rec

    def cat_scores(key):
        rows = [(c, by_prompt[p].get(key, [])) for c, p in cat_prompts]
        if not rows or any(r is None for _, r in rows):
            return None
        return {"top1": float(np.mean([bool(r) and r[0] == c for c, r in rows])),
                "top3": float(np.mean([c in r[:3] for c, r in rows])),
                "kind_top1": float(np.mean([bool(r) and kind_of(r[0]) == kind_of(c) for c, r in rows]))}

    kinds = [kind_of(c) for c in cats]
    chance = {"top1": 1 / n, "top3": min(3, n) / n,
              "kind_top1": float(np.mean([kinds.count(kind_of(c)) / n for c, _ in cat_prompts]))}
    category = {"n_prompts": len(cat_prompts), "chance": chance, "latent": cat_scores("latent_rank"),
                "decoded": cat_scores("decoded_rank") if decode else None,
                "per_prompt": [{"category": c, "prompt": p, "latent_top3": by_prompt[p]["latent_rank"],
                                "decoded_top3": by_prompt[p].get("decoded_rank")} for c, p in cat_prompts]}

    pairs_out, per_attr = [], {a: {"geometry": [], "params": []} for a in ATTRIBUTES}
    for attr, hi, lo in ATTRIBUTE_PAIRS:
        row = {"attribute": attr, "higher": hi, "lower": lo}
        for src, key in (("params", "param_measures"), ("geometry", "geometry_measures")):
            if key not in by_prompt[hi]:
                continue
            a, b = by_prompt[hi][key][attr], by_prompt[lo][key][attr]
            ok = a is not None and b is not None and a > b
            row[src] = {"higher": a, "lower": b, "correct": bool(ok), "tie": a is not None and a == b}
            per_attr[attr][src].append(ok)
        pairs_out.append(row)

    def acc(src):
        vals = [ok for a in ATTRIBUTES for ok in per_attr[a][src]]
        return None if not vals else float(np.mean(vals))

    attributes = {"n_pairs": len(ATTRIBUTE_PAIRS), "chance": 0.5,
                  "params": acc("params"), "geometry": acc("geometry") if decode else None,
                  "by_attribute": {a: {src: (float(np.mean(v)) if v else None) for src, v in per_attr[a].items()}
                                   for a in ATTRIBUTES},
                  "pairs": pairs_out}
    out = {"mapping": mapping.identity(), "resolution": int(resolution) if decode else None,
           "novelty": novel_prompts(train.captions), "category": category, "attributes": attributes,
           "prompts": {p: {k: v for k, v in r.items() if k != "mesh"} for p, r in by_prompt.items()}}
    if keep_meshes:
        out["meshes"] = {p: r["mesh"] for p, r in by_prompt.items() if "mesh" in r}
    return out


def _pct(x) -> str:
    return "—" if x is None else f"{100 * x:.0f} %"


def results_markdown(results: dict, title: str = "Text -> garment: does the garment match the words?",
                     command: str | None = None) -> str:
    """A markdown report of one or more `evaluate_prompts` results (``results``: name -> result)."""
    names = list(results)
    first = results[names[0]]
    ch = first["category"]["chance"]
    lines = [f"# {title}", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    nov = first["novelty"]
    lines += [f"{first['category']['n_prompts']} category prompts (2 per category, paraphrases; "
              f"{nov['n_in_training_captions']} of {nov['n_prompts']} suite prompts equal a training caption) and "
              f"{first['attributes']['n_pairs']} attribute pairs. Category by the nearest training latent of the "
              "predicted latent (\"latent\") and of the decoded mesh encoded again (\"decoded\"); attribute pairs "
              "measured on the nearest training garment's design parameters (\"params\") and on the decoded mesh "
              f"(\"geometry\", MeshUDF at resolution {first['resolution']}). Ties count as wrong.", "",
              "| mapping | category top-1 (latent / decoded) | top-3 | kind top-1 | attribute pairs (params / geometry) |",
              "|---|---:|---:|---:|---:|"]
    for name in names:
        r = results[name]
        lat, dec = r["category"]["latent"], r["category"]["decoded"] or {}
        lines.append(f"| {name} | {_pct(lat['top1'])} / {_pct(dec.get('top1'))} | {_pct(lat['top3'])} / "
                     f"{_pct(dec.get('top3'))} | {_pct(lat['kind_top1'])} / {_pct(dec.get('kind_top1'))} | "
                     f"{_pct(r['attributes']['params'])} / {_pct(r['attributes']['geometry'])} |")
    lines.append(f"| chance | {_pct(ch['top1'])} | {_pct(ch['top3'])} | {_pct(ch['kind_top1'])} | 50 % |")
    lines += ["", "Attribute pairs by attribute (params / geometry):", "",
              "| mapping | " + " | ".join(ATTRIBUTES) + " |", "|---|" + "---:|" * len(ATTRIBUTES)]
    for name in names:
        ba = results[name]["attributes"]["by_attribute"]
        lines.append(f"| {name} | " + " | ".join(f"{_pct(ba[a]['params'])} / {_pct(ba[a]['geometry'])}"
                                                  for a in ATTRIBUTES) + " |")
    lines += ["", "Per prompt (top-3 categories by the predicted latent):", "",
              "| category | prompt | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for i, row in enumerate(first["category"]["per_prompt"]):
        cells = []
        for name in names:
            top = results[name]["category"]["per_prompt"][i]["latent_top3"]
            cells.append(", ".join(("**" + t + "**") if t == row["category"] else t for t in top))
        lines.append(f"| {row['category']} | {row['prompt']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
