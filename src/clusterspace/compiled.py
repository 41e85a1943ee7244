"""The compiled engine: the simulation loop and the Fig. 2 controller as numba kernels.

This module is the only one that imports numba, and nothing imports it at ``import clusterspace``:
:mod:`clusterspace.sim` imports it lazily when ``engine="compiled"`` (or ``"auto"``) runs a mission it
supports. Every kernel is compiled with ``cache=True``, so the compile is paid once per installation (the
cache lives beside the modules in ``__pycache__``) and a second process loads it.

The kernels do per episode exactly what the plain path (:mod:`clusterspace.sim`,
:class:`~clusterspace.controller.ClusterController`) does for a batch, one tick at a time: the truth
history with latency interpolation at the physics rate, tracker noise and dropouts (drawn in Python by
:class:`~clusterspace.sensing.MeasurementNoise`'s rule, so the noise is the plain path's to the bit), the
pose observer, the target and obstacle filters with manoeuvre detection, the profile manager, the PID,
the condition-number scaling and singularity checks, the avoidance fields, formation-preserving
saturation, stall escape, the safety layer, the heading loop and the robots' limits and exact
integration. Episodes run in parallel (``prange``). A run either records every tick (for
:class:`~clusterspace.result.SimResult`) or accumulates each episode's metrics in the loop, keeping no
per-tick arrays (:func:`clusterspace.sim.episode_metrics`, what :func:`clusterspace.simulate_batch` uses
without trajectories). The plain path is the reference: results agree with
it to rounding (the two differ only in the order of a few floating-point sums and in the last bit of
some library functions), see ``tests/test_compiled.py``.

Supported: the fixed-size built-in clusters (``pair``, ``triangle``, ``triangle_leader``, ``square``), whose
scalar kinematics ``*_one`` are generated from the same sympy source as the numpy ones
(:mod:`clusterspace.clusters.codegen`), with every mission type, robot model, tracker setting, obstacle
and avoidance option. :func:`unsupported` names what is not (``polygon`` and user-defined clusters).

:class:`CompiledController` is the compiled controller for one episode, what a real-robot loop calls.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple, TypeVar, cast

import numba
import numpy as np
from numpy.typing import NDArray

from clusterspace.clusters._generated import pair as _pair
from clusterspace.clusters._generated import square as _square
from clusterspace.clusters._generated import triangle as _triangle
from clusterspace.clusters._generated import triangle_leader as _triangle_leader
from clusterspace.clusters.definition import SINGULAR_TOLERANCE, ClusterDefinition
from clusterspace.control import gain_vector
from clusterspace.controller import STALL_FRACTION
from clusterspace.metrics import TARGET_KEYS, obstacle_summary, status_ticks
from clusterspace.missions import Mission, WaypointPath
from clusterspace.result import HELD, NEAR_SINGULAR, OK, SINGULAR, STALE, STALLED
from clusterspace.sensing import NOISE_BLOCK, PoseFilter, TargetFilter

__all__ = ["CLUSTERS", "CompiledController", "CompiledRun", "run_compiled", "unsupported"]

Array = NDArray[np.float64]

prange = numba.prange


_F = TypeVar("_F", bound=Callable[..., Any])


def njit(**options: Any) -> Callable[[_F], _F]:
    """``numba.njit(**options)`` with numpy's floating-point semantics (x/0 is inf or NaN, never an
    exception) and without numba's runtime (``_nrt=False``); typed so that mypy sees the decorated
    function's own signature.

    Without the runtime a kernel cannot allocate (every array comes from Python) and numba counts no
    references: with it, every helper that takes the parameter and state tuples (dozens of arrays each)
    increments and decrements each array's reference count atomically, which cost more than the
    arithmetic. For the same reason the helpers that take those tuples are inlined
    (``inline="always"``): a call that is not inlined passes every array's fields as separate
    arguments."""
    decorator: Callable[[_F], _F] = cast(Any, numba.njit)(error_model="numpy", _nrt=False, **options)
    return decorator


#: The clusters with compiled kinematics, in the order of their kind code.
CLUSTERS: tuple[str, ...] = ("pair", "triangle", "triangle_leader", "square")

MISSION_CODES = {"escort": 0, "patrol": 1, "oriented_escort": 2, "entrapment": 3, "move": 4}

# Scalar parameters: indices into the float vector cfg.f ...
(F_DT, F_LATENCY, F_STALE, F_VMAX, F_VMAX2, F_WMAX, F_ACC, F_ANGACC, F_HGAIN, F_DT_PHYS, F_OBS_GAIN,
 F_TF_Q, F_TF_R, F_TF_BETA, F_TF_THRESHOLD, F_TF_BOOST, F_DFILTER, F_COND, F_GAIN_X, F_GAIN_Y, F_MARGIN,
 F_BRATE, F_ORIENT, F_RATE, F_CSTART, F_CTIME, F_MIN_SPEED, F_TURN_RATE, F_MOVE_SPEED, F_GOAL_T,
 F_POS_NOISE, F_HEAD_NOISE, F_DROPOUT, F_FRAC, F_STALL_FRACTION, F_SIZE) = range(36)
# ... and into the integer vector cfg.i.
(I_N, I_K, I_HAS_TARGET, I_TARGET_FIELD, I_KIND, I_HOLONOMIC, I_REVERSE, I_LAG, I_ESCAPE, I_ROBOT_FIELD,
 I_TYPE, I_HAS_FINAL, I_HAS_SPEED, I_EPISODE_GOALS, I_HAS_HEADINGS, I_WHOLE, I_SUBSTEPS, I_HAS_WAYPOINTS,
 I_SIZE) = range(19)
# Per-episode integer state: indices into state.ints.
J_HIST_NEWEST, J_EST_NEWEST, J_TRAIL, J_SIZE = range(4)


def unsupported(mission: Mission) -> str | None:
    """Why ``mission`` cannot run compiled (a short phrase naming the feature), or None if it can."""
    if mission.cluster not in CLUSTERS:
        return (f"the {mission.cluster!r} cluster (compiled kinematics exist for "
                f"{', '.join(CLUSTERS)} only)")
    return None


# -- parameter, state and output arrays ---------------------------------------------------------------

class _Config(NamedTuple):
    """Everything constant over a run, shared by all episodes."""

    f: Array                       # scalar parameters, see F_*
    i: NDArray[np.int64]           # integer parameters and flags, see I_*
    kp: Array                      # (3n,) PID gains
    ki: Array
    kd: Array
    ilimit: Array                  # (3n,) anti-windup bound on the integral
    angular: NDArray[np.bool_]     # (3n,)
    shape_index: NDArray[np.int64]
    shape: Array
    final_shape: Array
    headings: Array                # (n,)
    fields: Array                  # (F, 6): R, r, ν, ξ, 1/ν², 1/ξ² of the target field and obstacles
    robot_field: Array             # (6,) the robot-robot field (unused without one)
    move_points: Array             # (P, 2) the shared part of a move path
    move_s: Array                  # (P,) arc length at each point


class _State(NamedTuple):
    """Per-episode state of the world and the controller (leading axis: episodes)."""

    poses: Array                   # (B, n, 3) true poses
    body_velocity: Array           # (B, n, 3) true body velocities
    hist: Array                    # (B, H, m, 3) truth history ring
    est: Array                     # (B, n, 3) pose observer
    est_vel: Array
    est_hist: Array                # (B, lag + 1, n, 3)
    est_init: NDArray[np.bool_]    # (B, n)
    last_body: Array               # (B, n, 3)
    pose_age: Array                # (B, n)
    target_age: Array              # (B,)
    tf_x: Array                    # (B, 1 + k, 4) target (0) and obstacle filters
    tf_P: Array                    # (B, 1 + k, 4, 4)
    tf_bias: Array                 # (B, 1 + k, 2)
    tf_init: NDArray[np.bool_]     # (B, 1 + k)
    pid_integral: Array            # (B, 3n)
    pid_previous: Array
    pid_derivative: Array
    pid_started: NDArray[np.bool_]  # (B,)
    saturated: NDArray[np.bool_]
    avoiding: NDArray[np.bool_]
    orientation: Array             # (B,) held θc of the oriented escort
    origin: Array                  # (B, 3) where a move starts
    goal: Array                    # (B, 3) per-episode move goals
    trail: Array                   # (B, W, n, 2)
    ints: NDArray[np.int64]        # (B, J_SIZE) ring indices


class _Work(NamedTuple):
    """Per-episode inputs, outputs and scratch of one controller tick (leading axis: episodes)."""

    robots: Array                  # (B, n, 3) measured poses (NaN: lost)
    target: Array                  # (B, 2) measured target
    obstacles: Array               # (B, k, 2) measured obstacles
    desired: Array                 # (B, 3n) outputs ...
    desired_velocity: Array
    target_estimate: Array         # (B, 4)
    body: Array                    # (B, n, 3)
    world: Array                   # (B, n, 3)
    cluster: Array                 # (B, 3n)
    stalled: NDArray[np.bool_]     # (B, n)
    status: NDArray[np.int8]       # (B,)
    condition: Array               # (B,)
    measured: Array                # (B, m, 3) scratch ...
    R: Array
    error: Array
    cmd: Array
    goal_r: Array                  # (B, 3n)
    poses: Array                   # (B, n, 3)
    rdot: Array                    # (B, 3n) robot velocities from J⁻¹
    push: Array                    # (B, n, 2)
    normal: Array                  # (B, n, M, 2)
    bound: Array                   # (B, n, M)
    near: NDArray[np.bool_]        # (B, n)
    centers: Array                 # (B, F, 2)
    center_velocity: Array         # (B, F, 2)
    fresh: NDArray[np.bool_]       # (B, n)
    update: NDArray[np.bool_]      # (B, n)
    truth: Array                   # (B, m, 3)


class _Tables(NamedTuple):
    """The bodies that move on their own, tabulated at the control ticks and physics substeps."""

    t: Array                       # (T,) tick times
    target_tick: Array             # (T, 3) target pose at the ticks
    target_phys: Array             # (T, S, 3) ... and after each physics substep
    obstacle_tick: Array           # (T, k, 2) obstacles on paths (others: start + t·velocity)
    obstacle_phys: Array           # (T, S, k, 2)
    on_path: NDArray[np.bool_]     # (k,)
    obstacle_start: Array          # (B, k, 2)
    obstacle_velocity: Array       # (B, k, 2)
    phys_t: Array                  # (T, S) substep end times


class _Record(NamedTuple):
    """What :class:`clusterspace.sim._Recorder` records, episode-major ``(B, T, ...)``."""

    robots: Array
    target: Array
    obstacles: Array
    desired: Array
    desired_velocity: Array
    measured_robots: Array
    measured_target: Array
    measured_obstacles: Array
    target_estimate: Array
    commands: Array
    status: NDArray[np.int8]
    condition: Array
    stalled: NDArray[np.bool_]


# -- scalar helpers with numpy's NaN semantics --------------------------------------------------------

@njit(cache=True)
def _hypot(a: float, b: float) -> float:
    """``sqrt(a² + b²)``: within an ulp of ``np.hypot`` for the magnitudes of a simulation (metres, m/s),
    at a fraction of the cost of libm's correctly rounded hypot."""
    return math.sqrt(a * a + b * b)


