"""The one engine: the same source compiled and interpreted gives the same runs; a batch equals its single
runs; the metrics accumulated without trajectories equal those of the recorded run; the live controller
reproduces the simulator's commands; every cluster runs on it."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.metrics import compute_metrics
from clusterspace.missions import MissionSpec, Obstacle
from clusterspace.sensing import TrackerParams
from clusterspace.sim import episode_metrics, run_episodes, simulate

#: Short missions that together reach every stage of the controller, on several clusters.
CASES = textwrap.dedent('''
    import math
    import clusterspace as cs
    from clusterspace.avoidance import AvoidanceParams, ObstacleField
    from clusterspace.missions import MissionSpec, Obstacle, WaypointPath
    from clusterspace.robots import RobotParams
    from clusterspace.sensing import TrackerParams

    escort, move, obstacle = (cs.load_mission(n) for n in ("escort", "move", "obstacle"))
    field = obstacle.obstacles[0].field
    CASES = {
        "escort": (escort, 8.0),
        "lossy": (escort.replace(tracker=TrackerParams(dropout=0.5, stale_timeout=0.3)), 8.0),
        "holonomic": (escort.replace(robots=RobotParams(model="holonomic", max_speed=0.5, max_turn_rate=2.0),
                                     mission=MissionSpec("escort", escort.mission.shape,
                                                         headings=(0.1, -0.2, 0.3))), 8.0),
        "oriented": (cs.load_mission("oriented_escort"), 6.0),
        "robot_field": (move.replace(
            avoidance=AvoidanceParams(robots=ObstacleField(detection=2.5, avoidance=0.3))), 8.0),
        "moving_obstacles": (obstacle.replace(obstacles=(
            Obstacle(field=field, position=(2.0, -1.0), velocity=(-0.05, 0.06)),
            Obstacle(field=field, path=WaypointPath(((1.0, 3.0), (-1.0, -3.0)), speed=0.2, start_time=1.0)))),
            20.0),
        "pair": (escort.replace(cluster="pair", initial_poses=escort.initial_poses[:2],
                                mission=MissionSpec("escort", (2.0,))), 6.0),
        "hexagon": (cs.load_mission("patrol_hexagon"), 4.0),
    }
''')

#: Prints {case: {"metrics": ..., "robots": [...], "commands": [...]}} for CASES, in this interpreter.
RUN = CASES + textwrap.dedent('''
    import json, sys
    import numpy as np
    from clusterspace._jit import JIT
    out = {"jit": JIT}
    for name, (mission, duration) in CASES.items():
        r = cs.simulate(mission, duration=duration)
        out[name] = {"metrics": r.metrics, "robots": r.robots.tolist(), "commands": r.commands.tolist(),
                     "status": r.status.tolist()}
    json.dump(out, sys.stdout, default=lambda x: None)
''')


def _run(jit: bool) -> dict[str, Any]:
    env = {**os.environ, "CLUSTERSPACE_JIT": "1" if jit else "0"}
    done = subprocess.run([sys.executable, "-W", "error", "-c", RUN], env=env, capture_output=True, text=True,
                          check=False, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    result: dict[str, Any] = json.loads(done.stdout)
    assert result.pop("jit") is jit
    return result


def _close(a: Any, b: Any, path: str) -> None:
    """Equal to rounding: numbers to 1e-9 (relative), None/strings/booleans exactly, recursively."""
    if isinstance(a, dict):
        assert list(a) == list(b), path
        for key in a:
            _close(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        np.testing.assert_allclose(np.array(a, dtype=float), np.array(b, dtype=float), rtol=1e-9, atol=1e-9,
                                   err_msg=path)
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), f"{path}: {a} != {b}"
    else:
        assert a == b, path


@pytest.mark.slow
def test_compiled_and_interpreted_runs_of_the_same_source_agree() -> None:
    """CLUSTERSPACE_JIT=0 runs the kernels as Python (for debuggers and coverage): same runs to rounding."""
    compiled, interpreted = _run(True), _run(False)
    assert list(compiled) == list(interpreted)
    for name in compiled:
        _close(compiled[name], interpreted[name], name)
    assert compiled["lossy"]["metrics"]["status_ticks"]["stale"] > 0
    assert compiled["lossy"]["metrics"]["status_ticks"]["held"] > 0
    assert compiled["robot_field"]["metrics"]["min_robot_separation"] > 0.3
    assert compiled["moving_obstacles"]["metrics"]["obstacle_min_distance"][1] is not None


def test_a_batch_equals_its_single_runs() -> None:
    mission = cs.load_mission("obstacle")
    spec = mission.mission
    field = mission.obstacles[0].field
    missions = [mission.replace(initial_poses=tuple((x, y + dy, a) for x, y, a in mission.initial_poses),
                                obstacles=(Obstacle(field=field, position=(0.5, dy),
                                                    velocity=(0.0, 0.02 * dy)),),
                                mission=MissionSpec("move", spec.shape, goal=(6.0, 1.0 + dy, 1.0),
                                                    speed=spec.speed))
                for dy in (0.0, 0.4, -0.3)]
    batch = run_episodes(missions, [1, 2, 3], duration=25.0)
    for k, (episode, result) in enumerate(zip(missions, batch, strict=True)):
        single = simulate(episode, seed=k + 1, duration=25.0)
        np.testing.assert_array_equal(result.robots, single.robots)
        np.testing.assert_array_equal(result.commands, single.commands)
        assert result.metrics == single.metrics


CASES_METRICS = {
    "escort": ("escort", 60.0), "move": ("move", 40.0), "obstacle": ("obstacle", 45.0),
    "escort_square": ("escort_square", 60.0), "patrol_hexagon": ("patrol_hexagon", 30.0),
    "never_settles": ("move", 4.0), "settles_at_the_end": ("move", 12.0),
}


@pytest.mark.parametrize("case", sorted(CASES_METRICS))
def test_metrics_without_trajectories_equal_those_of_the_recorded_run(case: str) -> None:
    name, duration = CASES_METRICS[case]
    mission = cs.load_mission(name)
    recorded = run_episodes(mission, [1, 2], duration=duration)
    accumulated = episode_metrics(mission, [1, 2], duration=duration)
    for result, metrics in zip(recorded, accumulated, strict=True):
        assert metrics == result.metrics
        assert metrics == compute_metrics(result)   # the recorded arrays scored again
    first = accumulated[0]
    if case == "never_settles":
        assert first["settling_time"] is None
        assert first["deformed_time"] is None
    if case == "settles_at_the_end":
        assert first["settling_time"] is not None
        assert first["duration"] - first["settling_time"] < mission.metrics.settling_hold
    if case == "obstacle":
        assert first["deformed_time"] > 0
        assert first["obstacle_clearance"][0] > 0


@pytest.mark.parametrize("name", ["escort", "obstacle", "patrol_hexagon"])
def test_the_live_controller_reproduces_the_simulators_commands(name: str) -> None:
    """ClusterController (what the bridge and the pilot call) fed the measurements of a simulated run
    sends exactly the commands the simulator sent — a move (``obstacle``) starting, as the simulator's,
    at the initial poses (live, it starts where the robots are first measured)."""
    mission = cs.load_mission(name).replace(tracker=TrackerParams(dropout=0.1))
    run = simulate(mission, duration=40.0)
    n = mission.definition().n_robots
    controller = cs.ClusterController(mission, initial_poses=mission.initial_poses)
    for k, t in enumerate(run.t):
        robots = run.measured_robots[k].reshape(n, 3)
        target = run.measured_target[k] if mission.target is not None else None
        obstacles = run.measured_obstacles[k] if mission.obstacles else None
        body = controller.step(float(t), robots, target, obstacles)
        np.testing.assert_array_equal(body, run.commands[k], err_msg=f"tick {k}")
        assert controller.status == run.status[k]
        np.testing.assert_array_equal(controller.desired, run.desired[k])
        assert controller.condition == run.condition[k]


def test_the_live_controller_checks_its_inputs() -> None:
    controller = cs.ClusterController(cs.load_mission("escort"))
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        controller.step(0.0, np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="has a target"):
        controller.step(0.0, np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"position \(2,\)"):
        controller.step(0.0, np.zeros((3, 3)), np.zeros(3))
    readonly = np.zeros((3, 3))
    readonly.flags.writeable = False
    assert controller.step(0.0, readonly, np.zeros(2)).shape == (3, 3)   # any array-like is accepted


def test_importing_clusterspace_compiles_nothing_and_imports_no_ros() -> None:
    code = ("import sys, clusterspace; print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'zenoh', 'foxglove', 'matplotlib', 'sympy')))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.strip() == "[]"


def test_kernels_are_cached_per_source_version() -> None:
    from clusterspace import _jit

    folder = _jit.cache_dir()
    assert folder.name.startswith("kernels-")
    assert folder.is_dir()
    assert any(folder.rglob("*.nbi"))   # the compiled kernels of this test session are on disk
    assert Path(_jit.__file__).name == "_jit.py"


def test_the_cache_folder_follows_what_numbas_cache_is_valid_for(tmp_path: Path) -> None:
    """Another copy of the package (a second clone sharing ~/.cache/clusterspace) and a touched kernel file
    get a folder of their own, so the 'already compiled' marker is never another copy's: numba keys its
    cache files by each source file's path and stamp."""
    import shutil

    from clusterspace import _jit

    copy = tmp_path / "clusterspace"
    shutil.copytree(_jit._PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert _jit._source_hash(copy) != _jit._source_hash(_jit._PACKAGE)
    first = _jit._source_hash(copy)
    assert _jit._source_hash(copy) == first   # the same files, the same folder
    os.utime(copy / "robots.py", ns=(0, 0))   # the same bytes, another time stamp
    assert _jit._source_hash(copy) != first
    first = _jit._source_hash(copy)
    (copy / "cli.py").write_text("# not a kernel module\n")
    assert _jit._source_hash(copy) == first


def test_the_kernel_files_are_found_from_the_source(tmp_path: Path) -> None:
    """Every module holding a kernel, and what it imports at module level, is hashed; the edge is not; a
    kernel module added to a copy of the package is found without a list kept by hand."""
    import shutil

    from clusterspace import _jit

    listed = set(_jit.KERNEL_MODULES)
    for name in ("control/step.py", "sim/loop.py", "safety.py", "qp.py", "clusters/abi.py", "status.py",
                 "missions/spec.py", "sensing/filters.py"):
        assert name in listed, name
    for name in ("cli.py", "io/mcap.py", "viz/scene.py", "ros2/bridge.py", "pilot/session.py",
                 "preflight.py"):
        assert name not in listed, name
    copy = tmp_path / "clusterspace"
    shutil.copytree(_jit._PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "newlaw.py").write_text("from clusterspace._jit import kernel\n"
                                    "from clusterspace import preflight\n\n\n"
                                    "@kernel()\ndef law(x: float) -> float:\n    return x\n")
    found = {p.relative_to(copy).as_posix() for p in _jit.kernel_files(copy)}
    # the package's __init__ (and its _version) runs on the import; preflight's own imports are listed already
    assert found == listed | {"newlaw.py", "__init__.py", "_version.py", "preflight.py"}
    before = _jit._source_hash(copy)
    (copy / "preflight.py").write_text("# changed\n")   # a module the new kernel module imports
    assert _jit._source_hash(copy) != before


def test_the_compile_notice_is_said_when_numba_really_compiles(capsys: pytest.CaptureFixture[str]) -> None:
    """Whatever the cache says, a kernel that numba compiles inside a command is announced, once; a command
    that compiles nothing says nothing."""
    import numba

    from clusterspace._jit import JIT
    from clusterspace.console import CompileNotice

    if not JIT:
        pytest.skip("kernels run as Python")

    @numba.njit(cache=False)
    def fresh(x: float) -> float:
        return 2.0 * x

    @numba.njit(cache=False)
    def second(x: float) -> float:
        return x - 1.0

    notice = CompileNotice()
    with notice.watching():
        pass
    assert capsys.readouterr().err == ""
    with notice.watching():
        assert fresh(1.5) == 3.0
        assert second(1.5) == 0.5
        assert fresh(2.0) == 4.0
    assert capsys.readouterr().err == ("clusterspace: compiling the kernels for this installation (once; "
                                       "about a minute) ...\n")
    with notice.watching():
        assert fresh(3.0) == 6.0   # compiled already
    assert capsys.readouterr().err == ""



def test_nested_inlined_kernels_are_inlined_into_the_kernel_being_compiled(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """``kernel(inline=True)`` inlines a call unless its caller is an inlined kernel being prepared for its
    own inlining: a nested call is then inlined into the kernel compiled, so no inlined kernel is ever
    compiled on its own and every call gives the same result as the Python source. (The test's kernels are not
    cached, or a warm cache would hide a kernel compiled on its own.)"""
    import numba

    from clusterspace import _jit

    if not _jit.JIT:
        pytest.skip("kernels run as Python")
    monkeypatch.setattr(_jit, "_INLINED", set(_jit._INLINED))  # the test's kernels leave the package's set

    def inlined(function: Any) -> Any:
        _jit._INLINED.add(function)
        return numba.njit(inline=_jit._inline_here)(function)

    @inlined
    def leaf(x: float) -> float:
        return x + 1.0 if x > 0.0 else x - 1.0

    @inlined
    def middle(x: float) -> float:
        return 2.0 * leaf(x) + leaf(-x)

    @numba.njit
    def outer(x: float) -> float:
        return middle(x) - leaf(x) * middle(-x)

    compiled = [outer(x) for x in (-2.5, 0.0, 3.0)]
    assert (leaf.signatures, middle.signatures) == ([], [])   # inlined everywhere, never compiled alone
    assert compiled == [outer.py_func(x) for x in (-2.5, 0.0, 3.0)] == [8.75, -6.0, 20.0]

    def stage(x: float) -> float:
        return x

    assert _jit.kernel(inline=True)(stage).targetoptions["inline"] is _jit._inline_here
    assert stage in _jit._INLINED


@pytest.mark.parametrize("plain", [True, False])
def test_a_kernel_called_with_constants_compiles_once_for_plain_ints(plain: bool) -> None:
    """A kernel that kernels call with a constant, or with a counter that starts at a constant, compiles once
    for plain ``int`` arguments (numba's own dispatch, ``plain=False``, compiles it for the constants too)."""
    import numba

    from clusterspace import _jit

    if not _jit.JIT:
        pytest.skip("kernels run as Python")

    def add(x: int, k: int) -> int:
        return x + k

    callee = _jit._typed_plainly(numba.njit(add)) if plain else numba.njit(add)

    @numba.njit
    def caller(x: int) -> int:
        total = 0
        for i in range(3):
            total = callee(total, i) + callee(x, 2)
        return total

    assert caller(1) == 12
    signatures = [(numba.int64, numba.int64)]
    assert (callee.signatures == signatures) is plain, callee.signatures


def test_specialised_entry_points_are_told_apart_by_exactly_what_numba_types() -> None:
    """:func:`clusterspace._jit.specialised` keys its entry points by a quick structural key of the
    arguments: arguments of one shape share a key, and any difference numba's type sees (dtype, dimensions,
    layout, writability, a named tuple's class, an int's width) gives another key."""
    import numba

    from clusterspace import _jit
    from clusterspace.robots import RobotParams
    from clusterspace.safety import SafetyParams, safety_model

    base = np.zeros((3, 4))
    frozen = np.zeros((3, 4))
    frozen.flags.writeable = False
    model = safety_model(SafetyParams(), 0.26, RobotParams().limits(), 0.1)
    variants = [base, np.zeros((3, 4), dtype=np.int64), np.zeros(12), base.T, base[:, ::2], frozen, 1, 2**63,
                1.0, True, (base, 1), (1, base), model, tuple(model), np.float64(1.0)]
    for a in variants:
        for b in variants:
            if _jit._type_key(a) == _jit._type_key(b):
                assert numba.typeof(a) == numba.typeof(b), (a, b)
    assert len({numba.typeof(a) for a in variants}) == len({_jit._type_key(a) for a in variants}) - 1  # 1.0
    assert _jit._type_key(np.ones((3, 4))) == _jit._type_key(base)
    assert _jit._type_key(model._replace(margin=0.3)) == _jit._type_key(model)
