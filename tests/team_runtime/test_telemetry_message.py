"""Telemetry: the agents' report for monitors round-trips, lives on its own key, and bad values are named."""

from __future__ import annotations

import msgpack
import msgspec
import pytest

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.keys import Keys, is_reliable, parse


def telemetry(**over) -> M.Telemetry:
    """A full telemetry message; keywords replace its fields."""
    msg = M.Telemetry(
        tick=42, sim_time=1.4, team="blue", number=2, model="aibo-ers7", mode="play", behaviour="seek",
        module="seek_ball", case_id=17, distance=0.125,
        contributions=(M.FeatureContribution("ball.u", 0.07), M.FeatureContribution("ball.area", 0.05)),
        casebase_size=230, step_ms_p50=0.9, pose=M.Pose2D(-1.0, 0.5, 0.25), head_pan=0.3, head_nod=0.2,
        ball=M.BallEstimate(0.4, -0.2, 0.1, 0.0, 0.01, 0.002, 0.03, 0.1),
        objects=(M.CameraObject(M.ObjectKind.BALL, 0.45, 0.6, 0.004, False), M.CameraObject(M.ObjectKind.GOAL, 0.99, 0.3, 0.1, True, "goal_yellow")),
    )
    return msgspec.structs.replace(msg, **over)


def test_telemetry_round_trips_with_and_without_a_retrieval():
    for msg in (telemetry(), telemetry(module="", case_id=None, distance=None, contributions=(), ball=None, objects=())):
        wire = codec.encode(msg)
        assert codec.decode(wire, M.Telemetry) == msg
        assert codec.validate(msg) is msg and msgpack.unpackb(wire[2:])[0] == msg.tick


def test_telemetry_is_small():
    # ten reports a second from each robot: a few hundred bytes each
    assert len(codec.encode(telemetry())) < 400


def test_telemetry_key_is_per_robot_and_may_drop():
    k = Keys("f1")
    key = k.telemetry("red", 3)
    assert key == "rc/f1/robot/red/3/telemetry"
    info = parse(key)
    assert (info.kind, info.team, info.number) == ("telemetry", "red", 3)
    assert not is_reliable(info.kind)
    from team_runtime.bus import keyexpr_matches

    assert keyexpr_matches(k.all_telemetry(), key) and not keyexpr_matches(k.all_telemetry(), k.perception("red", 3))


@pytest.mark.parametrize(
    "path,value,field",
    [
        ((10, 0, 1), -0.1, "contributions[0].value"),  # a term of a distance is never negative
        ((8,), -1, "case_id"),
        ((16, 4), -0.1, "ball.cov_xx"),
        ((17, 1, 3), 2.0, "objects[1].area"),
    ],
)
def test_bad_telemetry_names_the_field(path, value, field):
    body = msgpack.unpackb(codec.encode(telemetry())[2:])
    node = body
    for i in path[:-1]:
        node = node[i]
    node[path[-1]] = value
    with pytest.raises(codec.DecodeError) as exc:
        codec.decode(codec.encode(telemetry())[:2] + msgpack.packb(body))
    assert exc.value.message == "Telemetry" and exc.value.field == field
