"""MessagePack codec for :mod:`team_runtime.messages`, validated on decode.

Wire format of one message::

    byte 0     schema version (:data:`SCHEMA_VERSION`)
    byte 1     message type code (:data:`team_runtime.messages.MESSAGE_TYPES`)
    bytes 2..  MessagePack array of the message's fields in declaration order;
               nested messages are arrays too, enums their string value,
               tuples arrays, ``None`` nil, floats float 64.

The messages are ``msgspec.Struct`` types with ``array_like=True``, so msgspec
writes and reads that array directly in C; any MessagePack library reads the
body (``msgpack.unpackb(payload[2:])``).  The bytes are those of the
hand-written codec that this one replaced, but for the ``Clock.agents`` field
that version 2 added and the ``Perception.clock`` field that version 3 added
(``tests/data/codec_golden.json``).

Versions: this build writes version 3 and reads 1, 2 and 3.  Version 2 is
version 3's layout without the trailing ``Perception.clock`` (a version-2
perception decodes with ``clock=None``); version 1 has neither that nor the
trailing ``Clock.agents`` (a version-1 clock decodes with ``agents=()``).  So
recordings made before a version change still replay.

:func:`decode` validates everything it returns: the version and type code,
the top-level array length (a missing or extra field), each field's type,
finiteness of every float and the field's documented range, string lengths
and patterns, enum values, list lengths.  Nested messages follow msgspec's
array rule: extra items are refused, and trailing fields that have a default
(``CameraObject.clipped``/``tag``, ``RobotTruth.penalized``) may be left out by
a sender (this encoder always writes them).  Every failure raises
:class:`DecodeError`, which names the message and the field with today's
reasons ("out of range", "non-finite number", "missing field"...); nothing
else escapes the decoder, whatever the bytes.

Constructing a message validates nothing (messages built inside a process
are trusted); :func:`validate` checks one that a program built, and
``encode(msg, check=True)`` validates before it encodes.
"""

from __future__ import annotations

import math
import re
from typing import Any

import msgspec
from msgspec import inspect as mi

from . import messages as M

SCHEMA_VERSION = 3  #: the version this build writes
#: version -> top-level field count of the messages whose layout differs from this version's (others: as now)
OLDER_LAYOUTS: dict[int, dict[type, int]] = {1: {M.Clock: 4, M.Perception: 11}, 2: {M.Perception: 11}}
READ_VERSIONS = (SCHEMA_VERSION, *OLDER_LAYOUTS)  #: the versions :func:`decode` reads


class DecodeError(ValueError):
    """A payload that is not a valid message.

    ``message`` is the message class name (or ``"?"`` when the header is
    unreadable) and ``field`` the dotted path of the offending field (empty
    for whole-payload problems), ``reason`` what is wrong with it.
    """

    def __init__(self, message: str, field: str, reason: str):
        self.message = message
        self.field = field
        self.reason = reason
        where = f"{message}.{field}" if field else message
        super().__init__(f"{where}: {reason}")


def _enc_hook(obj: Any) -> Any:
    # float and int subclasses (numpy.float64...) are written as the plain
    # number, as the msgpack packer of the replaced codec did
    if isinstance(obj, float):
        return float(obj)
    if isinstance(obj, int):
        return int(obj)
    raise TypeError(f"cannot encode a {type(obj).__name__} in a message")


def _array_header(n: int) -> bytes:
    """The MessagePack array header a minimal encoder writes for ``n`` items."""
    return bytes((0x90 | n,)) if n < 16 else b"\xdc" + n.to_bytes(2, "big")


_encode_body = msgspec.msgpack.Encoder(enc_hook=_enc_hook).encode
_HEADERS = {cls: bytes((SCHEMA_VERSION, code)) for code, cls in M.MESSAGE_TYPES.items()}
_DECODERS: dict[type, Any] = {cls: msgspec.msgpack.Decoder(cls).decode for cls in M.MESSAGE_TYPES.values()}


def _field_count(cls: type, version: int) -> int:
    """How many top-level fields a ``cls`` payload of schema ``version`` has."""
    return OLDER_LAYOUTS.get(version, {}).get(cls, len(cls.__struct_fields__))


