"""Fitting a garment's code by gradient descent through the frozen decoders (test-time optimisation, notebook 01).

The encoder maps a garment to a code in one pass; on garments unlike its training set (unseen categories, real
scans) that code can be far from the best one the decoders can represent: the *amortisation gap*.  Starting from
the encoder's code, `fit_code` minimises the training's L_dist (BCE on the clipped UDF) between the decoded UDF
and the garment's exact UDF at fresh queries drawn like the training ground truth, with the decoders frozen and a
small Gaussian prior keeping the code near the training codes.  This is how DeepSDF (Park et al., CVPR 2019)
infers codes, and how DrapeNet (De Luigi et al., CVPR 2023) fits its latent space to observations; WordRobe's
tables use the encoder alone, so the evaluation reports both (``wordrobe evaluate latent --refine``).  A lower
loss at the fit's queries is not always a closer surface, so the fit ends with a surface check (`surface_check`)
and returns the encoder's code where the fitted one decodes farther from the garment.

A garment a user brings was not made on our body: MakeHuman's clothes are dressed on a body about 10 % smaller
than the canonical one, and a bounding-box placement leaves collars and waists centimetres off.  With ``align``
the fit also finds a similarity (one scale, a shift) that carries the garment into the model's frame, optimised
with the code through the same loss (the registration step of model-based fitting, as in DeepSDF's and
DrapeNet's inference, here with an explicit pose); the decoded garment is carried back by its inverse.

Trousers made for a body standing with its feet apart (MakeHuman's) have their legs where no training garment has
any, and the fit melts them.  `fit_garment` also reconstructs the garment (the encoder's code, coarsely) with its legs
turned about the hip joints to the canonical body's stance (`garments.pose.set_leg_angle`), carries that back to the
input's stance, and fits whichever stance lies closer to the input: the choice is made by the garment itself, so
garments already standing like the training ones (the procedural trousers, 3-6 degrees out) keep their own stance.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
import trimesh
from tqdm.auto import tqdm

from ..data.udf import UDF_CLIP, sample_udf
from ..geometry.frame import NET_SCALE, from_network, to_network
from ..geometry.mesh import sample_surface, to_network_mesh
from ..geometry.metrics import chamfer_points
from ..geometry.topology import major_parts
from ..geometry.udf import unsigned_distance
from ..garments.pose import body_leg_angle, leg_pose, set_leg_angle
from .losses import dist_loss
from .models import udf_and_grad

from ..runs import learning_rate
from .edit import covariance_eigen

#: Optimisation steps, peak learning rate (Adam, cosine decay to 1/10) and queries per step.  100 steps of
#: 4096 queries take ~6-10 s per garment on one thread of a 2-core Xeon for the shipped grid model; they halve the
#: held-out seen-category CD and the real garments' (results/latent_diagnosis.md, "amortisation gap").  A peak
#: rate of 0.03 left the fresh hooded tee's hood detached from the body (two pieces), which 0.04 joins; 0.05 joins
#: it too but tore a leg off the real A-pose trousers (the surface check, on projected points, does not see what
#: MeshUDF drops) (results/latent_diagnosis.md, "How much does fitting the code add, and how is it made safe?").
FIT_STEPS = 100
FIT_LR = 0.04
FIT_BATCH = 4096
#: Weight of the prior: the squared Mahalanobis distance to the training codes' Gaussian, per dimension.
FIT_PRIOR = 1e-3
#: Exact-UDF queries drawn once per fit (surface, Gaussian offsets by sigma 0.003 / 0.01 / 0.1, uniform), the
#: training ground truth's groups (`wordrobe_lite.data.udf.sample_udf`).
FIT_QUERIES = {"n_surface": 4000, "n_near": (4000, 4000, 4000), "n_uniform": 4000}
#: "Predicted-surface" queries, the fit's hard negatives: every ``FIT_NEGATIVES_EVERY`` steps, of
#: ``FIT_NEGATIVE_POOL`` uniform points the ``FIT_NEGATIVES`` with the smallest UDF under the current code join the
#: pool with their exact UDF.  Without them descent can grow surface where the garment has none and uniform queries
#: are sparse (the sleeves of a sleeveless hooded jacket, pulled towards a hooded jacket with sleeves).
FIT_NEGATIVES = 4000
FIT_NEGATIVE_POOL = 100_000
FIT_NEGATIVES_EVERY = 25
#: The surface check after a fit: the chamfer distance between points on each code's decoded zero level set
#: (`projected_points` with n = ``FIT_CHECK_POINTS``: up to half as many points, no meshing) and
#: ``FIT_CHECK_POINTS`` samples of the garment.  L_dist at the fit's
#: queries can fall while the decoded surface gets worse where queries are sparse (the hooded sleeveless jacket grew
#: sleeves: encoder CD 78e-4, fitted 173e-4), so the fitted code is kept only when this check says it is closer.
FIT_CHECK_POINTS = 10_000
#: The meshed check (`fit_and_decode`): while the decoded mesh has more pieces of over 1 % of its area than the
#: input, fit on from the fitted code, another ``steps`` steps, at most this many times.  A hood that 100 steps grow
#: is sometimes still detached from the body (committed unseen tee_hood_0002: two pieces, CD 6.9e-4); 100 more
#: steps join it (one piece, 3.7e-4) (results/latent_diagnosis.md, "How much does fitting the code add").  The projected-point check above
#: cannot see pieces: only a mesh has them.
FIT_PIECE_ROUNDS = 2
#: ``align``: Adam's peak rate for the similarity's log-scale and shift (network units), and the weight of the
#: squared penalty that keeps them near the identity.  On the six real garments of ``../shared/real_garments``
#: (the tuning set; the held-out real set was not used) one scale beat a scale per axis (mean CD 16.5 against
#: 17.2 mm; 23.4 mm without alignment).
FIT_ALIGN_LR = 0.01
FIT_ALIGN_PRIOR = 1.0


class Similarity(NamedTuple):
    """``p_model = scale * p_input + shift`` in network units (`geometry.frame.to_network`): how a fit with
    ``align`` carries an input garment into the model's frame.  `to_model` / `to_input` map canonical metres."""

    scale: float = 1.0
    shift: tuple = (0.0, 0.0, 0.0)

    def to_model(self, points_m) -> np.ndarray:
        return from_network(float(self.scale) * to_network(points_m) + np.asarray(self.shift, np.float64))

    def to_input(self, points_m) -> np.ndarray:
        return from_network((to_network(points_m) - np.asarray(self.shift, np.float64)) / float(self.scale))

    def is_identity(self) -> bool:
        return float(self.scale) == 1.0 and not np.any(np.asarray(self.shift))

    def record(self) -> dict:
        """The similarity for a report: scale and shift in metres."""
        return {"scale": round(float(self.scale), 4),
                "shift_m": [round(float(x) / NET_SCALE, 4) for x in np.asarray(self.shift, np.float64)]}


