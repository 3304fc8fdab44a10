"""UDF -> open triangle mesh, MeshUDF style (notebook 01).

The implementation lives in `wordrobe_lite.meshing.meshudf` (grid evaluation, pseudo-signs, marching cubes on
candidate cubes, face filter, cleanup); its public names are re-exported here.
"""
from .meshudf import (CANDIDATE_MAX_VOXELS, CANDIDATE_MEAN_VOXELS, FILTER_VOXELS, REFINE_VOXELS, START_RESOLUTION,
                      MeshingInfo, clip_start_resolution, extract_mesh, face_filter, grid_points, marching_cubes_step, refine_threshold)

__all__ = ["CANDIDATE_MAX_VOXELS", "CANDIDATE_MEAN_VOXELS", "FILTER_VOXELS", "REFINE_VOXELS", "START_RESOLUTION",
           "MeshingInfo", "clip_start_resolution", "extract_mesh", "face_filter", "grid_points", "marching_cubes_step", "refine_threshold"]
