"""The instructor's studio: one screen of widgets around the product path (notebook 06_studio).

    >>> from wordrobe_lite.studio import Studio, build_app
    >>> studio = Studio()                       # the shipped models, loaded once per process (`cached_models`)
    >>> studio.generate("a red silk sleeveless knee-length dress")
    >>> build_app(studio)                       # in a notebook: the app; ``voila notebooks/06_studio.ipynb`` serves it

Every control of the app calls one method of `Studio`; the methods hold all the logic and are tested without a
browser (tests/test_studio.py); `build_app` only lays widgets out and wires them (tests/test_studio_browser.py drives
it in headless Chromium).  A method never raises on bad input: it returns False and leaves the reason in
`Studio.message` (the app shows it), the garment on screen unchanged.

Two garments are kept: the **base** (the last Generate, or whatever `Studio.keep` promoted) and the **current** one
(on screen).  Every shape control starts from the base, so a slider moved back to 0 gives the base again:

* `Studio.generate`: `wordrobe_lite.generation.generate` (prompt -> ψ -> ``MLP_map`` -> z -> MeshUDF -> texture);
* `Studio.edit`: an edit with words.  A phrase that names one of the eight attribute edits ("longer", "shorter",
  "looser", "tighter", "add sleeves", "remove the sleeves", "add a hood", "remove the hood" and their wordings,
  `wordrobe_lite.latent.directions.parse_edit`) steps along that attribute's direction in the latent space,
  ``amount`` times the fitted step (`Studio.direction_edit_latent`), as ``wordrobe edit`` does; an edit that does
  not apply to the garment (a hood on trousers) is refused with the reason.  Any other feature prompt uses
  WordRobe's CLIP arithmetic (§3.4, `wordrobe_lite.text.edit.edit_latent`, `Studio.edit_latent`): only the ``k``
  latent dimensions that the feature prompt moves most change, scaled by ``amount``.  The report's ``studio``
  block records the ``method`` ("directions" or "clip");
* `Studio.interpolate`: the straight line from the base's latent to a second prompt's (`latent.edit.interpolate`);
* `Studio.move_along`: steps along the top principal directions of the latent space, in standard deviations
  (`principal_directions`: the latent model keeps the mean and covariance of its training garments' codes,
  ``LatentSpace.latent_mean`` / ``latent_cov``; PCA of those codes is the eigen-decomposition of that covariance,
  so no code has to be re-encoded);
* `Studio.retexture`: a new texture prompt on the current geometry, which is not decoded again
  (`wordrobe_lite.texture.pipeline.texture_mesh`, as `generate` calls it);
* `Studio.drape`: the current garment draped on the body proxy by the cloth simulator (`wordrobe_lite.sim.drape`,
  Newton's VBD solver, the optional ``[sim]`` extra; `DRAPE_PRESET` settings): the same vertices, faces, UVs and
  texture at their settled positions, with the drape's p99 penetration and stretch, settling and wall time in the
  message and the report.  Without the extra it says what to install; ``newton`` and ``warp`` are imported on the
  first drape only.  The drape is a view of the current garment: the shape controls start from the latent again;
* `Studio.glb_bytes`: the binary glTF of the current garment (what `Result.write` puts in ``garment.glb``).

A new latent is decoded, cleaned and decimated (`generation.prepare_geometry`) and textured exactly as `generate`
does, at the studio's modest `Studio.resolution` (96 cells, 48 in fast mode; `generate` defaults to 128), and kept
in a small cache, so that going back to a slider position costs nothing.  The 3D view is k3d (the UV texture on the
GPU) with plotly's Mesh3d (the texture sampled at the vertices) as the fallback when k3d is not installed; both
render in headless Chromium through SwiftShader WebGL.
"""
from __future__ import annotations

import base64
import html
import importlib.util
import time
from collections import OrderedDict
from dataclasses import replace
from functools import lru_cache

import numpy as np
import trimesh

from .config import fast_mode
from .fileio import png_bytes
from .generation import build_result, generate, load_models, prepare_geometry, slug
from .latent.directions import load_directions, parse_edit
from .latent.edit import covariance_eigen, interpolate
from .prompts import check_prompt
from .sim.drape import INSTALL_HINT, PRESETS, DrapeConfig, DrapeError, draped_mesh, import_newton
from .sim.drape import drape as drape_garment
from .text.edit import check_settings, edit_latent
from .texture.export import glb_bytes as export_glb
from .texture.project import sample_bilinear

#: Meshing resolution of the studio (cells along the cube side): about 2 cm voxels, a few seconds per decode.
RESOLUTION = 96
#: The same in fast mode (``WORDROBE_FAST=1``: CI and the browser test).
FAST_RESOLUTION = 48
#: Texture size (texels); fast mode uses half.
TEXTURE_RESOLUTION = 256
#: Faces the decoded mesh is decimated towards: plenty for a 500-pixel view, light to send to the browser.
SIMPLIFY_FACES = 4000
#: Principal directions offered as sliders.
N_DIRECTIONS = 4
#: Realised garments kept (`Studio` cache), so that moving a slider back is instant.
CACHE_SIZE = 12
#: Height of the 3D view (pixels); the app fits a 1280 x 900 window.
HEIGHT = 420
#: The 3D viewers, in order of preference.
VIEWERS = ("k3d", "plotly")
#: Errors that are the user's input (a prompt, a slider value) rather than a bug: shown as a message.
USER_ERRORS = (ValueError, FileNotFoundError)
#: How `Studio.edit` edits: "auto" (directions when the phrase is a direction edit, else CLIP), or one of the two.
EDIT_METHODS = ("auto", "directions", "clip")
#: The edit methods as the report names them.
METHOD_NAMES = {"directions": "latent attribute direction (wordrobe_lite.latent.directions)",
                "clip": "CLIP arithmetic (WordRobe §3.4)"}
