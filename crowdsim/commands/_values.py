"""Range checks of numeric command-line values: one line naming the flag and what is allowed.

argparse's ``type=float`` accepts ``nan``, ``inf`` and any magnitude; the schema caps scenario
values, and these give the CLI flags the same caps before anything runs.

>>> check_range("--speed", 0.5, -1.0, 2.0, "m/s")
0.5
>>> check_range("--speed", float("nan"), -1.0, 2.0, "m/s")
Traceback (most recent call last):
...
crowdsim.errors.UserError: --speed nan: must be a number in [-1, 2] m/s
"""

from __future__ import annotations

import math

from crowdsim.errors import UserError


def check_range(
    flag: str, value: float, low: float, high: float, unit: str = "", *, low_open: bool = False
) -> float:
    """``value`` if it is finite and inside [low, high] ((low, high] with ``low_open``)."""
    inside = math.isfinite(value) and (low < value if low_open else low <= value) and value <= high
    if not inside:
        bracket = "(" if low_open else "["
        raise UserError(
            f"{flag} {value:g}: must be a number in {bracket}{low:g}, {high:g}]"
            + (f" {unit}" if unit else "")
        )
    return value
