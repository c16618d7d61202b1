"""team-runtime launch: match files, processes started and stopped by pid, failures named."""

from __future__ import annotations

import subprocess
import sys

import pytest

from team_runtime.apps.launcher import MatchFileError, agent_command, field_command, load_match

from conftest import ROOT

pytestmark = [pytest.mark.multiprocess]


def write(tmp_path, text: str):
    p = tmp_path / "m.toml"
    p.write_text(text)
    return p


MATCH = """
[match]
field = "lt"
pitch = "four-legged"
scenario = "p1_ball_rival"
mode = "lockstep"
seed = 3
duration_s = {duration}

[[agent]]
team = "blue"
number = 1
mode = "{mode}"
casebase = "cb/blue.sqlite"

[[agent]]
team = "red"
number = 1
mode = "expert"
"""


def test_match_file_parsed_and_commands_built(tmp_path):
    spec = load_match(write(tmp_path, MATCH.format(duration=2, mode="learn")))
    assert [a.name for a in spec.agents] == ["agent blue/1", "agent red/1"]
    assert spec.agents[0].casebase == str((tmp_path / "cb" / "blue.sqlite").resolve())
    f = field_command(spec, 7001)
    assert f[f.index("--wait-agents") + 1] == "2" and f[f.index("--duration") + 1] == "2.0"
    a = agent_command(spec, spec.agents[0], 7001, 11)
    assert a[a.index("--casebase") + 1].endswith("blue.sqlite") and "--mode" in a


@pytest.mark.parametrize(
    "text,words",
    [
        ("[match]\nscenario='x'\n", "duration_s"),
        ("[match]\nscenario='x'\nduration_s=1\nmode='fast'\n", r"\[match\]\.mode = 'fast': must be one of 'lockstep', 'realtime'"),
        ("[match]\nscenario='x'\nduration_s=1\n[[agent]]\nteam='blue'\nnumber=1\nmode='dance'\n", r"\[agent #1\]\.mode = 'dance': must be one of"),
        ("[match]\nscenario='x'\nduration_s=1\n[[agent]]\nteam='blue'\nnumber=1\n[[agent]]\nteam='blue'\nnumber=1\n", r"\[agent #2\]: robot blue/1 appears twice"),
        ("not toml [", "not valid TOML"),
    ],
)
def test_bad_match_files_are_named(tmp_path, text, words):
    with pytest.raises(MatchFileError, match=words):
        load_match(write(tmp_path, text))


def test_launch_runs_a_match_to_its_end(tmp_path):
    m = write(tmp_path, MATCH.format(duration=3, mode="learn"))
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "launch", str(m), "--timeout", "120"], cwd=ROOT,
                       capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "started field server: pid" in r.stdout and "agent red/1: exit 0" in r.stdout
    assert (tmp_path / "cb" / "blue.sqlite").exists()  # the learner created its casebase


def test_launch_names_the_failed_process(tmp_path):
    m = write(tmp_path, MATCH.format(duration=30, mode="learn").replace('casebase = "cb/blue.sqlite"', 'casebase = "not-a-casebase.txt"'))
    (tmp_path / "not-a-casebase.txt").write_text("this is not SQLite")
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "launch", str(m), "--timeout", "120"], cwd=ROOT,
                       capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    assert r.returncode == 1
    assert "failed: agent blue/1" in r.stderr


def test_launch_prints_progress_and_writes_the_summary_with_the_table(tmp_path):
    import json

    m = write(tmp_path, MATCH.format(duration=6, mode="learn"))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "launch", str(m), "--timeout", "120", "--out", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout + r.stderr
    progress = [ln for ln in r.stdout.splitlines() if ln.strip().startswith("t ") and "blue" in ln]
    assert len(progress) >= 2, r.stdout  # at least t 0 and t 5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["score"] is not None and summary["simulated_s"] > 5.0
    robots = {x["robot"]: x for x in summary["robots"]}
    assert set(robots) == {"blue/1", "red/1"}
    assert robots["blue/1"]["retrievals"] is not None and robots["blue/1"]["step_ms_p50"] > 0
    assert "result: blue" in r.stdout and "blue/1" in r.stdout and "retrievals" in r.stdout
    from team_runtime.apps.recording import Recording

    rec = Recording(out / "lt.mcap")  # recorded by default, a valid file
    assert "rc/lt/truth" in rec.keys and "rc/lt/robot/blue/1/cmd" in rec.keys


