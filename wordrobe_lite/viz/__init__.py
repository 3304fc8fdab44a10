"""Rendering, widgets and the display helpers the notebooks share.

* `wordrobe_lite.viz.render`: headless pyrender views, galleries (notebook 00);
* `wordrobe_lite.viz.widgets`: the interpolation slider (notebook 02);
* `wordrobe_lite.viz.notebook`: image grids, PNG display, markdown tables (all notebooks).
"""
