"""``urctl calibration``: read a robot's factory calibration and save it as cal.toml."""

from __future__ import annotations

import argparse

import numpy as np

from urctl.cli.common import add_json
from urctl.cli.output import console, print_json
from urctl.errors import InvalidInputError
from urctl.models import MODEL_NAMES
from urctl.models import model as get_model


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "calibration",
        help="read the robot's calibrated DH table (primary interface or calibration.conf)",
        description="Read the factory calibration from a controller's primary interface "
        "(--host) or from its calibration.conf file (--from-conf), print it, and save it "
        "as a cal.toml that --calibration FILE on any command reads.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--host", metavar="IP", help="the controller's IP address")
    src.add_argument(
        "--from-conf", metavar="FILE", help="the controller's calibration.conf (needs --model)"
    )
    p.add_argument("--port", type=int, default=30001, help="primary interface port (default 30001)")
    p.add_argument(
        "--model",
        default=None,
        metavar="NAME",
        help=f"robot model: {', '.join(MODEL_NAMES)} (default: the nearest to the table read)",
    )
    p.add_argument(
        "--timeout", type=float, default=5.0, help="seconds to wait for the robot (default 5)"
    )
    p.add_argument("--save", metavar="FILE", help="write the calibration to this cal.toml")
    add_json(p)
    p.set_defaults(func=cmd_calibration)


def cmd_calibration(args: argparse.Namespace) -> int:
    from urctl import calibration
    from urctl.calibration.conf import read_conf
    from urctl.calibration.primary import read_calibration

    if args.host:
        if not (0 < args.port < 65536):
            raise InvalidInputError(f"--port must be 1..65535, got {args.port}")
        if not args.timeout > 0:
            raise InvalidInputError(f"--timeout must be positive, got {args.timeout}")
        m = read_calibration(args.host, args.port, base=args.model, timeout=args.timeout)
        source = f"primary {args.host}:{args.port}"
    else:
        if not args.model:
            raise InvalidInputError(
                "--from-conf needs --model: calibration.conf holds deltas, not the model"
            )
        m = read_conf(args.from_conf, args.model)
        source = f"calibration.conf {args.from_conf}"
    base = calibration.base_name(m)
    nominal = get_model(base)
    if args.save:
        calibration.save(m, args.save, base=base, source=source)
    table = {
        "theta": m.q_offset,
        "a": m.a,
        "d": m.d,
        "alpha": m.alpha,
    }
    deltas = {
        "delta_theta": m.q_offset - nominal.q_offset,
        "delta_a": m.a - nominal.a,
        "delta_d": m.d - nominal.d,
        "delta_alpha": m.alpha - nominal.alpha,
    }
    if args.json:
        print_json({"model": base, "source": source, "saved": args.save, "dh": table, **deltas})
        return 0
    c = console()
    c.print(f"[bold]{base}[/] calibration from {source}")
    c.print("joint      delta_theta     delta_a(mm)     delta_d(mm) delta_alpha")
    for i in range(6):
        c.print(
            f"{i + 1:5d} {deltas['delta_theta'][i]: 15.3e} {1e3 * deltas['delta_a'][i]: 15.4f}"
            f" {1e3 * deltas['delta_d'][i]: 15.4f} {deltas['delta_alpha'][i]: 11.3e}"
        )
    shift = float(np.max(np.abs(np.concatenate([deltas["delta_a"], deltas["delta_d"]]))))
    c.print(f"largest length correction {1e3 * shift:.3f} mm")
    if args.save:
        c.print(f"saved {args.save} (use it with --calibration {args.save})")
    return 0