def _fast_table() -> dict[bytes, tuple[type, Any]]:
    """The first three bytes of a well-formed payload -> (class, typed decode).

    A fixarray header fixes the field count exactly, so a top-level trailing
    field with a default may not be left out (but for an older version's
    layout, whose missing trailing fields all have defaults); with a 16-bit
    header (Telemetry's 18 fields) msgspec's own check fixes it, as long as
    every field of such a message is required.
    """
    table = {}
    for cls in M.MESSAGE_TYPES.values():
        n = len(cls.__struct_fields__)
        if n >= 16 and any(f.default is not msgspec.NODEFAULT for f in msgspec.structs.fields(cls)):
            raise TypeError(f"{cls.__name__}: a message of 16 or more fields may not have defaults")
        for version in READ_VERSIONS:
            header = bytes((version, _HEADERS[cls][1])) + _array_header(_field_count(cls, version))[:1]
            table[header] = (cls, _DECODERS[cls])
    return table


_FAST = _fast_table()


def encode(msg: Any, *, check: bool = False) -> bytes:
    """Serialize a top-level message to bytes (version byte, type byte, msgpack).

    ``check=True`` first runs :func:`validate` (tests, debugging); the hot
    path encodes what it is given.
    """
    try:
        header = _HEADERS[type(msg)]
    except KeyError:
        raise TypeError(f"not a top-level message: {type(msg).__name__}") from None
    if check:
        validate(msg)
    return header + _encode_body(msg)


def decode(payload: bytes | bytearray | memoryview, expect: type | None = None) -> Any:
    """Parse and validate a payload; raise :class:`DecodeError` on any problem.

    ``expect`` restricts the accepted message class (a perception arriving on a
    command key is an error naming both).
    """
    # fast path: version, type code and array header in one look-up, then msgspec
    entry = _FAST.get(payload[:3]) if type(payload) is bytes else None
    if entry is not None and (expect is None or entry[0] is expect):
        try:
            return entry[1](payload[2:])  # a 300-byte copy is cheaper than a memoryview slice
        except Exception:  # msgspec.DecodeError, ValidationError: explained below
            pass
    return _decode_checked(payload, expect)


def _decode_checked(payload: Any, expect: type | None) -> Any:
    """:func:`decode` one check at a time, raising the :class:`DecodeError` that names the problem."""
    if type(payload) is not bytes:
        try:
            payload = bytes(payload)
        except TypeError:
            raise DecodeError("?", "", f"payload is {type(payload).__name__}, not bytes") from None
    if len(payload) < 2:
        raise DecodeError("?", "", f"payload of {len(payload)} byte(s) is shorter than the 2-byte header")
    if payload[0] not in READ_VERSIONS:
        raise DecodeError("?", "", f"unknown schema version {payload[0]} (this build reads {', '.join(map(str, sorted(READ_VERSIONS)))})")
    cls = M.MESSAGE_TYPES.get(payload[1])
    if cls is None:
        raise DecodeError("?", "", f"unknown message type code {payload[1]}")
    if expect is not None and cls is not expect:
        raise DecodeError(expect.__name__, "", f"got a {cls.__name__} instead")
    return _decode_slow(cls, payload[2:], fields=_field_count(cls, payload[0]))


def validate(msg: Any) -> Any:
    """Check a message that a program built against its schema; return it or raise :class:`DecodeError`.

    The same checks as :func:`decode` (it is a decode of its own encoding),
    for nested messages too (``validate(Pose2D(...))``).
    """
    cls = type(msg)
    if not isinstance(msg, M.Message):
        raise TypeError(f"not a message: {cls.__name__}")
    dec = _DECODERS.get(cls)
    if dec is None:
        dec = _DECODERS[cls] = msgspec.msgpack.Decoder(cls).decode
    body = _encode_body(msg)
    try:
        dec(body)
    except msgspec.ValidationError:
        raise _decode_slow(cls, body, raise_=False) from None
    return msg


# ------------------------------------------------------------ error reports
#
# Only a failed decode comes here: the payload is read again without a
# schema and the field that msgspec's error points at (``$[10][0][1]``) is
# named and explained from the field's type and constraints.


_PATH_RE = re.compile(r" - at `\$((?:\[\d+\])*)`$")
_INFO: dict[type, mi.StructType] = {}


def _info(cls: type) -> mi.StructType:
    info = _INFO.get(cls)
    if info is None:
        info = _INFO[cls] = mi.type_info(cls)
    return info


