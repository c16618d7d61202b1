"""Codec: every message round-trips; bad payloads raise only DecodeError, naming message and field."""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from msgspec import inspect as mi

from team_runtime import codec
from team_runtime import messages as M

teams = st.from_regex(r"^[a-z][a-z0-9_]{0,15}$", fullmatch=True)


def strategy_for_type(t: mi.Type, name: str) -> st.SearchStrategy:
    """Valid values of one schema type (from ``msgspec.inspect``: ranges, lengths, patterns)."""
    if isinstance(t, mi.Metadata):
        return strategy_for_type(t.type, name)
    if isinstance(t, mi.UnionType):
        return st.one_of(*(strategy_for_type(x, name) for x in t.types))
    if isinstance(t, mi.NoneType):
        return st.none()
    if isinstance(t, mi.FloatType):
        return st.floats(min_value=t.ge, max_value=t.le, allow_nan=False, allow_infinity=False)
    if isinstance(t, mi.IntType):
        return st.integers(min_value=t.ge, max_value=t.le)
    if isinstance(t, mi.BoolType):
        return st.booleans()
    if isinstance(t, mi.StrType):
        if t.pattern is not None:
            assert name == "team", name
            return teams if t.pattern == M.TEAM_PATTERN else st.one_of(st.just(""), teams)
        return st.text(max_size=min(20, t.max_length))
    if isinstance(t, mi.LiteralType):
        return st.sampled_from(sorted(t.values))
    if isinstance(t, mi.EnumType):
        return st.sampled_from(list(t.cls))
    if isinstance(t, mi.StructType):
        return st.builds(t.cls, **{f.name: strategy_for_type(f.type, f.name) for f in t.fields})
    if isinstance(t, mi.VarTupleType):
        return st.lists(strategy_for_type(t.item_type, name), max_size=min(6, t.max_length)).map(tuple)
    raise AssertionError(f"no strategy for {name}: {t}")


def strategy_for(cls: type) -> st.SearchStrategy:
    """A hypothesis strategy drawing valid instances of a message class from its schema."""
    return strategy_for_type(mi.type_info(cls), cls.__name__)


ALL = list(M.MESSAGE_TYPES.values())


@pytest.mark.parametrize("cls", ALL, ids=lambda c: c.__name__)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_every_message_round_trips(cls, data):
    msg = data.draw(strategy_for(cls))
    wire = codec.encode(msg)
    assert wire[0] == codec.SCHEMA_VERSION
    back = codec.decode(wire)
    assert back == msg and type(back) is cls
    # a program-built valid message passes validate; plain msgpack reads the body as an array of the fields
    assert codec.validate(msg) is msg and codec.encode(msg, check=True) == wire
    assert len(msgpack.unpackb(wire[2:])) == len(cls.__struct_fields__)


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=200))
def test_random_bytes_raise_only_decode_error(blob):
    try:
        codec.decode(blob)
    except codec.DecodeError:
        pass


wire_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**63 - 1) | st.floats() | st.text(max_size=8) | st.binary(max_size=8),
    lambda inner: st.lists(inner, max_size=12) | st.dictionaries(st.text(max_size=5), inner, max_size=5),
    max_leaves=40,
)


@settings(max_examples=400, deadline=None)
@given(code=st.sampled_from(sorted(M.MESSAGE_TYPES)), body=wire_values)
def test_wrong_typed_bodies_raise_only_decode_error(code, body):
    payload = bytes((codec.SCHEMA_VERSION, code)) + msgpack.packb(body, use_bin_type=True)
    try:
        codec.decode(payload)
    except codec.DecodeError as exc:
        assert exc.message == M.MESSAGE_TYPES[code].__name__


def _perception(**over):
    base = {
        "tick": 3, "sim_time": 0.1, "team": "blue", "number": 2, "head_pan": 0.0, "head_nod": 0.3,
        "odom_dx": 0.0, "odom_dy": 0.0, "odom_dtheta": 0.0, "pose": M.Pose2D(0.0, 0.0, 0.0),
        "objects": (M.CameraObject(M.ObjectKind.BALL, 0.5, 0.5, 0.01),),
    }
    base.update(over)
    return M.Perception(**base)


