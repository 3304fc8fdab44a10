"""Atomic, byte-deterministic file writing: JSON, NPZ and OBJ (introduced in notebook 00, where the dataset is written).

Every writer here builds the whole file in memory, writes it to a temporary file in the destination folder and
moves it into place with ``os.replace``, so a reader never sees a half-written file and an interrupted run leaves
at most a ``.tmp-*`` file behind.  The bytes depend only on the data:

* JSON: sorted keys, fixed indentation, a trailing newline;
* NPZ: ``np.savez`` stamps the current time into the zip, so the zip is written here with a fixed
  ``ZipInfo.date_time`` and fixed permissions (still loadable by ``np.load``);
* OBJ: vertices with a fixed ``%.6f`` format (micrometres in metres), 1-based faces, no timestamps.
"""
from __future__ import annotations

import io
import json
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from .geometry.mesh import load_mesh

#: Decimal places of OBJ vertex coordinates; `round_for_obj` rounds a mesh the same way before use.
OBJ_DECIMALS = 6
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder, fsync, ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".tmp-{path.name}-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def replace_dir(tmp: str | os.PathLike, out: str | os.PathLike) -> Path:
    """Put the finished folder ``tmp`` at ``out`` with one rename (both in the same parent folder).

    A non-empty ``out`` is first moved aside and deleted only after the rename; if the rename fails it is put
    back, so ``out`` is never left half-written or lost.  An empty ``out`` folder is simply replaced.
    """
    tmp, out = Path(tmp), Path(out)
    old = None
    try:
        if out.is_dir() and any(out.iterdir()):
            old = Path(tempfile.mkdtemp(prefix=f".old-{out.name}-", dir=out.parent))
            os.replace(out, old / out.name)
        elif out.is_dir():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        if old is not None and (old / out.name).exists() and not out.exists():
            os.replace(old / out.name, out)
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    return out


def json_bytes(obj) -> bytes:
    """Deterministic JSON encoding: sorted keys, 1-space indent, UTF-8, trailing newline."""
    return (json.dumps(obj, sort_keys=True, indent=1, ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")


def write_json(path: str | os.PathLike, obj) -> Path:
    """Atomically write ``obj`` as deterministic JSON."""
    return atomic_write_bytes(path, json_bytes(obj))


def read_json(path: str | os.PathLike):
    """Read a JSON file, with a clear error when it is missing or corrupt."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON ({exc}); delete it and rebuild") from exc


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An uncompressed ``.npz`` archive of ``arrays`` whose bytes depend only on the arrays (names sorted)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.array(arrays[name], order="C"), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_STORED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def png_bytes(image) -> bytes:
    """PNG encoding of an (H, W), (H, W, 3) or (H, W, 4) uint8 array or PIL image (no timestamps)."""
    img = image if isinstance(image, Image.Image) else Image.fromarray(np.asarray(image, dtype=np.uint8))
    buf = io.BytesIO()
    img.save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def write_png(path: str | os.PathLike, image) -> Path:
    """Atomically write ``image`` as a PNG."""
    return atomic_write_bytes(path, png_bytes(image))


def write_figure(path: str | os.PathLike, fig) -> Path:
    """Atomically write a matplotlib figure as a PNG without a timestamp (the same figure gives the same bytes)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return atomic_write_bytes(path, buf.getvalue())


def write_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> Path:
    """Atomically write a deterministic ``.npz`` (load it with ``np.load``)."""
    return atomic_write_bytes(path, npz_bytes(arrays))


def round_for_obj(vertices: np.ndarray) -> np.ndarray:
    """Vertices rounded exactly as `obj_bytes` writes them (so arrays computed from them match the file)."""
    v = np.round(np.asarray(vertices, dtype=np.float64), OBJ_DECIMALS)
    v[v == 0.0] = 0.0  # no "-0.000000"
    return v


def obj_bytes(vertices: np.ndarray, faces: np.ndarray, header: str | None = None) -> bytes:
    """Wavefront OBJ text of a triangle mesh: ``v x y z`` with ``%.6f`` and 1-based ``f a b c`` lines."""
    v = round_for_obj(vertices)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"expected (V,3) vertices and (F,3) faces, got {v.shape} and {f.shape}")
    out = io.StringIO()
    if header:
        for line in header.splitlines():
            out.write(f"# {line}\n")
    fmt = f"v %.{OBJ_DECIMALS}f %.{OBJ_DECIMALS}f %.{OBJ_DECIMALS}f"
    np.savetxt(out, v, fmt=fmt)
    np.savetxt(out, f + 1, fmt="f %d %d %d")
    return out.getvalue().encode("ascii")


def write_obj(path: str | os.PathLike, mesh, header: str | None = None) -> Path:
    """Atomically write a trimesh mesh (geometry only) as a deterministic OBJ."""
    return atomic_write_bytes(path, obj_bytes(mesh.vertices, mesh.faces, header))


def read_obj(path: str | os.PathLike):
    """Load an OBJ written by `write_obj` exactly as stored (no merging or reordering).

    An empty OBJ (a decode that found no surface) gives an empty mesh; anything else goes through
    `wordrobe_lite.geometry.mesh.load_mesh` (``merge_seams=False``).
    """
    path = Path(path)
    if path.is_file() and path.suffix.lower() == ".obj" and not any(
            line.startswith("f ") for line in path.read_text(encoding="ascii", errors="replace").splitlines()):
        return trimesh.Trimesh()
    return load_mesh(path, merge_seams=False)
