"""Zenoh key expressions, built and parsed in this one place.

Layout (docs/design.md, "Keys")::

    rc/<field>/clock                              Clock          reliable
    rc/<field>/truth                              Truth          may drop
    rc/<field>/referee                            RefereeEvent   reliable
    rc/<field>/robot/<team>/<n>/perception        Perception     may drop in realtime
    rc/<field>/robot/<team>/<n>/cmd               Command        reliable
    rc/<field>/robot/<team>/<n>/telemetry         Telemetry      may drop
    rc/<field>/team/<team>/<n>/world              TeamWorld      reliable
    rc/<field>/driver/<name>                      DriverStep (JSON)  reliable
    rc/<field>/ctl/<name>                         queryables (reset, pause, step, stats)
    rc/<field>/alive/<role>/<id...>               liveliness tokens
    rc/<field>/info/<role>/<id...>                queryable: the node's JSON info (pid, host, model, ...)

"Reliable" keys are published with congestion control BLOCK: a lockstep run
must never lose a clock tick or a command.  The others use DROP: a newer
truth, perception or team-world message supersedes an old one, and a slow
monitor must not stall the field.  (In lockstep mode the field server sends
perceptions and truth with BLOCK too, because the agents and a driver answer
them.)  Team-world messages are BLOCK: a mate's message of tick k must reach
the other agents before the field's perception of tick k + 1 (the agent sends
it before its command; docs/design.md "Determinism contract").
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "rc"
_SEGMENT = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")
_TEAM = re.compile(r"^[a-z][a-z0-9_]{0,15}$")

#: Keys whose messages must not be dropped (congestion control BLOCK).
RELIABLE_KINDS = frozenset({"clock", "cmd", "referee", "driver", "world"})


class KeyExprError(ValueError):
    """A key expression or one of its segments is malformed."""


def _seg(name: str, value: str) -> str:
    if not isinstance(value, str) or not _SEGMENT.match(value):
        raise KeyExprError(f"{name} {value!r} is not a valid key segment ([A-Za-z0-9_-], 1..64 chars)")
    return value


def _team(team: str) -> str:
    if not isinstance(team, str) or not _TEAM.match(team):
        raise KeyExprError(f"team {team!r} is not a team name ([a-z][a-z0-9_]*, up to 16 chars)")
    return team


def _number(n: int) -> str:
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 99:
        raise KeyExprError(f"robot number {n!r} must be an integer 1..99")
    return str(n)


@dataclass(frozen=True)
class KeyInfo:
    """A parsed key: ``kind`` is clock, truth, referee, perception, cmd, telemetry, world, ctl or alive."""

    field: str
    kind: str
    team: str | None = None
    number: int | None = None
    rest: tuple[str, ...] = ()


class Keys:
    """Key expressions of one field instance (the ``<field>`` segment)."""

    def __init__(self, field: str):
        self.field = _seg("field", field)
        self._base = f"{ROOT}/{self.field}"

    # single keys
    def clock(self) -> str:
        return f"{self._base}/clock"

    def truth(self) -> str:
        return f"{self._base}/truth"

    def referee(self) -> str:
        return f"{self._base}/referee"

    def perception(self, team: str, number: int) -> str:
        return f"{self._base}/robot/{_team(team)}/{_number(number)}/perception"

    def command(self, team: str, number: int) -> str:
        return f"{self._base}/robot/{_team(team)}/{_number(number)}/cmd"

    def telemetry(self, team: str, number: int) -> str:
        """A robot agent's :class:`~team_runtime.messages.Telemetry` for monitors."""
        return f"{self._base}/robot/{_team(team)}/{_number(number)}/telemetry"

    def team_world(self, team: str, number: int) -> str:
        return f"{self._base}/team/{_team(team)}/{_number(number)}/world"

    def driver(self, name: str) -> str:
        """A lockstep driver's per-tick answer (step, reset or end), see ``field_server.process``."""
        return f"{self._base}/driver/{_seg('driver name', name)}"

    def ctl(self, name: str) -> str:
        return f"{self._base}/ctl/{_seg('ctl name', name)}"

    def alive(self, role: str, *ids: str) -> str:
        parts = [_seg("role", role)] + [_seg("id", str(i)) for i in ids]
        return f"{self._base}/alive/" + "/".join(parts)

    def info(self, role: str, *ids: str) -> str:
        """Queryable of a node's JSON info (``team-runtime status``), next to its liveliness token."""
        parts = [_seg("role", role)] + [_seg("id", str(i)) for i in ids]
        return f"{self._base}/info/" + "/".join(parts)

    def ping(self, leaf: str) -> str:
        """Keys of the ``team-runtime ping`` smoke test (``req`` and ``rep``)."""
        return f"{self._base}/ping/{_seg('ping leaf', leaf)}"

    # wildcards
    def all_commands(self) -> str:
        return f"{self._base}/robot/*/*/cmd"

    def all_perceptions(self) -> str:
        return f"{self._base}/robot/*/*/perception"

    def all_telemetry(self) -> str:
        return f"{self._base}/robot/*/*/telemetry"

    def team_worlds(self, team: str) -> str:
        return f"{self._base}/team/{_team(team)}/*/world"

    def field_stream(self) -> str:
        """The field server's own one-level keys (clock, truth, referee) in one expression: one subscriber sees
        them in the order they were published."""
        return f"{self._base}/*"

    def all_alive(self, role: str | None = None) -> str:
        return f"{self._base}/alive/{_seg('role', role)}/**" if role else f"{self._base}/alive/**"

    def all_info(self) -> str:
        return f"{self._base}/info/**"

    def everything(self) -> str:
        """Every key of this field (what ``team-runtime record`` subscribes to)."""
        return f"{self._base}/**"

    def all_ctl(self) -> str:
        return f"{self._base}/ctl/**"

    def agent_alive(self, team: str, number: int) -> str:
        """Liveliness token of a robot agent: the field server registers it for lockstep."""
        return self.alive("agent", _team(team), _number(number))


