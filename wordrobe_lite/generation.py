"""The product path: a prompt -> a textured garment, in one call (``wordrobe generate``).

    >>> from wordrobe_lite import generate          # = wordrobe_lite.generation.generate
    >>> res = generate("a red and white striped long-sleeve t-shirt", seed=0)
    >>> res.write("out/tee")      # garment.obj/.mtl + texture.png, garment.glb, preview.png, latent.npz, report.json

WordRobe (Srivastava et al., ECCV 2024) end to end on a CPU: the prompt's text embedding (or a sketch's image
embedding) -> ``MLP_map`` -> a garment latent (§3.2) -> the decoded UDF -> an open mesh (MeshUDF) -> a UV atlas ->
the view-composited texture (§3.3: front | mirrored back depth in one generator call, projected into the atlas,
the few unseen texels inpainted over the surface).  Steps:

1. **embed**: the geometry prompt's text embedding, or the sketch's image embedding (``sketch=``);
2. **map**: ``MLP_map`` -> latent ``z``;
3. **decode**: MeshUDF extraction of the decoded UDF at ``resolution`` cells (`Text2Garment.decode`);
   **check**: the mesh measured against the sleeves, hood and hem the prompt's words ask for, and a miss mended
   with the edit directions (`wordrobe_lite.text.repair`; one more decode when it is; ``check=False`` skips it);
4. **simplify**: MeshUDF meshes are over-tessellated (one vertex per crossed grid edge, about 1.5 cm apart at
   128 cells, on smooth cloth), so the mesh is finished (`meshing.cleanup.finish_garment`: components under
   `MIN_COMPONENT_SHARE` of the area, the small floating sheets MeshUDF leaves, are dropped, pinholes under
   `HOLE_MAX_M` closed), quadric-decimated (Garland & Heckbert 1997, through
   ``fast_simplification``) towards `SIMPLIFY_FACES` faces with its open boundaries (neck, sleeves, hem)
   kept vertex for vertex (so a dense boundary may stop it short of the target); on five garments of the shipped
   model (8-16k faces at 128 cells, to 6000) the surface moved by 0.03-0.12 mm on average, 0.2-1.0 mm at the
   99th percentile (the grid's voxel is about 15 mm); the decimated surface is then faired
   (`meshing.cleanup.fair_surface`), which removes the network's centimetre-scale bumps;
5. **texture**: `wordrobe_lite.texture.pipeline.texture_mesh` (composite method) of the texture prompt at
   `TEXTURE_RESOLUTION` texels (a generated garment at 128 cells has no detail finer than a 512^2 atlas holds:
   about 3 mm per texel); its stages are timed as atlas, texels, render, generate, project, inpaint, metrics;
6. **export** (`Result.write`): the files below, written into a temporary folder beside ``out`` and renamed into
   place at the end (nothing half-written; an existing non-empty ``out`` is replaced only with ``overwrite``).

Files: ``garment.obj`` + ``garment.mtl`` + ``texture.png`` (canonical metres; welded: one ``v`` per surface point
and ``f v/vt``, so it loads as one piece, ready for a cloth simulator), ``garment.glb`` (binary glTF, texture
embedded, split at the UV seams as glTF needs, with each vertex's garment.obj index in ``_WELD_INDEX``), ``preview.png`` (front, back and a 3/4 view, lit and textured, rendered by the
numpy rasteriser of the texturing code: no GL needed), ``latent.npz`` (``latent`` and the embedding ``psi`` it was
mapped from: what ``wordrobe edit`` continues from) and ``report.json`` (prompts, seed, resolutions, identities of
the embedder, mapping, latent model and texture generator, timings per step in seconds, mesh statistics).  The
same inputs give byte-identical files, except the wall-clock ``timings`` inside report.json.

`load_models` opens the models once (`Models`); pass them as ``models=`` to generate many garments.

On a CPU shared with other jobs, set ``OMP_WAIT_POLICY=PASSIVE`` before torch is imported (``wordrobe generate``
does): spinning OpenMP threads made the decode step 7x slower there (`wordrobe_lite.commands.generate.passive_openmp`).
"""
from __future__ import annotations

