"""The driller's interfaces on a bench run: ``[hmi]`` overrides for the controller (OPC UA
and the web HMI on loopback) and a users file with one operator, ``driller``."""

from __future__ import annotations

import secrets
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.hmi.users import hash_password

BENCH_USER = "driller"
OPCUA_PORT = 4840
WEB_PORT = 8580


@dataclass(frozen=True)
class HmiEndpoints:
    opcua_url: str
    web_url: str
    user: str
    password: str
    users_file: Path


def check_ports_free(ports: dict[str, int], host: str = "127.0.0.1") -> None:
    """Refuse (ValueError, one line) a port another program holds, before any service
    starts: the controller would refuse it too, but only once it is up."""
    for name, port in ports.items():
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind((host, port))
            except OSError as exc:
                raise ValueError(
                    f"--hmi: the {name} port {host}:{port} is in use ({exc.strerror}); "
                    "stop what holds it"
                ) from None


def bench_hmi(
    run_dir: Path,
    opcua_port: int = OPCUA_PORT,
    web_port: int = WEB_PORT,
    users_file: Path | None = None,
    password: str | None = None,
    units: str = "rad/s",
) -> tuple[dict[str, dict[str, dict[str, Any]]], HmiEndpoints]:
    """Session overrides serving OPC UA and the web HMI, and where to reach them.  Without
    ``users_file`` one is written in ``run_dir`` for ``driller`` with ``password`` (a
    random one if not given).  Refuses a port that is in use, writing nothing."""
    check_ports_free({"OPC UA": opcua_port, "web HMI": web_port})
    if users_file is None:
        password = password or secrets.token_urlsafe(9)
        users_file = run_dir / "hmi_users.toml"
        run_dir.mkdir(parents=True, exist_ok=True)
        users_file.write_text(
            f'[[user]]\nname = "{BENCH_USER}"\nrole = "operator"\n'
            f'password = "{hash_password(password)}"\n'
        )
    opcua_url = f"opc.tcp://127.0.0.1:{opcua_port}/stickslip/"
    hmi = {
        "opcua": True,
        "web": True,
        "opcua_endpoint": opcua_url,
        "web_port": web_port,
        "users_file": str(users_file.resolve()),
        "units": units,
    }
    endpoints = HmiEndpoints(
        opcua_url, f"http://127.0.0.1:{web_port}/", BENCH_USER, password or "", users_file
    )
    return {"controller": {"hmi": hmi}}, endpoints
