"""The arm pose of a garment: measure it, raise an A-pose garment's sleeves to the canonical T-pose and back.

The latent space is trained on T-pose garments (WordRobe's garments are unposed, arms horizontal); garments made
for a body in an A-pose (the arms lowered by 40-60 degrees: the real jacket and t-shirt of ``shared/real_garments``
at 59 and 49.5) have their sleeves where no training garment has any, and the encoder drops them.  Real garment
pipelines unpose with the body's skinning weights (WordRobe and DrapeNet use SMPL's); here the body is the proxy of
`garments.body`, so:

* `estimate_arm_angle` finds the angle below horizontal of the sleeves: the candidate arm axes from the
  shoulder joint (every degree in [-10, 70]) are scored by the garment area around them beside the torso, and the
  estimate is the centre of the range of near-best axes (on generated garments posed at 30 / 45 / 60 degrees it
  finds 29.5 / 44.5 / 59.5).  Short flared sleeves score alike over a wide range of axes (read too close to
  horizontal), so the cuffs (`cuff_angle`: the sleeve openings' plane normals) decide where they say the sleeves
  are horizontal, and the larger of the two angles is taken otherwise.  ``None`` when the garment has no sleeve
  reaching past the shoulder (tank tops, skirts).
* `set_arm_angle` turns the sleeves from one arm angle to another about the shoulder joints (the z axis through
  them): each vertex by the full angle times its *arm weight*, a logistic of (distance to the torso -
  distance to the arm) of the posed body proxy, as two-bone linear blend skinning would weight it.  Blending the
  angle rather than positions keeps a sleeve's cross-section as it was where the weight is in between (the seam
  at the shoulder), which is what linear blend skinning's "candy wrapper" loses.
* `arm_pose` decides whether the measured sleeves are lowered arms at all: drooping short sleeves of a T-pose
  garment slope down like an A-pose sleeve, and are told apart by where their cuffs end (next to the shoulder
  joint) and how they are cut (square to the sleeve).

`raise_arms` and `lower_arms` are the two directions; `garments.io.align_to_canonical` (``pose="auto"``, through
`arm_pose`) raises the arms of imported tops, and `garments.io.from_canonical` lowers a reconstruction's arms
again so that it overlays its input.
"""
from __future__ import annotations

import numpy as np

from ..geometry.mesh import face_areas, sample_surface
from ..geometry.topology import boundary_loops
from .body import body_sdf, leg_points
from .fields import tapered_capsule
from .frame import frame

#: Garments whose sleeves are within this many degrees of horizontal are left as they are.
MIN_ANGLE_DEG = 5.0
#: Softness (m) of the arm weight: the weight goes from 0.12 to 0.88 over 2 x this difference of distances.
SKIN_WIDTH = 0.02
#: The sleeve search (metres): the garment area within ``AXIS_RADIUS`` of a candidate arm axis, between
#: ``AXIS_FROM`` and ``AXIS_TO`` from the shoulder joint, counting only vertices more than ``SIDE_MARGIN`` beyond
#: the shoulder joint's |x| (not the torso); below ``MIN_SLEEVE_SHARE`` of the garment's area: no sleeves.
AXIS_RADIUS = 0.10
AXIS_FROM, AXIS_TO = 0.08, 0.45
SIDE_MARGIN = 0.06
MIN_SLEEVE_SHARE = 0.01
#: Boundary loops centred this far (m) beyond a shoulder joint's |x| are cuffs (`cuff_angle`).
CUFF_MARGIN = 0.03
#: A sleeve whose cuff centre is closer than this (m) to the shoulder joint is short cloth hanging from the
#: shoulder seam (a T-pose short sleeve drooping), not a sleeve around a lowered arm.
MIN_REACH = 0.11
#: Sleeves whose cuffs are within this (m) of the shoulder joint are short (unless the caller says otherwise).
SHORT_SLEEVE = 0.2
#: Cuffs this far (m) from the joint are clearly around a lowered arm, however they are cut: drooped T-pose
#: sleeves reach 0.03-0.10 m, the held-out real A-pose t-shirts 0.15-0.19 m (their cuffs cut square, 47-56 deg).
CLEAR_REACH = 0.14
#: Short sleeves are raised only when clearly A-pose: read at most this steep, and their cuffs cut slanted
#: against the sleeve (the cuff plane's normal at least ``SLANT_DEG`` less steep than the sleeve's axis).
MAX_SHORT_ANGLE_DEG = 65.0
SLANT_DEG = 15.0
#: Axes scoring at least this share of the best score form the plateau whose centre is the estimate.
PLATEAU = 0.97


