"""The canonical garment frame and the landmarks of the reference body.

Every garment in wordrobe_lite, generated or imported, lives in ONE frame (introduced in notebook 00):

* metres, Y up, the floor at y = 0,
* the body faces +Z, its left arm along +X and right arm along -X (T-pose, arms horizontal),
* the body is centred on the Y axis (x = 0, z = 0 through the pelvis).

`Frame` lists the landmarks of the reference body (a 1.75 m adult, proportions after the usual
anthropometric canon: arm span about equal to height, crotch at about 0.47 H, knee at 0.285 H).
All garment categories are built from these numbers, and `wordrobe data frame` prints them as JSON.

The network units (``x_net = (x - NET_CENTER) * NET_SCALE``) are `wordrobe_lite.geometry.frame`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..geometry.frame import NET_CENTER, NET_SCALE


@dataclass(frozen=True)
class Frame:
    """Landmarks of the reference body in the canonical frame (metres).

    Heights are y values above the floor; half widths/depths are semi-axes of the body's elliptical
    cross-section at that height (x: left-right, z: front-back).
    """

    body_height: float = 1.75
    head_top_y: float = 1.75
    chin_y: float = 1.53
    neck_y: float = 1.47           # base of the neck, where a crew neckline sits
    shoulder_y: float = 1.43       # height of the shoulder joints (acromion) and of the T-pose arm axis
    chest_y: float = 1.30
    waist_y: float = 1.07
    hip_y: float = 0.93
    crotch_y: float = 0.82
    knee_y: float = 0.50
    ankle_y: float = 0.08
    shoulder_half_width: float = 0.20   # |x| of the shoulder joints
    upper_arm_length: float = 0.30      # shoulder -> elbow
    forearm_length: float = 0.27        # elbow -> wrist
    hand_length: float = 0.10           # wrist -> fingertip
    neck_radius: float = 0.060
    head_radius: float = 0.095
    chest_half_width: float = 0.165
    chest_half_depth: float = 0.115
    waist_half_width: float = 0.140
    waist_half_depth: float = 0.100
    hip_half_width: float = 0.180
    hip_half_depth: float = 0.120
    leg_offset_x: float = 0.090         # |x| of each leg axis at the crotch
    thigh_radius: float = 0.085
    knee_radius: float = 0.055
    ankle_radius: float = 0.040
    upper_arm_radius: float = 0.050
    elbow_radius: float = 0.040
    wrist_radius: float = 0.030
    arm_angle_deg: float = 0.0          # 0 = T-pose; positive lowers the arms (A-pose is about 40-50)

    # ----- derived landmarks -------------------------------------------------------------
    @property
    def arm_length(self) -> float:
        """Shoulder joint to wrist, metres."""
        return self.upper_arm_length + self.forearm_length

    @property
    def arm_span(self) -> float:
        """Fingertip to fingertip with the arms horizontal (T-pose), metres."""
        return 2.0 * (self.shoulder_half_width + self.arm_length + self.hand_length)

    def arm_direction(self, side: int) -> np.ndarray:
        """Unit vector from the shoulder joint along the arm; side = +1 (left, +X) or -1 (right, -X)."""
        a = math.radians(self.arm_angle_deg)
        return np.array([side * math.cos(a), -math.sin(a), 0.0])

    def shoulder(self, side: int) -> np.ndarray:
        return np.array([side * self.shoulder_half_width, self.shoulder_y, 0.0])

    def elbow(self, side: int) -> np.ndarray:
        return self.shoulder(side) + self.upper_arm_length * self.arm_direction(side)

    def wrist(self, side: int) -> np.ndarray:
        return self.shoulder(side) + self.arm_length * self.arm_direction(side)

    def with_arm_angle(self, degrees: float) -> "Frame":
        """The same body with the arms lowered by ``degrees`` (0 = T-pose)."""
        if not -10.0 <= degrees <= 70.0:
            raise ValueError(f"arm angle {degrees} deg is outside [-10, 70]; 0 is the T-pose, about 45 an A-pose")
        return dataclasses.replace(self, arm_angle_deg=float(degrees))

    def to_dict(self) -> dict:
        """All landmarks, including derived ones, as plain JSON-able numbers."""
        d = dataclasses.asdict(self)
        d.update(
            units="m",
            up="+Y",
            facing="+Z",
            left_arm="+X",
            floor_y=0.0,
            arm_length=self.arm_length,
            arm_span=self.arm_span,
            wrist_left=self.wrist(+1).round(4).tolist(),
            wrist_right=self.wrist(-1).round(4).tolist(),
            elbow_left=self.elbow(+1).round(4).tolist(),
            elbow_right=self.elbow(-1).round(4).tolist(),
            network_center=NET_CENTER.tolist(),
            network_scale=NET_SCALE,
        )
        return d


_DEFAULT = Frame()


def frame(arm_angle_deg: float = 0.0) -> Frame:
    """The canonical frame's landmarks (T-pose unless ``arm_angle_deg`` is given)."""
    return _DEFAULT if arm_angle_deg == 0.0 else _DEFAULT.with_arm_angle(arm_angle_deg)

