"""A live simulation: the simulator's kernels stepped one control tick at a time, with inputs between ticks.

:class:`LiveSession` runs one episode of a mission for as long as its caller steps it — there is no
duration — and :meth:`~LiveSession.step` runs :func:`clusterspace.sim.loop.run`, the kernel
:func:`~clusterspace.sim.simulate` runs, for one tick. Between steps the caller may set the pilot's hook
of the controller (:meth:`~LiveSession.override`, :meth:`~LiveSession.stop`,
:meth:`~LiveSession.restart_path`, as on :class:`~clusterspace.control.controller.ClusterController`).
The noise is drawn per block of :data:`~clusterspace.sensing.tracker.NOISE_BLOCK` ticks and the moving
bodies' tables are made per :data:`~clusterspace.sim.run.TABLE_BLOCK` ticks from the same generator as
``simulate``, so without inputs the first N steps are the first N ticks of ``simulate(mission)``, to the
bit (a test checks it).

Each step records the tick through the loop's own record (a record of one tick) and returns it as a *row*
(``t`` and every channel of :data:`clusterspace.channels.CHANNELS` by name), what
:meth:`clusterspace.io.mcap.RunRecorder.log_tick` takes; with ``keep=True`` the session keeps them and
:meth:`~LiveSession.result` returns the :class:`~clusterspace.result.SimResult` of what ran, with its
metrics accumulated tick by tick as in ``simulate``. ``clusterspace run --live`` and ``clusterspace pilot``
run missions this way.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace._jit import specialised
from clusterspace.clusters import ClusterDefinition
from clusterspace.control.step import restart_path, set_override
from clusterspace.metrics import episode_metrics
from clusterspace.missions import Mission
from clusterspace.result import SimResult
from clusterspace.sensing.tracker import NOISE_BLOCK, draw_noise
from clusterspace.sim import loop
from clusterspace.sim.run import TABLE_BLOCK, _batch, block_tables, build_loop, result, tick_times
from clusterspace.sim.world import Tables

__all__ = ["LiveSession"]

Array = NDArray[np.float64]

class LiveSession:
    """One episode of ``mission`` (with ``seed``, default the mission's), stepped a tick at a time.

    ``keep``: keep every tick for :meth:`result` (memory grows with the ticks run).
    """

    def __init__(self, mission: Mission, seed: int | None = None, *, keep: bool = False,
                 definition: ClusterDefinition | None = None) -> None:
        if seed is not None and seed != mission.seed:
            mission = mission.replace(seed=seed)
        self.mission = mission
        self.definition = definition or mission.definition()
        self.dt = mission.tracker.period
        d = self.definition
        self.n, self.k = d.n_robots, len(mission.obstacles)
        self._lp = build_loop(_batch(mission, [mission.seed]), d, 1)   # a record of one tick
        self._record = loop.named(self._lp.record, self.n, self.k)
        self._generators = [np.random.default_rng(mission.seed)]
        self._tables: Tables = block_tables(mission, self._lp, 0, TABLE_BLOCK)
        self._run: Callable[..., None] = specialised(loop.run, 0, 0, 1, 0, 0, 0, 0, self._lp, self._tables,
                                                     True, 0)
        self.ticks = 0
        self._kept: list[dict[str, Any]] | None = [] if keep else None

    @property
    def t(self) -> float:
        """The time of the next tick (s)."""
        return self.ticks * self.dt

    def override(self, owned: ArrayLike, desired: ArrayLike, velocity: ArrayLike) -> None:
        """The controller's desired variables where ``owned (3n,)`` is True come from ``desired (3n,)`` and
        ``velocity (3n,)`` from the next step on (:meth:`ClusterController.override
        <clusterspace.control.controller.ClusterController.override>`)."""
        set_override(self._lp.tick, owned, desired, velocity, variables=self.definition.variables)

    def stop(self, on: bool = True) -> None:
        """Request (``on``) or release a stop: zero commands to every robot (status ``stopped``)."""
        self._lp.tick.stop[0] = bool(on)

    @property
    def stopping(self) -> bool:
        """Whether a stop is requested."""
        return bool(self._lp.tick.stop[0])

    def restart_path(self) -> None:
        """A move's path starts again from where the cluster is next measured
        (:meth:`~clusterspace.control.controller.ClusterController.restart_path`)."""
        restart_path(self._lp.state)

    @property
    def estimate(self) -> Array:
        """The controller's estimated robot poses ``(n, 3)`` of the last step (as on
        :class:`~clusterspace.control.controller.ClusterController`; a step's ``robots`` are the truth)."""
        value: Array = self._lp.tick.poses[0]
        return value

    @property
    def cluster(self) -> Array:
        """The controller's estimated cluster state ``(3n,)`` of the last step (NaN where singular; a
        step's ``cluster`` is the truth's)."""
        value: Array = self._lp.tick.cluster[0]
        return value

    def step(self) -> dict[str, Any]:
        """Run the next control tick; returns its row (new arrays: ``t`` and every channel by name, what
        :meth:`~clusterspace.io.mcap.RunRecorder.log_tick` takes)."""
        i, lp = self.ticks, self._lp
        if i % TABLE_BLOCK == 0 and i:
            self._tables = block_tables(self.mission, lp, i, TABLE_BLOCK)
        if i % NOISE_BLOCK == 0:
            draw_noise(self._generators, lp.normals, lp.uniforms)
        self._run(0, 0, 1, i, i % NOISE_BLOCK, i % TABLE_BLOCK, 1, lp, self._tables, True, 0)
        self.ticks += 1
        row: dict[str, Any] = {"t": i * self.dt, **{name: array[0, 0].copy()
                                                    for name, array in self._record.items()}}
        row["cluster"] = self.definition.wrap_cluster(self.definition.raw_forward(row["robots"]))
        if self._kept is not None:
            self._kept.append(row)
        return row

    def metrics(self, failure: str | None = None) -> dict[str, Any]:
        """The keys of ``metrics.json`` of the ticks run so far (``failure``: why the run ended early)."""
        end = (self.ticks - 1) * self.dt if self.ticks else 0.0
        return episode_metrics(self._lp.score, 0, self.mission, self.definition, end, self.ticks, self.dt,
                               failure)

    def result(self, failure: str | None = None, ended: str | None = None) -> SimResult:
        """The result of the ticks run so far (a session made with ``keep=True``); ``failure``: why it ended
        early, ``ended``: how (one of :data:`clusterspace.result.ENDINGS`; default ``completed``, or
        ``failed`` with a ``failure``)."""
        if self._kept is None:
            raise ValueError("this session keeps no ticks: make it with keep=True to get its result")
        kept = self._kept
        arrays = {name: np.array([row[name] for row in kept]) for name in self._record}
        return result(self.mission, self.definition, tick_times(self.ticks, self.dt), arrays,
                      self.metrics(failure), failure, ended or ("completed" if failure is None else "failed"))
