"""The controller service's own tables: ``[loop]`` (how its loop runs) and ``[command]``
(its identity on the command key)."""

from __future__ import annotations

from dataclasses import dataclass

from rigkit.settings import MAX_CPU, MAX_DURATION_S, Settings, Spec, setting

LOOP_MODES = ("realtime", "lockstep")


@dataclass(frozen=True)
class LoopSettings(Settings):
    SECTION = "loop"

    mode: str = setting(
        "realtime",
        choices=LOOP_MODES,
        help="realtime: absolute deadlines of the monotonic clock; lockstep: the plant's ticks",
    )
    rate_hz: float = setting(200.0, unit="Hz", ge=1.0, le=5000.0, help="the control rate")
    duration_s: float = setting(
        -1.0, unit="s", ge=-1.0, le=MAX_DURATION_S, help="< 0: run until stopped"
    )
    sync_timeout_s: float = setting(
        0.2, unit="s", gt=0.0, le=60.0, help="lockstep: how long a tick's inputs are awaited"
    )
    fault_stall_after_s: float = setting(
        -1.0,
        unit="s",
        ge=-1.0,
        le=MAX_DURATION_S,
        help="fault injection: the loop hangs after this long; < 0: never",
    )
    cpu_affinity: list[int] = setting(
        help="e.g. [1]: a core of its own", items=Spec(ge=0, le=MAX_CPU), factory=list
    )
    realtime_priority: int = setting(
        0, ge=0, le=99, help="> 0: SCHED_FIFO at this priority (needs CAP_SYS_NICE)"
    )


@dataclass(frozen=True)
class CommandSettings(Settings):
    """``[command]``: ``writer_id``, this controller's identity on the command key (the
    top-drive gateway admits one writer at a time, see ``plant_emulator.command_gate``)."""

    SECTION = "command"

    writer_id: int = setting(
        1, ge=1, le=2**32 - 1, help="this controller's identity on the command key"
    )
    key_file: str = setting(
        "",
        help="the secret key this writer signs its commands with (0600, stickslip "
        "writer-key FILE; the gateway's writer_keys names the same file); empty: the "
        "bench's shared key",
    )
