"""Exceptions that clusterspace raises for user errors.

Every user-facing failure is one of these (or a plain ``ValueError`` for bad array input), carries a
message that says what was expected, and is printed by the CLI as one line with exit status 2.
"""

from __future__ import annotations

__all__ = ["ClusterspaceError", "InverseKinematicsError", "MissionError", "SingularConfigurationError"]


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
