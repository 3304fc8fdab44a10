"""How a prompt is read for its shape, and what ``wordrobe generate`` says about prompts that ask for too much or
nothing (notebook 03).

The embedded text tower turns any string into an embedding, and the retrieval prior always finds *some* training
garment near it: a prompt with no garment in it would get a garment chosen by accident, silently.  `read_prompt`
looks at the words first, with the garment lexicon (`wordrobe_lite.garments.lexicon`) and the texture's colour,
pattern and fabric vocabulary (`wordrobe_lite.texture.generators.prompt`):

* **a garment named** ("a red hoodie"): the shape is made from the prompt;
* **words that cannot hold together** ("a sleeveless long-sleeved top"): a warning names the words no garment can
  satisfy at once; the shape follows the rest of the words (the prior keeps the garments that fit most of them);
* **things our categories cannot make** ("a bikini"): a warning names the nearest garment;
* **only garment details** ("something hooded and long-sleeved"): the training captions nearest to the words
  choose the garment, and a warning says so;
* **only colours or fabrics** ("something red"): the shape is the default garment (`DEFAULT_GARMENT`), textured
  as asked, and a warning says so;
* **no word it knows** (nonsense, or another language: "une robe rouge longue"): the default garment too, with a
  warning listing the words it did not know.

The warnings go into ``report.json`` (``warnings``) and to the terminal; nothing is refused, so a batch of prompts
(``--prompts FILE``) always runs to the end.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..garments.lexicon import conflicting_words, find_words, normalize, unsupported_words, word
from ..prompts import check_prompt
from ..texture.generators.prompt import GARMENT_WORDS, STOPWORDS, parse_prompt

#: The garment a prompt without one gets: the most common garment there is, and one of the training words.
DEFAULT_GARMENT = "a t-shirt"
#: Words that say nothing about a garment ("something red", "I want ..."), on top of the texture's filler words.
FILLER = frozenset("""
something anything thing things item piece i me we want would like please make give need get nice new pretty
cool lovely beautiful kind sort just really
""".split())


@dataclass(frozen=True)
class PromptReading:
    """What `read_prompt` found: the prompt, the text the shape is made from, and the warnings for the user."""

    prompt: str
    shape_prompt: str
    warnings: tuple[str, ...] = ()

    @property
    def default_shape(self) -> bool:
        """True when the prompt named no garment and the shape is `DEFAULT_GARMENT`."""
        return self.shape_prompt != self.prompt

    def record(self) -> dict:
        """For report.json."""
        return {"shape_prompt": self.shape_prompt, "default_shape": self.default_shape}


def _quoted(words) -> str:
    return ", ".join(repr(w) for w in words)


def _position(prompt: str, text: str) -> int:
    i = f" {normalize(prompt)} ".find(f" {normalize(text)} ")
    return i if i >= 0 else len(prompt)


def read_prompt(prompt: str) -> PromptReading:
    """The reading of one prompt (module docstring); a ValueError only for what `check_prompt` refuses."""
    prompt = check_prompt(prompt)
    found = find_words(prompt)
    nouns = [t for t in found if word(t).part == "noun"]
    warnings = list(unsupported_words(prompt))
    found.sort(key=lambda t: _position(prompt, t))
    conflict = conflicting_words(found)
    if conflict:
        warnings.append(f"{conflict[0]!r} and {conflict[1]!r} contradict each other; the shape follows the "
                        "training garments that fit most of the words")
    if nouns or warnings:
        return PromptReading(prompt, prompt, tuple(warnings))
    if found:  # garment details but no garment
        warnings.append("the prompt names no garment the lexicon knows (a dress, trousers, a hoodie, ...); the "
                        "garment comes from the training captions nearest to its words")
        return PromptReading(prompt, prompt, tuple(warnings))
    spec = parse_prompt(prompt, warn=False)
    skip = STOPWORDS | FILLER | GARMENT_WORDS
    unknown = [t for t in spec.ignored if t not in skip]
    texture = [n for n, _ in spec.accent_colours] if "colours" in spec.defaults_used else \
        [n for n, _ in spec.colours + spec.accent_colours]
    texture += [x for x, key in ((spec.pattern, "pattern"), (spec.material, "material")) if key not in spec.defaults_used]
    texture = list(dict.fromkeys(texture))
    hint = f'name one, for example "{f"a {texture[0]} dress" if texture else "a red knee-length dress"}"'
    if texture and not spec.fallback:
        msg = (f"the prompt names no garment, only its colours or fabric ({_quoted(texture)}); the shape is the "
               f"default garment, {DEFAULT_GARMENT} ({hint})")
        if unknown:
            msg += f"; words not understood: {_quoted(unknown)} (prompts are read in English)"
    elif unknown:
        msg = (f"no word of the prompt is one wordrobe knows ({_quoted(unknown)}): prompts are read as English "
               f"garment descriptions; the shape is the default garment, {DEFAULT_GARMENT}, in plain grey ({hint})")
    else:
        msg = (f"the prompt names no garment; the shape is the default garment, {DEFAULT_GARMENT} ({hint})")
    return PromptReading(prompt, DEFAULT_GARMENT, (msg,))


def texture_warnings(texture_prompt: str) -> list[str]:
    """The procedural texture's fallback said in words: a texture prompt with no colour, pattern or fabric it
    knows is textured plain grey cotton."""
    spec = parse_prompt(check_prompt(texture_prompt), warn=False)
    if not spec.fallback:
        return []
    return [f"the texture prompt {texture_prompt!r} names no colour, pattern or fabric the procedural texture knows; "
            "the texture is plain grey cotton (try e.g. \"navy denim\" or \"red and white stripes\")"]
