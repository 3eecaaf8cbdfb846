"""``urctl`` entry point: subcommands, one-line errors, exit codes.

Exit codes: 0 success; 1 the task ran but failed (did not converge, unreachable goal);
2 bad input; 3 backend or robot fault; 4 internal error; 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import NoReturn

from urctl.cli.parse import protect_negative_numbers
from urctl.errors import UrctlError

#: Subcommand modules; each has ``register(subparsers)`` and sets ``func`` on its parser.
_COMMANDS = [
    "urctl.cli.kin",
    "urctl.cli.move",
    "urctl.cli.plan",
    "urctl.cli.pick_place",
    "urctl.cli.draw",
    "urctl.cli.demo",
    "urctl.cli.view",
    "urctl.cli.teach",
    "urctl.cli.controller",
    "urctl.cli.calibration",
]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"urctl: error: {message} (see '{self.prog} --help')\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="urctl",
        description="Plan and run motions for Universal Robots arms.",
    )
    from urctl import __version__

    parser.add_argument("--version", action="version", version=f"urctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in _COMMANDS:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args_in = protect_negative_numbers(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    args = parser.parse_args(args_in)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        from urctl.cli.common import calibrated_model

        with calibrated_model(args):
            return int(args.func(args) or 0)
    except UrctlError as exc:
        msg = str(exc).replace("\n", " ")
        sys.stderr.write(f"urctl: error: {msg}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("urctl: interrupted; the robot was stopped\n")
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # a bug, not bad input: one line unless URCTL_DEBUG is set
        if os.environ.get("URCTL_DEBUG"):
            raise
        sys.stderr.write(
            f"urctl: internal error: {type(exc).__name__}: {exc} "
            "(set URCTL_DEBUG=1 for the traceback and please report it)\n"
        )
        return 4


if __name__ == "__main__":
    raise SystemExit(main())
