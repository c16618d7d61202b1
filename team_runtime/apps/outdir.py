"""Output folders that never destroy what a user had.

A command that writes a report folder (``demo``, ``launch``, experiments)
calls :func:`prepare` first.  The folder is

- created when it does not exist;
- used as it is when it exists and is empty;
- reused when it carries this project's marker file written by the *same*
  command: the entries that command owns (declared by it, e.g. ``casebases``
  and ``summary.json``) are removed so the new run starts clean, and every
  other entry in it is left alone;
- refused otherwise (a file, a foreign folder, or a folder of another
  command), with a :class:`~team_runtime.options.UsageError` naming it, so
  nothing is written and nothing is deleted.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Iterable

from team_runtime.options import UsageError

MARKER = ".team-runtime-output"  #: marker file naming the command that made the folder


def prepare(path: str | Path, command: str, owns: Iterable[str]) -> Path:
    """The folder ``path`` made ready for ``team-runtime <command>``; ``owns`` are the top-level names it writes."""
    out = Path(path)
    owned = sorted(set(owns))
    if any("/" in n or n in ("", ".", "..", MARKER) for n in owned):
        raise ValueError(f"owned entries must be plain names, got {owned}")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder")
    marker = out / MARKER
    if out.is_dir() and any(out.iterdir()):
        if not marker.is_file():
            raise UsageError(f"--out {out} exists and was not made by 'team-runtime {command}' "
                             f"(no {MARKER} in it): choose a new or empty folder; nothing was changed")
        made_by = marker.read_text(encoding="utf-8").split("\n", 1)[0].strip()
        if made_by != command:
            raise UsageError(f"--out {out} was made by 'team-runtime {made_by}', not '{command}': choose another folder")
        for name in owned:
            entry = out / name
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            elif entry.exists() or entry.is_symlink():
                entry.unlink()
    try:
        out.mkdir(parents=True, exist_ok=True)
        marker.write_text(command + "\n" + "".join(n + "\n" for n in owned), encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"cannot write the output folder {out}: {exc.strerror or exc}") from None
    return out