import os
import re
import shutil
import tempfile
import time
import unicodedata
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import fast_simplification
import numpy as np
import trimesh
from PIL import Image, ImageDraw
from tqdm.auto import tqdm

from . import __version__, fileio
from .config import TextureConfig
from .fileio import json_bytes, npz_bytes, png_bytes
from .geometry.mesh import clean, compact
from .geometry.topology import boundary_loops, n_components
from .meshing.cleanup import DECIMATED_FAIR_ITERATIONS, HOLE_MAX_M, MIN_COMPONENT_SHARE, fair_surface, finish_garment
from .prompts import check_prompt
from .text.garment import Text2Garment, check_out as _check
from .text.embedders.images import load_image, square_resize, to_rgb
from .text.reading import texture_warnings
from .text.repair import check_and_repair
from .texture.export import export_summary, glb_bytes, mtl_text, obj_text
from .texture.pipeline import resolve_generator, texture_mesh
from .texture.preview import render_textured

#: Texture size (texels) of generated garments; `wordrobe texture` keeps its 1024 default.
TEXTURE_RESOLUTION = 512
#: Generated meshes are decimated towards this many faces before UV unwrapping (module docstring, step 4).
SIMPLIFY_FACES = 6000
#: How the projection charts of generated garments are packed (`texture.uv.projection_atlas`): xatlas' packer
#: fills 0.43-0.59 of a 512^2 square on the shipped model's garments, the shelves 0.30-0.51.
PACK = "xatlas"
#: Meshing resolutions accepted (cells along the cube side); above 512 a decode takes many minutes on a CPU.
RESOLUTION_RANGE = (8, 512)
#: Preview views: (label, azimuth degrees, elevation degrees); azimuth 0 is the front, 90 the garment's left.
PREVIEW_VIEWS = (("front", 0.0, 0.0), ("back", 180.0, 0.0), ("3/4", 35.0, 12.0))
BACKENDS = ("procedural", "controlnet")
#: The order of the steps in report.json's timings (and in bench/generate.py).
STEPS = ("embed", "map", "decode", "check", "simplify", "atlas", "texels", "render", "generate", "project",
         "inpaint", "metrics", "assemble", "export")
FILES = ("garment.obj", "garment.mtl", "texture.png", "garment.glb", "preview.png", "latent.npz", "report.json")


# ------------------------------------------------------------------------------------------------------- models
@dataclass
class Models:
    """Everything `generate` needs, loaded once: the checked mapping + embedder + latent model
    (`wordrobe_lite.text.garment.Text2Garment`) and the texture generator."""

    garment: object               # Text2Garment
    generator: object             # texture generator (``generate(depth, mask, prompt, seed, surface, normals)``)
    backend: str                  # "procedural", "controlnet" or the custom generator's name

    def identities(self) -> dict:
        """JSON-able identities of every model used (report.json's ``models``)."""
        t2g = self.garment
        return {"embedder": t2g.embedder.identity(), "mapping": t2g.mapping.identity(),
                "latent_model": dict(t2g.latent_id), "texture_generator": generator_identity(self.generator),
                "package_version": __version__}


def generator_identity(gen) -> dict:
    """Name and settings of a texture generator (ControlNet: its weight folders and sampler settings)."""
    name = str(getattr(gen, "name", type(gen).__name__))
    out = {"name": name}
    if name == "procedural":
        out.update(version=__version__, shaded=bool(getattr(gen, "shaded", False)))
    for key in ("model_dir", "controlnet_dir", "steps", "guidance_scale", "resolution", "controlnet_scale",
                "scheduler", "prompt_suffix", "negative_prompt"):
        if name != "procedural" and hasattr(gen, key):
            val = getattr(gen, key)
            out[key] = val if isinstance(val, (int, float, bool, type(None))) else str(val)
    return out


