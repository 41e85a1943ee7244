"""Sensing: the tracker that measures every body (:mod:`.tracker`) and the controller's estimators of
what it measures (:mod:`.filters`)."""

from __future__ import annotations

from clusterspace.sensing.tracker import NOISE_BLOCK, TrackerParams

__all__ = ["NOISE_BLOCK", "TrackerParams"]