def _decode_slow(cls: type, body: bytes, raise_: bool = True, fields: int | None = None) -> Any:
    """Decode ``body`` as ``cls`` the careful way; raise (or return) the :class:`DecodeError` that explains a failure.

    ``fields``: the top-level field count that the payload's schema version has (default: this version's).
    """
    name = cls.__name__
    try:
        raw = msgspec.msgpack.decode(body)
    except Exception as exc:
        err = DecodeError(name, "", f"not valid msgpack: {type(exc).__name__}: {exc}")
    else:
        info = _info(cls)
        n = len(info.fields) if fields is None else fields
        if type(raw) is list and len(raw) > n:
            err = DecodeError(name, "", f"{len(raw) - n} unexpected extra field(s)")
        elif type(raw) is not list or len(raw) != n:
            err = _explain(name, info, raw, [], "")
        else:
            try:
                return msgspec.msgpack.decode(body, type=cls)
            except msgspec.ValidationError as exc:
                text = str(exc)
                m = _PATH_RE.search(text)
                idx = [int(i) for i in re.findall(r"\d+", m.group(1))] if m else []
                err = _explain(name, info, raw, idx, _PATH_RE.sub("", text))
            except Exception as exc:  # pragma: no cover - a malformed body that the untyped read accepted
                err = DecodeError(name, "", f"not valid msgpack: {type(exc).__name__}: {exc}")
    if raise_:
        raise err
    return err


def _strip(t: Any, v: Any) -> Any:
    """The type that governs value ``v``: without annotations, the non-None side of an optional."""
    while True:
        if isinstance(t, mi.Metadata):
            t = t.type
        elif isinstance(t, mi.UnionType):
            rest = [x for x in t.types if not isinstance(x, mi.NoneType)]
            if v is None or len(rest) != 1:
                return t
            t = rest[0]
        else:
            return t


def _explain(name: str, info: mi.StructType, raw: Any, idx: list[int], fallback: str) -> DecodeError:
    t, v, path = info, raw, ""
    for i in idx:  # walk msgspec's path through the schema and the raw value
        t = _strip(t, v)
        if type(v) is not list or i >= len(v):
            break
        if isinstance(t, mi.StructType):
            f = t.fields[i]
            path = f"{path}.{f.name}" if path else f.name
            t = f.type
        elif isinstance(t, mi.VarTupleType):
            path = f"{path}[{i}]"
            t = t.item_type
        else:
            break
        v = v[i]
    where, reason = _why(_strip(t, v), v, path)
    return DecodeError(name, where, reason or fallback or "invalid value")


def _kind(v: Any) -> str:
    return type(v).__name__


def _why(t: Any, v: Any, path: str) -> tuple[str, str]:
    """The field path and reason for value ``v`` not being a ``t``, or ``(path, "")`` if no rule applies."""
    if isinstance(t, mi.FloatType):
        if type(v) not in (int, float):
            return path, f"expected a number, got {_kind(v)}"
        if not math.isfinite(v):
            return path, f"non-finite number {v!r}"
        return path, f"{float(v)!r} out of range [{t.ge}, {t.le}]"
    if isinstance(t, mi.IntType):
        if type(v) is not int:
            return path, f"expected an integer, got {_kind(v)}"
        return path, f"{v!r} out of range [{t.ge}, {t.le}]"
    if isinstance(t, mi.BoolType):
        return path, f"expected a boolean, got {_kind(v)}"
    if isinstance(t, mi.StrType):
        if type(v) is not str:
            return path, f"expected a string, got {_kind(v)}"
        if t.max_length is not None and len(v) > t.max_length:
            return path, f"string of {len(v)} characters is longer than {t.max_length}"
        if t.pattern in (M.TEAM_PATTERN, M.TEAM_OR_EMPTY_PATTERN):
            return path, f"{v!r} is not a team name (pattern {t.pattern})"
        return path, f"{v!r} does not match {t.pattern}"
    if isinstance(t, (mi.EnumType, mi.LiteralType)):
        values = sorted(e.value for e in t.cls) if isinstance(t, mi.EnumType) else sorted(t.values)
        return path, f"{v!r} is not one of {values}"
    if isinstance(t, mi.StructType):
        if type(v) is not list:
            return path, f"expected an array, got {_kind(v)}"
        names = [f.name for f in t.fields]
        if len(v) < len(names):
            missing = names[len(v)]
            return (f"{path}.{missing}" if path else missing), "missing field"
        return path, f"{len(v) - len(names)} unexpected extra field(s)"
    if isinstance(t, mi.VarTupleType):
        if type(v) is not list:
            return path, f"expected an array, got {_kind(v)}"
        return path, f"more than {t.max_length} items"
    if isinstance(t, mi.UnionType):  # an optional holding a wrong value: explain against its non-None side
        rest = [x for x in t.types if not isinstance(x, mi.NoneType)]
        if len(rest) == 1 and v is not None:
            return _why(_strip(rest[0], v), v, path)
    return path, ""
