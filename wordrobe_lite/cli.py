"""The ``wordrobe`` console script.

Each group of subcommands lives in ``wordrobe_lite/commands/<group>.py`` and exposes ``add_parser(subparsers)``;
heavy imports happen inside the handlers so ``wordrobe --help`` stays instant.
"""
from __future__ import annotations

import argparse
import sys

from . import __version__
from .commands import (
    compose,
    data,
    directions,
    drape,
    embedder,
    evaluate,
    generate,
    latent,
    mapping,
    texture,
    train,
)

GROUPS = (data, train, evaluate, latent, texture, embedder, mapping, directions, compose, generate, drape)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wordrobe",
        description="WordRobe-lite: text-guided textured 3D garments on a CPU (ECCV 2024 WordRobe, re-implemented).",
    )
    parser.add_argument("--version", action="version", version=f"wordrobe_lite {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for group in GROUPS:
        group.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, FileExistsError, OSError) as exc:  # user-facing errors: no traceback
        print(f"wordrobe {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
