"""rsw_core.psi: the one decision of which bound a study compares with."""

from __future__ import annotations

import math

import pytest
from conftest import scenario_with

from rsw_core import psi, scenario


def test_order_given_then_stated_then_theorem1() -> None:
    sc = scenario.load("example3")
    assert psi.applicable_bound(sc, 0.5).source == "--psi"
    stated = scenario_with("example3", stated={"psi": 0.25})
    b = psi.applicable_bound(stated)
    assert (b.psi, b.threshold, b.source) == (0.25, 0.25, "stated.psi of the scenario")
    t1 = psi.applicable_bound(sc)
    assert t1.theorem == "1" and t1.psi == pytest.approx(0.0650235, rel=1e-4) and t1.quantity == psi.QUANTITY_TIME
    assert t1.eps is not None and t1.tau_d_star == pytest.approx(7.9036, abs=1e-4)


def test_mixed_law_tests_convergence() -> None:
    b = psi.applicable_bound(scenario.load("example2"))
    assert b.psi == 0.0 and b.theorem == "3" and b.quantity == psi.QUANTITY_CONVERGENCE
    assert b.threshold == pytest.approx(psi.CONVERGED_FRACTION * 2.0)  # ||x0||^2 = 2


def test_no_bound_says_why_and_theorem2_only_on_request() -> None:
    sc = scenario.load("example1")
    b = psi.applicable_bound(sc)
    assert b.psi is None and math.isinf(b.threshold) and "Theorem 1" in b.source
    b2 = psi.applicable_bound(sc, theorem2_fallback=True)
    assert b2.psi is None and "Theorem 2 infeasible" in b2.source