def _mutate(msg, path, value):
    body = msgpack.unpackb(codec.encode(msg)[2:])
    node = body
    for i in path[:-1]:
        node = node[i]
    if value is _DELETE:
        del node[path[-1]]
    elif path[-1] == len(node):  # one past the end: an extra item
        node.append(value)
    else:
        node[path[-1]] = value
    return codec.encode(msg)[:2] + msgpack.packb(body)


_DELETE = object()


@pytest.mark.parametrize(
    "path,value,field,words",
    [
        ((1,), "soon", "sim_time", "expected a number"),
        ((3,), 99, "number", "out of range"),
        ((9, 2), math.nan, "pose.theta", "non-finite"),
        ((9, 0), math.inf, "pose.x", "non-finite"),
        ((10, 0, 1), 1.5, "objects[0].u", "out of range"),
        ((10, 0, 0), "cat", "objects[0].kind", "not one of"),
        ((10, 0, 4), 1, "objects[0].clipped", "boolean"),
        ((2,), "Blue Team", "team", "team name"),
        ((11,), _DELETE, "clock", "missing field"),
        ((11,), [3, 0.1, "playing", "yes", []], "clock.lockstep", "boolean"),
        ((11,), [3, math.nan, "playing", True, []], "clock.sim_time", "non-finite"),
    ],
)
def test_decode_errors_name_message_and_field(path, value, field, words):
    with pytest.raises(codec.DecodeError) as err:
        codec.decode(_mutate(_perception(), path, value))
    assert err.value.message == "Perception"
    assert err.value.field == field
    assert words in str(err.value)


def test_header_errors():
    good = codec.encode(_perception())
    with pytest.raises(codec.DecodeError, match="unknown schema version 9"):
        codec.decode(b"\x09" + good[1:])
    with pytest.raises(codec.DecodeError, match="unknown message type code 200"):
        codec.decode(good[:1] + b"\xc8" + good[2:])
    with pytest.raises(codec.DecodeError, match="shorter than"):
        codec.decode(b"\x01")
    with pytest.raises(codec.DecodeError, match="got a Perception instead") as err:
        codec.decode(good, expect=M.Command)
    assert err.value.message == "Command"


def test_out_of_range_command_rejected():
    cmd = M.Command(tick=1, team="red", number=1, forward=0.1, strafe=0.0, turn=0.0, head_pan=0.0, head_nod=0.0)
    body = msgpack.unpackb(codec.encode(cmd)[2:])
    body[3] = 1e6  # forward, m/s
    with pytest.raises(codec.DecodeError, match=r"Command\.forward: .*out of range"):
        codec.decode(codec.encode(cmd)[:2] + msgpack.packb(body))


def test_ints_accepted_for_floats_and_converted():
    cmd = M.Command(tick=1, team="red", number=1, forward=0.1, strafe=0.0, turn=0.0, head_pan=0.0, head_nod=0.0)
    body = msgpack.unpackb(codec.encode(cmd)[2:])
    body[4] = 0  # strafe as a msgpack int
    back = codec.decode(codec.encode(cmd)[:2] + msgpack.packb(body))
    assert back.strafe == 0.0 and type(back.strafe) is float


