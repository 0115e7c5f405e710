"""A scenario designed by `rsw design --theorem 2 --write` runs through the node graph."""

from __future__ import annotations

import json
import math
from pathlib import Path

from conftest import rsw


def test_designed_scenario_runs(tmp_path: Path) -> None:
    spec = tmp_path / "designed.yaml"
    res = rsw("design", "example3", "--theorem", "2", "--write", str(spec))
    assert res.returncode == 0, res.stderr
    assert spec.exists()
    out = tmp_path / "designed.mcap"
    res = rsw("run", str(spec), "--steps", "200", "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["complete"]
    assert summary["steps"] == 200
    assert math.isfinite(summary["final_norm"])
    assert out.exists()
