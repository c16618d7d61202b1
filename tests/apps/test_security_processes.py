"""Authentication and access control over real processes: the field server hosts the secured router."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time

import pytest

from team_runtime import codec
from team_runtime import messages as M
from team_runtime import security as S
from team_runtime.apps.launcher import Launcher, load_match
from team_runtime.bus import BusConfig, ZenohBus, free_port, secure_config
from team_runtime.keys import Keys

from conftest import ROOT, wait_for

pytestmark = [pytest.mark.multiprocess]

FIELD = "sec"


def _client(port: int, creds, user: str, tls=None) -> ZenohBus:
    base = BusConfig.client_of(port, proto="tls" if tls else "tcp")
    return ZenohBus(secure_config(base, credentials=str(S.user_file(creds, user)), tls=tls and str(tls)))


def _field(procs, port: int, creds, *extra: str):
    """A realtime field server with blue/1 and red/1 and no agents, hosting the secured router."""
    return procs.cli("field", "--field", FIELD, "--robots", "blue/1", "red/1", "--mode", "realtime", "--port", str(port),
                     "--credentials", str(creds / S.USERS_FILE), "--log-level", "WARNING", *extra)


def _stats(bus: ZenohBus) -> dict:
    for _ in range(50):
        for key, body in bus.query(Keys(FIELD).ctl("stats"), None, timeout=2.0):
            if key != "error":
                return json.loads(body)
        time.sleep(0.2)
    raise AssertionError("no stats from the field server")


def _blue_pose(truths: list) -> tuple[float, float]:
    r = next(r for r in truths[-1].robots if (r.team, r.number) == ("blue", 1))
    return r.pose.x, r.pose.y


@pytest.mark.parametrize("sender,moves", [("red", False), ("blue", True)])
def test_only_blue_commands_blue(procs, tmp_path, sender, moves):
    creds, port = S.generate_credentials(tmp_path / "creds"), free_port()
    _field(procs, port, creds)
    mon = _client(port, creds, "monitor")
    snd = _client(port, creds, sender)
    try:
        truths: list = []
        mon.subscribe(Keys(FIELD).truth(), lambda k, p: truths.append(codec.decode(p, M.Truth)))
        assert wait_for(lambda: len(truths) > 3, 20), "the monitor sees no truth"
        start = _blue_pose(truths)
        pub = snd.publisher(Keys(FIELD).command("blue", 1), reliable=True)
        for tick in range(60):
            pub.put(codec.encode(M.Command(tick=tick, team="blue", number=1, forward=1.0, strafe=0.0, turn=0.0, head_pan=0.0, head_nod=0.0)))
            time.sleep(1 / 30)
        time.sleep(0.5)
        moved = abs(_blue_pose(truths)[0] - start[0]) + abs(_blue_pose(truths)[1] - start[1])
        st = _stats(mon)
    finally:
        snd.close()
        mon.close()
    if moves:  # the control: blue's own login commands its robot
        assert st["commands"] > 0 and moved > 0.05
    else:
        assert st["commands"] == 0 and st["rejected_total"] == 0, st  # nothing of red's reached the field server
        assert moved < 1e-6


def test_red_cannot_read_blue_team_world(procs, tmp_path):
    creds, port = S.generate_credentials(tmp_path / "creds"), free_port()
    _field(procs, port, creds)
    k = Keys(FIELD)
    blue, mate, red = (_client(port, creds, u) for u in ("blue", "blue", "red"))
    try:
        got = {"mate": [], "red": [], "red_all": []}
        mate.subscribe(k.team_worlds("blue"), lambda key, p: got["mate"].append(key))
        red.subscribe(k.team_worlds("blue"), lambda key, p: got["red"].append(key))
        red.subscribe("rc/**", lambda key, p: got["red_all"].append(key))
        pub = blue.publisher(k.team_world("blue", 2), reliable=False)
        tw = codec.encode(M.TeamWorld(tick=1, team="blue", number=2, pose=M.Pose2D(0.5, 0.5, 0.0)))
        assert wait_for(lambda: pub.put(tw) or bool(got["mate"]), 20), "blue's mate got no team world (the control)"
        for _ in range(20):
            pub.put(tw)
            time.sleep(0.02)
        time.sleep(0.5)
    finally:
        for b in (blue, mate, red):
            b.close()
    assert got["red"] == [] and [key for key in got["red_all"] if "/team/blue/" in key] == []


def test_wrong_password_is_one_clear_line(procs, tmp_path):
    creds, port = S.generate_credentials(tmp_path / "creds"), free_port()
    _field(procs, port, creds)
    wrong = tmp_path / "red.txt"
    wrong.write_text("red:not-the-password\n")
    wrong.chmod(0o600)
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "agent", "--field", FIELD, "--team", "red", "--number", "1",
                        "--mode", "expert", "--port", str(port), "--credentials", str(wrong)],
                       cwd=ROOT, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, r.stderr
    assert lines[-1].startswith("team-runtime agent: ") and "refused the login of user 'red'" in lines[-1], r.stderr
    assert "Traceback" not in r.stderr


MATCH = """
[match]
field = "{field}"
scenario = "p1_ball_rival"
mode = "lockstep"
seed = 5
duration_s = 2.0
wait_observers = 1