def test_encode_refuses_non_messages():
    with pytest.raises(TypeError):
        codec.encode(M.Pose2D(0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    "msg,path,value,field,words",
    [
        (M.RefereeEvent(tick=1, sim_time=0.0, kind="goal", state=M.GameState.PLAYING), (2,), "cat", "kind", "not one of"),
        (M.RefereeEvent(tick=1, sim_time=0.0, kind="goal", state=M.GameState.PLAYING), (5,), "x" * 513, "detail", "longer than 512"),
        (M.RefereeEvent(tick=1, sim_time=0.0, kind="goal", state=M.GameState.PLAYING), (4,), "Red", "team", "team name"),
        (_perception(), (12,), 0, "", "1 unexpected extra field"),
        (_perception(), (10, 0, 6), 0, "objects[0]", "1 unexpected extra field"),
        (_perception(), (10,), [[ "ball", 0.5, 0.5, 0.01, False, ""]] * 65, "objects", "more than 64 items"),
        (_perception(), (10, 0, 5), "t" * 65, "objects[0].tag", "longer than 64"),
        (_perception(), (9,), None, "pose", "expected an array, got NoneType"),
        (_perception(), (0,), 1.0, "tick", "expected an integer, got float"),
        (_perception(), (3,), True, "number", "expected an integer, got bool"),
    ],
)
def test_more_decode_errors_name_the_field(msg, path, value, field, words):
    with pytest.raises(codec.DecodeError) as err:
        codec.decode(_mutate(msg, path, value))
    assert err.value.message == type(msg).__name__
    assert err.value.field == field
    assert words in err.value.reason


def test_empty_team_is_allowed_only_where_no_team_is_a_meaning():
    ev = M.RefereeEvent(tick=1, sim_time=0.0, kind="state", state=M.GameState.READY, team="")
    assert codec.decode(codec.encode(ev)) == ev
    with pytest.raises(codec.DecodeError, match=r"Perception\.team: '' is not a team name"):
        codec.decode(codec.encode(_perception(team="")))


def test_constructing_does_not_validate_but_validate_and_check_do():
    bad = _perception(pose=M.Pose2D(0.0, math.nan, 0.0))  # built inside a process: trusted, not checked
    with pytest.raises(codec.DecodeError) as err:
        codec.validate(bad)
    assert (err.value.message, err.value.field) == ("Perception", "pose.y") and "non-finite" in err.value.reason
    with pytest.raises(codec.DecodeError, match=r"Perception\.pose\.y: non-finite"):
        codec.encode(bad, check=True)
    with pytest.raises(codec.DecodeError, match=r"Perception\.pose\.y: non-finite"):
        codec.decode(codec.encode(bad))  # the receiver refuses what the hot path sent unchecked
    with pytest.raises(codec.DecodeError, match=r"Pose2D\.x: .*out of range"):
        codec.validate(M.Pose2D(99.0, 0.0, 0.0))  # nested messages too
    with pytest.raises(TypeError):
        codec.validate((1, 2, 3))


def test_any_msgpack_array_header_is_read():
    # msgpack writers may use a 16-bit array header where a fixarray would do
    msg = _perception()
    wire = codec.encode(msg)
    assert wire[2] == 0x90 | 12
    assert codec.decode(wire[:2] + b"\xdc\x00\x0c" + wire[3:]) == msg
    with pytest.raises(codec.DecodeError, match="Perception.clock: missing field"):
        codec.decode(wire[:2] + b"\xdc\x00\x0b" + msgpack.packb(msgpack.unpackb(wire[2:])[:11])[1:])


def test_nested_trailing_defaults_may_be_left_out_by_a_sender():
    # msgspec's array rule for nested messages: a CameraObject of 4 items gets clipped=False, tag=""
    body = msgpack.unpackb(codec.encode(_perception())[2:])
    body[10][0] = body[10][0][:4]
    back = codec.decode(codec.encode(_perception())[:2] + msgpack.packb(body))
    assert back.objects[0] == M.CameraObject(M.ObjectKind.BALL, 0.5, 0.5, 0.01, False, "")
    body[10][0] = body[10][0][:3]
    with pytest.raises(codec.DecodeError, match=r"Perception\.objects\[0\]\.area: missing field"):
        codec.decode(codec.encode(_perception())[:2] + msgpack.packb(body))


def test_numpy_floats_encode_as_plain_floats():
    import numpy as np

    msg = _perception(head_nod=np.float64(0.25))
    assert codec.encode(msg) == codec.encode(_perception(head_nod=0.25))
    with pytest.raises(TypeError):
        codec.encode(_perception(number=np.int64(2)))


def test_messages_are_immutable_values():
    import msgspec

    p = _perception()
    with pytest.raises(AttributeError):
        p.tick = 4
    q = msgspec.structs.replace(p, tick=4)
    assert q.tick == 4 and p.tick == 3 and q != p and hash(p) == hash(_perception())
