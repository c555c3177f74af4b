"""The Zenoh payloads described for outside tools: ``wire_schema.json`` beside the DBC.

Built from :mod:`rigkit.wire` itself (key, magic, version, the ``struct`` layout and
every field with its type and unit), so the published file cannot drift from the code: a
test compares them, and ``python -m rigkit.wire_schema`` writes it again.  The CAN
side is described by ``mwd.dbc``.
"""

from __future__ import annotations

import dataclasses
import json
import re
import struct
import sys
from importlib import resources
from typing import Any

from rigkit import wire

SCHEMA_RESOURCE = "wire_schema.json"

MESSAGES: tuple[tuple[str, type[Any], str], ...] = (
    (wire.KEY_MWD, wire.BitMeasurement, "an MWD sample (when the MWD link is Zenoh)"),
    (wire.KEY_MWD, wire.ClockReply, "the tool's answer to a clock probe"),
    (wire.KEY_MWD_PROBE, wire.ClockProbe, "the controller's clock probe, to the tool"),
    (
        wire.KEY_SURFACE,
        wire.SurfaceSample,
        "the top drive's speed, the string top's speed and torque",
    ),
    (wire.KEY_COMMAND, wire.TopDriveCommand, "the controller's top-drive speed command"),
    (wire.KEY_LEASE, wire.TopDriveLease, "the top-drive gateway: who holds the drive"),
    (
        wire.KEY_WOB_COMMAND,
        wire.WobCommand,
        "the controller's weight-on-bit command to the drawworks, under the drive's lease",
    ),
    (wire.KEY_DRAWWORKS, wire.DrawworksStatus, "the drawworks: the hook-load WOB and its target"),
    (wire.KEY_CLOCK, wire.ClockTick, "lockstep: the plant's tick"),
)

UNITS = {
    "t_ns": "ns",
    "tool_ns": "ns (the MWD tool's clock)",
    "bit_speed": "rad/s",
    "torque_on_bit": "N m",
    "weight_on_bit": "N",
    "top_drive_speed": "rad/s",
    "surface_speed": "rad/s",
    "surface_torque": "N m",
    "omega": "rad/s",
    "driller_weight_on_bit": "N",
    "target": "N",
}
ENUMS = {
    "source": {str(k): v for k, v in wire.CommandSource.NAMES.items()},
    "state": {str(k): v for k, v in wire.LEASE_STATES.items()},
}
STRUCT_TYPES = {
    "q": "int64",
    "Q": "uint64",
    "I": "uint32",
    "B": "uint8",
    "d": "float64",
}
FIELD_CODE = re.compile(r"(\d*)([a-zA-Z])")  # a struct field: a count, then its type
DESCRIPTIONS = {
    "tag": "HMAC-SHA256 of every byte before it under the writer's key, its first 16 bytes",
}


def _field_type(count: str, code: str) -> str:
    return f"bytes[{count}]" if code == "s" else STRUCT_TYPES[code]


def wire_schema() -> dict[str, Any]:
    messages = []
    for key, cls, doc in MESSAGES:
        layout = "<4sB" + cls.FORMAT
        fields = [
            {"name": "magic", "type": "bytes[4]", "value": cls.MAGIC.decode()},
            {"name": "version", "type": "uint8", "value": cls.VERSION},
        ]
        codes = FIELD_CODE.findall(cls.FORMAT)
        for f, (count, code) in zip(dataclasses.fields(cls), codes, strict=True):
            entry: dict[str, Any] = {"name": f.name, "type": _field_type(count, code)}
            if f.name in DESCRIPTIONS:
                entry["description"] = DESCRIPTIONS[f.name]
            if f.name in UNITS:
                entry["unit"] = UNITS[f.name]
            if f.name in ENUMS:
                entry["values"] = ENUMS[f.name]
            fields.append(entry)
        messages.append(
            {
                "name": cls.__name__,
                "key": key,
                "description": doc,
                "struct": layout,
                "size_bytes": struct.calcsize(layout),
                "fields": fields,
            }
        )
    return {
        "byte_order": "little-endian, packed (Python struct '<')",
        "times": "integer ns of the run's clock (CLOCK_MONOTONIC in realtime)",
        "messages": messages,
        "can": "the MWD's and the drawworks' CAN frames: mwd.dbc",
    }


def published() -> dict[str, Any]:
    """The schema file as installed with the package."""
    return json.loads(resources.files("rigkit").joinpath(SCHEMA_RESOURCE).read_text())


def main() -> None:
    """Write the schema file from the code (after a change to :mod:`rigkit.wire`)."""
    path = resources.files("rigkit").joinpath(SCHEMA_RESOURCE)
    text = json.dumps(wire_schema(), indent=2) + "\n"
    with open(str(path), "w") as out:
        out.write(text)
    sys.stdout.write(f"wrote {path}\n")


if __name__ == "__main__":
    main()
