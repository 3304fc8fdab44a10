"""Loading meshes for texturing and writing a textured garment to disk (notebook 04, ``wordrobe texture``).

`export_result` writes, atomically and byte-deterministically (same inputs + seed -> same bytes, except the
wall-clock ``timings`` inside report.json):

    garment.obj, garment.mtl, texture.png   Wavefront OBJ with UVs, its material and the texture image
    garment.glb                             binary glTF with the texture embedded
    depth_composite.png, rgb_composite.png  what the generator saw and painted (first view for multiview)
    preview.png                             the textured garment from the front, back, left and right
    report.json                             prompt understanding, timings per stage, coverage, charts, seams
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..fileio import atomic_write_bytes, png_bytes, write_json
from ..geometry.mesh import load_mesh as _load_mesh
from ..viz.render import render_views

def load_mesh(path):
    """Load a triangle mesh (OBJ/PLY/GLB/OFF/STL) keeping its UVs, with clear errors for bad files.

    `wordrobe_lite.geometry.mesh.load_mesh` with ``merge_seams=False``: one vertex per (position, uv) pair, so the
    mesh's own UVs can be reused.
    """
    return _load_mesh(path, merge_seams=False)


def obj_text(vertices, faces, uv, mtl_name: str = "garment.mtl", material: str = "garment") -> str:
    """Wavefront OBJ with one UV per vertex (``f v/vt``) referencing one material."""
    lines = ["# wordrobe_lite textured garment", f"mtllib {mtl_name}", f"usemtl {material}"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(vertices, dtype=np.float64)]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in np.asarray(uv, dtype=np.float64)]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in np.asarray(faces, dtype=np.int64) + 1]
    return "\n".join(lines) + "\n"


def mtl_text(material: str = "garment", texture: str = "texture.png") -> str:
    """Material file: white diffuse modulated by the texture, no specular."""
    return (f"newmtl {material}\nKa 1.000000 1.000000 1.000000\nKd 1.000000 1.000000 1.000000\n"
            f"Ks 0.000000 0.000000 0.000000\nd 1.000000\nillum 1\nmap_Kd {texture}\n")


def preview_image(mesh, size: int = 256) -> np.ndarray:
    """Front, back, left and right views of a textured mesh side by side, labelled."""
    names = ("front", "back", "left", "right")
    ims = render_views(mesh, views=names, size=size)
    canvas = Image.fromarray(np.concatenate(ims, axis=1))
    draw = ImageDraw.Draw(canvas)
    for k, n in enumerate(names):
        draw.text((k * size + 4, 4), n, fill=(0, 0, 0))
    return np.asarray(canvas)


def export_result(result, out_dir, preview_size: int = 256) -> dict:
    """Write a `TextureResult` to ``out_dir`` (see module docstring); returns {name: Path}."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a folder; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    atlas = result.atlas
    paths = {}
    paths["texture.png"] = atomic_write_bytes(out / "texture.png", png_bytes(result.texture))
    paths["garment.mtl"] = atomic_write_bytes(out / "garment.mtl", mtl_text().encode())
    paths["garment.obj"] = atomic_write_bytes(out / "garment.obj",
                                              obj_text(atlas.vertices, atlas.faces, atlas.uv).encode())
    glb = result.mesh.export(file_type="glb")
    paths["garment.glb"] = atomic_write_bytes(out / "garment.glb", glb)
    comp, gen = result.views[0]
    paths["depth_composite.png"] = atomic_write_bytes(out / "depth_composite.png", png_bytes(comp.depth_image()))
    paths["rgb_composite.png"] = atomic_write_bytes(out / "rgb_composite.png", png_bytes(np.asarray(gen.image)))
    paths["preview.png"] = atomic_write_bytes(out / "preview.png", png_bytes(preview_image(result.mesh, preview_size)))
    report = result.report()
    report["files"] = sorted(list(paths) + ["report.json"])
    paths["report.json"] = write_json(out / "report.json", report)
    return paths
