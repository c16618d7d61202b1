"""MessagePack codec for :mod:`team_runtime.messages`, with validation.

Wire format of one message::

    byte 0     schema version (:data:`SCHEMA_VERSION`)
    byte 1     message type code (:data:`team_runtime.messages.MESSAGE_TYPES`)
    bytes 2..  msgpack array of the dataclass fields in declaration order;
               nested dataclasses are arrays too, enums their string value,
               tuples arrays, ``None`` nil.

Positional arrays keep a perception with five objects at about 150 bytes and
the round trip within the 20 µs budget (``bench/codec.py``).

:func:`decode` validates everything it returns: the version and type code,
the array length (missing or extra fields), each field's type, finiteness of
every float and the field's documented range.  Every failure raises
:class:`DecodeError`, which names the message and the field; nothing else
escapes the decoder, whatever the bytes.
"""

from __future__ import annotations

import dataclasses
import re
from enum import Enum
from typing import Any, Callable

import msgpack

from . import messages as M

SCHEMA_VERSION = 1

_TEAM_RE = re.compile(r"^[a-z][a-z0-9_]{0,15}$")
_TEAM_OR_EMPTY_RE = re.compile(r"^(?:[a-z][a-z0-9_]{0,15})?$")
_TAG_MAX = 64
_DETAIL_MAX = 512


class DecodeError(ValueError):
    """A payload that is not a valid message.

    ``message`` is the message class name (or ``"?"`` when the header is
    unreadable) and ``field`` the dotted path of the offending field (empty
    for whole-payload problems).
    """

    def __init__(self, message: str, field: str, reason: str):
        self.message = message
        self.field = field
        self.reason = reason
        where = f"{message}.{field}" if field else message
        super().__init__(f"{where}: {reason}")


class _Bad(Exception):
    """Internal: a field check failed; carries the field path and reason."""

    def __init__(self, path: str, reason: str):
        self.path = path
        self.reason = reason


_Check = Callable[[Any], Any]


def _float_check(name: str, lo: float, hi: float) -> _Check:
    def check(v: Any) -> float:
        t = type(v)
        if t is not float:
            if t is int:
                v = float(v)
            else:
                raise _Bad(name, f"expected a number, got {t.__name__}")
        if v - v != 0.0:  # NaN or infinity
            raise _Bad(name, f"non-finite number {v!r}")
        if v < lo or v > hi:
            raise _Bad(name, f"{v!r} out of range [{lo}, {hi}]")
        return v

    return check


def _int_check(name: str, lo: int, hi: int) -> _Check:
    def check(v: Any) -> int:
        if type(v) is not int:
            raise _Bad(name, f"expected an integer, got {type(v).__name__}")
        if v < lo or v > hi:
            raise _Bad(name, f"{v!r} out of range [{lo}, {hi}]")
        return v

    return check


def _bool_check(name: str) -> _Check:
    def check(v: Any) -> bool:
        if type(v) is not bool:
            raise _Bad(name, f"expected a boolean, got {type(v).__name__}")
        return v

    return check


def _str_check(name: str, max_len: int, pattern: re.Pattern | None = None) -> _Check:
    def check(v: Any) -> str:
        if type(v) is not str:
            raise _Bad(name, f"expected a string, got {type(v).__name__}")
        if len(v) > max_len:
            raise _Bad(name, f"string longer than {max_len}")
        if pattern is not None and not pattern.match(v):
            raise _Bad(name, f"{v!r} does not match {pattern.pattern}")
        return v

    return check


def _enum_check(name: str, enum: type[Enum]) -> _Check:
    table = {e.value: e for e in enum}

    def check(v: Any) -> Enum:
        try:
            return table[v]
        except (KeyError, TypeError):
            raise _Bad(name, f"{v!r} is not one of {sorted(table)}") from None

    return check


def _optional(inner: _Check) -> _Check:
    def check(v: Any) -> Any:
        return None if v is None else inner(v)

    return check