def check_backend(backend) -> None:
    """ValueError unless ``backend`` is a known name or an object with ``generate``."""
    if hasattr(backend, "generate"):
        return
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"unknown texture backend {backend!r}; choose one of {', '.join(BACKENDS)}")


def load_models(backend="procedural", embedder: str | None = None, mapping=None, embedder_weights=None,
                latent=None) -> Models:
    """Open the shipped (or given) mapping, embedder and latent model, and the texture generator.

    The generator comes first: ControlNet without local weights fails in a moment (FileNotFoundError naming where
    it looked), before the text tower loads.  Nothing is downloaded."""
    check_backend(backend)
    try:
        gen = resolve_generator(backend)
    except FileNotFoundError as exc:    # ControlNet weights: the first line of its how-to, which is long
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FileNotFoundError(f"{first} See wordrobe_lite/texture/generators/controlnet.py for how to get them, "
                                "or use the embedded backend (--backend procedural)") from exc
    t2g = Text2Garment.load(mapping, embedder, embedder_weights, latent)
    return Models(t2g, gen, str(getattr(gen, "name", backend)))


def _models_for(models, backend, embedder) -> Models:
    """``models`` as `Models`, checked against the requested backend and embedder; None loads them.  A bare
    Text2Garment gets the ``backend`` generator; a generator object as ``backend`` replaces the models' one."""
    if models is None:
        return load_models(backend, embedder)
    if not isinstance(models, Models):
        if not hasattr(models, "embed_prompt"):
            raise ValueError(f"models must be wordrobe_lite.generation.Models or a Text2Garment, got "
                             f"{type(models).__name__}")
        gen = resolve_generator(backend)
        models = Models(models, gen, str(getattr(gen, "name", "custom")))
    elif hasattr(backend, "generate"):
        models = Models(models.garment, backend, str(getattr(backend, "name", "custom")))
    if isinstance(backend, str) and backend != models.backend:
        raise ValueError(f"backend={backend!r} but the preloaded models use the {models.backend!r} texture "
                         "generator; load_models(backend=...) for the one you want")
    have = models.garment.embedder.identity().get("name")
    if embedder is not None and embedder != have:
        raise ValueError(f"embedder={embedder!r} but the preloaded models use {have!r}")
    return models


# ------------------------------------------------------------------------------------------------------ request
@dataclass(frozen=True)
class Request:
    """What to make, checked (`check_request`): the prompts, the sketch, seed and resolutions."""

    title: str
    prompt: str | None             # PROMPT, checked (None when both the geometry and the texture have their own)
    geometry_prompt: str | None    # None when the geometry comes from the sketch
    texture_prompt: str
    sketch: str | None             # resolved path of the sketch image
    seed: int
    resolution: int
    texture_resolution: int