def parse(key: str) -> KeyInfo:
    """Parse a concrete key into its parts; raise :class:`KeyExprError` if it is not one of ours."""
    parts = str(key).split("/")
    if len(parts) < 3 or parts[0] != ROOT:
        raise KeyExprError(f"{key!r} is not under {ROOT}/<field>/")
    field = _seg("field", parts[1])
    kind, rest = parts[2], parts[3:]
    if kind in ("clock", "truth", "referee") and not rest:
        return KeyInfo(field, kind)
    if kind in ("robot", "team") and len(rest) == 3:
        team, num, leaf = rest
        _team(team)
        if not num.isdigit():
            raise KeyExprError(f"{key!r}: robot number {num!r} is not a number")
        expected = {"robot": ("perception", "cmd", "telemetry"), "team": ("world",)}[kind]
        if leaf not in expected:
            raise KeyExprError(f"{key!r}: unknown leaf {leaf!r} (expected {'/'.join(expected)})")
        return KeyInfo(field, leaf, team, int(num))
    if kind == "driver" and len(rest) == 1:
        return KeyInfo(field, "driver", rest=(_seg("driver name", rest[0]),))
    if kind == "ping" and len(rest) == 1:
        return KeyInfo(field, "ping", rest=tuple(rest))
    if kind == "ctl" and len(rest) >= 1:
        return KeyInfo(field, "ctl", rest=tuple(rest))
    if kind == "info" and len(rest) >= 1:
        return KeyInfo(field, "info", rest=tuple(rest))
    if kind == "alive" and len(rest) >= 1:
        if rest[0] == "agent" and len(rest) == 3 and rest[2].isdigit():
            return KeyInfo(field, "alive", rest[1], int(rest[2]), tuple(rest))
        return KeyInfo(field, "alive", rest=tuple(rest))
    raise KeyExprError(f"{key!r} is not a known key layout")