def _tuple_of(name: str, inner: _Check, max_len: int) -> _Check:
    def check(v: Any) -> tuple:
        if type(v) is not list:
            raise _Bad(name, f"expected an array, got {type(v).__name__}")
        if len(v) > max_len:
            raise _Bad(name, f"more than {max_len} items")
        out = []
        for i, item in enumerate(v):
            try:
                out.append(inner(item))
            except _Bad as bad:
                raise _Bad(f"{name}[{i}].{bad.path}" if bad.path else f"{name}[{i}]", bad.reason) from None
        return tuple(out)

    return check


def _struct_check(name: str, cls: type) -> _Check:
    spec = _spec(cls)
    n = len(spec)
    names = [s[0] for s in spec]
    checks = [s[1] for s in spec]
    new = object.__new__
    setattr_ = object.__setattr__

    def check(v: Any) -> Any:
        if type(v) is not list:
            raise _Bad(name, f"expected an array, got {type(v).__name__}")
        if len(v) != n:
            if len(v) < n:
                raise _Bad(f"{name}.{names[len(v)]}" if name else names[len(v)], "missing field")
            raise _Bad(name, f"{len(v) - n} unexpected extra field(s)")
        obj = new(cls)
        try:
            for fname, chk, item in zip(names, checks, v):
                setattr_(obj, fname, chk(item))
        except _Bad as bad:
            raise _Bad(f"{name}.{bad.path}" if name else bad.path, bad.reason) from None
        return obj

    return check


_SPECS: dict[type, list[tuple[str, _Check]]] = {}
_STRUCTS = {
    "Pose2D": M.Pose2D,
    "CameraObject": M.CameraObject,
    "BallEstimate": M.BallEstimate,
    "SeenRobot": M.SeenRobot,
    "RobotTruth": M.RobotTruth,
    "FeatureContribution": M.FeatureContribution,
}
_ENUMS = {"GameState": M.GameState, "ObjectKind": M.ObjectKind, "Kick": M.Kick}


def _field_check(cls: type, f: dataclasses.Field) -> _Check:
    ann = f.type if isinstance(f.type, str) else f.type.__name__
    name = f.name
    optional = ann.endswith(" | None")
    base = ann.removesuffix(" | None")
    rng = f.metadata.get("range")
    if base == "float":
        chk = _float_check("", *rng)
    elif base == "int":
        chk = _int_check("", *rng)
    elif base == "bool":
        chk = _bool_check("")
    elif base == "str":
        if name == "team" and cls is M.RefereeEvent:
            chk = _str_check("", 16, _TEAM_OR_EMPTY_RE)
        elif name == "team":
            chk = _str_check("", 16, _TEAM_RE)
        elif name in ("kind",) and cls is M.RefereeEvent:
            kinds = M.REFEREE_KINDS

            def chk(v: Any, _k=kinds) -> str:
                if type(v) is not str or v not in _k:
                    raise _Bad("", f"{v!r} is not one of {sorted(_k)}")
                return v
        else:
            chk = _str_check("", _DETAIL_MAX if name == "detail" else _TAG_MAX)
    elif base in _ENUMS:
        chk = _enum_check("", _ENUMS[base])
    elif base in _STRUCTS:
        chk = _struct_check("", _STRUCTS[base])
    elif base.startswith("tuple[") and base.endswith(", ...]"):
        inner = base[len("tuple[") : -len(", ...]")]
        chk = _tuple_of("", _struct_check("", _STRUCTS[inner]), f.metadata["max_len"])
    else:  # pragma: no cover - a schema author's mistake, caught by the tests
        raise TypeError(f"codec cannot handle {cls.__name__}.{name}: {ann}")
    if optional:
        chk = _optional(chk)
    return _named(name, chk)


