"""Test layers under tests/: unit/ (kernels and small functions), properties/ (kinematics and other
properties with hypothesis), behaviour/ (whole missions), cli/ (commands and files), docs/ (docs and
examples), ros2/ (the bridge and fleet), pilot/ (the pilot's server in process, and end to end in
chromium). ``helpers.py`` holds the shared assertions and strategies.

Hypothesis profiles: "ci" (CI=true, derandomised, 100 examples) and "dev" (random, 60 examples)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from hypothesis import HealthCheck, settings

# CI is reproducible (the same examples every run); local runs keep exploring new ones.
settings.register_profile("ci", max_examples=100, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=60, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci" if os.environ.get("CI") else "dev")

sys.path.insert(0, str(Path(__file__).parent))  # `import helpers` from every layer
