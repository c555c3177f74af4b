"""The web HMI for the bench and a tablet (aiohttp: the asyncio HTTP server the OPC UA
server's event loop already runs, with server-sent events built in).

* ``GET /``: the page (``static/``: plain HTML, CSS and script, nothing to build or fetch);
* ``GET /api/status``: the newest status as JSON (speeds in ``hmi.units``);
* ``GET /api/stream``: the same as server-sent events, one per status period;
* ``GET /api/history``: the trend's last minute (``t_s``, ``bit_speed``,
  ``top_drive_speed``, ``setpoint_applied``, oldest first, speeds in ``hmi.units``,
  unknowns null), so that a page opened mid-run draws it at once;
* ``POST /api/login`` ``{"user", "password"}``: a session cookie (HttpOnly, SameSite=Strict)
  for a user of ``hmi.users_file`` (429 with ``Retry-After`` while the name's logins are
  held back after wrong passwords; sessions expire: :mod:`controller.hmi.sessions`);
  ``POST /api/logout``;
* ``POST /api/action`` ``{"setpoint": x}`` | ``{"engage": bool}`` | ``{"law": name}`` |
  ``{"acknowledge": name}``: an operator's action (401 without a session, 403 for a viewer,
  400 for a malformed or refused one, with the reason).

Writes need a JSON body and the session cookie, which the browser sends only to this
origin: another site's page cannot write.
"""

from __future__ import annotations

import asyncio
import json
import math
import ssl
from pathlib import Path
from typing import Any

from aiohttp import web

from controller.hmi.board import TREND_S, BoardServer, StatusBoard, json_safe
from controller.hmi.sessions import Sessions
from controller.hmi.settings import HmiSettings
from controller.hmi.users import User, Users
from controller.operator import action_from
from rigkit.settings import SettingsError

STATIC = Path(__file__).with_name("static")
COOKIE = "stickslip_session"
SPEED_KEYS = (
    "setpoint_request",
    "setpoint_applied",
    "bit_speed",
    "top_drive_speed",
    "top_drive_command",
    "stick_slip_floor_rad_s",
)


def in_units(status: dict[str, Any], settings: HmiSettings) -> dict[str, Any]:
    """The status with its speeds in the driller's unit, JSON-safe."""
    f = settings.unit_factor
    out = json_safe(status)
    for key in SPEED_KEYS:
        if isinstance(out.get(key), (int, float)):
            out[key] = out[key] * f
    if "setpoint_range" in out:
        out["setpoint_range"] = [v * f for v in out["setpoint_range"]]
    if "floor_curve" in out:
        out["floor_curve"] = [[wob, z * f] for wob, z in out["floor_curve"]]
    out["units"] = settings.units
    return out