def _named(name: str, chk: _Check) -> _Check:
    """Prefix a check's failure path with the field name."""

    def check(v: Any) -> Any:
        try:
            return chk(v)
        except _Bad as bad:
            raise _Bad(f"{name}.{bad.path}" if bad.path else name, bad.reason) from None

    return check


def _spec(cls: type) -> list[tuple[str, _Check]]:
    spec = _SPECS.get(cls)
    if spec is None:
        spec = [(f.name, _field_check(cls, f)) for f in dataclasses.fields(cls)]
        _SPECS[cls] = spec
    return spec


# ---------------------------------------------------------------- encoding
#
# Encoders are generated once per message class from the dataclass fields:
# a generic ``getattr``/``isinstance`` walk costs about 40 µs per perception,
# the generated straight-line code about a tenth of that.


def _wire_expr(cls: type, f: dataclasses.Field, var: str, depth: int) -> str:
    ann = f.type if isinstance(f.type, str) else f.type.__name__
    optional = ann.endswith(" | None")
    base = ann.removesuffix(" | None")
    expr = f"{var}.{f.name}"
    if base in _ENUMS:
        inner = f"{expr}.value"
    elif base in _STRUCTS:
        inner = _struct_expr(_STRUCTS[base], expr, depth + 1)
    elif base.startswith("tuple["):
        item = f"_x{depth}"
        sub = _STRUCTS[base[len("tuple[") : -len(", ...]")]]
        inner = f"[{_struct_expr(sub, item, depth + 1)} for {item} in {expr}]"
    else:
        return expr
    return f"(None if {expr} is None else {inner})" if optional else inner


def _struct_expr(cls: type, var: str, depth: int) -> str:
    parts = [_wire_expr(cls, f, var, depth) for f in dataclasses.fields(cls)]
    return "[" + ", ".join(parts) + "]"


def _make_encoder(cls: type) -> Callable[[Any], list]:
    src = f"def _enc(o):\n    return {_struct_expr(cls, 'o', 0)}\n"
    scope: dict[str, Any] = {}
    exec(compile(src, f"<codec encoder {cls.__name__}>", "exec"), scope)
    return scope["_enc"]


# ---------------------------------------------------------------- decoding
#
# Decoders are generated the same way: straight-line checks per field, the
# closures above (``_struct_check``) stay as the readable reference that the
# tests compare the generated decoders against.


def _bad_type(path: str, what: str, v: Any) -> _Bad:
    return _Bad(path, f"expected {what}, got {type(v).__name__}")


def _bad_len(path: str, names: tuple[str, ...], v: list) -> _Bad:
    if len(v) < len(names):
        missing = names[len(v)]
        return _Bad(f"{path}.{missing}" if path else missing, "missing field")
    return _Bad(path, f"{len(v) - len(names)} unexpected extra field(s)")


def _prefix(path: str, bad: _Bad) -> _Bad:
    return _Bad(f"{path}.{bad.path}" if bad.path else path, bad.reason)


def _bad_value(path: str, what: str, v: Any, lo: Any, hi: Any) -> _Bad:
    if type(v) is not int:
        return _bad_type(path, what, v)
    return _Bad(path, f"{v!r} out of range [{lo}, {hi}]")


def _bad_str(path: str, v: Any) -> _Bad:
    if type(v) is not str:
        return _bad_type(path, "a string", v)
    if path.endswith("team"):
        return _Bad(path, f"{v!r} is not a team name (pattern {_TEAM_RE.pattern})")
    if path.endswith("kind"):
        return _Bad(path, f"{v!r} is not one of {sorted(M.REFEREE_KINDS)}")
    return _Bad(path, f"string of {len(v)} characters is too long")


def _bad_enum(path: str, v: Any, table: dict) -> _Bad:
    return _Bad(path, f"{v!r} is not one of {sorted(table)}")


