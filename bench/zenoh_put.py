"""What one Zenoh ``put`` costs the publishing process, against encoding the message it carries.

A router session (as the field server hosts it) and a client session (as an
agent has) each publish a 300-byte payload in a tight loop to a subscriber in
another process; the baseline, measured in the same run, is ``codec.encode``
of a perception with five objects.  Prints µs per call and the ratio to the
baseline, and a JSON line last.  Run: ``.venv/bin/python bench/zenoh_put.py``.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from team_runtime import codec  # noqa: E402
from team_runtime import messages as M  # noqa: E402
from team_runtime.bus import BusConfig, ZenohBus  # noqa: E402

PUTS = 20_000  #: puts per measurement
ROUNDS = 3  #: the fastest of this many rounds counts (the machine is shared)
PAYLOAD_BYTES = 300  #: about a perception with five objects
SUBSCRIBER_S = 60.0  #: the subscriber process gives up after this long
KEY = "bench/put"

SUBSCRIBER = """
import sys, time
sys.path.insert(0, {root!r})
from team_runtime.bus import BusConfig, ZenohBus
bus = ZenohBus(BusConfig.client_of({port}))
got = [0]
bus.subscribe({key!r} + "/**", lambda k, p: got.__setitem__(0, got[0] + 1))
print("ready", flush=True)
sys.stdin.readline()
print(got[0], flush=True)
bus.close()
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def best_us(fn, n: int) -> float:
    best = float("inf")
    for _ in range(ROUNDS):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best * 1e6


def main() -> int:
    port = free_port()
    router = ZenohBus(BusConfig.embedded_router(port))
    sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER.format(root=str(ROOT), port=port, key=KEY)],
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        if sub.stdout.readline().strip() != "ready":
            raise RuntimeError("the subscriber process did not come up")
        client = ZenohBus(BusConfig.client_of(port))
        time.sleep(0.5)  # the subscription reaches both sessions
        p = M.Perception(1, 1 / 30, "blue", 1, 0.0, 0.0, 0.0, 0.0, 0.0, M.Pose2D(0.0, 0.0, 0.0),
                         tuple(M.CameraObject(M.ObjectKind.RIVAL, 0.1 * i, 0.5, 0.01) for i in range(5)))
        payload = bytes(PAYLOAD_BYTES)
        base = best_us(lambda: codec.encode(p), PUTS)
        rows = {"codec.encode, 5-object perception (baseline)": base}
        for name, bus, reliable in (("router session, reliable (BLOCK)", router, True), ("router session, best effort (DROP)", router, False),
                                    ("client session, reliable (BLOCK)", client, True)):
            pub = bus.publisher(f"{KEY}/{len(rows)}", reliable=reliable)
            rows[f"put, {name}"] = best_us(lambda: pub.put(payload), PUTS)
        sub.stdin.write("\n")
        sub.stdin.flush()
        received = int(sub.stdout.readline())
        client.close()
    finally:
        if sub.poll() is None:
            try:
                sub.wait(SUBSCRIBER_S)
            except subprocess.TimeoutExpired:
                sub.kill()
        router.close()
    print(f"# one Zenoh put against codec.encode, {PUTS} calls x {ROUNDS} rounds (fastest), {PAYLOAD_BYTES}-byte payload")
    for name, us in rows.items():
        print(f"  {name:<48} {us:7.2f} us   {us / base:5.1f} x the baseline")
    print(f"  the subscriber process received {received} samples")
    print(json.dumps({"bench": "zenoh_put", "us": rows, "ratio_to_encode": {k: v / base for k, v in rows.items()}, "received": received}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
