"""Words or a picture -> a latent -> a garment mesh, and the output folders of ``wordrobe text2garment`` and
``wordrobe image2garment`` (notebook 03_text_to_garment).

WordRobe §3.2 at inference: the prompt's *text* embedding (or a sketch's or photo's image embedding) goes through
``MLP_map`` to a garment latent, which the latent model decodes (MeshUDF) into an open mesh.  `Text2Garment` holds
the three models after checking that they belong together (the mapping stores the identities of the embedder and
the latent model it was trained with; `wordrobe_lite.text.mapping`).

**Inputs.**  `wordrobe_lite.prompts.check_prompt` accepts a garment description of 1 to ``MAX_PROMPT_CHARS``
characters.  Non-ASCII text is *accepted*: it is NFKC-normalised (typographic quotes and dashes, full-width letters
become their plain forms) and handed to the text tower, whose tokenizer strips accents ("robe à capuche" reads as "robe a capuche"); but the
embedded text tower was only ever paired with English garment words, so such prompts are understood only as far as
their English words go.  Control characters, and prompts without a single letter, are refused.  Images go through
`wordrobe_lite.text.embedders.images.load_image` (refuses unreadable files, images under 8x8 and sides over 8192 pixels).

**Outputs** (`write_outputs`): ``garment.obj`` (canonical metres), ``preview.png`` (front, side and back on the
body's frame, beside the input picture for image2garment), ``garment.json`` (prompt or image, latent, identities
of the embedder, the mapping and the latent model) and ``latent.npz`` (``latent`` and the embedding ``psi`` it was
mapped from: what ``wordrobe edit`` continues from; `read_latent`).  Everything is written into a temporary folder beside ``out``
and renamed into place at the end, so a failure leaves no half-written folder; an existing non-empty ``out`` is
replaced only with ``overwrite=True``.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from functools import cached_property
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .. import __version__, fileio
from ..latent.directions import DirectionsMismatch, load_directions
from ..prompts import check_prompt
from ..garments.frame import frame
from ..latent.space import LatentSpace
from .embedders.base import check_identity
from .embedders.factory import load_embedder
from .embedders.images import square_resize, to_rgb
from .map_net import check_latent, latent_identity
from .reading import read_prompt
from .mapping import load_mapping
from .repair import check_and_repair
from .embedders.renders import BODY_CENTRE, BODY_HALF, render_maps

def check_out(out, overwrite: bool = False) -> Path:
    """``out`` as a Path, refused (FileExistsError) when it exists and is not an empty folder, unless
    ``overwrite``; a file in the way is always refused."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} is a file; name a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise FileExistsError(f"--out {out} already exists and is not empty; pass --overwrite or choose another folder")
    return out