def check_request(prompt=None, geometry_prompt=None, texture_prompt=None, sketch=None, seed=0, resolution=128,
                  texture_resolution=TEXTURE_RESOLUTION):
    """`Request` and the sketch picture (or None), or a ValueError / FileNotFoundError saying what is wrong.

    Cheap: nothing is loaded except the sketch image, so the CLI checks every input before the models."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise ValueError(f"the seed must be a non-negative integer, got {seed!r}")
    for name, val, (lo, hi) in (("resolution", resolution, RESOLUTION_RANGE),
                                ("texture resolution", texture_resolution, (16, 4096))):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or not lo <= int(val) <= hi:
            raise ValueError(f"the {name} must be an integer from {lo} to {hi}, got {val!r}")
    base = None if prompt is None else check_prompt(prompt)
    geo = None if geometry_prompt is None else check_prompt(geometry_prompt)
    tex = None if texture_prompt is None else check_prompt(texture_prompt)
    if sketch is not None and geo is not None:
        raise ValueError("give either a sketch or a geometry prompt for the shape, not both")
    if base is None and (tex is None or (geo is None and sketch is None)):
        raise ValueError("no prompt: give PROMPT, or both a texture prompt and a geometry prompt (or a sketch)")
    picture, sketch_path, sketch_name = None, None, None
    if sketch is not None:
        if isinstance(sketch, (str, os.PathLike)):
            picture, sketch_path, sketch_name = load_image(sketch), str(Path(sketch).resolve()), Path(sketch).name
        else:   # an (H, W, 3) array or a PIL image
            picture, sketch_path, sketch_name = to_rgb(sketch), "<image>", "a sketch"
    geo = None if sketch is not None else (geo or base)
    tex = tex or base
    if base is not None and geo in (None, base) and tex == base:
        title = base if sketch is None else f"{base} (shape from {sketch_name})"
    else:
        title = f"shape: {geo if geo is not None else sketch_name} | texture: {tex}"
    return Request(title, base, geo, tex, sketch_path, int(seed), int(resolution), int(texture_resolution)), picture


# ------------------------------------------------------------------------------------------------------ geometry
def prepare_geometry(mesh, max_faces: int | None = SIMPLIFY_FACES, min_share: float = MIN_COMPONENT_SHARE):
    """The decoded mesh cleaned for texturing (`meshing.cleanup.finish_garment`: vertices merged, degenerate faces
    and components under ``min_share`` of the area dropped, pinholes under `HOLE_MAX_M` closed), quadric-decimated
    towards ``max_faces`` faces (None: not decimated) with every boundary vertex kept (module docstring, step 4),
    then faired (`meshing.cleanup.fair_surface`; after the decimation, which leaves slivers and tiny holes in a
    faired mesh).  Returns ``(mesh, info)``."""
    m, info = finish_garment(mesh, HOLE_MAX_M, min_share, fair_iterations=0)
    v, f = np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)
    if max_faces is not None and len(f) > int(max_faces):
        # Garland-Heckbert quadric collapses; preserve_border keeps the open garment boundaries untouched
        v, f = fast_simplification.simplify(v, f.astype(np.int32), target_count=int(max_faces),
                                            preserve_border=True)
        v, f = compact(np.asarray(v, np.float64), np.asarray(f, np.int64))
    out = fair_surface(clean(trimesh.Trimesh(v, f, process=False), height=1e-10), DECIMATED_FAIR_ITERATIONS)
    info["faces"] = int(len(out.faces))
    return out, info


def mesh_statistics(mesh) -> dict:
    """Faces, vertices, boundary loops (count and lengths, metres), area (m^2), components, watertight."""
    v = np.asarray(mesh.vertices, np.float64)
    loops = boundary_loops(mesh)
    lengths = [float(np.linalg.norm(v[lp] - v[np.roll(lp, -1)], axis=1).sum()) for lp in loops]
    return {"faces": int(len(mesh.faces)), "vertices": int(len(mesh.vertices)), "boundary_loops": len(loops),
            "boundary_loop_lengths_m": [round(x, 4) for x in lengths], "area_m2": round(float(mesh.area), 6),
            "components": n_components(mesh), "watertight": bool(mesh.is_watertight),
            "bounds_m": [[round(float(x), 4) for x in row] for row in mesh.bounds]}


# ------------------------------------------------------------------------------------------------------ preview
def _label(canvas, xy, text, fill=(0, 0, 0)):
    ImageDraw.Draw(canvas).text(xy, str(text).encode("ascii", "replace").decode(), fill=fill)


# ------------------------------------------------------------------------------------------------------- result
@dataclass
class Result:
    """A generated garment: ``mesh`` (trimesh with the texture, canonical metres, split along UV seams),
    ``texture`` (R, R, 3) uint8, ``latent`` (L,), ``report`` (what report.json holds), ``psi`` the embedding the
    latent was mapped from, ``geometry`` the untextured mesh (one vertex per position), ``decoded`` the MeshUDF
    output before `prepare_geometry`, ``picture`` the sketch."""

    mesh: object
    texture: np.ndarray
    latent: np.ndarray
    report: dict
    psi: np.ndarray | None = None
    geometry: object = None
    decoded: object = None
    picture: np.ndarray | None = None
    _views: dict = field(default_factory=dict, repr=False)

    @property
    def title(self) -> str:
        return str(self.report.get("title", ""))

    def views(self, size: int = 256) -> list[np.ndarray]:
        """The front, back and 3/4 views (`render_textured`), cached per size."""
        if size not in self._views:
            m = self.mesh
            self._views[size] = render_textured(m.vertices, m.faces, m.visual.uv, self.texture, views=PREVIEW_VIEWS,
                                                 size=size)
        return self._views[size]

    def preview(self, size: int = 256) -> np.ndarray:
        """preview.png: [sketch |] front | back | 3/4 under a one-line title."""
        panels = list(self.views(size))
        names = [n for n, _, _ in PREVIEW_VIEWS]
        if self.picture is not None:
            panels.insert(0, square_resize(self.picture, size))
            names.insert(0, "sketch")
        strip = Image.fromarray(np.concatenate(panels, axis=1))
        canvas = Image.new("RGB", (strip.width, strip.height + 20), (255, 255, 255))
        canvas.paste(strip, (0, 20))
        title = self.title if len(self.title) <= 110 else self.title[:107] + "..."
        _label(canvas, (4, 4), title)
        for k, name in enumerate(names):
            _label(canvas, (k * size + 4, 24), name, (90, 90, 90))
        return np.asarray(canvas)

    def files(self) -> dict:
        """{name: bytes} of every file except report.json, and the seconds it took (the "export" step)."""
        t = time.perf_counter()
        m = self.mesh
        files = {"garment.obj": obj_text(m.vertices, m.faces, m.visual.uv).encode(),
                 "garment.mtl": mtl_text().encode(), "texture.png": png_bytes(self.texture),
                 "garment.glb": glb_bytes(m), "preview.png": png_bytes(self.preview())}
        arrays = {"latent": np.asarray(self.latent, np.float64)}
        if self.psi is not None:
            arrays["psi"] = np.asarray(self.psi, np.float64)
        files["latent.npz"] = npz_bytes(arrays)
        return files, time.perf_counter() - t

    def _finish_report(self, export_s: float) -> dict:
        timings = dict(self.report["timings"])
        timings["export"] = round(export_s, 4)
        timings["total"] = round(sum(v for k, v in timings.items() if k != "total"), 4)
        self.report["timings"] = timings
        return {**self.report, "export": export_summary(self.mesh.vertices, self.mesh.faces), "files": list(FILES)}

    def write(self, out, overwrite: bool = False) -> Path:
        """Write the garment's files (module docstring) into ``out`` all at once; returns ``out``."""
        files, export_s = self.files()
        files["report.json"] = json_bytes(self._finish_report(export_s))
        with Commit(out, overwrite) as tmp:
            for name, data in files.items():
                (tmp / name).write_bytes(data)
        return Path(out)


