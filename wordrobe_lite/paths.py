"""Where wordrobe_lite keeps what notebooks and commands share: the cache folder and shipped assets (notebook 00).

Notebooks run on their own: each loads what an earlier notebook produced from ``cache_dir()`` or builds a small
version itself there.  Set ``WORDROBE_CACHE`` to move the cache (default ``~/.cache/wordrobe_lite``).
"""
from __future__ import annotations

import os
from pathlib import Path

ASSETS = Path(__file__).resolve().parent / "assets"


def cache_dir(*parts: str, create: bool = True) -> Path:
    """``$WORDROBE_CACHE/<parts...>`` (default ``~/.cache/wordrobe_lite``), created on demand."""
    root = Path(os.environ.get("WORDROBE_CACHE", Path.home() / ".cache" / "wordrobe_lite")).expanduser()
    path = root.joinpath(*parts)
    if create:
        path.mkdir(parents=True, exist_ok=True)
    return path
