"""The few elementwise primitives an equation needs beyond arithmetic, for floats and for numpy arrays.

An equation written once takes ``ops`` (SCALAR or ARRAY) and uses only +, -, *, / and these, so the 1 kHz
scalar loop runs it on plain floats (math, no numpy call overhead) and a batch runs the same lines on arrays
with a leading N axis. ``where`` is the branch: on floats it picks one value, on arrays it selects per element
(both sides are computed, so an array branch must be finite or be computed under np.errstate).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


def _where(c: Any, a: Any, b: Any) -> Any:
    return a if c else b


def _any(c: Any) -> bool:
    return bool(c)


@dataclass(frozen=True)
class Elementwise:
    """sqrt, cos, sin, exp, atan2, abs, where(cond, a, b), minimum/maximum of two, any(cond) over all elements."""

    sqrt: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    exp: Callable[[Any], Any]
    atan2: Callable[[Any, Any], Any]
    abs: Callable[[Any], Any]
    where: Callable[[Any, Any, Any], Any]
    minimum: Callable[[Any, Any], Any]
    maximum: Callable[[Any, Any], Any]
    any: Callable[[Any], bool]


SCALAR = Elementwise(math.sqrt, math.cos, math.sin, math.exp, math.atan2, abs, _where, min, max, _any)
ARRAY = Elementwise(np.sqrt, np.cos, np.sin, np.exp, np.arctan2, np.abs, np.where, np.minimum, np.maximum,
                    lambda c: bool(np.any(c)))
