"""Generated sections of a markdown file (docs/results.md): the text between two markers that name the script
writing it, replaced in place so the prose around it, typed by hand, stays.

    <!-- bench/NAME.py: begin -->          one section per script, or
    <!-- bench/NAME.py SECTION: begin -->  several, told apart by SECTION
    ...generated text...
    <!-- bench/NAME.py: end -->
"""

from __future__ import annotations

import re

_BEGIN = re.compile(r"<!-- (bench/[\w./-]+\.py)(?: ([\w-]+))?: begin -->")


def markers(script: str, section: str | None = None) -> tuple[str, str]:
    """The begin and end markers of ``script``'s (``section``) text, e.g. ``bench/net.py``."""
    name = f"{script} {section}" if section else script
    return f"<!-- {name}: begin -->", f"<!-- {name}: end -->"


def read_section(doc: str, script: str, section: str | None = None) -> str | None:
    """The text between the markers (without them, without the newlines next to them); None if absent."""
    begin, end = markers(script, section)
    if begin not in doc or end not in doc:
        return None
    return doc[doc.index(begin) + len(begin) : doc.index(end)].strip("\n")


def replace_section(doc: str, script: str, section: str | None, body: str, heading: str) -> str:
    """``doc`` with the text between the markers replaced by ``body``; without the markers, ``heading`` and
    the marked ``body`` are appended."""
    begin, end = markers(script, section)
    marked = f"{begin}\n{body}\n{end}"
    if begin in doc and end in doc:
        return doc[: doc.index(begin)] + marked + doc[doc.index(end) + len(end) :]
    return doc.rstrip("\n") + f"\n\n{heading}\n\n{marked}\n"


def scripts_in(doc: str) -> list[str]:
    """Every script that has a section in ``doc``, in order of appearance, each once."""
    out: list[str] = []
    for m in _BEGIN.finditer(doc):
        if m.group(1) not in out:
            out.append(m.group(1))
    return out