def _vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """A third of the area of each face, gathered on its vertices (N,)."""
    out = np.zeros(len(vertices))
    np.add.at(out, faces.reshape(-1), np.repeat(face_areas(vertices, faces) / 3.0, 3))
    return out


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return tapered_capsule(p, a, b, 0.0, 0.0)


def estimate_arm_angle(mesh, fr=None) -> float | None:
    """The sleeves' angle below horizontal in degrees (0: T-pose, about 45: A-pose), or None without sleeves.

    ``mesh`` is in the canonical frame (metres; `garments.io.align_to_canonical` puts it there); ``fr`` is the body
    frame (default `frame.frame()`).  Both sides are pooled (a garment has one pose).
    """
    fr = frame() if fr is None else fr
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        return None
    area = _vertex_areas(v, f)
    beside = {side: side * v[:, 0] > fr.shoulder_half_width + SIDE_MARGIN for side in (-1, 1)}
    degrees = np.arange(-10.0, 70.5, 1.0)
    scores = np.zeros(len(degrees))
    for k, deg in enumerate(degrees):
        for side in (-1, 1):
            d = fr.with_arm_angle(float(deg)).arm_direction(side)
            s = fr.shoulder(side)
            near = beside[side] & (_segment_distance(v, s + AXIS_FROM * d, s + AXIS_TO * d) < AXIS_RADIUS)
            scores[k] += float(area[near].sum())
    if scores.max() < MIN_SLEEVE_SHARE * float(area.sum()):
        return None
    cuffs = cuff_angle(mesh, fr)
    if cuffs is not None and cuffs < MIN_ANGLE_DEG:
        return cuffs  # square cuffs say T-pose: a short flared sleeve scores alike over many axes (below)
    # the centre of the plateau of near-best axes: a sleeve wider than the search radius keeps the best score over
    # a range of angles, and the argmax alone sits at the range's end (biased 1-5 degrees towards horizontal)
    plateau = float(degrees[scores >= PLATEAU * scores.max()].mean())
    # a short sleeve fills little of the axis, and its score reads too close to horizontal; slanted real cuffs read
    # too close to horizontal as well: the larger of the two
    return float(np.clip(plateau if cuffs is None else max(plateau, cuffs), -10.0, 70.0))


def cuff_angle(mesh, fr=None) -> float | None:
    """The sleeves' angle below horizontal read from their cuffs, or None without cuffs: the mean over the boundary
    loops centred beyond the shoulder joints (by more than ``CUFF_MARGIN``) of the angle of each loop's plane normal
    (its points' least-variance axis), weighted by the loop's length.

    Exact where a cuff is cut square to its sleeve (every generated garment: within 0.5 degrees at 0 and 45), but
    real cuffs are often cut at a slant (the real t-shirt's read 28 degrees where its sleeves hang at about 50), so
    `estimate_arm_angle` uses them only to recognise the T-pose.
    """
    fr = frame() if fr is None else fr
    v = np.asarray(mesh.vertices, dtype=np.float64)
    num = den = 0.0
    for loop in boundary_loops(mesh):
        p = v[np.asarray(loop)]
        c = p.mean(0)
        side = 1 if c[0] > 0 else -1
        if side * c[0] < fr.shoulder_half_width + CUFF_MARGIN or len(p) < 3:
            continue
        n = np.linalg.eigh(np.cov((p - c).T))[1][:, 0]
        if n @ (c - fr.shoulder(side)) < 0:
            n = -n
        angle = float(np.degrees(np.arctan2(-n[1], side * n[0])))
        if not -10.0 <= angle <= 70.0:  # an opening cut level with the hem (a long sleeve lowered past it), not a cuff
            continue
        length = float(np.linalg.norm(np.diff(np.vstack([p, p[:1]]), axis=0), axis=1).sum())
        num += length * angle
        den += length
    return num / den if den > 0 else None


