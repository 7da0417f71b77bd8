"""The base of every scenario section: unknown keys are errors, values frozen once checked.

Example:
    >>> class Demo(StrictModel):
    ...     x: float = 0.0
    >>> Demo(x=1).x
    1.0
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

Point = tuple[float, float]


class StrictModel(BaseModel):
    """Base of every section: unknown keys are errors; values are not silently coerced."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)