def _affinities(pid: int) -> set[frozenset[int]]:
    """The CPU sets of every thread of process ``pid``."""
    import os

    out = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out.add(frozenset(os.sched_getaffinity(int(tid))))
        except ProcessLookupError:  # a thread that just ended
            pass
    return out


def test_child_env_deals_the_cpus_round_and_a_restart_keeps_its_cpu(tmp_path, monkeypatch):
    import os

    from team_runtime.apps.cli import CPU_ENV
    from team_runtime.apps.launcher import Launcher

    spec = load_match(write(tmp_path, MATCH.format(duration=3, mode="learn")))
    monkeypatch.setenv(CPU_ENV, "99")  # an inherited value is never passed on
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {1, 3, 5})
    pinned = Launcher(spec)
    cpus = [pinned.child_env(n)[CPU_ENV] for n in ("field server", "recorder", "agent blue/1", "agent red/1")]
    assert cpus == ["1", "3", "5", "1"]
    assert pinned.child_env("agent blue/1")[CPU_ENV] == "5"  # restarted: the same CPU
    env = pinned.child_env("agent red/1")
    assert env["PYTHONHASHSEED"] and env["TEAM_RUNTIME_PARENT"] == str(os.getpid())
    assert CPU_ENV not in Launcher(spec, pin_cpus=False).child_env("field server")


def test_a_process_runs_with_all_its_threads_on_its_cpu_and_a_bad_cpu_is_ignored():
    import os

    from team_runtime.apps.cli import CPU_ENV

    probe = ("import os, threading; from team_runtime.apps.cli import pin_to_cpu; pin_to_cpu(); got = []; "
             "t = threading.Thread(target=lambda: got.append(sorted(os.sched_getaffinity(0)))); t.start(); t.join(); "
             "print(sorted(os.sched_getaffinity(0)), got[0])")
    allowed = sorted(os.sched_getaffinity(0))
    for want, expect in ((str(allowed[-1]), f"[{allowed[-1]}] [{allowed[-1]}]"), ("x", f"{allowed} {allowed}"),
                         ("100000", f"{allowed} {allowed}")):
        r = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=60,
                           env={**os.environ, CPU_ENV: want}, stdin=subprocess.DEVNULL)
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip() == expect
        assert (f"{CPU_ENV}={want!r} ignored" in r.stderr) == (want != str(allowed[-1]))


def test_a_launched_match_runs_each_process_on_its_own_dealt_cpu(tmp_path):
    import os
    import time

    from team_runtime.apps.launcher import Launcher

    spec = load_match(write(tmp_path, MATCH.format(duration=100000, mode="play")))  # runs until stopped
    allowed = sorted(os.sched_getaffinity(0))
    launcher = Launcher(spec, log_level="WARNING")
    launcher.start()
    try:
        time.sleep(3.0)  # the processes are up and have started their threads (Zenoh's among them)
        assert set(launcher.cpu_of) == set(launcher.procs)
        for name, p in launcher.procs.items():
            assert p.poll() is None, name
            assert _affinities(p.pid) == {frozenset({launcher.cpu_of[name]})}, name
        assert [launcher.cpu_of[n] for n in launcher.procs] == [allowed[i % len(allowed)] for i in range(len(launcher.procs))]
    finally:
        launcher.stop_all()


def test_a_stop_interrupted_and_called_again_keeps_the_first_grace_period(tmp_path):
    """Ctrl-C while stop_all waits, then stop_all again (the demo's clean-up path): still within GRACE_S of the SIGTERM."""
    import signal
    import time

    from team_runtime.apps.launcher import GRACE_S, Launcher

    spec = load_match(write(tmp_path, MATCH.format(duration=3, mode="learn")))
    launcher = Launcher(spec, pin_cpus=False)
    stubborn = subprocess.Popen([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
                                 "print('up', flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    assert stubborn.stdout.readline().strip() == "up"  # its SIGTERM handler is in place
    launcher.procs["agent blue/1"] = stubborn

    class Interrupted(Exception):
        pass

    def on_alarm(signum, frame):
        raise Interrupted

    old = signal.signal(signal.SIGALRM, on_alarm)
    t0 = time.monotonic()
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.6 * GRACE_S)
        with pytest.raises(Interrupted):
            launcher.stop_all()
        codes = launcher.stop_all()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
        if stubborn.poll() is None:
            stubborn.kill()
    assert codes["agent blue/1"] == -signal.SIGKILL  # it ignored SIGTERM: killed at the end of its grace period
    assert time.monotonic() - t0 < GRACE_S + 0.8
