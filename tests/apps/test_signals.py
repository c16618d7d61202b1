"""SIGTERM and SIGINT to commands that start processes: they end within 5 s and leave no process of theirs."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

from conftest import ROOT

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

BOUND_S = 5.0  #: the promise: every process of the command ends within this after the signal
PID = re.compile(r"field server(?::)? pid (\d+)")


def start(args, cwd, sigint_ignored: bool = False):
    """``team-runtime *args``; with ``sigint_ignored`` it starts with SIGINT ignored, as a background job of a script
    or a CI runner does (exec keeps an ignored signal ignored)."""
    cmd = [sys.executable, "-m", "team_runtime.apps.cli", *args]
    if sigint_ignored:
        cmd = [sys.executable, "-c", "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
               "os.execv(sys.argv[1], sys.argv[1:])", *cmd]
    return subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"})


def field_pid(p, deadline_s=120.0) -> int:
    """Read the command's output until it names its field server's pid (the leader of the match's process group)."""
    seen = []
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        line = p.stdout.readline()
        if not line:
            break
        seen.append(line)
        m = PID.search(line)
        if m:
            return int(m.group(1))
    p.kill()
    raise AssertionError("no field server pid in the output:\n" + "".join(seen))


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def signal_and_check(p, sig, pgid):
    time.sleep(1.0)  # mid-phase: the field ticks, the agents answer
    assert group_alive(pgid)
    os.kill(p.pid, sig)
    t0 = time.monotonic()
    try:
        p.wait(BOUND_S)
    except subprocess.TimeoutExpired:
        p.kill()
        os.killpg(pgid, signal.SIGKILL)
        raise AssertionError(f"still running {BOUND_S} s after {signal.Signals(sig).name}")
    end = time.monotonic() + max(0.1, BOUND_S - (time.monotonic() - t0))
    while group_alive(pgid) and time.monotonic() < end:
        time.sleep(0.05)
    left = group_alive(pgid)
    if left:
        os.killpg(pgid, signal.SIGKILL)
    assert not left, f"processes of group {pgid} left after {signal.Signals(sig).name}"
    return p.returncode


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 128 + signal.SIGTERM), (signal.SIGINT, 130)])
def test_demo_ends_and_leaves_no_process(tmp_path, sig, code):
    p = start(["demo", "--quick", "--no-record", "--out", str(tmp_path / "demo")], tmp_path)
    pgid = field_pid(p)
    assert signal_and_check(p, sig, pgid) == code


def test_the_demo_ends_on_sigint_even_when_started_with_sigint_ignored(tmp_path):
    p = start(["demo", "--quick", "--no-record", "--out", str(tmp_path / "demo")], tmp_path, sigint_ignored=True)
    pgid = field_pid(p)
    assert signal_and_check(p, signal.SIGINT, pgid) == 130


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_launch_ends_and_leaves_no_process(tmp_path, sig):
    match = tmp_path / "long.toml"
    match.write_text('[match]\nfield = "sig"\nscenario = "p1_ball_rival"\nmode = "lockstep"\nduration_s = 100000.0\n'
                     '[[agent]]\nteam = "blue"\nnumber = 1\nmode = "expert"\n')
    p = start(["launch", str(match), "--no-record", "--quiet"], tmp_path)
    pgid = field_pid(p)
    signal_and_check(p, sig, pgid)


def test_launch_killed_outright_leaves_no_process(tmp_path):
    # SIGKILL cannot be handled by the launcher: its processes end by themselves (parent-death signal)
    match = tmp_path / "long.toml"
    match.write_text('[match]\nfield = "orphan"\nscenario = "p1_ball_rival"\nmode = "lockstep"\nduration_s = 100000.0\n'
                     '[[agent]]\nteam = "blue"\nnumber = 1\nmode = "expert"\n')
    p = start(["launch", str(match), "--no-record", "--quiet"], tmp_path)
    pgid = field_pid(p)
    time.sleep(1.0)
    p.kill()
    p.wait(5)
    end = time.monotonic() + BOUND_S
    while group_alive(pgid) and time.monotonic() < end:
        time.sleep(0.05)
    left = group_alive(pgid)
    if left:
        os.killpg(pgid, signal.SIGKILL)
    assert not left, "the match's processes outlived a SIGKILLed launcher"