#: `wordrobe_lite.sim.drape.DrapeConfig` preset of the Drape button: "tiny" (a tenth of a second of cloth, a few
#: seconds once the kernels are compiled) suits a live demo; "default" lets the garment settle (about 2 s of cloth).
DRAPE_PRESET = "tiny"
#: The packages of the ``[sim]`` extra (pyproject.toml), for the install hint outside a checkout.
SIM_PACKAGES = "newton==1.9.0 warp-lang==1.20.1"


@lru_cache(maxsize=2)
def cached_models(backend: str = "procedural"):
    """`wordrobe_lite.generation.load_models` once per process and backend (loading takes 10-20 s)."""
    return load_models(backend)


def principal_directions(space, n: int = N_DIRECTIONS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The top ``n`` principal directions of the training garments' latent codes: ``(directions (n, L) unit
    rows, sigma (n,) standard deviation of the codes along each, share (n,) of the total variance)``.

    PCA of the codes is the eigen-decomposition of their covariance, which the latent model keeps
    (``space.latent_cov``).  Each direction's sign is fixed so that its largest entry is positive (eigenvectors
    have no sign of their own), so the same model always gives the same sliders."""
    cov = np.asarray(space.latent_cov, np.float64)
    if cov.ndim != 2 or cov.shape[0] != cov.shape[1]:
        raise ValueError(f"the latent model's covariance must be square, got shape {cov.shape}")
    n = int(n)
    if not 1 <= n <= cov.shape[0]:
        raise ValueError(f"n must be in 1..{cov.shape[0]} (the latent size), got {n}")
    w, v = covariance_eigen(cov)
    order = np.argsort(-w, kind="stable")[:n]
    w, dirs = np.clip(w[order], 0.0, None), v[:, order].T.copy()
    dirs *= np.sign(dirs[np.arange(n), np.argmax(np.abs(dirs), axis=1)])[:, None]
    total = float(np.clip(np.linalg.eigvalsh(cov), 0.0, None).sum())
    return dirs, np.sqrt(w), (w / total if total > 0 else np.zeros(n))


def report_text(report: dict) -> str:
    """The report box: prompts, what was done, timings per step and mesh statistics of a `Result.report`."""
    rows = [("prompt", report.get("prompt") or report.get("geometry_prompt")),
            ("texture", report.get("texture_prompt"))]
    op = report.get("studio")
    if op:
        rows.append(("operation", op.get("description", op.get("operation"))))
        if op.get("method"):
            rows.append(("edit with", METHOD_NAMES.get(op["method"], op["method"])))
        if op.get("drape"):
            rows.append(("drape", drape_summary(op["drape"])))
    rows.append(("settings", f"seed {report.get('seed')}, meshing {report.get('resolution')} cells, texture "
                             f"{report.get('texture_resolution')} px, {report.get('backend')} generator"))
    t = report.get("timings", {})
    rows.append(("timings", ", ".join(f"{k} {v:.2f}" for k, v in t.items() if k != "total")
                 + f"; total {t.get('total', 0.0):.2f} s"))
    m = report.get("mesh", {})
    if m:
        rows.append(("mesh", f"{m.get('faces')} faces, {m.get('vertices')} vertices ({m.get('textured_vertices')} "
                             f"with UV seams split), area {m.get('area_m2', 0):.3f} m^2, {m.get('components')} "
                             "component(s)"))
        loops = m.get("boundary_loop_lengths_m", [])
        rows.append(("openings", f"{m.get('boundary_loops')} boundary loops ("
                                 + ", ".join(f"{x:.2f}" for x in loops) + " m)"))
    tex = report.get("texture", {})
    if tex:
        cov = tex.get("coverage_before_inpainting")
        und = tex.get("understood") or {}
        words = [f"pattern {und['pattern']}"] if und.get("pattern") else []
        words += [f"colours {', '.join(c.get('name', '?') for c in und['colours'])}"] if und.get("colours") else []
        words += [f"material {und['material']}"] if und.get("material") else []
        rows.append(("UV texture", f"{tex.get('n_charts')} charts, "
                                   + (f"{cov:.0%} of the texels seen by a view" if cov is not None else "")
                                   + (f"; read {'; '.join(words)}" if words else "")))
    lat = report.get("latent_stats", {})
    if lat:
        rows.append(("latent", f"{lat.get('dim')} numbers, norm {lat.get('norm', 0):.3f}"))
    return "\n".join(f"{k:<10} {v}" for k, v in rows)


def drape_summary(d: dict) -> str:
    """One line of a drape's numbers (`Studio.drape`'s record): p99 penetration and stretch, settling, wall time."""
    settled = d.get("settled_at_s")
    return (f"p99 penetration {1000 * d['p99_depth_m']:.1f} mm, p99 stretch {100 * d['p99_stretch']:.1f} %, "
            + (f"settled at {settled:.2f} s" if settled is not None else "not settled")
            + f" ({d['frames']} frames = {d['simulated_s']:.2f} s of cloth, {d['preset']} preset), wall "
            f"{d['wall_s']:.1f} s ({d['compile_s']:.1f} s compiling), {d['particles']} particles")


def glb_link_html(data: bytes, filename: str = "garment.glb") -> str:
    """An HTML link that downloads ``data`` as ``filename`` (a data URI: no server route needed)."""
    uri = "data:model/gltf-binary;base64," + base64.b64encode(bytes(data)).decode("ascii")
    name = html.escape(filename, quote=True)
    return (f'<a class="studio-glb" download="{name}" href="{uri}" '
            f'style="font-weight:600">download GLB</a> ({len(data) / 1024:.0f} kB, textured)')


# ------------------------------------------------------------------------------------------------------ studio
def _shape_of(result) -> tuple:
    """``(geometry, decoded, simplify info, decode and simplify timings)`` of a `Result`: what another texture of
    the same latent reuses."""
    t = result.report["timings"]
    return (result.geometry, result.decoded, result.report["mesh"].get("simplify", {}),
            {k: t[k] for k in ("decode", "simplify") if k in t})


def _draped(result) -> bool:
    """Whether ``result`` is a drape (its shape is not its latent's decoding)."""
    return bool((result.report.get("studio") or {}).get("drape"))


def _label(result) -> str:
    """How a garment is named in the next operation's description: its prompt, or what made it."""
    op = result.report.get("studio") or {}
    if op.get("operation", "generate") == "generate":
        return repr(result.report.get("prompt") or result.title)
    return f"({op.get('description', result.title)})"


#: What a studio garment's report keeps of its base garment's (`generation.build_result`'s ``origin``).
ORIGIN_KEYS = ("prompt", "geometry_prompt", "sketch", "backend", "models", "models_load_s")


class Studio:
    """The studio's state and every callback of the app (module docstring).

    Attributes: ``models`` (`generation.Models`), ``base`` and ``current`` (`generation.Result` or None),
    ``message`` (what the last call did, or why it did not), ``ok`` (whether it worked), ``operation`` (the
    current garment's: "generate", "edit", "interpolate", "directions", "retexture", "drape"), ``progress`` (None
    or a callable ``(label, fraction)`` the app points at its progress bar), ``directions`` / ``sigma`` /
    ``share`` (`principal_directions`), ``drape_config`` (the `DrapeConfig` of `drape`; `DRAPE_PRESET`)."""

    def __init__(self, models=None, resolution: int | None = None, texture_resolution: int | None = None,
                 seed: int = 0, simplify_faces: int | None = SIMPLIFY_FACES, n_directions: int = N_DIRECTIONS,
                 progress=None, drape_preset: str = DRAPE_PRESET):
        fast = fast_mode()
        self.models = models if models is not None else cached_models()
        self.resolution = int(resolution or (FAST_RESOLUTION if fast else RESOLUTION))
        self.texture_resolution = int(texture_resolution or (TEXTURE_RESOLUTION // 2 if fast else TEXTURE_RESOLUTION))
        self.seed, self.simplify_faces, self.progress = int(seed), simplify_faces, progress
        self.base = self.current = None
        self.operation, self.message, self.ok = None, "type a prompt and press Generate", True
        self.texture_prompt = None               # what shape changes are textured with (Generate / Retexture set it)
        self.directions, self.sigma, self.share = principal_directions(self.models.garment.space, n_directions)
        self.drape_preset = str(drape_preset)
        self.drape_config = DrapeConfig.preset(self.drape_preset)
        self._edit_directions = None             # the attribute directions (`attribute_directions`), loaded once
        self._drape_of = (None, None)            # (garment, its drape): Drape again starts from the garment
        self._latents: dict = {}                 # prompt -> (z, psi)
        self._cache: OrderedDict = OrderedDict()  # (latent, texture prompt, resolutions) -> Result
        self._shapes: dict = {}                  # latent -> (geometry, decoded, simplify info, timings)

    # -- helpers ----------------------------------------------------------------------------------------------
    @property
    def t2g(self):
        """The `Text2Garment` (embedder, mapping, latent model)."""
        return self.models.garment

    def _step(self, label: str, fraction: float) -> None:
        if self.progress is not None:
            self.progress(label, float(fraction))

    def _run(self, what: str, action) -> bool:
        """Run one operation: on success the message says what it made and how long it took; a user error
        becomes the message (state unchanged) and False."""
        t = time.perf_counter()
        try:
            summary = action()
        except USER_ERRORS as exc:
            self.ok, self.message = False, f"could not {what}: {exc}"
            return False
        self.ok, self.message = True, f"{summary} ({time.perf_counter() - t:.1f} s)"
        return True

    def _need_base(self):
        if self.base is None:
            raise ValueError("no garment yet: type a prompt and press Generate first")
        return self.base

    def prompt_latent(self, prompt: str) -> tuple[np.ndarray, np.ndarray]:
        """``(z, psi)`` of a prompt: its text embedding and the mapped latent (cached per prompt)."""
        prompt = check_prompt(prompt)
        if prompt not in self._latents:
            code, psi, _ = self.t2g.prompt_code(prompt)
            self._latents[prompt] = (np.asarray(code.z, np.float64), psi)
        return self._latents[prompt]

    def _textured_result(self, geometry, decoded, z, psi, texture_prompt: str, timings: dict, simp: dict,
                         studio: dict):
        """A `Result` of ``geometry`` textured with ``texture_prompt`` (`generation.build_result`): its report
        keeps the base garment's prompts and models (`ORIGIN_KEYS`) and adds the ``studio`` operation."""
        self._step("texturing", 0.7)
        base = self._need_base().report
        origin = {**{k: base[k] for k in ORIGIN_KEYS}, "kind": "studio", "title": studio["description"],
                  "studio": studio}
        return build_result(geometry, decoded, z, psi, texture_prompt, self.models.generator, origin,
                            seed=self.seed, resolution=self.resolution, texture_resolution=self.texture_resolution,
                            simplify=simp, simplify_faces=self.simplify_faces, timings=timings)

    def realise(self, z, psi, studio: dict, texture_prompt: str | None = None):
        """The textured garment of latent ``z``: decoded at `resolution`, cleaned and decimated and textured as
        `generation.generate` does (with the studio's texture prompt unless given).  Cached: a latent seen
        before is not decoded again, a latent and texture seen before cost nothing."""
        z = np.asarray(z, np.float64).reshape(-1)
        base = self._need_base()
        texture_prompt = texture_prompt or self.texture_prompt
        key = (np.round(z, 9).tobytes(), texture_prompt, self.resolution, self.texture_resolution)
        if np.array_equal(z, base.latent) and not _draped(base):   # every slider at 0: the base's shape, texture
            self._shapes.setdefault(key[0], _shape_of(base))
            if texture_prompt == base.report["texture_prompt"]:
                self._cache.setdefault(key, base)
        found = self._cache.get(key)
        if found is not None:
            self._remember(key, found)
            # the same garment reached another way: its own report, with this operation
            return replace(found, report={**found.report, "title": studio["description"], "studio": studio})
        geometry, decoded, simp, timings = self._shapes.get(key[0]) or self._decode(z)
        res = self._textured_result(geometry, decoded, z, psi, texture_prompt, timings, simp, studio)
        self._remember(key, res)
        return res

    def _decode(self, z) -> tuple:
        """``(geometry, decoded, simplify info, timings)`` of latent ``z`` (MeshUDF, then `prepare_geometry`)."""
        t = time.perf_counter()
        self._step("decoding the latent (MeshUDF)", 0.1)
        decoded = self.t2g.decode(z, self.resolution)
        t_decode = time.perf_counter() - t
        self._step("cleaning and decimating the mesh", 0.6)
        geometry, simp = prepare_geometry(decoded, self.simplify_faces)
        timings = {"decode": round(t_decode, 4), "simplify": round(time.perf_counter() - t - t_decode, 4)}
        return geometry, decoded, simp, timings

    def _remember(self, key, result) -> None:
        """Keep ``result`` (and its shape, for other textures) as the most recently used of `CACHE_SIZE`."""
        self._cache.pop(key, None)
        self._cache[key] = result
        self._shapes.pop(key[0], None)
        self._shapes[key[0]] = _shape_of(result)
        while len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        while len(self._shapes) > CACHE_SIZE:
            self._shapes.pop(next(iter(self._shapes)))

    def _show(self, result, operation: str) -> None:
        self.current, self.operation = result, operation
        self._step("done", 1.0)

    # -- callbacks --------------------------------------------------------------------------------------------
    def generate(self, prompt: str, texture_prompt: str | None = None) -> bool:
        """A new garment from ``prompt`` (`generation.generate`); it becomes the base and the current garment."""
        def action():
            text = check_prompt(prompt)
            self._step("generating: embed, map, decode, texture", 0.05)
            res = generate(text, seed=self.seed, resolution=self.resolution, models=self.models,
                           texture_prompt=texture_prompt, texture_resolution=self.texture_resolution,
                           simplify_faces=self.simplify_faces)
            res.report["studio"] = {"operation": "generate", "description": f"generated from {text!r}"}
            self.use(res)
            said = res.report.get("warnings") or []
            mended = [e["edit"] for e in (res.report.get("check") or {}).get("edits", [])]
            return (f"generated {text!r}" + (f"; mended to fit the words: {', '.join(mended)}" if mended else "")
                    + "".join(f"; note: {w}" for w in said))

        return self._run("generate", action)

    def edit_latent(self, feature: str, k: int = 7, amount: float = 1.0, w: float = 0.5):
        """The `wordrobe_lite.text.edit.Edit` of the base garment by ``feature`` with WordRobe's CLIP arithmetic
        (no decoding)."""
        base = self._need_base()
        if base.psi is None:
            raise ValueError("the base garment has no embedding to mix the feature prompt with")
        return edit_latent(self.t2g, base.latent, base.psi, feature, w=w, k=k, amount=amount)

    def attribute_directions(self):
        """The latent attribute directions of the models' latent model (`wordrobe_lite.latent.directions`, the
        shipped asset), loaded on first use; ValueError (naming the command that re-derives them) when they
        were fitted on another latent model."""
        if self._edit_directions is None:
            self._edit_directions = load_directions(None, self.t2g.latent_id)
        return self._edit_directions

    def direction_edit_latent(self, phrase: str, amount: float = 1.0):
        """The `wordrobe_lite.latent.directions.DirectionEdit` of the base garment by a direction phrase
        ("longer", "add a hood"), ``amount`` times the fitted step (no decoding).  ValueError when the phrase
        is not a direction edit, or the edit does not apply to the garment (the message says what it reads as
        and which edits apply)."""
        return self.attribute_directions().edit(self._need_base().latent, check_prompt(phrase), amount=amount)

    def edit_method(self, feature: str, method: str = "auto") -> str:
        """"directions" or "clip": how `edit` edits by ``feature`` (``method`` "auto": directions when the phrase
        is one of the direction edits, `parse_edit`)."""
        if method not in EDIT_METHODS:
            raise ValueError(f"unknown edit method {method!r}; choose one of {', '.join(EDIT_METHODS)}")
        if method != "auto":
            return method
        return "directions" if parse_edit(check_prompt(feature)) is not None else "clip"

    def edit(self, feature: str, k: int = 7, amount: float = 1.0, w: float = 0.5, method: str = "auto") -> bool:
        """Edit the base garment with words.  A direction phrase ("longer", "looser", "add a hood", "remove the
        sleeves") steps along that attribute's latent direction, ``amount`` times the fitted step
        (`direction_edit_latent`; ``k`` and ``w`` are not used); any other feature prompt ("tighter waist") uses
        the CLIP arithmetic: only its ``k`` most-moved latent dimensions change, by ``amount`` of the way
        (`edit_latent`).  ``method``: "auto", "directions" or "clip" (`edit_method`)."""
        def action():
            check_settings(w, k, amount, int(self.t2g.space.config.latent_dim))
            self._need_base()
            how = self.edit_method(feature, method)
            if how == "directions":
                self._step("stepping along the attribute direction", 0.05)
                e = self.direction_edit_latent(feature, amount)
                desc = (f"{_label(self.base)} + {e.edit!r} (attribute direction, amount {e.amount:g}; read as a "
                        f"{e.category.replace('_', ' ')})")
                studio = {"operation": "edit", "description": desc, **e.record(), "method": "directions"}
                self._show(self.realise(e.z, self.base.psi, studio), "edit")
                return (f"edited: {e.edit!r} along its attribute direction (read the garment as a "
                        f"{e.category.replace('_', ' ')}, stepped {np.linalg.norm(e.step):.2f} in the latent space)")
            self._step("mapping the mixed embedding", 0.05)
            e = self.edit_latent(feature, k, amount, w)
            desc = (f"{_label(self.base)} + {e.feature_prompt!r} (CLIP arithmetic, k {e.k}, amount {e.amount:g}, "
                    f"w {e.w:g})")
            studio = {"operation": "edit", "description": desc, "method": "clip", **e.record()}
            self._show(self.realise(e.z, e.psi_edit, studio), "edit")
            return f"edited: {e.feature_prompt!r} (CLIP arithmetic) changed dimensions {[int(d) for d in e.dims]}"

        return self._run("edit", action)

    def interpolation_latent(self, prompt_b: str, alpha: float) -> np.ndarray:
        """The latent at ``alpha`` from the base garment's (0) to ``prompt_b``'s (1), no decoding."""
        z_b, _ = self.prompt_latent(prompt_b)
        return interpolate(self._need_base().latent, z_b, float(alpha))

    def interpolate(self, prompt_b: str, alpha: float) -> bool:
        """The garment at ``alpha`` on the straight line from the base's latent to ``prompt_b``'s."""
        def action():
            self._step("mapping the second prompt", 0.05)
            z = self.interpolation_latent(prompt_b, alpha)
            z_b, psi_b = self.prompt_latent(prompt_b)
            a = float(alpha)
            base = self.base
            # the embedding the next edit mixes with: the same blend of the two embeddings
            psi = psi_b if base.psi is None else (1 - a) * np.asarray(base.psi) + a * psi_b
            psi = psi / max(float(np.linalg.norm(psi)), 1e-12)
            desc = f"{_label(base)} -> {' '.join(prompt_b.split())!r} at alpha {a:.2f}"
            studio = {"operation": "interpolate", "description": desc, "prompt_b": " ".join(prompt_b.split()),
                      "alpha": a}
            self._show(self.realise(z, psi, studio), "interpolate")
            return f"interpolated at alpha {a:.2f}"

        return self._run("interpolate", action)

    def direction_latent(self, values) -> np.ndarray:
        """The base latent moved by ``values[i]`` standard deviations along principal direction ``i``."""
        v = np.asarray(values, np.float64).reshape(-1)
        if v.size != len(self.directions) or not np.all(np.isfinite(v)):
            raise ValueError(f"give {len(self.directions)} finite slider values (standard deviations), got {values!r}")
        return self._need_base().latent + (v * self.sigma) @ self.directions

    def move_along(self, values) -> bool:
        """The base garment moved along the top principal directions (``values`` in standard deviations)."""
        def action():
            z = self.direction_latent(values)
            v = np.asarray(values, np.float64).reshape(-1)
            base = self.base
            moved = ", ".join(f"PC{i + 1} {x:+.2f} sd" for i, x in enumerate(v) if x != 0) or "no move"
            desc = f"{_label(base)}, {moved}"
            studio = {"operation": "directions", "description": desc, "values": [float(x) for x in v]}
            self._show(self.realise(z, base.psi, studio), "directions")
            return f"moved along the principal directions: {moved}"

        return self._run("move along the principal directions", action)

    def retexture(self, texture_prompt: str) -> bool:
        """The current geometry with a new texture prompt (no decoding: the shape stays vertex for vertex)."""
        def action():
            cur = self.current
            if cur is None:
                raise ValueError("no garment yet: type a prompt and press Generate first")
            text = check_prompt(texture_prompt)
            simp = cur.report["mesh"].get("simplify", {})
            keep = {k: v for k, v in cur.report["timings"].items() if k in ("embed", "map", "decode", "simplify")}
            desc = f"{cur.report.get('studio', {}).get('description', cur.title)} | texture {text!r}"
            studio = {**cur.report.get("studio", {}), "description": desc, "retextured": text}
            res = self._textured_result(cur.geometry, cur.decoded, cur.latent, cur.psi, text, keep, simp, studio)
            if cur is self.base:
                self.base = res
            self.texture_prompt = text
            self._show(res, "retexture")
            return f"retextured with {text!r} (geometry kept)"

        return self._run("retexture", action)

    def drape(self, config: DrapeConfig | None = None) -> bool:
        """Drape the current garment on the body proxy (`wordrobe_lite.sim.drape.drape`, ``config`` or
        `drape_config`) and show it settled: the same vertices, faces, UVs and texture at the draped positions.
        The message and the report give the p99 penetration and stretch, when it settled and the wall time.
        Pressing Drape on a draped garment drapes its garment again (not the draped cloth).  Without the
        ``[sim]`` extra the message says what to install."""
        def action():
            cur = self.current
            if cur is None:
                raise ValueError("no garment yet: type a prompt and press Generate first")
            source = self._drape_of[0] if cur is self._drape_of[1] else cur
            try:
                import_newton()               # newton and warp are imported here, on the first drape only
            except DrapeError:
                raise ValueError(f"draping needs the Newton cloth simulator, an optional extra: {INSTALL_HINT} in "
                                 f"a checkout, or pip install {SIM_PACKAGES}; the rest of the studio works without "
                                 "it") from None
            cfg = config if config is not None else self.drape_config
            preset = next((p for p in PRESETS if DrapeConfig.preset(p) == cfg), "custom")
            self._step("draping on the body proxy (the first drape compiles the simulator, about 2 min)", 0.05)
            res = drape_garment(source.mesh, cfg, progress=lambda i, n: self._step(f"draping: frame {i}/{n}",
                                                                                    0.05 + 0.9 * i / n))
            m, info = res.metrics, res.info
            record = {"preset": preset, "p99_depth_m": float(m["penetration"]["p99_depth"]),
                      "p99_stretch": float(m["stretch"]["p99"]), "settled_at_s": m["settled_at_s"],
                      "frames": int(info["frames"]), "simulated_s": float(info["simulated_s"]),
                      "wall_s": float(info["wall_s"]), "compile_s": float(info["compile_s"]),
                      "particles": int(info["particles"]), "lost_vertices": int(m["lost_vertices"]),
                      "engine": f"newton {info['newton']}, warp {info['warp']}, {info['solver']}"}
            before = source.report.get("studio") or {}
            desc = f"{before.get('description', source.title)} | draped ({preset})"
            studio = {**before, "operation": "drape", "description": desc, "drape": record}
            timings = {k: v for k, v in source.report["timings"].items() if k != "total"}
            timings["drape"] = round(record["wall_s"], 4)
            timings["total"] = round(sum(timings.values()), 4)
            geometry = trimesh.Trimesh(res.welded_vertices, res.welded_faces, process=False)
            report = {**source.report, "title": desc, "studio": studio, "timings": timings}
            draped = replace(source, mesh=draped_mesh(source.mesh, res), geometry=geometry, report=report, _views={})
            self._drape_of = (source, draped)
            self._show(draped, "drape")
            return f"draped: {drape_summary(record)}"

        return self._run("drape", action)

    def use(self, result) -> None:
        """Make ``result`` (a `generation.Result`, e.g. made by `generation.generate` elsewhere) the base and the
        current garment; later shape changes are textured with its texture prompt."""
        self.base, self.texture_prompt = result, result.report["texture_prompt"]
        self._show(result, "generate")
        self.ok, self.message = True, f"showing {result.title!r}"

    def keep(self) -> bool:
        """Make the current garment the base that the edit, interpolation and direction controls start from."""
        def action():
            if self.current is None:
                raise ValueError("no garment yet: type a prompt and press Generate first")
            self.base = self.current
            return "the garment on screen is now the base of the shape controls"

        return self._run("keep the garment", action)

    def show_base(self) -> bool:
        """Show the base garment again (the app's Reset)."""
        def action():
            self._show(self._need_base(), "generate")
            return "back to the base garment"

        return self._run("reset", action)

    def glb_bytes(self) -> bytes:
        """``garment.glb`` of the current garment: the same bytes as ``Result.files()`` (and `Result.write`) give,
        without rendering the preview; ValueError before any garment."""
        if self.current is None:
            raise ValueError("no garment yet: type a prompt and press Generate first")
        return export_glb(self.current.mesh)

    def glb_filename(self) -> str:
        """A file name for the download link, from the current garment's prompt."""
        cur = self.current
        name = slug(cur.report.get('prompt') or cur.title) if cur is not None else "garment"
        return f"{name}-draped.glb" if cur is not None and _draped(cur) else f"{name}.glb"


# ------------------------------------------------------------------------------------------------------ viewers
def available_viewers() -> list[str]:
    """The installed 3D viewers, best first (k3d shows the UV texture, plotly per-vertex colours)."""
    return [v for v in VIEWERS if importlib.util.find_spec(v) is not None]


def vertex_colours(mesh, texture) -> np.ndarray:
    """(V, 3) uint8: the texture sampled (bilinear) at each vertex's UV (what plotly's Mesh3d can show)."""
    uv = np.asarray(mesh.visual.uv, np.float64)
    tex = np.asarray(texture, np.float32)
    r = tex.shape[0]
    col = sample_bilinear(tex, (1.0 - uv[:, 1]) * r - 0.5, uv[:, 0] * r - 0.5)
    return np.clip(np.rint(col), 0, 255).astype(np.uint8)


def camera(bounds, azimuth: float = 30.0, elevation: float = 10.0, distance: float = 0.95) -> list[float]:
    """A k3d camera ``[eye, target, up]`` (9 numbers) looking at the centre of ``bounds`` from the front-left,
    y up (canonical frame: the garment faces +z), ``distance`` times the bounding box's diagonal away."""
    b = np.asarray(bounds, np.float64)
    centre, size = b.mean(0), float(np.linalg.norm(b[1] - b[0]))
    a, e = np.radians(azimuth), np.radians(elevation)
    eye = centre + distance * size * np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])
    return [*map(float, eye), *map(float, centre), 0.0, 1.0, 0.0]


def k3d_viewer(result, plot=None, height: int = HEIGHT):
    """A k3d plot of the textured garment (UV texture as PNG); with ``plot``, that plot's mesh is replaced.

    k3d reads image row 0 at v = 0, the texture has it at v = 1 (OBJ and glTF convention), so v is flipped."""
    import k3d

    m = result.mesh
    uv = np.asarray(m.visual.uv, np.float32).copy()
    uv[:, 1] = 1.0 - uv[:, 1]
    mesh = k3d.mesh(np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32),
                    uvs=uv, texture=png_bytes(result.texture),
                    texture_file_format="png", color=0xFFFFFF, flat_shading=False, side="double", name="garment")
    if plot is None:
        plot = k3d.plot(height=int(height), grid_visible=False, menu_visibility=False, camera_auto_fit=False,
                        axes_helper=0.0, lighting=1.2)
    for old in list(plot.objects):
        plot -= old
    plot += mesh
    plot.camera = camera(m.bounds)
    return plot


