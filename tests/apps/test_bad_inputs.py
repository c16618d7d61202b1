"""Every bad input a user can give ends as one line 'team-runtime <cmd>: <what is wrong>' on stderr, exit code 2.

One case per bad input of issue 14's list: Zenoh errors (port in use, missing
or broken --bus-config, no router), a wrong team, negative or zero numbers,
typos in match files and config files, a wrong robot model in a match file
(found before any process starts), and ping's --bus-config (now honoured).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from conftest import ROOT, wait_for

MATCH = "[match]\nscenario = 'p1_ball_rival'\nduration_s = 5.0\n[[agent]]\nteam = 'blue'\nnumber = 1\n"


def cli(*args: str, cwd=ROOT, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(ROOT)})


def one_line(r: subprocess.CompletedProcess, cmd: str, *words: str) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"team-runtime {cmd}: "), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


@pytest.fixture
def taken_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    yield s.getsockname()[1]
    s.close()


ARGUMENTS = [
    (("agent", "--field", "f", "--team", "green", "--number", "1"), "agent", ["--team", "green", "blue, red"]),
    (("agent", "--field", "f", "--team", "blue", "--number", "12"), "agent", ["--number", "1..11"]),
    (("field", "--field", "f", "--robots", "blue/1", "--duration", "-5"), "field", ["--duration", "> 0", "-5"]),
    (("field", "--field", "f", "--robots", "blue/1", "--ticks", "-1"), "field", ["--ticks", ">= 1"]),
    (("demo", "--episodes", "-2"), "demo", ["--episodes", ">= 1"]),
    (("demo", "--train-s", "nan"), "demo", ["--train-s", "finite"]),
    (("casebase", "show", "x.sqlite", "--limit", "-3"), "casebase show", ["--limit", ">= 0"]),
    (("ping", "--count", "0"), "ping", ["--count", ">= 1"]),
    (("launch", "nope.toml", "--timeout", "-1"), "launch", ["--timeout", "> 0"]),
    (("record", "--field", "f", "-o", "x.mcap", "--duration", "0"), "record", ["--duration"]),
    (("replay", "x.mcap", "--speed", "-2"), "replay", ["--speed"]),
    (("monitor", "--field", "f", "--http-port", "70000"), "monitor", ["--http-port", "0..65535"]),
    (("demo", "--no-such-option"), "demo", ["unrecognized arguments"]),
]


@pytest.mark.parametrize("args,cmd,words", ARGUMENTS, ids=[" ".join(a[0][:1] + a[0][-2:]) for a in ARGUMENTS])
def test_bad_option_values(args, cmd, words, tmp_path):
    one_line(cli(*args, cwd=tmp_path), cmd, *words)


def test_missing_bus_config(tmp_path):
    one_line(cli("agent", "--field", "f", "--team", "blue", "--number", "1", "--bus-config", str(tmp_path / "no.json5")),
             "agent", "no.json5", "does not exist")


def test_broken_bus_config_is_named_at_once(tmp_path):
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: 'peer', oops")
    one_line(cli("agent", "--field", "f", "--team", "blue", "--number", "1", "--bus-config", str(bad), timeout=8),
             "agent", "bad.json5")


def test_ping_refuses_a_missing_bus_config_instead_of_ignoring_it(tmp_path):
    one_line(cli("ping", "--bus-config", str(tmp_path / "nope.json5")), "ping", "nope.json5")


@pytest.mark.multiprocess
def test_ping_runs_over_a_given_bus_config(procs, free_port, tmp_path):
    router = procs.cli("router", "--port", str(free_port), "--log-level", "WARNING")
    conf = tmp_path / "client.json5"
    conf.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:%d"] }, scouting: { multicast: { enabled: false } } }' % free_port)
    assert wait_for(lambda: socket.socket().connect_ex(("127.0.0.1", free_port)) == 0, 20)
    r = cli("ping", "--bus-config", str(conf), "--count", "20")
    assert r.returncode == 0, r.stderr
    assert f"over {conf}" in r.stdout and "20 answered, 0 lost" in r.stdout
    procs.stop(router)


@pytest.mark.multiprocess
def test_no_router(free_port):
    one_line(cli("status", "--port", str(free_port), timeout=40), "status", "no Zenoh router reachable", str(free_port))


@pytest.mark.multiprocess
@pytest.mark.parametrize("cmd", ["router", "field"])
def test_port_in_use(cmd, taken_port):
    extra = ("--field", "f", "--robots", "blue/1") if cmd == "field" else ()
    one_line(cli(cmd, *extra, "--port", str(taken_port)), cmd, str(taken_port), "in use")


def test_unknown_key_in_a_match_file_names_file_key_and_closest(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text(MATCH.replace("duration_s", "duraton_s"))
    one_line(cli("launch", str(m)), "launch", "m.toml", "duraton_s", "duration_s")
    assert not (tmp_path / "out-match").exists()  # nothing was started or written


def test_wrong_model_in_a_match_file_is_found_before_anything_starts(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text(MATCH + "model = 'aibo-ers8'\n")
    one_line(cli("launch", str(m)), "launch", "m.toml", "[agent #1].model", "aibo-ers8")
    assert not (tmp_path / "out-match").exists()


def test_unknown_key_in_a_config_file(tmp_path):
    cfg = tmp_path / "field.toml"
    cfg.write_text((ROOT / "field_server" / "field.toml").read_text().replace("[physics]", "[physics]\nsubstep = 3", 1))
    one_line(cli("field", "--field", "f", "--robots", "blue/1", "--config", str(cfg)), "field", "field.toml",
             "substep", "did you mean")


def test_a_missing_match_file(tmp_path):
    one_line(cli("launch", str(tmp_path / "none.toml")), "launch", "none.toml", "does not exist")
