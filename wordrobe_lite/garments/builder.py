"""Garment geometry: each garment is the zero level set of a "garment volume" field, cut open.

Construction (notebook 00 walks through it):

1. **Volume.**  A smooth implicit solid built from the landmarks of `frame.Frame` that contains the body
   proxy (`body.py`) plus some ease: an elliptic torso sweep (chest/waist/hip sections grown by
   ``torso_ease``) blended with a shoulder capsule; sleeves as tubes along ``frame.arm_direction`` (so an
   A-pose follows the arms); a flared elliptic cone enclosing both legs for skirts and dress skirts; a pelvis
   sweep with two leg tubes (a smooth crotch) for pants and jumpsuits; an ellipsoid around the head for hoods.
2. **Fine detail.**  Displacements of a few millimetres to centimetres are added to the field: folds
   (sums of plane waves), drape folds that grow towards a skirt's hem, knife pleats, panel bulges with seam
   ridges, sleeve/knee wrinkles and a raised waistband.  They are small against the curvature, so the level
   set stays clean, and they make a decimated-and-smoothed copy genuinely coarser than the fine mesh.
3. **Clearance.**  The final field is ``smin(volume, body_sdf - EASE)``: the solid always contains the
   body grown by `EASE`, so the garment surface is outside the body by construction and, being a level set
   of one field, cannot self-intersect.
4. **Openings.**  A "keep" field (positive = keep) is the minimum of one function per opening: planes for
   hems and waists, a plane-plus-cylinder around the arm axis for sleeve ends and armholes, a neckline profile
   (crew / v / scoop / boat / square, front and back depth), a front slab for jackets that joins the neck
   and hem openings into one loop, and a front window for a hood's face opening.  `generator.build_garment`
   extracts the level set with marching cubes and clips it with `topology.clip_by_field`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import body, fields
from .frame import Frame
from .params import FEATURES

#: Minimum clearance (m) between garment and body proxy guaranteed by the field construction.
EASE = 0.007


@dataclass
class Design:
    """A garment volume ready for meshing: its field, its keep field and a bounding box (metres)."""

    volume: Callable[[np.ndarray], np.ndarray]      # garment solid (negative inside), before clearance
    keep: Callable[[np.ndarray], np.ndarray]        # positive where the surface is kept
    lo: np.ndarray                                  # grid box corner (3,)
    hi: np.ndarray                                  # grid box corner (3,)
    fr: Frame = field(repr=False, default=None)
    max_disp: float = 0.0                           # largest outward displacement (m)
    arms: bool = True                               # whether the clearance includes the arms

    def field(self, p: np.ndarray) -> np.ndarray:
        """The garment field: the volume united with the body grown by `EASE` (smooth union).

        Skirts and pants leave the arms out, so that lowered arms (A-pose) never merge into them.
        """
        return fields.smin(self.volume(p), body.body_sdf(p, self.fr, arms=self.arms) - EASE, 0.01)


class _Box:
    """Running axis-aligned bounding box of the garment's kept parts."""

    def __init__(self):
        self.lo = np.full(3, np.inf)
        self.hi = np.full(3, -np.inf)

    def add(self, lo, hi):
        self.lo = np.minimum(self.lo, lo)
        self.hi = np.maximum(self.hi, hi)

    def add_segment(self, a, b, r):
        a, b = np.asarray(a, float), np.asarray(b, float)
        self.add(np.minimum(a, b) - r, np.maximum(a, b) + r)


