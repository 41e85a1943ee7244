"""Exceptions that clusterspace raises for user errors.

Every user-facing failure is one of these (or a plain ``ValueError`` for bad array input), carries a
message that says what was expected, and is printed by the CLI as one line with exit status 2.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["EXIT_USAGE", "USER_ERRORS", "ClusterspaceError", "InverseKinematicsError", "MissionError",
           "OneLineParser", "SingularConfigurationError", "report_user_error"]

#: The exit status of a usage error (argparse's own), for bad arguments and bad input alike.
EXIT_USAGE = 2


class ClusterspaceError(Exception):
    """Base class of clusterspace's own exceptions."""


class SingularConfigurationError(ClusterspaceError, ValueError):
    """A robot or cluster configuration where the cluster transform is singular.

    The message names the condition that holds (for the triangle: ``p = 0``, ``q = 0`` or robot 1 at the
    centroid, where θc is undefined) and, for a batch, the first offending index.
    """


class MissionError(ClusterspaceError, ValueError):
    """A mission file or mission specification that cannot be run.

    The message names the file, the key and what was expected.
    """


class InverseKinematicsError(ClusterspaceError, ValueError):
    """Newton's method found no robot poses for a cluster state (not reachable, or too far from the guess).

    Raised by user-defined clusters without a closed-form inverse. The message gives the number of
    configurations that failed, the largest residual and the first failing batch index.
    """


#: What a command reports as the user's error (one line, exit status 2) rather than as a crash.
USER_ERRORS: tuple[type[Exception], ...] = (ClusterspaceError, ValueError, KeyError, OSError)


def report_user_error(exc: Exception) -> int:
    """Print ``exc`` as one line on stderr (a KeyError without its quotes) and return EXIT_USAGE."""
    message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
    print(f"clusterspace: error: {message}", file=sys.stderr)
    return EXIT_USAGE


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2 (argparse's default status)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")