@njit(cache=True)
def _copy1(dst: Array, src: Array) -> None:
    """``dst[:] = src`` for vectors (an array assignment needs numba's runtime, which the kernels do
    without)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@njit(cache=True)
def _copy2(dst: Array, src: Array) -> None:
    """``dst[:, :] = src`` for matrices."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True)
def _wrap(a: float) -> float:
    """angles.wrap; in [0, 2π) the remainder is exact, so it is skipped there (same bits, faster)."""
    x = a + math.pi
    if 0.0 <= x < 2.0 * math.pi:
        return x - math.pi
    return x % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _maximum(a: float, b: float) -> float:
    """``np.maximum``: NaN if either is NaN."""
    return a if (a >= b or a != a) else b


@njit(cache=True)
def _minimum(a: float, b: float) -> float:
    """``np.minimum``: NaN if either is NaN."""
    return a if (a <= b or a != a) else b


@njit(cache=True)
def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` (NaN stays NaN)."""
    m = x if (x > lo or x != x) else lo
    return m if (m < hi or m != m) else hi


# -- kinematics of the supported clusters --------------------------------------------------------------

_forward_fns = tuple(njit(cache=True)(m.forward_one) for m in (_pair, _triangle, _triangle_leader, _square))
_inverse_fns = tuple(njit(cache=True)(m.inverse_one) for m in (_pair, _triangle, _triangle_leader, _square))
_norm2_fns = tuple(njit(cache=True)(m.jacobian_norm2_one)
                   for m in (_pair, _triangle, _triangle_leader, _square))
_apply_fns = tuple(njit(cache=True)(m.inverse_jacobian_apply_one)
                   for m in (_pair, _triangle, _triangle_leader, _square))
_pair_forward, _triangle_forward, _leader_forward, _square_forward = _forward_fns
_pair_inverse, _triangle_inverse, _leader_inverse, _square_inverse = _inverse_fns
_pair_norm2, _triangle_norm2, _leader_norm2, _square_norm2 = _norm2_fns
_pair_apply, _triangle_apply, _leader_apply, _square_apply = _apply_fns


@njit(cache=True)
def _forward(kind: int, V: Array, out: Array) -> None:
    if kind == 0:
        _pair_forward(V, out)
    elif kind == 1:
        _triangle_forward(V, out)
    elif kind == 2:
        _leader_forward(V, out)
    else:
        _square_forward(V, out)


@njit(cache=True)
def _inverse(kind: int, V: Array, out: Array) -> None:
    if kind == 0:
        _pair_inverse(V, out)
    elif kind == 1:
        _triangle_inverse(V, out)
    elif kind == 2:
        _leader_inverse(V, out)
    else:
        _square_inverse(V, out)


@njit(cache=True)
def _jacobian_norm2(kind: int, R: Array) -> float:
    """‖dC/dR‖²_F at robot poses ``R (3n,)``."""
    total: float
    if kind == 0:
        total = _pair_norm2(R)
    elif kind == 1:
        total = _triangle_norm2(R)
    elif kind == 2:
        total = _leader_norm2(R)
    else:
        total = _square_norm2(R)
    return total


@njit(cache=True)
def _inverse_jacobian_apply(kind: int, C: Array, u: Array, out: Array) -> float:
    """``out = dR/dC(C) u`` (all ``(3n,)``); returns ‖dR/dC‖²_F."""
    total: float
    if kind == 0:
        total = _pair_apply(C, u, out)
    elif kind == 1:
        total = _triangle_apply(C, u, out)
    elif kind == 2:
        total = _leader_apply(C, u, out)
    else:
        total = _square_apply(C, u, out)
    return total


@njit(cache=True)
def _singular(kind: int, R: Array) -> bool:
    """The definitions' ``robot_singularities`` (any condition holds) for one configuration."""
    tol = SINGULAR_TOLERANCE
    if kind == 0:
        return _hypot(R[0] - R[3], R[1] - R[4]) <= tol
    if kind == 1 or kind == 2:
        x1, y1, x2, y2, x3, y3 = R[0], R[1], R[3], R[4], R[6], R[7]
        if _hypot(x2 - x1, y2 - y1) <= tol or _hypot(x3 - x1, y3 - y1) <= tol:
            return True
        if kind == 1:
            return _hypot(x1 - (x1 + x2 + x3) / 3, y1 - (y1 + y2 + y3) / 3) <= tol
        return _hypot((x2 + x3) / 2 - x1, (y2 + y3) / 2 - y1) <= tol
    cx = (((R[0] + R[3]) + R[6]) + R[9]) / 4
    cy = (((R[1] + R[4]) + R[7]) + R[10]) / 4
    for i in range(3):  # noqa: SIM110 - a plain loop compiles to the tightest code
        if _hypot(R[3 * i] - cx, R[3 * i + 1] - cy) <= tol:
            return True
    return False


# -- robots --------------------------------------------------------------------------------------------

@njit(cache=True)
def _limit(command: Array, velocity: Array, f: Array, dt: float) -> None:
    """``velocity = limit_commands(command, velocity, robots, dt)`` in place, ``(n, 3)``."""
    vmax, wmax = f[F_VMAX], f[F_WMAX]
    step = f[F_ACC] * dt
    dw = f[F_ANGACC] * dt
    for i in range(command.shape[0]):
        o0, o1, o2 = command[i, 0], command[i, 1], command[i, 2]
        factor = _minimum(1.0, vmax / _maximum(_hypot(o0, o1), 1e-300))
        o0 *= factor
        o1 *= factor
        o2 = _clip(o2, -wmax, wmax)
        p0, p1, p2 = velocity[i, 0], velocity[i, 1], velocity[i, 2]
        c0, c1 = o0 - p0, o1 - p1
        factor = _minimum(1.0, step / _maximum(_hypot(c0, c1), 1e-300))
        velocity[i, 0] = p0 + c0 * factor
        velocity[i, 1] = p1 + c1 * factor
        velocity[i, 2] = _clip(o2, p2 - dw, p2 + dw)


@njit(cache=True)
def _integrate(poses: Array, body: Array, dt: float) -> None:
    """``poses = integrate(poses, body, dt)`` in place, ``(n, 3)`` (np.sinc as numpy computes it)."""
    for i in range(poses.shape[0]):
        theta = poses[i, 2]
        vf, vl, omega = body[i, 0], body[i, 1], body[i, 2]
        half = 0.5 * omega * dt
        y = math.pi * (half / math.pi)
        if y == 0.0:
            y = 2.220446049250313e-16
        scale = dt * (math.sin(y) / y)
        mid = theta + half
        c, s = math.cos(mid), math.sin(mid)
        poses[i, 0] = poses[i, 0] + scale * (vf * c - vl * s)
        poses[i, 1] = poses[i, 1] + scale * (vf * s + vl * c)
        poses[i, 2] = _wrap(theta + 2.0 * half)


# -- filters -------------------------------------------------------------------------------------------

@njit(cache=True)
def _tf_predict(x: Array, P: Array, dt: float, q: float) -> None:
    """TargetFilter.predict for one filter: ``x (4,)``, ``P (4, 4)``."""
    x[0] = x[0] + dt * x[2]
    x[1] = x[1] + dt * x[3]
    for c in range(4):  # F P (rows 2 and 3 are unchanged), then (F P) Fᵀ (columns 2 and 3 are)
        P[0, c] = P[0, c] + dt * P[2, c]
        P[1, c] = P[1, c] + dt * P[3, c]
    for r in range(4):
        P[r, 0] = P[r, 0] + dt * P[r, 2]
        P[r, 1] = P[r, 1] + dt * P[r, 3]
    q00 = dt**3 / 3 * q
    q02 = dt**2 / 2 * q
    q22 = dt * q
    P[0, 0] += q00
    P[1, 1] += q00
    P[0, 2] += q02
    P[2, 0] += q02
    P[1, 3] += q02
    P[3, 1] += q02
    P[2, 2] += q22
    P[3, 3] += q22


@njit(cache=True)
def _tf_update(x: Array, P: Array, bias: Array, initialised: NDArray[np.bool_], j: int, z0: float,
               z1: float, valid: bool, f: Array) -> None:
    """TargetFilter.update for filter ``j`` of one episode (its arrays ``x (4,)``, ``P (4, 4)``...)."""
    if not valid:
        return
    r, boost = f[F_TF_R], f[F_TF_BOOST]
    if not initialised[j]:
        x[0], x[1], x[2], x[3] = z0, z1, 0.0, 0.0
        P[:, :] = 0.0
        P[0, 0], P[1, 1], P[2, 2], P[3, 3] = r, r, boost, boost
        initialised[j] = True
        return
    i0, i1 = z0 - x[0], z1 - x[1]
    beta = f[F_TF_BETA]
    b0 = (1 - beta) * bias[0] + beta * (i0 / math.sqrt(P[0, 0] + r))
    b1 = (1 - beta) * bias[1] + beta * (i1 / math.sqrt(P[1, 1] + r))
    threshold = f[F_TF_THRESHOLD]
    if abs(b0) > threshold:
        P[2, 2] += boost
        b0 = 0.0
    if abs(b1) > threshold:
        P[3, 3] += boost
        b1 = 0.0
    bias[0], bias[1] = b0, b1
    s00, s01, s10, s11 = P[0, 0] + r, P[0, 1], P[1, 0], P[1, 1] + r
    det = s00 * s11 - s01 * s10
    a00, a01, a10, a11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    p00, p01, p02, p03 = P[0, 0], P[0, 1], P[0, 2], P[0, 3]
    p10, p11, p12, p13 = P[1, 0], P[1, 1], P[1, 2], P[1, 3]
    for row in range(4):
        k0 = P[row, 0] * a00 + P[row, 1] * a10
        k1 = P[row, 0] * a01 + P[row, 1] * a11
        x[row] += k0 * i0 + k1 * i1
        P[row, 0] = P[row, 0] - (k0 * p00 + k1 * p10)
        P[row, 1] = P[row, 1] - (k0 * p01 + k1 * p11)
        P[row, 2] = P[row, 2] - (k0 * p02 + k1 * p12)
        P[row, 3] = P[row, 3] - (k0 * p03 + k1 * p13)


# -- the profile manager (Table I) --------------------------------------------------------------------

@njit(cache=True)
def _path_state(points: Array, s: Array, speed: float, t: float) -> tuple[float, float, float, float]:
    """WaypointPath(points, speed, 0).state(t): position and velocity."""
    count = points.shape[0]
    if count == 1 or s[count - 1] == 0:
        return points[0, 0], points[0, 1], 0.0, 0.0
    travelled = _clip((t - 0.0) * speed, 0.0, s[count - 1])
    seg = 0
    for j in range(count):
        if s[j] <= travelled:
            seg = j
    seg = min(max(seg, 0), count - 2)
    seg_len = s[seg + 1] - s[seg]
    size = _maximum(seg_len, 1e-300)
    d0 = (points[seg + 1, 0] - points[seg, 0]) / size
    d1 = (points[seg + 1, 1] - points[seg, 1]) / size
    p0 = points[seg, 0] + (travelled - s[seg]) * d0
    p1 = points[seg, 1] + (travelled - s[seg]) * d1
    if t >= 0.0 and travelled < s[count - 1]:
        return p0, p1, speed * d0, speed * d1
    return p0, p1, 0.0, 0.0


@njit(cache=True, inline="always")
def _profile(b: int, t: float, cfg: _Config, st: _State, px: float, py: float, vx: float, vy: float,
             moving: bool, C: Array, Cdot: Array) -> None:
    """desired_state for episode ``b``: writes C_d and Ċ_d ``(3n,)``; updates the held orientation."""
    f, q = cfg.f, cfg.i
    n = q[I_N]
    dt = f[F_DT]
    C[:] = 0.0
    Cdot[:] = 0.0
    kind = q[I_TYPE]
    if kind == 4:  # move
        origin = st.origin[b]
        speed = f[F_MOVE_SPEED]
        if q[I_EPISODE_GOALS] == 1 and q[I_HAS_WAYPOINTS] == 0:
            goal = st.goal[b]
            if q[I_HAS_SPEED] == 0:
                C[0], C[1] = goal[0], goal[1]
            else:
                l0, l1 = goal[0] - origin[0], goal[1] - origin[1]
                length = _hypot(l0, l1)
                travelled = min(speed * t, length)
                size = _maximum(length, 1e-300)
                d0, d1 = l0 / size, l1 / size
                C[0] = origin[0] + travelled * d0
                C[1] = origin[1] + travelled * d1
                if speed * t < length:
                    Cdot[0], Cdot[1] = speed * d0, speed * d1
            C[2] = goal[2]
        else:
            points = cfg.move_points
            if q[I_HAS_SPEED] == 0:
                last = points.shape[0] - 1
                C[0], C[1] = points[last, 0], points[last, 1]
            else:
                l0, l1 = points[0, 0] - origin[0], points[0, 1] - origin[1]
                lead_length = _hypot(l0, l1)
                lead_time = lead_length / speed
                sp0, sp1, sv0, sv1 = _path_state(points, cfg.move_s, speed, t - lead_time)
                size = _maximum(lead_length, 1e-300)
                d0, d1 = l0 / size, l1 / size
                if t < lead_time:
                    C[0] = origin[0] + speed * t * d0
                    C[1] = origin[1] + speed * t * d1
                    Cdot[0], Cdot[1] = speed * d0, speed * d1
                else:
                    C[0], C[1], Cdot[0], Cdot[1] = sp0, sp1, sv0, sv1
            C[2] = st.goal[b, 2] if q[I_EPISODE_GOALS] == 1 else f[F_GOAL_T]
    else:
        C[0], C[1] = px, py
        Cdot[0], Cdot[1] = vx, vy
        if kind == 1:  # patrol
            C[2] = _wrap(f[F_ORIENT] + f[F_RATE] * t)
            Cdot[2] = f[F_RATE]
        elif kind == 2:  # oriented escort
            speed = _hypot(vx, vy)
            heading = math.atan2(vx, vy)  # clockwise from +y
            limit = f[F_TURN_RATE] * dt
            step = _clip(_wrap(heading - st.orientation[b]), -f[F_TURN_RATE] * dt, limit)
            if not (moving and speed >= f[F_MIN_SPEED]):
                step = 0.0
            st.orientation[b] = _wrap(st.orientation[b] + step)
            C[2] = st.orientation[b]
            Cdot[2] = step / dt if dt > 0 else 0.0
        else:
            C[2] = f[F_ORIENT]
    index = cfg.shape_index
    progress = 0.0
    if q[I_HAS_FINAL] == 1:
        progress = (t - f[F_CSTART]) / f[F_CTIME]
    for j in range(index.size):
        value, rate = cfg.shape[j], 0.0
        if q[I_HAS_FINAL] == 1:
            final = cfg.final_shape[j]
            if progress >= 1:
                value = final
            elif progress > 0:
                rate = (final - value) / f[F_CTIME]
                value = value + progress * (final - value)
        C[index[j]] = value
        Cdot[index[j]] = rate
    if q[I_HAS_HEADINGS] == 1:
        for i in range(n):
            C[3 + i] = cfg.headings[i]


# -- avoidance (eqs. 27-30) and the safety layer ---------------------------------------------------------

@njit(cache=True)
def _push(x: float, y: float, cx: float, cy: float, field: Array, g0: float, g1: float,
          vmax: float) -> tuple[float, float]:
    """avoidance_velocity of a robot at (x, y) from a field at (cx, cy)."""
    R, r, nu, xi, s0, s1 = field[0], field[1], field[2], field[3], field[4], field[5]
    rel0, rel1 = x - cx, y - cy
    d2 = rel0 * rel0 * s0 + rel1 * rel1 * s1
    R2, r2 = R * R, r * r
    dV = 0.0
    if d2 > r2 and d2 < R2:
        w = d2 - r2
        dV = 2.0 * (d2 - R2) * (R2 - r2) / w**3.0
    grad0 = 2.0 * dV * rel0 * s0
    grad1 = 2.0 * dV * rel1 * s1
    p0, p1 = -g0 * grad0, -g1 * grad1
    factor = _minimum(1.0, vmax / _maximum(_hypot(p0, p1), 1e-300))
    p0 *= factor
    p1 *= factor
    dx, dy = (x - cx) / nu, (y - cy) / xi
    if math.sqrt(dx * dx + dy * dy) <= r:
        n0, n1 = rel0 * s0, rel1 * s1
        size = _hypot(n0, n1)
        if size > 0:
            return vmax * (n0 / _maximum(size, 1e-300)), vmax * (n1 / _maximum(size, 1e-300))
        return vmax * 1.0, vmax * 0.0
    return p0, p1


@njit(cache=True)
def _barrier(x: float, y: float, cx: float, cy: float, field: Array, margin: float,
             rate: float) -> tuple[float, float, float, bool]:
    """barrier_speed_limit: unit normal, bound, and whether the robot is inside the detection region."""
    R, r, nu, xi, s0, s1 = field[0], field[1], field[2], field[3], field[4], field[5]
    rel0, rel1 = x - cx, y - cy
    dx, dy = (x - cx) / nu, (y - cy) / xi
    d = math.sqrt(dx * dx + dy * dy)
    dd = _maximum(d, 1e-12)
    g0, g1 = rel0 * s0 / dd, rel1 * s1 / dd
    gnorm = _hypot(g0, g1)
    if gnorm > 0:
        n0, n1 = g0 / _maximum(gnorm, 1e-300), g1 / _maximum(gnorm, 1e-300)
    else:
        n0, n1 = 1.0, 0.0
    bound = -rate * (d - r - margin) / _maximum(gnorm, 1e-12)
    inside = d < R
    return n0, n1, (bound if inside else -np.inf), inside


@njit(cache=True, inline="always")
def _avoidance(b: int, cfg: _Config, wk: _Work, n_fields: int) -> bool:
    """Pushes, safety constraints and detection of episode ``b``; returns whether any robot is inside a
    detection region (the controller's ``avoiding``)."""
    f = cfg.f
    vmax, g0, g1 = f[F_VMAX], f[F_GAIN_X], f[F_GAIN_Y]
    margin, rate = f[F_MARGIN], f[F_BRATE]
    poses, centers, cvel = wk.poses[b], wk.centers[b], wk.center_velocity[b]
    push, normal, bound, near = wk.push[b], wk.normal[b], wk.bound[b], wk.near[b]
    n = poses.shape[0]
    robot_field = cfg.i[I_ROBOT_FIELD] == 1
    avoiding = False
    for i in range(n):
        x, y = poses[i, 0], poses[i, 1]
        t0, t1 = 0.0, 0.0
        near_i = False
        for j in range(n_fields):
            cx, cy = centers[j, 0], centers[j, 1]
            if not (math.isfinite(cx) and math.isfinite(cy)):
                cx, cy = 1e9, 1e9
            field = cfg.fields[j]
            rel0, rel1 = x - cx, y - cy
            dx, dy = rel0 / field[2], rel1 / field[3]
            R = field[0]
            if math.sqrt(dx * dx + dy * dy) >= R and rel0 * rel0 * field[4] + rel1 * rel1 * field[5] >= R * R:
                # Outside the detection region: no push, and an inactive constraint (any unit normal).
                normal[i, j, 0], normal[i, j, 1] = 1.0, 0.0
                bound[i, j] = -np.inf
                continue
            p0, p1 = _push(x, y, cx, cy, field, g0, g1, vmax)
            t0 += p0
            t1 += p1
            n0, n1, bd, inside = _barrier(x, y, cx, cy, field, margin, rate)
            normal[i, j, 0], normal[i, j, 1] = n0, n1
            bound[i, j] = bd + (n0 * cvel[j, 0] + n1 * cvel[j, 1])
            near_i = near_i or inside
        if robot_field:
            r0, r1 = 0.0, 0.0
            for other in range(n):
                ox, oy = poses[other, 0], poses[other, 1]
                p0, p1 = _push(x, y, ox, oy, cfg.robot_field, g0, g1, vmax)
                if other == i:
                    p0, p1 = 0.0, 0.0
                r0 += p0
                r1 += p1
                n0, n1, bd, _ = _barrier(x, y, ox, oy, cfg.robot_field, margin, rate)
                normal[i, n_fields + other, 0], normal[i, n_fields + other, 1] = n0, n1
                bound[i, n_fields + other] = -np.inf if other == i else bd
            t0 += r0
            t1 += r1
        factor = _minimum(1.0, vmax / _maximum(_hypot(t0, t1), 1e-300))
        push[i, 0], push[i, 1] = t0 * factor, t1 * factor
        near[i] = near_i
        avoiding = avoiding or near_i
    return avoiding


@njit(cache=True)
def _barrier_forward_speed(v: float, h0: float, h1: float, normal: Array, bound: Array) -> float:
    """controller._barrier_forward_speed for one robot heading ``(h0, h1) = (cos θ, sin θ)``:
    constraints ``normal (M, 2)``, ``bound (M,)``."""
    eps = 1e-6
    lower, upper = -np.inf, np.inf
    blocked = False
    for j in range(bound.size):
        hn = h0 * normal[j, 0] + h1 * normal[j, 1]
        ratio = bound[j] / (hn if abs(hn) > eps else 1.0)
        if hn > eps:
            lower = _maximum(lower, ratio)
        if hn < -eps:
            upper = _minimum(upper, ratio)
        if abs(hn) <= eps and bound[j] > 0:
            blocked = True
    if blocked or lower > upper:
        return 0.0
    return _clip(v, lower, upper)


# -- the controller (Fig. 2) ----------------------------------------------------------------------------

@njit(cache=True, inline="always")
def _hold(b: int, cfg: _Config, st: _State, wk: _Work) -> bool:
    """Observer, filters and measurement ages (ClusterController._hold); returns ``lost_any``."""
    f, q = cfg.f, cfg.i
    n, k = q[I_N], q[I_K]
    dt = f[F_DT]
    robots = wk.robots[b]
    est, init, hist = st.est[b], st.est_init[b], st.est_hist[b]
    # Observer prediction with the commands sent.
    _limit(st.last_body[b], st.est_vel[b], f, dt)
    _integrate(est, st.est_vel[b], dt)
    size = hist.shape[0]
    newest = (st.ints[b, J_EST_NEWEST] + 1) % size
    st.ints[b, J_EST_NEWEST] = newest
    _copy2(hist[newest], est)
    # Correction.
    fresh, update = wk.fresh[b], wk.update[b]
    lost_any = False
    any_update = False
    for i in range(n):
        fresh[i] = (math.isfinite(robots[i, 0]) and math.isfinite(robots[i, 1])
                    and math.isfinite(robots[i, 2]))
        lost_any = lost_any or not fresh[i]
        update[i] = fresh[i] and init[i]
        any_update = any_update or update[i]
        if fresh[i] and not init[i]:
            for c in range(3):
                est[i, c] = robots[i, c]
                for h in range(size):
                    hist[h, i, c] = robots[i, c]
            init[i] = True
    if any_update:
        gain = f[F_OBS_GAIN]
        past = (newest - q[I_LAG]) % size
        for i in range(n):
            i0 = robots[i, 0] - hist[past, i, 0] if update[i] else 0.0
            i1 = robots[i, 1] - hist[past, i, 1] if update[i] else 0.0
            i2 = _wrap(robots[i, 2] - hist[past, i, 2] if update[i] else 0.0)
            est[i, 0] = est[i, 0] + gain * i0
            est[i, 1] = est[i, 1] + gain * i1
            est[i, 2] = _wrap(est[i, 2] + gain * i2)
            for h in range(size):
                hist[h, i, 0] += gain * i0
                hist[h, i, 1] += gain * i1
                hist[h, i, 2] = _wrap(hist[h, i, 2] + gain * i2)
    for i in range(n):
        st.pose_age[b, i] = 0.0 if fresh[i] else st.pose_age[b, i] + dt
    if q[I_HAS_TARGET] == 1:
        z0, z1 = wk.target[b, 0], wk.target[b, 1]
        seen = math.isfinite(z0) and math.isfinite(z1)
        lost_any = lost_any or not seen
        st.target_age[b] = 0.0 if seen else st.target_age[b] + dt
        _tf_predict(st.tf_x[b, 0], st.tf_P[b, 0], dt, f[F_TF_Q])
        _tf_update(st.tf_x[b, 0], st.tf_P[b, 0], st.tf_bias[b, 0], st.tf_init[b], 0,
                   z0 if seen else 0.0, z1 if seen else 0.0, seen, f)
    for j in range(k):
        z0, z1 = wk.obstacles[b, j, 0], wk.obstacles[b, j, 1]
        seen = math.isfinite(z0) and math.isfinite(z1)
        _tf_predict(st.tf_x[b, j + 1], st.tf_P[b, j + 1], dt, f[F_TF_Q])
        _tf_update(st.tf_x[b, j + 1], st.tf_P[b, j + 1], st.tf_bias[b, j + 1], st.tf_init[b], j + 1,
                   z0 if seen else 0.0, z1 if seen else 0.0, seen, f)
    return lost_any


@njit(cache=True, inline="always")
def _control(b: int, t: float, cfg: _Config, st: _State, wk: _Work) -> None:
    """ClusterController.step for episode ``b`` from ``wk.robots/target/obstacles[b]``; writes the
    outputs ``wk.desired, desired_velocity, target_estimate, body, world, cluster, stalled, status,
    condition`` at ``[b]``."""
    f, q = cfg.f, cfg.i
    n, k = q[I_N], q[I_K]
    size = 3 * n
    dt, vmax, wmax = f[F_DT], f[F_VMAX], f[F_WMAX]
    kind = q[I_KIND]
    holonomic = q[I_HOLONOMIC] == 1
    lost_any = _hold(b, cfg, st, wk)
    timeout = f[F_STALE]
    stale = False
    for i in range(n):
        stale = stale or st.pose_age[b, i] > timeout
    if q[I_HAS_TARGET] == 1:
        stale = stale or st.target_age[b] > timeout
    status = HELD if lost_any else OK
    if stale:
        status = STALE

    est, init = st.est[b], st.est_init[b]
    poses, R = wk.poses[b], wk.R[b]
    for i in range(n):
        for c in range(3):
            poses[i, c] = est[i, c] if init[i] else np.nan
            R[3 * i + c] = poses[i, c] if math.isfinite(poses[i, c]) else 0.0
    singular = _singular(kind, R)
    C = wk.cluster[b]
    _forward(kind, R, C)
    for j in range(size):
        if cfg.angular[j]:
            C[j] = _wrap(C[j])

    x, P = st.tf_x[b, 0], st.tf_P[b, 0]
    latency = f[F_LATENCY]
    px, py, vx, vy = x[0] + latency * x[2], x[1] + latency * x[3], x[2], x[3]
    test = wk.target_estimate[b]
    test[0], test[1], test[2], test[3] = px, py, vx, vy
    spread = math.sqrt(_maximum(P[2, 2] + P[3, 3], 0.0) / 2)
    moving = st.tf_init[b, 0] and _hypot(vx, vy) > 2.0 * spread
    Cd, Cdot = wk.desired[b], wk.desired_velocity[b]
    _profile(b, t, cfg, st, px, py, vx, vy, moving, Cd, Cdot)
    error = wk.error[b]
    for j in range(size):
        error[j] = Cd[j] - C[j]
        if cfg.angular[j]:
            error[j] = _wrap(error[j])
    if not holonomic:
        for i in range(n):
            error[3 + i] = 0.0
            Cdot[3 + i] = 0.0

    # PID (pid_step), frozen while saturated or avoiding.
    active = not (stale or singular)
    integrate = active and not (st.saturated[b] or st.avoiding[b])
    started = st.pid_started[b]
    alpha = dt / (f[F_DFILTER] + dt)
    cmd = wk.cmd[b]
    integral, previous, derivative = st.pid_integral[b], st.pid_previous[b], st.pid_derivative[b]
    for j in range(size):
        diff = error[j] - previous[j]
        if cfg.angular[j]:
            diff = _wrap(diff)
        raw_rate = diff / dt if started else 0.0
        new_derivative = derivative[j] + alpha * (raw_rate - derivative[j])
        new_integral = integral[j] + (error[j] * dt if integrate else 0.0)
        new_integral = _clip(new_integral, -cfg.ilimit[j], cfg.ilimit[j])
        command = Cdot[j] + cfg.kp[j] * error[j] + cfg.ki[j] * new_integral + cfg.kd[j] * new_derivative
        if active:
            integral[j] = new_integral
            derivative[j] = new_derivative
            previous[j] = error[j]
            cmd[j] = command
        else:
            cmd[j] = 0.0
    st.pid_started[b] = active

    # Ṙ = J⁻¹ u and κ_F = ‖J‖_F ‖J⁻¹‖_F from the fused generated functions (no 3n x 3n matrices).
    rdot = wk.rdot[b]
    condition = math.sqrt(_jacobian_norm2(kind, R) * _inverse_jacobian_apply(kind, C, cmd, rdot))
    if not math.isfinite(condition):
        condition = np.inf
    threshold = f[F_COND]
    if condition > threshold:
        factor = threshold / condition
        for j in range(size):
            rdot[j] = rdot[j] * factor
        if status == OK:
            status = NEAR_SINGULAR

    # Avoidance fields: the target's (if it has one), then the obstacles' (NaN centre: never seen).
    centers, cvel = wk.centers[b], wk.center_velocity[b]
    m = 0
    if q[I_TARGET_FIELD] == 1:
        centers[0, 0], centers[0, 1], cvel[0, 0], cvel[0, 1] = px, py, vx, vy
        m = 1
    for j in range(k):
        xo = st.tf_x[b, j + 1]
        if st.tf_init[b, j + 1]:
            centers[m + j, 0] = xo[0] + latency * xo[2]
            centers[m + j, 1] = xo[1] + latency * xo[3]
            cvel[m + j, 0], cvel[m + j, 1] = xo[2], xo[3]
        else:
            centers[m + j, 0], centers[m + j, 1] = np.nan, np.nan
            cvel[m + j, 0], cvel[m + j, 1] = 0.0, 0.0
    n_fields = m + k
    st.avoiding[b] = _avoidance(b, cfg, wk, n_fields)
    push, normal, bound, near = wk.push[b], wk.normal[b], wk.bound[b], wk.near[b]

    # One scale for the whole cluster command keeps the formation (formation_scale).
    scale = np.inf
    for i in range(n):
        u0, u1, a0, a1 = rdot[3 * i], rdot[3 * i + 1], push[i, 0], push[i, 1]
        uu = u0 * u0 + u1 * u1
        ua = u0 * a0 + u1 * a1
        slack = f[F_VMAX2] - (a0 * a0 + a1 * a1)
        disc = _maximum(ua * ua + uu * _maximum(slack, 0.0), 0.0)
        s = (-ua + math.sqrt(disc)) / _maximum(uu, 1e-18) if uu > 1e-18 else 1.0
        scale = s if i == 0 else _minimum(scale, s)
    scale = _clip(scale, 0.0, 1.0)
    if holonomic:
        spin = 0.0
        for i in range(n):
            spin = abs(rdot[3 * i + 2]) if i == 0 else _maximum(spin, abs(rdot[3 * i + 2]))
        scale = _minimum(scale, wmax / _maximum(spin, 1e-300) if spin > 0 else 1.0)
    st.saturated[b] = scale < 1.0 - 1e-9
    world = wk.world[b]
    for i in range(n):
        world[i, 0] = scale * rdot[3 * i] + push[i, 0]
        world[i, 1] = scale * rdot[3 * i + 1] + push[i, 1]
        world[i, 2] = scale * rdot[3 * i + 2]
    goal_r = wk.goal_r[b]
    any_near = False
    for i in range(n):
        any_near = any_near or near[i]
    if any_near:  # where each robot belongs: only the stall detector needs it, inside a field
        _inverse(kind, Cd, goal_r)

    # Stall detection and escape (ClusterController._escape): compare each position with the one of
    # stall_time ago (NaN until the window has filled: not slow), then store the new one in its place.
    trail = st.trail[b]
    index = st.ints[b, J_TRAIL]
    window = trail.shape[0]
    stalled = wk.stalled[b]
    any_stalled = False
    for i in range(n):
        g0, g1 = goal_r[3 * i] - poses[i, 0], goal_r[3 * i + 1] - poses[i, 1]
        stalled[i] = False
        if near[i]:  # goal_r is current only when some robot is near
            ground = _hypot(poses[i, 0] - trail[index, i, 0], poses[i, 1] - trail[index, i, 1])
            slow = ground < f[F_STALL_FRACTION] * vmax * window * dt
            stalled[i] = slow and _hypot(g0, g1) > 0.5
        trail[index, i, 0], trail[index, i, 1] = poses[i, 0], poses[i, 1]
        any_stalled = any_stalled or stalled[i]
        if stalled[i] and q[I_ESCAPE] == 1:
            tx, ty = -push[i, 1], push[i, 0]
            along = tx * g0 + ty * g1
            side = 1.0 if along > 0 else (-1.0 if along < 0 else (1.0 if along == 0 else along))
            length = _maximum(_hypot(tx, ty), 1e-300)
            world[i, 0] += 0.5 * vmax * side * tx / length
            world[i, 1] += 0.5 * vmax * side * ty / length
    st.ints[b, J_TRAIL] = (index + 1) % window
    if any_stalled and status == OK:
        status = STALLED

    n_constraints = bound.shape[1]
    if holonomic:
        for _ in range(3):  # the safety layer: back into every half-plane n·u >= b
            for i in range(n):
                c0, c1 = 0.0, 0.0
                for j in range(n_constraints):
                    along = normal[i, j, 0] * world[i, 0] + normal[i, j, 1] * world[i, 1]
                    lack = _maximum(bound[i, j] - along, 0.0)
                    c0 += lack * normal[i, j, 0]
                    c1 += lack * normal[i, j, 1]
                world[i, 0] += c0
                world[i, 1] += c1

    # Heading control, the safety layer along the heading, and the robots' limits.
    body = wk.body[b]
    gain = f[F_HGAIN]
    for i in range(n):
        theta = poses[i, 2]
        wx, wy = world[i, 0], world[i, 1]
        cos, sin = math.cos(theta), math.sin(theta)
        forward = wx * cos + wy * sin
        if holonomic:
            body[i, 0], body[i, 1], body[i, 2] = forward, -wx * sin + wy * cos, world[i, 2]
        else:
            err = _wrap(math.atan2(wy, wx) - theta)
            if q[I_REVERSE] == 1:
                if abs(err) > math.pi / 2:
                    err = _wrap(err + math.pi)
            else:
                forward = _maximum(forward, 0.0)
            omega = gain * err if _hypot(wx, wy) > 1e-9 else 0.0
            forward = _barrier_forward_speed(forward, cos, sin, normal[i], bound[i])
            body[i, 0], body[i, 1], body[i, 2] = forward, 0.0, omega
        factor = _minimum(1.0, vmax / _maximum(_hypot(body[i, 0], body[i, 1]), 1e-300))
        body[i, 0] *= factor
        body[i, 1] *= factor
        body[i, 2] = _clip(body[i, 2], -wmax, wmax)

    bad = False
    for i in range(n):
        for c in range(3):
            bad = bad or not math.isfinite(body[i, c])
    singular = singular or bad
    if singular and not stale:
        status = SINGULAR
    if stale or singular:
        body[:, :] = 0.0
        world[:, :] = 0.0
    if singular:
        C[:] = np.nan
    _copy2(st.last_body[b], body)
    wk.status[b] = status
    wk.condition[b] = condition


# -- metrics accumulated in the loop (metrics.compute_metrics without recording) ---------------------------

# Per-episode accumulators: squared sums and counts (index: S_*, then 5 + j for cluster variable j) ...
S_TRACK_X, S_TRACK_Y, S_MEASURED_X, S_MEASURED_Y, S_POSITION, S_VARIABLE = range(6)
# ... minima of squared distances (M_*, then a centre distance and an eq. 27 distance per obstacle) ...
M_TARGET, M_SEPARATION, M_TARGET_CLEARANCE, M_OBSTACLE = range(4)
# ... integers (the six status counts first) ...
(K_STALLED, K_RUN_START, K_SETTLED, K_SETTLE_START, K_DEFORMED, K_OUT_RUN, K_LONGEST_OUT,
 K_SIZE) = range(6, 14)
# ... and floats: the last tick's position error, the largest finite condition number.
L_ERROR_X, L_ERROR_Y, L_CONDITION, L_SIZE = range(4)
# Scalar settings: indices into score.f.
G_TRANSIENT, G_HOLD, G_SIZE = range(3)


class _Score(NamedTuple):
    """What :func:`clusterspace.metrics.compute_metrics` needs, accumulated tick by tick per episode."""

    f: Array                       # (G_SIZE,) settings
    regulated: NDArray[np.bool_]   # (3n,) position, θc and shape: the settling test
    shape: NDArray[np.bool_]       # (3n,) shape variables: the deformation test
    tolerance: Array               # (3n,) settling tolerance of each variable (m or rad)
    sums: Array                    # (B, 5 + 3n) sums of squares
    counts: NDArray[np.int64]      # (B, 5 + 3n)
    mins: Array                    # (B, 3 + 2k) squared distances
    ints: NDArray[np.int64]        # (B, K_SIZE)
    last: Array                    # (B, L_SIZE)
    robots: Array                  # (B, 3n) scratch: true poses, flat
    cluster: Array                 # (B, 3n) scratch: true cluster state
    error: Array                   # (B, 3n) scratch: desired - true cluster state


@njit(cache=True)
def _add_square(sums: Array, counts: NDArray[np.int64], slot: int, value: float) -> None:
    """Add ``value²`` to ``sums[slot]`` and count it, unless it is NaN or infinite (metrics._rms)."""
    if math.isfinite(value):
        sums[slot] += value * value
        counts[slot] += 1


@njit(cache=True)
def _lower(mins: Array, slot: int, value: float) -> None:
    """``mins[slot] = min(mins[slot], value)``, ignoring NaN (metrics._min)."""
    if value < mins[slot]:
        mins[slot] = value


@njit(cache=True, inline="always")
def _score(b: int, tick: int, cfg: _Config, sc: _Score, tb: _Tables, truth: Array, measured: Array,
           wk: _Work) -> None:
    """Add tick ``tick`` of episode ``b`` (true bodies ``truth (m, 3)``, the measurements, and the
    controller's outputs in ``wk``) to the accumulators, as compute_metrics would score it."""
    q = cfg.i
    n, k = q[I_N], q[I_K]
    has_target = q[I_HAS_TARGET] == 1
    size = 3 * n
    t = tb.t[tick]
    after = t >= sc.f[G_TRANSIENT]
    R, C, error = sc.robots[b], sc.cluster[b], sc.error[b]
    sums, counts, mins = sc.sums[b], sc.counts[b], sc.mins[b]
    for i in range(n):
        for c in range(3):
            R[3 * i + c] = truth[i, c]
    _forward(q[I_KIND], R, C)
    Cd = wk.desired[b]
    inside = True
    shape_inside = True
    for j in range(size):
        if cfg.angular[j]:
            C[j] = _wrap(C[j])
        e = Cd[j] - C[j]
        if cfg.angular[j]:
            e = _wrap(e)
        error[j] = e
        ok = abs(e) <= sc.tolerance[j]  # False for NaN
        if sc.regulated[j]:
            inside = inside and ok
        if sc.shape[j]:
            shape_inside = shape_inside and ok
        if after:
            _add_square(sums, counts, S_VARIABLE + j, e)
    if after:
        position2 = error[0] * error[0] + error[1] * error[1]
        if math.isfinite(position2):
            sc.sums[b, S_POSITION] += position2
            sc.counts[b, S_POSITION] += 1
    sc.last[b, L_ERROR_X], sc.last[b, L_ERROR_Y] = error[0], error[1]

    # Settling (formation acquisition) and, after it, deformation: metrics._settling_time/_deformation.
    ints = sc.ints[b]
    settled = ints[K_SETTLED] >= 0
    if settled and not shape_inside:
        ints[K_DEFORMED] += 1
        ints[K_OUT_RUN] += 1
        ints[K_LONGEST_OUT] = max(ints[K_LONGEST_OUT], ints[K_OUT_RUN])
    else:
        ints[K_OUT_RUN] = 0
    if inside:
        if ints[K_RUN_START] < 0:
            ints[K_RUN_START] = tick
        if not settled and t - tb.t[ints[K_RUN_START]] >= sc.f[G_HOLD] - 1e-9:
            ints[K_SETTLED] = tick
            ints[K_SETTLE_START] = ints[K_RUN_START]
    else:
        ints[K_RUN_START] = -1

    # Tracking, distances and clearances.
    if has_target:
        tx, ty = truth[n, 0], truth[n, 1]
        if after:
            _add_square(sums, counts, S_TRACK_X, C[0] - tx)
            _add_square(sums, counts, S_TRACK_Y, C[1] - ty)
            mx, my = 0.0, 0.0
            for i in range(n):
                mx += measured[i, 0]
                my += measured[i, 1]
            _add_square(sums, counts, S_MEASURED_X, mx / n - measured[n, 0])
            _add_square(sums, counts, S_MEASURED_Y, my / n - measured[n, 1])
        for i in range(n):
            r0, r1 = truth[i, 0] - tx, truth[i, 1] - ty
            _lower(mins, M_TARGET, r0 * r0 + r1 * r1)
            if q[I_TARGET_FIELD] == 1:
                field = cfg.fields[0]
                e0, e1 = r0 / field[2], r1 / field[3]
                _lower(mins, M_TARGET_CLEARANCE, e0 * e0 + e1 * e1)
    first_field = q[I_TARGET_FIELD]
    for j in range(k):
        row = n + int(has_target) + j
        field = cfg.fields[first_field + j]
        for i in range(n):
            r0, r1 = truth[i, 0] - truth[row, 0], truth[i, 1] - truth[row, 1]
            e0, e1 = r0 / field[2], r1 / field[3]
            _lower(mins, M_OBSTACLE + j, r0 * r0 + r1 * r1)
            _lower(mins, M_OBSTACLE + k + j, e0 * e0 + e1 * e1)
    for i in range(n):
        for other in range(i + 1, n):
            r0, r1 = truth[i, 0] - truth[other, 0], truth[i, 1] - truth[other, 1]
            _lower(mins, M_SEPARATION, r0 * r0 + r1 * r1)

    # Controller status, stalls and conditioning.
    ints[wk.status[b]] += 1
    any_stalled = False
    for i in range(n):
        any_stalled = any_stalled or wk.stalled[b, i]
    if any_stalled:
        ints[K_STALLED] += 1
    condition = wk.condition[b]
    if math.isfinite(condition) and not condition <= sc.last[b, L_CONDITION]:
        sc.last[b, L_CONDITION] = condition


# -- the simulation loop --------------------------------------------------------------------------------

@njit(cache=True)
def _delayed(hist: Array, newest: int, whole: int, frac: float, out: Array) -> None:
    """TruthHistory.delayed for one episode: ``hist (H, m, 3)`` -> ``out (m, 3)``."""
    size = hist.shape[0]
    a = hist[(newest - whole) % size]
    if frac == 0.0:
        _copy2(out, a)
        return
    b = hist[(newest - whole - 1) % size]
    for j in range(out.shape[0]):
        out[j, 0] = a[j, 0] + frac * (b[j, 0] - a[j, 0])
        out[j, 1] = a[j, 1] + frac * (b[j, 1] - a[j, 1])
        out[j, 2] = _wrap(a[j, 2] + frac * _wrap(b[j, 2] - a[j, 2]))


@njit(cache=True, inline="always")
def _bodies(b: int, tb: _Tables, tick: int, sub: int, poses: Array, has_target: bool,
            out: Array) -> None:
    """The true poses of all tracked bodies ``(m, 3)``: robots, target, obstacles (``sub < 0``: at the
    tick, else after physics substep ``sub``)."""
    n = poses.shape[0]
    _copy2(out[:n], poses)
    row = n
    if has_target:
        _copy1(out[row], tb.target_tick[tick] if sub < 0 else tb.target_phys[tick, sub])
        row += 1
    t = tb.t[tick] if sub < 0 else tb.phys_t[tick, sub]
    for j in range(tb.on_path.size):
        if tb.on_path[j]:
            p = tb.obstacle_tick[tick, j] if sub < 0 else tb.obstacle_phys[tick, sub, j]
            out[row + j, 0], out[row + j, 1] = p[0], p[1]
        else:
            out[row + j, 0] = tb.obstacle_start[b, j, 0] + t * tb.obstacle_velocity[b, j, 0]
            out[row + j, 1] = tb.obstacle_start[b, j, 1] + t * tb.obstacle_velocity[b, j, 1]
        out[row + j, 2] = 0.0


@njit(cache=True, inline="always")
def _record(b: int, tick: int, n: int, k: int, has_target: bool, truth: Array, measured: Array, wk: _Work,
            rec: _Record) -> None:
    """sim._Recorder.record for tick ``tick`` of episode ``b``."""
    for i in range(n):
        for c in range(3):
            rec.robots[b, tick, 3 * i + c] = truth[i, c]
            rec.measured_robots[b, tick, 3 * i + c] = measured[i, c]
    if has_target:
        rec.target[b, tick, 0], rec.target[b, tick, 1] = truth[n, 0], truth[n, 1]
        rec.measured_target[b, tick, 0], rec.measured_target[b, tick, 1] = measured[n, 0], measured[n, 1]
    for o in range(k):
        row = n + int(has_target) + o
        rec.obstacles[b, tick, o, 0], rec.obstacles[b, tick, o, 1] = truth[row, 0], truth[row, 1]
        rec.measured_obstacles[b, tick, o, 0] = measured[row, 0]
        rec.measured_obstacles[b, tick, o, 1] = measured[row, 1]
    _copy1(rec.desired[b, tick], wk.desired[b])
    _copy1(rec.desired_velocity[b, tick], wk.desired_velocity[b])
    _copy1(rec.target_estimate[b, tick], wk.target_estimate[b])
    _copy2(rec.commands[b, tick], wk.body[b])
    rec.status[b, tick] = wk.status[b]
    rec.condition[b, tick] = wk.condition[b]
    _copy1(rec.stalled[b, tick], wk.stalled[b])


@njit(cache=True)
def _episode(b: int, first: int, count: int, cfg: _Config, st: _State, wk: _Work, tb: _Tables,
             normals: Array, uniforms: Array, rec: _Record, sc: _Score, record: bool, score: bool) -> None:
    """Run episode ``b`` over ticks ``first .. first + count`` (one noise block at most), recording the
    ticks into ``rec`` and/or accumulating their metrics into ``sc``."""
    f, q = cfg.f, cfg.i
    n, k = q[I_N], q[I_K]
    has_target = q[I_HAS_TARGET] == 1
    dt_phys = f[F_DT_PHYS]
    noise_xy, noise_h = f[F_POS_NOISE], f[F_HEAD_NOISE]
    dropout = f[F_DROPOUT]
    hist = st.hist[b]
    size = hist.shape[0]
    measured = wk.measured[b]
    truth = wk.truth[b]
    poses, velocity = st.poses[b], st.body_velocity[b]
    for j in range(count):
        tick = first + j
        _delayed(hist, st.ints[b, J_HIST_NEWEST], q[I_WHOLE], f[F_FRAC], measured)
        for body in range(measured.shape[0]):
            lost = uniforms[b, j, body] < dropout
            for c in range(3):
                sigma = noise_h if c == 2 else noise_xy
                measured[body, c] = np.nan if lost else measured[body, c] + normals[b, j, body, c] * sigma
        _copy2(wk.robots[b], measured[:n])
        if has_target:
            wk.target[b, 0], wk.target[b, 1] = measured[n, 0], measured[n, 1]
        for o in range(k):
            row = n + int(has_target) + o
            wk.obstacles[b, o, 0], wk.obstacles[b, o, 1] = measured[row, 0], measured[row, 1]
        t = tb.t[tick]
        _control(b, t, cfg, st, wk)
        _bodies(b, tb, tick, -1, poses, has_target, truth)
        if score:
            _score(b, tick, cfg, sc, tb, truth, measured, wk)
        if record:
            _record(b, tick, n, k, has_target, truth, measured, wk, rec)
        # Physics substeps.
        for s in range(q[I_SUBSTEPS]):
            _limit(wk.body[b], velocity, f, dt_phys)
            _integrate(poses, velocity, dt_phys)
            newest = (st.ints[b, J_HIST_NEWEST] + 1) % size
            st.ints[b, J_HIST_NEWEST] = newest
            _bodies(b, tb, tick, s, poses, has_target, hist[newest])


@njit(cache=True, parallel=True)
def _run_block(first: int, count: int, cfg: _Config, st: _State, wk: _Work, tb: _Tables, normals: Array,
               uniforms: Array, rec: _Record, sc: _Score, record: bool, score: bool) -> None:
    """Every episode over ticks ``first .. first + count``, in parallel."""
    for b in prange(st.poses.shape[0]):
        _episode(int(b), first, count, cfg, st, wk, tb, normals, uniforms, rec, sc, record,  # prange: uint64
                 score)


@njit(cache=True)
def _run_block_serial(first: int, count: int, cfg: _Config, st: _State, wk: _Work, tb: _Tables,
                      normals: Array, uniforms: Array, rec: _Record, sc: _Score, record: bool,
                      score: bool) -> None:
    """_run_block on the calling thread: for one episode, and in a process forked from one whose
    numba thread pool had started (numba's default threading layer does not survive a fork)."""
    for b in range(st.poses.shape[0]):
        _episode(b, first, count, cfg, st, wk, tb, normals, uniforms, rec, sc, record, score)


#: The process that first ran the parallel kernel (its forked children must not).
_parallel_pid: int | None = None


def _block_runner(batch: int) -> Any:
    global _parallel_pid
    if batch == 1 or (_parallel_pid is not None and _parallel_pid != os.getpid()):
        return _run_block_serial
    _parallel_pid = os.getpid()
    return _run_block


@njit(cache=True)
def _controller_call(t: float, cfg: _Config, st: _State, wk: _Work, robots: Array, target: Array,
                     obstacles: Array) -> None:
    """One controller tick of episode 0 from the caller's measurements."""
    _copy2(wk.robots[0], robots)
    _copy1(wk.target[0], target)
    _copy2(wk.obstacles[0], obstacles)
    _control(0, t, cfg, st, wk)


# -- building the arrays ----------------------------------------------------------------------------------

def _field_row(field: Any) -> list[float]:
    return [field.detection, field.avoidance, field.nu, field.xi, 1.0 / field.nu**2, 1.0 / field.xi**2]


def _config(mission: Mission, definition: ClusterDefinition, episode_goals: bool, substeps: int,
            dt_phys: float) -> _Config:
    n = definition.n_robots
    tracker, robots, control, avoidance, spec = (mission.tracker, mission.robots, mission.control,
                                                 mission.avoidance, mission.mission)
    dt = tracker.period
    holonomic = robots.model == "holonomic"
    kp, ki, kd = gain_vector(control, definition.variables, definition.shape_variables, n, holonomic)
    ilimit = np.where(ki > 0, control.integral_limit / np.where(ki > 0, ki, 1.0), 0.0)
    observer = PoseFilter(1, n, robots, dt, tracker.latency, control.estimator_time_constant)
    tf = TargetFilter(1, control.target_process_noise, tracker.position_noise)
    lag = tracker.latency / dt_phys
    whole = math.floor(lag + 1e-9)
    frac = max(lag - whole, 0.0)
    target_field = mission.target is not None and avoidance.target is not None
    fields = ([_field_row(avoidance.target)] if target_field else []) + [_field_row(ob.field)
                                                                           for ob in mission.obstacles]
    points = [tuple(p) for p in (spec.waypoints or ())]
    if spec.goal is not None:
        points.append((spec.goal[0], spec.goal[1]))
    move_points, move_s = np.zeros((1, 2)), np.zeros(1)
    if spec.type == "move" and points:
        move_points, move_s = WaypointPath(tuple((float(x), float(y)) for x, y in points),
                                           spec.speed or 1.0, 0.0)._arrays
    goal_t = spec.goal[2] if spec.goal is not None else spec.orientation
    f = np.zeros(F_SIZE)
    f[[F_DT, F_LATENCY, F_STALE, F_VMAX, F_VMAX2, F_WMAX, F_ACC, F_ANGACC, F_HGAIN, F_DT_PHYS]] = [
        dt, tracker.latency, tracker.stale_timeout, robots.max_speed, robots.max_speed**2,
        robots.max_turn_rate, robots.max_acceleration, robots.max_angular_acceleration, robots.heading_gain,
        dt_phys]
    f[[F_OBS_GAIN, F_TF_Q, F_TF_R, F_TF_BETA, F_TF_THRESHOLD, F_TF_BOOST]] = [
        observer.gain, tf.q, tf.r, min(1.0, dt / tf.window) if dt > 0 else 1.0, tf.threshold, tf.boost]
    f[[F_DFILTER, F_COND, F_GAIN_X, F_GAIN_Y, F_MARGIN, F_BRATE]] = [
        control.derivative_filter, control.condition_threshold, *avoidance.gain, avoidance.margin,
        avoidance.barrier_rate]
    f[[F_ORIENT, F_RATE, F_CSTART, F_CTIME, F_MIN_SPEED, F_TURN_RATE, F_MOVE_SPEED, F_GOAL_T]] = [
        spec.orientation, spec.rate, spec.contract_start, spec.contract_time or 1.0, spec.min_speed,
        spec.turn_rate, spec.speed or 0.0, goal_t]
    f[[F_POS_NOISE, F_HEAD_NOISE, F_DROPOUT, F_FRAC, F_STALL_FRACTION]] = [
        tracker.position_noise, tracker.heading_noise, tracker.dropout, frac, STALL_FRACTION]
    i = np.zeros(I_SIZE, dtype=np.int64)
    i[[I_N, I_K, I_HAS_TARGET, I_TARGET_FIELD, I_KIND, I_HOLONOMIC, I_REVERSE, I_LAG, I_ESCAPE]] = [
        n, len(mission.obstacles), mission.target is not None, target_field,
        CLUSTERS.index(definition.name), holonomic, robots.allow_reverse, observer.lag, avoidance.escape]
    i[[I_ROBOT_FIELD, I_TYPE, I_HAS_FINAL, I_HAS_SPEED, I_EPISODE_GOALS, I_HAS_HEADINGS, I_WHOLE,
       I_SUBSTEPS, I_HAS_WAYPOINTS]] = [
        avoidance.robots is not None, MISSION_CODES[spec.type], spec.final_shape is not None,
        spec.speed is not None, episode_goals, spec.headings is not None, whole, substeps,
        bool(spec.waypoints)]
    shape_index = np.array([definition.index(v) for v in definition.shape_variables], dtype=np.int64)
    return _Config(
        f=f, i=i, kp=kp, ki=ki, kd=kd, ilimit=ilimit, angular=definition.angular, shape_index=shape_index,
        shape=np.asarray(spec.shape, dtype=np.float64),
        final_shape=np.asarray(spec.final_shape or spec.shape, dtype=np.float64),
        headings=np.asarray(spec.headings or (0.0,) * n, dtype=np.float64),
        fields=np.array(fields, dtype=np.float64).reshape(-1, 6),
        robot_field=np.array(_field_row(avoidance.robots) if avoidance.robots is not None else [0.0] * 6),
        move_points=np.ascontiguousarray(move_points, dtype=np.float64),
        move_s=np.ascontiguousarray(move_s, dtype=np.float64))


def _state(mission: Mission, definition: ClusterDefinition, batch: int, bodies0: Array, history: int,
           initial_poses: Array, goals: Array | None) -> _State:
    n, size, k = definition.n_robots, definition.size, len(mission.obstacles)
    dt = mission.tracker.period
    lag = round(mission.tracker.latency / dt)
    window = max(1, round(mission.avoidance.stall_time / dt))
    origin = np.zeros((batch, 3))
    if mission.mission.type == "move":
        origin = definition.raw_forward(initial_poses.reshape(batch, size))[:, :3].copy()
    goal = np.zeros((batch, 3)) if goals is None else np.asarray(goals, dtype=np.float64).copy()
    return _State(
        poses=initial_poses.copy(), body_velocity=np.zeros((batch, n, 3)),
        hist=np.repeat(bodies0[:, None], history, axis=1),
        est=np.zeros((batch, n, 3)), est_vel=np.zeros((batch, n, 3)),
        est_hist=np.zeros((batch, lag + 1, n, 3)),
        est_init=np.zeros((batch, n), dtype=bool), last_body=np.zeros((batch, n, 3)),
        pose_age=np.full((batch, n), np.inf), target_age=np.full(batch, np.inf),
        tf_x=np.zeros((batch, 1 + k, 4)), tf_P=np.zeros((batch, 1 + k, 4, 4)),
        tf_bias=np.zeros((batch, 1 + k, 2)),
        tf_init=np.zeros((batch, 1 + k), dtype=bool),
        pid_integral=np.zeros((batch, size)), pid_previous=np.zeros((batch, size)),
        pid_derivative=np.zeros((batch, size)), pid_started=np.zeros(batch, dtype=bool),
        saturated=np.zeros(batch, dtype=bool), avoiding=np.zeros(batch, dtype=bool),
        orientation=np.full(batch, mission.mission.orientation), origin=origin, goal=goal,
        trail=np.full((batch, window, n, 2), np.nan), ints=np.zeros((batch, J_SIZE), dtype=np.int64))


def _work(cfg: _Config, batch: int, m: int) -> _Work:
    n, k = int(cfg.i[I_N]), int(cfg.i[I_K])
    size = 3 * n
    fields = cfg.fields.shape[0]
    constraints = fields + (n if cfg.i[I_ROBOT_FIELD] else 0)

    def z(*shape: int) -> Array:
        return np.zeros((batch, *shape))

    return _Work(
        robots=z(n, 3), target=z(2), obstacles=z(k, 2), desired=z(size), desired_velocity=z(size),
        target_estimate=z(4), body=z(n, 3), world=z(n, 3), cluster=z(size),
        stalled=np.zeros((batch, n), dtype=bool), status=np.zeros(batch, dtype=np.int8), condition=z(),
        measured=z(m, 3), R=z(size), error=z(size), cmd=z(size),
        goal_r=z(size), poses=z(n, 3), rdot=z(size), push=z(n, 2), normal=z(n, constraints, 2),
        bound=z(n, constraints), near=np.zeros((batch, n), dtype=bool), centers=z(fields, 2),
        center_velocity=z(fields, 2), fresh=np.zeros((batch, n), dtype=bool),
        update=np.zeros((batch, n), dtype=bool), truth=z(m, 3))


def _target_poses(path: WaypointPath, t: Array) -> Array:
    """sim.run_episodes' ``target_body`` at times ``t`` (any shape): ``(..., 3)``."""
    position, velocity = path.state(t)
    heading = np.where(np.any(velocity != 0, axis=-1), np.arctan2(velocity[..., 1], velocity[..., 0]), 0.0)
    return np.concatenate([position, heading[..., None]], axis=-1)


def _new_score(mission: Mission, definition: ClusterDefinition, batch: int) -> _Score:
    """Empty accumulators for ``batch`` episodes, with the mission's scoring settings."""
    size, k = definition.size, len(mission.obstacles)
    params = mission.metrics
    shape = np.zeros(size, dtype=bool)
    shape[[definition.index(v) for v in definition.shape_variables]] = True
    regulated = shape.copy()
    regulated[:3] = True
    tolerance = np.array([params.settling_position if unit == "m" else params.settling_angle
                          for unit in definition.units])
    ints = np.zeros((batch, K_SIZE), dtype=np.int64)
    ints[:, [K_RUN_START, K_SETTLED, K_SETTLE_START]] = -1
    last = np.full((batch, L_SIZE), np.nan)
    last[:, L_CONDITION] = -np.inf
    f = np.zeros(G_SIZE)
    f[[G_TRANSIENT, G_HOLD]] = [params.transient, params.settling_hold]
    return _Score(f=f, regulated=regulated, shape=shape, tolerance=tolerance,
                  sums=np.zeros((batch, S_VARIABLE + size)),
                  counts=np.zeros((batch, S_VARIABLE + size), dtype=np.int64),
                  mins=np.full((batch, M_OBSTACLE + 2 * k), np.inf), ints=ints, last=last,
                  robots=np.zeros((batch, size)), cluster=np.zeros((batch, size)),
                  error=np.zeros((batch, size)))


def _episode_metrics(sc: _Score, b: int, mission: Mission, definition: ClusterDefinition, t: Array,
                     failure: str | None) -> dict[str, Any]:
    """The metrics of episode ``b`` from its accumulators: the keys, order and values (to rounding) of
    :func:`clusterspace.metrics.compute_metrics` on the recorded run."""
    sums, counts, mins, ints, last = sc.sums[b], sc.counts[b], sc.mins[b], sc.ints[b], sc.last[b]
    k = len(mission.obstacles)

    def rms(slot: int) -> float | None:
        return float(np.sqrt(sums[slot] / counts[slot])) if counts[slot] else None

    def least(slot: int, minus: float = 0.0) -> float | None:   # a distance from its square
        return float(math.sqrt(mins[slot]) - minus) if np.isfinite(mins[slot]) else None

    metrics: dict[str, Any] = {"duration": float(t[-1]) if t.size else 0.0, "ticks": int(t.size)}
    if mission.target is not None:
        metrics["tracking_rmse_x"] = rms(S_TRACK_X)
        metrics["tracking_rmse_y"] = rms(S_TRACK_Y)
        both = [metrics["tracking_rmse_x"], metrics["tracking_rmse_y"]]
        metrics["tracking_rmse"] = math.hypot(*both) if None not in both else None
        metrics["measured_tracking_rmse_x"] = rms(S_MEASURED_X)
        metrics["measured_tracking_rmse_y"] = rms(S_MEASURED_Y)
        metrics["min_target_distance"] = least(M_TARGET)
    else:
        metrics.update(dict.fromkeys(TARGET_KEYS))
        final = math.hypot(last[L_ERROR_X], last[L_ERROR_Y])
        metrics["final_position_error"] = float(final) if t.size and math.isfinite(final) else None
    metrics["position_rmse"] = rms(S_POSITION)
    metrics["orientation_rmse"] = rms(S_VARIABLE + 2)
    metrics["shape_rmse"] = {v: rms(S_VARIABLE + definition.index(v)) for v in definition.shape_variables}
    distances = [least(M_OBSTACLE + j) for j in range(k)]
    clearances = [least(M_OBSTACLE + k + j, ob.field.avoidance) for j, ob in enumerate(mission.obstacles)]
    target_clearance = None
    if mission.target is not None and mission.avoidance.target is not None:
        target_clearance = least(M_TARGET_CLEARANCE, mission.avoidance.target.avoidance)
    metrics.update(obstacle_summary(distances, clearances, target_clearance))
    metrics["min_robot_separation"] = least(M_SEPARATION)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    if ints[K_SETTLED] >= 0:   # settled and held: deformation counted from then on
        settling: float | None = float(t[ints[K_SETTLE_START]])
        deformation: dict[str, float | None] = {"deformed_time": float(ints[K_DEFORMED] * dt),
                       "recovery_time": float(ints[K_LONGEST_OUT] * dt)}
    elif ints[K_RUN_START] >= 0:   # inside from then to the end of a shorter run: never deformed
        settling = float(t[ints[K_RUN_START]])
        deformation = {"deformed_time": 0.0, "recovery_time": 0.0}
    else:
        settling = None
        deformation = {"deformed_time": None, "recovery_time": None}
    metrics["settling_time"] = settling
    metrics.update(deformation)
    metrics["status_ticks"] = status_ticks(ints[:K_STALLED])   # the six status counts
    metrics["stalled_time"] = float(ints[K_STALLED]) * mission.tracker.period
    condition = last[L_CONDITION]
    metrics["max_condition_number"] = float(condition) if np.isfinite(condition) else None
    metrics["failure"] = failure
    return metrics


def _draw_slice(generators: Sequence[np.random.Generator], normals: Array, uniforms: Array, start: int,
                stop: int) -> None:
    for b in range(start, stop):
        generators[b].standard_normal(out=normals[b])
        generators[b].random(out=uniforms[b])


#: Threads that draw the noise (numpy releases the GIL while it fills an array), made on first use in a
#: process (a forked child has none of its parent's threads), keyed by process id and thread count.
_noise_pools: dict[tuple[int, int], ThreadPoolExecutor] = {}


def _draw_noise(generators: Sequence[np.random.Generator], normals: Array, uniforms: Array) -> None:
    """The next noise block of every episode, ``normals (B, NOISE_BLOCK, m, 3)`` and ``uniforms (B,
    NOISE_BLOCK, m)``: what MeasurementNoise draws from each episode's own generator, in its order (a
    generator fills ``out`` with the same numbers it would return), split over numba's thread count."""
    batch, workers = len(generators), numba.get_num_threads()
    if batch < 8 or workers == 1:
        _draw_slice(generators, normals, uniforms, 0, batch)
        return
    key = (os.getpid(), workers)
    if key not in _noise_pools:
        _noise_pools[key] = ThreadPoolExecutor(workers, thread_name_prefix="clusterspace-noise")
    edges = np.linspace(0, batch, workers + 1).astype(int)
    jobs = [_noise_pools[key].submit(_draw_slice, generators, normals, uniforms, int(a), int(b))
            for a, b in itertools.pairwise(edges)]
    for job in jobs:
        job.result()


class CompiledRun(NamedTuple):
    """What :func:`run_compiled` returns."""

    record: _Record               # episode-major arrays (B, T, ...); T = 0 when not recording
    t: Array                      # (done,) tick times run
    failure: str | None           # "interrupted at ..." or None
    metrics: list[dict[str, Any]] | None   # per episode, when not recording


def run_compiled(mission: Mission, missions: Sequence[Mission], seeds: Sequence[int], *, ticks: int,
                 substeps: int, initial_poses: Array, obstacle_start: Array, obstacle_velocity: Array,
                 goals: Array | None, progress: Callable[[int, int], None] | None = None,
                 record: bool = True) -> CompiledRun:
    """Run the episodes of :func:`clusterspace.sim.run_episodes` compiled.

    With ``record`` the kernels fill the record (episode-major arrays ``(B, T, ...)``); without it they
    keep no per-tick arrays and accumulate each episode's metrics instead (memory independent of the
    duration). Noise is drawn per episode from ``numpy.random.default_rng(seed)`` exactly as
    :class:`~clusterspace.sensing.MeasurementNoise` draws it.
    """
    reason = unsupported(mission)
    if reason is not None:
        raise ValueError(f"the compiled engine does not support {reason}")
    definition = mission.definition()
    batch, n, k = len(seeds), definition.n_robots, len(mission.obstacles)
    has_target = mission.target is not None
    m = n + int(has_target) + k
    dt = mission.tracker.period
    dt_phys = dt / substeps
    t = np.asarray(np.arange(ticks) * dt, dtype=np.float64)
    phys_t = np.asarray(t[:, None] + (np.arange(substeps) + 1) * dt_phys, dtype=np.float64)
    on_path = np.array([ob.path is not None for ob in mission.obstacles], dtype=bool)
    obstacle_tick, obstacle_phys = np.zeros((ticks, k, 2)), np.zeros((ticks, substeps, k, 2))
    for j, ob in enumerate(mission.obstacles):
        if ob.path is not None:
            obstacle_tick[:, j] = ob.state(t)[0]
            obstacle_phys[:, :, j] = ob.state(phys_t)[0]
    if mission.target is not None:
        target_tick, target_phys = _target_poses(mission.target, t), _target_poses(mission.target, phys_t)
    else:
        target_tick, target_phys = np.zeros((ticks, 3)), np.zeros((ticks, substeps, 3))
    tb = _Tables(t=t, target_tick=target_tick, target_phys=target_phys, obstacle_tick=obstacle_tick,
                 obstacle_phys=obstacle_phys, on_path=on_path,
                 obstacle_start=np.array(obstacle_start, dtype=np.float64).reshape(batch, k, 2),
                 obstacle_velocity=np.array(obstacle_velocity, dtype=np.float64).reshape(batch, k, 2),
                 phys_t=phys_t)
    # bodies(0) as the plain path builds them.
    bodies0 = np.zeros((batch, m, 3))
    bodies0[:, :n] = initial_poses
    if has_target:
        bodies0[:, n] = target_tick[0]
    for j in range(k):
        start = tb.obstacle_start[:, j] + 0.0 * tb.obstacle_velocity[:, j]  # bodies(0.0)
        bodies0[:, n + int(has_target) + j, :2] = obstacle_tick[0, j] if on_path[j] else start
    lag = mission.tracker.latency / dt_phys
    history = math.floor(lag + 1e-9) + 2
    cfg = _config(mission, definition, goals is not None, substeps, dt_phys)
    st = _state(mission, definition, batch, bodies0, history, initial_poses, goals)
    wk = _work(cfg, batch, m)
    size = definition.size
    kept = ticks if record else 0
    rec = _Record(
        robots=np.zeros((batch, kept, size)), target=np.full((batch, kept, 2), np.nan),
        obstacles=np.zeros((batch, kept, k, 2)), desired=np.zeros((batch, kept, size)),
        desired_velocity=np.zeros((batch, kept, size)), measured_robots=np.zeros((batch, kept, size)),
        measured_target=np.full((batch, kept, 2), np.nan), measured_obstacles=np.zeros((batch, kept, k, 2)),
        target_estimate=np.zeros((batch, kept, 4)), commands=np.zeros((batch, kept, n, 3)),
        status=np.zeros((batch, kept), dtype=np.int8), condition=np.zeros((batch, kept)),
        stalled=np.zeros((batch, kept, n), dtype=bool))
    sc = _new_score(mission, definition, batch if not record else 0)
    generators = [np.random.default_rng(seed) for seed in seeds]
    normals = np.empty((batch, NOISE_BLOCK, m, 3))
    uniforms = np.empty((batch, NOISE_BLOCK, m))
    done = 0
    failure = None
    run_block = _block_runner(batch)
    try:
        while done < ticks:
            _draw_noise(generators, normals, uniforms)
            count = min(NOISE_BLOCK, ticks - done)
            run_block(done, count, cfg, st, wk, tb, normals, uniforms, rec, sc, record, not record)
            done += count
            if progress is not None:
                progress(done, ticks)
    except KeyboardInterrupt:
        failure = f"interrupted at t = {done * dt:.2f} s"
    metrics = None if record else [_episode_metrics(sc, b, episode, definition, t[:done], failure)
                                   for b, episode in enumerate(missions)]
    return CompiledRun(rec, t[:done], failure, metrics)


# -- the controller for one episode ----------------------------------------------------------------------

class CompiledController:
    """The compiled Fig. 2 controller of one mission for one episode, run at the tracker rate.

    Equivalent to ``ClusterController(mission, 1).step(...)`` (same state machine, same numbers to
    rounding), at a few microseconds per call. :meth:`step` takes measured robot poses ``(n, 3)``, the
    target's measured position ``(2,)`` (when the mission has a target) and the obstacles' ``(k, 2)``
    (when it has obstacles) — NaN entries count as lost — and returns the body commands ``(n, 3)``
    ``(v_forward, v_lateral, ω)``. After a step, :attr:`status`, :attr:`condition`, :attr:`desired`,
    :attr:`desired_velocity`, :attr:`target_estimate` and :attr:`stalled` describe it (overwritten by the
    next step).
    """

    def __init__(self, mission: Mission, *, initial_poses: Array | None = None) -> None:
        reason = unsupported(mission)
        if reason is not None:
            raise ValueError(f"the compiled controller does not support {reason}")
        self.mission = mission
        self.definition = mission.definition()
        d = self.definition
        self.n, self.k = d.n_robots, len(mission.obstacles)
        self.has_target = mission.target is not None
        poses = np.asarray(mission.initial_poses if initial_poses is None else initial_poses,
                           dtype=np.float64).reshape(1, self.n, 3)
        self._cfg = _config(mission, d, False, 1, mission.tracker.period)
        m = self.n + int(self.has_target) + self.k
        self._st = _state(mission, d, 1, np.zeros((1, m, 3)), 2, poses, None)
        self._wk = _work(self._cfg, 1, m)
        self._no_target = np.zeros(2)
        self._no_obstacles = np.zeros((0, 2))

    def step(self, t: float, robots: Array, target: Array | None = None,
             obstacles: Array | None = None) -> Array:
        """One control tick at time ``t`` (s): body commands ``(n, 3)``."""
        robots = np.asarray(robots, dtype=np.float64)
        if robots.shape != (self.n, 3):
            raise ValueError(f"robots must be the measured poses (n, 3) = ({self.n}, 3), got {robots.shape}")
        if self.has_target:
            if target is None:
                raise ValueError("this mission has a target: pass its measured position (2,)")
            target = np.asarray(target, dtype=np.float64)
            if target.shape != (2,):
                raise ValueError(f"target must be a position (2,), got {target.shape}")
        else:
            target = self._no_target
        if self.k:
            if obstacles is None:
                raise ValueError(f"this mission has {self.k} obstacles: pass their positions (k, 2)")
            obstacles = np.asarray(obstacles, dtype=np.float64)
            if obstacles.shape != (self.k, 2):
                raise ValueError(f"obstacles must be positions (k, 2) = ({self.k}, 2), got {obstacles.shape}")
        else:
            obstacles = self._no_obstacles
        _controller_call(float(t), self._cfg, self._st, self._wk, robots, target, obstacles)
        body: Array = self._wk.body[0].copy()
        return body

    @property
    def status(self) -> int:
        """Status code of the last step (see :data:`clusterspace.result.STATUS_NAMES`)."""
        return int(self._wk.status[0])

    @property
    def condition(self) -> float:
        """κ_F of the last step."""
        return float(self._wk.condition[0])

    @property
    def desired(self) -> Array:
        """Desired cluster state ``(3n,)`` of the last step."""
        value: Array = self._wk.desired[0]
        return value

    @property
    def desired_velocity(self) -> Array:
        """Desired cluster velocity ``(3n,)`` of the last step."""
        value: Array = self._wk.desired_velocity[0]
        return value

    @property
    def target_estimate(self) -> Array:
        """Filtered target ``(x, y, vx, vy)`` of the last step."""
        value: Array = self._wk.target_estimate[0]
        return value

    @property
    def stalled(self) -> NDArray[np.bool_]:
        """Robots held in a local minimum at the last step ``(n,)``."""
        value: NDArray[np.bool_] = self._wk.stalled[0]
        return value