# ------------------------------------------------------------------------------------------------------- output
def check_out(out, overwrite: bool = False) -> Path:
    """``out`` as a Path, or an error naming why it cannot be written: a non-empty folder without
    ``overwrite`` (FileExistsError), a file in the way, or a parent that is not a writable folder (OSError)."""
    out = _check(out, overwrite)
    probe = out.parent if str(out.parent) else Path(".")
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise NotADirectoryError(f"cannot write --out {out}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write --out {out}: the folder {probe} is not writable; choose another --out")
    return out


class Commit:
    """``with Commit(out, overwrite) as tmp:`` write into ``tmp`` (a fresh folder beside ``out``); on success it
    is renamed to ``out`` (an existing folder is replaced only with ``overwrite``), on any error it is removed,
    together with parent folders created for it."""

    def __init__(self, out, overwrite: bool = False):
        self.out = check_out(out, overwrite)
        self.overwrite = overwrite

    def __enter__(self) -> Path:
        parent = self.out.parent
        self.made = []
        p = parent
        while not p.exists():
            self.made.append(p)
            p = p.parent
        parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{self.out.name}-", dir=parent))
        return self.tmp

    def __exit__(self, kind, exc, tb):
        if kind is None:
            try:
                self._replace()
                return False
            except BaseException:
                self._cleanup()
                raise
        self._cleanup()
        return False

    def _replace(self):
        out = self.out
        check_out(out, self.overwrite)      # something may have appeared there meanwhile
        os.chmod(self.tmp, 0o755)
        fileio.replace_dir(self.tmp, out)

    def _cleanup(self):
        shutil.rmtree(self.tmp, ignore_errors=True)
        for p in self.made:              # innermost first
            try:
                p.rmdir()
            except OSError:
                break


