"""Monte Carlo batches: many seeded episodes of one mission, optionally over a grid of parameter values.

:func:`simulate_batch` runs ``len(seeds)`` episodes for every point of the parameter grid ``vary`` and
returns a :class:`BatchResult` of per-episode metrics (the keys of ``metrics.json``), optionally with each
episode's trajectories. An episode's figures equal those of ``cs.simulate(mission, seed)`` for the same
varied mission: episodes never share random streams.

Episodes are split into chunks (``chunk_size``, about 100) that run as one batched simulation each; pass
any :class:`concurrent.futures.Executor` to spread the chunks — a process pool, or a Dask cluster through
``distributed.Client(address).get_executor()``. Without one the chunks run here, one after another.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clusterspace.errors import Interrupted
from clusterspace.missions import MISSION_TYPES, Mission
from clusterspace.parameters import MAX_LENGTH, Spec, spec_of
from clusterspace.result import SimResult
from clusterspace.sim.run import check_run, episode_metrics, run_episodes

__all__ = ["MAX_EPISODES", "BatchResult", "Value", "apply_parameters", "flatten_metrics", "parameter_spec",
           "simulate_batch"]

#: A parameter that is not a mission field: the 1σ (m) of a Gaussian offset added to every robot's initial
#: position, drawn per episode from its own stream (``numpy.random.default_rng([seed, 1])``).
INITIAL_JITTER = "initial_jitter"
INITIAL_JITTER_SPEC = Spec("number", "1σ of the offset of every robot's initial position", "m",
                           "non-negative", high=MAX_LENGTH.value, why=MAX_LENGTH.why)
#: Episodes of one batch at most (seeds × grid points): the table of their metrics is kept in memory.
MAX_EPISODES = 1_000_000


#: The kinds of field a batch varies: numbers (also angles, rates and integers), flags and choices.
VARIABLE_KINDS = ("number", "angle", "rate", "integer", "flag", "choice")
#: A value of a varied field: a number, a flag or the name of a choice.
Value = float | int | bool | str


def _field(obj: Any, path: Sequence[str], key: str) -> dataclasses.Field[Any]:
    """The field at ``path`` of the frozen dataclass ``obj``; ``KeyError`` naming ``key`` when there is
    none."""
    head, rest = path[0], path[1:]
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise KeyError(f"cannot vary {key!r}: {'.'.join(path)} is not inside a parameter section")
    fields = {f.name: f for f in dataclasses.fields(obj)}
    if head not in fields:
        raise KeyError(f"cannot vary {key!r}: {type(obj).__name__} has no field {head!r}; "
                       f"its fields are {', '.join(fields)}")
    return _field(getattr(obj, head), rest, key) if rest else fields[head]


def parameter_spec(mission: Mission, key: str) -> Spec:
    """The spec of the dotted field ``key`` of ``mission`` (``"tracker.latency"``, ``"safety.enabled"``,
    ``"robots.model"``), or :data:`INITIAL_JITTER_SPEC`: its kind, unit and range, what a varied value is
    checked by and what the figures label it with. Raises ``KeyError`` naming the field for an unknown path
    and for a field that cannot be varied (a text, a list of values, a section)."""
    if key == INITIAL_JITTER:
        return INITIAL_JITTER_SPEC
    if key == "seed":
        raise KeyError("cannot vary 'seed': the seeds are the batch's own axis (--seeds and --first-seed; "
                       "seeds= in Python), run at every grid point")
    path = key.split(".")
    kind = mission.mission.kind
    own = {k for t in MISSION_TYPES.values() for k in t.keys}   # the keys only some types take
    if path[0] == "mission" and len(path) == 2 and path[1] in own and path[1] not in kind.keys:
        users = [t.name for t in MISSION_TYPES.values() if path[1] in t.keys]
        raise KeyError(f"cannot vary {key!r}: {kind.article()} mission does not use it (only "
                       f"{', '.join(users)} does)")
    spec = spec_of(_field(mission, path, key))
    if spec is None or spec.kind not in VARIABLE_KINDS or spec.size is not None:
        what = ("a section" if spec is None else "a list of values" if spec.size is not None
                else f"a {spec.kind}")
        raise KeyError(f"cannot vary {key!r}: only numbers, flags and choices can be varied (it is {what})")
    return spec


def _replace_path(obj: Any, path: Sequence[str], value: object) -> Any:
    """``obj`` (a frozen dataclass) with the field at ``path`` set to ``value`` (its own checks run)."""
    head = path[0]
    new = value if len(path) == 1 else _replace_path(getattr(obj, head), path[1:], value)
    return dataclasses.replace(obj, **{head: new})


def apply_parameters(mission: Mission, values: Mapping[str, Value]) -> Mission:
    """``mission`` with dotted fields changed, e.g. ``{"tracker.latency": 0.3, "safety.enabled": False,
    "robots.model": "holonomic"}``.

    Raises ``KeyError`` naming the field for an unknown path or one that cannot be varied
    (:func:`parameter_spec`), and ``ValueError`` for a value the field's spec rejects (``"vary
    'safety.enabled': expected true or false, got 1"``) or the mission's rules do (``physics_rate`` at
    least ``tracker.rate``). :data:`INITIAL_JITTER` is checked here and applied by :func:`simulate_batch`.
    """
    for key, value in values.items():
        spec = parameter_spec(mission, key)
        if isinstance(value, np.generic):
            value = value.item()
        if spec.problem(value) is not None:
            raise ValueError(f"vary {key!r}: expected {spec.expected}, got {value!r}")
        if key == INITIAL_JITTER:
            continue
        if spec.kind in ("number", "angle", "rate"):
            value = float(value)
        mission = _replace_path(mission, key.split("."), value)
    return mission


def _jittered(mission: Mission, seed: int, sigma: float) -> Mission:
    if sigma == 0.0:
        return mission
    rng = np.random.default_rng([seed, 1])
    offsets = rng.normal(0.0, sigma, (len(mission.initial_poses), 2))
    poses = tuple((x + float(dx), y + float(dy), a)
                  for (x, y, a), (dx, dy) in zip(mission.initial_poses, offsets, strict=True))
    return mission.replace(initial_poses=poses)


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metrics as flat columns: ``shape_rmse.p``, ``obstacle_clearance.0``, ``status_ticks.ok``."""
    flat: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten_metrics(value, f"{name}."))
        elif isinstance(value, list | tuple):
            flat.update(flatten_metrics({str(i): v for i, v in enumerate(value)}, f"{name}."))
        else:
            flat[name] = value
    return flat