def _waves(rng: np.random.Generator, n: int, wavelength: float, amplitude: float, axis=None, spread=0.25):
    """Random plane waves: wave vectors (n, 3), phases (n,), amplitudes (n,).

    Without ``axis`` the wave vectors are horizontal (vertical folds); with ``axis`` they point mostly along it
    (ring wrinkles around a sleeve or leg).
    """
    if axis is None:
        ang = rng.uniform(0, 2 * np.pi, n)
        dirs = np.stack([np.cos(ang), rng.uniform(-spread, spread, n), np.sin(ang)], 1)
    else:
        dirs = np.asarray(axis, float)[None, :] + rng.normal(0, spread, (n, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    lam = wavelength * rng.uniform(0.7, 1.4, n)
    k = dirs * (2 * np.pi / lam)[:, None]
    phase = rng.uniform(0, 2 * np.pi, n)
    amp = amplitude * rng.uniform(0.5, 1.0, n) / np.sqrt(n / 2.0)
    return k, phase, amp


def _wave_sum(p: np.ndarray, waves) -> np.ndarray:
    k, phase, amp = waves
    return np.sin(p @ k.T + phase) @ amp


def _angle(p: np.ndarray) -> np.ndarray:
    """Azimuth around the body axis, 0 at the front (+Z), +pi/2 at the left side (+X)."""
    return np.arctan2(p[:, 0], p[:, 2])


def _seam_ridge(p: np.ndarray, angles, height: float, width: float = 0.008) -> np.ndarray:
    """Narrow raised ridges along vertical seams at the given azimuths."""
    theta = _angle(p)
    r = np.hypot(p[:, 0], p[:, 2])
    out = np.zeros(len(p))
    for a in angles:
        d = np.angle(np.exp(1j * (theta - a)))          # wrapped angular distance
        out = np.maximum(out, np.exp(-((r * d) / width) ** 2))
    return height * out


def _band(y: np.ndarray, y0: float, y1: float, edge: float = 0.008) -> np.ndarray:
    """1 inside [y0, y1], smooth 0 outside (waistbands)."""
    return fields.smoothstep(y0 - edge, y0, y) * fields.smoothstep(y1 + edge, y1, y)


#: Narrowest shoulder strap (m) left between a neck opening and an armhole.
MIN_STRAP = 0.035


def _neckline_keep(p: np.ndarray, fr: Frame, shape: str, depth: float, width: float,
                   max_width: float = np.inf) -> np.ndarray:
    """Keep field of a neck opening: remove ``|x| < W(y)`` above the neckline curve (and the head).

    ``max_width`` caps the half width (sleeveless garments keep a shoulder strap of `MIN_STRAP`).
    """
    top = fr.shoulder_y - 0.02                     # where the neckline meets the shoulder line
    if shape == "crew":
        depth = min(depth, 0.07)
    elif shape == "boat":
        depth, width = min(depth, 0.05), width + 0.025
    width = min(width, max_width)
    back_depth = 0.005 + 0.12 * depth
    x, y, z = np.abs(p[:, 0]), p[:, 1], p[:, 2]
    d = np.where(z >= 0, depth, back_depth)
    u = np.clip((y - (top - d)) / d, 0.0, 1.0)
    if shape == "v":
        prof = u
    elif shape == "square":
        prof = np.minimum(1.0, 6.0 * u)
    else:
        prof = np.sqrt(1.0 - (1.0 - u) ** 2)
    front_shape = width * prof
    back_shape = width * np.sqrt(1.0 - (1.0 - u) ** 2)
    w = np.where(z >= 0, front_shape, back_shape)
    # above the chin the head (grown by EASE) is removed too
    w = np.where(y > fr.chin_y + 0.015, np.maximum(w, body.head_radii(fr)[0] + EASE + 0.015), w)
    return np.maximum(x - w, (top - d) - y)


def _arm_cut_keep(p: np.ndarray, fr: Frame, side: int, s_cut: float, radius: float) -> np.ndarray:
    """Keep field removing everything beyond ``s_cut`` along one arm and within ``radius`` of its axis."""
    s, perp = fields.axis_coords(p, fr.shoulder(side), fr.arm_direction(side))
    return np.maximum(s_cut - s, perp - radius)


def _armhole_keep(p: np.ndarray, fr: Frame, side: int, s_cut: float, radius: float) -> np.ndarray:
    """Keep field of a sleeveless armhole: the arm cut, never closer to the neck than in the T-pose."""
    x_min = fr.shoulder_half_width + s_cut        # where the T-pose cut plane sits
    return np.maximum(_arm_cut_keep(p, fr, side, s_cut, radius), x_min - side * p[:, 0])


def _arm_radius_knots(fr: Frame):
    s = np.array([0.0, fr.upper_arm_length, fr.arm_length, fr.arm_length + fr.hand_length])
    r = np.array([fr.upper_arm_radius, fr.elbow_radius, fr.wrist_radius, 0.7 * fr.wrist_radius])
    return s, r


# ----------------------------------------------------------------------------------------------------
# parts
# ----------------------------------------------------------------------------------------------------
def _torso(P: dict, fr: Frame, kind: str, y0: float, rng, box: _Box):
    """Bodice/torso solid (with shoulders) and its fold displacement."""
    ys, hw, hd = body.torso_profile(fr)          # crotch, hip, waist, chest, shoulder
    e = P["torso_ease"]
    w_chest = hw[3] + e
    if kind == "dress":                          # fitted bodice
        gw = hw + e
        gw[2] = hw[2] + 0.6 * e + 0.006
    else:                                        # straight cut
        w_low = max(hw[1] + 0.6 * e + 0.012, w_chest - 0.01)
        gw = np.array([w_low, w_low, max(hw[2] + e, w_chest - 0.02), w_chest, 0.92 * hw[3] + e])
    gd = hd + 0.8 * e + 0.006
    gd[4] = hd[4] + 0.8 * e + 0.015
    knots = np.concatenate([[ys[0] - 0.3], ys])
    gw = np.concatenate([[gw[0]], gw])
    gd = np.concatenate([[gd[0]], gd])
    y1 = fr.shoulder_y + 0.03
    r_sh = 1.1 * fr.upper_arm_radius + 0.012 + 0.3 * e
    box.add([-gw.max(), y0, -gd.max()], [gw.max(), y1, gd.max()])
    box.add_segment(fr.shoulder(-1), fr.shoulder(1), r_sh)
    waves = _waves(rng, 6, P["fold_wavelength"], P["fold_amplitude"])

    def f(p):
        d = fields.elliptic_sweep(p, knots, gw, gd, y0, y1, rounding=0.04)
        d = fields.smin(d, fields.tapered_capsule(p, fr.shoulder(-1), fr.shoulder(1), r_sh, r_sh), 0.06)
        disp = _wave_sum(p, waves) * fields.smoothstep(fr.shoulder_y, fr.chest_y, p[:, 1])
        disp += _seam_ridge(p, (np.pi / 2, -np.pi / 2), 0.002)      # side seams
        return d - disp

    return f


def _sleeve(P: dict, fr: Frame, side: int, rng, box: _Box):
    """One sleeve tube along the arm, its end cut (keep field) and its wrinkles."""
    L = P["sleeve_length"] * fr.arm_length
    sk, rk = _arm_radius_knots(fr)
    s = np.linspace(-0.08, L + 0.06, 48)
    r = np.interp(s, sk, rk) + P["sleeve_ease"]
    r += 0.035 * fields.smoothstep(0.1, -0.08, s)                        # roomy armpit
    r += P["sleeve_flare"] * fields.smoothstep(0.35 * L, L, s)
    r_end = float(np.interp(L, s, r))
    radius = r_end + 0.6 * P["fold_amplitude"] + 0.02
    sh, dr = fr.shoulder(side), fr.arm_direction(side)
    box.add_segment(sh, sh + L * dr, r.max() + 0.01)
    waves = _waves(rng, 4, 0.6 * P["fold_wavelength"], 0.6 * P["fold_amplitude"], axis=dr)

    def f(p):
        d = fields.tube(p, sh, dr, s[0], s[-1], s, r)
        sa, _ = fields.axis_coords(p, sh, dr)
        return d - _wave_sum(p, waves) * fields.smoothstep(0.04, 0.14, sa)

    def keep(p):
        return _arm_cut_keep(p, fr, side, L, radius)

    return f, keep


def _hood(P: dict, fr: Frame, box: _Box):
    """Hood ellipsoid around the head, its face-opening keep field and centre seam."""
    c = body.head_center(fr) + np.array([0.0, 0.012, -0.03])
    radii = body.head_radii(fr) + EASE + np.array([0.012, 0.01, 0.02]) + P["hood_size"] * np.array([0.6, 1.0, 1.0])
    box.add(c - radii, c + radii)
    wx = P["face_opening"] * radii[0]
    wy = P["face_opening"] * radii[1] * 1.05
    yc = c[1] - 0.015

    def f(p):
        d = fields.ellipsoid(p, c, radii)
        ridge = 0.0025 * np.exp(-(p[:, 0] / 0.008) ** 2) * (p[:, 2] < c[2] + 0.6 * radii[2])
        return d - ridge

    def keep(p):
        ell = (np.hypot(p[:, 0] / wx, (p[:, 1] - yc) / wy) - 1.0) * min(wx, wy)
        return np.maximum(ell, 0.0 - p[:, 2])

    return f, keep, yc


def _skirt(P: dict, fr: Frame, y_top: float, waist_w: float, waist_d: float, rng, box: _Box):
    """Flared elliptic cone from the waist to below the hem, with drape folds, pleats and panel seams."""
    hem = P["hem_y"]
    flare = P["flare"]
    hip_w = fr.hip_half_width + 0.014 + 0.15 * flare
    hip_d = fr.hip_half_depth + 0.014 + 0.12 * flare
    span = max(fr.hip_y - hem, 1e-3)
    knots = np.array([hem - 0.3, hem, fr.hip_y, fr.waist_y, fr.waist_y + 0.3])
    grow = (fr.hip_y - knots[:2]) / span
    gw = np.array([hip_w + flare * grow[0], hip_w + flare * grow[1], hip_w, waist_w, waist_w])
    gd = np.array([hip_d + 0.8 * flare * grow[0], hip_d + 0.8 * flare * grow[1], hip_d, waist_d, waist_d])
    y0 = hem - 0.06
    box.add([-gw[1], hem, -gd[1]], [gw[1], y_top, gd[1]])
    n_panels = int(P["panels"])
    seams = [np.pi / 2 + 2 * np.pi * k / n_panels for k in range(n_panels)]
    fold_m = rng.integers(4, 11, size=3)
    fold_phase = rng.uniform(0, 2 * np.pi, size=3)
    fold_amp = (P["fold_amplitude"] + 0.1 * flare) * rng.uniform(0.6, 1.0, size=3) / np.sqrt(1.5)
    n_pleats = int(P["pleats"])
    bulge = min(0.012, 0.05 * flare + 0.002)

    def f(p):
        d = fields.elliptic_sweep(p, knots, gw, gd, y0, y_top + 0.3, rounding=0.03)
        y = p[:, 1]
        theta = _angle(p)
        g = fields.smoothstep(fr.hip_y, hem, y)                  # 0 at the hip, 1 at the hem
        disp = g * (np.cos(fold_m[:, None] * theta[None, :] + fold_phase[:, None]).T @ fold_amp)
        if n_pleats:
            t = (n_pleats * (theta + np.pi) / (2 * np.pi)) % 1.0     # knife pleats: sawtooth around
            saw = fields.smoothstep(0.0, 0.85, t) - fields.smoothstep(0.85, 1.0, t)
            disp += P["pleat_depth"] * fields.smoothstep(fr.hip_y - 0.02, fr.hip_y - 0.2, y) * saw
        if n_panels > 1:
            disp += bulge * g * 0.5 * (1.0 - np.cos(n_panels * (theta - seams[0])))
        disp += _seam_ridge(p, seams, 0.0025)
        return d - disp

    return f, float(np.max(np.abs(fold_amp)) * 3 + P.get("pleat_depth", 0) + bulge + 0.003)


def _pants(P: dict, fr: Frame, y_top: float, waist_w: float, waist_d: float, rng, box: _Box):
    """Pelvis sweep plus two straight-sided leg tubes (smooth crotch), with knee wrinkles and side seams."""
    hem = P["hem_y"]
    inner = 0.012
    ys, hw, hd = body.torso_profile(fr)
    pw = np.array([hw[1] + 0.015, hw[1] + 0.02 + 0.3 * P["leg_ease"], waist_w, waist_w])
    pd = np.array([hd[1] + 0.012, hd[1] + 0.016 + 0.2 * P["leg_ease"], waist_d, waist_d])
    pk = np.array([fr.crotch_y, fr.hip_y, fr.waist_y, fr.waist_y + 0.3])
    y_leg_top = fr.crotch_y + 0.06
    yb = hem - 0.06
    yk = np.linspace(yb, y_leg_top, 40)
    legs = []
    for side in (-1, 1):
        hip, knee, ankle = body.leg_points(fr, side)
        # body leg axis x and radius as functions of y
        bx = np.interp(yk, [ankle[1], knee[1], hip[1]], [ankle[0], knee[0], hip[0]])
        br = np.interp(yk, [ankle[1], knee[1], hip[1]], [fr.ankle_radius, fr.knee_radius, fr.thigh_radius])
        r = np.maximum(br + inner, fr.knee_radius + P["leg_ease"])
        r = np.maximum(r, br + 0.02 * fields.smoothstep(fr.knee_y, fr.crotch_y, yk))
        cx = bx + side * (r - br - inner)             # extra room goes outwards: legs stay apart
        legs.append((cx, r))
        box.add([cx.min() - r.max(), hem, -r.max()], [cx.max() + r.max(), y_leg_top, r.max()])
    box.add([-pw.max(), fr.crotch_y - 0.05, -pd.max()], [pw.max(), y_top, pd.max()])
    waves = _waves(rng, 3, 0.5 * P["fold_wavelength"], 0.5 * P["fold_amplitude"], axis=(0, 1, 0), spread=0.3)

    def f(p):
        y = p[:, 1]
        both = None
        for side, (cx, r) in zip((-1, 1), legs):
            x = p[:, 0] - np.interp(y, yk, cx)
            rr = np.interp(y, yk, r)
            leg = fields.extrude(np.hypot(x, p[:, 2]) - rr, np.maximum(yb - y, y - y_leg_top))
            ang = np.arctan2(x, p[:, 2])
            ridge = 0.002 * (np.exp(-((rr * (np.abs(ang) - np.pi / 2)) / 0.007) ** 2))
            knee = _wave_sum(p, waves) * np.exp(-((y - fr.knee_y) / 0.12) ** 2)
            leg = leg - ridge - knee * (y < y_leg_top)
            both = leg if both is None else np.minimum(both, leg)     # no blend: the legs stay apart
        d = fields.elliptic_sweep(p, pk, pw, pd, fr.crotch_y - 0.02, y_top + 0.3, rounding=0.03)
        return fields.smin(d, both, 0.05)

    return f


# ----------------------------------------------------------------------------------------------------
def _waist_garment_top(P: dict, fr: Frame, hw, hd, has_waistband: bool, waistband):
    """Top of a garment that starts at the waist (skirts, pants): its height, waist semi-axes and waistband."""
    y_top = fr.waist_y + P["rise"]
    ww, wd = hw[2] + P["waist_ease"], hd[2] + P["waist_ease"]
    if has_waistband:
        waistband = (y_top - P["waistband_height"], y_top + 0.05, P["waistband_thickness"])
    return y_top, ww, wd, waistband


def build(category: str, P: dict, fr: Frame, rng: np.random.Generator) -> Design:
    """The `Design` (volume, keep field, grid box) of one garment with parameters ``P`` on frame ``fr``."""
    ft = FEATURES[category]
    box = _Box()
    parts: list[Callable] = []
    keeps: list[Callable] = []
    ys, hw, hd = body.torso_profile(fr)
    max_disp = P["fold_amplitude"] * 1.5 + 0.004
    y_lo = y_hi = None
    waistband = None            # (y0, y1, thickness)

    if ft.kind in ("top", "dress", "jumpsuit"):
        if ft.kind == "top":
            y0 = P["hem_y"] - 0.06
        elif ft.kind == "dress":
            y0 = fr.waist_y - 0.08
        else:                                    # jumpsuit: the bodice ends inside the pelvis part
            y0 = fr.waist_y - 0.03
        parts.append(_torso(P, fr, ft.kind, y0, rng, box))
        for side in (-1, 1):
            if ft.sleeves:
                f, k = _sleeve(P, fr, side, rng, box)
                parts.append(f)
                keeps.append(k)
            else:
                keeps.append(lambda p, s=side: _armhole_keep(p, fr, s, P["strap_offset"], P["armhole_depth"]))
        if ft.hood:
            f, k, face_y = _hood(P, fr, box)
            parts.append(f)
            keeps.append(k)
            y_hi = box.hi[1]
        else:
            max_w = np.inf if ft.sleeves else fr.shoulder_half_width + P["strap_offset"] - MIN_STRAP
            keeps.append(lambda p: _neckline_keep(p, fr, P["neckline"], P["neck_depth"], P["neck_width"], max_w))
            y_hi = fr.chin_y
            face_y = fr.chin_y
        if ft.front_open:
            g = 0.5 * P["front_gap"]
            keeps.append(lambda p: np.maximum.reduce([np.abs(p[:, 0]) - g, -p[:, 2], p[:, 1] - face_y]))
        if ft.kind == "top":
            keeps.append(lambda p: p[:, 1] - P["hem_y"])
            y_lo = P["hem_y"]

    if ft.kind in ("dress", "skirt"):
        if ft.kind == "skirt":
            y_top, ww, wd, waistband = _waist_garment_top(P, fr, hw, hd, ft.waistband, waistband)
            keeps.append(lambda p: y_top - p[:, 1])
            y_hi = y_top
        else:
            y_top = fr.waist_y + 0.04
            ww, wd = hw[2] + 0.6 * P["torso_ease"] + 0.006, hd[2] + 0.8 * P["torso_ease"] + 0.006
            if ft.waistband:
                h = P["waistband_height"]
                waistband = (fr.waist_y - 0.5 * h, fr.waist_y + 0.5 * h, P["waistband_thickness"])
        f, md = _skirt(P, fr, y_top, ww, wd, rng, box)
        parts.append(f)
        max_disp = max(max_disp, md)
        keeps.append(lambda p: p[:, 1] - P["hem_y"])
        y_lo = P["hem_y"]

    if ft.kind in ("pants", "jumpsuit"):
        if ft.kind == "pants":
            y_top, ww, wd, waistband = _waist_garment_top(P, fr, hw, hd, ft.waistband, waistband)
            keeps.append(lambda p: y_top - p[:, 1])
            y_hi = y_top
        else:
            y_top = fr.waist_y
            e = P["torso_ease"]                  # same waist section as the bodice: no step between them
            ww, wd = max(hw[2] + e, hw[3] + e - 0.02), hd[2] + 0.8 * e + 0.006
            if ft.waistband:
                h = P["waistband_height"]
                waistband = (fr.waist_y - 0.5 * h, fr.waist_y + 0.5 * h, P["waistband_thickness"])
        parts.append(_pants(P, fr, y_top, ww, wd, rng, box))
        keeps.append(lambda p: p[:, 1] - P["hem_y"])
        y_lo = P["hem_y"]

    if waistband is not None:
        max_disp += waistband[2]

    def volume(p):
        d = parts[0](p)
        for f in parts[1:]:
            d = fields.smin(d, f(p), 0.05)
        if waistband is not None:
            wb0, wb1, th = waistband
            d = d - th * _band(p[:, 1], wb0, wb1)
        return d

    def keep(p):
        return np.minimum.reduce([k(p) for k in keeps])

    pad = 0.03 + max_disp
    lo, hi = box.lo - pad, box.hi + pad
    lo[1] = max(lo[1], y_lo - 0.04)
    hi[1] = min(hi[1], y_hi + 0.04)
    return Design(volume=volume, keep=keep, lo=lo, hi=hi, fr=fr, max_disp=max_disp,
                  arms=ft.kind not in ("skirt", "pants"))
