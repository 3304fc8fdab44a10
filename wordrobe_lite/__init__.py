"""wordrobe_lite: text-guided, textured, simulation-ready 3D garments on a laptop CPU.

A small, readable implementation of WordRobe (Srivastava et al., ECCV 2024).  The subpackages mirror the
notebooks: ``garments`` and ``data`` (notebook 00), ``latent`` and ``meshing`` (notebooks 01-02), ``texture``
(notebook 04), ``text`` (notebook 03), and ``generation`` (the end-to-end ``wordrobe_lite.generate``), on one
geometry core (``geometry``) with ``viz`` for display and ``commands`` for the CLI.
Importing the package has no side effects; import what you use, e.g.
``from wordrobe_lite.data import udf`` or ``from wordrobe_lite.latent import LatentSpace``.
"""
__version__ = "0.1.0"

__all__ = ["__version__", "generate"]


def generate(prompt=None, **kwargs):
    """Words in, a textured, simulation-ready garment out: `wordrobe_lite.generation.generate` (imported on first
    use, so that importing the package stays light).  ``wordrobe_lite.generate("a red silk dress").write("out")``."""
    from .generation import generate as _generate

    return _generate(prompt, **kwargs)
