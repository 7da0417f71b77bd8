"""The robots section validates names against the one list each lives in, not a copy."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from crowdsim.prediction_models import PREDICTION_MODELS
from crowdsim.scenario.robots import MpcSpec
from robot.limits import ENVELOPE_NAMES


@pytest.mark.parametrize("name", PREDICTION_MODELS)
def test_every_prediction_name_is_accepted(name: str) -> None:
    assert MpcSpec(prediction=name).prediction == name


@pytest.mark.parametrize("name", ENVELOPE_NAMES)
def test_every_envelope_name_is_accepted(name: str) -> None:
    assert MpcSpec(limits={"envelope": name}).limits.envelope == name


def test_an_unknown_name_lists_the_allowed_ones(monkeypatch) -> None:
    with pytest.raises(ValidationError, match="allowed: " + ", ".join(PREDICTION_MODELS)):
        MpcSpec(prediction="oracle")
    with pytest.raises(ValidationError, match="allowed: " + ", ".join(ENVELOPE_NAMES)):
        MpcSpec(limits={"envelope": "guess"})
    # a name added to the list is valid without touching the schema
    monkeypatch.setattr("crowdsim.scenario.robots.ENVELOPE_NAMES", (*ENVELOPE_NAMES, "extra"))
    assert MpcSpec(limits={"envelope": "extra"}).limits.envelope == "extra"
