"""The Python blocks of README.md and docs/missions.md run as written and do what they say.

(docs/clusters.md's blocks run in tests/properties/test_user_clusters.py, docs/batch.md's in
tests/behaviour/test_batch.py, on a smaller grid.)
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _blocks(doc: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", (ROOT / doc).read_text(encoding="utf-8"), flags=re.S | re.M)


def _run(block: str, name: str) -> dict[str, Any]:
    namespace: dict[str, Any] = {"__name__": "doc_block"}
    exec(compile(block, name, "exec"), namespace)
    return namespace


def test_readme_python_block_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (block,) = _blocks("README.md")
    _run(block, "README.md")
    assert (tmp_path / "paths.pdf").read_bytes().startswith(b"%PDF")
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == ["errors.svg", "paths.svg"]


def test_missions_python_blocks_run(capsys: pytest.CaptureFixture[str]) -> None:
    running, overrides, patrol = _blocks("docs/missions.md")
    namespace = _run(running, "docs/missions.md")
    result = namespace["result"]
    assert result.failure is None
    assert result.t[-1] == pytest.approx(60.0)
    assert capsys.readouterr().out.split() == [repr(result.metrics["tracking_rmse_x"]), "None"]
    changed = _run(overrides, "docs/missions.md")["m"]
    assert not changed.safety.enabled
    assert changed.tracker.latency == 0.2
    assert changed.mission.shape[-1] == pytest.approx(math.radians(50))
    _run(patrol, "docs/missions.md")   # its printed figures: tests/docs/test_docs_figures.py
