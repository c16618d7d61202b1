"""The monitor replaying a recording in headless Chromium: seek with the slider, play, pause, speed.

The test writes a short match recording with the recording writer
(:mod:`monitor_recording`), starts ``team-runtime monitor --recording`` as
its own process (no bus), and drives the page's own controls with real
clicks over the DevTools protocol.  After a seek to the middle the drawn
tick and every robot's drawn position must be the recording's truth at
that time (read with :class:`Recording`, independently of the timeline);
play moves the drawn tick, pause stops it.  The screenshot is kept in
``reports/test-artifacts/monitor-replay.png`` (``docs/img/monitor-replay.png``).
"""

from __future__ import annotations

import bisect
import math
import time

import pytest

from team_runtime.apps.recording import Recording

from chromium_cdp import INSTALL_HINT, Browser, find_chromium
from conftest import ROOT, wait_for
from monitor_recording import FIELD, write_recording

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

ARTIFACT = ROOT / "reports" / "test-artifacts" / "monitor-replay.png"
POSITION_TOL_PX = 1.0  #: drawn centre vs truth through the page's own scale, px
PAUSED_WATCH_S = 1.5  #: how long a paused page must keep its tick, wall s
S = "window.monitorState"


def _centre(browser: Browser, element_id: str) -> tuple[float, float]:
    r = browser.evaluate(f"(() => {{ const r = document.getElementById('{element_id}').getBoundingClientRect();"
                         " return [r.left + r.width / 2 + window.scrollX, r.top + r.height / 2 + window.scrollY]; })()")
    return r[0], r[1]


def test_replay_page_seeks_plays_and_pauses_a_recording(procs, free_port, tmp_path):
    if find_chromium() is None:
        pytest.fail(f"the browser test needs Debian's chromium, which is not installed: {INSTALL_HINT}")
    path = write_recording(tmp_path / "match.mcap")
    rec = Recording(path)
    truths = list(rec.truths())
    times = [t for t, _ in truths]

    def truth_at(position_s: float):
        """The newest truth received at or before ``position_s`` from the start: what a live monitor showed then."""
        i = bisect.bisect_right(times, rec.start_ns + round(position_s * 1e9)) - 1
        return truths[i][1]

    http = free_port
    mon = procs.cli("monitor", "--recording", str(path), "--http-port", str(http))
    assert mon.stdout.readline().strip() == f"monitor: http://127.0.0.1:{http}/ (recording 'match.mcap', field {FIELD!r})"
    browser = Browser(tmp_path / "chromium-profile")
    try:
        browser.navigate(f"http://127.0.0.1:{http}/")
        assert wait_for(lambda: (browser.evaluate(f"{S} && {S}.frames") or 0) >= 1, timeout=30), "no frames over the WebSocket"
        assert browser.evaluate(f"{S}.replay") is True and browser.evaluate(f"{S}.tick") == 0
        assert browser.evaluate("getComputedStyle(document.getElementById('timeline')).display") == "flex"
        tl = browser.evaluate(f"{S}.timeline")
        assert tl["playing"] is False and tl["duration_s"] == pytest.approx(rec.duration_s)

        # a real click in the middle of the slider seeks there
        browser.click(*_centre(browser, "tlslider"))
        assert wait_for(lambda: abs(browser.evaluate(f"{S}.timeline.position_s") - rec.duration_s / 2) < 0.1 * rec.duration_s, timeout=10)
        pos = browser.evaluate(f"{S}.timeline.position_s")
        want = truth_at(pos)
        assert wait_for(lambda: browser.evaluate(f"{S}.tick") == want.tick, timeout=10), (pos, want.tick)
        assert 0 < want.tick < truths[-1][1].tick
        st = browser.evaluate(f"JSON.parse(JSON.stringify({S}))")
        cw, ch = st["canvas"]["width"], st["canvas"]["height"]
        assert set(st["robots"]) == {f"{r.team}/{r.number}" for r in want.robots}
        for r in want.robots:
            d = st["robots"][f"{r.team}/{r.number}"]
            assert (d["x"], d["y"], d["theta"]) == (r.pose.x, r.pose.y, r.pose.theta)
            ex, ey = cw / 2 + r.pose.x * st["scale"], ch / 2 - r.pose.y * st["scale"]
            assert math.hypot(d["px"] - ex, d["py"] - ey) <= POSITION_TOL_PX, (r, d)
        assert math.hypot(st["ball"]["px"] - (cw / 2 + want.ball_x * st["scale"]),
                          st["ball"]["py"] - (ch / 2 - want.ball_y * st["scale"])) <= POSITION_TOL_PX
        # the camera panel of a replayed robot, for the screenshot
        me = st["robots"]["blue/1"]
        browser.click(st["canvas"]["left"] + me["px"], st["canvas"]["top"] + me["py"])
        assert browser.evaluate(f"{S}.cameraPanelVisible") is True
        browser.screenshot(ARTIFACT)

        # paused: the drawn tick stays
        time.sleep(PAUSED_WATCH_S)
        assert browser.evaluate(f"{S}.tick") == want.tick

        # play (the button) moves the drawn tick; pause (the same button) stops it
        browser.click(*_centre(browser, "tlplay"))
        assert wait_for(lambda: browser.evaluate(f"{S}.timeline.playing") is True, timeout=10)
        assert wait_for(lambda: browser.evaluate(f"{S}.tick") > want.tick + 3, timeout=10)
        browser.click(*_centre(browser, "tlplay"))
        assert wait_for(lambda: browser.evaluate(f"{S}.timeline.playing") is False, timeout=10)
        time.sleep(0.3)  # the last frame of the pause is on its way
        stopped = browser.evaluate(f"[{S}.tick, {S}.timeline.position_s]")
        time.sleep(PAUSED_WATCH_S)
        assert browser.evaluate(f"[{S}.tick, {S}.timeline.position_s]") == stopped
        assert stopped[0] == truth_at(stopped[1]).tick

        # speed: the select sends it, the timeline reports it, play runs faster than the wall clock
        browser.evaluate("(() => { const s = document.getElementById('tlspeed'); s.value = '8';"
                         " s.dispatchEvent(new Event('change')); })()")
        assert wait_for(lambda: browser.evaluate(f"{S}.timeline.speed") == 8, timeout=10)
        browser.evaluate("window.monitorSeek(0)")
        assert wait_for(lambda: browser.evaluate(f"{S}.tick") == 0, timeout=10)
        t0 = time.monotonic()
        browser.evaluate("window.monitorControl('play')")
        last = truths[-1][1].tick
        assert wait_for(lambda: browser.evaluate(f"[{S}.tick, {S}.timeline.playing]") == [last, False], timeout=10), \
            "8 x did not reach the end and pause there"
        assert time.monotonic() - t0 < rec.duration_s / 2  # 6 s of recording in well under 3 s
    finally:
        browser.close()
    assert procs.stop(mon) == 0  # SIGTERM: the monitor ends cleanly