[[agent]]
team = "blue"
number = 1
mode = "expert"

[[agent]]
team = "red"
number = 1
mode = "expert"
"""


def run_match(tmp_path, name: str, *, secure: bool, tls=None) -> tuple[dict[int, M.Truth], dict]:
    """A short lockstep match via the launcher; a monitor records the truth of every tick it sees."""
    run = tmp_path / f"{name}-{'secure' if secure else 'open'}"
    run.mkdir()
    m = run / "match.toml"
    m.write_text(MATCH.format(field=name))
    creds = S.generate_credentials(run / "creds") if secure else None
    launcher = Launcher(load_match(m), credentials=creds, tls=tls)
    seen: dict[int, M.Truth] = {}
    launcher.start()
    mon = None
    try:
        mon = ZenohBus(launcher.client_config("monitor") if secure else BusConfig.client_of(launcher.port, proto="tls" if tls else "tcp"))
        mon.subscribe(Keys(name).truth(), lambda k, p: seen.setdefault(codec.decode(p, M.Truth).tick, codec.decode(p, M.Truth)))
        mon.declare_token(Keys(name).alive("observer", "test"))  # the field starts once we listen
        codes = launcher.wait(120)
    finally:
        if mon is not None:
            mon.close()
        launcher.stop_all()
    return seen, codes


def _state(t: M.Truth) -> tuple:
    return (round(t.ball_x, 9), round(t.ball_y, 9), tuple((r.team, r.number, round(r.pose.x, 9), round(r.pose.y, 9)) for r in t.robots))


def test_same_match_with_security_on_and_off(tmp_path):
    # the same field name: it is part of every key, and the runs must differ only in security
    on, codes_on = run_match(tmp_path, "same", secure=True)
    off, codes_off = run_match(tmp_path, "same", secure=False)
    assert set(codes_on.values()) == {0} and set(codes_off.values()) == {0}, (codes_on, codes_off)
    common = sorted(set(on) & set(off))
    assert len(common) > 20 and common[-1] >= 55, "the monitor saw too little of the matches"
    assert [_state(on[t]) for t in common] == [_state(off[t]) for t in common]


def make_certs(folder, *ips: str) -> None:
    """A certificate authority and a router certificate for ``ips`` (subject alternative names), with openssl."""
    folder.mkdir(parents=True, exist_ok=True)
    san = ",".join(f"IP:{ip}" for ip in ips)

    def ssl(*a: str) -> None:
        subprocess.run(["openssl", *a], cwd=folder, check=True, capture_output=True)

    ssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=team-runtime test CA", "-keyout", "ca.key", "-out", S.TLS_CA)
    ssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=router", "-keyout", S.TLS_KEY, "-out", "router.csr")
    (folder / "ext.cnf").write_text(f"subjectAltName={san}\nbasicConstraints=CA:FALSE\n")
    ssl("x509", "-req", "-in", "router.csr", "-CA", S.TLS_CA, "-CAkey", "ca.key", "-CAcreateserial", "-days", "2",
        "-extfile", "ext.cnf", "-out", S.TLS_CERT)


@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl is needed to make the test certificates")
def test_tls_match_completes(tmp_path):
    tls = tmp_path / "tls"
    make_certs(tls, "127.0.0.1")
    seen, codes = run_match(tmp_path, "tls", secure=True, tls=str(tls))
    assert set(codes.values()) == {0}, codes
    assert seen and max(seen) >= 55


@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl is needed to make the test certificates")
def test_tls_router_refuses_an_untrusted_certificate(procs, tmp_path):
    good, other = tmp_path / "good", tmp_path / "other"
    make_certs(good, "127.0.0.1")
    make_certs(other, "127.0.0.1")  # another authority: the client cannot trust the router
    creds, port = S.generate_credentials(tmp_path / "creds"), free_port()
    _field(procs, port, creds, "--tls", str(good))
    ok = _client(port, creds, "monitor", tls=good)
    ok.close()
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "agent", "--field", FIELD, "--team", "red", "--number", "1",
                        "--mode", "expert", "--port", str(port), "--credentials", str(S.user_file(creds, "red")), "--tls", str(other)],
                       cwd=ROOT, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1].startswith("team-runtime agent: "), r.stderr
