"""The demo's phase start-up: whatever stops it half-way (a signal while connecting, an error) stops what it started."""

from __future__ import annotations

import pytest

from team_runtime.apps import demo


class FakeLauncher:
    started = stopped = 0

    def __init__(self, spec, **kwargs):
        self.port, self.key_file = 7447, None

    def client_config(self, user):
        return None

    def start(self):
        FakeLauncher.started += 1

    def stop_all(self):
        FakeLauncher.stopped += 1
        return {}


class DriverInterruptedWhileConnecting:
    closed = 0

    def __init__(self, *args, **kwargs):
        pass

    def __enter__(self):
        raise KeyboardInterrupt  # Ctrl-C while the session connects to the phase's new router

    def __exit__(self, *exc):
        DriverInterruptedWhileConnecting.closed += 1


def test_a_signal_while_the_driver_connects_stops_the_phases_processes(tmp_path, monkeypatch):
    monkeypatch.setattr(demo, "Launcher", FakeLauncher)
    monkeypatch.setattr(demo, "Driver", DriverInterruptedWhileConnecting)
    agent = demo.AgentSpec("blue", 1, "aibo-ers7", None, "play", {})
    with pytest.raises(KeyboardInterrupt):
        demo._phase(tmp_path, "autonomous", "demo-play", demo.TRAINED[0], 1, 10.0, [agent], None, record=False)
    assert FakeLauncher.started == 1 and FakeLauncher.stopped == 1
    assert DriverInterruptedWhileConnecting.closed == 1