class Text2Garment:
    """A mapping with its embedder and latent model, checked to belong together (module docstring)."""

    def __init__(self, mapping, embedder, space):
        self.mapping = mapping.check(embedder, space)
        self.embedder, self.space = embedder, space
        self.latent_id = latent_identity(space)

    @classmethod
    def load(cls, mapping=None, embedder: str | None = None, embedder_weights=None, latent=None) -> "Text2Garment":
        """Open the models: ``mapping`` a model file / run folder / None (the shipped one); ``embedder`` a backend
        name (default: the one the mapping was trained with) and its ``embedder_weights``; ``latent`` a run folder,
        a model file or "pretrained" (default: what the mapping was trained against, when it still exists)."""
        m = load_mapping(mapping)
        what = m.name
        if latent is None:
            latent = m.latent.get("source") or "pretrained"
            if latent != "pretrained" and not Path(latent).exists():
                raise FileNotFoundError(f"{what} was trained against the latent model {latent}, which no longer "
                                        "exists; pass --latent RUN")
        space = LatentSpace.pretrained() if latent == "pretrained" else LatentSpace.load(latent)
        check_latent(m.latent, space, what=what)            # cheap checks first: no embedder loaded in vain
        name = embedder or m.embedder.get("name", "minilm-lit")
        if embedder is not None:
            check_identity(m.embedder, {**m.embedder, "name": name}, what=what)
        kwargs = {}
        if embedder_weights is not None:
            kwargs["weights" if name == "minilm-lit" else "model_dir"] = embedder_weights
        return cls(m, load_embedder(name, **kwargs), space)

    # -- inputs -> latent -------------------------------------------------------------------------------------
    def embed_prompt(self, prompt: str) -> np.ndarray:
        """ψ (D,): the text embedding of a (checked) prompt."""
        return np.asarray(self.embedder.embed_text([check_prompt(prompt)]), np.float64)[0]

    def embed_picture(self, image) -> np.ndarray:
        """ψ (D,): the image embedding of a picture (array, PIL image or path)."""
        return np.asarray(self.embedder.embed_image([image]), np.float64)[0]

    def prompt_code(self, prompt: str, prior: str | None = None):
        """``(code, psi, reading)`` of a prompt: `wordrobe_lite.text.reading.read_prompt` decides the text the shape
        is made from (the prompt, or the default garment when it names none), whose text embedding ``psi`` goes
        through ``MLP_map`` and the mapping's prior (``code``, a `wordrobe_lite.text.prior` result)."""
        psi, reading = self.read_and_embed(prompt)
        return self.mapping.text_code(psi, prior, reading.shape_prompt), psi, reading

    def read_and_embed(self, prompt: str):
        """``(psi, reading)``: the `wordrobe_lite.text.reading.read_prompt` of a prompt and the text embedding of the
        text its shape is made from (the first half of `prompt_code`)."""
        reading = read_prompt(prompt)
        return self.embed_prompt(reading.shape_prompt), reading

    def latent_from_text(self, prompt: str) -> np.ndarray:
        """The latent (L,) of a prompt (`prompt_code`): its text embedding through ``MLP_map`` and the mapping's
        prior (`wordrobe_lite.text.prior`; the shipped mapping retrieves training garments by their captions)."""
        return self.prompt_code(prompt)[0].z

    def latent_from_image(self, image) -> np.ndarray:
        """The latent (L,) of a picture (array, PIL image or path): its image embedding through ``MLP_map``, moved
        onto the nearest training codes when the mapping has a prior."""
        return self.mapping.image_code(self.embed_picture(image)).z

    @cached_property
    def directions(self):
        """The edit directions of this latent model (`wordrobe_lite.latent.directions`; the shipped asset fits
        the shipped model), or None when there are none for it: `checked_decode` then only checks."""
        try:
            return load_directions(None, self.latent_id)
        except (DirectionsMismatch, FileNotFoundError):
            return None

    def checked_decode(self, z, prompt: str, resolution: int = 128, mesh=None):
        """A `wordrobe_lite.text.repair.Repair`: the garment of ``z`` decoded (or ``mesh``, its decode),
        measured against what the lexicon words of ``prompt`` ask for, and mended with the edit directions when
        it misses an attribute they can give (a sleeveless hoodie that came back with sleeves)."""
        return check_and_repair(z, prompt, lambda c: self.decode(c, resolution), self.directions, mesh=mesh)

    def decode(self, z, resolution: int = 128):
        """The open mesh (canonical metres) of latent ``z``; ValueError when the surface comes back empty."""
        mesh = self.space.decode(z, resolution=int(resolution))
        if len(mesh.faces) == 0:
            raise ValueError("the decoded surface is empty (the UDF never gets close to 0): try another "
                             "--resolution or prompt")
        return mesh

    def record(self, z, **extra) -> dict:
        """What garment.json holds: the latent and the identities of the three models."""
        return {"latent": [float(x) for x in np.asarray(z, np.float64)], "embedder": self.embedder.identity(),
                "mapping": self.mapping.identity(), "latent_model": dict(self.latent_id),
                "package_version": __version__, **extra}


# ---------------------------------------------------------------------------------------------------- preview
def shaded_view(mesh, azimuth: float = 0.0, size: int = 256, colour=(150, 150, 160), face_colours=None) -> np.ndarray:
    """A flat-shaded (size, size, 3) uint8 view of ``mesh`` on white, framed on the body (1.9 m window), with the
    numpy rasteriser of the renders (no GL needed).  ``face_colours`` (F, 3) colours each face (e.g. the two parts
    of a composition) instead of the single ``colour``."""
    maps = render_maps(mesh, azimuth=azimuth, size=size, framing="body")
    img = np.full((size, size, 3), 255, np.uint8)
    if maps.mask.any():
        n = maps.normals[maps.mask]
        light = np.array([-0.4, 0.5, 0.77])
        shade = 0.35 + 0.65 * np.abs(n @ (light / np.linalg.norm(light)))
        if face_colours is not None:
            base = np.asarray(face_colours, np.float64).reshape(-1, 3)[maps.face[maps.mask]]
        else:
            base = np.asarray(colour, np.float64)[None]
        img[maps.mask] = np.clip(base * shade[:, None] * 1.25, 0, 255).astype(np.uint8)
    return img


