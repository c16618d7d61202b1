"""The monitor page in headless Chromium during a running lockstep match (real processes over Zenoh).

Field server, two agents and the monitor run as their own processes on
127.0.0.1; the test watches the truth itself, opens the page in Debian's
``chromium`` over the DevTools protocol and checks that the page drew each
robot where the truth puts it, that frames keep arriving over the WebSocket
and that clicking a robot opens its camera panel.  The screenshot is kept in
``reports/test-artifacts/monitor.png``.
"""

from __future__ import annotations

import math
import shutil
import threading
from collections import OrderedDict

import pytest

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import BusConfig, ZenohBus, free_port
from team_runtime.keys import Keys

from chromium_cdp import INSTALL_HINT, Browser, find_chromium
from conftest import ROOT, wait_for

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

ARTIFACT = ROOT / "reports" / "test-artifacts" / "monitor.png"
FIELD = "t-monitor"
TEAM_RGB = {"blue": (0x2F, 0x6B, 0xFF), "red": (0xE5, 0x39, 0x35)}  #: the page's TEAM_COLOURS
POSITION_TOL_PX = 1.0  #: drawn centre vs truth through the page's own scale, px
SCENARIO = (ROOT / "field_server" / "scenarios" / "p1_ball_rival_mate.toml").read_text().replace("duration_s = 60.0", "duration_s = 900.0")


class TruthLog:
    """The test's own subscription to the truth: the newest Truth per tick of the current episode."""

    def __init__(self, port: int):
        self.bus = ZenohBus(BusConfig.client_of(port))
        self.by_tick: OrderedDict[int, M.Truth] = OrderedDict()
        self.lock = threading.Lock()
        self.bus.subscribe(Keys(FIELD).truth(), self._on)

    def _on(self, key: str, payload: bytes) -> None:
        t = codec.decode(payload, M.Truth)
        with self.lock:
            if self.by_tick and t.tick < next(reversed(self.by_tick)):
                self.by_tick.clear()  # a new episode restarts the ticks
            self.by_tick[t.tick] = t
            while len(self.by_tick) > 5000:
                self.by_tick.popitem(last=False)

    def at(self, tick: int) -> M.Truth | None:
        with self.lock:
            return self.by_tick.get(tick)

    def close(self) -> None:
        self.bus.close()


def _colour_near(img, x: float, y: float, rgb: tuple[int, int, int], radius: int = 3, tol: int = 40) -> bool:
    w, h = img.size
    for dx in range(-radius, radius + 1):
        for dy in range(-radius, radius + 1):
            px = img.getpixel((min(w - 1, max(0, int(round(x)) + dx)), min(h - 1, max(0, int(round(y)) + dy))))
            if all(abs(int(a) - b) <= tol for a, b in zip(px[:3], rgb)):
                return True
    return False


