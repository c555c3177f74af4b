"""A Zenoh client for the two-host tests, run inside a network namespace:

python zenoh_peer.py subscribe ENDPOINT PKI NAME   # prints each command payload, hex
python zenoh_peer.py attack ENDPOINT PKI           # tries every identity, prints JSON
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import zenoh

from rigkit.transport.zenoh import TlsSettings, ZenohSession, ZenohSettings
from rigkit.wire import KEY_COMMAND


def _session(endpoint: str, pki: Path, name: str) -> ZenohSession:
    tls = TlsSettings(str(pki / "ca.pem"), str(pki / f"{name}.pem"), str(pki / f"{name}.key"))
    return ZenohSession(
        ZenohSettings(mode="client", connect=[endpoint], allow_remote=True, tls=tls)
    )


def _raw(endpoint: str, tls: dict[str, object] | None) -> str:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    if tls is not None:
        conf.insert_json5("transport/link/tls", json.dumps(tls))
    try:
        zenoh.open(conf).close()
    except zenoh.ZError:
        return "refused"
    return "connected"


def subscribe(endpoint: str, pki: Path, name: str) -> None:
    session = _session(endpoint, pki, name)
    channel = session.channel(KEY_COMMAND, publish=False, subscribe=True)
    print("SUBSCRIBED", flush=True)
    while True:
        payload = channel.recv(0.5)
        if payload is not None:
            print(payload.hex(), flush=True)


def attack(endpoint: str, pki: Path) -> None:
    result: dict[str, object] = {}
    for name in ("controller", "hmi"):
        session = _session(endpoint, pki, name)
        channel = session.channel(KEY_COMMAND, publish=True, subscribe=False)
        time.sleep(0.5)
        for _ in range(20):
            channel.send(name.encode())
            time.sleep(0.01)
        time.sleep(0.5)
        channel.close()
        session.close()
        result[name] = "sent"
    result["no_certificate"] = _raw(endpoint, {"root_ca_certificate": str(pki / "ca.pem")})
    result["plain_tcp"] = _raw(endpoint.replace("tls/", "tcp/"), None)
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "subscribe":
        subscribe(sys.argv[2], Path(sys.argv[3]), sys.argv[4])
    else:
        attack(sys.argv[2], Path(sys.argv[3]))