#: Body heights marked on the previews (faint lines), so that lengths read against the body.
LANDMARKS = ("shoulder_y", "waist_y", "knee_y", "ankle_y")


def preview_image(mesh, title: str, picture=None, size: int = 256, face_colours=None) -> np.ndarray:
    """front | side | back views (and the input ``picture`` first, when given) under a one-line title, with faint
    lines at the shoulder, waist, knee and ankle heights of the canonical body."""
    panels = []
    if picture is not None:
        panels.append(square_resize(to_rgb(picture), size))
    views = [shaded_view(mesh, az, size, face_colours=face_colours) for az in (0.0, 90.0, 180.0)]
    fr, x0 = frame(), size * len(panels)
    strip = Image.fromarray(np.concatenate(panels + views, axis=1))
    draw = ImageDraw.Draw(strip)
    for name in LANDMARKS:
        row = (BODY_CENTRE[1] + BODY_HALF - getattr(fr, name)) * size / (2 * BODY_HALF)
        for x in range(x0, strip.width, 6):
            draw.line([(x, row), (x + 2, row)], fill=(200, 200, 215))
        draw.text((x0 + 2, row - 11), name[:-2], fill=(170, 170, 190))
    canvas = Image.new("RGB", (strip.width, strip.height + 20), (255, 255, 255))
    canvas.paste(strip, (0, 20))
    label = title if len(title) <= 110 else title[:107] + "..."
    ImageDraw.Draw(canvas).text((4, 4), label.encode("ascii", "replace").decode(), fill=(0, 0, 0))
    return np.asarray(canvas)


# ----------------------------------------------------------------------------------------------------- output
def write_outputs(out, mesh, record: dict, title: str, picture=None, overwrite: bool = False,
                  arrays: dict | None = None, face_colours=None) -> Path:
    """Write garment.obj, preview.png, garment.json (and ``latent.npz`` holding ``arrays``, when given: the latent and
    the embedding that `wordrobe edit` continues from) into ``out`` all at once (module docstring)."""
    out = check_out(out, overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{out.name}-", dir=out.parent))
    try:
        fileio.write_obj(tmp / "garment.obj", mesh, header=f"wordrobe_lite garment, canonical metres: {title[:200]}"
                         .encode("ascii", "replace").decode())
        fileio.write_png(tmp / "preview.png", preview_image(mesh, title, picture, face_colours=face_colours))
        files = ["garment.obj", "preview.png", "garment.json"]
        if arrays:
            fileio.write_npz(tmp / "latent.npz", {k: np.asarray(v) for k, v in arrays.items()})
            files.append("latent.npz")
        fileio.write_json(tmp / "garment.json", {**record, "n_vertices": int(len(mesh.vertices)),
                                                 "n_faces": int(len(mesh.faces)), "files": files})
        os.chmod(tmp, 0o755)
        fileio.replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def read_latent(path, latent_dim: int | None = None) -> dict:
    """``{"latent": (L,), "psi": (D,) or None}`` from a ``latent.npz`` (or a folder holding one) written by
    text2garment / image2garment / edit / compose; ValueError naming what is wrong otherwise."""
    path = Path(path)
    if path.is_dir():
        path = path / "latent.npz"
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist; pass a latent.npz written by `wordrobe text2garment` (or "
                                "its output folder), or a garment mesh")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.asarray(z[k]) for k in z.files}
    except Exception as exc:  # noqa: BLE001 - any unreadable archive gets the same message
        raise ValueError(f"{path} is not a readable .npz file ({exc})") from exc
    if "latent" not in arrays:
        raise ValueError(f"{path} has no 'latent' array (it has {sorted(arrays) or 'nothing'}); pass a latent.npz "
                         "written by `wordrobe text2garment`")
    lat = arrays["latent"].astype(np.float64).reshape(-1)
    if latent_dim is not None and lat.size != int(latent_dim):
        raise ValueError(f"{path} holds a {lat.size}-d latent but the latent model has {latent_dim} dimensions: it "
                         "was made with another latent model")
    if not np.all(np.isfinite(lat)):
        raise ValueError(f"{path} holds NaN or infinite latent values")
    psi = arrays.get("psi")
    return {"latent": lat, "psi": None if psi is None else psi.astype(np.float64).reshape(-1)}