def _cuff_loops(mesh, fr):
    """The boundary loops centred beyond the shoulder joints by more than ``CUFF_MARGIN``: (side, points)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    for loop in boundary_loops(mesh):
        p = v[np.asarray(loop)]
        c = p.mean(0)
        side = 1 if c[0] > 0 else -1
        if side * c[0] >= fr.shoulder_half_width + CUFF_MARGIN and len(p) >= 3:
            yield side, p


def sleeve_reach(mesh, fr=None) -> float | None:
    """Mean distance (m) from the shoulder joint to the centres of the sleeve cuffs, or None without cuffs."""
    fr = frame() if fr is None else fr
    d = [float(np.linalg.norm(p.mean(0) - fr.shoulder(side))) for side, p in _cuff_loops(mesh, fr)]
    return float(np.mean(d)) if d else None


def arm_pose(mesh, fr=None, short: bool | None = None) -> tuple[float | None, str]:
    """(angle to raise the arms by, or None to leave them; why), for a garment in the canonical frame.

    `estimate_arm_angle` reads drooping short sleeves of a T-pose garment as lowered arms: cloth hanging from
    the shoulder seam slopes down like an A-pose sleeve.  Two cues tell them apart:

    * where the cuffs are: a sleeve around a lowered arm keeps its length from the shoulder joint, while cloth
      turning down about the shoulder seam (above and outside the joint) swings its cuff in, next to the joint
      (T-pose short sleeves of 12-17 cm drooped by 40-70 degrees: cuffs 0.03-0.10 m from the joint or inside the
      shoulder; A-pose sleeves 0.12 m and more, the real A-pose t-shirt 0.15).  Sleeves reaching less than
      ``MIN_REACH`` are left.
    * how the cuffs are cut: a T-pose sleeve's hem is square to the horizontal sleeve and turns down with the
      cloth (its normal as steep as the sleeve), while a short sleeve made for a lowered arm has its hem cut
      slanted, closer to the body side (the real t-shirt: sleeve 49.5 degrees, cuffs 28).  Short sleeves
      (``short``, default: cuffs within ``SHORT_SLEEVE`` of the joint) are raised only with cuffs slanted by
      ``SLANT_DEG`` or more and read no steeper than ``MAX_SHORT_ANGLE_DEG`` (an A-pose lowers the arms 40-60
      degrees; hanging cloth reads steeper).  Square-cut short sleeves turned down are ambiguous and stay, unless
      their cuffs reach ``CLEAR_REACH`` from the joint, where no drooping cloth gets.
    """
    fr = frame() if fr is None else fr
    angle = estimate_arm_angle(mesh, fr)
    if angle is None:
        return None, "no sleeves found"
    if angle < MIN_ANGLE_DEG:
        return None, f"T-pose already (sleeves {angle:.1f} deg below horizontal)"
    reach = sleeve_reach(mesh, fr)
    if reach is None or reach < MIN_REACH:
        where = "no cuff past the shoulder" if reach is None else f"cuffs {reach:.2f} m from the shoulder joint"
        return None, (f"T-pose kept: the sleeves slope {angle:.1f} deg down but {where}, so they are short cloth "
                      "drooping from the shoulder seam, not lowered arms")
    if ((reach < SHORT_SLEEVE) if short is None else short) and reach < CLEAR_REACH:
        cuffs = cuff_angle(mesh, fr)
        if angle > MAX_SHORT_ANGLE_DEG:
            return None, (f"T-pose kept: short sleeves hanging {angle:.1f} deg down, steeper than an A-pose: "
                          "drooping cloth")
        if cuffs is None or cuffs > angle - SLANT_DEG:
            return None, (f"T-pose kept: short sleeves sloping {angle:.1f} deg down with square-cut cuffs "
                          f"({'none found' if cuffs is None else f'{cuffs:.1f} deg'}): a T-pose sleeve drooping, "
                          "not clearly an A-pose")
    return angle, f"arms raised from {angle:.1f} deg below horizontal to the T-pose"


def arm_weights(vertices, angle_deg: float, fr=None) -> np.ndarray:
    """Per vertex ``(N,)`` in [0, 1]: how much it moves with its side's arm when the arms are at ``angle_deg``
    (a logistic of distance to the torso minus distance to the arm, on the posed body proxy)."""
    fr = (frame() if fr is None else fr).with_arm_angle(float(angle_deg))
    p = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    d_torso = body_sdf(p, fr, arms=False)
    side = np.where(p[:, 0] >= 0, 1, -1)
    d_arm = np.full(len(p), np.inf)
    for s in (-1, 1):
        m = side == s
        tip = fr.shoulder(s) + (fr.arm_length + fr.hand_length) * fr.arm_direction(s)
        d_arm[m] = _segment_distance(p[m], fr.shoulder(s), tip) - fr.upper_arm_radius
    return 1.0 / (1.0 + np.exp(-np.clip((d_torso - d_arm) / SKIN_WIDTH, -50, 50)))


def set_arm_angle(vertices, from_deg: float, to_deg: float, fr=None) -> np.ndarray:
    """Vertices ``(N, 3)`` with the sleeves turned from arm angle ``from_deg`` to ``to_deg`` (module docstring)."""
    fr = frame() if fr is None else fr
    p = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    w = arm_weights(p, from_deg, fr)
    side = np.where(p[:, 0] >= 0, 1.0, -1.0)
    # raising a left arm (+X) is a counter-clockwise turn about +Z, a right arm's a clockwise one
    theta = np.radians(float(from_deg) - float(to_deg)) * w * side
    pivot = np.stack([side * fr.shoulder_half_width, np.full(len(p), fr.shoulder_y), np.zeros(len(p))], axis=1)
    rel = p - pivot
    c, s = np.cos(theta), np.sin(theta)
    out = p.copy()
    out[:, 0] = pivot[:, 0] + c * rel[:, 0] - s * rel[:, 1]
    out[:, 1] = pivot[:, 1] + s * rel[:, 0] + c * rel[:, 1]
    return out


def raise_arms(vertices, angle_deg: float, fr=None) -> np.ndarray:
    """An A-pose garment's vertices (sleeves at ``angle_deg``) in the T-pose."""
    return set_arm_angle(vertices, angle_deg, 0.0, fr)


