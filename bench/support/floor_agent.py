"""A stand-in agent for ``bench/match.py``'s floor phases: what a lockstep tick costs without a brain.

``--kind echo``: a bare Zenoh node that subscribes to its perception and the
referee (the perception carries its tick's clock, so an agent takes no clock
message) and answers every perception at once with a zero command, checking
and signing as an agent does with ``--field-key`` (the transport, signing and
scheduling floor of the data flow).
``--kind shell``: the real agent process (:class:`robot_agent.process.AgentProcess`:
decoding, lockstep delivery, team worlds every third tick, statistics) around
a brain that does nothing (the agent shell's own cost).

Run by ``bench/match.py``; by hand: ``python bench/support/floor_agent.py --kind echo
--field F --team blue --number 1 --port P``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from team_runtime import codec  # noqa: E402
from team_runtime import messages as M  # noqa: E402
from team_runtime.bus import BusConfig  # noqa: E402
from team_runtime.node import Node  # noqa: E402
from team_runtime.signing import load_key_file, signed  # noqa: E402

IDLE_POLL_S = 0.05  #: inbox wait of the echo loop, s (a stop request is seen within this)


class NullBrain:
    """A brain that stands still: the agent process around it is all that runs."""

    robot = None

    def __init__(self, team: str, number: int):
        self.team, self.number = team, number

    def step(self, p: M.Perception, state: M.GameState) -> M.Command:
        return M.Command(p.tick, p.team, p.number, 0.0, 0.0, 0.0, p.head_pan, p.head_nod, None)

    def team_world(self, tick: int) -> M.TeamWorld:
        return M.TeamWorld(tick, self.team, self.number, M.Pose2D(0.0, 0.0, 0.0))

    def receive(self, tw: M.TeamWorld) -> None:
        pass

    def collided(self, sim_time: float) -> None:
        pass

    def reset(self) -> None:
        pass

    def close(self) -> None:
        pass

    def stats(self) -> dict:
        return {}


def echo(field: str, team: str, number: int, port: int, key_file: str | None) -> int:
    signer = load_key_file(key_file) if key_file else None
    node = Node(f"echo.{team}.{number}", field=field, role="agent", ids=(team, str(number)), bus_config=BusConfig.client_of(port))
    with node:
        k = node.keys
        perception = k.perception(team, number)
        for expr in (perception, k.referee()):
            node.subscribe_inbox(expr, signer)
        ck = k.command(team, number)
        pub = signed(node.bus.publisher(ck, reliable=True), ck, signer)
        node.announce()
        while not node.stopping.is_set():
            item = node.next(IDLE_POLL_S)
            if item is None:
                continue
            for key, payload in [item] + node.drain():
                if key == perception:
                    p = codec.decode(payload, M.Perception)
                    pub.put(codec.encode(M.Command(p.tick, team, number, 0.0, 0.0, 0.0, 0.0, 0.0, None)))
    return 0


def shell(field: str, team: str, number: int, port: int, key_file: str | None) -> int:
    from robot_agent.process import AgentProcess, add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["--field", field, "--team", team, "--number", str(number), "--port", str(port), "--telemetry-hz", "0"]
                        + (["--field-key", key_file] if key_file else []))
    return AgentProcess(args, NullBrain(team, number), BusConfig.client_of(port)).run()


def main(argv=None) -> int:
    from team_runtime.apps.cli import pin_to_cpu

    pin_to_cpu()  # the CPU the bench's launcher dealt this stand-in, as it deals the agents theirs
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", choices=("echo", "shell"), required=True)
    ap.add_argument("--field", required=True)
    ap.add_argument("--team", required=True)
    ap.add_argument("--number", type=int, required=True)
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--field-key", default=None, help="the run's signing key file (as the agents get it from the launcher)")
    a = ap.parse_args(argv)
    return (echo if a.kind == "echo" else shell)(a.field, a.team, a.number, a.port, a.field_key)


if __name__ == "__main__":
    sys.exit(main())
