"""Weak-supervision pairs (ψ_i, φ_i) for the mapping network, cached atomically (notebook 03_text_to_garment).

WordRobe §3.2 trains ``MLP_map`` without text: for every training garment, several times each, the garment is
rotated randomly and rendered, textured from the *template prompt* "a garment made of {MATERIAL}, with {COLOR}
colors" (MATERIAL in silk, cotton, wool, leather; COLOR in vibrant, dull, bright, shiny, matte), and the render's
image embedding ψ_i is paired with the garment's latent φ_i from the latent encoder.  Captions are never used for
these pairs; they are kept beside them only for the text-supervised variant and the evaluation.  φ_i is the mean of
the encoder's latents of ``latent_samples`` disjoint point sets of the garment (`garment_latents`): with one set the
target would mostly be point-sampling noise (measured for the shipped latent model: 82 % of the latents' variance).

**Which garments.**  The seen/unseen category split of the latent space protects the evaluation of the *latent
space* (how well it encodes categories it never saw); it says nothing about the mapping.  The mapping is trained on
garments of all 19 categories, so that every category can be asked for in words, and *garments* (not categories)
are held out for its MSE test.  This departs from the latent-space protocol on purpose.

* Default (no dataset folder): procedural garments, garment ``i`` of category ``c`` generated with
  ``wordrobe_lite.data.dataset.garment_seed(seed, c, i)`` -- the same garments ``wordrobe data make --seed SEED``
  builds -- the first ``garments_per_category`` for training, the next ``test_garments_per_category`` held out.
* ``data=DIR`` (a folder of ``wordrobe data make`` / ``data import``): every garment of the dataset, all its
  categories, both groups and splits; ``test_fraction`` of each category (chosen by a seeded hash of the ids) is
  held out.

**Texture.**  The procedural generator is the default; ``texture_backend="controlnet"`` (``wordrobe train mapping
--texture controlnet``) renders through the depth ControlNet instead when its weights are on the machine.  It is
never switched on by itself: at minutes per render on a CPU the default's 6,400 renders would take days, and pairs
that depend on what happens to be installed would not be reproducible.
ControlNet turns "vibrant colors" into colours by itself; the procedural generator of notebook 04
knows colour *names*, not moods (it would paint every "vibrant" garment ivory or grey).  For the procedural backend
the template is therefore followed by one colour drawn from a palette for its colour word (`PALETTES`), e.g.
"a garment made of wool, with dull colors, in taupe"; the template itself is what the cache records as the prompt.

**Cache** (``pairs_dir``; default ``$WORDROBE_CACHE/mapping_pairs/<settings digest>``), two levels, each one
``.npz`` per category written atomically, so an interrupted build resumes where it stopped:

* ``renders/<category>.npz`` -- what depends on neither model: ids, seeds, the held-out flag, ``images`` (G, V, S,
  S, 3) uint8, ``templates`` and ``prompts`` (G, V), ``captions`` (G, C), ``params`` (JSON per garment) and
  ``points`` (G, P, 3) float32 surface samples in network units (the encoder reads consecutive ``n_points``);
* ``embedded/<embedder>-<latent>-k<latent_samples>/<category>.npz`` -- ``psi`` (G, V, D) image embeddings,
  ``text`` (G, C, D) caption embeddings and ``phi`` (G, L) latents, keyed by the two identities.  A retrained latent model only
  re-encodes the stored points (seconds), it does not re-render.

``pairs.json`` records the render settings; a folder built with other settings is refused.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm.auto import tqdm

from .. import fileio
from ..config import MappingConfig
from ..data.dataset import derive_seed, garment_seed, open_dataset
from ..garments import CATEGORIES, build_garment
from ..garments.captions import CAPTIONS_VERSION
from ..garments.params import check_category
from ..geometry.mesh import sample_surface, to_network_mesh
from ..paths import cache_dir
from ..texture.generators import get_generator
from .map_net import latent_identity
from .embedders.renders import random_view, render_maps

#: The paper's template prompt and its words (§3.2).
TEMPLATE = "a garment made of {material}, with {color} colors"
TEMPLATE_MATERIALS = ("silk", "cotton", "wool", "leather")
TEMPLATE_COLORS = ("vibrant", "dull", "bright", "shiny", "matte")
#: Colour names (matplotlib XKCD/CSS4) the procedural generator gets for each colour word (module docstring).
PALETTES = {
    "vibrant": ("red", "orange", "magenta", "turquoise", "royal blue", "lime green", "purple", "hot pink"),
    "dull": ("grey", "beige", "taupe", "olive", "khaki", "slate grey", "dusty rose", "brown"),
    "bright": ("yellow", "sky blue", "pink", "light green", "orange", "white", "aqua", "lavender"),
    "shiny": ("gold", "silver", "crimson", "emerald", "navy blue", "black", "teal", "burgundy"),
    "matte": ("charcoal", "navy", "maroon", "forest green", "cream", "black", "mustard", "sage"),
}
FORMAT = "wordrobe_lite.mapping_pairs"
VERSION = 1
#: `MappingConfig` fields the renders depend on (a pairs folder is refused when they differ).
RENDER_FIELDS = ("categories", "garments_per_category", "test_garments_per_category", "test_fraction",
                 "views_per_garment", "image_size", "tight_share", "surface_points", "caption_variants",
                 "texture_backend")


# --------------------------------------------------------------------------------------------- template prompt
def template_prompt(rng: np.random.Generator) -> tuple[str, str]:
    """(the template prompt, the prompt the procedural generator gets) for one render (module docstring)."""
    material = str(rng.choice(TEMPLATE_MATERIALS))
    color = str(rng.choice(TEMPLATE_COLORS))
    template = TEMPLATE.format(material=material, color=color)
    return template, f"{template}, in {rng.choice(PALETTES[color])}"


def texture_generator(backend: str = "procedural"):
    """The texture generator of the renders: procedural (shaded, on white) or the depth ControlNet."""
    if backend == "procedural":
        return get_generator("procedural", shaded=True, background=(255, 255, 255))
    return get_generator("controlnet")


def textured_render(mesh, template: str, prompt: str, view: dict, size: int, seed: int, generator,
                    backend: str = "procedural") -> np.ndarray:
    """A (size, size, 3) uint8 render of ``mesh`` from ``view``, textured by ``generator``, on white.

    The procedural generator gets ``prompt`` (template + palette colour) and works at ``size``; ControlNet gets the
    template itself at 512 pixels, and the result is downsampled.
    """
    work = size if backend == "procedural" else max(size, 512)
    maps = render_maps(mesh, size=work, **view)
    text = prompt if backend == "procedural" else template
    res = generator.generate(maps.depth01(), maps.mask, text, int(seed), surface=maps.positions,
                             normals=maps.normals)
    img = np.array(res.image, dtype=np.uint8)[..., :3]
    img[~maps.mask] = 255
    if work != size:
        img = np.asarray(Image.fromarray(img).resize((size, size), Image.LANCZOS))
    return img


# ----------------------------------------------------------------------------------------------- garments
@dataclass(frozen=True)
class GarmentRef:
    """One garment of the pairs: ``id``, ``category``, ``seed``, ``test`` (held out) and where it comes from."""

    id: str
    category: str
    seed: int
    test: bool
    entry: dict | None = None     # the dataset entry, for garments of a dataset folder

    def load(self, dataset=None):
        """(mesh in canonical metres, captions, params) of this garment (``dataset``: the opened dataset folder of
        a dataset garment)."""
        if self.entry is None:
            g = build_garment(self.category, self.seed)
            return g.mesh, list(g.captions), dict(g.params)
        return dataset.mesh(self.entry), list(self.entry.get("captions") or []), dict(self.entry.get("params") or {})


def categories_of(config: MappingConfig) -> list[str]:
    """``config.categories`` or all 19, validated."""
    cats = list(config.categories) or list(CATEGORIES)
    for c in cats:
        check_category(c)
    return cats


def procedural_garments(config: MappingConfig, seed: int) -> dict[str, list[GarmentRef]]:
    """The procedural garments of each category (module docstring): training ones first, then held-out ones."""
    out = {}
    n_train, n_test = int(config.garments_per_category), int(config.test_garments_per_category)
    for c in categories_of(config):
        out[c] = [GarmentRef(f"{c}_{i:04d}", c, garment_seed(seed, c, i), i >= n_train)
                  for i in range(n_train + n_test)]
    return out


def dataset_garments(data_dir, config: MappingConfig, seed: int) -> dict[str, list[GarmentRef]]:
    """Every garment of a dataset folder by category (all its categories: ``config.categories`` only chooses the
    procedural garments), ``test_fraction`` of each category held out (chosen by a hash of ``(seed, id)``, at least
    one where a category has two or more)."""
    ds = open_dataset(data_dir)
    out: dict[str, list[GarmentRef]] = {}
    for c in ds.categories:
        entries = sorted(ds.select(categories=[c]), key=lambda e: e["id"])
        n = len(entries)
        n_test = int(round(n * float(config.test_fraction)))
        if config.test_fraction > 0 and n >= 2:
            n_test = min(max(n_test, 1), n - 1)
        held = {e["id"] for e in sorted(entries, key=lambda e: derive_seed(int(seed), "mapping-split", e["id"]))[:n_test]}
        out[c] = [GarmentRef(e["id"], c, int(e["seed"]) if e.get("seed") is not None
                             else derive_seed("mapping-import", e["id"]), e["id"] in held, e) for e in entries]
    if not out:
        raise ValueError(f"{data_dir} holds no garments")
    return out


# ------------------------------------------------------------------------------------------------ renders
def render_settings(config: MappingConfig, seed: int, data_dir=None) -> dict:
    """What the renders depend on (stored in ``pairs.json``)."""
    d = config.to_dict()
    settings = {"seed": int(seed), **{k: d[k] for k in RENDER_FIELDS}, "captions": CAPTIONS_VERSION}
    if data_dir is None:
        settings["source"] = "procedural"
    else:
        index = Path(data_dir) / "index.json"
        if not index.is_file():
            raise FileNotFoundError(f"{index} not found: {data_dir} is not a wordrobe dataset (make one with "
                                    "`wordrobe data make`)")
        settings["source"] = {"dataset": str(Path(data_dir).resolve()),
                              "index_sha256": hashlib.sha256(index.read_bytes()).hexdigest()[:16]}
    return settings


def default_pairs_dir(config: MappingConfig, seed: int, data_dir=None) -> Path:
    """``$WORDROBE_CACHE/mapping_pairs/<digest of the render settings>``."""
    key = hashlib.sha256(json.dumps(render_settings(config, seed, data_dir), sort_keys=True).encode()).hexdigest()
    return cache_dir("mapping_pairs", key[:12])


def render_shard(path, refs: list[GarmentRef], config: MappingConfig, data_dir=None, generator=None,
                 progress=None) -> Path:
    """Render one category's garments (``refs``) and write ``renders/<category>.npz`` atomically."""
    generator = generator or texture_generator(config.texture_backend)
    dataset = open_dataset(data_dir) if data_dir is not None else None
    V, C = int(config.views_per_garment), int(config.caption_variants)
    cols = {k: [] for k in ("images", "templates", "prompts", "views", "captions", "params", "points")}
    for ref in refs:
        mesh, captions, params = ref.load(dataset)
        if not captions:
            captions = [ref.category.replace("_", " ")]
        cols["captions"].append([captions[k % len(captions)] for k in range(C)])
        cols["params"].append(json.dumps(params, sort_keys=True))
        pts, _ = sample_surface(to_network_mesh(mesh), int(config.surface_points), np.random.default_rng([ref.seed, 0x9F]))
        cols["points"].append(pts.astype(np.float32))
        imgs, temps, prompts, views = [], [], [], []
        for v in range(V):
            rng = np.random.default_rng([ref.seed, 0x3A9, v])
            view = random_view(rng, "photo", config.tight_share)   # a random rotation of the garment (§3.2)
            template, prompt = template_prompt(rng)
            imgs.append(textured_render(mesh, template, prompt, view, int(config.image_size), int(rng.integers(2**31)),
                                        generator, config.texture_backend))
            temps.append(template)
            prompts.append(prompt)
            views.append([view["azimuth"], view["elevation"], view["roll"]])
        cols["images"].append(np.stack(imgs))
        cols["templates"].append(temps)
        cols["prompts"].append(prompts)
        cols["views"].append(views)
        if progress is not None:
            progress.update(1)
    return fileio.write_npz(path, {
        "ids": np.asarray([r.id for r in refs], dtype=str), "seeds": np.asarray([r.seed for r in refs], np.int64),
        "test": np.asarray([r.test for r in refs], bool), "images": np.stack(cols["images"]).astype(np.uint8),
        "templates": np.asarray(cols["templates"], dtype=str), "prompts": np.asarray(cols["prompts"], dtype=str),
        "views": np.asarray(cols["views"], np.float32), "captions": np.asarray(cols["captions"], dtype=str),
        "params": np.asarray(cols["params"], dtype=str), "points": np.stack(cols["points"])})


