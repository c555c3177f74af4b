"""The HIL harness: the CAN server, the plant and the controller as real processes.

Each service is started through its console-script entry point with a TOML config the
harness writes into the run directory, exactly as systemd would start it; the harness
waits for each to print READY, runs the scenario, stops them with SIGTERM (SIGKILL only
after ``STOP_TIMEOUT_S``) and writes ``summary.json`` beside the ``.rrd`` files:
the metric keys of ``simulate`` plus timing, latency and fault counters.
All endpoints are on 127.0.0.1 with free ports picked at start.
"""

from __future__ import annotations

import contextlib
import copy
import json
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controller.operator import OperatorAction
from hil.evaluation.metrics import (
    METRIC_KEYS,
    drawworks_summary,
    request_in_force,
    run_metrics,
    sensing_summary,
)
from hil.harness.can_capture import CanCapture, check_capture_path
from hil.scenarios.scenario import Scenario
from rigkit.command_auth import write_key_file
from rigkit.well import default_well, load_well, well_toml

READY_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 10.0
REALTIME_SLACK_S = 10.0  # s past the run's length for the plant's DONE (a loaded machine)
LOCKSTEP_SLACK_S = 120.0
PROGRESS_EVERY_S = 5.0


class HarnessError(RuntimeError):
    """A service did not start, did not stop, or failed."""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def entry_point(name: str) -> list[str]:
    """The console script beside this interpreter (as installed), else ``python -m``."""
    script = Path(sys.executable).with_name(name)
    if script.exists():
        return [str(script)]
    module = {"stickslip-controller": "controller", "stickslip-plant": "plant_emulator"}[name]
    return [sys.executable, "-m", module]


def dump_toml(data: dict[str, dict[str, Any]]) -> str:
    """The two-level TOML the service configs need (scalars, lists, inline tables)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int | float):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):  # an inline table, e.g. zenoh.tls
            return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"
        raise TypeError(f"cannot write {v!r} to TOML")

    lines = []
    for section, body in data.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {value(v)}" for k, v in body.items()]
        lines.append("")
    return "\n".join(lines)


@dataclass
class Service:
    name: str
    process: subprocess.Popen[str]
    log_path: Path
    lines: list[str] = field(default_factory=list)

    def wait_for_line(self, wanted: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.poll_line(wanted, 0.1):
                return
        raise HarnessError(f"{self.name} did not print {wanted} within {timeout:g} s")

    def poll_line(self, wanted: str, wait_s: float) -> bool:
        """True once the service has printed ``wanted``; a service that exits first is a
        :class:`HarnessError` with the error line of its log."""
        assert self.process.stdout is not None
        if not _readable(self.process.stdout, wait_s):
            return False
        line = self.process.stdout.readline()
        if line:
            self.lines.append(line.strip())
            return line.strip() == wanted
        code = self.process.wait()  # the end of its output: it has exited
        raise HarnessError(f"{self.name} exited with {code} before {wanted}: {self.error_line()}")

    def error_line(self) -> str:
        """What the service's log says last of what went wrong (its last line otherwise)."""
        try:
            lines = [ln.strip() for ln in self.log_path.read_text(errors="replace").splitlines()]
        except OSError:
            return f"see {self.log_path}"
        lines = [ln for ln in lines if ln]
        errors = [ln for ln in lines if "error" in ln.lower()]
        return (errors or lines or [f"nothing logged; see {self.log_path}"])[-1]

    def wait_for_log(self, text: str, timeout: float, start: int = 0) -> int:
        """Until the service's log holds ``text`` past byte ``start`` (the event it logs,
        rather than a guess at how long it takes); returns the offset past that line."""
        deadline = time.monotonic() + timeout
        while True:
            data = self.log_path.read_text(errors="replace")
            found = data.find(text, start)
            if found >= 0:
                end = data.find("\n", found)
                return len(data) if end < 0 else end + 1
            if self.process.poll() is not None:
                raise HarnessError(f"{self.name} exited before logging {text!r}")
            if time.monotonic() > deadline:
                raise HarnessError(f"{self.name} did not log {text!r} within {timeout:g} s")
            time.sleep(0.02)

    def send_signal(self, sig: int = signal.SIGTERM) -> None:
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, sig)

    def stop(self, sig: int = signal.SIGTERM) -> int:
        self.send_signal(sig)
        try:
            return self.process.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
            raise HarnessError(f"{self.name} ignored SIGTERM; killed") from None


def _readable(stream: Any, timeout: float) -> bool:
    ready, _, _ = select.select([stream], [], [], timeout)
    return bool(ready)


