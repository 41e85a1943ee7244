"""The ``clusterspace`` command: argument parsing, files and exit codes.

User errors (bad input, a singular configuration, a bad mission file) are printed as one line on stderr
and exit with status 2; there is never a traceback for them.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

from clusterspace import __version__
from clusterspace.angles import parse_angle
from clusterspace.clusters import available, cluster
from clusterspace.errors import ClusterspaceError

__all__ = ["main"]

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2 (argparse's default status)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _parse_numbers(text: str, size: int, what: str, angular: Sequence[bool]) -> list[float]:
    """Parse ``"a,b,c;d,e,f"`` into ``size`` numbers; angle entries may be strings like ``60deg``."""
    fields = [f.strip() for f in text.replace(";", ",").split(",") if f.strip()]
    if len(fields) != size:
        raise ValueError(f"{what} needs {size} comma- or semicolon-separated numbers, got {len(fields)}")
    values = []
    for field, is_angle in zip(fields, angular, strict=True):
        if is_angle:
            values.append(parse_angle(field if not _is_number(field) else float(field)))
        else:
            try:
                values.append(float(field))
            except ValueError:
                raise ValueError(f"{what}: {field!r} is not a number") from None
    return values


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _format_rows(names: Sequence[str], values: Sequence[float], units: Sequence[str]) -> str:
    rows = []
    for name, raw, unit in zip(names, values, units, strict=True):
        value = 0.0 if abs(raw) < 5e-12 else float(raw)  # no "-0.000000" from rounding noise
        extra = f"  ({math.degrees(value):9.3f} deg)" if unit == "rad" else ""
        rows.append(f"  {name:<8} {value:12.6f} {unit:<3}{extra}".rstrip())
    return "\n".join(rows)


def _cmd_kinematics(args: argparse.Namespace) -> int:
    tri = cluster(args.cluster_name)
    if args.poses is not None:
        angular = [k % 3 == 2 for k in range(tri.size)]
        R = np.array(_parse_numbers(args.poses, tri.size, "--poses", angular))
        C = tri.forward(R)
    else:
        C_in = np.array(_parse_numbers(args.cluster, tri.size, "--cluster", list(tri.angular)))
        R = tri.inverse(C_in)
        C = tri.forward(R)
    robot_units = ["m", "m", "rad"] * tri.n_robots
    print(f"cluster {tri.name} ({tri.n_robots} robots)")
    print("robot space:")
    print(_format_rows(tri.robot_labels, list(R), robot_units))
    print("cluster space:")
    print(_format_rows(tri.variables, list(C), tri.units))
    print(f"condition number of J: {float(tri.condition_number(R)):.3f}")
    return 0


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="clusterspace",
                     description="Cluster space control for teams of mobile robots.")
    parser.add_argument("--version", action="version", version=f"clusterspace {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    kin = sub.add_parser(
        "kinematics", help="convert robot poses to cluster variables or back",
        description="Print the cluster variables of robot poses (--poses), or the robot poses of a "
                    "cluster state (--cluster), with names and units. Angles are radians, or strings "
                    "like 60deg.")
    group = kin.add_mutually_exclusive_group(required=True)
    group.add_argument("--poses", metavar="POSES",
                       help='robot poses "x1,y1,θ1;x2,y2,θ2;x3,y3,θ3" (m, m, rad)')
    group.add_argument("--cluster", metavar="STATE",
                       help='cluster state "xc,yc,θc,φ1,φ2,φ3,p,q,β" (m and rad)')
    kin.add_argument("--cluster-name", default="triangle", choices=available(),
                     help="cluster definition (default: triangle)")
    kin.set_defaults(func=_cmd_kinematics)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        status: int = args.func(args)
    except (ClusterspaceError, ValueError, KeyError, OSError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"clusterspace: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
