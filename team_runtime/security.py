"""Authentication, access control and TLS for the Zenoh bus.

**Credentials** are Zenoh user/password pairs in Zenoh's own dictionary
format, one ``user:password`` a line (``#`` comments allowed).  The router
(the field server's embedded one, or ``team-runtime router``) takes a file
with every user as its ``transport/auth/usrpwd/dictionary_file``; a client
takes a file with its own line (or picks one with ``--user``).  A file must
be private to its owner (mode 0600), as ssh insists for its keys.

**Users and roles** (the user name is the role):

=================  ==============================================================
``<team>``         a team's agents (``blue``, ``red``): publish their own robots'
                   commands and team world; receive their own perceptions, their
                   own team world, the clock and the referee
``field``          the field server: everything of its field (it alone publishes
                   perceptions, truth, clock and referee)
``operator``       the demo driver: reads everything, uses every control queryable
``monitor``,       read-only: receive everything, query ``ctl/stats`` only
``recorder``
``router``         router-to-router links (several hosts, see ``deploy/``)
=================  ==============================================================

**Access control** is the router's ``access_control`` block, built by
:func:`acl_config` from the key builders of :mod:`team_runtime.keys`;
``default_permission`` is deny, so anything not listed is refused.

**TLS**: ``--tls DIR`` with ``ca.pem`` (the certificate authority every side
trusts) and, on a router, ``router.pem`` + ``router.key`` (its certificate,
whose subject alternative names must hold the address clients connect to).
``deploy/README.md`` shows the openssl commands.
"""

from __future__ import annotations

import os
import re
import secrets
import stat
from pathlib import Path
from typing import Any

from . import keys as K

FIELD, OPERATOR, ROUTER = "field", "operator", "router"
READ_ONLY = ("monitor", "recorder")
SERVICE_USERS = (FIELD, OPERATOR, ROUTER, *READ_ONLY)
DEFAULT_TEAMS = ("blue", "red")
PASSWORD_BYTES = 18  #: random bytes per generated password (24 url-safe characters)
USERS_FILE = "users.txt"  #: the router's dictionary inside a generated credentials folder
TLS_CA, TLS_CERT, TLS_KEY = "ca.pem", "router.pem", "router.key"
_USER = re.compile(r"^[a-z][a-z0-9_]{0,31}$")


class CredentialsError(ValueError):
    """A credentials file or TLS folder that cannot be used; names the file and what is wrong."""


# ---------------------------------------------------------------- credentials


def read_credentials(path: str | Path) -> dict[str, str]:
    """``user -> password`` from a Zenoh dictionary file (``user:password`` lines)."""
    p = Path(path)
    if not p.is_file():
        raise CredentialsError(f"credentials file {p} does not exist")
    mode = p.stat().st_mode
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise CredentialsError(f"credentials file {p} is readable by others (mode {stat.S_IMODE(mode):o}); chmod 600 {p}")
    users: dict[str, str] = {}
    for n, raw in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, password = line.partition(":")
        if not sep or not password:
            raise CredentialsError(f"{p}:{n}: not of the form user:password")
        if not _USER.match(user):
            raise CredentialsError(f"{p}:{n}: user {user!r} is not a user name ([a-z][a-z0-9_]*)")
        if user in users:
            raise CredentialsError(f"{p}:{n}: user {user!r} appears twice")
        users[user] = password
    if not users:
        raise CredentialsError(f"credentials file {p} names no user")
    return users


def pick_user(path: str | Path, user: str | None) -> tuple[str, str]:
    """The ``(user, password)`` a client logs in with: the file's only line, or ``user``'s."""
    users = read_credentials(path)
    if user is None:
        if len(users) > 1:
            raise CredentialsError(f"credentials file {path} names {len(users)} users ({', '.join(users)}); choose one with --user")
        return next(iter(users.items()))
    if user not in users:
        raise CredentialsError(f"credentials file {path} has no user {user!r} (it has {', '.join(users)})")
    return user, users[user]


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.chmod(path, 0o600)  # also when the file existed with another mode


def generate_credentials(folder: str | Path, teams: tuple[str, ...] = DEFAULT_TEAMS) -> Path:
    """Random passwords for every team and service user, written into ``folder`` (mode 0700).

    ``folder/users.txt`` holds every user (the router's dictionary);
    ``folder/<user>.txt`` holds one user's line (what that user's processes get).
    Returns ``folder``.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    os.chmod(out, 0o700)
    users = {u: secrets.token_urlsafe(PASSWORD_BYTES) for u in (*teams, *SERVICE_USERS)}
    for u in teams:
        K.acl_team_publish("*", u)  # a team name must be a valid key segment
    _write_private(out / USERS_FILE, "".join(f"{u}:{pw}\n" for u, pw in users.items()))
    for u, pw in users.items():
        _write_private(out / f"{u}.txt", f"{u}:{pw}\n")
    return out


def user_file(folder: str | Path, user: str) -> Path:
    """One user's credentials file inside a folder made by :func:`generate_credentials`."""
    return Path(folder) / f"{user}.txt"


def teams_of(users: dict[str, str] | list[str]) -> tuple[str, ...]:
    """The team users among ``users`` (every user that is not a service user)."""
    return tuple(u for u in users if u not in SERVICE_USERS)


# ---------------------------------------------------------------- access control