# ----------------------------------------------------------------------------------------------------- generate
#: What report.json's ``texture`` keeps of the texturing report.
TEXTURE_REPORT_KEYS = ("method", "backend", "understood", "ignored", "n_charts", "uv_reason", "uv_distortion",
                       "coverage_before_inpainting", "coverage_after_inpainting", "coverage_well_seen", "seam",
                       "cross_view_consistency")


def texture_geometry(geometry, prompt: str, generator, resolution: int, seed: int = 0):
    """``(TextureResult, TextureConfig)``: the composite texture of a generated (decoded, cleaned) mesh, with the
    settings of `generate` (`build_result` textures every garment with it)."""
    # the composite needs no more pixels per view than the texture has texels (512: the generator's own size)
    cfg = replace(TextureConfig.default(), view_size=min(TextureConfig.default().view_size, resolution))
    tex = texture_mesh(geometry, prompt, backend=generator, method="composite", resolution=resolution, seed=seed,
                       config=cfg, progress=False, unwrap="auto", pack=PACK)
    return tex, cfg


def generate(prompt=None, seed: int = 0, resolution: int = 128, backend="procedural", embedder: str | None = None,
             geometry_prompt: str | None = None, texture_prompt: str | None = None, sketch=None, models=None,
             progress: bool = False, texture_resolution: int = TEXTURE_RESOLUTION,
             simplify_faces: int | None = SIMPLIFY_FACES, prior: str | None = None, check: bool = True) -> Result:
    """A textured garment from a prompt (module docstring).

    ``geometry_prompt`` / ``texture_prompt``: the shape from one, the texture from the other (default: both are
    ``prompt``); ``sketch`` (an image path or array): the shape from the sketch's image embedding, the texture
    from the prompt.  ``seed`` seeds the texture (the shape is a function of the prompt).  ``backend``:
    "procedural" (embedded), "controlnet" (local Stable Diffusion + depth ControlNet weights) or a generator
    object.  ``prior``: how the embedding becomes a code ("retrieval", "nearest" or "none" = the paper's MLP_map
    alone; default: the mapping's own, `wordrobe_lite.text.prior`).  ``models``: `load_models` output (or a
    Text2Garment), loaded once for many garments (``backend`` and
    ``embedder`` must then agree with them); None loads the shipped ones.  ``simplify_faces`` None keeps the
    decoded mesh as it is.  ``check``: measure the decoded garment against the attributes the prompt's words
    ask for and mend what an edit direction can give (`wordrobe_lite.text.repair`; report.json's ``check``, and a
    warning for what is still missed).  Same inputs give the same result.
    """
    req, picture = check_request(prompt, geometry_prompt, texture_prompt, sketch, seed, resolution,
                                 texture_resolution)
    check_backend(backend)
    if simplify_faces is not None and int(simplify_faces) < 100:
        raise ValueError(f"simplify_faces must be at least 100 (or None), got {simplify_faces}")
    t_models = time.perf_counter()
    models = _models_for(models, backend, embedder)
    load_s = time.perf_counter() - t_models
    t2g = models.garment
    timings: dict = {}
    bar = tqdm(total=5, desc="generate", disable=not progress, leave=False)

    def tick(name, t0):
        timings[name] = round(time.perf_counter() - t0, 4)
        bar.update(1)
        return time.perf_counter()

    t = time.perf_counter()
    # `Text2Garment.prompt_code` in its two timed halves: the prompt read and embedded, then mapped
    psi, reading = t2g.read_and_embed(req.geometry_prompt) if picture is None else (t2g.embed_picture(picture), None)
    t = tick("embed", t)
    code = (t2g.mapping.text_code(psi, prior, reading.shape_prompt) if picture is None
            else t2g.mapping.image_code(psi, prior))
    z = np.asarray(code.z, np.float64)
    t = tick("map", t)
    decoded = t2g.decode(z, req.resolution)
    t = tick("decode", t)
    repair = None
    if picture is None and check:
        if code.mode == "none":         # the paper's path stays the paper's: measured, not mended
            repair = check_and_repair(z, reading.shape_prompt, None, None, mesh=decoded)
        else:                           # a garment missing what the words asked is mended (text.repair)
            repair = t2g.checked_decode(z, reading.shape_prompt, req.resolution, mesh=decoded)
            z, decoded = np.asarray(repair.z, np.float64), repair.mesh
    timings["check"] = round(time.perf_counter() - t, 4)
    t = time.perf_counter()
    geometry, simp = prepare_geometry(decoded, simplify_faces)
    t = tick("simplify", t)
    origin = {"kind": "generate", "title": req.title, "prompt": req.prompt, "geometry_prompt": req.geometry_prompt,
              "sketch": req.sketch, "backend": models.backend, "models": models.identities(),
              "models_load_s": round(load_s, 4), "prior": code.record(t2g.mapping.bank) if t2g.mapping.bank
              is not None else {"mode": "none", "garments": []},
              "shape": reading.record() if reading is not None else None,
              "check": repair.record() if repair is not None else None,
              "warnings": (list(reading.warnings) if reading is not None else [])
              + (list(repair.messages) if repair is not None else [])
              # a texture prompt of its own that the procedural texture cannot read (a prompt without colours is
              # plain grey as documented; one that names no garment says so above)
              + (texture_warnings(req.texture_prompt) if models.backend == "procedural"
                 and req.texture_prompt != req.geometry_prompt else [])}
    with warnings.catch_warnings():  # the texture's fallback is in origin["warnings"], said once, in words
        warnings.filterwarnings("ignore", message=".*using the fallback texture", category=UserWarning)
        res = build_result(geometry, decoded, z, psi, req.texture_prompt, models.generator, origin, seed=req.seed,
                           resolution=req.resolution, texture_resolution=req.texture_resolution, simplify=simp,
                           simplify_faces=simplify_faces, timings=timings, picture=picture)
    bar.update(1)
    bar.close()
    return res


