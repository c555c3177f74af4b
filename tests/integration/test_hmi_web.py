"""The web HMI's API: the status for everyone, actions only in an operator's session, and
every malformed, refused or foreign request answered with its reason, never queued."""

from __future__ import annotations

import http.cookiejar
import json
import math
import urllib.error
import urllib.request

import pytest
from conftest import PASSWORDS, hmi_bench

from controller.hmi.sessions import FAILURES, PER_USER
from controller.operator import OperatorAction


@pytest.fixture(scope="module")
def web(tmp_path_factory):
    with hmi_bench(tmp_path_factory.mktemp("web"), opcua=False) as bench:
        yield bench


@pytest.fixture
def bench(web):
    web.inbox.drain()
    yield web
    web.inbox.drain()


class Browser:
    """Cookies kept between requests, as a browser keeps them."""

    def __init__(self, base: str):
        self.base = base
        self.opener = urllib.request.build_opener(
            urllib.request.HTTPCookieProcessor(http.cookiejar.CookieJar())
        )

    def get(self, path: str) -> dict:
        with self.opener.open(self.base + path, timeout=5) as response:
            return json.load(response)

    def post(self, path: str, body, content_type: str = "application/json") -> tuple[int, str]:
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        request = urllib.request.Request(
            self.base + path, data=data, headers={"Content-Type": content_type}, method="POST"
        )
        try:
            with self.opener.open(request, timeout=5) as response:
                return response.status, response.read().decode()
        except urllib.error.HTTPError as error:
            return error.code, error.read().decode()

    def login(self, user: str) -> int:
        return self.post("/api/login", {"user": user, "password": PASSWORDS[user]})[0]


@pytest.mark.network
def test_the_page_and_the_status_are_served_to_anyone(bench):
    browser = Browser(bench.web_url)
    with browser.opener.open(bench.web_url + "/", timeout=5) as response:
        page = response.read().decode()
    assert 'id="setpoint-input"' in page and "/static/hmi.js" in page
    shown = browser.get("/api/status")
    assert shown["state"] == "active" and shown["bit_speed"] == 7.25
    assert shown["units"] == "rad/s" and shown["user"] is None


@pytest.mark.network
def test_actions_need_an_operator_session(bench):
    browser = Browser(bench.web_url)
    assert browser.post("/api/action", {"setpoint": 6.0})[0] == 401
    assert browser.post("/api/login", {"user": "driller", "password": "guess"})[0] == 401
    assert browser.post("/api/login", {"user": "driller"})[0] == 401
    viewer = Browser(bench.web_url)
    assert viewer.login("visitor") == 200
    assert viewer.post("/api/action", {"setpoint": 6.0})[0] == 403
    assert bench.inbox.drain() == []
    assert browser.login("driller") == 200
    assert browser.get("/api/status")["user"] == "driller"
    assert browser.post("/api/action", {"setpoint": 6.0})[0] == 200
    assert browser.post("/api/action", {"engage": False})[0] == 200
    assert browser.post("/api/action", {"law": "paper"})[0] == 200
    assert browser.post("/api/action", {"acknowledge": "all"})[0] == 200
    assert browser.post("/api/logout", {})[0] == 200
    assert browser.post("/api/action", {"engage": True})[0] == 401
    taken = [(s.action, s.origin) for s in bench.inbox.drain()]
    assert taken == [
        (OperatorAction(setpoint=6.0), "web:driller"),
        (OperatorAction(engage=False), "web:driller"),
        (OperatorAction(law="paper"), "web:driller"),
        (OperatorAction(acknowledge="all"), "web:driller"),
    ]


@pytest.mark.network
@pytest.mark.parametrize(
    ("body", "content_type", "code", "reason"),
    [
        ({"setpoint": 500.0}, "application/json", 400, "outside [0.5, 100]"),
        ({"setpoint": -1.0}, "application/json", 400, "outside"),
        (b'{"setpoint": NaN}', "application/json", 400, "finite"),
        ({"setpoint": "fast"}, "application/json", 400, "a number"),
        ({"setpoint": True}, "application/json", 400, "a number"),
        ({"engage": "yes"}, "application/json", 400, "a boolean"),
        ({"law": "stiff"}, "application/json", 400, "not allowed"),
        ({"setpoint": 5.0, "engage": True}, "application/json", 400, "exactly one"),
        ({"throttle": 1}, "application/json", 400, "unknown keys"),
        ([5.0], "application/json", 400, "a JSON object"),
        (b"{not json", "application/json", 400, "malformed JSON"),
        (b"setpoint=6", "application/x-www-form-urlencoded", 415, "application/json"),
    ],
)
def test_malformed_and_refused_actions_say_why_and_queue_nothing(
    bench, body, content_type, code, reason
):
    browser = Browser(bench.web_url)
    assert browser.login("driller") == 200
    status, text = browser.post("/api/action", body, content_type)
    assert (status, reason in text) == (code, True), text
    assert bench.inbox.drain() == []


