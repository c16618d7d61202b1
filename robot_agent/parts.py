"""What the agent's parts require and provide (after B-Human's modules and representations).

Each part of a brain (the ball tracker, the world model, the hierarchy, active
vision, the learners, ...) declares two class attributes naming
*representations*, the data that flows between the parts each frame:

* ``REQUIRES: tuple[str, ...]``: what its ``step`` consumes;
* ``PROVIDES: tuple[str, ...]``: what its ``step`` produces.

The names are those of the types that carry them (``TrackedBall``,
``WorldState``, ``Decision``, ``HeadCommand``, ``Command``, ...);
``Perception`` is the input of every frame.  ``step`` is the one per-frame
verb: consume this frame and advance.  Other verbs mean something else:
``reset`` (a new episode), ``receive`` (a mate's message), ``close``.

A brain lists its parts in the order they run (``parts()``);
:func:`check_order` verifies that each part's requirements are provided by
the perception or by a part before it, and :func:`parts_table` renders the
table that the brain's docstring shows.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

INPUT: tuple[str, ...] = ("Perception",)  #: what every frame brings in


class PartsError(ValueError):
    """A part requires a representation that nothing before it provides."""


def declaration(part: object) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(REQUIRES, PROVIDES) of a part (a class or an instance); a clear error when it declares none."""
    req, prov = getattr(part, "REQUIRES", None), getattr(part, "PROVIDES", None)
    name = part.__name__ if isinstance(part, type) else type(part).__name__
    if not isinstance(req, tuple) or not isinstance(prov, tuple) or not prov:
        raise PartsError(f"part {name} must declare REQUIRES and a non-empty PROVIDES as tuples of representation names")
    return req, prov


def check_order(parts: Iterable[object], given: Sequence[str] = INPUT) -> set[str]:
    """Every representation available after ``parts`` run in order; PartsError at the first unmet requirement."""
    have = set(given)
    for part in parts:
        req, prov = declaration(part)
        missing = [r for r in req if r not in have]
        if missing:
            name = part.__name__ if isinstance(part, type) else type(part).__name__
            raise PartsError(f"part {name} requires {', '.join(missing)}, which nothing before it provides (have {', '.join(sorted(have))})")
        have.update(prov)
    return have


def parts_table(rows: Iterable[tuple[str, str, Sequence[str], Sequence[str]]]) -> str:
    """A reStructuredText simple table of (part, modes, requires, provides) rows."""
    header = ("part", "modes", "requires", "provides")
    body = [(p, m, ", ".join(r) or "-", ", ".join(v)) for p, m, r, v in rows]
    widths = [max(len(x[i]) for x in [header, *body]) for i in range(4)]
    rule = "  ".join("=" * w for w in widths)

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()

    return "\n".join([rule, line(header), rule, *(line(b) for b in body), rule])
