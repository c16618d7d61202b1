"""Codec benchmark: encode + decode + validate of a perception with 5 camera objects.

Targets (issue 12), all figures from one run:
- the msgspec codec ~4.7x faster than the hand-written codec it replaced
  (``bench/baseline``, the dataclass messages and generated encoders/decoders
  kept verbatim for this comparison);
- a 5-object perception round trip <= 8 µs, or <= 3x raw msgpack.

Baselines: raw ``msgpack`` pack + unpack of the same positional array (no
message classes, no validation), raw msgspec untyped encode + decode of it,
and ``json`` of it.  Prints a table and a JSON line last.

    python bench/codec.py [--quick]
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import msgpack  # noqa: E402
import msgspec  # noqa: E402

from bench.baseline import codec as old_codec  # noqa: E402
from bench.baseline import messages as OM  # noqa: E402
from team_runtime import codec  # noqa: E402
from team_runtime import messages as M  # noqa: E402

ROUNDS = 15
N = 10_000
TARGET_SPEEDUP = 4.7  #: issue 12: encode+decode+validate against the hand-written codec
TARGET_US = 8.0  #: issue 12: 5-object perception round trip, µs ...
TARGET_RAW_RATIO = 3.0  #: ... or at most this many times raw msgpack of the same data


def perception(m) -> object:
    """The benchmark's perception, built from message module ``m`` (new Structs or the old dataclasses)."""
    kinds = [m.ObjectKind.BALL, m.ObjectKind.MATE, m.ObjectKind.RIVAL, m.ObjectKind.RIVAL, m.ObjectKind.GOAL]
    objs = tuple(m.CameraObject(k, 0.1 + 0.15 * i, 0.4 + 0.05 * i, 0.01 * (i + 1), i % 2 == 0, "goal_opponent" if k is m.ObjectKind.GOAL else "") for i, k in enumerate(kinds))
    return m.Perception(tick=12345, sim_time=411.5, team="blue", number=2, head_pan=0.2, head_nod=0.35, odom_dx=0.004, odom_dy=-0.001, odom_dtheta=0.01, pose=m.Pose2D(-1.2, 0.4, 0.3), objects=objs)


def per_call_us(cases: dict, n: int, rounds: int) -> dict[str, float]:
    """µs per call of each case: the cases take turns within every round (so a busy
    machine slows them alike), and each case's fastest round counts."""
    runs: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(rounds):
        for name, fn in cases.items():
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            runs[name].append((time.perf_counter() - t0) / n * 1e6)
    return {k: min(v) for k, v in runs.items()}


def main(argv: list[str]) -> int:
    n, rounds = (2_000, 3) if "--quick" in argv else (N, ROUNDS)
    p, op = perception(M), perception(OM)
    wire, old_wire = codec.encode(p), old_codec.encode(op)
    if wire != old_wire:
        print("codec: the two codecs write different bytes", file=sys.stderr)
        return 1
    if codec.decode(wire) != p or old_codec.decode(wire) != op:
        print("codec: a round trip changed the message", file=sys.stderr)
        return 1
    body = msgpack.unpackb(wire[2:])
    enc, dec = codec.encode, codec.decode
    old_enc, old_dec = old_codec.encode, old_codec.decode
    ms_enc, ms_dec = msgspec.msgpack.encode, msgspec.msgpack.decode
    t = per_call_us({
        "new_rt": lambda: dec(enc(p)),
        "new_enc": lambda: enc(p),
        "new_dec": lambda: dec(wire),
        "old_rt": lambda: old_dec(old_enc(op)),
        "old_enc": lambda: old_enc(op),
        "old_dec": lambda: old_dec(wire),
        "raw": lambda: msgpack.unpackb(msgpack.packb(body)),
        "raw_msgspec": lambda: ms_dec(ms_enc(body)),
        "json": lambda: json.loads(json.dumps(body)),
    }, n, rounds)
    rows = [
        ("msgspec codec encode+decode+validate", t["new_rt"]),
        ("  encode", t["new_enc"]),
        ("  decode + validate", t["new_dec"]),
        ("replaced hand-written codec encode+decode+validate", t["old_rt"]),
        ("  encode", t["old_enc"]),
        ("  decode + validate", t["old_dec"]),
        ("baseline: raw msgpack pack+unpack, same array", t["raw"]),
        ("baseline: raw msgspec encode+decode, same array", t["raw_msgspec"]),
        ("baseline: json dumps+loads, same array", t["json"]),
    ]
    speedup = t["old_rt"] / t["new_rt"]
    vs_raw = t["new_rt"] / t["raw"]
    met_speed = speedup >= TARGET_SPEEDUP
    met_abs = t["new_rt"] <= TARGET_US or vs_raw <= TARGET_RAW_RATIO
    print(f"perception with 5 objects, {len(wire)} bytes on the wire (identical for both codecs); best of {rounds} rounds x {n} calls, cases interleaved")
    for name, us in rows:
        print(f"  {name:<52} {us:8.2f} us")
    print(f"  speed-up over the replaced codec: {speedup:.1f}x (target ~{TARGET_SPEEDUP}x: {'met' if met_speed else 'MISSED'})")
    print(f"  encode / decode speed-up: {t['old_enc'] / t['new_enc']:.1f}x / {t['old_dec'] / t['new_dec']:.1f}x")
    print(f"  round trip {t['new_rt']:.2f} us = {vs_raw:.2f}x raw msgpack (target <= {TARGET_US} us or <= {TARGET_RAW_RATIO}x: {'met' if met_abs else 'MISSED'})")
    out = {"bench": "codec", "bytes": len(wire), **{k: round(v, 3) for k, v in t.items()},
           "speedup_vs_replaced": round(speedup, 2), "ratio_vs_raw_msgpack": round(vs_raw, 2),
           "target_speedup": TARGET_SPEEDUP, "target_us": TARGET_US, "target_raw_ratio": TARGET_RAW_RATIO,
           "met_speedup": met_speed, "met_roundtrip": met_abs}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
