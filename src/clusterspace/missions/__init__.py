"""Missions: what the cluster is asked to do (:mod:`.spec`) and the profile manager that turns it into a
desired cluster state (:mod:`.profiles`, the paper's Table I)."""

from __future__ import annotations

from clusterspace.missions.spec import (
    MISSION_TYPES,
    MetricsParams,
    Mission,
    MissionSpec,
    MissionType,
    Obstacle,
    WaypointPath,
)

__all__ = ["MISSION_TYPES", "MetricsParams", "Mission", "MissionSpec", "MissionType", "Obstacle",
           "WaypointPath"]
