"""Cloth simulation of generated garments on the body proxy (``wordrobe drape``; notebook 05).

`drape.drape` puts a welded garment on the body proxy of `wordrobe_lite.garments.body` and lets it fall under
gravity with Newton's VBD cloth solver (an optional extra: ``pip install -e ".[sim]"``); `metrics` measures the
result without the simulator.
"""
