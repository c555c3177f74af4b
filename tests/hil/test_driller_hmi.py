"""The driller's interfaces on the real services, paced by the wall clock: an OPC UA write
(ours, asyncua, and an independent client, o6 on open62541) takes effect within two
control periods and is refused without credentials; the web HMI in a real headless
Chromium shows the new value within 0.5 s, logs in, hands the drive back and engages
it again, and no command steps beyond the limiter's rate at any action."""

from __future__ import annotations

import asyncio
import itertools
import json
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from asyncua import Client, ua
from asyncua.ua.uaerrors import BadUserAccessDenied

from hil.harness.browser import headless_chromium
from hil.harness.hmi import bench_hmi
from hil.harness.session import HilSession, free_port
from hil.review.report import review
from hil.review.rrd import read_rrd
from hil.scenarios.scenario import load_scenario
from rigkit.wire import CommandSource

pytestmark = [pytest.mark.network, pytest.mark.process]

PERIOD_S = 0.01  # realtime_demo: 100 Hz
RATE_LIMIT = 60.0  # safety.command_rate_limit's default [rad/s^2]
O6_CLIENT = Path(__file__).with_name("o6_client.py")
NS = "urn:stickslip:controller"


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    out = tmp_path_factory.mktemp("driller_hmi")
    overrides, hmi = bench_hmi(out, free_port(), free_port(), password="bench-only")
    scenario = load_scenario("realtime_demo")
    session = HilSession(scenario, "zenoh", out, duration=90.0, overrides=overrides)
    with session:
        time.sleep(4.0)  # engaged and settling
        yield session, hmi
    # the last test finishes the session; this closes whatever is left


def _status(hmi):
    with urllib.request.urlopen(hmi.web_url + "api/status", timeout=5) as response:
        return json.load(response)


