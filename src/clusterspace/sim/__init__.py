"""Simulation: the world (:mod:`.world`), the loop that runs it with the tracker and the controller
(:mod:`.loop`), running missions (:mod:`.run`) and Monte Carlo batches (:mod:`.batch`)."""

from __future__ import annotations

from clusterspace.sim.run import episode_metrics, run_episodes, simulate

__all__ = ["episode_metrics", "run_episodes", "simulate"]
