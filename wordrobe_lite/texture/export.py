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

from ..fileio import atomic_write_bytes, png_bytes, write_json

MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".off", ".stl")


def load_mesh(path):
    """Load a triangle mesh (OBJ/PLY/GLB/OFF/STL) keeping its UVs, with clear errors for bad files."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file {str(path)!r} does not exist; pass the path of an OBJ/PLY/GLB/OFF file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"{path.name}: unsupported mesh format {path.suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    if path.stat().st_size == 0:
        raise ValueError(f"{path.name} is empty (0 bytes); re-export the mesh")
    import trimesh

    # Not garments.io.load_mesh_file: it merges vertices across UV seams (right for UDFs), which drops the UVs
    # that texturing wants to reuse.  process=False keeps one vertex per (position, uv) pair.
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises assorted errors on corrupt files
        raise ValueError(f"could not read {path.name} as a mesh ({type(exc).__name__}: {exc})") from exc
    if isinstance(mesh, trimesh.Scene):
        mesh = mesh.dump(concatenate=True)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path.name} holds no triangle faces (a point cloud or empty file?); texturing needs faces")
    return mesh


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
    from PIL import Image, ImageDraw

    from ..viz.render import render_views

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
