"""Draping a garment on the body proxy with Newton's VBD cloth solver (``wordrobe drape``; notebook 05).

The garment (canonical frame, metres, Y up) is welded by position (a mesh split at its UV seams would fall
apart), its edges shared by more than two triangles made manifold (`repair_non_manifold`), checked (one piece,
manifold edges, not too many particles), nudged out of the body where it starts inside, and simulated with
`newton.solvers.SolverVBD` (vertex block descent; Chen et al., SIGGRAPH 2024) under gravity and a light air drag.  The body proxy collides as a static triangle mesh (`garments.body.body_mesh`) whose contact surface is
grown by ``margin``; particles meet it through Newton's collision pipeline, refreshed every substep.

`drape` returns a `DrapeResult`: the draped vertices in the input's own vertex order (same faces and UVs), one
row of statistics per frame and the `metrics.drape_metrics` of the end state.  `write_outputs` writes
draped.obj/.glb, preview.png (before | after) and report.json.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..fileio import atomic_write_bytes, obj_bytes, png_bytes, write_json
from ..garments.body import body_mesh, body_sdf
from ..garments.frame import frame
from ..garments.pose import estimate_arm_angle
from ..texture.export import mtl_text, obj_text
from ..viz.render import render_views, view_basis
from . import metrics

ENGINE = "newton"
INSTALL_HINT = 'pip install -e ".[sim]"'


class DrapeError(ValueError):
    """A garment that cannot be draped, or a simulator that is not installed; the message says why."""


@dataclass(frozen=True)
class DrapeConfig:
    """Simulation settings.  `tiny` is for tests; `default` is what ``wordrobe drape`` runs.

    Measured on a tee, a sleeveless dress, a skirt and trousers (3.2k particles, 2 shared CPU cores): a VBD
    iteration costs about 12 ms and the contact refresh next to nothing, so a frame costs substeps x iterations.
    The p99 edge stretch follows the step size, not the iteration count nor the stiffness: tee / dress / skirt /
    trousers 10.7 / 37.6 / 12.8 / 10.1 % at 5 substeps x 5 iterations (0.32 s a frame); tee 13.9 % at 3 x 10;
    7.7 / 23.6 / 8.3 / 6.8 % at 10 x 2; 13.5 / 54.3 / 15.8 % at 10 x 1 (0.12 s); 4.9 / 12.8 / 4.5 % at 20 x 1
    (0.25 s), where a 3x stiffer membrane and contact changed nothing (4.9 / 12.8 %).  With drag 2/s 10 x 1 took
    17-32 s against 23-28 s at 20 x 1 (the stiffer cloth settles sooner) for 13-50 % stretch against 4-13 %.
    At 30 x 1 the two garments hanging from straps, a fitted sleeveless top and a short sleeveless dress, stretch
    6.4 / 7.2 % (12.4 / 13.1 % at 20 x 1) in 28-30 s (22-24 s).
    """

    seconds: float = 2.0             # simulated time
    fps: int = 60                    # frames per simulated second
    substeps: int = 30               # solver steps per frame (the step size sets the stretch: see above)
    iterations: int = 1              # VBD iterations per step (more, at fewer substeps, stretched more)
    density: float = 0.2             # cloth areal density, kg/m^2 (a cotton tee)
    tri_ke: float = 1.0e5            # membrane (stretch) stiffness; 1e6 with contact_ke 1e5 let a tee through
    tri_ka: float = 1.0e5            # area stiffness
    tri_kd: float = 1.0e-4           # membrane damping
    edge_ke: float = 5.0             # bending stiffness
    edge_kd: float = 1.0e-2          # bending damping
    drag: float = 4.0                # velocity decay per second (air), once a frame: without it the short dress and
                                     # the skirt still moved at 0.08-0.1 m/s after 2 s; 2/s settled them by 1.1 s
                                     # but not 3 long garments of 20; 4/s settled 2 of them by 1.2 s (not a floral
                                     # dress that hangs from straps); the stretch did not change
    particle_radius: float = 0.003   # m
    margin: float = 0.002            # growth of the body's contact surface, m
    contact_gap: float = 0.02        # contact detection distance beyond the surface, m
    contact_ke: float = 1.0e5        # body contact stiffness (1e4 let shoulders sink in)
    contact_kd: float = 1.0e-2       # body contact damping
    contact_mu: float = 0.6          # body friction
    body_voxel: float = 0.008        # marching-cubes cell of the body collider, m
    max_particles: int = 12000       # larger garments are refused (decimate them first)
    stop_when_settled: bool = True   # stop once the mean speed stays under metrics.SETTLED_SPEED for 0.25 s
    arm_angle_deg: float | None = None  # body pose; None: read from the sleeves (T-pose without sleeves)
    pin_waist: bool | None = None    # hold the waistband rim still (a belt); None: for bottoms (top below the chest)
    pin_band: float = 0.02           # rim vertices within this of the garment's top are pinned, m
    cinch_waist: bool = True         # the pinned rim is drawn in onto the body first (an elastic or a belt)

    @classmethod
    def tiny(cls) -> "DrapeConfig":
        """A few frames, coarse collider: for tests and smoke runs."""
        return cls(seconds=0.1, substeps=3, iterations=3, body_voxel=0.02, stop_when_settled=False)

    @classmethod
    def default(cls) -> "DrapeConfig":
        return cls()

    @classmethod
    def preset(cls, name: str) -> "DrapeConfig":
        if name not in PRESETS:
            raise ValueError(f"unknown drape preset {name!r}; use one of {', '.join(PRESETS)}")
        return getattr(cls, name)()

    def replace(self, **changes) -> "DrapeConfig":
        return dataclasses.replace(self, **changes)


PRESETS = ("tiny", "default")
#: How far beyond the contact surface a cinched waistband sits, m.
CINCH_EXTRA = 0.001


@dataclass
class DrapeResult:
    """What `drape` returns.  ``vertices`` follow the input mesh's vertex order; ``welded_*`` are the simulated
    mesh; ``frames`` has one dict per simulated frame (time, mean/max speed, lowest point, p99 depth)."""

    vertices: np.ndarray
    welded_rest: np.ndarray
    welded_vertices: np.ndarray
    welded_faces: np.ndarray
    frames: list = field(default_factory=list)
    metrics: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)


def weld(vertices: np.ndarray, faces: np.ndarray, decimals: int = 6):
    """Merge vertices at the same position (UV seams): (welded vertices, welded faces, inverse map)."""
    v = np.asarray(vertices, dtype=np.float64)
    key = np.round(v, decimals)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    wf = inverse[np.asarray(faces, dtype=np.int64)]
    keep = (wf[:, 0] != wf[:, 1]) & (wf[:, 1] != wf[:, 2]) & (wf[:, 2] != wf[:, 0])
    return v[first], wf[keep], inverse


def _pieces(n: int, faces: np.ndarray) -> int:
    f = np.asarray(faces, dtype=np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    used = np.zeros(n, dtype=bool)
    used[f.reshape(-1)] = True
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return len(np.unique(labels[used]))


def _corner_edge_counts(f: np.ndarray) -> np.ndarray:
    """(F, 3): how many faces share the edge from corner j to corner j + 1 of each face."""
    e = np.sort(np.stack([f, np.roll(f, -1, axis=1)], axis=-1).reshape(-1, 2), axis=1)
    _, inv, counts = np.unique(e, axis=0, return_inverse=True, return_counts=True)
    return counts[inv.reshape(-1)].reshape(-1, 3)


def repair_non_manifold(vertices: np.ndarray, faces: np.ndarray):
    """Make the edges shared by more than two triangles manifold (a few MeshUDF garments have one or two): drop
    the flaps on them (a face whose two other edges are open), then give each fan of faces around a vertex of a
    remaining such edge (faces linked through the vertex's two-face edges) its own copy of the vertex.
    (vertices, faces, source): ``source[i]`` is the input vertex the i-th output vertex copies; the copies come
    after the input's vertices, and a dropped flap's tip stays as a vertex in no face."""
    f = np.array(faces, dtype=np.int64)
    c = _corner_edge_counts(f)
    f = f[~((c > 2) & (np.roll(c, -1, 1) == 1) & (np.roll(c, -2, 1) == 1)).any(axis=1)]
    c = _corner_edge_counts(f)
    source = list(range(len(vertices)))
    for p in np.unique(np.concatenate([f[c > 2], np.roll(f, -1, axis=1)[c > 2]])):
        rows, cols = np.nonzero(f == p)
        to_next, to_prev = c[rows, cols] == 2, c[rows, (cols + 2) % 3] == 2  # p's two-face edges
        others = np.concatenate([f[rows, (cols + 1) % 3][to_next], f[rows, (cols + 2) % 3][to_prev]])
        owners = np.concatenate([np.nonzero(to_next)[0], np.nonzero(to_prev)[0]])
        order = np.argsort(others, kind="stable")
        others, owners = others[order], owners[order]
        same = others[1:] == others[:-1]  # the two faces of one edge (p, other)
        links = coo_matrix((np.ones(same.sum()), (owners[:-1][same], owners[1:][same])), shape=(len(rows),) * 2)
        n_fans, fan = connected_components(links, directed=False)
        for k in range(1, n_fans):
            f[rows[fan == k], cols[fan == k]] = len(source)
            source.append(int(p))
    return np.asarray(vertices)[source], f, np.asarray(source)


def check_garment(vertices, faces, config: DrapeConfig) -> None:
    """Raise `DrapeError` for a welded mesh the solver cannot take."""
    n, f = len(vertices), np.asarray(faces)
    if len(f) == 0:
        raise DrapeError("the garment has no faces")
    if not np.isfinite(vertices).all():
        raise DrapeError("the garment has non-finite vertex coordinates")
    if n > config.max_particles:
        raise DrapeError(f"the garment has {n} vertices after welding, more than the {config.max_particles} "
                         f"particles a drape allows on a CPU; decimate it first")
    pieces = _pieces(n, f)
    if pieces > 1:
        raise DrapeError(f"the garment is {pieces} separate pieces after welding by position; drape one piece "
                         f"(keep the largest component, or fix the seams)")
    bad = metrics.non_manifold_edges(f)
    if bad:
        raise DrapeError(f"the garment has {bad} non-manifold edges (shared by more than two triangles); "
                         f"cloth must be a manifold surface")


def import_newton():
    """(newton, warp) or a `DrapeError` naming the install command."""
    try:
        import warp as wp

        wp.config.quiet = True
        import newton
    except ImportError as exc:
        raise DrapeError(f"draping needs the Newton cloth simulator, an optional extra: {INSTALL_HINT} "
                         f"({exc})") from None
    return newton, wp


def engine_version() -> dict:
    newton, wp = import_newton()
    return {"engine": ENGINE, "newton": newton.__version__, "warp": wp.config.version, "solver": "SolverVBD"}


def _sdf_gradient(points: np.ndarray, sdf, h: float = 1e-4) -> np.ndarray:
    g = np.stack([sdf(points + h * e) - sdf(points - h * e) for e in np.eye(3)], axis=1) / (2 * h)
    return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)


def push_out(vertices: np.ndarray, sdf, clearance: float, rounds: int = 3) -> tuple[np.ndarray, int]:
    """Move vertices closer than ``clearance`` to the body out along the SDF gradient; (vertices, how many)."""
    v = np.array(vertices, dtype=np.float64)
    moved = np.zeros(len(v), dtype=bool)
    for _ in range(rounds):
        d = sdf(v)
        near = d < clearance
        if not near.any():
            break
        moved |= near
        v[near] += (clearance - d[near])[:, None] * _sdf_gradient(v[near], sdf)
    return v, int(moved.sum())


def cinch(vertices: np.ndarray, index: np.ndarray, sdf, clearance: float, rounds: int = 3) -> np.ndarray:
    """Draw the vertices ``index`` that stand farther than ``clearance`` off the body in along the SDF gradient
    (a waistband's elastic or a belt: the waist of a bottom is cut looser than the hips)."""
    v = np.array(vertices, dtype=np.float64)
    idx = np.asarray(index, dtype=np.int64)
    for _ in range(rounds):
        if not len(idx):
            break
        d = sdf(v[idx])
        far = d > clearance
        if not far.any():
            break
        v[idx[far]] -= (d[far] - clearance)[:, None] * _sdf_gradient(v[idx[far]], sdf)
    return v


def body_for(vertices, faces, config: DrapeConfig):
    """The body frame the garment was made around (arm angle from its sleeves unless configured)."""
    angle = config.arm_angle_deg
    if angle is None:
        angle = estimate_arm_angle(trimesh.Trimesh(vertices, faces, process=False))
    return frame(0.0 if angle is None else float(angle))


def waist_rim(vertices, faces, fr, config: DrapeConfig) -> np.ndarray:
    """Indices of the waistband rim to pin: boundary vertices within ``pin_band`` of the top of a bottom garment
    (its top lies below the chest; a trousers' or skirt's waist is looser than the hips and would slide off,
    where a belt or elastic holds it); empty for tops and dresses, which hang from the shoulders."""
    v, f = np.asarray(vertices), np.asarray(faces, dtype=np.int64)
    pin = config.pin_waist if config.pin_waist is not None else bool(v[:, 1].max() < fr.chest_y)
    if not pin:
        return np.zeros(0, dtype=np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    rim = np.unique(uniq[counts == 1].reshape(-1))
    return rim[v[rim, 1] > v[:, 1].max() - config.pin_band]


def _build(newton, wp, rest, faces, fr, config: DrapeConfig, pinned=()):
    builder = newton.ModelBuilder(up_axis=newton.Axis.Y, gravity=(0.0, -9.81, 0.0))
    builder.add_cloth_mesh(pos=wp.vec3(0.0, 0.0, 0.0), rot=wp.quat_identity(), scale=1.0, vel=wp.vec3(0.0, 0.0, 0.0),
                           vertices=[wp.vec3(*p) for p in rest], indices=faces.reshape(-1).tolist(),
                           density=config.density, tri_ke=config.tri_ke, tri_ka=config.tri_ka, tri_kd=config.tri_kd,
                           edge_ke=config.edge_ke, edge_kd=config.edge_kd, particle_radius=config.particle_radius)
    body = body_mesh(fr, voxel=config.body_voxel)
    cfg = newton.ModelBuilder.ShapeConfig(has_particle_collision=True, margin=config.margin, ke=config.contact_ke,
                                          kd=config.contact_kd, mu=config.contact_mu)
    builder.add_shape_mesh(body=-1, mesh=newton.Mesh(np.asarray(body.vertices, np.float32),
                                                     np.asarray(body.faces, np.int32).reshape(-1)), cfg=cfg)
    builder.color()
    model = builder.finalize(device="cpu")
    if len(pinned):
        flags = model.particle_flags.numpy()
        flags[np.asarray(pinned)] &= ~int(newton.ParticleFlags.ACTIVE)
        model.particle_flags = wp.array(flags, dtype=model.particle_flags.dtype)
    model.soft_contact_ke = config.contact_ke
    model.soft_contact_kd = config.contact_kd
    model.soft_contact_mu = config.contact_mu
    return model


def drape(mesh, config: DrapeConfig | None = None, progress=None) -> DrapeResult:
    """Drape ``mesh`` (trimesh.Trimesh in the canonical frame, metres) on the body proxy; see the module doc.

    ``progress(frame_index, n_frames)`` is called after each frame when given.
    """
    config = DrapeConfig.default() if config is None else config
    rest, faces, inverse = weld(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    rest, faces, _ = repair_non_manifold(rest, faces)  # the input's vertices keep to the first copy of a split one
    check_garment(rest, faces, config)
    newton, wp = import_newton()
    fr = body_for(rest, faces, config)
    sdf = lambda p: body_sdf(p, fr)  # noqa: E731
    start, pushed = push_out(rest, sdf, config.margin + config.particle_radius)
    pinned = waist_rim(start, faces, fr, config)
    if config.cinch_waist and len(pinned):
        start = cinch(start, pinned, sdf, config.margin + config.particle_radius + CINCH_EXTRA)
    loose = np.setdiff1d(np.arange(len(rest)), faces)  # in no face (a dropped flap's tip): held, then carried along

    t0 = time.perf_counter()
    with wp.ScopedDevice("cpu"):
        model = _build(newton, wp, rest, faces, fr, config, np.union1d(pinned, loose))
        model.particle_q.assign(start.astype(np.float32))  # start outside the body at the design rest lengths: a
        # tee with 77 vertices pushed out stretched 8.1 % (p99) against 11.7 % with the pushed start as its rest
        solver = newton.solvers.SolverVBD(model, iterations=config.iterations)
        pipe = newton.CollisionPipeline(model, soft_contact_gap=config.contact_gap, include_static_kinematic_pairs=True)
        contacts = pipe.contacts()
        s0, s1 = model.state(), model.state()
        control = model.control()
        setup_s = time.perf_counter() - t0
        dt = 1.0 / config.fps / config.substeps
        n_frames = max(1, int(round(config.seconds * config.fps)))
        frames, frame_s, calm = [], [], 0
        for k in range(n_frames):
            tf = time.perf_counter()
            for _ in range(config.substeps):
                pipe.collide(s0, contacts)  # next to nothing: every 4th substep saved < 5 % of a frame
                s0.clear_forces()
                solver.step(s0, s1, control, contacts, dt)
                s0, s1 = s1, s0
            q, qd = s0.particle_q.numpy().astype(np.float64), s0.particle_qd.numpy().astype(np.float64)
            if config.drag > 0:
                s0.particle_qd.assign((qd * np.exp(-config.drag / config.fps)).astype(np.float32))
            frame_s.append(time.perf_counter() - tf)
            speed = metrics.mean_speed(qd)
            finite = np.isfinite(q).all(axis=1)
            depth = metrics.penetration(sdf(q[finite]))["p99_depth"] if finite.any() else float("nan")
            frames.append({"t": round((k + 1) / config.fps, 6), "mean_speed": speed,
                           "max_speed": float(np.nanmax(np.linalg.norm(qd, axis=1))) if finite.any() else float("nan"),
                           "min_y": float(np.nanmin(q[:, 1])) if finite.any() else float("nan"),
                           "p99_depth": depth, "wall_s": round(frame_s[-1], 4)})
            if progress is not None:
                progress(k + 1, n_frames)
            if not finite.all():
                break
            calm = calm + 1 if speed < metrics.SETTLED_SPEED else 0
            if config.stop_when_settled and calm >= max(1, int(0.25 * config.fps)):
                break
    final = q
    if len(loose):  # the displacement of the nearest simulated vertex
        held = np.setdiff1d(np.arange(len(rest)), loose)
        near = held[cKDTree(start[held]).query(start[loose])[1]]
        final[loose] = start[loose] + final[near] - start[near]
    warm = float(np.median(frame_s[1:])) if len(frame_s) > 1 else 0.0
    info = {**engine_version(), "frames": len(frames), "simulated_s": round(len(frames) / config.fps, 6),
            "particles": int(len(rest)), "triangles": int(len(faces)), "input_vertices": int(len(inverse)),
            "pushed_out_at_start": pushed, "pinned_waist_vertices": int(len(pinned)),
            "split_vertices": int(len(rest) - inverse.max() - 1), "loose_vertices": len(loose),
            "arm_angle_deg": float(fr.arm_angle_deg),
            "setup_s": round(setup_s, 3), "first_frame_s": round(frame_s[0], 3),
            "compile_s": round(max(frame_s[0] - warm, 0.0), 3), "frame_s_median": round(warm, 4),
            "simulate_s": round(sum(frame_s), 3), "wall_s": round(time.perf_counter() - t0, 3),
            "config": dataclasses.asdict(config)}
    info["run_s_without_compile"] = round(info["wall_s"] - info["compile_s"], 3)
    m = metrics.drape_metrics(final, rest, faces, sdf(np.nan_to_num(final, nan=1e3)), start_vertices=start,
                              final_speed=frames[-1]["mean_speed"])
    m["settled_at_s"] = metrics.settled_time([f["t"] for f in frames], [f["mean_speed"] for f in frames])
    m["mean_drop"] = float(np.nanmean(start[:, 1] - final[:, 1]))
    final = np.where(np.isfinite(final).all(axis=1, keepdims=True), final, start)  # lost to NaN: left at the start
    return DrapeResult(vertices=final[inverse], welded_rest=rest, welded_vertices=final, welded_faces=faces,
                       frames=frames, metrics=m, info=info)


def draped_mesh(mesh, result: DrapeResult):
    """A copy of ``mesh`` (faces, UVs, material kept) at the draped positions."""
    out = mesh.copy()
    out.vertices = np.asarray(result.vertices, dtype=np.float64)
    return out


def preview(mesh, result: DrapeResult, size: int = 256) -> np.ndarray:
    """Before (front, side) | draped (front, side), labelled; each view shows both states in the same window."""
    after = draped_mesh(mesh, result)
    both = np.concatenate([np.asarray(mesh.vertices), np.asarray(after.vertices)])
    both = both[np.isfinite(both).all(axis=1)]
    ims = {}
    for view in ("front", "side"):
        right, up, _ = view_basis(view)
        u, v = both @ right, both @ up
        half = 0.53 * max(np.ptp(u), np.ptp(v))
        cu, cv = (u.min() + u.max()) / 2, (v.min() + v.max()) / 2
        extent = (cu - half, cu + half, cv - half, cv + half)
        ims[("before", view)] = render_views(mesh, views=(view,), size=size, extent=extent)[0]
        ims[("draped", view)] = render_views(after, views=(view,), size=size, extent=extent)[0]
    keys = [("before", "front"), ("before", "side"), ("draped", "front"), ("draped", "side")]
    canvas = Image.fromarray(np.concatenate([ims[k] for k in keys], axis=1))
    draw = ImageDraw.Draw(canvas)
    for k, (state, view) in enumerate(keys):
        draw.text((k * size + 4, 4), f"{state}: {view}", fill=(0, 0, 0))
    return np.asarray(canvas)


def json_safe(obj):
    """``obj`` with non-finite floats as None (JSON has no NaN) and numpy scalars as Python numbers."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def report(result: DrapeResult, source: str | None = None) -> dict:
    """The report.json of a drape: engine and version, frames, timings (compile apart), metrics, goals."""
    info = dict(result.info)
    return json_safe({"source": source, "engine": {k: info.pop(k) for k in ("engine", "newton", "warp", "solver")},
                      "run": info, "metrics": result.metrics,
                      "goals": metrics.goals(result.metrics, info.get("run_s_without_compile")),
                      "goal_values": metrics.GOALS, "frames": result.frames})


def write_outputs(mesh, result: DrapeResult, out, source: str | None = None) -> dict:
    """Write draped.obj (+ draped.mtl and texture.png when the input is textured), draped.glb, preview.png and
    report.json into ``out``, each atomically; {name: path}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    after = draped_mesh(mesh, result)
    files = {}
    uv = getattr(after.visual, "uv", None)
    if uv is not None and len(uv) == len(after.vertices):
        files["draped.obj"] = obj_text(after.vertices, after.faces, uv, mtl_name="draped.mtl").encode()
        image = getattr(getattr(after.visual, "material", None), "image", None)
        if image is not None:
            files["draped.mtl"] = mtl_text().encode()
            files["texture.png"] = png_bytes(np.asarray(image.convert("RGB")))
    else:
        files["draped.obj"] = obj_bytes(after.vertices, after.faces, header="wordrobe_lite draped garment")
    files["draped.glb"] = after.export(file_type="glb")
    files["preview.png"] = png_bytes(preview(mesh, result))
    paths = {name: atomic_write_bytes(out / name, data) for name, data in files.items()}
    paths["report.json"] = write_json(out / "report.json", report(result, source))
    return paths
