"""``urctl controller``: run the UR controller emulator (also ``python -m urctl.controller``).

The options and the run live in :mod:`urctl.controller.__main__`; this subcommand adds them
to the ``urctl`` parser (so ``--help``, completion and the README check see them) and runs it.
"""

from __future__ import annotations

import argparse

from urctl.controller.__main__ import DESCRIPTION, add_arguments, main

HELP = "run a UR controller emulator on localhost that ur_rtde programs can connect to"


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("controller", help=HELP, description=DESCRIPTION)
    add_arguments(p)
    p.set_defaults(func=cmd_controller)


def cmd_controller(args: argparse.Namespace) -> int:
    return main(args=args)
