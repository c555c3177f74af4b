"""The HMI servers on a thread of their own, with their own asyncio event loop, beside the
control loop: a slow client or a failing server never delays a control period.

:func:`start_hmi` starts what ``[hmi]`` asks for and returns once both listen, or raises
:class:`HmiError` (a port taken, a bad certificate) with the reason.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import os
import threading
from typing import Any

from controller.hmi.board import StatusBoard
from controller.hmi.settings import HmiSettings
from controller.hmi.users import Users

START_TIMEOUT_S = 30.0


class HmiError(RuntimeError):
    """An HMI server could not start."""


class HmiThread:
    def __init__(self, settings: HmiSettings, board: StatusBoard, rate_hz: float):
        self.settings = settings
        self.board = board
        self.rate_hz = rate_hz
        self.users = Users.load(settings.users_file)
        logging.getLogger("asyncua").setLevel(logging.WARNING)  # a line per request at INFO
        self.loop = asyncio.new_event_loop()
        self.servers: list[Any] = []
        self.thread = threading.Thread(target=self._serve, name="hmi", daemon=True)

    def _serve(self) -> None:
        # the loop's core and real-time priority are inherited: the HMI gives the priority up
        with contextlib.suppress(AttributeError, OSError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        self.loop.run_forever()

    async def _start(self) -> None:
        from controller.hmi.opcua_server import OpcUaServer
        from controller.hmi.web import WebHmi

        if self.settings.opcua:
            server = OpcUaServer(self.settings, self.board, self.users, self.rate_hz)
            await server.start()
            self.servers.append(server)
        if self.settings.web:
            web = WebHmi(self.settings, self.board, self.users, self.rate_hz)
            await web.start()
            self.servers.append(web)

    def start(self) -> HmiThread:
        self.thread.start()
        future = asyncio.run_coroutine_threadsafe(self._start(), self.loop)
        try:
            future.result(START_TIMEOUT_S)
        except concurrent.futures.TimeoutError:
            self.stop()
            raise HmiError(f"the HMI servers did not start within {START_TIMEOUT_S:g} s") from None
        except Exception as exc:
            self.stop()
            raise HmiError(f"the HMI servers did not start: {exc}") from exc
        return self

    def close(self) -> None:
        self.stop()

    def stop(self) -> None:
        async def stop_all() -> None:
            for server in reversed(self.servers):
                with contextlib.suppress(Exception):  # stopping: nothing left to protect
                    await server.stop()
            rest = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in rest:  # open event streams, client connections
                task.cancel()
            await asyncio.gather(*rest, return_exceptions=True)

        if self.thread.is_alive():
            future = asyncio.run_coroutine_threadsafe(stop_all(), self.loop)
            with contextlib.suppress(Exception):
                future.result(START_TIMEOUT_S)
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(START_TIMEOUT_S)
