"""UDF -> open triangle mesh, MeshUDF style (notebook 01): one module per step, `extract_mesh` runs them all.

``grid`` (1. coarse-to-fine evaluation), ``marching`` (2. candidate cubes, 4. marching cubes), ``signs``
(3. pseudo-signs), ``faces`` (5. face filter), ``cleanup`` (clean-up, boundary smoothing), ``projection``
(6. vertices to the UDF's minimum) and ``extract`` (`extract_mesh`, `MeshingConfig`, `MeshingInfo`).
"""
from .cleanup import clean_mesh, smooth_boundary
from .extract import MeshingConfig, MeshingInfo, extract_mesh
from .faces import FILTER_VOXELS, face_filter, keep_faces
from .grid import (REFINE_VOXELS, START_RESOLUTION, GridLayout, UDFFunction, clip_start_resolution, evaluate_grid,
                   grid_layout, grid_points, refine_threshold)
from .marching import (CANDIDATE_MAX_VOXELS, CANDIDATE_MEAN_VOXELS, candidate_cubes, march_per_cube,
                       march_shared_signs, marching_cubes_step, masked_marching_cubes)
from .projection import project_vertices
from .signs import CandidateGraph, candidate_graph, pseudo_signs_bfs, pseudo_signs_per_cube

__all__ = ["CANDIDATE_MAX_VOXELS", "CANDIDATE_MEAN_VOXELS", "FILTER_VOXELS", "REFINE_VOXELS", "START_RESOLUTION",
           "CandidateGraph", "GridLayout", "MeshingConfig", "MeshingInfo", "UDFFunction",
           "candidate_cubes", "candidate_graph", "clean_mesh", "clip_start_resolution", "evaluate_grid",
           "extract_mesh", "face_filter", "grid_layout", "grid_points", "keep_faces", "march_per_cube",
           "march_shared_signs", "marching_cubes_step", "masked_marching_cubes", "project_vertices",
           "pseudo_signs_bfs", "pseudo_signs_per_cube", "refine_threshold", "smooth_boundary"]
