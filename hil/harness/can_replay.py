"""A recorded CAN bus played back into the controller, against a plant
(``stickslip hil replay FILE``).

The recording (ASC or BLF, as ``hil run --can-log`` writes it, or a bench's or a rig's)
gives the MWD tool's frames (``MWD_BitSpeed`` and ``MWD_Loads`` of ``rigkit/mwd.dbc``);
the run is the scenario's, on the wall clock, over CAN, with a plant whose own tool is
silent (``mwd.profile = none``): the plant answers the controller's commands and gives it
the surface signals and the drive's lease, the recording gives it the bit speed.  Each
recorded sample goes on the bus when as much time has passed since the first as its
tool stamp says (the recorded link's own delays are not replayed, whatever the capture's
clock was: a lockstep capture plays at its simulated pace), stamped again with the
instant it is sent on the run's clock (CLOCK_MONOTONIC: the recorded tool clock's
reading means nothing to this run); its loads frame follows it.  The tool cannot answer
the controller's clock probes, so the controller places the stamps by the one-way
estimate; and the recorded bit speed is not this plant's, so the check that the MWD agrees
with the surface signals is off (``safety.mwd_plausibility_rad_s = 0``): the controller
acts on the recording as it came.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.harness.can_capture import FORMATS
from rigkit.wire import DecodedBitSpeed

if TYPE_CHECKING:
    from hil.scenarios.scenario import Scenario

PLANT_SLACK_S = 30.0  # the plant's run outlasts the recording: the replay's end ends it


class ReplayError(ValueError):
    """A recording that cannot be played (its message names the file)."""


@dataclass(frozen=True)
class RecordedFrame:
    at_s: float  # tool time since the recording's first sample
    arbitration_id: int
    data: bytes
    reading: DecodedBitSpeed | None  # what a bit-speed frame says (None: its loads frame)


def recorded_mwd_frames(path: Path) -> list[RecordedFrame]:
    """The tool's samples of a recording, at their tool times; a file that is not a
    recording of them is refused naming it."""
    import can

    from rigkit.wire import (
        CAN_ID_BIT_SPEED,
        CAN_ID_LOADS,
        CanFrame,
        WireError,
        decode_mwd_frame,
        unwrap_timestamp_us,
    )

    if path.suffix.lower() not in FORMATS:
        raise ReplayError(f"{path}: a recording ends in .asc or .blf")
    if not path.is_file():
        raise ReplayError(f"{path}: no such file")
    frames: list[RecordedFrame] = []
    first_ns = last_ns = None
    try:
        for message in can.LogReader(str(path)):
            data = bytes(message.data)
            if message.arbitration_id == CAN_ID_BIT_SPEED:
                try:
                    reading = decode_mwd_frame(CanFrame(CAN_ID_BIT_SPEED, data))
                except WireError:
                    continue  # a frame the tool could not have sent
                assert isinstance(reading, DecodedBitSpeed)
                stamp_ns = reading.timestamp_us * 1000
                last_ns = unwrap_timestamp_us(reading.timestamp_us, last_ns or stamp_ns)
                first_ns = last_ns if first_ns is None else first_ns
                at = max((last_ns - first_ns) * 1e-9, 0.0)
                frames.append(RecordedFrame(at, CAN_ID_BIT_SPEED, data, reading))
            elif message.arbitration_id == CAN_ID_LOADS and frames:
                frames.append(RecordedFrame(frames[-1].at_s, CAN_ID_LOADS, data, None))
    except Exception as error:  # python-can's readers raise their own kinds (BLFParseError)
        raise ReplayError(f"{path}: not a readable CAN recording ({error})") from error
    if not frames:
        raise ReplayError(f"{path}: no MWD_BitSpeed frame in it")
    return frames


class CanReplay:
    """Sends ``frames`` on ``channel`` (python-can ``remote``) at their times from
    :meth:`start`, on a thread of its own, until they end or :meth:`stop`."""

    def __init__(self, channel: str, frames: list[RecordedFrame]):
        import can

        self.frames = frames
        self.sent = 0
        self._bus: Any = can.Bus(interface="remote", channel=channel)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, name="can-replay", daemon=True)

    def start(self) -> CanReplay:
        self._thread.start()
        return self

    def _play(self) -> None:
        import can

        from rigkit.wire import BitMeasurement, encode_mwd_frames

        started_ns = time.monotonic_ns()
        for frame in self.frames:
            due_ns = started_ns + round(frame.at_s * 1e9)
            if self._stop.wait(max(due_ns - time.monotonic_ns(), 0) * 1e-9):
                return
            data, r = frame.data, frame.reading
            if r is not None:  # stamped again: the instant it is sent
                sample = BitMeasurement(due_ns, r.seq, r.bit_speed, 0.0, 0.0)
                data = encode_mwd_frames(sample, r.status, with_loads=False)[0].data
            message = can.Message(
                arbitration_id=frame.arbitration_id, data=data, is_extended_id=False
            )
            self._bus.send(message)
            self.sent += 1

    def wait(self, timeout_s: float) -> None:
        """Until every frame is sent (or ``timeout_s``)."""
        self._thread.join(timeout_s)

    def stop(self) -> dict[str, Any]:
        """Ends the playback (if it has not ended) and leaves the bus; what it sent."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)
        self._bus.shutdown()
        return {"frames": len(self.frames), "sent": self.sent}


def replay_hil(
    recording: Path, scenario: Scenario, out: Path, progress: bool = False
) -> dict[str, Any]:
    """Play ``recording`` into the controller of ``scenario``'s run (realtime, over CAN,
    the plant's tool silent, the one-way clock); the run ends, in order, when the last
    frame is sent.  The run's summary, with ``replay``: the file, its samples' frames and
    how many were sent."""
    from hil.harness.session import HilSession

    frames = recorded_mwd_frames(recording)  # refused before anything starts
    scenario = scenario.with_tables(
        {
            "loop": {"mode": "realtime"},
            "mwd": {"profile": "none"},
            "clock": {"method": "one_way"},
            "safety": {"mwd_plausibility_rad_s": 0.0},
            "scenario": {"duration_s": frames[-1].at_s + PLANT_SLACK_S},
        }
    )
    with HilSession(scenario, "can", out) as session:
        if progress:
            print(
                f"stickslip hil: replaying {recording} ({frames[-1].at_s:.1f} s, "
                f"{len(frames)} frames) into {scenario.name}; can {session.endpoints['can']}",
                file=sys.stderr,
                flush=True,
            )
        replay = CanReplay(session.plant_cfg["can"]["channel"], frames).start()
        interrupted = False
        try:
            replay.wait(frames[-1].at_s + PLANT_SLACK_S)
        except KeyboardInterrupt:
            interrupted = True
        played = replay.stop()
        summary = session.finish()
    summary["replay"] = {"recording": str(recording), **played}
    if interrupted:
        summary["interrupted"] = True
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if interrupted:
        raise KeyboardInterrupt
    return summary
