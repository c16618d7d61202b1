"""``python -m team_runtime.apps.experiments NAME ...`` (same as ``team-runtime experiment NAME ...``)."""

import argparse
import sys

from . import add_arguments, main

ap = argparse.ArgumentParser(prog="python -m team_runtime.apps.experiments")
add_arguments(ap)
sys.exit(main(ap.parse_args()))