def plotly_viewer(result, figure=None, height: int = HEIGHT):
    """A plotly FigureWidget (Mesh3d, texture sampled at the vertices); with ``figure``, its mesh is replaced."""
    import plotly.graph_objects as go

    m = result.mesh
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    colours = [f"rgb({r},{g},{b})" for r, g, b in vertex_colours(m, result.texture)]
    trace = dict(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2], vertexcolor=colours,
                 flatshading=False, lighting=dict(ambient=0.55, diffuse=0.7, specular=0.05), hoverinfo="skip",
                 name="garment")
    if figure is None:
        figure = go.FigureWidget(go.Mesh3d(**trace))
        hidden = dict(visible=False)
        figure.update_layout(height=int(height), width=int(height * 1.25), autosize=False,
                             margin=dict(l=0, r=0, t=0, b=0), paper_bgcolor="white",
                             scene=dict(xaxis=hidden, yaxis=hidden, zaxis=hidden, aspectmode="data",
                                        camera=dict(up=dict(x=0, y=1, z=0), eye=dict(x=1.1, y=0.35, z=1.9))))
    else:
        with figure.batch_update():
            figure.data[0].update(**trace)
    return figure


def viewer(result, kind: str = "auto", widget=None, height: int = HEIGHT):
    """The 3D view of a `Result`: ``kind`` "k3d", "plotly" or "auto" (the first of `available_viewers`);
    ``widget`` a viewer of that kind to update in place."""
    kinds = available_viewers()
    if kind == "auto":
        if not kinds:
            raise ImportError("no 3D viewer: pip install k3d (or plotly)")
        kind = kinds[0]
    if kind not in VIEWERS:
        raise ValueError(f"unknown viewer {kind!r}; choose one of {', '.join(VIEWERS)} or 'auto'")
    return (k3d_viewer if kind == "k3d" else plotly_viewer)(result, widget, height)


