"""Every shell and Python block of the README and docs/ says how the suite runs it: by the
block runner as written, by a named test that reads it from the doc, or not at all, with
the reason (``tests/doc_blocks.py``)."""

from __future__ import annotations

import pytest
from doc_blocks import ROOT, runnable_blocks

BLOCKS = runnable_blocks()


def test_the_docs_have_blocks_to_hold():
    assert len(BLOCKS) >= 20


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: b.name)
def test_each_block_says_how_it_is_run(block):
    mark = block.mark
    assert mark, f"{block.name}: no <!-- doc-test: ... --> before the block"
    if mark == "run":
        return
    if mark.startswith("not run: "):
        assert len(mark) > len("not run: ") + 10, f"{block.name}: say why it is not run"
        return
    test = ROOT / mark
    assert test.is_file() and test.name.startswith("test_"), f"{block.name}: {mark}?"
    assert block.doc.name in test.read_text(), f"{mark} does not read {block.doc.name}"
