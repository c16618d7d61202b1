"""``team-runtime casebase stats|show|export|maintain PATH`` — inspect a casebase file.

Human-readable tables by default, ``--json`` for machines.  Nothing is
deleted unless ``maintain`` is given ``--remove-null-motion`` or ``--vote``.

``show`` also lists the casebase's revision log: the own-experience cases
that learning forgot (credit assignment, :mod:`robot_agent.experience`: the
robot collided soon after retrieving them), each with the reason; ``show
--id N`` of a forgotten case prints why it is gone instead of "no case".

The CLI registers this module as the ``casebase`` subcommand through
:func:`add_arguments` and :func:`main`; it also runs on its own:
``python -m team_runtime.apps.casebase stats PATH``.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Sequence

from robot_agent.cbr.config import ConfigError
from robot_agent.cbr.maintain import feature_stats, maintenance_report
from robot_agent.cbr.retrieve import Casebase
from robot_agent.cbr.store import CaseStore, StoreError
from team_runtime.options import non_negative_int


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="casebase_command", metavar="{stats,show,export,maintain}")
    sub.required = True

    def common(p: argparse.ArgumentParser, json_flag: bool = True) -> None:
        p.add_argument("path", metavar="PATH", help="casebase file (SQLite)")
        p.add_argument("--behaviour", "-b", help="only this behaviour (default: all in the file)")
        if json_flag:
            p.add_argument("--json", action="store_true", help="machine-readable JSON instead of tables")

    common(sub.add_parser("stats", help="case counts, presence masks, provenance, per-feature statistics"))
    p = sub.add_parser("show", help="list cases")
    common(p)
    p.add_argument("--id", type=non_negative_int, action="append", dest="ids", help="show this case id (repeatable)")
    p.add_argument("--limit", type=non_negative_int, default=20, help="at most this many cases (default 20; 0 = all)")
    p = sub.add_parser("export", help="write cases as CSV or JSON")
    common(p, json_flag=False)
    p.add_argument("--format", choices=("csv", "json"), default="csv")
    p.add_argument("--output", "-o", help="output file (default: stdout)")
    p = sub.add_parser("maintain", help="report null-motion cases, conflicting duplicates, oscillations")
    common(p)
    p.add_argument("--remove-null-motion", action="store_true", help="DELETE null-motion cases of reactive behaviours")
    p.add_argument("--vote", action="store_true", help="DELETE the cases that the majority vote merges away")


def _table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    cells = [[str(h) for h in header]] + [["" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v)) for v in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _casebases(store: CaseStore, behaviour: str | None) -> list[Casebase]:
    names = store.behaviours()
    if behaviour is not None:
        if behaviour not in names:
            raise StoreError(f"{store.path}: no behaviour {behaviour!r}; has {', '.join(names) or 'none'}")
        names = [behaviour]
    return [Casebase(store.layout(n), discretizer=store.discretizer(n) or False, store=store) for n in names]


def _case_row(cb: Casebase, case) -> list[Any]:
    objs = " ".join(
        f"{slot}({o.x:.2f},{o.y:.2f},a{o.area:.2f}{',clip' if o.clipped else ''})" for slot, o in case.instance.objects
    )
    s = case.solution
    out = (
        f"rot {s.motion.rotation:+.2f} tr {s.motion.translation:+.2f} st {s.motion.strafe:+.2f}"
        if s.motion
        else f"{s.behaviour} {dict(s.weights)}"
    )
    _, mask = cb.layout.vector(case.instance)
    return [
        case.id,
        case.provenance.value,
        round(case.timestamp, 3),
        case.efficiency,
        cb.layout.mask_string(mask),
        f"{case.instance.pan:.2f}/{case.instance.nod:.2f}",
        objs,
        out,
    ]


def _revision_json(r: dict[str, Any]) -> dict[str, Any]:
    return {"reason": r["reason"], "sim_time": r["sim_time"], **r["detail"]}


def _revision_row(r: dict[str, Any]) -> list[Any]:
    case = r["detail"].get("case", {})
    at = "" if r["sim_time"] is None else f"t {r['sim_time']:.2f} s"
    return [r["case_id"], r["behaviour"], r["action"], at, case.get("efficiency"), r["reason"]]


def _stats(cb: Casebase) -> dict[str, Any]:
    lay = cb.layout
    cases = list(cb)
    prov: dict[str, int] = {}
    for c in cases:
        prov[c.provenance.value] = prov.get(c.provenance.value, 0) + 1
    return {
        "behaviour": lay.name,
        "cases": len(cb),
        "slots": [s.name for s in lay.slots],
        "features": lay.n_features,
        "discretization": cb.discretizer.name if cb.discretizer else None,
        "provenance": dict(sorted(prov.items())),
        "masks": {lay.mask_string(m): n for m, n in cb.masks().items()},
        "feature_stats": [f.__dict__ | {"histogram": list(f.histogram)} for f in feature_stats(cb)],
    }


def _print_stats(st: dict[str, Any], out) -> None:
    print(
        f"behaviour {st['behaviour']}: {st['cases']} cases, {st['features']} features, "
        f"discretization {st['discretization'] or 'none'}",
        file=out,
    )
    print("provenance: " + (", ".join(f"{k} {v}" for k, v in st["provenance"].items()) or "none"), file=out)
    print(f"presence masks (Eq. 1 index strings, slots {' '.join(st['slots'])}):", file=out)
    print(_table(sorted(st["masks"].items(), key=lambda kv: -kv[1]), ["mask", "cases"]), file=out)
    rows = [
        [f["name"], f["present"], f["minimum"], f["maximum"], f["mean"], f["std"], " ".join(map(str, f["histogram"]))]
        for f in st["feature_stats"]
    ]
    print(_table(rows, ["feature", "present", "min", "max", "mean", "std", "classes"]), file=out)


def main(args: argparse.Namespace) -> int:
    out = sys.stdout
    try:
        if args.casebase_command == "export":
            with CaseStore(args.path, create=False) as store:
                fh = open(args.output, "w", encoding="utf-8", newline="") if args.output else out
                try:
                    n = store.export_csv(fh, args.behaviour) if args.format == "csv" else store.export_json(fh, args.behaviour)
                finally:
                    if args.output:
                        fh.close()
            if args.output:
                print(f"wrote {n} cases to {args.output}", file=sys.stderr)
            return 0
        with CaseStore(args.path, create=False) as store:
            cbs = _casebases(store, args.behaviour)
            if args.casebase_command == "stats":
                sts = [_stats(cb) for cb in cbs]
                if args.json:
                    json.dump({"path": str(store.path), "behaviours": sts}, out, indent=1)
                    print(file=out)
                else:
                    print(f"{store.path}: {len(cbs)} behaviour(s), {store.count()} cases", file=out)
                    for st in sts:
                        print(file=out)
                        _print_stats(st, out)
                return 0
            if args.casebase_command == "show":
                rows = []
                for cb in cbs:
                    cases = list(store.cases(cb.layout.name, args.ids))
                    if args.limit:
                        cases = cases[: args.limit]
                    rows += [(cb, c) for c in cases]
                revs = [r for cb in cbs for r in store.revisions(cb.layout.name)]
                if args.ids:
                    revs = [r for r in revs if r["case_id"] in args.ids]
                    found = {c.id for _, c in rows} | {r["case_id"] for r in revs}
                    missing = [i for i in args.ids if i not in found]
                    if missing:
                        print(f"team-runtime casebase: {store.path}: no case {missing[0]}", file=sys.stderr)
                        return 1
                if args.json:
                    gone = [{"id": r["case_id"], "behaviour": r["behaviour"], r["action"]: _revision_json(r)} for r in revs]
                    json.dump([c.to_dict() for _, c in rows] + gone, out, indent=1)
                    print(file=out)
                else:
                    hdr = ["id", "provenance", "time", "eta", "mask", "pan/nod", "objects", "solution"]
                    for cb in cbs:
                        mine = [_case_row(cb, c) for b, c in rows if b is cb]
                        if mine or not args.ids:
                            print(f"behaviour {cb.layout.name} ({len(cb)} cases; slots {' '.join(s.name for s in cb.layout.slots)})", file=out)
                            print(_table(mine, hdr), file=out)
                    if revs:
                        print(f"revision log: {len(revs)} case(s) removed by learning", file=out)
                        print(_table([_revision_row(r) for r in revs], ["id", "behaviour", "action", "at", "eta", "why"]), file=out)
                return 0
            if args.casebase_command == "maintain":
                reps = [maintenance_report(cb, remove_null=args.remove_null_motion, apply_vote=args.vote) for cb in cbs]
                if args.json:
                    json.dump({"path": str(store.path), "behaviours": [r.to_dict() for r in reps]}, out, indent=1)
                    print(file=out)
                    return 0
                for r in reps:
                    print(f"behaviour {r.behaviour}: {r.cases} cases", file=out)
                    verb = "removed" if args.remove_null_motion else "found (remove with --remove-null-motion)"
                    print(f"  null-motion cases {verb}: {len(r.null_motion)} {r.null_motion[:20]}", file=out)
                    print(f"  conflicting duplicates (equal discretized input, different outputs): {len(r.conflicts)} groups", file=out)
                    if r.conflicts:
                        print(
                            _table(
                                [[list(g.case_ids)[:8], g.winner_id, len(g.output_counts)] for g in r.conflicts[:20]],
                                ["cases", "vote keeps", "outputs"],
                            ),
                            file=out,
                        )
                    print(f"  oscillating pairs (near cases, opposing motions): {len(r.oscillations)}", file=out)
                    if r.oscillations:
                        print(
                            _table([[p.a, p.b, p.distance, p.cosine] for p in r.oscillations[:20]], ["case a", "case b", "distance", "cosine"]),
                            file=out,
                        )
                    if args.vote:
                        print(f"  vote removed {len([i for i in r.removed if i not in r.null_motion])} cases", file=out)
                return 0
    except (StoreError, ConfigError, OSError) as exc:
        print(f"team-runtime casebase: {exc}", file=sys.stderr)
        return 2
    print(f"team-runtime casebase: unknown command {args.casebase_command!r}", file=sys.stderr)
    return 2


def _standalone(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="team-runtime casebase", description=__doc__.splitlines()[0])
    add_arguments(p)
    return main(p.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(_standalone())
