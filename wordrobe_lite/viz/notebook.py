"""Display glue the notebooks share: markdown tables, PNG files, image grids, mesh colouring (all notebooks).

Only presentation lives here; every number shown comes from the library.  IPython and matplotlib are imported
inside the functions, so the module imports cheaply outside Jupyter.
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import trimesh

from ..geometry.topology import boundary_loops

#: vertex colour of boundary loops in `with_boundary`
BOUNDARY_RGBA = (220, 30, 30, 255)


def markdown_table(header, rows) -> str:
    """A Markdown table of ``rows`` (sequences) under ``header``."""
    lines = ["| " + " | ".join(str(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def show_table(header, rows) -> None:
    """Display ``rows`` as a Markdown table in a notebook."""
    from IPython.display import Markdown, display

    display(Markdown(markdown_table(header, rows)))


def show_png(path) -> None:
    """Display a PNG file (e.g. what `wordrobe_lite.viz.render.gallery` wrote)."""
    from IPython.display import Image, display

    display(Image(filename=str(path)))


def coloured(mesh, rgb):
    """A copy of ``mesh`` with one vertex colour (`wordrobe_lite.viz.render` keeps vertex colours)."""
    m = mesh.copy()
    m.visual = trimesh.visual.ColorVisuals(m, vertex_colors=np.tile([*rgb, 255], (len(m.vertices), 1)))
    return m


def with_boundary(mesh, rgba=BOUNDARY_RGBA, base=(200, 200, 200, 255)):
    """A copy of ``mesh`` coloured ``base`` with its boundary-loop vertices in ``rgba`` (openings and cracks)."""
    m = mesh.copy()
    col = np.tile(base, (len(m.vertices), 1)).astype(np.uint8)
    for loop in boundary_loops(m):
        col[loop] = rgba
    m.visual.vertex_colors = col
    return m


def show_grid(images, row_labels, col_labels, title: str = "", cell: float = 1.6) -> None:
    """A grid of images ``images[row][col]`` with row and column labels (matplotlib, shown inline)."""
    rows, cols = len(images), len(images[0])
    fig, ax = plt.subplots(rows, cols, figsize=(cell * cols + 0.6, cell * rows + 0.5), squeeze=False)
    for r in range(rows):
        for c in range(cols):
            ax[r, c].imshow(images[r][c])
            ax[r, c].set_xticks([])
            ax[r, c].set_yticks([])
            if r == 0:
                ax[r, c].set_title(col_labels[c], fontsize=9)
        ax[r, 0].set_ylabel(row_labels[r], fontsize=9)
    if title:
        fig.suptitle(title)
    plt.tight_layout()
    plt.show()


def tile(label, mesh):
    """A gallery item ``(label, mesh)``, or ``(label + " (empty)", None)`` when the mesh has no faces."""
    return (label, mesh) if len(mesh.faces) else (label + " (empty)", None)
