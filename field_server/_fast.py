"""Fast constructors for the message types.

The messages are msgspec Structs: their ``__init__`` is C code that fills the
slots without validating (about 60 ns for a ``CameraObject``), so the class
itself is the fast constructor.  :func:`maker` stays as the one place the
field server asks for one.
"""

from __future__ import annotations

from typing import Any, Callable


def maker(cls: type) -> Callable[..., Any]:
    """``maker(C)(*values)`` == ``C(*values)`` for a message class ``C`` (positional, all fields)."""
    return cls
