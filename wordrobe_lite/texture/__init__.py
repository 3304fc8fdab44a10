"""Texturing: composite depth rendering, image generators, projection into UV space (notebook 04).

View-composited texturing after WordRobe (Srivastava et al., ECCV 2024, §3.3), one module per step:

* `composite`: front | mirrored back orthographic maps (depth, positions, normals) in ONE image;
* `generators`: depth + prompt -> image backends (embedded procedural, depth ControlNet);
* `uv`: reuse sound mesh UVs or unwrap (fast projection charts, xatlas fallback);
* `raster`: the vectorised barycentric rasteriser behind both the composite and the texel lookup;
* `project`: texel -> 3D point -> visible views -> colour; `inpaint`: fill what no view sees;
* `preview`: lit, textured software renders (`render_textured`);
* `multiview`: the Text2Tex-style baseline; `metrics`: coverage, seams, cross-view consistency;
* `pipeline.texture_mesh`: all of it in one call; `export`: OBJ/MTL/PNG, GLB, previews, report.json.

Nothing is imported here; import the module you use.
"""
