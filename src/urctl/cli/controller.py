"""``urctl controller``: run the UR controller emulator (``python -m urctl.controller``).

The emulator sits beside the CLI in the layers (shared/DESIGN.md), so the CLI does not
import it: this subcommand hands its arguments to ``python -m urctl.controller`` in place
of the current process (``os.execv``: same process id, signals and exit code), whose
parser owns the options (``urctl controller --help`` shows them).
"""

from __future__ import annotations

import argparse
import os
import sys

HELP = "run a UR controller emulator on localhost that ur_rtde programs can connect to"


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    # No options of its own: every argument (including --help) goes to the emulator's
    # parser. A prefix character no option uses keeps argparse from reading "--host" here.
    p = sub.add_parser("controller", help=HELP, add_help=False, prefix_chars="\x00")
    p.add_argument("arguments", nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_controller)


def cmd_controller(args: argparse.Namespace) -> int:
    argv = [sys.executable, "-m", "urctl.controller", *args.arguments]
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, argv)
    return 0  # not reached