# ------------------------------------------------------------------------------------------------------ the app
class StudioApp:
    """The widgets of the studio, wired to a `Studio` (`build_app`); displaying it displays ``widget``.

    While a callback runs, every control is disabled and the progress bar follows the steps; the callbacks
    run one at a time in the kernel, so the interface waits exactly as long as the step it asked for."""

    def __init__(self, studio: Studio, viewer_kind: str = "auto", height: int = HEIGHT):
        import ipywidgets as W

        self.studio, self.height = studio, int(height)
        kinds = available_viewers()
        self.viewer_kind = kinds[0] if viewer_kind == "auto" and kinds else viewer_kind
        self.viewers: dict = {}
        self._quiet = False          # set while the app itself resets sliders: no callbacks then
        self._shown = (None, None)   # (garment, viewer) on screen
        wide = W.Layout(width="470px")
        style = {"description_width": "70px"}

        self.prompt = W.Text(value="", placeholder="describe a garment, e.g. a red silk sleeveless knee-length dress",
                             description="prompt", layout=W.Layout(width="560px"), style={"description_width": "50px"})
        self.generate_button = W.Button(description="Generate", button_style="primary", icon="magic")
        self.keep_button = W.Button(description="Keep as base", tooltip="the shape controls start from this garment")
        self.reset_button = W.Button(description="Reset", tooltip="show the base garment again")
        self.drape_button = W.Button(description="Drape", icon="tshirt",
                                     tooltip="let the garment fall onto the body with the cloth simulator "
                                             "(optional [sim] extra)")
        self.progress = W.IntProgress(value=0, min=0, max=100, layout=W.Layout(width="160px"))
        self.status = W.HTML()

        self.feature = W.Text(placeholder='e.g. "longer", "add a hood", "tighter waist"', description="edit",
                              style=style, layout=W.Layout(width="370px"))
        self.method = W.ToggleButtons(options=list(EDIT_METHODS), value="auto", description="method", style=style,
                                      tooltips=["directions for longer / shorter / looser / tighter / sleeves / "
                                                "hood, CLIP arithmetic otherwise", "latent attribute directions",
                                                "CLIP arithmetic (k dims, w)"])
        self.k = W.IntSlider(value=7, min=1, max=int(studio.t2g.space.config.latent_dim), description="k dims",
                             continuous_update=False, style=style, layout=wide)
        self.amount = W.FloatSlider(value=1.0, min=-1.0, max=2.0, step=0.1, description="amount",
                                    continuous_update=False, style=style, layout=wide)
        self.w = W.FloatSlider(value=0.5, min=0.0, max=1.0, step=0.05, description="w (keep)",
                               continuous_update=False, style=style, layout=wide)
        self.edit_button = W.Button(description="Apply edit", layout=W.Layout(width="96px"))

        self.prompt_b = W.Text(placeholder="a second garment, then Enter; e.g. a pair of full-length trousers",
                               description="towards", style=style, layout=wide, continuous_update=False)
        self.alpha = W.FloatSlider(value=0.0, min=0.0, max=1.0, step=0.1, description="alpha",
                                   continuous_update=False, style=style, layout=wide)

        self.pcs = [W.FloatSlider(value=0.0, min=-3.0, max=3.0, step=0.25, continuous_update=False, style=style,
                                  layout=wide, description=f"PC{i + 1}",
                                  tooltip=f"{s:.2f} latent units per step of 1; {sh:.0%} of the codes' variance")
                    for i, (s, sh) in enumerate(zip(studio.sigma, studio.share))]

        self.texture_prompt = W.Text(placeholder="e.g. blue denim with white stripes", description="texture",
                                     style=style, layout=W.Layout(width="370px"))
        self.retexture_button = W.Button(description="Retexture", layout=W.Layout(width="96px"))

        self.report = W.Textarea(value="", layout=W.Layout(width=f"{int(self.height * 1.25) + 4}px", height="180px"))
        self.download = W.HTML()
        self.viewer_choice = W.ToggleButtons(options=kinds or ["none"], value=self.viewer_kind if kinds else "none",
                                             style={"button_width": "64px"}, tooltips=["UV texture", "vertex colours"])
        self.viewer_box = W.Box(layout=W.Layout(width=f"{int(self.height * 1.25) + 4}px",
                                                height=f"{self.height + 4}px", border="1px solid #ddd"))

        for w_, cls in ((self.prompt, "studio-prompt"), (self.generate_button, "studio-generate"),
                        (self.status, "studio-status"), (self.report, "studio-report"),
                        (self.viewer_box, "studio-viewer"), (self.feature, "studio-feature"),
                        (self.texture_prompt, "studio-texture"), (self.viewer_choice, "studio-viewer-choice"),
                        (self.download, "studio-download"), (self.drape_button, "studio-drape"),
                        (self.method, "studio-edit-method")):
            w_.add_class(cls)
        self.controls = [self.prompt, self.generate_button, self.keep_button, self.reset_button, self.drape_button,
                         self.feature, self.method, self.k, self.amount, self.w, self.edit_button, self.prompt_b,
                         self.alpha, *self.pcs,
                         self.texture_prompt, self.retexture_button, self.viewer_choice]

        def section(title, *children):
            return W.VBox([W.HTML(f"<b>{title}</b>"), *children], layout=W.Layout(margin="0 0 4px 0"))

        right = W.VBox([
            section("Edit with words (attribute directions; other phrases: CLIP arithmetic, WordRobe §3.4)",
                    W.HBox([self.feature, self.edit_button]), self.method, self.amount, self.k, self.w),
            section("Interpolate towards a second prompt (latent straight line)", self.prompt_b, self.alpha),
            section("Principal directions of the training codes (standard deviations)", *self.pcs),
            section("Texture only (the geometry is kept)", W.HBox([self.texture_prompt, self.retexture_button])),
        ], layout=W.Layout(width="490px", margin="0 0 0 14px"))
        left = W.VBox([self.viewer_box, W.HBox([self.viewer_choice, self.download],
                                               layout=W.Layout(align_items="center")), self.report])
        self.widget = W.VBox([
            W.HBox([self.prompt, self.generate_button, self.keep_button, self.reset_button, self.drape_button]),
            W.HBox([self.progress, self.status], layout=W.Layout(align_items="center")),
            W.HBox([left, right]),
        ])
        self.widget.add_class("studio-app")

        studio.progress = self._on_progress
        self.generate_button.on_click(lambda _: self.run(lambda: studio.generate(self.prompt.value), reset=True))
        self.keep_button.on_click(lambda _: self.run(studio.keep, reset=True))
        self.reset_button.on_click(lambda _: self.run(studio.show_base, reset=True))
        self.drape_button.on_click(lambda _: self.run(studio.drape))
        self.edit_button.on_click(lambda _: self.run(self._edit))
        for s in (self.k, self.amount, self.w, self.method):
            s.observe(self._on_edit_slider, names="value")
        self.alpha.observe(lambda _: self.run(self._interpolate), names="value")
        self.prompt_b.observe(lambda _: self.run(self._interpolate), names="value")   # on Enter
        for s in self.pcs:
            s.observe(lambda _: self.run(lambda: studio.move_along([p.value for p in self.pcs])), names="value")
        self.retexture_button.on_click(lambda _: self.run(lambda: studio.retexture(self.texture_prompt.value)))
        self.viewer_choice.observe(self._on_viewer, names="value")
        self.refresh()

    # -- wiring -----------------------------------------------------------------------------------------------
    def _edit(self) -> bool:
        return self.studio.edit(self.feature.value, self.k.value, self.amount.value, self.w.value, self.method.value)

    def _on_edit_slider(self, _change) -> None:
        if self.studio.operation == "edit":        # the sliders re-run an edit on screen; else they wait
            self.run(self._edit)

    def _interpolate(self) -> bool:
        if not self.prompt_b.value.strip():
            self.studio.ok, self.studio.message = False, "type the second prompt first (towards ...)"
            return False
        return self.studio.interpolate(self.prompt_b.value, self.alpha.value)

    def _on_progress(self, label: str, fraction: float) -> None:
        self.progress.value = int(round(100 * fraction))
        if fraction < 1.0:
            self.status.value = f"<span style='color:#555'>working… {html.escape(label)}</span>"

    def _on_viewer(self, change) -> None:
        if change["new"] in VIEWERS:
            self.viewer_kind = change["new"]
            self.run(lambda: True)

    def run(self, action, reset: bool = False) -> None:
        """Run one callback with the controls disabled, then show its garment, report, link and message.
        ``reset``: put the shape sliders back to 0 (a new base).  Nothing runs while the app resets sliders."""
        if self._quiet:
            return
        for c in self.controls:
            c.disabled = True
        self.progress.bar_style = "info"
        try:
            action()
        except Exception as exc:  # noqa: BLE001 - a bug must not kill the app: show it and keep going
            self.studio.ok, self.studio.message = False, f"internal error ({type(exc).__name__}): {exc}"
        finally:
            if reset and self.studio.ok:
                self._reset_sliders()
            for c in self.controls:
                c.disabled = False
            self.refresh()

    def _reset_sliders(self) -> None:
        self._quiet = True
        try:
            for s in self.pcs:
                s.value = 0.0
            self.alpha.value = 0.0
        finally:
            self._quiet = False

    def refresh(self) -> None:
        """Show the studio's current garment, report, download link and message."""
        st = self.studio
        colour = "#1a7f37" if st.ok else "#b42318"
        self.status.value = f"<span style='color:{colour}'>{html.escape(st.message)}</span>"
        self.progress.bar_style = "success" if st.ok else "danger"
        self.progress.value = 100
        cur = st.current
        if cur is None or (self._shown[0] is cur and self._shown[1] == self.viewer_kind):
            return                                  # nothing new to show (e.g. a refused input)
        self._shown = (cur, self.viewer_kind)
        self.report.value = report_text(cur.report)
        self.download.value = glb_link_html(st.glb_bytes(), st.glb_filename())
        if self.viewer_kind in VIEWERS:
            w = viewer(cur, self.viewer_kind, self.viewers.get(self.viewer_kind), self.height)
            self.viewers[self.viewer_kind] = w
            if tuple(self.viewer_box.children) != (w,):
                self.viewer_box.children = (w,)

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)


def build_app(studio: Studio | None = None, viewer_kind: str = "auto", height: int = HEIGHT) -> StudioApp:
    """The studio's one screen of widgets around ``studio`` (a new `Studio` when None); display it."""
    return StudioApp(studio if studio is not None else Studio(), viewer_kind, height)
