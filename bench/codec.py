"""Codec benchmark: encode + decode of a perception with 5 camera objects.

Target (issue 2): under 20 µs per round trip. Baselines measured in the same
run: raw ``msgpack`` pack + unpack of the same positional array (no
dataclasses, no validation), and ``json`` of the same array.
Prints a table and a JSON line last.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import msgpack  # noqa: E402

from team_runtime import codec  # noqa: E402
from team_runtime import messages as M  # noqa: E402

ROUNDS = 7
N = 20_000


def perception() -> M.Perception:
    kinds = [M.ObjectKind.BALL, M.ObjectKind.MATE, M.ObjectKind.RIVAL, M.ObjectKind.RIVAL, M.ObjectKind.GOAL]
    objs = tuple(M.CameraObject(k, 0.1 + 0.15 * i, 0.4 + 0.05 * i, 0.01 * (i + 1), i % 2 == 0, "goal_opponent" if k is M.ObjectKind.GOAL else "") for i, k in enumerate(kinds))
    return M.Perception(tick=12345, sim_time=411.5, team="blue", number=2, head_pan=0.2, head_nod=0.35, odom_dx=0.004, odom_dy=-0.001, odom_dtheta=0.01, pose=M.Pose2D(-1.2, 0.4, 0.3), objects=objs)


def per_call_us(fn) -> float:
    best = []
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for _ in range(N):
            fn()
        best.append((time.perf_counter() - t0) / N * 1e6)
    return statistics.median(best)


def main() -> int:
    p = perception()
    wire = codec.encode(p)
    body = msgpack.unpackb(wire[2:])
    rt = per_call_us(lambda: codec.decode(codec.encode(p)))
    enc = per_call_us(lambda: codec.encode(p))
    dec = per_call_us(lambda: codec.decode(wire))
    raw = per_call_us(lambda: msgpack.unpackb(msgpack.packb(body)))
    js = per_call_us(lambda: json.loads(json.dumps(body)))
    rows = [
        ("codec encode+decode (validated dataclasses)", rt),
        ("  codec encode", enc),
        ("  codec decode + validate", dec),
        ("baseline: raw msgpack pack+unpack, same array", raw),
        ("baseline: json dumps+loads, same array", js),
    ]
    print(f"perception with 5 objects, {len(wire)} bytes on the wire; median of {ROUNDS} x {N} calls")
    for name, us in rows:
        print(f"  {name:<48} {us:8.2f} us")
    print(f"  codec round trip / raw msgpack: {rt / raw:.1f}x   codec / json: {rt / js:.2f}x   target < 20 us: {'met' if rt < 20 else 'NOT met'}")
    print(json.dumps({"bench": "codec", "bytes": len(wire), "roundtrip_us": round(rt, 2), "encode_us": round(enc, 2), "decode_us": round(dec, 2), "raw_msgpack_us": round(raw, 2), "json_us": round(js, 2), "ratio_vs_raw_msgpack": round(rt / raw, 2), "target_us": 20, "met": rt < 20}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
