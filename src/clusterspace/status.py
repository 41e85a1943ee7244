"""What a live system reports every tick, by name: the controller's :class:`Status` and the :class:`Safety`
state of the link to the robots. One vocabulary, with codes that do not clash (the controller's from 0,
the link's from 10); files, logs and the pilot's page write the names, the monitoring topics the codes.

A tick's status is what the controller did, and why (``SimResult.status``, ``metrics.json`` →
``status_ticks``, ``run.log``, ``trajectory.csv``, run.mcap); when several apply, the first of this order
is reported: ``stopped`` (a stop request: ``clusterspace pilot``'s e-stop, a bridge holding the robots),
``stale`` and then ``singular`` (robots stopped), ``unsafe`` (robots braking), ``held``,
``near_singular``, ``stalled``, ``ok``. The kernels read the codes as plain ints (:data:`OK`, ...).

A tick's safety state is why the bridge sent what it sent (its log, ``--log`` CSV, summary and monitoring
topics) or, on the pilot's page, why the robots are held (``estop`` and ``heartbeat`` first).
"""

from __future__ import annotations

import enum

__all__ = ["HELD", "NEAR_SINGULAR", "OK", "SINGULAR", "STALE", "STALLED", "STATUS_NAMES", "STOPPED", "UNSAFE",
           "Safety", "Status"]


class Status(enum.IntEnum):
    """The controller's status of a tick (docs/missions.md, "Controller status codes")."""

    ok = 0             # fresh measurements, normal control
    held = 1           # a measurement was lost; the observer and filters predict through it
    stale = 2          # a measurement is older than tracker.stale_timeout: robots stopped
    near_singular = 3  # κ_F(J) above control.condition_threshold: commands scaled down
    singular = 4       # the measured configuration is singular: robots stopped
    stalled = 5        # a robot is held in a local minimum of the avoidance field: escaping
    unsafe = 6         # no command satisfies every safety constraint: the robots brake
    stopped = 7        # a stop was requested (Tick.stop, ClusterController.stop): robots stopped


class Safety(enum.IntEnum):
    """The safety state of the link to the robots at a tick (docs/ros2.md, section 3): ``ok``, or why
    every robot is held at zero. A bridge that holds the robots stops its controller for the tick, so the
    controller knows what was sent."""

    ok = 10            # the controller's commands are sent
    waiting = 11       # some pose has not arrived yet
    stale = 12         # some pose is older than watchdog.pose_timeout
    behind = 13        # the tick's commands were ready later than watchdog.max_lag after its deadline
    estop = 14         # the e-stop topic says true (the pilot's page: its e-stop is engaged)
    fault = 15         # the controller raised
    stopped = 16       # the controller is stopped (ClusterController.stop: the pilot's e-stop or page)
    heartbeat = 17     # the pilot's page: no heartbeat from the pilot for its heartbeat timeout


#: Status names by code: what files write.
STATUS_NAMES: tuple[str, ...] = tuple(s.name for s in Status)
#: The status codes as plain ints, for the kernels.
OK, HELD, STALE, NEAR_SINGULAR, SINGULAR, STALLED, UNSAFE, STOPPED = (int(s) for s in Status)