def lower_arms(vertices, angle_deg: float, fr=None) -> np.ndarray:
    """A T-pose garment's vertices with the sleeves lowered to ``angle_deg`` (the inverse of `raise_arms`, up to
    the blend at the shoulder)."""
    return set_arm_angle(vertices, 0.0, angle_deg, fr)


# ------------------------------------------------------------------------------------------------------ legs
#: The stance of the legs: trousers made for a body standing with its feet apart (MakeHuman's, about 7 degrees
#: out from vertical) have their legs where no training garment has any (the canonical body's legs splay 1.9
#: degrees, `garments.body.LEG_SPLAY`).  Legs read within this many degrees of the body's are left as they are.
MIN_LEG_DELTA_DEG = 1.5
#: Leg stances beyond this (degrees out from vertical) are not trousers standing on a body: nothing is turned.
MAX_LEG_ANGLE_DEG = 20.0
#: The leg weight goes from 0 at the hip joints' height to 1 this far (m) below them (smoothstep), and changes
#: side over this half-width (m) around the mid-plane (tanh), so the crotch seam moves without tearing.
LEG_BLEND, LEG_SIDE_BLEND = 0.15, 0.02
#: Leg centres are measured in slices from this far (m) above the hem to this far below the crotch.
LEG_HEM_MARGIN, LEG_CROTCH_MARGIN = 0.03, 0.08
#: Fewer than this many slices with two leg tubes: no legs to read.
MIN_LEG_SLICES = 4


def body_leg_angle(fr=None) -> float:
    """The canonical body's leg axis, degrees out from vertical (hip joint -> knee, `garments.body.leg_points`)."""
    hip, knee, _ = leg_points(frame() if fr is None else fr, 1)
    return float(np.degrees(np.arctan2(knee[0] - hip[0], hip[1] - knee[1])))


