"""The mission types: one record each (:class:`MissionType`), read by every part that treats types apart —
the mission's rules (:class:`~clusterspace.missions.MissionSpec`), the profile kernels
(:mod:`clusterspace.missions.profiles`), preflight, the pilot, the figures and the batch.

A new type is a record here, its parameters in ``MissionSpec`` and its profile in ``profiles.desired``
(``docs/architecture.md``, "Where to add something")."""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping

__all__ = ["MISSION_TYPES", "MissionType"]


@dataclasses.dataclass(frozen=True)
class MissionType:
    """What sets one mission type apart."""

    name: str
    profile: int                            # its kind in the profile kernel (missions.profiles.desired)
    keys: tuple[str, ...] = ()              # the mission keys only this type takes (all take type, shape,
                                            # orientation and headings)
    required: tuple[str, ...] = ()          # those of them it needs
    follows_target: bool = True             # the centroid follows the target (the mission needs one); else
                                            # it goes from where the cluster starts to a goal or along
                                            # waypoints (it needs one of them)
    turns: bool = False                     # θc turns over the run: preflight samples every orientation
    pilot: tuple[str, ...] = ("orientation", "shape")   # what a pilot owns from the start (of
                                                        # pilot.reference.GROUPS): what the profile
                                                        # leaves free
    keeps: tuple[str, str, str] = ("on the target", "constant", "constant")   # what the profile does with
    # the centroid, the orientation and the shape (pilot.reference.GROUPS) that the pilot does not own, in
    # the words of the pilot page's help line

    def article(self) -> str:
        """``"an escort"``, ``"a patrol"``."""
        return f"{'an' if self.name[0] in 'aeiou' else 'a'} {self.name}"


#: Every mission type by name, in the order of the profile kernel's kinds.
MISSION_TYPES: Mapping[str, MissionType] = types.MappingProxyType({t.name: t for t in (
    MissionType("escort", 0),
    MissionType("patrol", 1, keys=("rate",), required=("rate",), turns=True,
                keeps=("on the target", "turning at the patrol rate", "constant")),
    MissionType("oriented_escort", 2, keys=("min_speed", "turn_rate"), turns=True,
                keeps=("on the target", "along the target's velocity", "constant")),
    MissionType("entrapment", 3, keys=("final_shape", "contract_time", "contract_start"),
                required=("final_shape", "contract_time"),
                keeps=("on the target", "constant", "contracting to the final shape")),
    MissionType("move", 4, keys=("goal", "waypoints", "speed"), follows_target=False, pilot=("centroid",),
                keeps=("on its path to the goal", "the goal's", "constant")),
)})
