"""The wire bytes stay those of tests/data/codec_golden.json, and any msgpack client reads them."""

from __future__ import annotations

import json
from enum import Enum

import msgpack
import msgspec
import pytest

from team_runtime import codec
from team_runtime import messages as M

from codec_samples import GOLDEN, samples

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


#: the bytes of each older schema version (written by the build of that version), still read
OLD_GOLD = {v: json.loads((GOLDEN.parent / f"codec_golden_v{v}.json").read_text()) for v in (1, 2)}


@pytest.mark.parametrize("version,row", [(v, r) for v, g in OLD_GOLD.items() for r in g["samples"]],
                         ids=[f"v{v}-{r['name']}" for v, g in OLD_GOLD.items() for r in g["samples"]])
def test_older_payloads_still_decode_to_the_same_messages(version, row):
    """Recordings made before a version change replay: an older sample decodes to today's message.

    Its body is today's without the trailing fields added since (``codec.OLDER_LAYOUTS``: a version-1
    clock has no ``agents``, a version-1 or -2 perception no ``clock``), which decode to their defaults.
    """
    assert OLD_GOLD[version]["schema_version"] == version
    old = bytes.fromhex(row["hex"])
    msg = dict(SAMPLES)[row["name"]]
    assert codec.decode(old) == msg and codec.decode(old, type(msg)) == msg
    body = msgpack.unpackb(codec.encode(msg)[2:])
    fields = msgspec.structs.fields(type(msg))
    n = codec.OLDER_LAYOUTS.get(version, {}).get(type(msg), len(fields))
    assert msgpack.packb(body[:n]) == old[2:]
    assert body[n:] == [positional(f.default) for f in fields[n:]]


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