def build_result(geometry, decoded, z, psi, texture_prompt: str, generator, origin: dict, *, seed: int,
                 resolution: int, texture_resolution: int, simplify: dict, simplify_faces: int | None,
                 timings: dict, picture=None) -> Result:
    """The `Result` of a decoded garment: ``geometry`` (cleaned and decimated from ``decoded``) textured with
    ``texture_prompt`` (`texture_geometry`), and its report.  `generate` and the studio both build garments here.

    ``origin``: what made the garment, ``kind``, ``title``, ``prompt``, ``geometry_prompt``, ``sketch``,
    ``backend``, ``models`` and ``models_load_s`` (and ``studio``, the operation that made it, if any);
    ``simplify``: what `prepare_geometry` did; ``timings``: the steps before texturing (the texturing steps and
    the total are added)."""
    tex, cfg = texture_geometry(geometry, texture_prompt, generator, texture_resolution, seed)
    timings = {**timings, **{k: round(v, 4) for k, v in tex.timings.items() if k != "total"}}
    timings["total"] = round(sum(timings.values()), 4)
    tr = tex.report()
    z = np.asarray(z, np.float64)
    report = {
        "kind": origin["kind"], "title": origin["title"], "prompt": origin["prompt"],
        "geometry_prompt": origin["geometry_prompt"], "texture_prompt": texture_prompt, "sketch": origin["sketch"],
        "seed": int(seed), "resolution": int(resolution), "texture_resolution": int(texture_resolution),
        "composite_size": [int(cfg.view_size), 2 * int(cfg.view_size)],
        "backend": origin["backend"], "models": origin["models"],
        "mesh": {**mesh_statistics(geometry), "textured_vertices": int(len(tex.mesh.vertices)),
                 "simplify": {**simplify, "max_faces": None if simplify_faces is None else int(simplify_faces),
                              "min_component_share": MIN_COMPONENT_SHARE}},
        "texture": {k: tr[k] for k in TEXTURE_REPORT_KEYS},
        "latent_stats": {"dim": int(z.size), "norm": round(float(np.linalg.norm(z)), 6)},
        "timings": timings, "models_load_s": origin["models_load_s"],
    }
    for key in ("studio", "prior", "shape", "check", "warnings"):
        if key in origin:
            report[key] = origin[key]
    return Result(tex.mesh, tex.texture, z, report, psi=None if psi is None else np.asarray(psi, np.float64),
                  geometry=geometry, decoded=decoded, picture=picture)


