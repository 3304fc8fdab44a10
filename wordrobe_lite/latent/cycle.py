"""Teaching the encoder to invert the decoders beyond the training garments (the cycle stage, notebook 01).

Why: on garments of unseen categories the code the encoder gives can be far from the best one the decoders can
represent (`latent.fit` finds codes twice as close).  The diagnosis (results/latent_diagnosis.md, "Why do unseen categories fail?")
showed that this is not a gap between real and decoded surfaces: fed the *decoders' own* surface of a fitted
code, the encoder again returns a code as poor as its first one.  The fitted codes of unseen compositions (a dress
with sleeves, a jumpsuit) lie 1.5-2.3 standard deviations out, where no training code is: an encoder trained on 312
garments only ever learned to answer inside their cloud.

What: with the decoders frozen, codes are drawn beyond the training garments (`synthesise`, as
``CycleConfig.sampling`` says: analogies ``z_i + z_j - z_k`` of training codes, `analogy_codes`; one part moved onto
or off a garment, `part_analogy_codes`; or the training codes' Gaussian at temperatures up to ``t_max``), each is
decoded to points on its surface (`fit.projected_points`, no meshing), and the encoder alone is fine-tuned
(`refine_encoder`) on two terms of the training's L_dist:

* a decoded surface, encoded, must decode to the same UDF as the code that made it (the frozen decoders under that
  code are the teacher, at queries near the surface and uniform in the cube), and
* every training garment, encoded, must still decode to its exact UDF (its stored ground-truth queries).

With ``CycleConfig.twins`` the training garments' *part twins* join the second term
(`wordrobe_lite.data.dataset.make_twins`, built into ``out/twins``): each training jacket rebuilt with a hood,
each hooded jacket without it, each tee without sleeves and so on, design and folds shared, so the only
difference within a pair is the part, and a share of each paired garment's queries lies where its twin differs
(`twin_contrast`).  The encoder without them read a hood from the jacket around it (a fresh hoodless jacket
decoded a hood region within one voxel of the surface, a hooded jacket with its hood points removed kept its
hood); matched pairs leave the part's own points as the only evidence (the idea of counterfactually augmented
data, Kaushik et al., ICLR 2020).  The twins are ground truth, not decoded surfaces, and stay within the seen
categories.

Matching UDFs rather than codes matters: many codes decode nearly the same surface, and regressing the codes
themselves gave blurred UDFs that MeshUDF tears apart (measured in the diagnosis).  This is the encoder-inversion
idea of GAN inversion (e.g. Zhu et al., "In-Domain GAN Inversion", ECCV 2020: an encoder trained on the generator's
own samples, judged in the generator's output space), applied to WordRobe's frozen UDF decoders.  The training
codes move, so the model file gets the new latent statistics (and a mapping must be trained for it again).

    >>> from wordrobe_lite.latent.cycle import refine_encoder
    >>> refine_encoder("runs/latent_default", "data/default32", "runs/latent_default/cycle")

writes ``checkpoint.pt`` (resumable: the interrupted fine-tuning continues exactly), ``pairs.npz`` (the synthetic
pairs, cached) and ``model.pt`` (a model file `LatentSpace.load` reads) into the output folder.
"""
from __future__ import annotations

import hashlib
import io
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from .. import fileio, runs
from ..config import CycleConfig
from ..data.dataset import make_twins, open_dataset
from ..garments.params import part_pairs
from ..geometry.mesh import to_network_mesh
from ..geometry.udf import unsigned_distance
from ..runs import CHECKPOINT
from .checkpoint import ASSET_FORMAT, ASSET_VERSION, export_asset, read_model
from .edit import covariance_eigen
from .fit import projected_points
from .losses import dist_loss
from .models import DGCNNEncoder, logits_to_udf
from .space import LatentSpace