IDENTITY = Similarity()


class FitResult(NamedTuple):
    """What `fit_code` returns: the code, the loss per step, the surface check ``{"start", "fitted"}`` (chamfer
    of each code's decoded surface to the garment, network units squared) with ``"kept"`` naming the code returned,
    and the `Similarity` into the model's frame (the identity unless ``align``)."""

    code: np.ndarray
    losses: list
    check: dict
    align: Similarity = IDENTITY


class FittedMesh(NamedTuple):
    """What `fit_and_decode` returns: the code, its decoded mesh (canonical metres, the model's frame), one record
    per fit round ``{"steps", "parts", "check", "kept"}`` (``parts``: the decoded mesh's pieces of over 1 % of its
    area; ``kept``: whether that round's code was taken), the input's pieces ``want``, and the `Similarity` from
    the input into the model's frame (``align.to_input(mesh.vertices)`` overlays the input)."""

    code: np.ndarray
    mesh: object
    rounds: list
    want: int
    align: Similarity = IDENTITY


def prior_precision(cov, floor: float = 0.01) -> np.ndarray:
    """Inverse of the training codes' covariance with its eigenvalues raised to at least ``floor`` x their mean: a
    covariance from few codes (a small run) is singular, and its pseudo-inverse is unbounded off their span."""
    w, v = covariance_eigen(cov)
    w = np.maximum(w, floor * max(float(np.mean(np.abs(w))), 1e-12))
    return (v / w) @ v.T


def _predicted_surface(model, z, level: str, rng: np.random.Generator, device) -> np.ndarray:
    """The ``FIT_NEGATIVES`` of ``FIT_NEGATIVE_POOL`` uniform points of the cube with the smallest UDF under code
    ``z``: where the current code puts surface."""
    pool = rng.uniform(-1.0, 1.0, size=(FIT_NEGATIVE_POOL, 3))
    with torch.no_grad():
        fn = model.logit_function(z, level)
        qt = torch.as_tensor(pool, dtype=torch.float32, device=device)[None]
        logits = torch.cat([fn(qt[:, s:s + 8192])[0] for s in range(0, qt.shape[1], 8192)])
    # the largest logits are the smallest UDFs (u = clip * sigmoid(-logit))
    return pool[torch.topk(logits, FIT_NEGATIVES).indices.cpu().numpy()]