def build_renders(pairs_dir, config: MappingConfig, seed: int, data_dir=None, progress: bool = False,
                  generator=None, on_shard=None) -> list[Path]:
    """The render shards of every category in ``pairs_dir``: existing ones are reused, missing ones rendered.

    ``on_shard(path)`` is called after each newly written shard.  A folder built with other settings is refused.
    """
    pairs_dir = Path(pairs_dir)
    settings = render_settings(config, seed, data_dir)
    manifest = pairs_dir / "pairs.json"
    if manifest.is_file():
        saved = fileio.read_json(manifest)
        if saved.get("format") != FORMAT or saved.get("settings") != settings:
            diff = sorted(k for k in settings if (saved.get("settings") or {}).get(k) != settings[k])
            raise ValueError(f"{pairs_dir} holds mapping pairs rendered with other settings (they differ in {diff}); "
                             "use another --pairs folder or delete it")
    else:
        fileio.write_json(manifest, {"format": FORMAT, "version": VERSION, "settings": settings})
    garments = dataset_garments(data_dir, config, seed) if data_dir is not None else procedural_garments(config, seed)
    paths = {c: pairs_dir / "renders" / f"{c}.npz" for c in garments}
    todo = [c for c in garments if not paths[c].is_file()]
    if todo:
        generator = generator or texture_generator(config.texture_backend)
        with tqdm(total=sum(len(garments[c]) for c in todo), desc="rendering mapping pairs", unit="garment",
                  disable=not progress) as bar:
            for c in todo:
                render_shard(paths[c], garments[c], config, data_dir, generator, bar)
                if on_shard is not None:
                    on_shard(paths[c])
    return [paths[c] for c in garments]


