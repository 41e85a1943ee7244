"""The cluster-space controller of the paper's Fig. 2: settings (:mod:`.params`), the PID and the
formation-preserving saturation (:mod:`.pid`), one tick in named stages (:mod:`.step`) and the controller
a live loop calls (:mod:`.controller`)."""

from __future__ import annotations

from clusterspace.control.params import ControlParams, Gains

__all__ = ["ControlParams", "Gains"]