CYCLE_FORMAT = "wordrobe_lite.latent_cycle"
CYCLE_VERSION = 1
COMMAND = "wordrobe train cycle"
PAIRS = "pairs.npz"
MODEL = "model.pt"
TWINS = "twins"  # the part twins' dataset (CycleConfig.twins), inside the output folder
#: `twin_contrast`: candidates lie on a garment's surface (fine queries with a UDF below CONTRAST_NEAR), and those
#: farther than CONTRAST_GAP from its twin (network units; 1.3 voxels at 128^3) are the part the twin lacks.
CONTRAST_NEAR, CONTRAST_GAP = 0.01, 0.02
#: A pair differing in fewer points than this (a waistband's few millimetres of relief) gets no contrast set.
CONTRAST_MIN = 256
#: Uniform candidates per synthetic code for `projected_points` (``n``; it keeps up to n/2 near the surface): 8192
#: leaves ~1000-4000 points on a garment-sized surface.
CANDIDATES = 8192
#: Fine-tuning progress is saved every this many steps.
SAVE_EVERY = 250


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def sample_codes(space, n: int, rng: np.random.Generator, t_min: float, t_max: float) -> tuple:
    """``n`` codes from the training codes' Gaussian, each at its own temperature ``T ~ U(t_min, t_max)``:
    ``(codes (n, L), temperatures (n,))``."""
    w, v = covariance_eigen(space.latent_cov)
    half = v * np.sqrt(np.clip(w, 0.0, None))
    t = rng.uniform(float(t_min), float(t_max), size=int(n))
    eps = rng.standard_normal((int(n), len(w)))
    return space.latent_mean + t[:, None] * (eps @ half.T), t


