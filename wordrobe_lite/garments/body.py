"""The body proxy: a smooth union of simple solids placed on the canonical frame's landmarks.

Garments are built around this proxy (notebook 00): every garment volume contains the body grown by a small
ease, so a garment surface never enters the body.  The proxy is

* a torso: an elliptic sweep through the hip, waist and chest sections of `frame.Frame`, capped at the
  crotch and at the shoulder line, blended with a capsule joining the two shoulder joints;
* a neck capsule and a head ellipsoid;
* per arm: tapered capsules shoulder -> elbow -> wrist -> fingertips along ``frame.arm_direction`` (so an
  A-pose body follows ``arm_angle_deg``);
* per leg: tapered capsules hip joint -> knee -> ankle and a foot capsule reaching the floor.

Solids are blended with the polynomial smooth minimum (`fields.smin`).  `body_sdf` is therefore a signed
distance *estimate* in metres (exact on the capsules away from blends) - negative inside.
"""
from __future__ import annotations

import numpy as np
import trimesh
from skimage.measure import marching_cubes

from . import fields
from .frame import Frame, frame

#: Blend radius (m) between body parts.
BLEND = 0.03
#: Sideways shift of knees/ankles from the hip joints (legs splay slightly, as in a standing pose).
LEG_SPLAY = 0.012


def _frame(fr: Frame | None) -> Frame:
    return frame() if fr is None else fr


def torso_profile(fr: Frame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knots (y, half width, half depth) of the body's torso sections, crotch to shoulders."""
    ys = np.array([fr.crotch_y, fr.hip_y, fr.waist_y, fr.chest_y, fr.shoulder_y])
    hw = np.array([0.9 * fr.hip_half_width, fr.hip_half_width, fr.waist_half_width,
                   fr.chest_half_width, 0.92 * fr.chest_half_width])
    hd = np.array([0.9 * fr.hip_half_depth, fr.hip_half_depth, fr.waist_half_depth,
                   fr.chest_half_depth, 0.75 * fr.chest_half_depth])
    return ys, hw, hd


def leg_points(fr: Frame, side: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hip joint, knee and ankle centres of one leg (side +1 = left, +X)."""
    hip = np.array([side * fr.leg_offset_x, fr.crotch_y + 0.5 * fr.thigh_radius, 0.0])
    knee = np.array([side * (fr.leg_offset_x + LEG_SPLAY), fr.knee_y, 0.0])
    ankle = np.array([side * (fr.leg_offset_x + LEG_SPLAY), fr.ankle_y, 0.0])
    return hip, knee, ankle


def head_center(fr: Frame) -> np.ndarray:
    return np.array([0.0, 0.5 * (fr.chin_y + fr.head_top_y) + 0.01, 0.0])


def head_radii(fr: Frame) -> np.ndarray:
    return np.array([0.85 * fr.head_radius, 0.5 * (fr.head_top_y - fr.chin_y) + 0.01, fr.head_radius])


def body_sdf(points: np.ndarray, fr: Frame | None = None, arms: bool = True) -> np.ndarray:
    """Signed distance (metres, negative inside) from ``points`` (N, 3) to the body proxy of frame ``fr``.

    ``fr`` defaults to the T-pose `frame.frame()`; pass ``frame(arm_angle_deg=45)`` for an A-pose body.
    ``arms=False`` leaves out the arms (skirts and pants do not depend on the arm pose).
    """
    fr = _frame(fr)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    ys, hw, hd = torso_profile(fr)
    d = fields.elliptic_sweep(p, ys, hw, hd, fr.crotch_y, fr.shoulder_y)
    r_sh = 1.1 * fr.upper_arm_radius
    d = fields.smin(d, fields.tapered_capsule(p, fr.shoulder(-1), fr.shoulder(+1), r_sh, r_sh), 2 * BLEND)
    neck_base = np.array([0.0, fr.shoulder_y, -0.01])
    neck_top = np.array([0.0, fr.chin_y + 0.02, 0.0])
    d = fields.smin(d, fields.tapered_capsule(p, neck_base, neck_top, fr.neck_radius, fr.neck_radius), BLEND)
    d = fields.smin(d, fields.ellipsoid(p, head_center(fr), head_radii(fr)), BLEND)
    for side in (-1, 1):
        hip, knee, ankle = leg_points(fr, side)
        leg = fields.tapered_capsule(p, hip, knee, fr.thigh_radius, fr.knee_radius)
        leg = np.minimum(leg, fields.tapered_capsule(p, knee, ankle, fr.knee_radius, fr.ankle_radius))
        foot_r = 0.8 * fr.ankle_radius
        toe = np.array([ankle[0], foot_r, 0.16])
        leg = fields.smin(leg, fields.tapered_capsule(p, ankle - [0, 0, 0.02], toe, foot_r, foot_r), BLEND)
        d = fields.smin(d, leg, 2 * BLEND)
        if not arms:
            continue
        sh, el, wr = fr.shoulder(side), fr.elbow(side), fr.wrist(side)
        tip = wr + fr.hand_length * fr.arm_direction(side)
        arm = fields.tapered_capsule(p, sh, el, fr.upper_arm_radius, fr.elbow_radius)
        arm = np.minimum(arm, fields.tapered_capsule(p, el, wr, fr.elbow_radius, fr.wrist_radius))
        arm = np.minimum(arm, fields.tapered_capsule(p, wr, tip, fr.wrist_radius, 0.7 * fr.wrist_radius))
        d = fields.smin(d, arm, BLEND)
    return d


def body_bounds(fr: Frame | None = None, pad: float = 0.03) -> np.ndarray:
    """Axis-aligned box (2, 3) enclosing the body proxy, padded by ``pad`` metres."""
    fr = _frame(fr)
    tips = [fr.wrist(s) + fr.hand_length * fr.arm_direction(s) for s in (-1, 1)]
    lo = np.array([min(t[0] for t in tips), 0.0, -fr.hip_half_depth - 0.05])
    hi = np.array([max(t[0] for t in tips), fr.head_top_y + 0.02, 0.2])
    lo[1] = min(lo[1], min(t[1] for t in tips) - fr.wrist_radius)
    return np.stack([lo - pad, hi + pad])


def body_mesh(fr: Frame | None = None, voxel: float = 0.012):
    """A closed triangle mesh of the body proxy (marching cubes of `body_sdf`), canonical metres."""
    fr = _frame(fr)
    lo, hi = body_bounds(fr)
    axes = [np.arange(lo[i], hi[i] + voxel, voxel) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    vol = body_sdf(grid, fr).reshape(len(axes[0]), len(axes[1]), len(axes[2]))
    for axis in range(3):                     # close the surface at the box (only the soles touch it)
        idx = [slice(None)] * 3
        idx[axis] = [0, -1]
        vol[tuple(idx)] = voxel
    verts, faces, _, _ = marching_cubes(vol, 0.0, spacing=(voxel, voxel, voxel))
    return trimesh.Trimesh(verts + lo, faces, process=False)
