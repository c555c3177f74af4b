"""What every service opens at start and must close whatever happens, in one place.

Order matters: scheduling before any thread exists (Zenoh's and Rerun's threads inherit
the core and the policy), the Zenoh session before the trace (a refused link config leaves
no file behind), and on the way out STOPPING=1 first, then channels, trace (flushed),
session and the notify socket.  A service that fails before READY (a busy HMI port, a
link that will not open) leaves no trace either: its files, which hold nothing of a run,
are deleted.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from rigkit.process.notify import Notifier, apply_scheduling, settle_memory
from rigkit.telemetry import TraceSettings, TraceSink, open_trace, require_writable
from rigkit.transport.channel import Channel, Closes
from rigkit.transport.zenoh import ZenohChannel, ZenohSession, ZenohSettings

log = logging.getLogger(__name__)


class ServiceResources(Closes):
    def __init__(
        self,
        zenoh: ZenohSettings,
        trace: TraceSettings,
        cpu_affinity: list[int],
        realtime_priority: int = 0,
    ):
        for key, path in trace.output_paths().items():
            require_writable(key, path)
        apply_scheduling(cpu_affinity, realtime_priority)
        self.notifier = Notifier()
        self.channels: list[Channel[Any]] = []
        try:
            self.zenoh = ZenohSession(zenoh)
        except BaseException:
            self.notifier.close()
            raise
        self.trace: TraceSink = open_trace(trace, self.zenoh)
        self.started = False

    def channel(self, key: str, publish: bool, subscribe: bool) -> ZenohChannel:
        return self.track(self.zenoh.channel(key, publish=publish, subscribe=subscribe))

    def track(self, channel: Any) -> Any:
        self.channels.append(channel)
        return channel

    def ready(self, detail: str) -> None:
        """The loop is about to run: READY=1 to systemd and READY on stdout."""
        self.started = True
        settle_memory()
        self.notifier.ready(detail)
        print("READY", flush=True)

    def close(self) -> None:
        self.notifier.stopping()
        for channel in self.channels:
            channel.close()
        self.trace.close()
        if not self.started:
            self.trace.discard()
        self.zenoh.close()
        self.notifier.close()


def write_stats(path: str, stats: dict[str, Any]) -> None:
    """The run's statistics as JSON; a disk that cannot take them is logged, not raised
    (the service has stopped cleanly by then)."""
    if path:
        try:
            Path(path).write_text(json.dumps(stats, indent=2) + "\n")
        except OSError as exc:
            log.error("cannot write the stats to %s: %s", path, exc)
