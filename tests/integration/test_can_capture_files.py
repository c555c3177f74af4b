"""The CAN recorder's files and refusals, in process: every frame on the bus written in
python-can's ASC or BLF and read back the same; a capture that could not be made refused
in one line, exit 2, before anything is written.  (The recording of a real run, and the
docs' decoding of it, are ``tests/hil/test_can_capture.py``.)"""

from __future__ import annotations

import can
import pytest

from hil.cli import main
from hil.harness.can_capture import CanCapture


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_every_frame_on_the_bus_is_written_and_reads_back(tmp_path, suffix):
    path = tmp_path / f"bus{suffix}"
    capture = CanCapture(f"capture{suffix}", path, interface="virtual")
    sent = [
        can.Message(
            arbitration_id=0x101 + k % 4, data=bytes([k, 255 - k]) * 4, is_extended_id=False
        )
        for k in range(50)
    ]
    with can.Bus(interface="virtual", channel=f"capture{suffix}") as tool:
        for message in sent:
            tool.send(message)
        deadline = 200
        while capture.frames < len(sent) and deadline:
            tool.recv(0.01)
            deadline -= 1
    assert capture.close() == {"path": str(path), "frames": len(sent)}
    read = list(can.LogReader(str(path)))
    assert [(m.arbitration_id, bytes(m.data)) for m in read] == [
        (m.arbitration_id, bytes(m.data)) for m in sent
    ]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--transport", "zenoh", "--can-log", "{tmp}/bus.asc"], "it needs --transport can"),
        (["--can-log", "{tmp}/bus.csv"], "must end in .asc or .blf"),
        (["--can-log", "{tmp}/blocked/bus.asc"], "cannot make a folder in"),
    ],
)
def test_a_capture_that_cannot_be_made_is_one_line_and_nothing_starts(
    tmp_path, capsys, flags, message
):
    out = tmp_path / "run"
    (tmp_path / "blocked").write_text("a file where the folder would be\n")
    args = ["hil", "run", "--duration", "1", "--out", str(out)]
    assert main(args + [f.format(tmp=tmp_path) for f in flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("stickslip: error: --can-log")
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["blocked"]


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("bus.csv", b"", "a recording ends in .asc or .blf"),
        ("missing.asc", None, "no such file"),
        (
            "empty.asc",
            b"date Thu Dec 17 09:31:52.168 2026\nbase hex  timestamps absolute\n",
            "no MWD_BitSpeed frame",
        ),
        ("garbage.blf", b"\x00" * 100, "not a readable CAN recording"),
    ],
)
def test_a_recording_that_cannot_be_played_is_one_line_and_nothing_starts(
    tmp_path, capsys, name, content, message
):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    out = tmp_path / "replay"
    assert main(["hil", "replay", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(path) in err[0], err
    assert not out.exists()
