"""One typed reader for every TOML file of the project.

Each file's schema is a :class:`Schema` (a frozen ``msgspec.Struct`` that
rejects unknown keys): field types are the file's types, the units are in the
key names and comments, ranges are ``msgspec.Meta`` constraints (the aliases
below) or checks in ``__post_init__``.  :func:`load` reads a file by path,
:func:`load_resource` one shipped inside a package, and both return the
validated Struct.  Everything that can go wrong raises :class:`ConfigError`
(or the caller's subclass, ``error=``) with one line naming the file, the key
path and what is wrong::

    field_server/field.toml: unknown key [physics].substep (did you mean 'substeps'?)
    my.toml: [walk].forward_max_m_s = -1: must be float > 0.0
    my.toml: missing key [camera].hfov_deg
    my.toml: not valid TOML: Expected '=' after a key in a key/value pair (at line 3, column 5)
    my.toml: file does not exist

Key paths: ``[table.sub].key`` for a key in a (nested) table, quoted like
TOML when a part is not a bare key (``[model."aibo-ers7"].kick_reach_m``),
``[agent #2].mode`` for the second table of an array of tables.

The data files of the foundation itself live beside this module:
``robots/*.toml`` (:mod:`team_runtime.specs`) and ``pitches/*.toml``.
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import math
import re
import tomllib
import types
import typing
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import msgspec

__all__ = [
    "ConfigError",
    "Schema",
    "Positive",
    "NonNegative",
    "Fraction",
    "PositiveInt",
    "NonNegativeInt",
    "Angle180",
    "Range",
    "IntRange",
    "check",
    "load",
    "load_resource",
    "load_file",
    "build",
    "read",
    "read_resource",
    "resource_name",
    "key_path",
]


class ConfigError(ValueError):
    """A configuration file that cannot be used: one line naming the file, the key and the problem."""


class Schema(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """Base of every file schema: unknown keys are an error, instances are immutable."""


T = TypeVar("T")

#: float > 0 (a size, a rate, a duration)
Positive = Annotated[float, msgspec.Meta(gt=0.0)]
#: float >= 0 (a noise sigma, a margin)
NonNegative = Annotated[float, msgspec.Meta(ge=0.0)]
#: float in [0, 1] (a probability, a fraction, a restitution)
Fraction = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
#: int >= 1
PositiveInt = Annotated[int, msgspec.Meta(ge=1)]
#: int >= 0
NonNegativeInt = Annotated[int, msgspec.Meta(ge=0)]
#: an angle in degrees within [-180, 180]
Angle180 = Annotated[float, msgspec.Meta(ge=-180.0, le=180.0)]


def Range(lo: float, hi: float) -> Any:  # noqa: N802 - a type alias factory
    """float in ``[lo, hi]``: ``Range(0.0, 0.5)``."""
    return Annotated[float, msgspec.Meta(ge=lo, le=hi)]


def IntRange(lo: int, hi: int) -> Any:  # noqa: N802 - a type alias factory
    """int in ``[lo, hi]``."""
    return Annotated[int, msgspec.Meta(ge=lo, le=hi)]


# ----------------------------------------------------------------- reading


def resource_name(package: str, resource: str) -> str:
    """``("field_server", "field.toml")`` -> ``"field_server/field.toml"``: how messages name a shipped file."""
    return f"{package.replace('.', '/')}/{resource}"


def read(path: str | Path | Traversable, *, name: str | None = None, error: type[ConfigError] = ConfigError) -> tuple[dict[str, Any], str]:
    """Parse the TOML file at ``path``: ``(data, source)``; ``source`` names it in messages."""
    source = name if name is not None else str(path)
    if not path.is_file() if isinstance(path, Traversable) else not Path(path).is_file():
        raise error(f"{source}: file does not exist")
    try:
        text = path.read_text(encoding="utf-8") if isinstance(path, Traversable) else Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{source}: cannot be read: {exc}") from None
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source}: not valid TOML: {exc}") from None


def read_resource(package: str, resource: str, *, error: type[ConfigError] = ConfigError) -> tuple[dict[str, Any], str]:
    """Parse ``resource`` (a path relative to ``package``, ``/``-separated) shipped in ``package``."""
    node: Traversable = resources.files(package)
    for part in resource.split("/"):
        node = node / part
    return read(node, name=resource_name(package, resource), error=error)


def load(path: str | Path | Traversable, schema: type[T], *, name: str | None = None, error: type[ConfigError] = ConfigError) -> T:
    """Read the TOML file at ``path`` and validate it against ``schema``."""
    data, source = read(path, name=name, error=error)
    return check(data, schema, source, error=error)


def load_resource(package: str, resource: str, schema: type[T], *, error: type[ConfigError] = ConfigError) -> T:
    """Read ``resource`` shipped in ``package`` and validate it against ``schema``."""
    data, source = read_resource(package, resource, error=error)
    return check(data, schema, source, error=error)


def load_file(path: str | Path | None, package: str, resource: str, schema: type[T], *, error: type[ConfigError] = ConfigError) -> tuple[T, str]:
    """``(struct, source)`` of the TOML file at ``path``, or of ``resource`` shipped in ``package`` when ``path`` is None.

    The loaders that take "a user file or the shipped one" all go through this.
    """
    data, source = read_resource(package, resource, error=error) if path is None else read(Path(path), error=error)
    return check(data, schema, source, error=error), source


# ----------------------------------------------------------------- building

#: unit suffixes a key carries and its dataclass field drops, longest first
_UNIT_TAILS = ("_m_s2", "_m_s", "_m", "_s")


def _field_names(key: str) -> tuple[tuple[str, bool], ...]:
    """The dataclass field names ``key`` may fill, with whether its value is degrees (to radians).

    ``reach_m`` -> ``reach``; ``idle_nod_deg`` -> ``idle_nod`` (rad); ``sweep_speed_deg_s`` ->
    ``sweep_speed`` (rad/s); ``bias_turn_deg_per_m`` -> ``bias_turn_per_m`` (rad/m).
    """
    out = [(key, False)]
    parts = key.split("_")
    deg = "deg" in parts
    if deg:
        parts.remove("deg")
    base = "_".join(parts)
    if deg:
        out.append((base, True))
    for tail in _UNIT_TAILS:
        if base.endswith(tail) and len(base) > len(tail):
            out.append((base[: -len(tail)], deg))
            break
    return tuple(out)


def build(cls: type[T], *tables: Any, **given: Any) -> T:
    """``cls(...)`` (a dataclass) from checked tables by the project's naming rule.

    A field takes ``given`` if named there, else the value of the first of
    ``tables`` with a key of its name, or of its name plus a unit
    (:func:`_field_names`): degrees become radians, lists tuples.  So a
    loader lists only what it computes itself.
    """
    values = dict(given)
    wanted = {f.name for f in dataclasses.fields(cls)} - set(values)  # type: ignore[arg-type]
    for table in tables:
        for key in table.__struct_fields__:
            for name, deg in _field_names(key):
                if name in wanted:
                    v = getattr(table, key)
                    if isinstance(v, list):
                        v = tuple(math.radians(x) for x in v) if deg else tuple(v)
                    elif deg:
                        v = math.radians(v)
                    values[name] = v
                    wanted.discard(name)
                    break
    return cls(**values)


# ----------------------------------------------------------------- checking

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _part(p: str) -> str:
    return p if _BARE.match(p) else '"' + p.replace('"', '\\"') + '"'


def key_path(parts: tuple[str | int, ...], *, table_: bool = False) -> str:
    """``("model", "nao", "kicks", "straight")`` -> ``[model.nao.kicks].straight``;
    with ``table_=True`` the path names a table: ``[model.nao.kicks.straight]``."""
    if not parts:
        return "(top level)"

    def table(ps: tuple[str | int, ...]) -> str:
        out = ""
        for p in ps:
            if isinstance(p, int):
                out += f" #{p + 1}"
            else:
                out += ("." if out else "") + _part(p)
        return out

    head, last = parts[:-1], parts[-1]
    if isinstance(last, int) or table_:
        return f"[{table(parts)}]"
    return f"[{table(head)}].{_part(last)}" if head else _part(last)


def _struct_fields(tp: Any) -> dict[str, msgspec.structs.FieldInfo]:
    return {f.encode_name: f for f in msgspec.structs.fields(tp)}


def _is_struct(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, msgspec.Struct)


def _strip(tp: Any) -> Any:
    while typing.get_origin(tp) is Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _describe(msg: str) -> str:
    """msgspec's ``Expected `float` > 0.0`` -> ``must be float > 0.0``."""
    msg = msg.split(" - at `", 1)[0].replace("`", "")
    if msg.startswith("Expected "):
        msg = "must be " + msg[len("Expected "):]
        msg = msg.replace("must be array", "must be a list").replace("must be object", "must be a table")
    return msg