# ---------------------------------------------------------------------------------------------- embedding
def embedded_key(embedder, latent: dict, latent_samples: int = 1) -> str:
    """The folder name of the embeddings and latents of one (embedder, latent model, latent_samples) triple."""
    e = embedder.identity()
    safe = "".join(ch if ch.isalnum() or ch in ".-" else "_" for ch in f"{e['name']}-{e['version']}")
    return f"{safe}{'-c' if e['centred'] else ''}-{latent['digest']}-k{int(latent_samples)}"


def garment_latents(space, points: np.ndarray, samples: int = 1, batch_size: int = 16) -> np.ndarray:
    """φ (G, L): the mean of the encoder's latents of ``samples`` disjoint sets of ``n_points`` of each garment's
    stored surface points (G, P, 3).  The encoder is sensitive to which points it sees (for the shipped model the
    spread between point sets of one garment is most of the spread between garments), so one set gives a noisy
    target; averaging k sets divides that noise variance by k."""
    n, k = int(space.config.n_points), int(samples)
    if n * k > points.shape[1]:
        raise ValueError(f"the latent model encodes {n} points per garment, {k} point sets need {n * k} but the pairs "
                         f"store {points.shape[1]}; rebuild them with MappingConfig.surface_points >= {n * k}")
    G = len(points)
    return np.mean([np.concatenate([space.encode_points(points[i:i + batch_size, j * n:(j + 1) * n])
                                    for i in range(0, G, batch_size)]) for j in range(k)], axis=0)


