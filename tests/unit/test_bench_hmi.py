"""A bench HMI whose port another program holds is refused at once, in one line, before a
users file or a run folder is written."""

from __future__ import annotations

import socket

import pytest

from hil.harness.hmi import bench_hmi


@pytest.fixture
def held_port():
    holder = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    yield holder.getsockname()[1]
    holder.close()


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("which", ["OPC UA", "web HMI"])
def test_a_port_in_use_is_refused_before_anything_is_written(tmp_path, held_port, which):
    ports = {"OPC UA": _free_port(), "web HMI": _free_port(), which: held_port}
    with pytest.raises(ValueError, match=rf"the {which} port 127.0.0.1:{held_port} is in use"):
        bench_hmi(tmp_path / "run", ports["OPC UA"], ports["web HMI"], password="x")
    assert not (tmp_path / "run").exists()


def test_free_ports_give_the_overrides_and_the_users_file(tmp_path):
    overrides, hmi = bench_hmi(tmp_path / "run", _free_port(), _free_port(), password="x")
    assert hmi.users_file == tmp_path / "run" / "hmi_users.toml" and hmi.users_file.exists()
    assert overrides["controller"]["hmi"]["users_file"] == str(hmi.users_file.resolve())
