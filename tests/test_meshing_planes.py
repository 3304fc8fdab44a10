"""MeshUDF on surfaces that lie exactly on grid nodes (an axis-aligned panel), and the clip-aware start level."""
import numpy as np
import pytest

from wordrobe_lite.meshing import clip_start_resolution, extract_mesh


def disc_udf(axis: int, offset: float, radius: float = 0.5):
    """Exact UDF of a disc of ``radius`` in the plane ``x[axis] = offset`` (numpy; finite-difference gradients)."""
    others = [a for a in range(3) if a != axis]

    def udf(p):
        p = np.asarray(p, dtype=np.float64)
        rho = np.hypot(p[:, others[0]], p[:, others[1]])
        return np.hypot(np.maximum(rho - radius, 0.0), p[:, axis] - offset)

    return udf


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("offset", [0.0, 0.25, 0.003])  # on grid nodes (0, 0.25 at 64^3) and off them
def test_disc_on_grid_plane_meshes(axis, offset):
    mesh = extract_mesh(disc_udf(axis, offset), resolution=64)
    assert len(mesh.faces) > 1000
    # one sheet (no double layer, no hole): the area of the disc, minus at most half a voxel along the rim
    assert np.pi * 0.25 * 0.95 < mesh.area < np.pi * 0.25 * 1.01
    assert np.abs(mesh.vertices[:, axis] - offset).max() < 0.01


def test_clip_start_resolution_prunes_from_the_first_level():
    cube = ((-1, -1, -1), (1, 1, 1))
    # at 32^3 the refine threshold (2.55 voxels = 0.16) exceeds the clip 0.1: every cell would refine
    assert clip_start_resolution(cube, 128, 0.1) == 64
    assert clip_start_resolution(cube, 256, 0.1) == 64
    assert clip_start_resolution(cube, 128, 0.5) == 32       # a large clip: the usual start
    assert clip_start_resolution(cube, 96, 0.1) == 96        # 48^3 would not prune: dense
