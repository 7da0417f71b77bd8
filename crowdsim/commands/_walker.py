"""``--walker NAME=VALUE``: the MuJoCo walking controller's settings from the command line.

    crowdsim walk --speed 1.3 --walker stance_yaw_moment_cost=0.1
    crowdsim envelope --walker stance_yaw_moment_cost=0.1 --json env.json

Each NAME is a scalar field of robot.gait.WalkerParams (robot.gait.walker_settings); VALUE a
number, or ``none`` where the field may be None.
"""

from __future__ import annotations

import argparse

from crowdsim.errors import UserError
from robot.gait import walker_params


def add_walker_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--walker", action="append", default=[], metavar="NAME=VALUE",
        help="a walking-controller setting over its default (robot.gait.WalkerParams; "
        "repeatable), e.g. stance_yaw_moment_cost=0.1",
    )  # fmt: skip


def walker_settings_of(items: list[str]) -> dict[str, float | None]:
    """The ``--walker`` items as settings; UserError (one line, exit 2) for a bad one.

    >>> walker_settings_of(["stance_yaw_moment_cost=0.1"])
    {'stance_yaw_moment_cost': 0.1}
    """
    out: dict[str, float | None] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UserError(f"--walker {item!r}: expected NAME=VALUE")
        if text.strip().lower() in ("none", "null"):
            value = None
        else:
            try:
                value = float(text)
            except ValueError:
                raise UserError(f"--walker {item!r}: {text!r} is not a number") from None
        if name in out:
            raise UserError(f"--walker {name} given twice")
        out[name] = value
    try:
        walker_params(out)
    except ValueError as exc:
        raise UserError(f"--walker: {exc}") from None
    return out

