"""``team-runtime``: one command line for every process and tool.

Subcommands are registered here by module path and imported only when they
run, so ``team-runtime --help`` is instant and an Aibo agent never imports
torch.  Each subcommand module exposes ``add_arguments(parser)`` and
``main(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from team_runtime.bus import BusError
from team_runtime.config import ConfigError
from team_runtime.options import OneLineParser, UsageError

#: errors any command may raise that are the user's input, not a bug: printed as one line, exit code 2
USER_ERRORS: tuple[type[BaseException], ...] = (UsageError, BusError, ConfigError)

#: name -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("team_runtime.apps.demo", "the main job: train Aibo ball seeking by demonstration, then play and learn (lockstep)"),
    "field": ("field_server.process", "run the field server (pitch physics, cameras, referee; hosts the Zenoh router)"),
    "agent": ("robot_agent.process", "run one robot agent (EKF, world model, CBR hierarchy)"),
    "launch": ("team_runtime.apps.launcher", "start a field server and every agent of a match file as processes"),
    "router": ("team_runtime.apps.router", "run a standalone Zenoh router (several hosts; see deploy/)"),
    "credentials": ("team_runtime.apps.credentials", "make the Zenoh users (0600 files) of a match, or print the access-control list"),
    "ping": ("team_runtime.apps.ping", "smoke test: two nodes in two processes exchange typed messages, print round trips"),
    "casebase": ("team_runtime.apps.casebase", "inspect, export and maintain a casebase file"),
    "experiment": ("team_runtime.apps.experiments", "regenerate the papers' experiments (fig10, fig11, growth, limp, nao-adaptation)"),
    "monitor": ("team_runtime.apps.monitor", "serve a web page of a field on 127.0.0.1 (pitch, robots, ball, each robot's decisions), live or from a recording with a timeline"),
    "record": ("team_runtime.apps.record", "record every key of a field into an MCAP file (with a Foxglove top view)"),
    "replay": ("team_runtime.apps.replay", "publish an MCAP recording back on Zenoh at its timing"),
    "status": ("team_runtime.apps.status", "the live nodes (liveliness) and the field's stats"),
    "ctl": ("team_runtime.apps.ctl", "control a running field: reset, pause, resume, step, stats"),
}


def _root_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="team-runtime",
        description="Distributed runtime for teams of soccer robots that learn behaviours by case-based reasoning.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="subcommands:\n"
        + "\n".join(f"  {name:<11} {help_}" for name, (_, help_) in SUBCOMMANDS.items())
        + "\n\n'team-runtime SUBCOMMAND --help' shows a subcommand's options.",
    )
    p.add_argument("subcommand", nargs="?", choices=sorted(SUBCOMMANDS), metavar="SUBCOMMAND")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    return p


def build_subparser(name: str) -> tuple[argparse.ArgumentParser, object]:
    module_name, help_ = SUBCOMMANDS[name]
    module = importlib.import_module(module_name)
    sub = OneLineParser(prog=f"team-runtime {name}", description=help_)
    sub.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"], help="logging level (default INFO)")
    module.add_arguments(sub)
    return sub, module


EXIT_SIGTERM = 128 + signal.SIGTERM  #: exit code after SIGTERM, as a shell reports it
PARENT_ENV = "TEAM_RUNTIME_PARENT"  #: set by a command that starts processes: the pid they must not outlive
_PR_SET_PDEATHSIG = 1  #: prctl(2) option: the signal this process gets when its parent dies (Linux)


def _die_with_parent() -> None:
    """A process started by ``launch`` or ``demo`` ends (SIGTERM) when its starter dies, even by SIGKILL.

    SIGINT and SIGTERM to the starter end its processes through its own clean-up; this covers the
    starter being killed outright, which would otherwise leave its processes running as orphans.
    """
    want = os.environ.get(PARENT_ENV)
    if not want:
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: only the check below
        pass
    if str(os.getppid()) != want:  # the starter died before prctl took effect
        raise SystemExit(EXIT_SIGTERM)


CPU_ENV = "TEAM_RUNTIME_CPU"  #: set by the launcher for each process it starts: the CPU that process runs on


def pin_to_cpu() -> None:
    """Run this process, and every thread it starts later (Zenoh's, the agent's), on the CPU named by ``TEAM_RUNTIME_CPU``.

    The launcher spreads a match's processes over the CPUs this way (:class:`~team_runtime.apps.launcher.Launcher`,
    ``pin_cpus``); called first thing, before any thread exists.  A value that is not a CPU this process may use is
    reported on stderr and ignored: the process runs where the system puts it.
    """
    want = os.environ.get(CPU_ENV)
    if not want:
        return
    try:
        os.sched_setaffinity(0, {int(want)})
    except (ValueError, OSError, AttributeError) as exc:  # not an integer, not an allowed CPU, or not Linux
        print(f"team-runtime: {CPU_ENV}={want!r} ignored ({exc})", file=sys.stderr, flush=True)


def _terminate(signum: int, frame: object) -> None:
    """SIGTERM ends the command through its normal clean-up paths (``finally``, ``with``), like Ctrl-C."""
    raise SystemExit(EXIT_SIGTERM)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    root = _root_parser()
    if not argv or argv[0] not in SUBCOMMANDS:
        args = root.parse_args(argv[:1] + [a for a in argv[1:] if a in ("-h", "--help")])
        if args.version:
            from importlib.metadata import version

            print(version("robocup-cbr-team-runtime"))
            return 0
        root.print_help()
        return 2
    name = argv[0]
    signal.signal(signal.SIGTERM, _terminate)  # a command that starts processes cleans up as on Ctrl-C
    # Ctrl-C is KeyboardInterrupt even when the command inherited SIGINT ignored (started as a background
    # job of a script or a CI runner, where Python leaves it ignored): the promise "ends within 5 s of
    # SIGINT" holds however the command was started, as for `launch`, which handles SIGINT itself
    signal.signal(signal.SIGINT, signal.default_int_handler)
    _die_with_parent()
    pin_to_cpu()
    sub, module = build_subparser(name)
    args = sub.parse_args(argv[1:])
    from team_runtime.node import setup_logging

    setup_logging(args.log_level)
    try:
        return int(module.main(args) or 0)
    except USER_ERRORS as exc:
        print(f"team-runtime {name}: {exc}", file=sys.stderr, flush=True)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
