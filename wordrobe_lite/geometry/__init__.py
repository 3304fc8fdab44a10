"""The geometry core: the only mesh code of the package (notebook 00 introduces it, every later notebook uses it).

* `wordrobe_lite.geometry.mesh`: load, validate, clean, network units, normals, surface sampling;
* `wordrobe_lite.geometry.topology`: boundary loops, connected components, manifold checks, clipping;
* `wordrobe_lite.geometry.metrics`: chamfer distance, point-to-surface, area, hole-filled volume, interpolation deltas.
"""
