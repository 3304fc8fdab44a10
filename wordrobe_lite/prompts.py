"""The one check of a text prompt, shared by every path that reads one (notebooks 03 and 04).

`check_prompt` accepts a description of 1 to `MAX_PROMPT_CHARS` characters with at least one letter.  Non-ASCII
text is NFKC-normalised (typographic quotes and dashes, full-width letters become their plain forms) and whitespace
is collapsed; control and invisible characters are refused.
"""
from __future__ import annotations

import unicodedata

#: Longest accepted prompt, characters (the text tower reads at most 128 tokens; garment prompts are a line).
MAX_PROMPT_CHARS = 500


def check_prompt(prompt) -> str:
    """The prompt, NFKC-normalised with whitespace collapsed, or a ValueError saying what is wrong with it."""
    if not isinstance(prompt, str):
        raise ValueError(f"the prompt must be a string, got {type(prompt).__name__}")
    text = unicodedata.normalize("NFKC", prompt)
    bad = sorted({f"U+{ord(ch):04X}" for ch in text if unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co")
                  and ch not in "\t\n\r"})
    if bad:
        raise ValueError(f"the prompt contains control or invisible characters ({', '.join(bad[:5])}); "
                         "type it as plain text")
    text = " ".join(text.split())
    if not text:
        raise ValueError('the prompt is empty; describe the garment, e.g. "a sleeveless knee-length dress"')
    if len(text) > MAX_PROMPT_CHARS:
        raise ValueError(f"the prompt has {len(text)} characters; describe the garment in at most "
                         f"{MAX_PROMPT_CHARS} (the text tower reads only the first 128 tokens)")
    if not any(ch.isalpha() for ch in text):
        raise ValueError(f"the prompt {text[:40]!r} has no letters; describe the garment in words")
    return text
