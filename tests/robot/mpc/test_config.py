"""MpcConfig's checks: robot/checks.py's one message shape, whole numbers become ints."""

from __future__ import annotations

import numpy as np
import pytest

from robot.mpc import MpcConfig


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"max_iter": 2.5}, "MpcConfig.max_iter 2.5: must be an integer >= 1"),
        ({"horizon": 1}, "MpcConfig.horizon 1: must be an integer >= 2"),
        ({"osqp_polish": 1}, "MpcConfig.osqp_polish 1: must be true or false"),
        ({"gamma": 0.0}, "MpcConfig.gamma 0: must be a number in (0, 1]"),
        ({"tol": float("nan")}, "MpcConfig.tol nan: must be a finite number"),
        ({"input_weights": (1.0, -1.0)},
         "MpcConfig.input_weights (1.0, -1.0): must be 2 finite numbers >= 0"),
        ({"qp_solver": "cplex"}, "MpcConfig.qp_solver 'cplex': must be one of "),
        ({"qp_form": "sparse", "lateral": True},
         "MpcConfig.lateral True: must be false with qp_form sparse"),
        ({"restart_jump": 1.0}, "MpcConfig.restart_jump 1: must be a number > 1"),
    ],
)  # fmt: skip
def test_a_bad_value_is_one_line_naming_the_key(settings: dict, message: str) -> None:
    with pytest.raises(ValueError) as info:
        MpcConfig.from_settings(settings)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_whole_numbers_become_ints_and_defaults_stand() -> None:
    cfg = MpcConfig.from_settings({"max_iter": 5.0, "horizon": np.float64(6)})
    assert cfg.max_iter == 5 and isinstance(cfg.max_iter, int) and cfg.horizon == 6
    assert MpcConfig().lateral is True and MpcConfig(qp_form="sparse").lateral is False
    with pytest.raises(ValueError, match="unknown key 'no_such'"):
        MpcConfig.from_settings({"no_such": 1})
