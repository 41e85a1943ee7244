"""The controller's status codes: what it did at a tick, and why.

Every tick of a run has one code (``SimResult.status``, ``metrics.json`` → ``status_ticks``, the bridge's
monitoring topics); when several apply, the first of this order is reported: ``stopped`` (a stop
request: ``clusterspace pilot``'s e-stop), ``stale`` and then ``singular`` (robots stopped), ``unsafe``
(robots braking), ``held``, ``near_singular``, ``stalled``, ``ok``.
"""

from __future__ import annotations

__all__ = ["HELD", "NEAR_SINGULAR", "OK", "SINGULAR", "STALE", "STALLED", "STATUS_NAMES", "STOPPED", "UNSAFE"]

#: Status names by code.
STATUS_NAMES: tuple[str, ...] = (
    "ok",             # 0: fresh measurements, normal control
    "held",           # 1: a measurement was lost; the observer and filters predict through it
    "stale",          # 2: a measurement is older than tracker.stale_timeout: robots stopped
    "near_singular",  # 3: κ_F(J) above control.condition_threshold: commands scaled down
    "singular",       # 4: the measured configuration is singular: robots stopped
    "stalled",        # 5: a robot is held in a local minimum of the avoidance field: escaping
    "unsafe",         # 6: no command satisfies every safety constraint: the robots brake
    "stopped",        # 7: a stop was requested (Tick.stop, ClusterController.stop): robots stopped
)
OK, HELD, STALE, NEAR_SINGULAR, SINGULAR, STALLED, UNSAFE, STOPPED = range(len(STATUS_NAMES))
