"""``team-runtime credentials DIR``: make the Zenoh users of a match (or print the access-control list).

``DIR/users.txt`` (every user: give it to the router, ``--credentials``) and
``DIR/<user>.txt`` (one user: give each to that user's processes), all mode
0600 with random passwords; see :mod:`team_runtime.security` for the users and
what each may do.  ``--acl`` prints the router's ``access_control`` block as
JSON (what ``deploy/router-*.json5`` carry).
"""

from __future__ import annotations

import argparse
import json
import sys

from team_runtime import security as S


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", nargs="?", help="folder to write the credentials into (made mode 0700)")
    p.add_argument("--teams", nargs="+", default=list(S.DEFAULT_TEAMS), help="team users (default blue red)")
    p.add_argument("--acl", action="store_true", help="print the access_control JSON for these teams instead")
    p.add_argument("--field", default="*", help="with --acl: the field name the list is for (default *: any)")


def main(args: argparse.Namespace) -> int:
    try:
        if args.acl:
            print(json.dumps(S.acl_config(args.field, tuple(args.teams), S.DEPLOY_ROUTER_IDS), indent=2))
            return 0
        if not args.folder:
            print("team-runtime credentials: give a folder (or --acl)", file=sys.stderr)
            return 2
        out = S.generate_credentials(args.folder, tuple(args.teams))
    except (S.CredentialsError, ValueError) as exc:
        print(f"team-runtime credentials: {exc}", file=sys.stderr)
        return 2
    print(f"credentials: {out}/{S.USERS_FILE} for the router; {', '.join(f'{u}.txt' for u in (*args.teams, *S.SERVICE_USERS))} for the processes")
    return 0