def start_service(name: str, command: list[str], run_dir: Path, env: dict[str, str]) -> Service:
    log_path = run_dir / f"{name}.log"
    log = log_path.open("w")
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=log,
        text=True,
        start_new_session=True,
        env=env,
        cwd=run_dir,
    )
    return Service(name, process, log_path)


def start_can_server(run_dir: Path, port: int, env: dict[str, str]) -> Service:
    command = [
        sys.executable,
        "-m",
        "can_remote",
        "-i",
        "virtual",
        "-c",
        "0",
        "-H",
        "127.0.0.1",
        "-p",
        str(port),
    ]
    service = start_service("can-server", command, run_dir, env)
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        if service.process.poll() is not None:
            raise HarnessError(f"CAN server exited; see {service.log_path}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return service
        except OSError:
            time.sleep(0.05)
    service.stop()
    raise HarnessError("CAN server did not open its port")


def wait_ready(services: list[Service], timeout: float) -> None:
    """Until every service has printed READY; the first to exit before it fails the wait
    at once (with its error line), whichever it is."""
    deadline = time.monotonic() + timeout
    waiting = list(services)
    while waiting:
        if time.monotonic() > deadline:
            names = ", ".join(s.name for s in waiting)
            raise HarnessError(f"{names} did not print READY within {timeout:g} s")
        waiting = [s for s in waiting if not s.poll_line("READY", 0.05)]


@dataclass
class RunLayout:
    run_dir: Path
    zenoh_port: int
    can_port: int
    controller_zenoh_port: int
    recording_id: str
    epoch_ns: int


def service_configs(
    scenario: Scenario, transport: str, layout: RunLayout, duration: float | None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The plant's and the controller's config tables for this run."""
    d = layout.run_dir
    endpoint = f"tcp/127.0.0.1:{layout.zenoh_port}"
    can_channel = f"ws://127.0.0.1:{layout.can_port}/"
    plant: dict[str, Any] = copy.deepcopy(dict(scenario.plant_tables))
    ctl: dict[str, Any] = copy.deepcopy(dict(scenario.controller_tables))
    _well_files(scenario, d, plant, ctl)
    _writer_key(d, plant, ctl)
    if duration is not None:
        plant.setdefault("scenario", {})["duration_s"] = duration
    plant.setdefault("mwd", {})["transport"] = transport
    plant["can"] = {"interface": "remote", "channel": can_channel}
    plant["zenoh"] = {"listen": [endpoint], "connect": []}
    plant["trace"] = {
        "rrd_path": str(d / "plant.rrd"),
        "recording_id": layout.recording_id,
        "trace_path": str(d / "plant_trace.npz"),
        "mwd_log_path": str(d / "mwd_memory_log.csv"),
        "stats_path": str(d / "plant_stats.json"),
        "epoch_ns": layout.epoch_ns,
    }
    ctl["mwd"] = {"transport": transport}
    ctl["can"] = {"interface": "remote", "channel": can_channel}
    # the controller listens too, so that tools (and tests) can reach both peers directly
    ctl["zenoh"] = {
        "listen": [f"tcp/127.0.0.1:{layout.controller_zenoh_port}"],
        "connect": [endpoint],
    }
    ctl["trace"] = {
        "rrd_path": str(d / "controller.rrd"),
        "recording_id": layout.recording_id,
        "stats_path": str(d / "controller_stats.json"),
        "epoch_ns": layout.epoch_ns,
    }
    return plant, ctl


def _well_files(
    scenario: Scenario, run_dir: Path, plant: dict[str, Any], ctl: dict[str, Any]
) -> None:
    """A well the scenario holds in memory only (a study's cell) goes to a file in the run
    folder, for the service that needs it; a well read from a file keeps its path."""
    wanted = (
        (plant.setdefault("scenario", {}), scenario.well, "plant_well.toml"),
        (ctl.setdefault("law", {}), scenario.law_well, "law_well.toml"),
    )
    for table, well, name in wanted:
        given = table.get("well", "")
        if (load_well(given) if given else default_well()) != well:
            path = run_dir / name
            path.write_text(well_toml(well))
            table["well"] = str(path)


def _writer_key(run_dir: Path, plant: dict[str, Any], ctl: dict[str, Any]) -> None:
    """The run's own signing key (``run_dir/writer.key``), named by the controller's
    ``command.key_file`` and the plant's ``gateway.writer_keys`` (unless the scenario
    names keys of its own), and for the operator actions of an HMI called ``bench`` on
    Zenoh (``hmi.zenoh_keys``)."""
    command = ctl.setdefault("command", {})
    gateway = plant.setdefault("gateway", {})
    hmi = ctl.setdefault("hmi", {})
    path = run_dir / "writer.key"
    path.unlink(missing_ok=True)  # an earlier run's, in the same folder
    write_key_file(path)
    hmi.setdefault("zenoh_keys", {"bench": str(path)})
    if command.get("key_file") or gateway.get("writer_keys"):
        return
    command["key_file"] = str(path)
    gateway["writer_keys"] = {str(command.get("writer_id", 1)): str(path)}


def secure_configs(layout: RunLayout, plant: dict[str, Any], ctl: dict[str, Any]) -> dict[str, Any]:
    """A rig's shape on loopback: a bench CA (``deploy/bench-ca.sh``) in the run folder,
    a router with access control on ``zenoh_port`` over mutual TLS, the plant and the
    controller as its clients with their own certificates.  Returns the router's config."""
    pki = layout.run_dir / "pki"
    script = Path(__file__).resolve().parents[2] / "deploy" / "bench-ca.sh"
    subprocess.run(["bash", str(script), str(pki)], check=True, capture_output=True)
    endpoint = f"tls/127.0.0.1:{layout.zenoh_port}"

    def tls(name: str) -> dict[str, str]:
        return {
            "root_ca": str(pki / "ca.pem"),
            "certificate": str(pki / f"{name}.pem"),
            "private_key": str(pki / f"{name}.key"),
        }

    for cfg, name in ((plant, "plant"), (ctl, "controller")):
        cfg["zenoh"] = {"mode": "client", "listen": [], "connect": [endpoint], "tls": tls(name)}
    return {"zenoh": {"mode": "router", "listen": [endpoint], "connect": [], "tls": tls("router")}}


class HilSession:
    """The services of one run, each of which a test may kill, restart or signal.

    ``with HilSession(...) as run:`` starts the CAN server (for the CAN transport), the
    controller and the plant and waits until each prints READY; :meth:`finish` stops them
    with SIGTERM, checks their exit codes and returns the summary.
    """

    def __init__(
        self,
        scenario: Scenario,
        transport: str,
        out: Path,
        mode: str | None = None,
        duration: float | None = None,
        overrides: dict[str, dict[str, dict[str, Any]]] | None = None,
        secure: bool = False,
        can_log: Path | None = None,
    ):
        if can_log is not None:
            check_capture_path(can_log, transport)
        if scenario.open_loop:
            raise HarnessError(f"{scenario.name}: an open-loop scenario runs offline only")
        if mode is not None and mode != scenario.mode:
            scenario = scenario.with_tables({"loop": {"mode": mode}})
        scenario.law()  # a tuning or an estimate the controller would refuse: before anything
        self.scenario = scenario
        self.transport = transport
        self.out = out
        self.created_out = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        self.there_before = set(out.iterdir())
        self.layout = RunLayout(
            out.resolve(),
            free_port(),
            free_port(),
            free_port(),
            f"stickslip-{uuid.uuid4().hex[:12]}",
            time.monotonic_ns(),
        )
        self.plant_cfg, self.ctl_cfg = service_configs(scenario, transport, self.layout, duration)
        self.router_cfg: dict[str, Any] | None = None
        if secure:
            self.router_cfg = secure_configs(self.layout, self.plant_cfg, self.ctl_cfg)
            (out / "router.toml").write_text(dump_toml(self.router_cfg))
        for name, cfg in (("plant", self.plant_cfg), ("controller", self.ctl_cfg)):
            for section, values in (overrides or {}).get(name, {}).items():
                cfg.setdefault(section, {}).update(values)
        for name, cfg in (("plant", self.plant_cfg), ("controller", self.ctl_cfg)):
            (out / f"{name}.toml").write_text(dump_toml(cfg))
        self.env = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONUNBUFFERED": "1"}
        self.env.pop("NOTIFY_SOCKET", None)
        self.services: dict[str, Service] = {}
        self.can_log = can_log
        self.capture: CanCapture | None = None
        self.captured: dict[str, Any] | None = None
        self.run_seconds = float(self.plant_cfg["scenario"].get("duration_s", 60.0))
        self.started = time.monotonic()
        self.ready_at = self.started

    def _command(self, name: str) -> list[str]:
        config = self.layout.run_dir / f"{name}.toml"
        return [*entry_point(f"stickslip-{name}"), "--config", str(config)]

    def start(self, name: str, wait: bool = True) -> Service:
        """Start (or start again) one service by name: can-server, controller or plant."""
        if name == "can-server":
            service = start_can_server(self.layout.run_dir, self.layout.can_port, self.env)
        else:
            service = start_service(name, self._command(name), self.layout.run_dir, self.env)
            if wait:
                service.wait_for_line("READY", READY_TIMEOUT_S)
        self.services[name] = service
        return service

    def wait_for_log(self, name: str, text: str, timeout: float = 60.0, start: int = 0) -> int:
        """Until service ``name`` logs ``text`` (see :meth:`Service.wait_for_log`)."""
        return self.services[name].wait_for_log(text, timeout, start)

    def wait_run_time(self, t_s: float) -> None:
        """Realtime: until the run has lasted ``t_s`` on the wall clock since READY (the
        plant's own time, which started then)."""
        left = self.ready_at + t_s - time.monotonic()
        if left > 0:
            time.sleep(left)

    def kill(self, name: str, sig: int = signal.SIGKILL) -> int:
        return self.services[name].stop(sig)

    def restart(self, name: str, sig: int = signal.SIGKILL) -> Service:
        self.kill(name, sig)
        return self.start(name)

    def __enter__(self) -> HilSession:
        try:
            if self.router_cfg is not None:
                self.start("router")
            if self.transport == "can":
                self.start("can-server")
                if self.can_log is not None:
                    self.capture = CanCapture(self.plant_cfg["can"]["channel"], self.can_log)
            controller = self.start("controller", wait=False)
            plant = self.start("plant", wait=False)
            wait_ready([controller, plant], READY_TIMEOUT_S)
        except BaseException:
            self.close()
            self.discard()
            raise
        self.ready_at = time.monotonic()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def discard(self) -> None:
        """A run that never started leaves no run folder behind: the one this session made
        goes, or, in a folder that was there already, the files it wrote."""
        if self.created_out:
            shutil.rmtree(self.out, ignore_errors=True)
            return
        for path in set(self.out.iterdir()) - self.there_before:
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)

    def close(self) -> None:
        for service in reversed(list(self.services.values())):
            if service.name == "can-server" and self.capture is not None:
                self.captured = self.capture.close()  # the bus's last frame, then the bus
                self.capture = None
            if service.process.poll() is None:
                with contextlib.suppress(HarnessError):
                    service.stop()

    @property
    def endpoints(self) -> dict[str, str]:
        """Where an outside tool reaches this run: the plant's Zenoh endpoint (the
        router's, secured), the controller's, and the CAN bus (python-can ``remote``)."""
        plant = self.plant_cfg["zenoh"].get("listen") or self.plant_cfg["zenoh"].get("connect")
        found = {"zenoh": plant[0]} if plant else {}
        if controller := self.ctl_cfg["zenoh"].get("listen"):
            found["controller_zenoh"] = controller[0]
        if self.transport == "can":
            found["can"] = self.plant_cfg["can"]["channel"]
        return found

    def wait_until_done(self, progress: bool = False) -> None:
        """Lockstep: until the plant has run the scenario; realtime: the scenario's length,
        saying how far it is every ``PROGRESS_EVERY_S`` on stderr with ``progress``."""
        if progress:
            reach = ", ".join(f"{name} {where}" for name, where in self.endpoints.items())
            print(
                f"stickslip hil: {self.scenario.name}, {self.scenario.mode}, "
                f"{self.run_seconds:g} s simulated; {reach}",
                file=sys.stderr,
                flush=True,
            )
        plant = self.services["plant"]
        if self.scenario.mode == "lockstep":
            plant.wait_for_line("DONE", self.run_seconds * 5 + LOCKSTEP_SLACK_S)
            return
        if self.run_seconds <= 0.0:
            return
        # until the plant's run ends by itself (its DONE): stopped then, the controller
        # never meets a silent plant (no fallback, no alarm at an orderly end)
        deadline = self.ready_at + self.run_seconds + REALTIME_SLACK_S
        while not plant.poll_line("DONE", PROGRESS_EVERY_S):
            if time.monotonic() > deadline:
                raise HarnessError(f"plant did not print DONE within {self.run_seconds:g} s")
            done = time.monotonic() - self.ready_at
            if progress and done < self.run_seconds:
                print(f"stickslip hil: {done:.0f} of {self.run_seconds:g} s", file=sys.stderr)

    def finish(self) -> dict[str, Any]:
        finished = time.monotonic()
        # both at once, the controller first: an orderly end is no silence of the plant's
        # for the controller to fall back on, nor of the controller's for the deadman
        for name in ("controller", "plant"):
            self.services[name].send_signal()
        codes = {name: self.services[name].stop() for name in ("controller", "plant")}
        for name, code in codes.items():
            if code != 0:
                raise HarnessError(f"{name} exited with {code}; see {self.out / (name + '.log')}")
        self.close()
        config = self.scenario.controller
        summary = summarize_run(
            self.out,
            config.law.setpoint,
            config.operator.script,
            [change.at_s for change in self.scenario.plant.formation],
        )
        summary.update(self.scenario.described_wells())
        summary.update(
            scenario=self.scenario.name,
            mode=self.scenario.mode,
            transport=self.transport,
            rate_hz=self.scenario.rate_hz,
            recording_id=self.layout.recording_id,
            endpoints=self.endpoints,
            wall_s={"startup": self.ready_at - self.started, "run": finished - self.ready_at},
            rrd=[str(p) for p in sorted(self.out.glob("*.rrd"))],
        )
        if self.captured is not None:
            summary["can_log"] = self.captured
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        return summary


def run_hil(
    scenario: Scenario,
    transport: str,
    out: Path,
    mode: str | None = None,
    duration: float | None = None,
    progress: bool = False,
    overrides: dict[str, dict[str, dict[str, Any]]] | None = None,
    can_log: Path | None = None,
) -> dict[str, Any]:
    """Run one scenario with real processes; returns (and writes) the summary; with
    ``can_log``, the bus recorded to that file (:mod:`hil.harness.can_capture`).  Ctrl-C
    stops the services cleanly, writes the summary of what ran (``"interrupted": true``)
    and goes on up as KeyboardInterrupt."""
    with HilSession(
        scenario, transport, out, mode, duration, overrides, can_log=can_log
    ) as session:
        try:
            session.wait_until_done(progress)
        except KeyboardInterrupt:  # stop the services cleanly and keep what they wrote
            summary = session.finish()
            summary["interrupted"] = True
            (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            raise
        return session.finish()


def summarize_run(
    out: Path,
    requested: float | None = None,
    script: list[OperatorAction] | None = None,
    formation_s: list[float] | None = None,
) -> dict[str, Any]:
    """Metrics from the plant's true signals (.npz), or from its trace when it kept none;
    with the ``requested`` bit speed, how the run met the request in force (the driller's
    changes as the controller traced them; :func:`tracking`); with an
    operator ``script`` or changes of formation at ``formation_s``, its ``segments`` (the
    commands read from the controller's trace)."""
    if (out / "plant_trace.npz").exists():
        from hil.review.rrd import read_rrd

        data = np.load(out / "plant_trace.npz")
        trace = out / "controller.rrd"
        traced = read_rrd(trace).series if trace.exists() else {}
        in_force: float | np.ndarray | None = requested
        if requested is not None and "controller/request" in traced:
            request_t, request = traced["controller/request"]
            in_force = request_in_force(data["t"], request_t * 1e-9, request, requested)
        summary = run_metrics(
            data["t"], data["bit_speed"], data["axial_y"], data["surface_torque"], in_force
        )
        if (script or formation_s) and requested is not None:
            from hil.evaluation.segments import segments

            command_t, command = traced["controller/command"]
            summary["segments"] = segments(
                data["t"],
                data["bit_speed"],
                data["axial_y"],
                data["surface_torque"],
                command_t * 1e-9,
                command,
                script or [],
                requested,
                formation_s,
                (request_t * 1e-9, request) if "controller/request" in traced else None,
            )
    else:
        from hil.review.report import review

        report, _ = review(*sorted(out.glob("plant*.rrd")))
        summary = {key: report[key] for key in METRIC_KEYS}
    controller = json.loads((out / "controller_stats.json").read_text())
    plant = json.loads((out / "plant_stats.json").read_text())
    summary["timing"] = controller.get("timing", {})
    summary["latency_ms"] = controller.get("latency_ms", {})
    summary["measurement_to_command_ms"] = controller.get("measurement_to_command_ms", {})
    summary["controller"] = {
        k: controller.get(k)
        for k in (
            "accepted",
            "rejected",
            "rejected_total",
            "malformed",
            "sources",
            "sync_timeouts",
            "ticks",
            "trace",
            "operator",
            "alarms",
            "state",
            "startup_report",
            "wob",
        )
    }
    summary["plant"] = plant
    summary.update(sensing_summary(controller, plant))
    summary.update(drawworks_summary(controller, plant))
    return summary
