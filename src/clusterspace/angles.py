"""Angles: wrapping, differences and parsing of mission-file strings such as ``"60deg"``.

All angles inside clusterspace are radians. :func:`wrap` maps to the half-open interval [-π, π); it is
a kernel (:mod:`clusterspace._jit`): a ufunc that broadcasts over arrays, and what every other kernel
calls on scalars.
"""

from __future__ import annotations

import math
import re
from typing import Any

from clusterspace._jit import elementwise

__all__ = ["angle_difference", "parse_angle", "wrap"]

_ANGLE = re.compile(
    r"^\s*(?P<value>[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?)\s*(?P<unit>deg|rad)?\s*(?P<per>/\s*s)?\s*$"
)


@elementwise()
def wrap(angle: Any) -> Any:
    """Wrap an angle (rad, any shape) into [-π, π)."""
    x = angle + math.pi
    if 0.0 <= x < 2.0 * math.pi:  # the remainder is exact there: the same bits, faster
        return x - math.pi
    w = x % (2.0 * math.pi) - math.pi
    if w >= math.pi:  # x an ulp below a multiple of 2π: the remainder rounds up to 2π, outside [-π, π)
        return -math.pi
    return w


@elementwise()
def angle_difference(a: Any, b: Any) -> Any:
    """The wrapped difference ``a - b`` in [-π, π) (rad, broadcasting)."""
    return wrap(a - b)


def parse_angle(value: object, *, rate: bool = False) -> float:
    """Parse a mission-file angle into radians (or rad/s when ``rate``).

    Accepts a number (already radians) or a string ``"<number>deg"`` / ``"<number>rad"``; with
    ``rate=True`` the string may end in ``/s`` (``"6deg/s"``). Raises ``ValueError`` naming the
    accepted forms otherwise.

    >>> round(parse_angle("60deg"), 6)
    1.047198
    >>> parse_angle(0.5)
    0.5
    """
    if isinstance(value, bool):
        raise ValueError(f"expected an angle, got {value!r}")
    if isinstance(value, int | float):
        try:
            result = float(value)
        except OverflowError:   # an integer beyond any float
            raise ValueError(f"expected a finite angle, got an integer of {len(str(value))} digits") from None
    elif isinstance(value, str):
        m = _ANGLE.match(value)
        if m is None or (m.group("per") and not rate):
            forms = '"6deg/s" or "0.1rad/s"' if rate else '"60deg" or "1.05rad"'
            raise ValueError(f"expected an angle in radians or a string like {forms}, got {value!r}")
        number = float(m.group("value"))
        result = math.radians(number) if m.group("unit") == "deg" else number
    else:
        raise ValueError(f"expected an angle (number or string like \"60deg\"), got {value!r}")
    if not math.isfinite(result):
        raise ValueError(f"expected a finite angle, got {value!r}")
    return result