def _float_slow(path: str, v: Any, lo: float, hi: float) -> float:
    if type(v) is int:
        v = float(v)
        if lo <= v <= hi:
            return v
        raise _Bad(path, f"{v!r} out of range [{lo}, {hi}]")
    if type(v) is not float:
        raise _bad_type(path, "a number", v)
    if v - v != 0.0:
        raise _Bad(path, f"non-finite number {v!r}")
    raise _Bad(path, f"{v!r} out of range [{lo}, {hi}]")


def _gen_decoder(cls: type, scope: dict[str, Any]) -> str:
    """Emit the source of ``_dec_<cls>(v, path)`` into ``scope``; return its name."""
    fname = f"_dec_{cls.__name__}"
    if fname in scope:
        return fname
    fields = dataclasses.fields(cls)
    names = tuple(f.name for f in fields)
    scope[f"_names_{cls.__name__}"] = names
    scope[f"_cls_{cls.__name__}"] = cls
    lines = [
        f"def {fname}(v, path):",
        "    if type(v) is not list: raise _bad_type(path, 'an array', v)",
        f"    if len(v) != {len(names)}: raise _bad_len(path, _names_{cls.__name__}, v)",
    ]
    for i, f in enumerate(fields):
        ann = f.type if isinstance(f.type, str) else f.type.__name__
        optional = ann.endswith(" | None")
        base = ann.removesuffix(" | None")
        a = f"a{i}"
        fp = f"(path + '.{f.name}' if path else '{f.name}')"
        lines.append(f"    {a} = v[{i}]")
        ind = "    "
        if optional:
            lines.append(f"    if {a} is not None:")
            ind = "        "
        rng = f.metadata.get("range")
        if base == "float":
            lo, hi = rng
            lines.append(
                f"{ind}if type({a}) is not float or not ({lo!r} <= {a} <= {hi!r}): "
                f"{a} = _float_slow({fp}, {a}, {lo!r}, {hi!r})"
            )
        elif base == "int":
            lo, hi = rng
            lines.append(
                f"{ind}if type({a}) is not int or not ({lo!r} <= {a} <= {hi!r}): "
                f"raise _bad_value({fp}, 'an integer', {a}, {lo!r}, {hi!r})"
            )
        elif base == "bool":
            lines.append(f"{ind}if type({a}) is not bool: raise _bad_type({fp}, 'a boolean', {a})")
        elif base == "str":
            if f.name == "team" and cls is M.RefereeEvent:
                cond = f"({a} != '' and not _team_match({a}))"  # empty: no team concerned
            elif f.name == "team":
                cond = f"not _team_match({a})"
            elif f.name == "kind" and cls is M.RefereeEvent:
                cond = f"{a} not in _referee_kinds"
            else:
                cond = f"len({a}) > {_DETAIL_MAX if f.name == 'detail' else _TAG_MAX}"
            lines.append(f"{ind}if type({a}) is not str or {cond}: raise _bad_str({fp}, {a})")
        elif base in _ENUMS:
            table = f"_enum_{base}"
            scope[table] = {e.value: e for e in _ENUMS[base]}
            lines.append(f"{ind}e = {table}.get({a}) if type({a}) is str else None")
            lines.append(f"{ind}if e is None: raise _bad_enum({fp}, {a}, {table})")
            lines.append(f"{ind}{a} = e")
        elif base in _STRUCTS:
            sub = _gen_decoder(_STRUCTS[base], scope)
            lines.append(f"{ind}{a} = {sub}({a}, {fp})")
        elif base.startswith("tuple["):
            sub_cls = _STRUCTS[base[len("tuple[") : -len(", ...]")]]
            sub = _gen_decoder(sub_cls, scope)
            mx = f.metadata["max_len"]
            lines.append(f"{ind}if type({a}) is not list: raise _bad_type({fp}, 'an array', {a})")
            lines.append(f"{ind}if len({a}) > {mx}: raise _Bad({fp}, 'more than {mx} items')")
            lines.append(f"{ind}p{i} = {fp}")
            lines.append(f"{ind}{a} = tuple([{sub}(x, f'{{p{i}}}[{{j}}]') for j, x in enumerate({a})])")
        else:  # pragma: no cover
            raise TypeError(f"codec cannot handle {cls.__name__}.{f.name}: {ann}")
    lines.append(f"    o = _new(_cls_{cls.__name__})")
    for i, f in enumerate(fields):
        # the slot descriptor's __set__ bypasses the frozen __setattr__ at
        # half the cost of object.__setattr__
        setter = f"_set_{cls.__name__}_{f.name}"
        scope[setter] = getattr(cls, f.name).__set__
        lines.append(f"    {setter}(o, a{i})")
    lines.append("    return o")
    src = "\n".join(lines) + "\n"
    exec(compile(src, f"<codec decoder {cls.__name__}>", "exec"), scope)
    return fname


