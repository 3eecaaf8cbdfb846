"""Arguments shared by several subcommands."""

from __future__ import annotations

import argparse

from urctl.models import MODEL_NAMES


def add_model(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model", default="ur5", metavar="NAME",
        help=f"robot model: {', '.join(MODEL_NAMES)} (default ur5)",
    )


def add_json(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print only JSON on stdout")
