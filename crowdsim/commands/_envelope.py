"""One-line warnings for commands that ask Digit for more than its envelope allows."""

from __future__ import annotations

from robot.limits import DEFAULT_LIMITS, LocomotionLimits

WHERE = "robot/limits.py"


def envelope_warnings(
    speed: float | None = None,
    turn: float | None = None,
    lateral: float | None = None,
    limits: LocomotionLimits = DEFAULT_LIMITS,
    flags: tuple[str, str, str] = ("--speed", "--turn", "--lateral"),
) -> list[str]:
    """A line per value outside ``limits``, naming the flag, the bound and where it is set.

    >>> envelope_warnings(speed=9.0)[0].split(";")[0]
    "warning: --speed 9 m/s is above Digit's envelope: v_sag_max 1.15 m/s (robot/limits.py)"
    """
    checks = [  # (value, outside?, flag, relation, bound name, bound, unit)
        (speed, speed is not None and speed > limits.v_sag_max, flags[0], "above",
         "v_sag_max", limits.v_sag_max, "m/s"),
        (speed, speed is not None and speed < limits.v_sag_min, flags[0], "below",
         "v_sag_min", limits.v_sag_min, "m/s"),
        (turn, turn is not None and abs(turn) > limits.dth_max, flags[1], "beyond",
         "|dth| max", limits.dth_max, "rad/step"),
        (lateral, lateral is not None and abs(lateral) > limits.v_lat_max, flags[2], "beyond",
         "|v_lat| max", limits.v_lat_max, "m/s"),
    ]  # fmt: skip
    return [
        f"warning: {flag} {value:g} {unit} is {relation} Digit's envelope: {name} {bound:g} "
        f"{unit} ({WHERE}); expect it to fall short of the command or to fall"
        for value, outside, flag, relation, name, bound, unit in checks
        if outside
    ]
