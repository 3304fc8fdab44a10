"""How well an embedder puts text and images in one space: retrieval and the modality gap (notebook 03).

`evaluate_embedder` embeds the held-out renders of an evaluation pool (`wordrobe_lite.text.embedders.lit.build_pool`, split
"eval": garments never seen in training, fresh views and texture prompts) and their first captions, photos and
sketches separately, and reports:

* text->image and image->text recall at 1 and 5 (the share of queries whose own partner is among the k nearest of
  the M candidates; chance is k / M), and a category-level text->image top-1 (the nearest image shows a garment of
  the caption's category; chance is the sum of squared category shares);
* the modality gap of Liang et al. 2022: the distance between the centroids of the image and of the text
  embeddings (unit vectors, so 0..2), and the mean cosine of matching and of non-matching pairs;

each with the raw embeddings and with the modality-centred ones (``normalize(e - mean of its modality)``, the
means measured on the training pool: what "minilm-lit" does by default).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import fileio
from .lit import PHOTO, SKETCH


def recall_at_k(sim: np.ndarray, k: int) -> float:
    """Share of rows i whose column i is among the k largest entries of row i of ``sim`` (Q x Q)."""
    sim = np.asarray(sim)
    own = np.diag(sim)[:, None]
    rank = (sim > own).sum(axis=1)          # ties count in the query's favour
    return float((rank < k).mean())


def _scores(img: np.ndarray, txt: np.ndarray, category: np.ndarray) -> dict:
    m = len(img)
    sim = txt @ img.T                       # rows: text queries
    cat_hit = float((category[sim.argmax(axis=1)] == category).mean())
    share = np.bincount(category) / m
    off = ~np.eye(m, dtype=bool)
    return {"n": int(m),
            "text_to_image": {"R@1": recall_at_k(sim, 1), "R@5": recall_at_k(sim, 5)},
            "image_to_text": {"R@1": recall_at_k(sim.T, 1), "R@5": recall_at_k(sim.T, 5)},
            "chance": {"R@1": 1.0 / m, "R@5": min(5, m) / m},
            "category_top1": {"text_to_image": cat_hit, "chance": float((share ** 2).sum())},
            "gap": float(np.linalg.norm(img.mean(0) - txt.mean(0))),
            "cos_matching": float(np.diag(sim).mean()),
            "cos_other": float(sim[off].mean()) if m > 1 else float("nan")}


def evaluate_embedder(embedder, pool) -> dict:
    """Retrieval and modality-gap numbers of ``embedder`` on an evaluation `Pool` (see the module docstring)."""
    out = {"embedder": embedder.identity(), "n_garments": pool.n_garments, "categories": list(pool.categories),
           "training": dict(getattr(embedder, "info", {}) or {})}
    for name, kind in (("photo", PHOTO), ("sketch", SKETCH)):
        sub = pool.select(pool.kind == kind)
        if len(sub) < 2:
            continue
        texts = [str(c) for c in sub.captions[:, 0]]
        res = {}
        with embedder.raw():
            res["raw"] = _scores(embedder.embed_image(list(sub.images)).numpy(), embedder.embed_text(texts).numpy(),
                                 sub.category)
        if embedder.text_mean is not None:
            before = embedder.centred
            embedder.centred = True
            try:
                res["centred"] = _scores(embedder.embed_image(list(sub.images)).numpy(),
                                         embedder.embed_text(texts).numpy(), sub.category)
            finally:
                embedder.centred = before
        out[name] = res
    return out


def results_markdown(res: dict, title: str = "Embedder retrieval", command: str | None = None) -> str:
    """A markdown report of `evaluate_embedder`'s result."""
    ident = res["embedder"]
    lines = [f"# {title}", "",
             f"Embedder `{ident['name']}` version `{ident['version']}` ({ident['dim']}-d); held-out evaluation pool: "
             f"{res['n_garments']} garments never seen in training, {len(res['categories'])} categories, fresh views "
             "and texture prompts.  R@k: share of queries whose own partner is among the k nearest candidates.", ""]
    t = res.get("training") or {}
    if t.get("steps"):
        lines += [f"Trained {t['steps']} steps on {t.get('n_train_renders', '?')} renders of "
                  f"{t.get('n_train_garments', '?')} garments: {t.get('train_s', 0) / 60:.1f} min of training steps "
                  f"(+ {t.get('data_s', 0) / 60:.1f} min rendering and captioning).", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    lines += ["| renders | embeddings | M | text→image R@1 | R@5 | image→text R@1 | R@5 | chance R@1 / R@5 | "
              "category top-1 (chance) | modality gap | cos matching / other |",
              "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name in ("photo", "sketch"):
        for mode in ("raw", "centred"):
            r = res.get(name, {}).get(mode)
            if r is None:
                continue
            lines.append(
                f"| {name} | {mode} | {r['n']} | {r['text_to_image']['R@1']:.3f} | {r['text_to_image']['R@5']:.3f} | "
                f"{r['image_to_text']['R@1']:.3f} | {r['image_to_text']['R@5']:.3f} | "
                f"{r['chance']['R@1']:.3f} / {r['chance']['R@5']:.3f} | "
                f"{r['category_top1']['text_to_image']:.3f} ({r['category_top1']['chance']:.3f}) | {r['gap']:.3f} | "
                f"{r['cos_matching']:.3f} / {r['cos_other']:.3f} |")
    lines += ["", "Modality gap (Liang et al. 2022): distance between the centroids of the image and of the text unit "
              "embeddings.  \"centred\": each modality minus its mean over the training pool, renormalised; the "
              "shipped embedder centres by default, so that text queries land where image embeddings live "
              "(what the weakly supervised mapping needs).", ""]
    return "\n".join(lines)


def write_results(res: dict, json_path=None, md_path=None, title: str = "Embedder retrieval",
                  command: str | None = None) -> None:
    """Write `evaluate_embedder`'s result as JSON and/or markdown (atomically)."""
    if json_path is not None:
        fileio.write_json(Path(json_path), {**res, **({"command": command} if command else {})})
    if md_path is not None:
        fileio.atomic_write_bytes(Path(md_path), results_markdown(res, title, command).encode("utf-8"))