def analogy_codes(train_codes: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` codes ``z_i + (z_j - z_k)`` of three different training garments: garment i changed the way k becomes
    j (a tee minus a sleeveless tee added to a sleeveless dress asks for a dress with sleeves).  Such codes lie
    sqrt(3) standard deviations out, where the fitted codes of unseen categories are."""
    c = np.asarray(train_codes, dtype=np.float64)
    if len(c) < 3:
        raise ValueError(f"analogy codes need at least 3 training codes, got {len(c)}")
    idx = np.stack([rng.choice(len(c), 3, replace=False) for _ in range(int(n))])
    return c[idx[:, 0]] + c[idx[:, 1]] - c[idx[:, 2]]


def part_analogy_codes(train_codes: np.ndarray, categories, n: int, rng: np.random.Generator,
                       delta: str = "pair") -> np.ndarray:
    """``n`` codes that move one part onto or off another garment: ``z_base + (z_with - z_without)`` for a garment
    of a `part_pairs` category with the part and one without it (``jacket_hood - jacket``: a hood), added to a garment
    whose category lacks the part or, with even odds, subtracted from one whose category has it (``tee_sleeveless -
    tee`` subtracted from a sleeveless dress asks for a dress with sleeves).  ``delta="category"`` moves the
    difference of the two categories' mean codes instead of two garments' (the part alone, without the two
    garments' other differences).  Plain `analogy_codes` find such triples rarely (a random difference of two
    garments changes everything at once); compositions of parts are what the unseen categories are (WordRobe's
    split of Korosteleva & Lee 2021)."""
    if delta not in ("pair", "category"):
        raise ValueError(f"delta must be 'pair' or 'category', got {delta!r}")
    c = np.asarray(train_codes, dtype=np.float64)
    cats = np.asarray([str(x) for x in categories])
    if len(cats) != len(c):
        raise ValueError(f"part analogies need one category per training code, got {len(cats)} for {len(c)}")
    pairs = part_pairs(cats)
    if not pairs:
        raise ValueError("part analogies need two training categories that differ by one part in their names (e.g. "
                         "'jacket' and 'jacket_hood'); use CycleConfig.sampling='analogy'")
    has_part = {part: np.asarray([part in x.split("_") for x in cats]) for _, _, part in pairs}
    idx = np.arange(len(c))
    out = np.empty((int(n), c.shape[1]))
    for i in range(int(n)):
        without, with_, part = pairs[rng.integers(len(pairs))]
        a = rng.choice(np.flatnonzero(cats == with_))
        b = rng.choice(np.flatnonzero(cats == without))
        d = c[cats == with_].mean(0) - c[cats == without].mean(0) if delta == "category" else c[a] - c[b]
        sign = 1.0 if rng.random() < 0.5 else -1.0
        has = has_part[part]
        others = (idx != a) & (idx != b)
        base = np.flatnonzero((has if sign < 0 else ~has) & others)
        if not len(base):  # every other garment has (or lacks) the part: move it the other way
            sign = -sign
            base = np.flatnonzero((has if sign < 0 else ~has) & others)
        if not len(base):
            raise ValueError("part analogies need training garments besides the two that give the part; use "
                             "CycleConfig.sampling='analogy' on so few garments")
        out[i] = c[rng.choice(base)] + sign * d
    return out


def synthesise(space, config: CycleConfig, seed: int = 0, progress: bool = False, train_codes=None,
               train_categories=None) -> dict:
    """Synthetic pairs ``{"z": (S, L), "points": (S, sets, N, 3) float32, "t": (S,), "tried": int}``: codes drawn
    as ``config.sampling`` says (`sample_codes` at temperature ``t``; `analogy_codes` of ``train_codes``, ``t`` =
    0; "parts": half of them `part_analogy_codes` of ``train_codes`` and their ``train_categories``; "mixed":
    Gaussian or analogy with even odds) and ``config.sets`` point sets of ``N = n_points`` each on
    their decoded surfaces.  A code whose surface yields fewer than N/2 points (an almost empty decoding) is
    skipped and another drawn.  Same space, config, codes and seed: same pairs."""
    n_pts = int(space.config.n_points)
    rng = np.random.default_rng([int(seed), 77])
    zs, pts, ts, tried = [], [], [], 0
    bar = None
    if progress:
        bar = tqdm(total=int(config.samples), desc="decoding synthetic garments", unit="garment")
    try:
        while len(zs) < int(config.samples):
            tried += 1
            if tried > 10 * int(config.samples) + 100:
                raise RuntimeError(f"only {len(zs)} of {tried} sampled codes decode a surface: the model decodes "
                                   "almost nothing; lower CycleConfig.t_max or train the latent space longer")
            if config.sampling == "parts" and rng.random() < 0.5:
                if train_codes is None or train_categories is None:
                    raise ValueError("CycleConfig.sampling = 'parts' needs the training codes and their categories")
                z, t = part_analogy_codes(train_codes, train_categories, 1, rng, config.part_delta), np.zeros(1)
            elif config.sampling in ("analogy", "parts") or (config.sampling == "mixed" and rng.random() < 0.5):
                if train_codes is None:
                    raise ValueError(f"CycleConfig.sampling = {config.sampling!r} needs the training codes")
                z, t = analogy_codes(train_codes, 1, rng), np.zeros(1)
            else:
                z, t = sample_codes(space, 1, rng, config.t_min, config.t_max)
            p = projected_points(space, z[0], n=CANDIDATES, seed=int(rng.integers(1 << 31)))
            if len(p) < n_pts // 2:
                continue
            sets = np.stack([p[rng.choice(len(p), n_pts, replace=len(p) < n_pts)] for _ in range(int(config.sets))])
            zs.append(z[0])
            pts.append(sets.astype(np.float32))
            ts.append(float(t[0]))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return {"z": np.asarray(zs, dtype=np.float32), "points": np.asarray(pts, dtype=np.float32),
            "t": np.asarray(ts, dtype=np.float32), "tried": int(tried)}


def _training_garments(data_dir, ids) -> dict:
    """The stored encoder point clouds ``(G, P, 3)`` and fine ground-truth queries / UDFs (lists of ``(Q_g, 3)`` /
    ``(Q_g,)``) of the training garments ``ids`` (network units)."""
    ds = open_dataset(data_dir)
    have = {e["id"]: e for e in ds.entries}
    missing = [i for i in ids if i not in have]
    if missing:
        raise ValueError(f"{data_dir} lacks {len(missing)} of the model's {len(ids)} training garments (e.g. "
                         f"{missing[0]}): pass the dataset the model was trained on")
    points, queries, udf = [], [], []
    for i in ids:
        a = ds.arrays(have[i])
        points.append(a["points"].astype(np.float32))
        queries.append(a["fine_queries"].astype(np.float32))
        udf.append(a["fine_udf"].astype(np.float32))
    return {"points": np.stack(points), "queries": queries, "udf": udf,
            "categories": [str(have[i]["category"]) for i in ids]}


def twin_contrast(data_dir, ids, twins, near: float = CONTRAST_NEAR, gap: float = CONTRAST_GAP) -> dict:
    """Queries where a garment and its part twin differ: ``{garment index: (queries (M, 3), exact UDF (M,))}``.

    Indices are those of the cycle stage's garments: ``ids`` (the model's training garments, in order) followed by
    the ``twins`` dataset's entries.  For each pair, the points on one garment's surface (its stored surface samples
    and its fine queries with a UDF below ``near``) that lie farther than ``gap`` from the other (network units)
    are the part the other lacks; they are stored for the other with their exact UDF to it, so that a hoodless
    jacket is shown, at the hood of its twin, how far it is from a hood.
    """
    src = open_dataset(data_dir)
    index = {g: i for i, g in enumerate(ids)}
    out = {}
    for j, e in enumerate(twins.entries):
        if e.get("twin_of") not in index:
            continue
        pair = ((index[e["twin_of"]], src, src.entry(e["twin_of"])), (len(ids) + j, twins, e))
        for (i, ds_a, a), (_, ds_b, b) in (pair, pair[::-1]):  # b's part that a lacks, stored for a
            arr = ds_b.arrays(b)
            cand = np.concatenate([arr["points"], arr["fine_queries"][arr["fine_udf"] < near]]).astype(np.float64)
            d = unsigned_distance(to_network_mesh(ds_a.mesh(a)), cand)[0]
            keep = d > gap
            if keep.sum() >= CONTRAST_MIN:
                out[i] = (cand[keep].astype(np.float32), d[keep].astype(np.float32))
    return out


def _garment_queries(real: dict, contrast: dict, g: int, nq: int, nc: int, rng: np.random.Generator):
    """``nq`` training queries and exact UDFs of garment ``g``: ``nc`` of them from its twin contrast set, if any."""
    k = nc if g in contrast else 0
    i = rng.integers(0, len(real["queries"][g]), nq - k)
    q, u = real["queries"][g][i], real["udf"][g][i]
    if k:
        cq, cu = contrast[g]
        j = rng.integers(0, len(cq), k)
        q, u = np.concatenate([q, cq[j]]), np.concatenate([u, cu[j]])
    return q, u


def synthetic_queries(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` queries per decoded surface ``(B, P, 3)``: half near its points (Gaussian offsets of sigma 0.003 /
    0.01 / 0.05, the training ground truth's scales), half uniform in the cube: ``(B, n, 3)`` float32."""
    b, half = points.shape[0], int(n) // 2
    idx = rng.integers(0, points.shape[1], (b, half))
    near = np.take_along_axis(points, idx[..., None], 1)
    near = near + rng.standard_normal(near.shape) * rng.choice([0.003, 0.01, 0.05], size=(b, half, 1))
    uni = rng.uniform(-1.0, 1.0, (b, int(n) - half, 3))
    return np.concatenate([near, uni], 1).astype(np.float32)


def cycle_error(space, codes, points, n_queries: int = 2048, seed: int = 0) -> float:
    """How well the encoder inverts the decoders on decoded surfaces: the mean absolute difference (network units)
    between the UDF decoded from the code of each point set ``points (B, N, 3)`` and the UDF of the code that made
    it (``codes (B, L)``), at `synthetic_queries` (seeded).  0 for a perfect inversion."""
    rng = np.random.default_rng([int(seed), 80])
    pts = np.asarray(points, dtype=np.float32)
    q = torch.from_numpy(synthetic_queries(pts, n_queries, rng))
    net, clip = space.model, float(space.model.udf_clip)
    with torch.no_grad():
        z_enc = torch.as_tensor(space.encode_points(pts), dtype=torch.float32)
        z_ref = torch.as_tensor(np.asarray(codes), dtype=torch.float32)
        u_enc = logits_to_udf(net.logits(z_enc, q, space.level), clip)
        u_ref = logits_to_udf(net.logits(z_ref, q, space.level), clip)
    return float((u_enc - u_ref).abs().mean())


def _codes(encoder, real: np.ndarray, n_pts: int, seed: int):
    """The training garments' codes ``(G, L)`` (torch), one seeded point set each."""
    rng = np.random.default_rng([int(seed), 78])
    sets = np.stack([r[rng.choice(len(r), n_pts, replace=False)] for r in real])
    with torch.no_grad():
        return torch.cat([encoder(torch.from_numpy(sets[i:i + 16])) for i in range(0, len(sets), 16)]).float()


def _latent_stats(encoder, real: np.ndarray, n_pts: int, seed: int) -> dict:
    """Mean and covariance of the training garments' codes (one seeded point set each)."""
    z = _codes(encoder, real, n_pts, seed)
    return {"mean": z.mean(0), "cov": torch.cov(z.t()), "n": len(z)}


def _add_head(net, latent_config, width: int, seed: int) -> None:
    """Replace ``net``'s encoder by the same encoder with a residual MLP head of ``width`` (`models.DGCNNEncoder`;
    seeded): its last layer is zero, so the codes are unchanged until the head is trained."""
    old = net.encoder
    torch.manual_seed(int(seed))
    new = DGCNNEncoder(int(latent_config.latent_dim), int(latent_config.k), tuple(latent_config.encoder_widths),
                       bool(latent_config.latent_norm), int(width))
    missing, unexpected = new.load_state_dict(old.state_dict(), strict=False)
    assert not unexpected and all(k.startswith(("head_in.", "head_out.")) for k in missing), (missing, unexpected)
    net.encoder = new.to(next(old.parameters()).device)


def refine_encoder(model, data_dir, out, config: CycleConfig | None = None, seed: int = 0, resume: bool = True,
                   progress: bool = True) -> Path:
    """Fine-tune the encoder of ``model`` (a run folder or model file, e.g. the shipped asset) as the module
    docstring says, on the training garments of ``data_dir``; writes ``out/model.pt`` and returns its path.

    An existing ``out`` continues where it stopped (same model, config and seed, else a ValueError says what
    differs); a finished one only re-exports.  Deterministic for a given model, config and seed.
    """

    config = config or CycleConfig.default()
    out = Path(out)
    model_path = Path(model)
    if not model_path.exists():
        raise FileNotFoundError(f"model {model} not found: pass a run folder of `wordrobe train latent` or a model file")
    if model_path.is_dir() or model_path.name == CHECKPOINT:  # a training run: start from its model file
        out.mkdir(parents=True, exist_ok=True)
        model_path = export_asset(model_path if model_path.is_dir() else model_path.parent, out / "base_model.pt")
    base_sha = _sha(model_path)
    space = LatentSpace.load(model_path)
    base = read_model(model_path)
    ids = list(base.get("train_ids") or base.get("data", {}).get("ids") or [])
    if not ids:
        raise ValueError(f"{model} does not list its training garments; export it with this wordrobe_lite version")
    ckpt = runs.open_run(out, CYCLE_FORMAT, CYCLE_VERSION, "cycle", COMMAND, resume, missing_ok=True,
                         weights_only=False)
    if ckpt is not None:  # a checkpoint older than a config field resumes with that field's default
        saved = CycleConfig.from_dict(ckpt.get("config") or {}, strict=False).to_dict()
        runs.check_resume(out, dict(ckpt, config=saved), config.to_dict(), seed,
                          base_model=(ckpt.get("base_sha256"), base_sha))
    out.mkdir(parents=True, exist_ok=True)

    # -- synthetic pairs (cached) ------------------------------------------------------------------------
    pairs_path = out / PAIRS
    key = f"{base_sha}:{config.samples}:{config.sets}:{config.t_min}:{config.t_max}:{seed}"
    if config.sampling != "gaussian":
        key += f":{config.sampling}"
    if config.sampling == "parts" and config.part_delta != "pair":
        key += f":{config.part_delta}"
    real = _training_garments(data_dir, ids)
    contrast = {}  # garment index -> (queries, exact UDF) on its twin's part (twin_contrast)
    n_train = len(real["points"])  # the model's own training garments (the latent statistics describe them)
    if config.twins:  # their part twins join the training-garment term (not the synthetic codes)
        tw = make_twins(data_dir, out / TWINS, ids=ids, progress=progress)
        extra = _training_garments(tw.root, [e["id"] for e in tw.entries])
        real = {"points": np.concatenate([real["points"], extra["points"]]),
                **{k: real[k] + extra[k] for k in ("queries", "udf", "categories")}}
        contrast = twin_contrast(data_dir, ids, tw) if float(config.contrast) > 0 else {}
    n_pts = int(space.config.n_points)
    pairs = None
    if pairs_path.is_file():
        with np.load(pairs_path) as f:
            if str(f["key"]) == key:
                pairs = {k: f[k] for k in ("z", "points", "t")}
    if pairs is None:
        train_codes = _codes(space.model.encoder.eval(), real["points"][:n_train], n_pts, seed).numpy()  # the base's
        pairs = synthesise(space, config, seed, progress, train_codes, real["categories"][:n_train])
        buf = io.BytesIO()
        np.savez(buf, key=np.array(key), **{k: pairs[k] for k in ("z", "points", "t")})
        fileio.atomic_write_bytes(pairs_path, buf.getvalue())

    # -- fine-tuning ---------------------------------------------------------------------------------------
    net = space.model
    if int(config.head) and net.encoder.head_in is None:
        _add_head(net, space.config, int(config.head), seed)
    net.eval()  # BatchNorm keeps its running statistics: only the encoder's weights move
    for p in net.parameters():
        p.requires_grad_(False)
    enc = net.encoder
    for p in enc.parameters():
        p.requires_grad_(True)
    clip = float(net.udf_clip)
    nq = int(config.queries)
    zs, ps = torch.from_numpy(pairs["z"]), pairs["points"]
    opt = torch.optim.Adam(enc.parameters(), lr=float(config.lr))
    step0, history = 0, []
    rng = np.random.default_rng([int(seed), 79])
    if ckpt is not None:
        enc.load_state_dict(ckpt["encoder"])
        opt.load_state_dict(ckpt["optimizer"])
        step0, history = int(ckpt["step"]), list(ckpt["history"])
        rng.bit_generator.state = ckpt["rng"]
    steps, b = int(config.steps), int(config.batch_size)
    nc = int(round(nq * float(config.contrast)))
    n_real = len(real["points"])
    if n_real < b:
        raise ValueError(f"the model has {n_real} training garments, fewer than CycleConfig.batch_size = {b}")
    bar = None
    if progress:
        bar = tqdm(total=steps, initial=step0, desc="encoder cycle", unit="step")

    def save(step: int) -> None:
        runs.save_checkpoint(out, {"format": CYCLE_FORMAT, "version": CYCLE_VERSION, "base_sha256": base_sha,
                                   "config": config.to_dict(), "seed": int(seed), "encoder": enc.state_dict(),
                                   "optimizer": opt.state_dict(), "step": step, "history": history,
                                   "rng": rng.bit_generator.state})

    try:
        for step in range(step0, steps):
            lr = runs.learning_rate(step, config.lr, steps, int(config.warmup), overlap=True)
            for g in opt.param_groups:
                g["lr"] = lr
            # training garments: their point sets and exact-UDF queries
            gi = rng.choice(n_real, b, replace=False)
            pr = np.stack([real["points"][g][rng.choice(real["points"].shape[1], n_pts, replace=False)] for g in gi])
            qr, ur = zip(*(_garment_queries(real, contrast, g, nq, nc, rng) for g in gi))
            qr, ur = torch.from_numpy(np.stack(qr)), torch.from_numpy(np.stack(ur))
            # synthetic garments: decoded surfaces, the teacher's UDF under the code that decoded them
            si = rng.choice(len(zs), b, replace=False)
            psyn = ps[si, rng.integers(0, ps.shape[1], b)]
            qs = torch.from_numpy(synthetic_queries(psyn, nq, rng))
            with torch.no_grad():
                us = logits_to_udf(net.logits(zs[si], qs, space.level), clip)
            z = enc(torch.from_numpy(np.concatenate([pr, psyn])))
            loss_real = dist_loss(net.logits(z[:b], qr, space.level), ur, clip)
            loss_cycle = dist_loss(net.logits(z[b:], qs, space.level), us, clip)
            loss = loss_real + float(config.weight) * loss_cycle
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            history.append({"step": step, "real": float(loss_real.detach()), "cycle": float(loss_cycle.detach()),
                            "lr": lr})
            if bar is not None:
                bar.update(1)
                bar.set_postfix(real=f"{history[-1]['real']:.4f}", cycle=f"{history[-1]['cycle']:.4f}")
            if (step + 1) % SAVE_EVERY == 0 and step + 1 < steps:
                save(step + 1)
    finally:
        if bar is not None:
            bar.close()
    if step0 < steps or ckpt is None:
        save(steps)

    # -- export --------------------------------------------------------------------------------------------
    asset = runs.read_model(model_path, ASSET_FORMAT, ASSET_VERSION, "latent", COMMAND, as_stored=True)
    dtype = next(v.dtype for k, v in asset["model"].items() if k.startswith("encoder.") and v.is_floating_point())
    for k, v in enc.state_dict().items():
        asset["model"]["encoder." + k] = (v.to(dtype) if v.is_floating_point() else v).clone()
    if enc.head_in is not None:
        asset["config"] = dict(asset["config"], encoder_head=int(enc.head_in.out_features))
    asset["latent_stats"] = _latent_stats(enc, real["points"][:n_train], n_pts, seed)
    last = history[-1] if history else {}
    asset["info"] = dict(asset.get("info") or {}, encoder_cycle={
        "config": config.to_dict(), "seed": int(seed), "base_sha256": base_sha, "pairs": int(len(zs)),
        "twins": int(n_real - n_train),
        "final_real": last.get("real"), "final_cycle": last.get("cycle")})
    return fileio.atomic_write_bytes(out / MODEL, runs.torch_bytes(asset))