def projected_points(space, z, n: int = 5_000, seed: int = 0, level: str | None = None, band: float = 0.04,
                     iters: int = 3) -> np.ndarray:
    """Points ``(m, 3)`` (network units, m <= n) on the decoded zero level set of latent ``z`` (NDF projection).

    ``8 n`` uniform queries in the cube (seeded), the ``n / 2`` with the smallest predicted UDF below ``band``
    (1/16 of the cube: about the volume of a garment's clip band) are moved ``iters`` times by ``p <- p - udf(p) * normalize(grad udf(p))`` (the gradient points away from the
    surface).  Empty when the UDF never comes below ``band``.
    """
    rng = np.random.default_rng(int(seed))
    cand = rng.uniform(-1.0, 1.0, (8 * int(n), 3)).astype(np.float32)
    f = space.udf_function(z, level)
    with torch.no_grad():
        u = np.concatenate([f(torch.from_numpy(c)).cpu().numpy() for c in np.array_split(cand, 8)])
    order = np.argsort(u, kind="stable")[: max(1, int(n) // 2)]
    p = torch.from_numpy(cand[order[u[order] < band]])
    if len(p) == 0:
        return np.zeros((0, 3))
    zt = torch.as_tensor(np.asarray(z, dtype=np.float32).reshape(1, -1), device=space.device)
    lvl = level or space.level
    for _ in range(int(iters)):
        _, ud, g = udf_and_grad(space.model, zt, p[None].to(space.device), lvl)
        g = torch.nn.functional.normalize(g[0].detach(), dim=-1)
        p = (p - ud[0].detach()[:, None] * g).detach()
    return p.cpu().numpy().astype(np.float64)


def surface_check(space, z, target_points: np.ndarray, level: str | None = None, seed: int = 0,
                  align: Similarity = IDENTITY) -> float:
    """Chamfer distance (squared, network units) between code ``z``'s decoded zero level set, as projected points
    carried back into the input's frame by ``align``, and ``target_points`` ``(n, 3)`` (the input's, network
    units); infinite when the code decodes no surface."""
    pts = projected_points(space, z, n=len(target_points), seed=seed, level=level)
    pts = (pts - np.asarray(align.shift, np.float64)) / float(align.scale)
    return chamfer_points(pts, target_points) if len(pts) else float("inf")


def fit_code(space, mesh, z0=None, steps: int = FIT_STEPS, lr: float = FIT_LR, batch: int = FIT_BATCH,
             prior: float = FIT_PRIOR, seed: int = 0, level: str | None = None, progress: bool = False,
             guard: bool = True, align: bool = False) -> FitResult:
    """The code ``(L,)`` whose decoded UDF best fits ``mesh`` (canonical metres), the loss per step, the check.

    ``z0`` is the starting code (default: ``space.encode(mesh, seed)``); ``steps=0`` returns it unchanged.
    ``guard``: return the fitted code only if its decoded surface is closer to ``mesh`` than the starting code's
    (`surface_check`, ``FIT_CHECK_POINTS`` points), else the starting code: a fit is then never worse than no fit
    by that measure.  ``align``: fit a `Similarity` into the model's frame with the code (module docstring); the
    check then compares each candidate in the input's frame.  Deterministic for a given ``seed``.  The model's
    weights are untouched.
    """
    if int(steps) < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    if not (float(lr) > 0 and int(batch) >= 1 and float(prior) >= 0):
        raise ValueError(f"need lr > 0, batch >= 1 and prior >= 0, got lr={lr}, batch={batch}, prior={prior}")
    z_start = space.encode(mesh, seed=seed) if z0 is None else np.asarray(z0, dtype=np.float64).reshape(-1)
    if z_start.shape != (space.config.latent_dim,):
        raise ValueError(f"z0 must have shape ({space.config.latent_dim},), got {z_start.shape}")
    if int(steps) == 0:
        return FitResult(z_start.copy(), [], {})
    model, dev = space.model, space.device
    lvl = level or space.level
    mesh_n = to_network_mesh(mesh)
    rng = np.random.default_rng([int(seed), 1])
    gt = sample_udf(mesh_n, FIT_QUERIES, rng)
    q = torch.as_tensor(gt["queries"], dtype=torch.float32, device=dev)
    u = torch.as_tensor(gt["udf"], dtype=torch.float32, device=dev)
    n_base = len(q)
    mean = torch.as_tensor(space.latent_mean, dtype=torch.float32, device=dev)
    precision = torch.as_tensor(prior_precision(space.latent_cov), dtype=torch.float32, device=dev)
    z = torch.as_tensor(z_start, dtype=torch.float32, device=dev).reshape(1, -1).clone().requires_grad_(True)
    log_s = torch.zeros(1, device=dev, requires_grad=bool(align))
    shift = torch.zeros(3, device=dev, requires_grad=bool(align))
    groups = [{"params": [z], "peak": float(lr)}]
    if align:
        groups.append({"params": [log_s, shift], "peak": FIT_ALIGN_LR})
    opt = torch.optim.Adam(groups, lr=float(lr))
    gen = torch.Generator(device="cpu").manual_seed(int(seed))
    dim, history = z.shape[1], []
    bar = None
    if progress:
        bar = tqdm(total=int(steps), desc="fitting the code", leave=False)
    frozen = [p for p in model.parameters() if p.requires_grad]
    was_training = model.training
    try:
        model.eval()
        for p in frozen:
            p.requires_grad_(False)
        for step in range(int(steps)):
            scale = torch.exp(log_s)
            if step % FIT_NEGATIVES_EVERY == 0:  # predicted surface in the model's frame, kept in the input's
                neg = _predicted_surface(model, z.detach(), lvl, rng, dev)
                neg = (neg - shift.detach().cpu().numpy()) / float(scale.detach())
                d_neg, _ = unsigned_distance(mesh_n, neg)
                q = torch.cat([q[:n_base], torch.as_tensor(neg, dtype=torch.float32, device=dev)])
                u = torch.cat([u[:n_base], torch.as_tensor(np.minimum(d_neg, UDF_CLIP), dtype=torch.float32,
                                                           device=dev)])
            for g in opt.param_groups:  # cosine from the peak to 1/10 of it
                g["lr"] = learning_rate(step, g["peak"], max(int(steps) - 1, 1), lr_final=0.1, overlap=True)
            idx = torch.randint(0, len(q), (min(int(batch), len(q)),), generator=gen).to(dev)
            if align:  # distances scale with the garment
                qi, ui = q[idx] * scale + shift, torch.clamp(u[idx] * scale, max=UDF_CLIP)
            else:
                qi, ui = q[idx], u[idx]
            logits = model.logits(z, qi[None], lvl)
            d = z - mean
            loss = dist_loss(logits, ui[None], model.udf_clip) + prior * (d @ precision @ d.T).sum() / dim
            if align:
                loss = loss + FIT_ALIGN_PRIOR * ((log_s ** 2).sum() + (shift ** 2).sum())
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            history.append(float(loss.detach()))
            if bar is not None:
                bar.update(1)
    finally:
        for p in frozen:
            p.requires_grad_(True)
        model.train(was_training)
        if bar is not None:
            bar.close()
    z_fit = z.detach().cpu().numpy().astype(np.float64)[0]
    sim = (Similarity(float(torch.exp(log_s).detach()), tuple(float(x) for x in shift.detach().cpu()))
           if align else IDENTITY)
    if not guard:
        return FitResult(z_fit, history, {}, sim)
    target = sample_surface(mesh_n, FIT_CHECK_POINTS, int(seed))[0]
    check = {"start": surface_check(space, z_start, target, lvl, seed),
             "fitted": surface_check(space, z_fit, target, lvl, seed, align=sim)}
    check["kept"] = "fitted" if check["fitted"] <= check["start"] else "start"
    if check["kept"] == "fitted":
        return FitResult(z_fit, history, check, sim)
    return FitResult(z_start.copy(), history, check, IDENTITY)


def fit_and_decode(space, mesh, steps: int = FIT_STEPS, resolution: int = 128, seed: int = 0,
                   level: str | None = None, progress: bool = False,
                   rounds: int = FIT_PIECE_ROUNDS, align: bool = False) -> FittedMesh:
    """Fit the code of ``mesh`` (`fit_code`, ``steps`` steps, surface check on), decode it at ``resolution``, and
    while the decoded mesh has more pieces than ``mesh`` (`topology.major_parts`: over 1 % of the area) fit on from
    that code for another ``steps`` steps, at most ``rounds`` times; a round's code is taken when its mesh has no
    more pieces than the last one's.  ``steps=0`` decodes the encoder's code.  ``align``: the first round also fits
    a `Similarity` into the model's frame (`fit_code`), and later rounds fit the code alone on the garment carried
    by it.  Deterministic for a given ``seed``.
    """
    if int(rounds) < 0:
        raise ValueError(f"rounds must be >= 0, got {rounds}")
    want = major_parts(mesh)
    res = fit_code(space, mesh, steps=steps, seed=seed, level=level, progress=progress, align=align)
    sim = res.align
    if not sim.is_identity():
        mesh = trimesh.Trimesh(sim.to_model(mesh.vertices), np.asarray(mesh.faces), process=False)
    z, rec = res.code, space.decode(res.code, resolution=resolution, level=level)
    current = major_parts(rec)
    history = [{"steps": int(steps), "parts": current, "check": res.check, "kept": True}]
    for r in range(1, int(rounds) + 1):
        if current <= want or not int(steps):
            break
        res = fit_code(space, mesh, z0=z, steps=steps, seed=seed + 1000 * r, level=level, progress=progress)
        cand = space.decode(res.code, resolution=resolution, level=level)
        parts = major_parts(cand)
        history.append({"steps": int(steps), "parts": parts, "check": res.check, "kept": parts <= current})
        if parts <= current:
            z, rec, current = res.code, cand, parts
    return FittedMesh(z, rec, history, want, sim)


#: Points sampled on each surface to compare the stance candidates of `fit_garment` (mean L1 both ways), and the
#: resolution the candidates' encoder codes are decoded at for it.  Judged by the encoder's codes at 64^3, the
#: choice agreed with the one made by fitting and decoding both at 128^3 on the real A-pose trousers of
#: ``shared/real_garments`` (turned) and six fresh procedural trousers and jumpsuits (as they stand), at a tenth of
#: the cost.
STANCE_CHECK_POINTS = 10_000
STANCE_RESOLUTION = 64


class GarmentFit(NamedTuple):
    """What `fit_garment` returns: the `FittedMesh` (in the model's frame and the stance it was fitted in), the
    decoded garment carried back onto the input (``mesh``: its place, size and leg stance), and ``legs``: None when
    the garment has no legs to turn, else ``{"read_deg", "body_deg", "turned", "how", "chamfer_mm"}`` (the input's
    stance, the body's, whether the garment was fitted turned, and each stance's distance to the input as the
    encoder's code decodes it at `STANCE_RESOLUTION`)."""

    fitted: FittedMesh
    mesh: object
    legs: dict | None = None


def _l1_mm(a, b, n: int = STANCE_CHECK_POINTS) -> float:
    pa, pb = sample_surface(a, n, 0)[0], sample_surface(b, n, 1)[0]
    return 500.0 * chamfer_points(pa, pb, squared=False)


def fit_garment(space, mesh, steps: int = FIT_STEPS, resolution: int = 128, seed: int = 0, level: str | None = None,
                progress: bool = False, align: bool = False, legs: bool = True) -> GarmentFit:
    """`fit_and_decode` of a garment in the canonical frame, with the leg stance chosen first (module docstring)
    when ``legs`` and the garment's legs stand apart from the body's (`garments.pose.leg_pose`): the encoder's codes
    of the garment as it stands and turned to the body's stance are decoded at `STANCE_RESOLUTION`, the one closer
    to the input (turned back) wins, and only that stance is fitted."""
    read, how = leg_pose(mesh) if legs else (None, "not tried")
    record, fit_mesh, target = None, mesh, None
    if read is not None:
        target = body_leg_angle()
        turned_input = trimesh.Trimesh(set_leg_angle(mesh.vertices, read, target), np.asarray(mesh.faces),
                                       process=False)
        quick = [space.decode(space.encode(m, seed), STANCE_RESOLUTION, level) for m in (mesh, turned_input)]
        da = _l1_mm(quick[0], mesh) if len(quick[0].faces) else float("inf")
        back = trimesh.Trimesh(set_leg_angle(quick[1].vertices, target, read), quick[1].faces, process=False)
        db = _l1_mm(back, mesh) if len(quick[1].faces) else float("inf")
        turned = bool(db < da)
        record = {"read_deg": round(float(read), 2), "body_deg": round(float(target), 2), "turned": turned,
                  "how": how, "chamfer_mm": {"as_given": round(da, 2), "turned": round(db, 2)}}
        if turned:
            fit_mesh = turned_input
    fitted = fit_and_decode(space, fit_mesh, steps=steps, resolution=resolution, seed=seed, level=level,
                            progress=progress, align=align)
    v = fitted.align.to_input(fitted.mesh.vertices)
    if record is not None and record["turned"]:
        v = set_leg_angle(v, target, read)
    return GarmentFit(fitted, trimesh.Trimesh(v, np.asarray(fitted.mesh.faces), process=False), record)