def every_field_server_alive() -> str:
    """The field servers' liveliness tokens of every field (which fields does this router know?)."""
    return f"{ROOT}/*/alive/field/**"


def every_agent_alive() -> str:
    """The agents' liveliness tokens of every field (agents started with another field name)."""
    return f"{ROOT}/*/alive/agent/**"


def any_field_alive() -> str:
    """Liveliness tokens of every field (``team-runtime status`` without ``--field``)."""
    return f"{ROOT}/*/alive/**"


def any_field_info() -> str:
    return f"{ROOT}/*/info/**"


def with_field(key: str, field: str) -> str:
    """``key`` with its ``<field>`` segment replaced (``team-runtime replay --field``)."""
    parts = str(key).split("/")
    if len(parts) < 3 or parts[0] != ROOT:
        raise KeyExprError(f"{key!r} is not under {ROOT}/<field>/")
    parts[1] = _seg("field", field)
    return "/".join(parts)


def is_reliable(kind: str) -> bool:
    """True for the kinds published with congestion control BLOCK."""
    return kind in RELIABLE_KINDS


# ---------------------------------------------------------------- access control
#
# Key expressions of the router's access-control list (see team_runtime.security).
# ``field`` may be ``*`` (any field: the static configs in deploy/), ``team`` a team name.


def _acl_field(field: str) -> str:
    return "*" if field == "*" else _seg("field", field)


def acl_team_publish(field: str, team: str) -> list[str]:
    """What a team's agents may publish: their own robots' commands and their own team-world messages."""
    b = f"{ROOT}/{_acl_field(field)}"
    return [f"{b}/robot/{_team(team)}/*/cmd", f"{b}/team/{team}/*/world"]


def acl_team_listeners(field: str, team: str) -> list[str]:
    """Subscriptions a team's agents may learn of (a Zenoh client sends only where a subscriber is):
    the field server's subscription to every command, their own team world."""
    b = f"{ROOT}/{_acl_field(field)}"
    return [f"{b}/robot/*/*/cmd", f"{b}/team/{_team(team)}/*/world"]


def acl_team_receive(field: str, team: str) -> list[str]:
    """What a team's agents may subscribe to: their own perceptions and team world, the clock and the referee."""
    b = f"{ROOT}/{_acl_field(field)}"
    return [f"{b}/robot/{_team(team)}/*/perception", f"{b}/team/{team}/*/world", f"{b}/clock", f"{b}/referee"]


def acl_team_alive(field: str, team: str) -> list[str]:
    """The liveliness tokens a team's agents may declare (``alive/agent/<team>/<n>``)."""
    return [f"{ROOT}/{_acl_field(field)}/alive/agent/{_team(team)}/*"]


def acl_driver(field: str) -> list[str]:
    """A lockstep driver's answers (``team-runtime demo``, the operator's)."""
    return [f"{ROOT}/{_acl_field(field)}/driver/*"]


def acl_info(field: str, team: str | None = None) -> list[str]:
    """The node-info queryables ``team-runtime status`` asks: every node's, or one team's agents'."""
    b = f"{ROOT}/{_acl_field(field)}/info"
    return [f"{b}/agent/{_team(team)}/*"] if team else [f"{b}/**"]


def acl_field_server(field: str) -> list[str]:
    """Everything of one field: the field server's (and a router's) own scope."""
    return [f"{ROOT}/{_acl_field(field)}/**"]


def acl_everything() -> list[str]:
    """Every key: router-to-router links."""
    return ["**"]


def acl_alive(field: str) -> list[str]:
    return [f"{ROOT}/{_acl_field(field)}/alive/**"]


def acl_ctl(field: str, name: str | None = None) -> list[str]:
    """The control queryables: all of them, or one (``stats`` for a read-only user)."""
    b = f"{ROOT}/{_acl_field(field)}/ctl"
    return [f"{b}/{_seg('ctl name', name)}" if name else f"{b}/**"]