def embed_shard(render_path, out_path, embedder, space, latent_samples: int = 1) -> Path:
    """ψ (image embeddings), caption embeddings and φ (`garment_latents`) of one render shard, written atomically."""
    with np.load(render_path, allow_pickle=False) as z:
        images, captions, points = z["images"], z["captions"], z["points"]
    G, V = images.shape[:2]
    phi = garment_latents(space, points, latent_samples)
    psi = embedder.embed_image(list(images.reshape(G * V, *images.shape[2:]))).numpy().reshape(G, V, -1)
    text = embedder.embed_text([str(c) for c in captions.reshape(-1)]).numpy().reshape(G, captions.shape[1], -1)
    return fileio.write_npz(out_path, {"psi": psi.astype(np.float32), "text": text.astype(np.float32),
                                       "phi": phi.astype(np.float32)})


@dataclass
class Pairs:
    """The pairs of every garment: ``phi`` (G, L) latents, ``psi`` (G, V, D) render embeddings, ``text`` (G, C, D)
    caption embeddings, ``category`` (G,) index into ``categories``, ``test`` (G,) held out, ``ids``, ``captions``
    (G, C), ``templates`` (G, V), ``params`` (G,) dicts, and ``info`` (settings, identities, folder)."""

    phi: np.ndarray
    psi: np.ndarray
    text: np.ndarray
    category: np.ndarray
    test: np.ndarray
    ids: np.ndarray
    captions: np.ndarray
    templates: np.ndarray
    params: list
    categories: list
    info: dict

    def __len__(self) -> int:
        return int(len(self.phi))

    def select(self, mask) -> "Pairs":
        m = np.asarray(mask)
        idx = np.nonzero(m)[0] if m.dtype == bool else m
        return Pairs(self.phi[idx], self.psi[idx], self.text[idx], self.category[idx], self.test[idx], self.ids[idx],
                     self.captions[idx], self.templates[idx], [self.params[i] for i in idx], self.categories, self.info)

    def train(self) -> "Pairs":
        return self.select(~self.test)

    def held_out(self) -> "Pairs":
        return self.select(self.test)