def _hip_pivot_y(fr) -> float:
    return float(leg_points(fr, 1)[0][1])


def estimate_leg_angle(mesh, fr=None, samples: int = 40_000) -> float | None:
    """How far the legs of a garment stand out from vertical, in degrees (the mean of both legs), or None when the
    mesh has no two separate legs (a skirt, a dress, a top) or they are too short to read.

    In slices 2 cm apart from just above the hem to below the crotch, each leg's centre is the mean x of the surface
    on its side of the mid-plane (a tube's samples are centred on its axis); a line through the centres gives the
    angle.  ``mesh`` is in the canonical frame."""
    fr = frame() if fr is None else fr
    if len(mesh.faces) == 0:
        return None
    p = sample_surface(mesh, int(samples), 0)[0]
    lo = float(p[:, 1].min())
    top = min(_hip_pivot_y(fr), float(p[:, 1].max())) - LEG_CROTCH_MARGIN
    ys, cs = [], {-1: [], 1: []}
    for y in np.arange(lo + LEG_HEM_MARGIN, top, 0.02):
        s = p[np.abs(p[:, 1] - y) < 0.01]
        if len(s) < 40 or (np.abs(s[:, 0]) < 0.01).sum() > 2:  # cloth across the mid-plane: no two legs here
            continue
        ys.append(y)
        for side in (-1, 1):
            on = s[side * s[:, 0] > 0, 0]
            cs[side].append(float(np.abs(on).mean()) if len(on) else np.nan)
    if len(ys) < MIN_LEG_SLICES:
        return None
    ys = np.asarray(ys)
    angles = []
    for side in (-1, 1):
        c = np.asarray(cs[side])
        ok = np.isfinite(c)
        if ok.sum() < MIN_LEG_SLICES:
            return None
        slope = np.polyfit(ys[ok], c[ok], 1)[0]  # d|x|/dy: negative when the feet stand apart
        angles.append(float(np.degrees(np.arctan(-slope))))
    return float(np.mean(angles))


def set_leg_angle(vertices, from_deg: float, to_deg: float, fr=None) -> np.ndarray:
    """Vertices ``(N, 3)`` with the legs turned about the hip joints (the z axis through them) from a stance of
    ``from_deg`` to ``to_deg`` out from vertical: each vertex by the angle times its leg weight (`LEG_BLEND`,
    `LEG_SIDE_BLEND`), the skinning of a hip joint."""
    fr = frame() if fr is None else fr
    p = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    pivot_y = _hip_pivot_y(fr)
    t = np.clip((pivot_y - p[:, 1]) / LEG_BLEND, 0.0, 1.0)
    side = np.tanh(p[:, 0] / LEG_SIDE_BLEND)
    # turning a left (+X) leg outward is a counter-clockwise turn about +Z through its hip joint
    theta = np.radians(float(to_deg) - float(from_deg)) * t * t * (3 - 2 * t) * side
    pivot_x = np.sign(p[:, 0]) * fr.leg_offset_x
    rx, ry = p[:, 0] - pivot_x, p[:, 1] - pivot_y
    c, s = np.cos(theta), np.sin(theta)
    out = p.copy()
    out[:, 0] = pivot_x + c * rx - s * ry
    out[:, 1] = pivot_y + s * rx + c * ry
    return out


def leg_pose(mesh, fr=None) -> tuple[float | None, str]:
    """``(angle, how)``: the legs' stance when it should be turned to the body's (`estimate_leg_angle`), else None
    with the reason."""
    fr = frame() if fr is None else fr
    angle = estimate_leg_angle(mesh, fr)
    if angle is None:
        return None, "no two legs found"
    target = body_leg_angle(fr)
    if abs(angle - target) < MIN_LEG_DELTA_DEG:
        return None, f"legs kept: they stand {angle:.1f} deg out, the body's {target:.1f}"
    if not -5.0 < angle < MAX_LEG_ANGLE_DEG:
        return None, f"legs kept: a stance of {angle:.1f} deg out is no body's"
    return angle, f"legs turned from {angle:.1f} to the body's {target:.1f} deg out from vertical"