# ------------------------------------------------------------------------------------------------------- batch
def contact_sheet(results, size: int = 160, ncols: int | None = None, labels=None) -> np.ndarray:
    """A grid of front | 3/4 views, one cell per result, labelled with its number and title."""
    results = list(results)
    if not results:
        raise ValueError("a contact sheet needs at least one garment")
    ncols = int(ncols or min(4, len(results)))
    nrows = (len(results) + ncols - 1) // ncols
    cell_w, cell_h = 2 * size, size + 30
    canvas = Image.new("RGB", (ncols * cell_w, nrows * cell_h), (255, 255, 255))
    for k, res in enumerate(results):
        r, c = divmod(k, ncols)
        views = res.views(size) if hasattr(res, "views") else res
        canvas.paste(Image.fromarray(np.concatenate([views[0], views[2]], axis=1)), (c * cell_w, r * cell_h + 30))
        text = labels[k] if labels is not None else res.title
        text = text if len(text) <= 2 * size // 6 - 4 else text[: 2 * size // 6 - 7] + "..."
        _label(canvas, (c * cell_w + 4, r * cell_h + 4), f"{k + 1}. {text}")
    return np.asarray(canvas)


def read_prompts(path) -> list[str]:
    """The prompts of a text file, one per line (blank lines and lines starting with # are skipped), each
    checked; ValueError naming the line of a bad one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"--prompts {path} does not exist")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise ValueError(f"--prompts {path} is not UTF-8 text ({exc})") from exc
    prompts = []
    for no, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            prompts.append(check_prompt(line))
        except ValueError as exc:
            raise ValueError(f"{path}, line {no}: {exc}") from exc
    if not prompts:
        raise ValueError(f"--prompts {path} holds no prompt (one garment description per line)")
    return prompts


def slug(text: str, n: int = 40) -> str:
    """A file-name-safe short form of a prompt: lower-case ASCII letters and digits joined by '-'."""
    t = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode().lower()
    t = re.sub(r"[^a-z0-9]+", "-", t).strip("-")
    return t[:n].rstrip("-") or "garment"