def _wait_status(hmi, test, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        status = _status(hmi)
        if test(status):
            return status
        time.sleep(0.02)
    raise AssertionError(f"status never became as wanted: {status}")


async def _write_setpoint(url, value, user=None, password=None):
    client = Client(url)
    if user is not None:
        client.set_user(user)
        client.set_password(password)
    async with client:
        idx = await client.get_namespace_index(NS)
        node = client.get_node(f"ns={idx};s=StickSlipController.Setpoint")
        await node.write_value(ua.DataValue(ua.Variant(value, ua.VariantType.Double)))


def test_an_opcua_setpoint_needs_credentials_and_takes_effect_within_two_periods(rig):
    _, hmi = rig
    with pytest.raises(BadUserAccessDenied):
        asyncio.run(_write_setpoint(hmi.opcua_url, 7.0))
    assert _status(hmi)["setpoint_request"] == 8.0
    asyncio.run(_write_setpoint(hmi.opcua_url, 7.0, hmi.user, hmi.password))
    status = _wait_status(hmi, lambda s: s["setpoint_request"] == 7.0)
    # from the write's arrival in the controller to the period that took it (bounded at
    # the run's end, against the loop's own lateness)
    assert status["operator"]["delay_ms_max"] is not None
    assert status["operator"]["last_event"] == f"operator (opcua:{hmi.user}): setpoint 7 rad/s"


def _o6(hmi, user, value):
    run = subprocess.run(
        [sys.executable, str(O6_CLIENT), hmi.opcua_url, user, hmi.password, str(value)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_an_independent_opcua_client_is_refused_anonymously_and_obeyed_with_credentials(rig):
    _, hmi = rig
    anonymous = _o6(hmi, "-", 9.0)
    assert "BadUserAccessDenied".lower() in anonymous["write"].lower().replace("_", "")
    driller = _o6(hmi, hmi.user, 7.5)
    assert driller == {"before": anonymous["before"], "write": "good"}
    status = _wait_status(hmi, lambda s: s["setpoint_request"] == 7.5)
    assert status["operator"]["last_event"] == f"operator (opcua:{hmi.user}): setpoint 7.5 rad/s"


def _text(driver, element_id):
    return driver.find_element("id", element_id).get_attribute("textContent")


def _wait_text(driver, element_id, wanted, timeout):
    started = time.monotonic()
    while time.monotonic() - started < timeout:
        if _text(driver, element_id) == wanted:
            return time.monotonic() - started
        time.sleep(0.01)
    raise AssertionError(f"#{element_id} shows {_text(driver, element_id)!r}, not {wanted!r}")


READ_TREND = """
const trend = document.getElementById("trend");
const texts = (cls) => [...trend.querySelectorAll(cls)];
return {
  ticks: texts(".y-tick").map((t) => [Number(t.textContent), Number(t.getAttribute("y"))]),
  xs: texts(".x-tick").map((t) => t.textContent),
  label: texts(".y-label").map((t) => t.textContent)[0] || "",
  points: document.getElementById("trend-bit").getAttribute("points"),
};
"""


def _trend(driver):
    """The trend as the page draws it, read in one go (each status redraws it): its y ticks
    (value, y), its x ticks' labels, the y axis's label and the bit-speed line's points."""
    drawn = driver.execute_script(READ_TREND)
    points = [tuple(map(float, p.split(","))) for p in drawn["points"].split()]
    return [tuple(t) for t in drawn["ticks"]], drawn["xs"], drawn["label"], points


@pytest.mark.browser
def test_a_page_opened_mid_run_draws_the_minute_before_on_a_scale_it_names(rig):
    """Back-filled from /api/history at once, not from the page's own minute; the bit's
    newest point, read off the drawn scale, is the bit speed the status reports."""
    _, hmi = rig
    with headless_chromium() as driver:
        driver.get(hmi.web_url)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and len(_trend(driver)[3]) < 30:
            time.sleep(0.05)
        ticks, xs, label, points = _trend(driver)
        status = _status(hmi)
    assert len(points) >= 30  # at least 3 s of the run's history at the 10 Hz status rate
    assert label == "speed [rad/s]"
    assert xs == ["-60 s", "-45 s", "-30 s", "-15 s", "now"]
    values = [v for v, _ in ticks]
    assert values[0] == 0.0 and len(values) >= 3
    assert len({round(b - a, 9) for a, b in itertools.pairwise(values)}) == 1  # one step
    (v0, y0), (v1, y1) = ticks[0], ticks[-1]
    newest = v0 + (points[-1][1] - y0) * (v1 - v0) / (y1 - y0)
    assert newest == pytest.approx(status["bit_speed"], abs=0.1 * status["setpoint_request"])


READ_MAP = """
const map = document.getElementById("map");
const texts = (cls) => [...map.querySelectorAll(cls)];
const point = document.getElementById("map-point");
return {
  // a y tick's text stands 4 px below its grid line, which is the value's place
  yTicks: texts(".y-tick").map((t) => [Number(t.textContent), Number(t.getAttribute("y")) - 4]),
  xTicks: texts(".x-tick").map((t) => [Number(t.textContent), Number(t.getAttribute("x"))]),
  labels: texts(".y-label, .x-label").map((t) => t.textContent),
  boundary: document.getElementById("map-boundary").getAttribute("points"),
  point: [Number(point.getAttribute("cx")), Number(point.getAttribute("cy"))],
  request: Number(document.getElementById("map-request").getAttribute("x1")),
};
"""


def _scale(ticks):
    """The drawn scale: value at a drawn coordinate, from the first and last tick."""
    (v0, p0), (v1, p1) = ticks[0], ticks[-1]
    return lambda p: v0 + (p - p0) * (v1 - v0) / (p1 - p0)


@pytest.mark.browser
def test_the_operating_map_draws_the_boundary_and_the_point_the_rig_is_at(rig):
    """Read off the drawn scales: the point is the status's bit speed and the law's WOB,
    the boundary crosses that WOB at the status's floor, the request line is the
    request, and the boundary rises with the WOB (a heavier bit sticks at higher speeds)."""
    _, hmi = rig
    with headless_chromium() as driver:
        driver.get(hmi.web_url)
        _wait_text(driver, "state", "active", 10.0)
        drawn = driver.execute_script(READ_MAP)
        status = _status(hmi)
    assert sorted(drawn["labels"]) == ["WOB [kN]", "bit speed [rad/s]"]
    speed, wob_kn = _scale(drawn["xTicks"]), _scale(drawn["yTicks"])
    boundary = [tuple(map(float, p.split(","))) for p in drawn["boundary"].split()]
    assert len(boundary) == len(status["floor_curve"]) == 15
    floors = [speed(x) for x, _ in boundary]
    wobs = [wob_kn(y) for _, y in boundary]
    assert all(b >= a for a, b in itertools.pairwise(floors)) and floors[-1] > floors[0]
    for (wob, floor), (drawn_floor, drawn_wob) in zip(
        status["floor_curve"], zip(floors, wobs, strict=True), strict=True
    ):
        assert drawn_wob == pytest.approx(wob / 1000, rel=0.02)
        assert drawn_floor == pytest.approx(floor, abs=0.02 * max(floors))
    at = status["weight_on_bit_n"] / 1000
    assert wob_kn(drawn["point"][1]) == pytest.approx(at, rel=0.02)
    assert speed(drawn["point"][0]) == pytest.approx(
        status["bit_speed"], abs=0.1 * status["setpoint_request"]
    )
    assert speed(drawn["request"]) == pytest.approx(status["setpoint_request"], rel=0.02)
    here = [f for (w, f) in status["floor_curve"] if w == pytest.approx(status["weight_on_bit_n"])]
    assert here == [pytest.approx(status["stick_slip_floor_rad_s"])]


@pytest.mark.browser
def test_the_web_hmi_shows_a_new_setpoint_within_half_a_second_and_commands_the_drive(rig):
    session, hmi = rig
    with headless_chromium() as driver:
        driver.get(hmi.web_url)
        _wait_text(driver, "state", "active", 10.0)
        delays = []
        for value in (6.5, 7.25, 8.0):
            asyncio.run(_write_setpoint(hmi.opcua_url, value, hmi.user, hmi.password))
            delays.append(_wait_text(driver, "setpoint-request", f"{value:.2f}", 2.0))
        assert max(delays) <= 0.5, delays
        # a command from the page needs a login
        driver.find_element("id", "hand-back").click()
        _wait_text(driver, "message", "log in to command the controller", 2.0)
        driver.find_element("id", "user").send_keys(hmi.user)
        driver.find_element("id", "password").send_keys(hmi.password)
        driver.find_element("id", "login-button").click()
        _wait_text(driver, "who", f"logged in as {hmi.user}", 2.0)
        driver.find_element("id", "hand-back").click()
        _wait_text(driver, "state", "standby", 2.0)
        assert _status(hmi)["command_source"] == "disengaged"
        time.sleep(3.0)
        driver.find_element("id", "engage").click()
        _wait_text(driver, "state", "active", 5.0)
        box = driver.find_element("id", "setpoint-input")
        box.clear()
        box.send_keys("500")
        driver.find_element("id", "setpoint-send").click()
        _wait_text(driver, "message", "refused: setpoint 500.0 outside [0.5, 100] rad/s", 2.0)
        box.clear()
        box.send_keys("9")
        driver.find_element("id", "setpoint-send").click()
        _wait_text(driver, "setpoint-request", "9.00", 2.0)
        time.sleep(2.0)
        driver.save_screenshot(str(session.out / "hmi.png"))
    assert (session.out / "hmi.png").stat().st_size > 10_000


def test_the_run_keeps_every_action_in_its_trace_and_no_command_jumps(rig):
    session, hmi = rig
    summary = session.finish()
    stats = json.loads((session.out / "controller_stats.json").read_text())
    # opcua 7, o6 7.5, three from the browser test's writes, hand back, engage, 9; the 500
    # from the page refused by the web HMI, counted and said by the loop (the anonymous
    # writes never had a session to act in)
    assert stats["operator"]["taken"] == 8 and stats["operator"]["refused"] == 1
    # an action waits at most for the next period, which may itself start late: two
    # periods plus the loop's worst lateness, loaded machine or not
    late_ms = stats["timing"]["lateness_ms"]["max"]
    assert stats["operator"]["delay_ms"]["max"] <= 2 * PERIOD_S * 1e3 + late_ms
    trace = read_rrd(session.out / "controller.rrd")
    texts = [text for _, path, _, text in trace.events if path.startswith("controller/events/")]
    assert f"operator (opcua:{hmi.user}): setpoint 7 rad/s" in texts  # the audit names who
    refusal = "operator (web:driller): refused setpoint 500 rad/s: setpoint 500.0 outside"
    assert any(t.startswith(refusal) for t in texts)
    assert any(t.startswith("operator (web:driller): hand back") for t in texts)
    assert "operator (web:driller): engage" in texts
    assert "state: standby -> engaging (waiting for a usable bit speed)" in texts or (
        "state: standby -> active (feedback)" in texts
    )
    t_ns, command = trace.series["controller/command"]
    _, source = trace.series["controller/source"]
    # the limiter's rate between consecutive periods, whatever each period's length, from
    # the first period past the silent start (which publishes nothing: its command follows
    # the drive's measured speed until five readings agree)
    begun = int(np.argmax(source != CommandSource.STARTUP))
    assert 0 < begun < source.size
    rate = np.abs(np.diff(command[begun:])) / (np.diff(t_ns[begun:]) * 1e-9)
    assert rate.max() <= RATE_LIMIT * (1 + 1e-6)
    for path in ("controller/ssi", "controller/stick_fraction", "controller/state"):
        assert trace.series[path][1].size > 100
    assert summary["controller"]["operator"]["taken"] == 8
    # the review reads the alarms from the trace; the service counted them itself
    report, _ = review(session.out)
    counted = {k: v["raised"] for k, v in stats["alarms"].items() if v["raised"]}
    assert report["alarms_raised"] == counted
