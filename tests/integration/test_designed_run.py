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


def test_theorem3_design_writes_a_mixed_scenario_that_runs(tmp_path: Path) -> None:
    from rsw_core import scenario
    from rsw_core.simulate import simulate

    spec = tmp_path / "mixed.yaml"
    res = rsw("design", "example2", "--theorem", "3", "--write", str(spec))
    assert res.returncode == 0, res.stderr
    sc = scenario.load(str(spec))
    assert sc.switching.law == "mixed" and sc.supervisor is not None and sc.supervisor.tau_d2 == 0
    assert sc.switching.dwell >= 6  # ceil(tau_d1*) = ceil(5.036)
    out = tmp_path / "mixed.mcap"
    res = rsw("run", str(spec), "--steps", "150", "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    ref = simulate(sc.with_overrides(steps=150), runs=1)
    changes = int((ref.strategy[0][1:] != ref.strategy[0][:-1]).sum())
    assert summary["complete"] and summary["strategy_changes"] == changes
    assert math.isclose(summary["final_norm"], float((ref.x[0, -1] ** 2).sum() ** 0.5), rel_tol=1e-12)
