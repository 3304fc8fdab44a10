"""`texture_mesh`: text prompt -> textured garment, by view-composited texturing (notebook 04).

WordRobe (Srivastava et al., ECCV 2024, §3.3): render the front and mirrored back depth side by side, let a
depth-conditioned generator paint both in one image, and project that image into a UV atlas; inpaint the
few texels neither view sees.  ``method`` picks the variant:

* ``"composite"``: the paper's front | back composite (one generator call);
* ``"composite4"``: a 2x2 composite of front, back, left and right (one call, smaller views);
* ``"multiview"``: the Text2Tex-style baseline (`multiview`): next-best views chosen among 36 candidates,
  K generated one after another, each filling only what is still unpainted, optional refinement.

Stages and their wall times land in ``TextureResult.timings`` (seconds, with ``total``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import trimesh
from PIL import Image
from tqdm.auto import tqdm

from ..config import TextureConfig
from ..geometry.mesh import check_mesh as _check_mesh, face_normals
from ..prompts import check_prompt
from . import composite as _composite
from .generators import get_generator
from .inpaint import inpaint_texture
from .metrics import coverage, cross_view_consistency, seam_discontinuity
from .multiview import paint_multiview
from .project import MIN_COS, blend, project, texel_map, vertex_normals
from .flatten import distortion
from .uv import make_atlas

METHODS = ("composite", "composite4", "multiview")


@dataclass
class TextureResult:
    """Everything `texture_mesh` produced; `report()` is the JSON-able summary written as report.json."""

    mesh: object                  # trimesh.Trimesh with TextureVisuals (uv + texture image)
    texture: np.ndarray           # (R, R, 3) uint8, row 0 = v 1
    atlas: object                 # uv.Atlas
    views: list                   # [(Composite, GenerationResult)] in generation order
    coverage: float               # share of chart texels painted by some view before inpainting
    coverage_after: float         # share of chart texels with a colour after inpainting (1.0: no holes)
    coverage_well_seen: float     # share of chart texels some view faces by at least project.MIN_COS
    seen: np.ndarray              # (R, R) bool texels painted before inpainting
    label: np.ndarray             # (R, R) int8: which view painted each texel (-1 inpainted / outside)
    seam: dict
    consistency: dict
    timings: dict
    prompt: str
    method: str
    backend: str
    seed: int
    understood: dict = field(default_factory=dict)
    ignored: list = field(default_factory=list)
    uv_distortion: dict = field(default_factory=dict)  # `flatten.distortion` of the atlas (density, stretch)
    multiview: dict | None = None  # multiview only: candidates, chosen views, refinement (MultiviewPlan)

    def report(self) -> dict:
        """JSON-able summary: prompt understanding, timings, coverage, charts, seam and consistency."""
        def clean(x):
            if isinstance(x, dict):
                return {str(k): clean(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [clean(v) for v in x]
            if isinstance(x, (np.floating, float)):
                return None if not np.isfinite(x) else round(float(x), 6)
            if isinstance(x, np.integer):
                return int(x)
            if isinstance(x, np.ndarray):
                return clean(x.tolist())
            return x

        return clean({
            "prompt": self.prompt, "method": self.method, "backend": self.backend, "seed": self.seed,
            "understood": self.understood, "ignored": self.ignored,
            "resolution": int(self.texture.shape[0]), "n_faces": int(len(self.atlas.faces)),
            "n_charts": int(self.atlas.n_charts), "uv_reused": bool(self.atlas.reused),
            "uv_reason": self.atlas.reason, "uv_distortion": self.uv_distortion, "n_generator_calls": len(self.views),
            "coverage_before_inpainting": self.coverage, "coverage_after_inpainting": self.coverage_after,
            "coverage_well_seen": self.coverage_well_seen,
            "seam": self.seam,
            "cross_view_consistency": self.consistency, "timings": self.timings,
            **({"multiview": self.multiview} if self.multiview is not None else {}),
        })


def check_mesh(mesh, max_faces: int = 500_000) -> None:
    """Refuse meshes that cannot be textured, with the reason and the fix."""
    _check_mesh(mesh, "the mesh", purpose="texture", area=True, max_faces=max_faces)


def resolve_generator(backend):
    """A generator object from a backend name ("procedural", "controlnet") or an object with ``generate``."""
    if hasattr(backend, "generate"):
        return backend
    try:
        return get_generator(backend)
    except ImportError as exc:  # e.g. the controlnet backend without diffusers, or its module missing
        raise ValueError(f"texture backend {backend!r} is not available here ({exc}); "
                         "use backend='procedural' (embedded) or install what it needs") from exc


def textured_trimesh(atlas, texture: np.ndarray):
    """A trimesh.Trimesh of the atlas with the texture as its base colour (uv + PIL image material)."""
    img = Image.fromarray(np.asarray(texture, dtype=np.uint8))
    material = trimesh.visual.material.SimpleMaterial(image=img, diffuse=[255, 255, 255, 255],
                                                      ambient=[255, 255, 255, 255], specular=[0, 0, 0, 255])
    visual = trimesh.visual.TextureVisuals(uv=atlas.uv, image=img, material=material)
    return trimesh.Trimesh(atlas.vertices, atlas.faces, visual=visual, process=False)


def texture_mesh(mesh, prompt: str, backend="procedural", method: str = "composite", resolution: int | None = 1024,
                 seed: int = 0, config: TextureConfig | None = None, progress: bool = True,
                 unwrap: str = "auto", pack: str = "xatlas") -> TextureResult:
    """Texture a garment mesh from a text prompt (notebook 04); see the module docstring for the methods.

    ``backend``: "procedural" (default, embedded), "controlnet", or any object with the generator protocol
    ``generate(depth, mask, prompt, seed, surface=None, normals=None)``.  ``resolution`` overrides
    ``config.resolution`` (None keeps it).  ``unwrap`` picks the UV atlas of a mesh without usable UVs
    (`uv.make_atlas`: "auto" = garment panels, then projection charts, then xatlas, each if the one before fails;
    "panels"; "projection"; "xatlas") and ``pack`` how the charts are packed ("xatlas": fuller; "shelf": charts
    upright, side by side).  Same inputs and
    seed give the same texture.
    """
    cfg = config or TextureConfig.default()
    if resolution is not None:
        cfg = replace(cfg, resolution=int(resolution))
    if not 16 <= cfg.resolution <= 8192:
        raise ValueError(f"resolution must be between 16 and 8192 texels, got {cfg.resolution}")
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    prompt = check_prompt(prompt)
    check_mesh(mesh, cfg.max_faces)
    gen = resolve_generator(backend)
    timings: dict = {}
    n_steps = 4 + (cfg.n_views + cfg.refine_views if method == "multiview" else 3)
    bar = tqdm(total=n_steps, desc=f"texture ({method})", disable=not progress, leave=False)
    t_start = time.perf_counter()

    def tick(name, t0):
        timings[name] = timings.get(name, 0.0) + time.perf_counter() - t0
        bar.update(1)
        return time.perf_counter()

    multiview_plan = None
    t = time.perf_counter()
    atlas = make_atlas(mesh, resolution=cfg.resolution, padding=cfg.padding, unwrap=unwrap, pack=pack)
    t = tick("atlas", t)
    texels = texel_map(atlas, cfg.resolution)
    # probe points projected with the texels: atlas vertices (for inpainting) and face centroids (seam labels)
    v, f = atlas.vertices, atlas.faces
    centroids = v[f].mean(axis=1)
    points = np.concatenate([texels.points, v, centroids])
    normals = np.concatenate([texels.normals, vertex_normals(v, f), face_normals(v, f)])
    nt, nv = len(texels.points), len(v)
    t = tick("texels", t)

    if method == "multiview":
        areas = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
        col, seen, label, all_c, all_w, views, plan = paint_multiview(
            mesh, points, normals, gen, prompt, seed, view_size=cfg.view_size, n_views=cfg.n_views,
            timings=timings, progress=bar, face_slice=slice(nt + nv, None), face_area=areas,
            n_azimuths=cfg.n_azimuths, elevations=cfg.elevations, refine_views=cfg.refine_views)
        multiview_plan = plan.to_dict()
        t = time.perf_counter()
    else:
        vs = cfg.view_size
        comp = (_composite.make_composite(mesh, size=(vs, 2 * vs)) if method == "composite"
                else _composite.make_composite4(mesh, size=(2 * vs, 2 * vs)))
        t = tick("render", t)
        res = gen.generate(comp.depth, comp.mask, prompt, seed, surface=comp.positions,
                           normals=comp.camera_normals())
        image = np.asarray(res.image)
        if image.shape != comp.depth.shape + (3,) or image.dtype != np.uint8:
            raise ValueError(f"generator {getattr(gen, 'name', gen)!r} returned an image of shape {image.shape} "
                             f"and dtype {image.dtype}; expected {comp.depth.shape + (3,)} uint8")
        t = tick("generate", t)
        all_c, all_w = project(comp, image, points, normals)
        col, seen, label = blend(all_c, all_w)
        views = [(comp, res)]
        t = tick("project", t)

    r = cfg.resolution
    tex = np.full((r * r, 3), np.nan, np.float32)   # NaN = no colour yet: a hole
    seen_tex = np.zeros(r * r, bool)
    label_tex = np.full(r * r, -1, np.int8)
    tex[texels.index[seen[:nt]]] = col[:nt][seen[:nt]]
    seen_tex[texels.index] = seen[:nt]
    label_tex[texels.index] = label[:nt]
    seen_tex = seen_tex.reshape(r, r)
    cov = coverage(seen_tex, texels.inside)
    well = np.zeros(r * r, bool)
    well[texels.index] = all_w[:nt].max(axis=1) >= MIN_COS**2
    cov_well = coverage(well.reshape(r, r), texels.inside)
    filled = inpaint_texture(tex.reshape(r, r, 3), seen_tex, texels, atlas, col[nt:nt + nv], seen[nt:nt + nv],
                             seed=seed)
    holes = ~np.isfinite(filled).all(axis=2)
    cov_after = coverage(~holes, texels.inside)
    texture = np.clip(np.rint(np.nan_to_num(filled, nan=0.0)), 0, 255).astype(np.uint8)
    t = tick("inpaint", t)

    seam = seam_discontinuity(atlas, texture, label[nt + nv:], seed=seed)
    consistency = cross_view_consistency(all_c[:nt], all_w[:nt])
    uv_distortion = distortion(atlas.vertices, atlas.faces, atlas.uv, atlas.chart)
    t = tick("metrics", t)
    out_mesh = textured_trimesh(atlas, texture)
    timings["assemble"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t_start
    bar.close()
    first = views[0][1]
    return TextureResult(
        mesh=out_mesh, texture=texture, atlas=atlas, views=views, coverage=cov, coverage_after=cov_after,
        coverage_well_seen=cov_well,
        seen=seen_tex,
        label=label_tex.reshape(r, r), seam=seam, consistency=consistency, timings=timings, prompt=prompt,
        method=method, backend=str(getattr(first, "backend", "") or getattr(gen, "name", "custom")),
        seed=int(seed), understood=dict(getattr(first, "understood", {}) or {}),
        ignored=list(getattr(first, "ignored", []) or []), multiview=multiview_plan, uv_distortion=uv_distortion)
