"""team_runtime.security: credentials files, the access-control list, the deploy/ copy of it."""

from __future__ import annotations

import json
import os
import re
import stat

import pytest

from team_runtime import keys as K
from team_runtime import security as S
from team_runtime.bus import BusConfig, BusError, keyexpr_matches, secure_config

from conftest import ROOT


def test_generated_credentials_are_private_and_complete(tmp_path):
    d = S.generate_credentials(tmp_path / "c", ("blue", "red"))
    assert stat.S_IMODE(os.stat(d).st_mode) == 0o700
    users = S.read_credentials(d / S.USERS_FILE)
    assert set(users) == {"blue", "red", *S.SERVICE_USERS}
    assert len(set(users.values())) == len(users)  # every user its own password
    for u, pw in users.items():
        f = S.user_file(d, u)
        assert stat.S_IMODE(f.stat().st_mode) == 0o600
        assert S.pick_user(f, None) == (u, pw)


@pytest.mark.parametrize("text,mode,words", [
    ("blue:pw\n", 0o644, "readable by others"),
    ("blue pw\n", 0o600, "user:password"),
    ("Blue:pw\n", 0o600, "not a user name"),
    ("blue:a\nblue:b\n", 0o600, "appears twice"),
    ("# nothing\n", 0o600, "names no user"),
])
def test_bad_credentials_files_are_named(tmp_path, text, mode, words):
    f = tmp_path / "c.txt"
    f.write_text(text)
    os.chmod(f, mode)
    with pytest.raises(S.CredentialsError, match=words) as e:
        S.read_credentials(f)
    assert str(f) in str(e.value)


def test_a_client_must_choose_among_several_users(tmp_path):
    d = S.generate_credentials(tmp_path / "c")
    with pytest.raises(BusError, match="choose one with --user"):
        secure_config(BusConfig.client_of(7447), credentials=str(d / S.USERS_FILE))
    cfg = secure_config(BusConfig.client_of(7447), credentials=str(d / S.USERS_FILE), user="monitor")
    assert cfg.user == "monitor" and cfg.acl is None
    router = secure_config(BusConfig.embedded_router(7447), credentials=str(d / S.USERS_FILE), router=True, field="m")
    assert router.user == S.ROUTER and router.dictionary_file.endswith(S.USERS_FILE)
    assert json.loads(router.acl)["default_permission"] == "deny"


def _allowed(acl: dict, user: str, message: str, flow: str, key: str) -> bool:
    subjects = {s["id"] for s in acl["subjects"] if user in s["usernames"]}
    rules = {r["id"]: r for r in acl["rules"]}
    for pol in acl["policies"]:
        if subjects & set(pol["subjects"]):
            for rid in pol["rules"]:
                r = rules[rid]
                if message in r["messages"] and flow in r["flows"] and any(keyexpr_matches(e, key) for e in r["key_exprs"]):
                    return True
    return False


def test_acl_confines_each_team_to_its_own_keys():
    acl, k = S.acl_config("m", ("blue", "red")), K.Keys("m")

    def ok(*a):
        return _allowed(acl, *a)

    assert ok("blue", "put", "ingress", k.command("blue", 2)) and ok("blue", "put", "ingress", k.team_world("blue", 1))
    assert not ok("red", "put", "ingress", k.command("blue", 2)) and not ok("red", "put", "ingress", k.team_world("blue", 1))
    assert ok("red", "put", "egress", k.perception("red", 1)) and not ok("red", "put", "egress", k.perception("blue", 1))
    assert not ok("red", "put", "egress", k.team_world("blue", 1)) and not ok("red", "put", "egress", k.truth())
    assert ok("red", "put", "egress", k.clock()) and ok("red", "put", "egress", k.referee())
    for team in ("blue", "red"):  # only the field server publishes what the field server publishes
        for key in (k.perception(team, 1), k.clock(), k.referee(), k.truth()):
            assert not ok(team, "put", "ingress", key)
            assert not ok("monitor", "put", "ingress", key) and ok("field", "put", "ingress", key)
    assert ok("monitor", "put", "egress", k.truth()) and ok("recorder", "put", "egress", k.command("blue", 1))
    assert not ok("monitor", "query", "ingress", k.ctl("reset")) and ok("monitor", "query", "ingress", k.ctl("stats"))
    assert ok("operator", "query", "ingress", k.ctl("reset"))
    assert not ok("red", "liveliness_token", "ingress", k.agent_alive("blue", 1)) and ok("red", "liveliness_token", "ingress", k.agent_alive("red", 1))
    assert not ok("blue", "put", "ingress", "rc/other/robot/blue/1/cmd")  # another field on the same router


def _json5_block(text: str) -> str:
    """The JSON of a JSON5 file written as JSON plus // comments."""
    return re.sub(r"^\s*//.*$", "", text, flags=re.MULTILINE)


@pytest.mark.parametrize("name", ["router-a.json5", "router-b.json5"])
def test_deploy_routers_carry_the_generated_acl(name):
    conf = json.loads(_json5_block((ROOT / "deploy" / name).read_text()))
    assert conf["access_control"] == S.acl_config("*", S.DEFAULT_TEAMS, S.DEPLOY_ROUTER_IDS), "regenerate with: team-runtime credentials --acl"


def test_match_file_security_table(tmp_path):
    from team_runtime.apps.launcher import MatchFileError, load_match, prepare_security

    base = "[match]\nscenario='p1_ball_rival'\nduration_s=1\n[[agent]]\nteam='blue'\nnumber=1\n"
    m = tmp_path / "m.toml"
    m.write_text(base + "[security]\ncredentails='c'\n")
    with pytest.raises(MatchFileError, match="unknown key.*credentails"):
        load_match(m)
    m.write_text(base + "[security]\ncredentials='nowhere'\n")
    with pytest.raises(MatchFileError, match="folder .*nowhere does not exist"):
        load_match(m)
    S.generate_credentials(tmp_path / "c")
    m.write_text(base + "[security]\ncredentials='c'\n")
    assert prepare_security(load_match(m), tmp_path / "run", False)[0] == (tmp_path / "c").resolve()
    m.write_text(base)
    creds, tls = prepare_security(load_match(m), tmp_path / "run", False)  # on by default, into the run folder
    assert creds == tmp_path / "run" / "credentials" and tls is None and (creds / "blue.txt").is_file()
    assert oct((creds / "blue.txt").stat().st_mode & 0o777) == oct(0o600)
    assert prepare_security(load_match(m), tmp_path / "run2", True)[0] is None  # --insecure