def build_pairs(pairs_dir, config: MappingConfig, seed: int, embedder, space, data_dir=None,
                progress: bool = False, generator=None, on_shard=None) -> Pairs:
    """All pairs (module docstring): renders built or reused, then embedded and encoded (or reused)."""
    pairs_dir = Path(pairs_dir)
    renders = build_renders(pairs_dir, config, seed, data_dir, progress, generator, on_shard)
    latent = latent_identity(space)
    n_sets = int(config.latent_samples)
    folder = pairs_dir / "embedded" / embedded_key(embedder, latent, n_sets)
    if not (folder / "embedded.json").is_file():
        fileio.write_json(folder / "embedded.json", {"embedder": embedder.identity(), "latent": latent,
                                                     "latent_samples": n_sets})
    todo = [p for p in renders if not (folder / p.name).is_file()]
    for p in tqdm(todo, desc="embedding and encoding pairs", unit="category", disable=not progress or not todo):
        embed_shard(p, folder / p.name, embedder, space, n_sets)
        if on_shard is not None:
            on_shard(folder / p.name)
    cols = {k: [] for k in ("phi", "psi", "text", "category", "test", "ids", "captions", "templates", "params")}
    cats = [p.stem for p in renders]
    for ci, p in enumerate(renders):
        with np.load(p, allow_pickle=False) as r, np.load(folder / p.name, allow_pickle=False) as e:
            for k in ("phi", "psi", "text"):
                cols[k].append(e[k])
            for k in ("test", "ids", "captions", "templates"):
                cols[k].append(r[k])
            cols["params"] += [json.loads(s) for s in r["params"]]
            cols["category"].append(np.full(len(r["ids"]), ci, np.int64))
    info = {"dir": str(pairs_dir), "settings": render_settings(config, seed, data_dir), "key": folder.name,
            "embedder": embedder.identity(), "latent": latent, "latent_samples": n_sets}
    arrays = {k: np.concatenate(v) for k, v in cols.items() if k != "params"}
    return Pairs(**arrays, params=cols["params"], categories=cats, info=info)
