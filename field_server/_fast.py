"""Fast constructors for the frozen, slotted message dataclasses.

``dataclasses`` frozen ``__init__`` goes through ``object.__setattr__`` for
every field; building the ~100 camera objects of a 5 v 5 frame that way is a
visible part of the field server's budget.  :func:`maker` returns a function
that allocates the instance and fills its slots through the slot descriptors
(the same trick :mod:`team_runtime.codec` uses to decode).  The result is
an ordinary instance: equal, hashable and encodable like one built normally.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable


def maker(cls: type) -> Callable[..., Any]:
    """``maker(C)(*values)`` == ``C(*values)`` for a frozen slotted dataclass ``C`` (positional, all fields)."""
    names = [f.name for f in dataclasses.fields(cls)]
    scope: dict[str, Any] = {"_new": object.__new__, "_cls": cls}
    lines = [f"def make({', '.join(names)}):", "    o = _new(_cls)"]
    for name in names:
        scope[f"_set_{name}"] = getattr(cls, name).__set__
        lines.append(f"    _set_{name}(o, {name})")
    lines.append("    return o")
    exec(compile("\n".join(lines) + "\n", f"<fast maker {cls.__name__}>", "exec"), scope)
    return scope["make"]
