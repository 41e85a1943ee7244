"""The cluster pilot: drive a cluster — its centroid, orientation and shape as one object — from a browser,
in simulation or on real robots, or watch a recorded run (``clusterspace pilot``, ``docs/pilot.md``).

- :mod:`.reference`: what the pilot's inputs ask of the desired cluster state, within the robots' limits
  and clear of singular shapes (pure functions);
- :mod:`.session`: the pilot's state (one pilot page, deadman, heartbeat, e-stop latch), turned into the
  controller's hook (``ClusterController.override`` and ``stop``) tick by tick;
- :mod:`.drivers`: the tick loops, a simulation (:class:`~clusterspace.sim.live.LiveSession`) or the ROS 2
  bridge, recording run.mcap with the pilot's inputs;
- :mod:`.replay`: a recorded run played back with a timeline;
- :mod:`.server`: the page, the JSON API and the websocket (Starlette + uvicorn); the page itself is
  ``static/`` (HTML, a script and a style sheet: no download at run time);
- :mod:`.command`: the ``clusterspace pilot`` command.

The pilot adds no control law: the mission's controller — the same kernels as the simulator's — tracks the
desired state the pilot sets, with its saturation, avoidance and safety layer on.
"""