def _show(v: Any) -> str:
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "a list"
    return repr(v)


def _choices(tp: Any) -> tuple[Any, ...]:
    """The allowed values of an enum or ``Literal`` type, else ``()``."""
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return tuple(m.value for m in tp)
    if typing.get_origin(tp) is typing.Literal:
        return typing.get_args(tp)
    return ()


def _walk(data: Any, tp: Any, path: tuple[str | int, ...], source: str, error: type[ConfigError]) -> None:
    """Report the first unknown key, missing key, wrong type or out-of-range value under ``path``."""
    base = _strip(tp)
    origin = typing.get_origin(base)
    where = key_path(path, table_=_is_struct(base) or typing.get_origin(base) is dict)
    if _is_struct(base):
        if not isinstance(data, dict):
            raise error(f"{source}: {where} must be a table, got {_show(data)}")
        known = _struct_fields(base)
        for k in data:
            if k not in known:
                close = difflib.get_close_matches(k, list(known), n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"
                raise error(f"{source}: unknown key {key_path(path + (k,))}{hint}")
        for k, f in known.items():
            if k in data:
                _walk(data[k], f.type, path + (k,), source, error)
            elif f.required:
                sub = _strip(f.type)
                if _is_struct(sub) or typing.get_origin(sub) is dict:
                    raise error(f"{source}: missing table {key_path(path + (k,), table_=True)}")
                raise error(f"{source}: missing key {key_path(path + (k,))}")
        try:
            msgspec.convert(data, base)
        except msgspec.ValidationError as exc:  # a check of __post_init__: names this table
            raise error(f"{source}: {where + ': ' if path else ''}{_describe(str(exc))}") from None
        return
    if origin is dict:
        if not isinstance(data, dict):
            raise error(f"{source}: {where} must be a table, got {_show(data)}")
        _, vt = typing.get_args(base)
        for k, v in data.items():
            _walk(v, vt, path + (k,), source, error)
        return
    if origin in (list, tuple) and (origin is list or typing.get_args(base)[-1:] == (Ellipsis,)):
        if not isinstance(data, list):
            raise error(f"{source}: {where} must be a list, got {_show(data)}")
        (vt, *_) = typing.get_args(base)
        if any(_is_struct(_strip(a)) or typing.get_origin(_strip(a)) in (dict, list, tuple) for a in (vt,)):
            for i, v in enumerate(data):
                _walk(v, vt, path + (i,), source, error)
            return
    if origin in (typing.Union, types.UnionType):
        arms = [a for a in typing.get_args(base) if a is not type(None)]
        structs = [a for a in arms if _is_struct(_strip(a))]
        if len(structs) == 1 and isinstance(data, dict):
            _walk(data, structs[0], path, source, error)
            return
        if len(arms) == 1 and data is not None:  # an optional value: what it is when given
            _walk(data, arms[0], path, source, error)
            return
    try:
        msgspec.convert(data, tp)
    except msgspec.ValidationError as exc:
        text = str(exc)
        sub = text.split(" - at `$", 1)[1].rstrip("`") if " - at `$" in text else ""
        choices = _choices(base)
        what = f"must be one of {', '.join(map(repr, choices))}" if choices and not sub else _describe(text)
        item = re.fullmatch(r"\[(\d+)\]", sub)
        shown = data[int(item.group(1))] if item and isinstance(data, list) else data
        raise error(f"{source}: {where}{sub} = {_show(shown)}: {what}") from None
    for v in data if isinstance(data, list) else [data]:
        if isinstance(v, float) and not math.isfinite(v):
            raise error(f"{source}: {where} = {v!r}: must be finite")


def check(data: dict[str, Any], schema: type[T], source: str, *, error: type[ConfigError] = ConfigError) -> T:
    """Validate parsed TOML ``data`` against ``schema`` and return the Struct."""
    _walk(data, schema, (), source, error)
    try:
        return msgspec.convert(data, schema)
    except msgspec.ValidationError as exc:  # _walk saw every level; kept as a guard
        raise error(f"{source}: {_describe(str(exc))}") from None