def test_monitor_page_draws_the_live_match_and_opens_a_camera_panel(procs, free_port, tmp_path):
    if find_chromium() is None:
        pytest.fail(f"the browser test needs Debian's chromium, which is not installed: {INSTALL_HINT}")
    from PIL import Image

    scen = tmp_path / "scenario.toml"
    scen.write_text(SCENARIO)
    port, http = free_port, free_port_other(free_port)
    bus = ["--port", str(port), "--log-level", "WARNING"]
    field = procs.cli("field", "--field", FIELD, "--scenario", str(scen), "--mode", "lockstep", "--seed", "4", "--wait-agents", "2", *bus)
    a1 = procs.cli("agent", "--field", FIELD, "--team", "blue", "--number", "1", "--mode", "learn", "--casebase", str(tmp_path / "b1.sqlite"), *bus)
    a2 = procs.cli("agent", "--field", FIELD, "--team", "blue", "--number", "2", "--mode", "expert", *bus)
    mon = procs.cli("monitor", "--field", FIELD, "--http-port", str(http), *bus)
    assert mon.stdout.readline().strip() == f"monitor: http://127.0.0.1:{http}/ (field {FIELD!r})"
    truths = TruthLog(port)
    browser = None
    try:
        assert wait_for(lambda: len(truths.by_tick) > 30, timeout=90), "the lockstep match did not start"
        browser = Browser(tmp_path / "chromium-profile")
        browser.navigate(f"http://127.0.0.1:{http}/")
        S = "window.monitorState"
        assert wait_for(lambda: (browser.evaluate(f"{S} && {S}.frames") or 0) > 5, timeout=30), "no frames over the WebSocket"
        assert browser.evaluate(f"{S}.connected") is True
        # frames keep arriving and the drawn tick advances with the match
        f0, t0 = browser.evaluate(f"[{S}.frames, {S}.tick]")
        assert wait_for(lambda: browser.evaluate(f"{S}.frames") >= f0 + 10 and browser.evaluate(f"{S}.tick") > t0, timeout=20)
        # every agent's telemetry reached the side panel
        assert wait_for(lambda: browser.evaluate("document.querySelectorAll('#cards .card').length") == 2, timeout=20)

        browser.evaluate("window.monitorFreeze(true)")  # hold the drawing; the match goes on
        st = browser.evaluate(f"JSON.parse(JSON.stringify({S}))")
        truth = truths.at(st["tick"])
        assert truth is not None, f"the test never saw truth tick {st['tick']}"
        # the pitch to scale: centred, the whole carpet fits, and it uses most of the canvas
        cw, ch = st["canvas"]["width"], st["canvas"]["height"]
        assert st["origin"] == {"x": cw / 2, "y": ch / 2}
        assert 0.7 * cw < 5.4 * st["scale"] <= cw and 4.0 * st["scale"] <= ch  # four-legged pitch, 5.4 x 4.0 m
        assert set(st["robots"]) == {f"{r.team}/{r.number}" for r in truth.robots} == {"blue/1", "blue/2", "red/1"}
        for r in truth.robots:
            d = st["robots"][f"{r.team}/{r.number}"]
            ex, ey = cw / 2 + r.pose.x * st["scale"], ch / 2 - r.pose.y * st["scale"]
            assert math.hypot(d["px"] - ex, d["py"] - ey) <= POSITION_TOL_PX, (r, d)
            assert d["theta"] == pytest.approx(r.pose.theta)
        b = st["ball"]
        assert math.hypot(b["px"] - (cw / 2 + truth.ball_x * st["scale"]), b["py"] - (ch / 2 - truth.ball_y * st["scale"])) <= POSITION_TOL_PX

        # a real click on blue/1 opens its camera panel and draws its EKF ball estimate
        me = st["robots"]["blue/1"]
        browser.click(st["canvas"]["left"] + me["px"], st["canvas"]["top"] + me["py"])
        assert browser.evaluate(f"{S}.selected") == "blue/1"
        assert browser.evaluate(f"{S}.cameraPanelVisible") is True
        assert browser.evaluate("getComputedStyle(document.getElementById('camera')).display") != "none"
        cam = browser.evaluate(f"{S}.camera")
        assert cam["robot"] == "blue/1" and cam["width"] > 0 and cam["height"] > 0
        for box in cam["boxes"]:  # boxes drawn where the robot perceived them
            assert box["x"] + box["side"] / 2 == pytest.approx(box["u"] * cam["width"])

        browser.screenshot(ARTIFACT)
        shutil.copy(ARTIFACT, tmp_path / "monitor.png")
        img = Image.open(ARTIFACT).convert("RGB")
        for rid, d in st["robots"].items():  # the screenshot shows each robot in its team colour where the state says
            assert _colour_near(img, st["canvas"]["left"] + d["px"], st["canvas"]["top"] + d["py"], TEAM_RGB[d["team"]]), rid

        # the ellipse appears once blue/1 has a ball estimate (it looks for the ball)
        browser.evaluate("window.monitorFreeze(false)")
        assert wait_for(lambda: browser.evaluate(f"{S}.ellipse") is not None, timeout=30), "no EKF ball estimate drawn"
        el = browser.evaluate(f"{S}.ellipse")
        assert el["robot"] == "blue/1" and el["rx_px"] >= el["ry_px"] >= 0
        # clicking empty carpet closes the panel
        browser.click(st["canvas"]["left"] + 4, st["canvas"]["top"] + 4)
        assert browser.evaluate(f"{S}.cameraPanelVisible") is False
    finally:
        if browser is not None:
            browser.close()
        truths.close()
    assert procs.stop(mon) == 0  # SIGTERM: the monitor ends cleanly
    for p in (a1, a2, field):
        procs.stop(p)


def free_port_other(taken: int) -> int:
    while True:
        p = free_port()
        if p != taken:
            return p
