"""The canonical frame's landmarks and the network transform (contracts every module relies on)."""
import json

import numpy as np
import pytest

from wordrobe_lite import cli
from wordrobe_lite.config import DataConfig, fast_mode
from wordrobe_lite.garments import frame
from wordrobe_lite.geometry.frame import NET_SCALE, from_network, to_network


def test_landmarks_are_ordered_bottom_to_top():
    f = frame()
    heights = [0.0, f.ankle_y, f.knee_y, f.crotch_y, f.hip_y, f.waist_y, f.chest_y, f.shoulder_y, f.neck_y,
               f.chin_y, f.head_top_y]
    assert heights == sorted(heights)
    assert f.head_top_y == pytest.approx(f.body_height)
    # arm span about equal to height (the anthropometric canon)
    assert abs(f.arm_span - f.body_height) < 0.05


def test_tpose_arms_along_x_and_apose_lowers_them():
    f = frame()
    np.testing.assert_allclose(f.wrist(+1)[[1, 2]], [f.shoulder_y, 0.0])
    assert f.wrist(+1)[0] > f.elbow(+1)[0] > f.shoulder(+1)[0] > 0 > f.wrist(-1)[0]
    a = frame(45.0)
    assert a.wrist(+1)[1] < f.wrist(+1)[1]
    assert np.linalg.norm(a.wrist(+1) - a.shoulder(+1)) == pytest.approx(f.arm_length)
    with pytest.raises(ValueError, match="arm angle"):
        frame(120.0)


def test_network_transform_round_trip_and_body_fits_cube():
    f = frame()
    pts = np.array([[0, 0, 0], [0, f.head_top_y, 0], f.wrist(+1), f.wrist(-1)])
    net = to_network(pts)
    assert np.abs(net).max() < 1.0
    np.testing.assert_allclose(from_network(net), pts, atol=1e-12)
    assert NET_SCALE == pytest.approx(1 / 0.95)


def test_frame_command_prints_json(capsys):
    assert cli.main(["data", "frame"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["units"] == "m" and d["up"] == "+Y" and len(d["wrist_left"]) == 3


def test_presets_and_fast_mode(monkeypatch):
    assert DataConfig.preset("tiny").per_category < DataConfig.preset("default").per_category
    with pytest.raises(ValueError, match="choose one of"):
        DataConfig.preset("huge")
    monkeypatch.setenv("WORDROBE_FAST", "1")
    assert fast_mode()
    monkeypatch.setenv("WORDROBE_FAST", "0")
    assert not fast_mode()
