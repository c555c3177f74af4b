"""The fenced code blocks of the README and docs/, with what the docs say of running them.

Every ``sh`` and ``python`` block is preceded by one of these HTML comments (unseen when
the page is rendered):

* ``<!-- doc-test: run -->``: ``tests/integration/test_doc_blocks.py`` runs it as written;
* ``<!-- doc-test: TEST_FILE -->``: that test runs it, reading it from the doc;
* ``<!-- doc-test: not run: REASON -->``: it cannot run in the suite, for that reason.

``tests/unit/test_doc_marks.py`` holds every block to one of them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
RUNNABLE = ("sh", "python")
_BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
_MARK = re.compile(r"<!-- doc-test: (.+?) -->\s*$")
_HEADING = re.compile(r"^## (.+)$", re.M)


@dataclass(frozen=True)
class Block:
    doc: Path
    line: int  # of the opening fence
    language: str
    text: str
    mark: str  # what the comment before it says, "" if none
    section: str = ""  # the ``## `` heading it stands under

    @property
    def name(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


def blocks(doc: Path) -> list[Block]:
    """The fenced blocks of ``doc`` in order."""
    text = doc.read_text()
    found = []
    for match in _BLOCK.finditer(text):
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        mark = _MARK.search(before)
        headings = _HEADING.findall(text[: match.start()])
        found.append(
            Block(
                doc,
                text[: match.start()].count("\n") + 1,
                match.group(1),
                match.group(2),
                mark.group(1) if mark else "",
                headings[-1] if headings else "",
            )
        )
    return found


def runnable_blocks() -> list[Block]:
    """Every ``sh`` and ``python`` block of the README and docs/."""
    return [b for doc in DOCS for b in blocks(doc) if b.language in RUNNABLE]