def _rule(rid: str, messages: list[str], flows: list[str], key_exprs: list[str]) -> dict[str, Any]:
    return {"id": rid, "messages": messages, "flows": flows, "permission": "allow", "key_exprs": key_exprs}


_ALL = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
        "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]
_WATCH = ["declare_liveliness_subscriber", "liveliness_query", "liveliness_token"]


#: Zenoh ids of the routers in deploy/: a router that connected to another sees no user name on that
#: link (the listener checks the password, not the connector), so a peer router is known by its id.
DEPLOY_ROUTER_IDS = ("a0a0a0a0", "b0b0b0b0")


def acl_config(field: str = "*", teams: tuple[str, ...] = DEFAULT_TEAMS, router_ids: tuple[str, ...] = ()) -> dict[str, Any]:
    """The router's ``access_control`` block for ``teams`` on ``field`` (``*``: any field).

    Default deny.  A team: put (ingress) only on :func:`keys.acl_team_publish`;
    subscribe (ingress) and receive (egress) only :func:`keys.acl_team_receive`;
    liveliness tokens only its own.  ``field``: its field in full; ``router``:
    everything (and so do the routers of ``router_ids``); ``operator``: read all and every control query; ``monitor`` /
    ``recorder``: read all and ``ctl/stats``.
    """
    rules = [
        _rule("field_all", _ALL, ["ingress", "egress"], K.acl_field_server(field)),
        _rule("router_all", _ALL, ["ingress", "egress"], K.acl_everything()),
        _rule("read_all", ["declare_subscriber"], ["ingress"], K.acl_field_server(field)),
        _rule("receive_all", ["put", "delete"], ["egress"], K.acl_field_server(field)),
        _rule("watch_alive", _WATCH, ["ingress", "egress"], K.acl_alive(field)),
        _rule("ctl_all", ["query"], ["ingress"], K.acl_ctl(field)),
        _rule("ctl_stats", ["query"], ["ingress"], K.acl_ctl(field, "stats")),
        _rule("ctl_replies", ["reply", "declare_queryable"], ["egress"], K.acl_ctl(field)),
        # the demo's lockstep driver answers each tick; the field's subscription to it must reach the client
        _rule("drive", ["put"], ["ingress"], K.acl_driver(field)),
        _rule("drive_listeners", ["declare_subscriber"], ["egress"], K.acl_driver(field)),
        # every node answers team-runtime status on its own info key
        _rule("info_any", ["declare_queryable", "reply"], ["ingress"], K.acl_info(field)),
        _rule("info_ask", ["query"], ["ingress"], K.acl_info(field)),
        _rule("info_replies", ["reply"], ["egress"], K.acl_info(field)),
    ]
    subjects = [{"id": u, "usernames": [u]} for u in (FIELD, ROUTER, OPERATOR)]
    subjects.append({"id": "read_only", "usernames": list(READ_ONLY)})
    if router_ids:
        subjects.append({"id": "router_ids", "zids": list(router_ids)})
    policies = [
        {"id": "field", "rules": ["field_all"], "subjects": [FIELD]},
        {"id": "router", "rules": ["router_all"], "subjects": [ROUTER, *(["router_ids"] if router_ids else [])]},
        {"id": "operator", "rules": ["read_all", "receive_all", "watch_alive", "ctl_all", "ctl_replies", "drive", "drive_listeners",
                                     "info_any", "info_ask", "info_replies"], "subjects": [OPERATOR]},
        {"id": "read_only", "rules": ["read_all", "receive_all", "watch_alive", "ctl_stats", "ctl_replies", "info_any", "info_ask",
                                      "info_replies"], "subjects": ["read_only"]},
    ]
    for t in teams:
        rules += [
            _rule(f"{t}_publish", ["put"], ["ingress"], K.acl_team_publish(field, t)),
            # a client sends only where it learnt of a subscriber: let the field's subscriptions reach it
            _rule(f"{t}_listeners", ["declare_subscriber"], ["egress"], K.acl_team_listeners(field, t)),
            _rule(f"{t}_subscribe", ["declare_subscriber"], ["ingress"], K.acl_team_receive(field, t)),
            _rule(f"{t}_receive", ["put"], ["egress"], K.acl_team_receive(field, t)),
            _rule(f"{t}_alive", ["liveliness_token"], ["ingress"], K.acl_team_alive(field, t)),
            _rule(f"{t}_info", ["declare_queryable", "reply"], ["ingress"], K.acl_info(field, t)),
        ]
        subjects.append({"id": f"team_{t}", "usernames": [t]})
        policies.append({"id": f"team_{t}", "rules": [f"{t}_publish", f"{t}_listeners", f"{t}_subscribe", f"{t}_receive", f"{t}_alive", f"{t}_info"], "subjects": [f"team_{t}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


# ---------------------------------------------------------------- TLS


def tls_files(folder: str | Path, *, router: bool) -> dict[str, str]:
    """The TLS files of a ``--tls`` folder (checked to exist): ``ca`` and, for a router, ``cert``/``key``."""
    d = Path(folder)
    if not d.is_dir():
        raise CredentialsError(f"TLS folder {d} does not exist")
    names = {"ca": TLS_CA} | ({"cert": TLS_CERT, "key": TLS_KEY} if router else {})
    out = {}
    for k, n in names.items():
        f = d / n
        if not f.is_file():
            raise CredentialsError(f"TLS folder {d} has no {n} (see deploy/README.md for the openssl commands)")
        out[k] = str(f.resolve())
    return out
