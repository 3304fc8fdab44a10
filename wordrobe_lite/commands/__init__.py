"""Subcommand groups of the ``wordrobe`` console script, one module per group (see ``wordrobe_lite.cli``):

``data`` (notebook 00), ``train`` and ``evaluate`` (groups that other trainers can join; notebook 01), ``latent``
(``reconstruct``, ``sample``, ``interpolate``; notebook 01), ``texture`` (notebook 04), ``embedder`` and ``mapping``
(``train embedder``, ``train mapping``, ``text2garment``, ``image2garment``; notebook 03), ``compose`` (two garments
worn together, `wordrobe_lite.latent.compose`).
"""
from __future__ import annotations

import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: X)`` after an option's help, except where there is nothing useful to show
    (no default, a flag, or a help text that already says what the default is)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default is None or action.default is False or action.default == argparse.SUPPRESS or "default" in text:
            return text
        return super()._get_help_string(action)


def group_subparsers(subparsers, name: str, help: str):
    """The subcommand table of the ``wordrobe NAME`` group, creating the ``NAME`` command on first use."""
    parser = subparsers.choices.get(name)
    if parser is None:
        parser = subparsers.add_parser(name, help=help)
        parser.set_defaults(**{f"_{name}_sub": parser.add_subparsers(dest=f"{name}_command", metavar="MODEL",
                                                                     required=True)})
    return parser.get_default(f"_{name}_sub")
