"""``team-runtime experiment NAME``: the papers' experiments, one command each.

Experiments drive the field simulation and the agents' brains *in process*
(no Zenoh: the cores are pure), so they are seeded, reproducible and fast.
They are the one layer that uses both ``field_server`` and ``robot_agent``;
each experiment module imports them inside its functions only, so that
``team_runtime`` never imports the other two packages at module level.

Every experiment shows progress, prints the paper's figure beside ours,
writes JSON and PNG into ``--out`` (default ``results/<name>``) and has a
``--quick`` mode for the test suite.
"""

from __future__ import annotations

import argparse
import importlib

from team_runtime.options import OneLineParser

#: experiment name -> (module, one-line help)
EXPERIMENTS: dict[str, tuple[str, str]] = {
    "fig10": ("team_runtime.apps.experiments.fig10", "paper 1 Fig. 10: ball seeking trained by demonstration, trained vs untrained situation"),
    "fig11": ("team_runtime.apps.experiments.fig11", "paper 1 Fig. 11: ball behind a rival, before and after learning by own experience"),
    "growth": ("team_runtime.apps.experiments.growth", "paper 1 Fig. 12: casebase growth and 1- vs 2-stage retrieval time"),
    "limp": ("team_runtime.apps.experiments.limp", "paper 1 §2/§3.3: a limping robot trained by demonstration on its own body"),
    "nao-adaptation": ("team_runtime.apps.experiments.nao_adaptation", "paper 2 Table 2: hybrid CBR-neural adaptation accuracy on the NAO"),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", choices=sorted(EXPERIMENTS), help="which experiment")
    p.add_argument("rest", nargs=argparse.REMAINDER, help="the experiment's own options (see 'team-runtime experiment NAME --help')")
    p.epilog = "experiments:\n" + "\n".join(f"  {n:<15} {h}" for n, (_, h) in EXPERIMENTS.items())
    p.formatter_class = argparse.RawDescriptionHelpFormatter


def build_parser(name: str) -> tuple[argparse.ArgumentParser, object]:
    module_name, help_ = EXPERIMENTS[name]
    module = importlib.import_module(module_name)
    sub = OneLineParser(prog=f"team-runtime experiment {name}", description=help_)
    module.add_arguments(sub)
    return sub, module


def main(args: argparse.Namespace) -> int:
    sub, module = build_parser(args.name)
    ns = sub.parse_args(args.rest)
    return int(module.main(ns) or 0)