@dataclasses.dataclass(frozen=True)
class _Chunk:
    missions: tuple[Mission, ...]
    seeds: tuple[int, ...]
    duration: float | None
    keep: bool


def _run_chunk(chunk: _Chunk) -> tuple[list[dict[str, Any]], list[SimResult] | None]:
    """One batched simulation (runs in a worker when an executor is given); without trajectories the
    loop accumulates the metrics and records nothing."""
    if not chunk.keep:
        return episode_metrics(list(chunk.missions), list(chunk.seeds), duration=chunk.duration), None
    results = run_episodes(list(chunk.missions), list(chunk.seeds), duration=chunk.duration)
    return [r.metrics for r in results], results


@dataclasses.dataclass(frozen=True, eq=False)
class BatchResult:
    """Per-episode figures of a batch: episode ``i`` ran ``seeds[i]`` with ``parameters[i]``.

    Parameters
    ----------
    mission : Mission
        The batch's mission (before any grid point's changes).
    seeds : tuple of int
        The seed of every episode.
    parameters : tuple of dict
        The grid point of every episode: dotted field -> value (empty without a grid).
    metrics : tuple of dict
        The metrics of every episode (the keys of ``metrics.json``).
    results : tuple of SimResult, optional
        The episodes' trajectories, when kept (``keep_trajectories``).
    interrupted : str, optional
        ``"interrupted (SIGINT) after N of M episodes"``, or None.
    """

    mission: Mission
    seeds: tuple[int, ...]
    parameters: tuple[dict[str, Value], ...]
    metrics: tuple[dict[str, Any], ...]
    results: tuple[SimResult, ...] | None = None   # trajectories, when kept
    interrupted: str | None = None                  # "interrupted (SIGINT) after N of M episodes", or None

    def __len__(self) -> int:
        return len(self.seeds)

    def table(self) -> dict[str, NDArray[Any]]:
        """Columns of the per-episode table.

        Returns
        -------
        dict of str to numpy.ndarray
            ``episode``, ``seed``, the varied parameters (numbers as float arrays, flags as bool arrays,
            choices as object arrays of their names), the metrics flattened (numbers and flags as float
            arrays with NaN for missing, text as object arrays); copies.
        """
        return {name: column.copy() for name, column in self._columns.items()}

    @functools.cached_property
    def _columns(self) -> dict[str, NDArray[Any]]:
        """:meth:`table`, built once (write_batch and summary both need it)."""
        rows = [{"episode": i, "seed": s, **p, **flatten_metrics(m)}
                for i, (s, p, m) in enumerate(zip(self.seeds, self.parameters, self.metrics, strict=True))]
        names = list(dict.fromkeys(k for row in rows for k in row))
        # exact, as integers: a seed may be any up to 2⁶³ − 1, beyond what a float holds
        columns: dict[str, NDArray[Any]] = {"episode": np.arange(len(rows), dtype=np.int64),
                                            "seed": np.array(self.seeds, dtype=np.int64)}
        for name in names:
            if name in columns:
                continue
            if name in self.varied:   # the values as varied: the same in every row
                kind = parameter_spec(self.mission, name).kind
                dtype = bool if kind == "flag" else object if kind == "choice" else np.float64
                columns[name] = np.array([row[name] for row in rows], dtype=dtype)
                continue
            values = [row.get(name) for row in rows]
            if all(v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in values):
                columns[name] = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
            elif all(isinstance(v, bool) or v is None for v in values):
                columns[name] = np.array([np.nan if v is None else float(v) for v in values])
            else:
                columns[name] = np.array(["" if v is None else str(v) for v in values], dtype=object)
        return columns

    @property
    def failures(self) -> list[tuple[int, str]]:
        """``(episode, reason)`` of every episode that stopped early."""
        return [(i, m["failure"]) for i, m in enumerate(self.metrics) if m.get("failure")]

    @property
    def varied(self) -> tuple[str, ...]:
        """The names of the varied parameters (the keys of ``vary``), in order; empty without a grid."""
        return tuple(self.parameters[0]) if self.parameters else ()

    def points(self) -> list[dict[str, Value]]:
        """The grid points, in the order of the episodes, each once.

        Returns
        -------
        list of dict
            Dotted field -> value, one dict per grid point.
        """
        seen: dict[tuple[Value, ...], dict[str, Value]] = {}
        for p in self.parameters:
            seen.setdefault(tuple(p.values()), p)
        return list(seen.values())

    def summary(self) -> dict[str, Any]:
        """Statistics of every numeric metric, and the failures.

        Mean, standard deviation, extremes and 5/50/95th percentiles of every numeric metric (over the
        episodes where it is defined), and the failures: of all the episodes together and, for a batch over
        a grid, of each grid point.

        Returns
        -------
        dict
            ``episodes``, ``failures``, ``failed_episodes`` and ``metrics`` (name -> ``count``, ``mean``,
            ``std``, ``min``, ``p5``, ``p50``, ``p95``, ``max``); over a grid also ``varied`` and ``points``
            (one entry per point, in grid order, with its ``parameters``).
        """
        pooled = self._summarise(np.ones(len(self), dtype=bool))
        if not self.varied:
            return pooled
        table = self._columns
        points = []
        for point in self.points():
            rows = np.ones(len(self), dtype=bool)
            for name, value in point.items():
                rows &= table[name] == value
            points.append({"parameters": dict(point), **self._summarise(rows)})
        return {**pooled, "varied": list(self.varied), "points": points}

    def _summarise(self, rows: NDArray[np.bool_]) -> dict[str, Any]:
        """:meth:`summary` of the episodes ``rows``."""
        stats: dict[str, dict[str, float | int]] = {}
        skip = {"episode", "seed", *self.varied}
        for name, column in self._columns.items():
            if name in skip or column.dtype == object:
                continue
            values = column[rows]
            values = values[np.isfinite(values)]
            if values.size == 0:
                continue
            p5, p50, p95 = np.percentile(values, [5, 50, 95])
            stats[name] = {"count": int(values.size), "mean": float(values.mean()),
                           "std": float(values.std(ddof=1)) if values.size > 1 else 0.0,
                           "min": float(values.min()), "p5": float(p5), "p50": float(p50),
                           "p95": float(p95), "max": float(values.max())}
        failed = [(i, r) for i, r in self.failures if rows[i]]
        return {"episodes": int(rows.sum()), "failures": len(failed),
                "failed_episodes": [{"episode": i, "reason": r} for i, r in failed],
                "metrics": stats}


