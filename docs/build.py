"""Render the notebooks for readers on GitHub: execute each one and write its figures and an HTML page under docs/.

    python docs/build.py                      # every notebook in full mode with the shipped models (~0.5-6 min each on 2 cores)
    python docs/build.py 01_latent_space      # only the notebooks whose name starts with one of these
    python docs/build.py --fast               # fast mode (WORDROBE_FAST=1, what CI runs): tiny models, a few minutes in all
    python docs/build.py --no-html            # figures only (small enough to commit)

For each ``notebooks/NN_name.ipynb`` it writes ``docs/NN_name/figure_KK.png`` (every PNG the notebook shows, in
order), ``docs/NN_name/index.md`` (each figure under a one-sentence caption) and, unless ``--no-html``,
``docs/NN_name.html`` (the executed notebook, self-contained).  The committed notebooks stay stripped of outputs;
nothing here edits them.  Notebook kernels get ``WORDROBE_CACHE`` (default: ``.cache/docs`` in the clone) so the
build never reuses a stale cache of your own runs.

Captions: a code cell may name its figure with a comment line ``# caption: One sentence.``; without one, the caption
is the first sentence of the markdown cell above the code cell (a bold lead-in such as ``**Coarse vs fine.**`` or a
first sentence under 40 characters takes the sentence after it along; a cell that holds only a heading gives the
heading).
"""
from __future__ import annotations

import argparse
import base64
import os
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
DOCS = ROOT / "docs"


#: words whose trailing period does not end a sentence
_ABBREVIATIONS = ("e.g.", "i.e.", "vs.", "al.", "cf.", "Fig.", "Eq.", "Sec.", "approx.", "etc.")
#: a sentence ends at . ! or ? (after any closing emphasis, bracket or quote) followed by white space
_SENTENCE_END = re.compile(r"(?<=[.!?])[*_)\]\"'`]*\s+")
#: a first sentence shorter than this (characters) is a lead-in, not a caption
_SHORT = 40
_CAPTION_COMMENT = re.compile(r"^\s*#\s*caption:\s*(.+?)\s*$", re.M)


def _markdown_before(cells, index: int) -> str:
    for cell in reversed(cells[:index]):
        if cell.cell_type == "markdown":
            return cell.source.strip()
    return ""


def _sentences(text: str) -> list[str]:
    """Split a paragraph into sentences, keeping abbreviations such as "e.g." inside their sentence."""
    out, start = [], 0
    for m in _SENTENCE_END.finditer(text):
        if text[start:m.start()].endswith(_ABBREVIATIONS):
            continue
        out.append(text[start:m.end()].strip())
        start = m.end()
    if text[start:].strip():
        out.append(text[start:].strip())
    return out


def first_sentence(markdown: str) -> str:
    """The caption taken from a markdown cell: its first sentence (see the module docstring)."""
    heading, paragraph = "", []
    for line in markdown.splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            if paragraph:
                break
            heading = heading or stripped.lstrip("#").strip()
            continue
        if not stripped:
            if paragraph:
                break
            continue
        paragraph.append(stripped.lstrip("*-> ").strip() if stripped.startswith(("* ", "- ", "> ")) else stripped)
    sentences = _sentences(" ".join(paragraph))
    if not sentences:
        return heading
    first, rest = sentences[0], sentences[1:]
    # a bold lead-in ("**Coarse vs fine.**") or a short first sentence takes the next sentence along
    if rest and (re.fullmatch(r"\*\*[^*]+\*\*", first) or len(first) < _SHORT):
        first = f"{first} {rest[0]}"
    return first


def caption(cells, index: int) -> str:
    """One sentence for the figures of code cell ``index``: its ``# caption:`` comment, else the markdown above."""
    m = _CAPTION_COMMENT.search(cells[index].source)
    return m.group(1) if m else first_sentence(_markdown_before(cells, index))


def build(path: Path, out: Path, html: bool, timeout: int) -> dict:
    """Execute one notebook (in its own folder) and write its figures, index.md and HTML page."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    t0 = time.perf_counter()
    NotebookClient(nb, timeout=timeout, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    seconds = time.perf_counter() - t0
    folder = out / path.stem
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("figure_*.png"):
        old.unlink()
    lines = [f"# {path.stem}", "", f"Figures of `notebooks/{path.name}`, executed by `docs/build.py` "
             f"({'fast' if os.environ.get('WORDROBE_FAST') == '1' else 'full'} mode, {seconds:.0f} s).", ""]
    k = 0
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            if "image/png" not in data:
                continue
            k += 1
            name = f"figure_{k:02d}.png"
            (folder / name).write_bytes(base64.b64decode(data["image/png"]))
            text = caption(nb.cells, i)
            lines += [f"## Figure {k}", ""] + ([text, ""] if text else []) + [f"![]({name})", ""]
    (folder / "index.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    if html:
        from nbconvert import HTMLExporter

        body, _ = HTMLExporter(template_name="classic").from_notebook_node(nb)
        (out / f"{path.stem}.html").write_text(body, encoding="utf-8")
    return {"notebook": path.name, "figures": k, "seconds": round(seconds, 1)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("only", nargs="*", help="notebook name prefixes (default: all)")
    parser.add_argument("--fast", action="store_true",
                        help="fast mode (WORDROBE_FAST=1: tiny models trained in the notebook) instead of full mode")
    parser.add_argument("--no-html", action="store_true", help="write figures and index.md only")
    parser.add_argument("--timeout", type=int, default=1800, help="seconds per cell")
    parser.add_argument("--out", type=Path, default=DOCS, help="output folder")
    args = parser.parse_args(argv)
    os.environ["WORDROBE_FAST"] = "1" if args.fast else "0"
    os.environ.setdefault("WORDROBE_CACHE", str(ROOT / ".cache" / "docs"))
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    paths = sorted(p for p in NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")
                   if not args.only or any(p.stem.startswith(o) for o in args.only))
    if not paths:
        print(f"no notebook matches {args.only}", file=sys.stderr)
        return 2
    for p in paths:
        row = build(p, args.out, html=not args.no_html, timeout=args.timeout)
        print(f"{row['notebook']}: {row['figures']} figures in {row['seconds']} s -> {args.out / p.stem}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
