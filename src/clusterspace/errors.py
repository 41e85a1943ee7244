"""Exceptions that clusterspace raises for user errors.

Every user-facing failure is one of these (or a plain ``ValueError`` for bad array input), carries a
message that says what was expected, and is printed by the CLI as one line with exit status 2.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from clusterspace.parameters import Spec

__all__ = ["EXIT_FAILED", "EXIT_USAGE", "USER_ERRORS", "ClusterspaceError", "EmptyRunError", "Interrupted",
           "InverseKinematicsError", "MissionError", "OneLineParser", "OutputError", "PluginError",
           "SingularConfigurationError", "flag_type", "report_user_error"]

#: The exit status of a usage error (argparse's own), for bad arguments and bad input alike.
EXIT_USAGE = 2
#: The exit status of a run that stopped part-way (what it has is written).
EXIT_FAILED = 1


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM while a command runs (the ``clusterspace`` command raises it from its signal
    handlers): what was interrupted writes what it has and the command exits with ``128 + signum``
    (130 for Ctrl-C, 143 for SIGTERM). A plain ``KeyboardInterrupt`` counts as SIGINT."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @staticmethod
    def name_of(exc: BaseException) -> str:
        """``"SIGINT"`` or ``"SIGTERM"``: the signal behind an interruption."""
        return signal.Signals(getattr(exc, "signum", signal.SIGINT)).name

    @staticmethod
    def status_of(exc: BaseException) -> int:
        """The exit status of an interruption: 128 + the signal number."""
        return 128 + int(getattr(exc, "signum", signal.SIGINT))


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


class PluginError(ClusterspaceError, ValueError):
    """A plugin that defines clusters (a module, a file or an installed package's entry point) that cannot
    be found or fails as it loads. The message says which and why, without where it was named (a mission
    file's ``plugins`` key, ``--plugin``): the caller puts that in front."""


class EmptyRunError(ClusterspaceError):
    """A run log that holds no tick: the run stopped (or its log breaks off) before its first one. Not the
    user's error but a failed run, with nothing to replay (exit status 1, :data:`EXIT_FAILED`)."""


class OutputError(ClusterspaceError, OSError):
    """An output that cannot be written: a folder that already holds a run (without ``--force``), a path
    that is not a folder, a file that cannot be created. The message names the path."""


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


def flag_type(spec: Spec | Callable[[], Spec]) -> Callable[[str], Any]:
    """An argparse ``type=`` that converts a flag's text by ``spec`` (the spec of the mission field it
    mirrors, or one of its own; or a function that returns it, called only when the flag is given, so
    that ``--help`` need not import the mission schema and numba): a bad value is argparse's one-line usage
    error, exit status 2."""
    from clusterspace.parameters import parse_text

    def convert(text: str) -> Any:
        try:
            return parse_text(spec() if callable(spec) else spec, text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = "value" if callable(spec) else spec.kind   # argparse names the type in some messages
    return convert
