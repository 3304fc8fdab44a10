"""Ground truth and the on-disk dataset (notebook 00).

* `wordrobe_lite.data.udf`: exact unsigned distance fields and DrapeNet-style query sampling, coarse meshes;
* `wordrobe_lite.data.dataset`: the dataset format v1 (build, resume, open, info).
"""
