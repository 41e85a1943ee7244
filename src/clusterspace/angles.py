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
    """Wrap an angle into [-π, π).

    A ufunc: it broadcasts over arrays of any shape, and other kernels call it on scalars.

    Parameters
    ----------
    angle : float or array_like
        Angle (rad), any shape.

    Returns
    -------
    float or numpy.ndarray
        The angle (rad) in [-π, π), of the shape of ``angle``.

    Examples
    --------
    >>> import math
    >>> import clusterspace as cs
    >>> round(float(cs.wrap(3 * math.pi / 2)), 6)
    -1.570796
    >>> cs.wrap([0.0, math.pi, -math.pi]).round(6).tolist()
    [0.0, -3.141593, -3.141593]
    """
    x = angle + math.pi
    if 0.0 <= x < 2.0 * math.pi:  # the remainder is exact there: the same bits, faster
        return x - math.pi
    w = x % (2.0 * math.pi) - math.pi
    if w >= math.pi:  # x an ulp below a multiple of 2π: the remainder rounds up to 2π, outside [-π, π)
        return -math.pi
    return w


@elementwise()
def angle_difference(a: Any, b: Any) -> Any:
    """The wrapped difference ``a - b`` in [-π, π) (rad, broadcasting).

    Parameters
    ----------
    a, b : float or array_like
        Angles (rad), broadcasting against each other.

    Returns
    -------
    float or numpy.ndarray
        ``wrap(a - b)`` (rad).
    """
    return wrap(a - b)


def parse_angle(value: object, *, rate: bool = False) -> float:
    """Parse a mission-file angle into radians (or rad/s when ``rate``).

    Parameters
    ----------
    value : float or str
        A number (already radians, or rad/s) or a string ``"<number>deg"`` / ``"<number>rad"``; with
        ``rate=True`` the string may end in ``/s`` (``"6deg/s"``).
    rate : bool, optional
        Whether ``value`` is an angular rate (default False).

    Returns
    -------
    float
        The angle (rad), or the rate (rad/s); finite.

    Raises
    ------
    ValueError
        For any other form (naming the accepted ones), or an angle that is not finite.

    Examples
    --------
    >>> import clusterspace as cs
    >>> round(cs.parse_angle("60deg"), 6)
    1.047198
    >>> cs.parse_angle(0.5)
    0.5
    >>> round(cs.parse_angle("6deg/s", rate=True), 6)
    0.10472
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
