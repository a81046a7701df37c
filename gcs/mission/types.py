"""Value types of mission files: numbers, vectors, gains and ids, with the messages a bad
value gets, and the strict base of every block (unknown keys are errors)."""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, WithJsonSchema

from gcs.strict import Strict

__all__ = [
    "Block",
    "GainValue",
    "IntegralGainValue",
    "Number",
    "Positive",
    "PositiveVec3",
    "SysId",
    "Vec2",
    "Vec3",
]


def _is_number(value: Any) -> bool:
    # bool is an int in Python; "true" for a gain is a mistake, not 1.
    return isinstance(value, int | float) and not isinstance(value, bool)


def _as_vector(value: Any, size: int, positive: bool = False) -> tuple[float, ...]:
    """A list of `size` finite numbers (each > 0 if positive) as a tuple; else ValueError."""
    shape = "[x, y]" if size == 2 else "[x, y, z]"
    need = f"a list of {size} finite numbers {shape}" + (", each > 0" if positive else "")
    if not isinstance(value, list | tuple) or len(value) != size:
        raise ValueError(f"must be {need}, got {value!r}")
    if not all(_is_number(v) and math.isfinite(v) for v in value):
        raise ValueError(f"must be {need}, got {value!r}")
    if positive and not all(v > 0 for v in value):
        raise ValueError(f"must be > 0 (each of {shape}), got {list(value)!r}")
    return tuple(float(v) for v in value)


def _vector(size: int, positive: bool = False) -> BeforeValidator:
    return BeforeValidator(lambda value: _as_vector(value, size, positive))


def _gain(value: Any) -> tuple[float, ...]:
    """A gain: one number for all three axes, or [x, y, z]; every entry > 0 (Theorem 1)."""
    if _is_number(value):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"must be > 0, got {value!r}")
        return (float(value),) * 3
    if isinstance(value, list | tuple):
        return _as_vector(value, 3, positive=True)
    raise ValueError(f"must be a number > 0 or a list [x, y, z] of numbers > 0, got {value!r}")


def _integral_gain(value: Any) -> tuple[float, ...]:
    """An integral gain: one number or [x, y, z], every entry >= 0 (0: no integral term)."""
    if _is_number(value):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"must be >= 0, got {value!r}")
        return (float(value),) * 3
    if isinstance(value, list | tuple):
        vec = _as_vector(value, 3)
        if not all(v >= 0 for v in vec):
            raise ValueError(f"must be >= 0 (each of [x, y, z]), got {list(value)!r}")
        return vec
    raise ValueError(f"must be a number >= 0 or a list [x, y, z] of numbers >= 0, "
                     f"got {value!r}")


Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
Vec2 = Annotated[tuple[float, float], _vector(2)]
Vec3 = Annotated[tuple[float, float, float], _vector(3)]
PositiveVec3 = Annotated[tuple[float, float, float], _vector(3, positive=True)]
SysId = Annotated[int, Field(strict=True, ge=1, le=254)]
GainValue = Annotated[
    tuple[float, float, float],
    BeforeValidator(_gain),
    WithJsonSchema(
        {
            "anyOf": [
                {"type": "number", "exclusiveMinimum": 0},
                {
                    "type": "array",
                    "items": {"type": "number", "exclusiveMinimum": 0},
                    "minItems": 3,
                    "maxItems": 3,
                },
            ]
        }
    ),
]

IntegralGainValue = Annotated[
    tuple[float, float, float],
    BeforeValidator(_integral_gain),
    WithJsonSchema(
        {
            "anyOf": [
                {"type": "number", "minimum": 0},
                {
                    "type": "array",
                    "items": {"type": "number", "minimum": 0},
                    "minItems": 3,
                    "maxItems": 3,
                },
            ]
        }
    ),
]


Block = Strict
"""A mission block: unknown keys are errors and defaults are validated too."""
