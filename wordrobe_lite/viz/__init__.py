"""Rendering, widgets and the display helpers the notebooks share.

* `wordrobe_lite.viz.render`: headless pyrender views, galleries (notebook 00);
* `wordrobe_lite.viz.widgets`: the interpolation slider (notebook 02);
* `wordrobe_lite.viz.notebook`: image grids, PNG display, markdown tables (all notebooks);
* `wordrobe_lite.viz.timing`: step timers, best-of timings, FLOP counts (notebooks 01, 02);
* `wordrobe_lite.viz.meshing_figures`: the MeshUDF lesson's test surface and grid slices (notebook 01);
* `wordrobe_lite.viz.latent_figures`: latent-space figures, a decode cache, fixed-window renders (notebooks 01, 02).
"""
