"""Shared fixtures: free ports, process helpers that end children by their own pids."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def free_port() -> int:
    from team_runtime.bus import free_port as fp

    return fp()


class Procs:
    """Start child processes and make sure each is ended by its own pid."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []

    def start(self, *args: str, **kw) -> subprocess.Popen:
        kw.setdefault("stdin", subprocess.DEVNULL)
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        kw.setdefault("text", True)
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        kw.setdefault("env", env)
        p = subprocess.Popen([sys.executable, *args], cwd=kw.pop("cwd", ROOT), **kw)
        self.procs.append(p)
        return p

    def cli(self, *args: str, **kw) -> subprocess.Popen:
        return self.start("-m", "team_runtime.apps.cli", *args, **kw)

    def stop(self, p: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 15.0) -> int:
        if p.poll() is None:
            os.kill(p.pid, sig)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait()
        return p.returncode

    def stop_all(self) -> None:
        for p in reversed(self.procs):
            self.stop(p)


@pytest.fixture
def procs():
    ps = Procs()
    yield ps
    ps.stop_all()


def pytest_collection_modifyitems(items) -> None:
    """A test that starts processes through the ``procs`` fixture is a multi-process test."""
    for item in items:
        if "procs" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.multiprocess)


def wait_for(predicate, timeout: float = 20.0, poll: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll)
    return predicate()
