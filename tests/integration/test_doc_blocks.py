"""Every block the docs mark ``<!-- doc-test: run -->`` runs as written, in a scratch
folder, in the order of its page, and writes what its flags say it writes.

The folder holds the checkout's ``.venv`` and its files (read only, linked) and nothing
else, as a fresh checkout would.  A ``stickslip`` line (``$S ...`` or
``.venv/bin/stickslip ...``) runs through the CLI's own ``main`` in this process; any
other line (``cp``, ``.venv/bin/rerun rrd verify``) in ``bash``.  A page whose blocks
need a run of the main job (``runs/demo``) gets it as ``make demo`` makes it, once.
A ``<!-- doc-test: save FILE -->`` block is written to FILE for the blocks after it.
A page's blocks that start services (or run anything but ``stickslip``) run in the process
tier, section by section (``## `` headings), in their order; its others here, in theirs.
"""

from __future__ import annotations

import os
import shlex
import subprocess
from pathlib import Path

import pytest
from doc_blocks import DOCS, ROOT, Block, blocks

from hil.cli import main

LINKED = (".venv", "rigkit", "hil", "controller", "plant_emulator", "deploy", "docs")
SERVICES = ("hil run", "hil replay", " demo", "rerun ")
OUTPUTS = ("--out", "--plot", "--summary", "--csv", "--can-log")


def _lines(block: Block) -> list[str]:
    """The block's commands: continuations joined, comments and blank lines dropped."""
    joined = block.text.replace("\\\n", " ")
    lines = [line.split("  #", 1)[0].strip() for line in joined.splitlines()]
    return [line for line in lines if line and not line.startswith("#")]


def _stickslip(line: str) -> bool:
    return line.split(" ", 1)[0] in ("$S", ".venv/bin/stickslip", "stickslip")


def _starts_processes(block: Block) -> bool:
    """A line starts the services, reads the main job's run (made through them), or is
    another program than ``stickslip``."""
    return "runs/demo" in block.text or any(
        any(word in f" {line}" for word in SERVICES)
        or not (_stickslip(line) or line.startswith("S="))
        for line in _lines(block)
    )


def _page(doc: Path, starting: bool) -> list[Block]:
    """The page's blocks to run, of one kind (starting services or not), with every block
    it saves to a file."""
    return [
        b
        for b in blocks(doc)
        if b.mark.startswith("save ") or (b.mark == "run" and _starts_processes(b) is starting)
    ]


def _pages(starting: bool) -> list[Path]:
    return [doc for doc in DOCS if any(b.mark == "run" for b in _page(doc, starting))]


def _sections() -> list[object]:
    """Each page's sections whose blocks start processes, as test parameters: every other
    one marked ``lockstep`` (run beside the process session), so that the two sessions of
    the full tier take about as long."""
    found = [
        (doc, section)
        for doc in DOCS
        for section in dict.fromkeys(b.section for b in _page(doc, True) if b.mark == "run")
    ]
    return [
        pytest.param(doc, section, marks=[] if i % 2 else [pytest.mark.lockstep])
        for i, (doc, section) in enumerate(found)
    ]


def _scratch(tmp_path: Path) -> Path:
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def _outputs(argv: list[str]) -> list[str]:
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg in OUTPUTS]


def _cli(line: str, folder: Path) -> bool:
    """Run a ``stickslip`` line through the CLI's ``main`` and check what it writes;
    False if the line is not one (``S=...`` set the page's variable: nothing to do)."""
    if not _stickslip(line):
        return line.startswith("S=")
    argv = shlex.split(line)[1:]
    assert main(argv) == 0, line
    for written in _outputs(argv):
        path = folder / written
        assert path.exists() and (path.is_file() or any(path.iterdir())), (line, written)
    return True


def _cli_only(line: str, folder: Path) -> None:
    assert _cli(line, folder), f"{line}: not a stickslip command (a block for the services)"


def _any(line: str, folder: Path) -> None:
    if _cli(line, folder):
        return
    env = {**os.environ, "S": ".venv/bin/stickslip", "RERUN_ANALYTICS": "0"}
    done = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", line],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, f"{line}: {done.stderr[-2000:]}"


def _run_page(page: list[Block], folder: Path, monkeypatch, run_line) -> list[str]:
    monkeypatch.chdir(folder)
    monkeypatch.setenv("RERUN_ANALYTICS", "0")
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    if any("runs/demo" in b.text for b in page if b.mark == "run"):
        run_line("$S demo --out runs/demo", folder)  # what `make demo` runs first
    ran = []
    for block in page:
        if block.mark.startswith("save "):
            (folder / block.mark.removeprefix("save ")).write_text(block.text)
            continue
        for line in _lines(block):
            run_line(line, folder)
            ran.append(line)
    return ran


@pytest.mark.slow
@pytest.mark.parametrize("doc", _pages(starting=False), ids=lambda d: d.name)
def test_a_pages_offline_blocks_run_as_written(doc, tmp_path, monkeypatch):
    assert _run_page(_page(doc, False), _scratch(tmp_path), monkeypatch, _cli_only)


@pytest.mark.process
@pytest.mark.parametrize(("doc", "section"), _sections(), ids=lambda x: getattr(x, "name", x))
def test_a_sections_blocks_with_the_services_run_as_written(doc, section, tmp_path, monkeypatch):
    blocks = [b for b in _page(doc, True) if b.section == section]
    assert _run_page(blocks, _scratch(tmp_path), monkeypatch, _any)