def _make_decoders() -> dict[type, Callable[[Any], Any]]:
    scope: dict[str, Any] = {
        "_bad_type": _bad_type,
        "_bad_len": _bad_len,
        "_prefix": _prefix,
        "_float_slow": _float_slow,
        "_bad_value": _bad_value,
        "_bad_str": _bad_str,
        "_bad_enum": _bad_enum,
        "_team_match": _TEAM_RE.match,
        "_referee_kinds": M.REFEREE_KINDS,
        "_Bad": _Bad,
        "_new": object.__new__,
    }
    out = {}
    for cls in M.MESSAGE_TYPES.values():
        fn = scope[_gen_decoder(cls, scope)]
        out[cls] = lambda v, _fn=fn: _fn(v, "")
    return out


_TYPE_CODES = {cls: code for code, cls in M.MESSAGE_TYPES.items()}
_TOP = _make_decoders()
#: The closure-based reference decoders (slower; the tests check both agree).
REFERENCE_DECODERS = {cls: _struct_check("", cls) for cls in M.MESSAGE_TYPES.values()}
_ENCODERS = {cls: _make_encoder(cls) for cls in M.MESSAGE_TYPES.values()}
_HEADERS = {cls: bytes((SCHEMA_VERSION, code)) for code, cls in M.MESSAGE_TYPES.items()}
_packb = msgpack.Packer(use_bin_type=True, autoreset=True).pack


def encode(msg: Any) -> bytes:
    """Serialize a top-level message to bytes (version byte, type byte, msgpack)."""
    enc = _ENCODERS.get(type(msg))
    if enc is None:
        raise TypeError(f"not a top-level message: {type(msg).__name__}")
    return _HEADERS[type(msg)] + _packb(enc(msg))


def decode(payload: bytes | bytearray | memoryview, expect: type | None = None) -> Any:
    """Parse and validate a payload; raise :class:`DecodeError` on any problem.

    ``expect`` restricts the accepted message class (a perception arriving on a
    command key is an error naming both).
    """
    try:
        data = bytes(payload)
    except TypeError:
        raise DecodeError("?", "", f"payload is {type(payload).__name__}, not bytes") from None
    if len(data) < 2:
        raise DecodeError("?", "", f"payload of {len(data)} byte(s) is shorter than the 2-byte header")
    if data[0] != SCHEMA_VERSION:
        raise DecodeError("?", "", f"unknown schema version {data[0]} (this build speaks {SCHEMA_VERSION})")
    cls = M.MESSAGE_TYPES.get(data[1])
    if cls is None:
        raise DecodeError("?", "", f"unknown message type code {data[1]}")
    if expect is not None and cls is not expect:
        raise DecodeError(expect.__name__, "", f"got a {cls.__name__} instead")
    try:
        body = msgpack.unpackb(data[2:], raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated classes
        raise DecodeError(cls.__name__, "", f"not valid msgpack: {type(exc).__name__}: {exc}") from None
    try:
        return _TOP[cls](body)
    except _Bad as bad:
        raise DecodeError(cls.__name__, bad.path, bad.reason) from None
