"""WordRobe's Table 2 on our data: composite texturing vs the Text2Tex-style multiview baseline (notebook 05).

For every (garment, prompt) pair both methods texture the garment (`pipeline.texture_mesh`), and each result gets
the ClipFace-style CLIP score (`metrics.clip_score`: 4 random lit views, cosine with the prompt's text embedding),
its cross-view consistency and its wall time.  Two references keep the score honest:

* **mismatched**: the same renders scored against the *other* prompts of the set (what an unrelated prompt gets:
  the chance level of this embedder);
* **prompt retrieval**: how often the texture's own prompt scores highest among all prompts of the set.

`compare_methods` returns plain dicts (JSON-ready), `results_markdown` the table of ``results/texture_score.md``
(written by ``experiments/texture_score.py``).
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
from tqdm.auto import tqdm

from ..config import TextureConfig
from .metrics import clip_score
from .pipeline import texture_mesh

METHODS = ("composite", "multiview")
#: Texture prompts of the committed table: colours, materials and patterns the procedural generator knows.
PROMPTS = ("a red silk garment", "a navy blue denim garment", "a green and white striped cotton garment",
           "a black leather garment", "a yellow wool garment with polka dots", "a pink floral print garment",
           "a grey plaid flannel garment", "an orange and purple camouflage garment")


def _stats(xs) -> dict:
    a = np.asarray(list(xs), np.float64)
    return {"mean": float(a.mean()), "std": float(a.std()), "n": int(a.size)}


def compare_methods(garments: dict, prompts=PROMPTS, *, embedder, methods=METHODS, n_views: int = 4,
                    resolution: int = 512, view_size: int = 256, n_steps: int | None = None, seed: int = 0,
                    backend="procedural", progress: bool = False) -> dict:
    """Texture every garment with every prompt by each method and score it (module docstring).

    ``garments``: ``{name: trimesh}``; ``embedder``: an `Embedder` with ``embed_text`` and ``embed_image`` (e.g.
    ``wordrobe_lite.text.embedders.factory.load_embedder("minilm-lit")``);
    ``n_steps``: views of the multiview baseline (None: `TextureConfig.default().n_views`).  Returns
    ``{"rows": [one per garment, prompt and method], "summary": {method: {...}}, "time_ratio", "settings"}``.
    """
    prompts = list(prompts)
    if len(prompts) < 2:
        raise ValueError("compare_methods needs at least two prompts (the mismatched reference uses the others)")
    if not garments:
        raise ValueError("compare_methods needs at least one garment")
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"unknown method {m!r}; choose from {', '.join(METHODS)}")
    cfg = dataclasses.replace(TextureConfig.default(), view_size=int(view_size),
                              **({} if n_steps is None else {"n_views": int(n_steps)}))
    rows = []
    jobs = [(g, i, m) for g in garments for i in range(len(prompts)) for m in methods]
    for name, i, method in tqdm(jobs, desc="texture score", disable=not progress):
        prompt = prompts[i]
        t0 = time.perf_counter()
        res = texture_mesh(garments[name], prompt, backend=backend, method=method, resolution=resolution,
                           seed=seed, config=cfg, progress=False)
        seconds = time.perf_counter() - t0
        scores = [clip_score(embedder, res.mesh, res.texture, p, n_views=n_views, seed=seed)["score"]
                  for p in prompts]
        others = [s for j, s in enumerate(scores) if j != i]
        cons = (res.consistency or {}).get("value")
        rows.append({"garment": name, "prompt": prompt, "method": method, "score": scores[i],
                     "mismatched": float(np.mean(others)), "retrieved": bool(int(np.argmax(scores)) == i),
                     "seconds": round(seconds, 3), "generator_calls": len(res.views),
                     "cross_view_consistency": None if cons is None or not np.isfinite(cons) else float(cons)})
    summary = {}
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        cons = [r["cross_view_consistency"] for r in mine if r["cross_view_consistency"] is not None]
        summary[m] = {"score": _stats(r["score"] for r in mine),
                      "mismatched": _stats(r["mismatched"] for r in mine),
                      "retrieval": float(np.mean([r["retrieved"] for r in mine])),
                      "seconds": _stats(r["seconds"] for r in mine),
                      "cross_view_consistency": _stats(cons) if cons else None}
    ratio = None
    if "composite" in summary and "multiview" in summary:
        ratio = summary["multiview"]["seconds"]["mean"] / max(summary["composite"]["seconds"]["mean"], 1e-9)
    ident = embedder.identity() if hasattr(embedder, "identity") else {"name": type(embedder).__name__}
    return {"rows": rows, "summary": summary, "time_ratio": ratio,
            "settings": {"garments": list(garments), "prompts": prompts, "methods": list(methods),
                         "n_views": int(n_views), "resolution": int(resolution), "view_size": int(view_size),
                         "multiview_steps": int(cfg.n_views), "seed": int(seed),
                         "backend": backend if isinstance(backend, str) else type(backend).__name__,
                         "embedder": ident}}


def results_markdown(res: dict, command: str = "") -> str:
    """The committed table (``results/texture_score.md``) from `compare_methods` output."""
    s, st = res["summary"], res["settings"]
    lines = ["# Texture: composite vs Text2Tex-style multiview (WordRobe Table 2 on our data)", "",
             f"{len(st['garments'])} garments x {len(st['prompts'])} prompts, backend `{st['backend']}`, "
             f"embedder `{st['embedder'].get('name')}` {st['embedder'].get('version', '')}; CLIP score = mean cosine "
             f"of {st['n_views']} random lit views with the prompt (ClipFace); texture {st['resolution']}^2, "
             f"views {st['view_size']} px, multiview {st['multiview_steps']} steps; seed {st['seed']}.", "",
             "| method | CLIP score (mean +- std) | mismatched prompts | prompt retrieval | s per garment | "
             "generator calls | cross-view RGB distance |", "|---|---:|---:|---:|---:|---:|---:|"]
    for m, v in s.items():
        calls = sorted({r["generator_calls"] for r in res["rows"] if r["method"] == m})
        cv = v["cross_view_consistency"]
        lines.append(f"| {m} | {v['score']['mean']:.3f} +- {v['score']['std']:.3f} | {v['mismatched']['mean']:.3f} | "
                     f"{100 * v['retrieval']:.0f} % | {v['seconds']['mean']:.2f} | {'/'.join(map(str, calls))} | "
                     f"{'-' if cv is None else format(cv['mean'], '.1f')} |")
    if res.get("time_ratio"):
        lines += ["", f"Multiview / composite wall time: **{res['time_ratio']:.1f}x** (the paper: 13x, 22 s vs about "
                  "5 min on an RTX 4090 with Stable Diffusion + ControlNet)."]
    if command:
        lines += ["", "Command:", "", "```bash", command, "```"]
    return "\n".join(lines) + "\n"