@pytest.mark.network
def test_speeds_in_rpm_both_ways(tmp_path):
    with hmi_bench(tmp_path, units="rpm", opcua=False) as bench:
        browser = Browser(bench.web_url)
        shown = browser.get("/api/status")
        assert shown["units"] == "rpm"
        assert shown["setpoint_request"] == pytest.approx(8.0 * 60 / (2 * math.pi))
        assert shown["setpoint_range"][1] == pytest.approx(100.0 * 60 / (2 * math.pi))
        assert browser.login("driller") == 200
        assert browser.post("/api/action", {"setpoint": 30.0})[0] == 200  # half a turn a second
        (submitted,) = bench.inbox.drain()
        assert submitted.action.setpoint == pytest.approx(math.pi)


@pytest.mark.network
def test_the_stream_sends_each_new_status_and_unknowns_as_null(bench, make_status):
    bench.board.post(make_status(bit_speed=None, ssi=math.nan, t_s=20.0))
    with urllib.request.urlopen(bench.web_url + "/api/stream", timeout=5) as stream:
        line = stream.readline().decode()
    assert line.startswith("data: ")
    shown = json.loads(line[len("data: ") :])
    assert shown["t_s"] == 20.0 and shown["bit_speed"] is None and shown["ssi"] is None


@pytest.mark.network
def test_guessing_is_held_back_and_viewers_cannot_log_the_driller_out(tmp_path):
    with hmi_bench(tmp_path, opcua=False) as own:
        driller, guesser = Browser(own.web_url), Browser(own.web_url)
        assert driller.login("driller") == 200
        for _ in range(FAILURES):
            assert guesser.post("/api/login", {"user": "driller", "password": "guess"})[0] == 401
        # held back now, the right password included; another user is not
        status, text = guesser.post("/api/login", {"user": "driller", "password": "x"})
        assert status == 429 and "try again in" in text
        assert Browser(own.web_url).login("driller") == 429
        viewers = [Browser(own.web_url) for _ in range(PER_USER + 2)]  # more: unit tests
        assert all(viewer.login("visitor") == 200 for viewer in viewers)
        # the driller's own session lives on, whatever the viewers did
        assert driller.post("/api/action", {"setpoint": 6.0})[0] == 200
        assert [s.origin for s in own.inbox.drain()] == ["web:driller"]


@pytest.mark.network
def test_json_nested_too_deep_is_malformed_not_a_server_error(bench):
    deep = b"[" * 5_000 + b"]" * 5_000  # 10 kB, within the body limit, too deep to parse
    browser = Browser(bench.web_url)
    assert browser.post("/api/login", deep) == (400, "malformed JSON")
    assert browser.login("driller") == 200
    assert browser.post("/api/action", deep) == (400, "malformed JSON")
    assert bench.inbox.drain() == []


@pytest.mark.network
def test_the_history_holds_the_last_minute_in_the_drillers_unit(tmp_path, make_status):
    """What a page opened mid-run draws at once: the trend's last 60 s, oldest first."""
    with hmi_bench(tmp_path, units="rpm", opcua=False) as bench:
        for k in range(13, 84):  # after the bench's own at 12.5 s, 1 Hz to 83 s
            bench.board.post(make_status(t_s=float(k), bit_speed=None if k == 63 else 2.0 * k))
        bench.board.post(make_status(t_s=65.0))  # older than the newest: adds nothing
        history = Browser(bench.web_url).get("/api/history")
    rpm = 60 / (2 * math.pi)
    assert history["units"] == "rpm" and history["window_s"] == 60.0
    assert history["t_s"] == [float(k) for k in range(23, 84)]
    assert history["bit_speed"][0] == pytest.approx(46.0 * rpm)
    assert history["bit_speed"][40] is None  # t = 63 s: unknown, shown as a gap
    assert history["top_drive_speed"] == pytest.approx([10.0 * rpm] * 61)
    assert history["setpoint_applied"][-1] == pytest.approx(7.5 * rpm)