def _grid(vary: Mapping[str, Sequence[Value]] | None) -> list[dict[str, Value]]:
    if not vary:
        return [{}]
    keys = list(vary)
    for key, values in vary.items():
        if len(values) == 0:
            raise ValueError(f"vary {key!r}: give at least one value")
    plain = [[v.item() if isinstance(v, np.generic) else v for v in vary[k]] for k in keys]
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*plain)]


def _chunks(items: Sequence[tuple[Mission, int]], size: int) -> Iterator[Sequence[tuple[Mission, int]]]:
    for start in range(0, len(items), size):
        yield items[start:start + size]


def simulate_batch(mission: Mission, seeds: Sequence[int] | int, *,
                   vary: Mapping[str, Sequence[Value]] | None = None, duration: float | None = None,
                   executor: Executor | None = None, chunk_size: int = 100,
                   keep_trajectories: bool = False,
                   progress: Callable[[int, int], None] | None = None) -> BatchResult:
    """Run ``seeds`` for every point of the grid ``vary``.

    The episodes are the Cartesian product of the values times the seeds. Episode order: grid point by grid
    point, seed by seed.

    Parameters
    ----------
    mission : Mission
        The mission every episode runs.
    seeds : sequence of int or int
        The seeds, or a count meaning ``0 .. N-1``.
    vary : mapping of str to sequence, optional
        Dotted mission fields — numbers (``"tracker.position_noise"``, ``"tracker.latency"``,
        ``"control.position.kp"``, ...), flags (``"safety.enabled": [True, False]``) and choices
        (``"robots.model": ["differential_drive", "holonomic"]``) — or ``"initial_jitter"`` (m) to lists of
        values, each checked by the field's spec and the mission's rules (:func:`apply_parameters`).
    duration : float, optional
        The simulated time of every episode (s); default the mission's.
    executor : concurrent.futures.Executor, optional
        Spreads chunks of ``chunk_size`` episodes over workers (default: run them here).
    chunk_size : int, optional
        Episodes simulated together (default 100).
    keep_trajectories : bool, optional
        Keep every episode's :class:`SimResult` in ``results`` (default False: metrics only).
    progress : callable, optional
        Called after every chunk with ``(done, total)`` episodes.

    Returns
    -------
    BatchResult
        The per-episode seeds, grid points and metrics.

    Raises
    ------
    ValueError
        For no seed, more than 1,000,000 episodes, a ``chunk_size`` below 1, or a value a field rejects.
    KeyError
        For a field of ``vary`` that does not exist or cannot be varied.

    Examples
    --------
    >>> import clusterspace as cs
    >>> batch = cs.simulate_batch(cs.load_mission("escort"), 2, vary={"tracker.latency": [0.0, 0.2]},
    ...                           duration=2.0)
    >>> len(batch), batch.seeds, batch.varied
    (4, (0, 1, 0, 1), ('tracker.latency',))
    >>> batch.points()
    [{'tracker.latency': 0.0}, {'tracker.latency': 0.2}]
    >>> batch.summary()["episodes"], batch.failures
    (4, [])
    """
    if isinstance(seeds, int) and seeds > MAX_EPISODES:
        raise ValueError(f"seeds: expected a batch of at most {MAX_EPISODES:,} episodes (seeds × grid "
                         "points)")
    counted = isinstance(seeds, int) and not isinstance(seeds, bool)
    seed_list = check_run(mission, range(seeds) if isinstance(seeds, int) and counted else seeds, duration)
    if len(seed_list) * math.prod(len(v) for v in (vary or {}).values()) > MAX_EPISODES:
        raise ValueError(f"seeds: expected a batch of at most {MAX_EPISODES:,} episodes (seeds × grid "
                         "points)")
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be at least 1, got {chunk_size}")
    points = _grid(vary)
    episodes: list[tuple[Mission, int]] = []
    parameters: list[dict[str, Value]] = []
    for point in points:
        varied = apply_parameters(mission, point)
        sigma = float(point.get(INITIAL_JITTER, 0.0))
        for seed in seed_list:
            episodes.append((_jittered(varied, seed, sigma), seed))
            parameters.append(dict(point))
    # Chunks never mix grid points: a batched simulation shares everything but poses, obstacles and goals.
    per_point = len(seed_list)
    chunks = [_Chunk(tuple(m for m, _ in part), tuple(s for _, s in part), duration, keep_trajectories)
              for p in range(len(points))
              for part in _chunks(episodes[p * per_point:(p + 1) * per_point], chunk_size)]
    if executor is None:
        outputs: Iterator[tuple[list[dict[str, Any]], list[SimResult] | None]] = map(_run_chunk, chunks)
    else:
        futures = [executor.submit(_run_chunk, chunk) for chunk in chunks]   # all submitted at once
        outputs = (future.result() for future in futures)
    metrics: list[dict[str, Any]] = []
    kept: list[SimResult] = []
    interrupted = None
    try:
        for chunk_metrics, chunk_results in outputs:
            metrics += chunk_metrics
            kept += chunk_results or []
            if progress:
                progress(len(metrics), len(episodes))
    except KeyboardInterrupt as exc:   # keep the chunks that completed
        interrupted = (f"interrupted ({Interrupted.name_of(exc)}) after {len(metrics)} of {len(episodes)} "
                       "episodes")
    done = len(metrics)
    return BatchResult(mission=mission, seeds=tuple(s for _, s in episodes[:done]),
                       parameters=tuple(parameters[:done]), metrics=tuple(metrics),
                       results=tuple(kept) if keep_trajectories else None, interrupted=interrupted)


