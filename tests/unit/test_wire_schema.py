"""The published wire schema is the code's, and an outside client decodes every message
with it alone."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rigkit.wire import (
    BitMeasurement,
    ClockProbe,
    ClockReply,
    ClockTick,
    SurfaceSample,
    TopDriveCommand,
    TopDriveLease,
)
from rigkit.wire_schema import published, wire_schema

DOC = Path(__file__).resolve().parents[2] / "docs" / "wire.md"


def test_the_published_file_is_what_the_code_says():
    assert published() == wire_schema()


def _outside_decode():
    """The docs' client: its ``decode`` and the schema lookup, without the Zenoh part."""
    block = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    code = block.split("conf = zenoh.Config")[0].replace("import json, struct, zenoh", "")
    code = code.replace('json.load(open("rigkit/wire_schema.json"))', "schema_file")
    import struct

    space = {"struct": struct, "schema_file": published()}
    exec(code, space)
    return space["decode"]


@pytest.mark.parametrize(
    "message",
    [
        BitMeasurement(123_456_789, 7, 12.5, 7600.0, 97347.0),
        ClockProbe(5, 9),
        ClockReply(6, 9),
        SurfaceSample(5, 40.0, 39.5, 7000.0),
        TopDriveCommand(99, 3, 37.5, 5, 1, 1_700_000_000_000_000_000),
        TopDriveLease(7, 1, 2, 1, 3),
        ClockTick(10_000_000, 1, 42),
    ],
)
def test_an_outside_client_decodes_every_message_from_the_schema_alone(message):
    decoded = _outside_decode()(message.encode())
    assert decoded.pop("message") == type(message).__name__
    assert decoded.pop("magic") == type(message).MAGIC
    assert decoded.pop("version") == type(message).VERSION
    assert decoded == message.__dict__
