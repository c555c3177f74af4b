"""A service acts on the first SIGTERM/SIGINT and stays deaf to the ones after it.

Run in a child interpreter so the test process keeps its own signal dispositions.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = [pytest.mark.process]

CHILD = r"""
import os, signal, threading
from rigkit.process.notify import install_stop_handlers
stop = threading.Event()
install_stop_handlers(stop)
assert callable(signal.getsignal(signal.SIGTERM)) and not stop.is_set()
os.kill(os.getpid(), signal.SIGTERM)
stop.wait(5.0)
print(stop.is_set(), signal.getsignal(signal.SIGTERM) == signal.SIG_IGN,
      signal.getsignal(signal.SIGINT) == signal.SIG_IGN)
for _ in range(200):
    os.kill(os.getpid(), signal.SIGTERM)
    os.kill(os.getpid(), signal.SIGINT)
print("alive")
"""


def test_the_first_stop_signal_sets_stop_and_the_rest_are_ignored():
    done = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "True", "True", "alive"]


WAITING_LOOP = r"""
import os, signal, threading, time
from rigkit.process.notify import install_stop_handlers
for trial in range(100):
    stop = threading.Event()
    install_stop_handlers(stop)
    threading.Timer(0.001 * (trial % 7), os.kill, (os.getpid(), signal.SIGTERM)).start()
    while not stop.wait(0.0):
        pass
print("stopped", trial + 1)
"""


def test_a_stop_signal_met_inside_stop_wait_does_not_deadlock():
    # the router's and the stalled controller's main threads wait on stop itself
    done = subprocess.run(
        [sys.executable, "-c", WAITING_LOOP], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["stopped", "100"]


def test_a_service_that_fails_still_ignores_late_stop_signals(tmp_path):
    child = r"""
import os, signal, sys, threading
from rigkit.process.entry import service_main
from controller.config import ControllerConfig

def run(config, stop):
    raise RuntimeError("the loop broke")

try:
    service_main("probe", None, ControllerConfig, run, [])
except RuntimeError:
    pass
print(signal.getsignal(signal.SIGTERM) == signal.SIG_IGN)
"""
    done = subprocess.run(
        [sys.executable, "-c", child], capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True"]
