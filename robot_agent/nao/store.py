"""Saving and loading a NAO case memory with its trained MLP weights beside it.

``save_memory("m/nao.json", memory, mlps)`` writes the cases to
``m/nao.json`` (JSON, format ``nao-case-memory/1``) and each level's
weights to ``m/nao.<level>.mlp.json`` (JSON, read back into torch), and names those files in the JSON.
:func:`load_memory` reads them back; the weights are only loaded (and torch
only imported) when ``with_mlps`` is True and the memory has any.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .config import NaoConfig, NaoConfigError, load_nao_config
from .memory import HierarchicalCaseMemory


@dataclass
class LoadedMemory:
    memory: HierarchicalCaseMemory
    mlps: dict[str, Any] = field(default_factory=dict)  #: level -> MlpAdapter
    info: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None


def save_memory(
    path: str | Path, memory: HierarchicalCaseMemory, mlps: Mapping[str, Any] | None = None, info: Mapping | None = None
) -> list[Path]:
    """Write the memory and its MLPs; returns the files written."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    data = memory.to_json()
    written = []
    names = {}
    for level, net in (mlps or {}).items():
        wp = p.with_name(f"{p.stem}.{level}.mlp.json")
        net.save(wp)
        names[level] = wp.name
        written.append(wp)
    data["mlp"] = names
    data["info"] = dict(info or {})
    p.write_text(json.dumps(data, separators=(",", ":")), encoding="utf-8")
    written.insert(0, p)
    return written


def load_memory(path: str | Path, config: NaoConfig | None = None, *, with_mlps: bool = True) -> LoadedMemory:
    """Read a memory written by :func:`save_memory` (and its MLPs when ``with_mlps``)."""
    config = config if config is not None else load_nao_config()
    p = Path(path)
    if not p.is_file():
        raise NaoConfigError(f"case memory {p} does not exist")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise NaoConfigError(f"{p}: not valid JSON: {exc}") from None
    memory = HierarchicalCaseMemory.from_json(data, config, str(p))
    mlps: dict[str, Any] = {}
    names = data.get("mlp", {})
    if with_mlps and names:
        from .neural import MlpAdapter  # torch only here

        for level, name in names.items():
            net = MlpAdapter.load(p.with_name(name))
            spec = config.level(level)
            if net.topology[0] != spec.n_inputs or net.topology[2] != len(spec.solutions):
                raise NaoConfigError(
                    f"{p.with_name(name)}: MLP topology {net.topology} does not fit level {level!r} "
                    f"({spec.n_inputs} inputs, {len(spec.solutions)} solutions)"
                )
            mlps[level] = net
    return LoadedMemory(memory, mlps, dict(data.get("info", {})), p)
