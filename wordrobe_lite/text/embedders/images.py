"""Images in, tensors out: what every embedder does to a user's picture before its image tower (notebook 03).

A sketch, a photo or a render may come as a file (PNG, JPG, anything Pillow reads), a PIL image or an array:
(H, W) grey, (H, W, 3) RGB or (H, W, 4) RGBA, uint8.  Every image is put on a white background (transparent pixels
become white: drawings are usually black on transparent or on white), padded to a square with white (the aspect
ratio is kept) and resized with an antialiasing filter.  Images smaller than `MIN_SIDE` (a 1x1 image says
nothing) or with a side above `MAX_SIDE` (a 16k x 16k file is a mistake, and costs ~1 GB to decode) are refused
with a ValueError naming the problem; a file that is not an image raises ValueError too.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from PIL import Image, UnidentifiedImageError

#: Smallest accepted image side, pixels.
MIN_SIDE = 8
#: Largest accepted image side, pixels.
MAX_SIDE = 8192


def _check_size(h: int, w: int, what: str) -> None:
    if min(h, w) < MIN_SIDE:
        raise ValueError(f"{what} is {w}x{h} pixels; an embedder needs at least {MIN_SIDE}x{MIN_SIDE}")
    if max(h, w) > MAX_SIDE:
        raise ValueError(f"{what} is {w}x{h} pixels; the largest side accepted is {MAX_SIDE} "
                         "(downscale it first)")


def load_image(path) -> np.ndarray:
    """Read an image file as an (H, W, 3) uint8 RGB array on white (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"image {path} does not exist")
    try:
        with Image.open(path) as img:
            _check_size(img.height, img.width, f"image {path}")   # from the header, before decoding
            img.load()
            return to_rgb(img)
    except Image.DecompressionBombError as exc:
        raise ValueError(f"image {path} is too large ({exc}); the largest side accepted is {MAX_SIDE}") from exc
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ValueError(f"{path} is not a readable image ({exc})") from exc


def to_rgb(image) -> np.ndarray:
    """An image (array or PIL) as (H, W, 3) uint8 RGB, alpha composited on white; sizes are checked."""
    if isinstance(image, (str, os.PathLike)):
        return load_image(image)
    if isinstance(image, Image.Image):
        if image.mode in ("RGBA", "LA", "PA") or (image.mode == "P" and "transparency" in image.info):
            image = image.convert("RGBA")
        elif image.mode != "RGB":
            image = image.convert("RGB")
        arr = np.asarray(image)
    else:
        arr = np.asarray(image)
        if arr.dtype != np.uint8:
            raise ValueError(f"image arrays must be uint8 (0..255), got dtype {arr.dtype}")
    if arr.ndim == 2:
        arr = np.repeat(arr[..., None], 3, axis=2)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(f"an image must be (H, W), (H, W, 3) or (H, W, 4), got shape {arr.shape}")
    _check_size(arr.shape[0], arr.shape[1], "the image")
    if arr.shape[2] == 4:
        alpha = arr[..., 3:4].astype(np.float32) / 255.0
        arr = np.rint(arr[..., :3] * alpha + 255.0 * (1.0 - alpha)).astype(np.uint8)
    return np.ascontiguousarray(arr)


def square_resize(rgb: np.ndarray, size: int) -> np.ndarray:
    """Pad an (H, W, 3) uint8 image to a square with white (centred), then resize to (size, size, 3)."""
    h, w = rgb.shape[:2]
    side = max(h, w)
    if h != w:
        canvas = np.full((side, side, 3), 255, np.uint8)
        r0, c0 = (side - h) // 2, (side - w) // 2
        canvas[r0:r0 + h, c0:c0 + w] = rgb
        rgb = canvas
    if side != size:
        rgb = np.asarray(Image.fromarray(rgb).resize((size, size), Image.LANCZOS if side > size else Image.BICUBIC))
    return rgb


def images_to_tensor(images, size: int):
    """A list of images (arrays, PIL images or paths) as a float32 tensor (N, 3, size, size) in [0, 1]."""
    if isinstance(images, np.ndarray) and images.ndim == 4:
        images = list(images)
    if not isinstance(images, (list, tuple)):
        raise ValueError("embed_image takes a list of images (arrays, PIL images or paths)")
    arrs = [square_resize(to_rgb(im), size) for im in images]
    if not arrs:
        return torch.zeros((0, 3, size, size))
    x = torch.from_numpy(np.stack(arrs)).permute(0, 3, 1, 2).float() / 255.0
    return x.contiguous()
