"""The wire bytes stay those of tests/data/codec_golden.json, and any msgpack client reads them."""

from __future__ import annotations

import json
from enum import Enum

import msgpack
import pytest
from codec_samples import GOLDEN, samples

from team_runtime import codec
from team_runtime import messages as M

GOLD = json.loads(GOLDEN.read_text())
BY_NAME = {row["name"]: row for row in GOLD["samples"]}
SAMPLES = samples()


def positional(obj):
    """A message as the plain msgpack values it stands for: arrays of fields in order, enum values."""
    if isinstance(obj, M.Message):
        return [positional(getattr(obj, n)) for n in obj.__struct_fields__]
    if isinstance(obj, Enum):
        return obj.value
    if isinstance(obj, tuple):
        return [positional(x) for x in obj]
    return obj


def test_golden_file_covers_every_message_type_and_every_sample():
    assert GOLD["schema_version"] == codec.SCHEMA_VERSION
    names = [name for name, _ in SAMPLES]
    assert len(set(names)) == len(names) == len(GOLD["samples"])
    assert sorted(BY_NAME) == sorted(names)
    counts = {cls.__name__: 0 for cls in M.MESSAGE_TYPES.values()}
    for row in GOLD["samples"]:
        counts[row["type"]] += 1
    assert min(counts.values()) >= 3, counts


@pytest.mark.parametrize("name,msg", SAMPLES, ids=[n for n, _ in SAMPLES])
def test_encode_gives_the_golden_bytes_and_decode_gives_the_message(name, msg):
    gold = bytes.fromhex(BY_NAME[name]["hex"])
    assert codec.encode(msg) == gold
    back = codec.decode(gold)
    assert type(back) is type(msg) and back == msg
    assert codec.decode(gold, type(msg)) == msg


@pytest.mark.parametrize("name,msg", SAMPLES, ids=[n for n, _ in SAMPLES])
def test_plain_msgpack_decodes_every_message(name, msg):
    gold = bytes.fromhex(BY_NAME[name]["hex"])
    assert gold[0] == codec.SCHEMA_VERSION
    assert M.MESSAGE_TYPES[gold[1]] is type(msg)
    body = msgpack.unpackb(gold[2:], raw=False)
    assert body == positional(msg)


GOLD_V1 = json.loads((GOLDEN.parent / "codec_golden_v1.json").read_text())


@pytest.mark.parametrize("row", GOLD_V1["samples"], ids=[r["name"] for r in GOLD_V1["samples"]])
def test_version_1_payloads_still_decode_to_the_same_messages(row):
    """Recordings made before version 2 replay: every version-1 sample decodes, a clock with no agents."""
    assert GOLD_V1["schema_version"] == 1
    old = bytes.fromhex(row["hex"])
    msg = dict(SAMPLES)[row["name"]]
    assert codec.decode(old) == codec.decode(codec.encode(msg))
    if isinstance(msg, (M.Clock, M.Perception)):  # the two layouts that changed since
        assert codec.encode(msg)[2:] != old[2:]
        assert msg.agents == () if isinstance(msg, M.Clock) else msg.clock is None
    else:
        assert codec.encode(msg)[2:] == old[2:]


GOLD_V2 = json.loads((GOLDEN.parent / "codec_golden_v2.json").read_text())


@pytest.mark.parametrize("row", GOLD_V2["samples"], ids=[r["name"] for r in GOLD_V2["samples"]])
def test_version_2_payloads_still_decode_to_the_same_messages(row):
    """Recordings made before version 3 replay: every version-2 sample decodes, a perception with no clock."""
    assert GOLD_V2["schema_version"] == 2
    old = bytes.fromhex(row["hex"])
    msg = dict(SAMPLES)[row["name"]]
    assert codec.decode(old) == msg
    assert codec.decode(old, type(msg)) == msg
    if isinstance(msg, M.Perception):  # the one layout that changed: a trailing nil for the clock
        assert msg.clock is None
        body = msgpack.unpackb(codec.encode(msg)[2:])
        assert body[-1] is None and msgpack.packb(body[:-1]) == old[2:]
    else:
        assert codec.encode(msg)[2:] == old[2:]


def test_a_perception_must_have_the_field_count_of_its_version():
    v3 = codec.encode(dict(SAMPLES)["perception_with_clock"])
    body = msgpack.unpackb(v3[2:])
    with pytest.raises(codec.DecodeError, match=r"Perception\.clock: missing field"):
        codec.decode(v3[:2] + msgpack.packb(body[:-1]))
    with pytest.raises(codec.DecodeError, match="1 unexpected extra field"):
        codec.decode(bytes((2,)) + v3[1:])
    bad_clock = body[:-1] + [[body[-1][0], -1.0, *body[-1][2:]]]
    with pytest.raises(codec.DecodeError, match=r"Perception\.clock\.sim_time"):
        codec.decode(v3[:2] + msgpack.packb(bad_clock))


def test_a_clock_must_have_the_field_count_of_its_version():
    v3 = codec.encode(M.Clock(1, 0.0, M.GameState.PLAYING, True))
    body = msgpack.unpackb(v3[2:])
    v3_short = v3[:2] + msgpack.packb(body[:4])
    with pytest.raises(codec.DecodeError, match=r"Clock\.agents: missing field"):
        codec.decode(v3_short)
    v1_long = bytes((1,)) + v3[1:]
    with pytest.raises(codec.DecodeError, match="1 unexpected extra field"):
        codec.decode(v1_long)
    with pytest.raises(codec.DecodeError, match=r"unknown schema version 4 \(this build reads 1, 2, 3\)"):
        codec.decode(bytes((4,)) + v3[1:])