def _short(body: Any) -> str:
    text = json.dumps(body, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


class WebHmi(BoardServer):
    def __init__(self, settings: HmiSettings, board: StatusBoard, users: Users, rate_hz: float):
        super().__init__(settings, board, users, rate_hz)
        self.sessions = Sessions()
        self.runner: web.AppRunner | None = None
        self.streams: set[asyncio.Task[Any]] = set()
        app = web.Application(client_max_size=16 * 1024)
        app.add_routes(
            [
                web.get("/", self.page),
                web.get("/api/status", self.status),
                web.get("/api/stream", self.stream),
                web.get("/api/history", self.history),
                web.post("/api/login", self.login),
                web.post("/api/logout", self.logout),
                web.post("/api/action", self.action),
                web.static("/static", STATIC),
            ]
        )
        self.app = app

    async def start(self) -> None:
        s = self.settings
        context = None
        if s.web_certificate:
            context = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
            context.load_cert_chain(s.web_certificate, s.web_private_key)
        self.runner = web.AppRunner(self.app, access_log=None)
        await self.runner.setup()
        site = web.TCPSite(self.runner, s.web_host, s.web_port, ssl_context=context)
        await site.start()

    async def stop(self) -> None:
        for task in self.streams:  # an open event stream would hold the shutdown
            task.cancel()
        if self.runner is not None:
            await self.runner.cleanup()

    async def page(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(STATIC / "index.html")

    def _status(self) -> dict[str, Any]:
        return in_units(self.board.status(), self.settings)

    async def status(self, request: web.Request) -> web.Response:
        user = self._user(request)
        return web.json_response({**self._status(), "user": user.name if user else None})

    async def history(self, request: web.Request) -> web.Response:
        trend = self.board.trend()
        f = self.settings.unit_factor
        shown: dict[str, Any] = {"t_s": trend.pop("t_s"), "units": self.settings.units}
        shown["window_s"] = TREND_S
        for key, values in trend.items():
            shown[key] = [v * f for v in values]
        return web.json_response(json_safe(shown))

    async def stream(self, request: web.Request) -> web.StreamResponse:
        response = web.StreamResponse(
            headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache"}
        )
        await response.prepare(request)
        task = asyncio.current_task()
        if task is not None:
            self.streams.add(task)
        shown = -1
        try:
            while True:
                if self.board.version != shown:
                    shown = self.board.version
                    data = json.dumps(self._status(), allow_nan=False, default=str)
                    await response.write(f"data: {data}\n\n".encode())
                await asyncio.sleep(self.period_s / 2)
        except ConnectionResetError:  # the browser went away
            pass
        finally:
            self.streams.discard(task)
        return response

    def _user(self, request: web.Request) -> User | None:
        return self.sessions.user(request.cookies.get(COOKIE, ""))

    async def _json(self, request: web.Request) -> Any:
        if request.content_type != "application/json":
            raise web.HTTPUnsupportedMediaType(text="send application/json")
        try:
            return await request.json()
        except (ValueError, RecursionError):  # nested too deep for the parser: malformed too
            raise web.HTTPBadRequest(text="malformed JSON") from None

    async def login(self, request: web.Request) -> web.Response:
        body = await self._json(request)
        if not isinstance(body, dict):
            raise web.HTTPBadRequest(text='send {"user": ..., "password": ...}')
        name, password = body.get("user"), body.get("password")
        if not isinstance(name, str) or not isinstance(password, str):
            raise web.HTTPUnauthorized(text="unknown user or wrong password")
        held = self.sessions.held_for(name)
        if held > 0.0:
            raise web.HTTPTooManyRequests(
                text=f"too many wrong passwords for {name!r}: try again in {math.ceil(held)} s",
                headers={"Retry-After": str(math.ceil(held))},
            )
        user = await asyncio.to_thread(self.users.authenticate, name, password)
        if user is None:
            self.sessions.failed(name)
            raise web.HTTPUnauthorized(text="unknown user or wrong password")
        token = self.sessions.open(user)
        response = web.json_response({"user": user.name, "role": user.role})
        secure = bool(self.settings.web_certificate)
        response.set_cookie(COOKIE, token, httponly=True, samesite="Strict", secure=secure)
        return response

    async def logout(self, request: web.Request) -> web.Response:
        self.sessions.close(request.cookies.get(COOKIE, ""))
        response = web.json_response({"user": None})
        response.del_cookie(COOKIE)
        return response

    async def action(self, request: web.Request) -> web.Response:
        user = self._user(request)
        if user is None:
            raise web.HTTPUnauthorized(text="log in to command the controller")
        if not user.may_write:
            raise web.HTTPForbidden(text=f"{user.name} is a viewer")
        body = await self._json(request)
        try:
            value = body.get("setpoint") if isinstance(body, dict) else None
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                body = {**body, "setpoint": value / self.settings.unit_factor}
            action = action_from(body)
        except (SettingsError, TypeError) as exc:
            self.board.inbox.refuse(f"an action {_short(body)}", str(exc), f"web:{user.name}")
            raise web.HTTPBadRequest(text=str(exc)) from None
        why = self.board.submit(action, f"web:{user.name}")
        if why is not None:
            raise web.HTTPBadRequest(text=f"refused: {why}")
        return web.json_response({"queued": action.describe()})
