"""The gallery's attack sweep: E||x||^2 per value, psi where the LMIs are feasible, a readable PNG."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rsw_core import scenario

VALUES = {"alpha": [0.1, 0.2], "beta": [0.0, 0.3], "gamma": [0.05, 0.2]}
RUNS, STEPS = 20, 100


@pytest.mark.parametrize("param", sorted(VALUES))
def test_attack_sweep_example3(param: str, tmp_path: Path) -> None:
    from rsw_tools.gallery import attack_sweep, plot_attack_sweep

    sc = scenario.load("example3")
    res = attack_sweep(sc, param, VALUES[param], runs=RUNS, steps=STEPS)
    assert res["values"] == VALUES[param]
    assert len(res["ms_x"]) == 2 and all(len(ms) == STEPS + 1 for ms in res["ms_x"])
    assert all(math.isfinite(v) and v >= 0 for ms in res["ms_x"] for v in ms)
    assert res["ms_x"][0][0] == pytest.approx(float(sc.x0 @ sc.x0))  # every run starts at x0
    assert len(res["psi"]) == len(res["theorem"]) == len(res["reason"]) == 2
    for psi, thm, why in zip(res["psi"], res["theorem"], res["reason"], strict=True):
        if thm is None:
            assert psi is None and why  # infeasible: no psi, and a reason
        else:
            assert thm in ("1", "2") and psi is not None and math.isfinite(psi) and psi >= 0
    # example3 with its own gains is feasible under Theorem 1 at these rates
    assert all(t == "1" for t in res["theorem"])
    if param == "gamma":  # psi scales with gamma^2; the LMIs do not involve gamma
        assert res["psi"][1] / res["psi"][0] == pytest.approx((0.2 / 0.05) ** 2, rel=1e-6)
    png = plot_attack_sweep(res, tmp_path / f"sweep-{param}.png")
    assert png.exists() and png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_attack_sweep_without_feasible_lmi(tmp_path: Path) -> None:
    """example1's published gains fail Theorem 1 and Theorem 2 fails too: psi None with a reason, plot still made."""
    from rsw_tools.gallery import attack_sweep, plot_attack_sweep

    res = attack_sweep(scenario.load("example1"), "alpha", [0.0, 0.13], runs=RUNS, steps=STEPS)
    assert res["psi"] == [None, None] and res["theorem"] == [None, None]
    assert all("infeasible" in r for r in res["reason"])
    assert all(len(ms) == STEPS + 1 for ms in res["ms_x"])
    png = plot_attack_sweep(res, tmp_path / "sweep.png")
    assert png.stat().st_size > 10_000


def test_attack_sweep_rejects_bad_values() -> None:
    from rsw_tools.gallery import attack_sweep

    sc = scenario.load("example3")
    with pytest.raises(scenario.ScenarioError):
        attack_sweep(sc, "alpha", [1.5], runs=2, steps=5)
    with pytest.raises(scenario.ScenarioError):
        attack_sweep(sc, "delta", [0.1], runs=2, steps=5)
