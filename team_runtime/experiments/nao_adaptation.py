"""``team-runtime experiment nao-adaptation``: paper 2's Table 2 (see :mod:`robot_agent.nao.experiment`).

The experiment generates its situations in the field server's physics with
the NAO model (820 case-memory / 80 test situations), labels them with the
physics oracle, and measures retrieval, rules and MLP adaptation with raw
ball measurements and with the EKF.  Imported lazily, like every experiment.
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    from robot_agent.nao import experiment

    experiment.add_arguments(p)


def main(args: argparse.Namespace) -> int:
    from robot_agent.nao import experiment

    return experiment.main(args)
